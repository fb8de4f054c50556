"""Tests of the projection operator and the projection-based adaptive law."""

import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from l1coord.errors import ParameterTypeError, ShapeError, ValidationError
from l1coord.l1.projection import (
    ProjectionBound,
    ProjectionLaw,
    bound_function,
    bound_gradient,
    project,
    projection_law_rate,
)

SETTINGS = settings(max_examples=60, deadline=None)

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)


@st.composite
def bounds(draw):
    return ProjectionBound(draw(st.floats(0.1, 20.0)), draw(st.floats(0.01, 2.0)))


@st.composite
def vectors(draw, q):
    return np.array(draw(st.lists(finite, min_size=q, max_size=q)), dtype=np.float64)


def _f(theta, bound):
    """Independent evaluation of the bound function."""
    e, tm = bound.epsilon, bound.theta_max
    return ((e + 1.0) * float(theta @ theta) - tm**2) / (e * tm**2)


def _proj(theta, y, bound):
    out = np.empty_like(y)
    project(theta, y, bound.pack(), out)
    return out


def test_bound_validation_and_pack():
    b = ProjectionBound(2.0, 0.5)
    np.testing.assert_array_equal(b.pack(), [2.0, 0.5])
    assert b.pack().dtype == np.float64
    assert b.inner_radius == pytest.approx(2.0 / math.sqrt(1.5))
    for kwargs, name in [
        ({"theta_max": 0.0}, "theta_max"),
        ({"theta_max": -1.0}, "theta_max"),
        ({"theta_max": 1.0, "epsilon": 0.0}, "epsilon"),
        ({"theta_max": math.inf}, "theta_max"),
    ]:
        with pytest.raises(ValidationError, match=f"'{name}'"):
            ProjectionBound(**kwargs)
    with pytest.raises(ParameterTypeError, match="'theta_max'"):
        ProjectionBound("1.0")


@SETTINGS
@given(bound=bounds(), q=st.integers(1, 4), data=st.data())
def test_level_sets_and_gradient(bound, q, data):
    prm = bound.pack()
    direction = data.draw(vectors(q))
    if np.linalg.norm(direction) < 1e-3:
        direction = np.ones(q)
    direction = direction / np.linalg.norm(direction)
    # f = 0 on the inner ball's boundary, f = 1 on |theta| = theta_max.
    assert bound_function(bound.inner_radius * direction, prm) == pytest.approx(0.0, abs=1e-12)
    assert bound_function(bound.theta_max * direction, prm) == pytest.approx(1.0, rel=1e-12)
    theta = data.draw(vectors(q))
    assert bound_function(theta, prm) == pytest.approx(_f(theta, bound), rel=1e-12, abs=1e-12)
    # Gradient against central differences (f is quadratic: differences are exact up to rounding).
    grad = np.empty(q)
    bound_gradient(theta, prm, grad)
    h = 1e-3 * bound.theta_max
    fd = np.array(
        [
            (bound_function(theta + h * e, prm) - bound_function(theta - h * e, prm)) / (2 * h)
            for e in np.eye(q)
        ]
    )
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max() + 1e-9)


@SETTINGS
@given(bound=bounds(), q=st.integers(1, 4), data=st.data())
def test_identity_inside_inner_ball(bound, q, data):
    theta = data.draw(vectors(q))
    radius = np.linalg.norm(theta)
    if radius > 0:
        # Strictly inside (on the boundary itself rounding may give f = +1e-16).
        theta = theta / radius * bound.inner_radius * data.draw(st.floats(0.0, 1.0 - 1e-9))
    y = data.draw(vectors(q))
    assert bound_function(theta, bound.pack()) <= 1e-12
    np.testing.assert_array_equal(_proj(theta, y, bound), y)


@SETTINGS
@given(bound=bounds(), q=st.integers(1, 4), data=st.data())
def test_identity_when_update_points_inward(bound, q, data):
    theta = data.draw(vectors(q))
    y = data.draw(vectors(q))
    grad = 2 * (bound.epsilon + 1) / (bound.epsilon * bound.theta_max**2) * theta
    if y @ grad > 0:
        y = -y  # now it points inward (or tangentially)
    np.testing.assert_array_equal(_proj(theta, y, bound), y)


@SETTINGS
@given(bound=bounds(), q=st.integers(1, 4), data=st.data())
def test_projected_case_scales_only_the_outward_component(bound, q, data):
    direction = data.draw(vectors(q))
    if np.linalg.norm(direction) < 1e-3:
        direction = np.ones(q)
    # theta in the boundary layer 0 < f <= 1 or slightly beyond.
    r = data.draw(st.floats(bound.inner_radius * 1.0001, bound.theta_max * 1.05))
    theta = direction / np.linalg.norm(direction) * r
    y = data.draw(vectors(q))
    if y @ theta <= 0:
        y = -y
    if y @ theta <= 1e-9:
        y = y + theta
    f = _f(theta, bound)
    assert f > 0
    grad = 2 * (bound.epsilon + 1) / (bound.epsilon * bound.theta_max**2) * theta
    unit = grad / np.linalg.norm(grad)
    out = _proj(theta, y, bound)
    # Change is along grad f only: tangential component unchanged.
    np.testing.assert_allclose(
        out - unit * (unit @ out), y - unit * (unit @ y), atol=1e-10 * (1 + np.abs(y).max())
    )
    # Outward component scaled by exactly (1 - f).
    assert unit @ out == pytest.approx((1 - f) * (unit @ y), rel=1e-9, abs=1e-10)
    if f <= 1.0:
        assert -1e-10 <= unit @ out <= unit @ y + 1e-12  # reduced, never reversed
    assert np.linalg.norm(out) <= np.linalg.norm(y) * (1 + 1e-12) + 1e-12 or f > 2


@SETTINGS
@given(bound=bounds(), q=st.integers(1, 4), data=st.data())
def test_lyapunov_inequality(bound, q, data):
    # (theta - theta_star)^T (Proj(theta, y) - y) <= 0 for f(theta_star) <= 0.
    theta = data.draw(vectors(q))
    y = data.draw(vectors(q))
    star = data.draw(vectors(q))
    if np.linalg.norm(star) > 0:
        star = star / np.linalg.norm(star) * bound.inner_radius * data.draw(st.floats(0.0, 1.0))
    lhs = (theta - star) @ (_proj(theta, y, bound) - y)
    assert lhs <= 1e-9 * (1 + np.abs(theta).max() * np.abs(y).max())


def _euler(theta0, updates, gamma, bound, dt, steps_each, use_projection=True):
    prm = bound.pack()
    theta = theta0.copy()
    step = np.empty_like(theta)
    worst = bound_function(theta, prm)
    for y in updates:
        for _ in range(steps_each):
            if use_projection:
                project(theta, y, prm, step)
            else:
                step[:] = y
            theta += gamma * dt * step
            worst = max(worst, bound_function(theta, prm))
    return theta, worst


@settings(max_examples=25, deadline=None)
@given(bound=bounds(), q=st.integers(1, 3), gamma=st.floats(0.1, 10.0), data=st.data())
def test_estimate_stays_in_bound_set_under_euler_integration(bound, q, gamma, data):
    theta0 = data.draw(vectors(q))
    if np.linalg.norm(theta0) < 1e-3:
        theta0 = np.ones(q)
    # Start anywhere in the bound set, mostly close enough to reach its boundary.
    theta0 = theta0 / np.linalg.norm(theta0) * bound.theta_max * data.draw(st.floats(0.0, 1.0))
    updates = data.draw(st.lists(vectors(q), min_size=1, max_size=6))
    # Bias the updates outward (along theta0) so that the boundary is reached.
    updates = [u + data.draw(st.floats(0.0, 10.0)) * theta0 / bound.theta_max for u in updates]
    y_max = max(float(np.linalg.norm(u)) for u in updates) + 1e-12
    eps, tm = bound.epsilon, bound.theta_max
    dt = 0.01 * eps * tm / (2 * (1 + eps) * gamma * y_max)
    steps_each = 500
    _, worst = _euler(theta0, updates, gamma, bound, dt, steps_each)
    # Per Euler step f can exceed max(f, 1) by at most k |d theta|^2, k = (eps+1)/(eps tm^2).
    n_steps = steps_each * len(updates)
    tol = n_steps * (eps + 1) / (eps * tm**2) * (gamma * dt * y_max) ** 2 * 1.01 + 1e-12
    assert worst <= 1.0 + tol


def test_without_projection_the_same_run_leaves_the_set():
    # The invariance test above can fail: the unprojected law leaves {f <= 1}.
    bound = ProjectionBound(1.0, 0.1)
    theta0 = np.array([0.5, 0.0])
    updates = [np.array([1.0, 0.2])]
    theta_p, worst_p = _euler(theta0, updates, 1.0, bound, 1e-3, 5000)
    theta_u, worst_u = _euler(theta0, updates, 1.0, bound, 1e-3, 5000, use_projection=False)
    assert worst_u > 5.0
    assert worst_p <= 1.0 + 1e-4
    # The projected estimate ends near the boundary, moving along it.
    assert 0.99 <= np.linalg.norm(theta_p) <= 1.0 + 1e-4


def test_kernels_compile_with_numba_and_match_python():
    bound = ProjectionBound(1.5, 0.2)
    law = ProjectionLaw(np.array([[-1.0, 0.5], [0.0, -2.0]]), [0.0, 1.0], np.eye(2), 3.0, bound)
    proj_c = numba.njit(project)
    rate_c = numba.njit(projection_law_rate)
    f_c = numba.njit(bound_function)
    grad_c = numba.njit(bound_gradient)
    rng = np.random.default_rng(7)
    for _ in range(20):
        theta = rng.normal(size=2)
        y = rng.normal(size=2) * 3
        a, b = np.empty(2), np.empty(2)
        project(theta, y, bound.pack(), a)
        proj_c(theta, y, bound.pack(), b)
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-15)
        assert f_c(theta, bound.pack()) == pytest.approx(
            bound_function(theta, bound.pack()), rel=1e-14, abs=1e-15
        )
        bound_gradient(theta, bound.pack(), a)
        grad_c(theta, bound.pack(), b)
        np.testing.assert_allclose(a, b, rtol=1e-14)
        x, xt = rng.normal(size=2), rng.normal(size=2)
        rate_c(theta, x, xt, law.pack(), b)
        np.testing.assert_allclose(law.rate(theta, x, xt), b, rtol=1e-14, atol=1e-15)


def test_projection_law_matrices_and_rate():
    A_m = np.array([[0.0, 1.0], [-2.0, -3.0]])
    Q = np.array([[2.0, 0.3], [0.3, 1.0]])
    b = np.array([0.0, 1.0])
    bound = ProjectionBound(2.0, 0.1)
    law = ProjectionLaw(A_m, b.reshape(2, 1), Q, 4.0, bound)
    np.testing.assert_allclose(A_m.T @ law.P + law.P @ A_m, -Q, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(law.P) > 0)
    prm = law.pack()
    assert prm.dtype == np.float64
    np.testing.assert_allclose(prm, np.r_[4.0, 2.0, 0.1, law.P @ b])
    rng = np.random.default_rng(3)
    for scale in (0.1, 1.9, 2.0):  # inside, boundary layer, boundary
        theta = rng.normal(size=2)
        theta *= scale / np.linalg.norm(theta)
        x, xt = rng.normal(size=2), rng.normal(size=2)
        y = -x * float(xt @ law.P @ b)
        np.testing.assert_allclose(
            law.rate(theta, x, xt), 4.0 * _proj(theta, y, bound), rtol=1e-13, atol=1e-14
        )
    # Disturbance law: scalar estimate with regressor [1].
    sig = np.array([1.95])
    xt = np.array([-1.0, -2.0])
    s = float(xt @ law.P @ b)
    np.testing.assert_allclose(law.rate(sig, [1.0], xt), 4.0 * _proj(sig, np.array([-s]), bound))


def test_projection_law_validation():
    bound = ProjectionBound(1.0)
    good = dict(A_m=-np.eye(2), b=[0.0, 1.0], Q=np.eye(2), Gamma=1.0, bound=bound)
    cases = [
        (dict(A_m=np.eye(2)), ValidationError, "A_m"),
        (dict(A_m=np.ones((2, 3))), ShapeError, "A_m"),
        (dict(b=[1.0, 2.0, 3.0]), ShapeError, "b"),
        (dict(Q=[[1.0, 0.5], [0.0, 1.0]]), ValidationError, "Q"),
        (dict(Q=-np.eye(2)), ValidationError, "Q"),
        (dict(Gamma=0.0), ValidationError, "Gamma"),
        (dict(bound=1.0), ParameterTypeError, "bound"),
    ]
    for change, exc, name in cases:
        with pytest.raises(exc, match=f"'{name}'"):
            ProjectionLaw(**{**good, **change})
    law = ProjectionLaw(**good)
    with pytest.raises(ShapeError, match="'xtilde'"):
        law.rate([0.0, 0.0], [1.0, 1.0], [1.0])
    # A_m = -I, Q = I: A_m^T P + P A_m = -2 P = -I, so P = I / 2.
    np.testing.assert_allclose(law.P, 0.5 * np.eye(2), atol=1e-14)
