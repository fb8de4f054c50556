"""Tests of the L1 design checks: stability condition, bandwidth search, input sign condition."""

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.optimize
import scipy.signal

from l1coord.errors import ParameterTypeError, ShapeError, ValidationError
from l1coord.l1.design import (
    check_input_condition,
    first_order_filter,
    l1_stability_lambda,
    min_filter_bandwidth,
)
from l1coord.lti import StateSpace, TransferFunction


def g_norm_scalar(a, k):
    """Closed form of ||s / ((s + a)(s + k))||_L1 for a, k > 0.

    g(t) = (k e^(-k t) - a e^(-a t)) / (k - a) is positive until
    t* = ln(k/a) / (k - a) and negative after; integral of g over (0, inf) is G(0) = 0, so
    ||g||_1 = 2 integral_0^t* g = 2 (e^(-a t*) - e^(-k t*)) / (k - a); at k = a, 2/(e a).
    """
    if abs(k - a) < 1e-12 * a:
        return 2.0 / (math.e * a)
    ts = math.log(k / a) / (k - a)
    return 2.0 * (math.exp(-a * ts) - math.exp(-k * ts)) / (k - a)


# ------------------------------------------------------------------------ lambda


@pytest.mark.parametrize("a, k", [(1.0, 0.3), (2.0, 5.0), (2.0, 2.0), (10.0, 400.0)])
def test_lambda_scalar_closed_form(a, k):
    res = l1_stability_lambda([[-a]], [1.0], first_order_filter(k), 3.0)
    expected = g_norm_scalar(a, k)
    assert res.g_norm == pytest.approx(expected, rel=1e-6)
    assert res.lambda_ == pytest.approx(3.0 * expected, rel=1e-6)
    assert res.lipschitz == 3.0
    assert res.satisfied == (3.0 * expected < 1.0)


def test_lambda_two_states_against_dense_impulse_integral():
    A_m = np.array([[0.0, 1.0], [-4.0, -2.0]])
    b = np.array([0.0, 1.5])
    k = 6.0
    filt = scipy.signal.lti([k * k], [1.0, 2 * k, k * k])  # second-order, C(0) = 1
    res = l1_stability_lambda(A_m, b, filt, 0.7)
    # Independent: G = (sI - A_m)^-1 b (1 - C) as one state-space model built by hand,
    # impulse response sampled densely by scipy, |g| integrated by Simpson, max row sum.
    fa, fb, fc, fd = scipy.signal.tf2ss([k * k], [1.0, 2 * k, k * k])
    A = np.block([[fa, np.zeros((2, 2))], [-b[:, None] @ fc, A_m]])
    B = np.vstack([fb, b[:, None] * (1.0 - fd)])
    t = np.linspace(0.0, 40.0, 200_001)
    rows = []
    for i in range(2):
        C = np.hstack([np.zeros((1, 2)), np.eye(2)[i : i + 1]])
        _, y = scipy.signal.impulse((A, B, C, [[0.0]]), T=t)
        rows.append(scipy.integrate.simpson(np.abs(y), x=t))
    assert res.g_norm == pytest.approx(max(rows), rel=1e-5)
    assert res.lambda_ == pytest.approx(0.7 * max(rows), rel=1e-5)
    assert rows[0] != pytest.approx(rows[1], rel=1e-2)  # the max over rows is a real choice


def test_lambda_str_reports_verdict():
    ok = l1_stability_lambda([[-2.0]], [1.0], first_order_filter(50.0), 1.0)
    bad = l1_stability_lambda([[-2.0]], [1.0], first_order_filter(0.5), 10.0)
    assert ok.satisfied and "satisfied" in str(ok) and "NOT" not in str(ok)
    assert not bad.satisfied and "NOT satisfied" in str(bad)


def test_lambda_bad_inputs_named():
    f = first_order_filter(10.0)
    cases = [
        (([[1.0]], [1.0], f, 1.0), ValidationError, "A_m"),
        (([[-1.0, 0.0], [0.0, -2.0]], [1.0], f, 1.0), ShapeError, "b"),
        (([[-1.0]], [1.0], f, -1.0), ValidationError, "L"),
        (([[-1.0]], [1.0], TransferFunction([2.0], [1.0, 1.0]), 1.0), ValidationError, "filter"),
        (([[-1.0]], [1.0], TransferFunction([1.0], [1.0, -1.0]), 1.0), ValidationError, "filter"),
        (
            ([[-1.0]], [1.0], TransferFunction([1.0, 2.0], [1.0, 2.0]), 1.0),
            ValidationError,
            "filter",
        ),
        (
            ([[-1.0]], [1.0], StateSpace(-np.eye(2), np.eye(2), np.eye(2)), 1.0),
            ShapeError,
            "filter",
        ),
        (([[-1.0]], [1.0], "k/(s+k)", 1.0), ParameterTypeError, "filter"),
    ]
    for args, exc, name in cases:
        with pytest.raises(exc, match=f"'{name}'"):
            l1_stability_lambda(*args)


# ------------------------------------------------------------------- bandwidth search


def test_min_bandwidth_matches_closed_form_crossing():
    a, L, rtol = 2.0, 4.0, 1e-4
    res = min_filter_bandwidth([[-a]], [1.0], L, bandwidth_range=(0.1, 1e3), rtol=rtol)
    assert res.found
    k_star = scipy.optimize.brentq(lambda k: L * g_norm_scalar(a, k) - 1.0, 0.1, 1e3, xtol=1e-12)
    assert res.bandwidth == pytest.approx(k_star, rel=2 * rtol)
    # Meets the condition, and slightly below it does not (closed form, independent of code).
    assert L * g_norm_scalar(a, res.bandwidth) < 1.0
    assert res.lambda_ < 1.0
    assert L * g_norm_scalar(a, res.bandwidth * (1 - 2 * rtol)) >= 1.0
    assert res.lower is not None and res.bandwidth / res.lower <= 1 + rtol
    assert L * g_norm_scalar(a, res.lower) >= 1.0
    assert "k =" in str(res)


def test_min_bandwidth_with_custom_factory():
    def factory(k):  # k^2 / (s + k)^2
        return TransferFunction([k * k], [1.0, 2 * k, k * k])

    A_m = np.array([[0.0, 1.0], [-1.0, -1.4]])
    b = [0.0, 1.0]
    res = min_filter_bandwidth(A_m, b, 3.0, filter_factory=factory, rtol=1e-3)
    assert res.found
    assert l1_stability_lambda(A_m, b, factory(res.bandwidth), 3.0).lambda_ < 1.0
    assert l1_stability_lambda(A_m, b, factory(res.bandwidth * (1 - 2e-3)), 3.0).lambda_ >= 1.0


def test_min_bandwidth_none_in_range():
    # ||G||_L1 -> 0 only as k -> inf; with L = 100 no k up to 10 suffices (closed form).
    a = 1.0
    assert all(100.0 * g_norm_scalar(a, k) >= 1.0 for k in np.geomspace(0.1, 10.0, 50))
    res = min_filter_bandwidth([[-a]], [1.0], 100.0, bandwidth_range=(0.1, 10.0))
    assert not res.found
    assert res.bandwidth is None and res.lambda_ is None
    assert "no filter bandwidth" in res.message and str(res) == res.message
    assert np.all(res.scanned_lambdas >= 1.0)


def test_min_bandwidth_already_at_lower_end():
    # With L = 1 < a the condition already holds at k = 0.1 (closed form check).
    a, L = 2.0, 1.0
    assert L * g_norm_scalar(a, 0.1) < 1.0
    res = min_filter_bandwidth([[-a]], [1.0], L, bandwidth_range=(0.1, 100.0))
    assert res.found and res.bandwidth == pytest.approx(0.1) and res.lower is None
    assert "lower end" in res.message


def test_min_bandwidth_bad_inputs_named():
    good = dict(A_m=[[-1.0]], b=[1.0], L=2.0)
    cases = [
        (dict(bandwidth_range=(10.0, 1.0)), ValidationError, "bandwidth_range"),
        (dict(bandwidth_range=(0.0, 1.0)), ValidationError, "bandwidth_range"),
        (dict(bandwidth_range=5.0), ParameterTypeError, "bandwidth_range"),
        (dict(filter_factory=3.0), ParameterTypeError, "filter_factory"),
        (
            dict(filter_factory=lambda k: TransferFunction([2 * k], [1.0, k])),
            ValidationError,
            "filter_factory",
        ),
        (dict(rtol=0.0), ValidationError, "rtol"),
        (dict(n_scan=1), ValidationError, "n_scan"),
        (dict(L=math.nan), ValidationError, "L"),
    ]
    for change, exc, name in cases:
        args = {**good, **change}
        with pytest.raises(exc, match=f"'{name}'"):
            min_filter_bandwidth(args.pop("A_m"), args.pop("b"), args.pop("L"), **args)


# ----------------------------------------------------------------- input sign condition


def _ch2_derivative(t, x, u, p, dx):
    """Chapter-2 example plant (section 2.4), constants in p = [0.1, 5, 0.3, 0.1, 0.5]."""
    x1, x3, x4 = x[0], x[2], x[3]
    dx[0] = (1.0 - math.exp(x1)) / (1.0 + math.exp(x1)) + (p[1] + math.cos(x1 * u[0])) * u[0] + p[0]
    dx[1] = p[2] * u[1] + p[3] * math.exp(-3.0 * t)
    dx[2] = (-2.0 + math.sin(x1 * x4)) * x3 + x1 * u[0]
    dx[3] = p[4] * u[1] - math.sin(x4) * math.exp(-x3 * x3)


class Ch2Plant:
    derivative = staticmethod(_ch2_derivative)
    params = np.array([0.1, 5.0, 0.3, 0.1, 0.5])
    output_index = (0, 1)
    n_states = 4
    n_inputs = 2


B_M = np.diag([1.0, 5.0])
W = -np.eye(2)


def df1_du1(s):
    """Analytic oracle: d/du1 of (5 + cos(x1 u1)) u1 = 5 + cos(s) - s sin(s), s = x1 u1."""
    return 5.0 + np.cos(s) - s * np.sin(s)


def _grid(lo, hi, n):
    return np.linspace(lo, hi, n)


def test_ch2_condition_holds_near_origin():
    x_box = [(-1.0, 1.0), (-1.0, 1.0), (-1.5, 1.5), (-1.5, 1.5)]
    u_box = [(-2.0, 2.0), (-10.0, 25.0)]
    res = check_input_condition(
        Ch2Plant(), B_M, W, x_box=x_box, u_box=u_box, n_grid=(5, 2, 3, 3, 5, 3)
    )
    assert res.holds and res.n_failing == 0
    assert res.n_points == 5 * 2 * 3 * 3 * 5 * 3
    # -(df/du) B_m^-1 W = diag(df1/du1, 0.3 / 5): smallest eigenvalue over the grid.
    s = np.multiply.outer(_grid(-1, 1, 5), _grid(-2, 2, 5))
    expected = min(df1_du1(s).min(), 0.3 / 5.0)
    assert res.min_eigenvalue == pytest.approx(expected, rel=1e-6)
    assert "holds" in str(res) and "FAILS" not in str(res)


def test_ch2_condition_fails_where_x1_u1_is_large():
    x1 = _grid(-3.0, 3.0, 13)
    u1 = _grid(-3.0, 3.0, 13)
    x_box = [(-3.0, 3.0), (0.0, 0.0), (-0.5, 0.5), (-0.5, 0.5)]
    u_box = [(-3.0, 3.0), (1.0, 1.0)]
    res = check_input_condition(
        Ch2Plant(), B_M, W, x_box=x_box, u_box=u_box, t=0.5, n_grid=(13, 1, 2, 2, 13, 1)
    )
    assert not res.holds
    # Oracle: a point fails exactly where df1/du1(x1 u1) < 0.
    s = np.multiply.outer(x1, u1)
    g = df1_du1(s)
    assert np.min(np.abs(g)) > 1e-3  # no grid point sits on the boundary
    gx, gu = np.meshgrid(x1, u1, indexing="ij")
    expected_fail = {(round(a, 9), round(b, 9)) for a, b in zip(gx[g < 0], gu[g < 0])}
    got_fail = {
        (round(a, 9), round(b, 9)) for a, b in zip(res.failing_x[:, 0], res.failing_u[:, 0])
    }
    assert got_fail == expected_fail and len(expected_fail) > 0
    assert res.n_failing == 4 * len(expected_fail)  # x3, x4 each have two grid values
    # The sign change of 5 + cos(s) - s sin(s) sits near |s| = 7.18.
    s_root = scipy.optimize.brentq(df1_du1, 6.0, 7.9)
    assert 7.1 < s_root < 7.25
    assert np.all(np.abs(res.failing_x[:, 0] * res.failing_u[:, 0]) > s_root)
    assert res.min_eigenvalue == pytest.approx(g.min(), rel=1e-6)
    assert abs(res.worst_x[0] * res.worst_u[0]) == pytest.approx(np.abs(s).ravel()[np.argmin(g)])
    np.testing.assert_allclose(
        res.failing_eigenvalues, df1_du1(res.failing_x[:, 0] * res.failing_u[:, 0]), rtol=1e-6
    )
    text = str(res)
    assert "FAILS" in text and "minimum eigenvalue" in text and "t = 0.5" in text


def _linear_derivative(t, x, u, p, dx):
    """y' = J u with J = [[p0, p1], [p2, p3]]."""
    dx[0] = p[0] * u[0] + p[1] * u[1]
    dx[1] = p[2] * u[0] + p[3] * u[1]


class LinearPlant:
    derivative = staticmethod(_linear_derivative)
    params = np.array([1.0, 3.0, 0.0, 1.0])
    output_index = (0, 1)
    n_states = 2
    n_inputs = 2


def test_symmetric_part_decides_not_eigenvalues():
    # J has eigenvalues 1, 1 but its symmetric part [[1, 1.5], [1.5, 1]] has -0.5 and 2.5.
    box = [(-1.0, 1.0), (-1.0, 1.0)]
    res = check_input_condition(
        LinearPlant(), np.eye(2), -np.eye(2), x_box=box, u_box=box, n_grid=2
    )
    assert not res.holds and res.n_failing == res.n_points == 16
    assert res.min_eigenvalue == pytest.approx(-0.5, rel=1e-8)
    # With the printed sign (W = +I would make the filter unstable) the check refuses W.
    with pytest.raises(ValidationError, match="'W'"):
        check_input_condition(LinearPlant(), np.eye(2), np.eye(2), x_box=box, u_box=box)


def test_input_condition_bad_inputs_named():
    plant = Ch2Plant()
    xb = [(-1.0, 1.0)] * 4
    ub = [(-1.0, 1.0)] * 2
    cases = [
        (dict(B_m=np.zeros((2, 2))), ValidationError, "B_m"),
        (dict(B_m=np.eye(3)), ShapeError, "B_m"),
        (dict(x_box=[(-1.0, 1.0)] * 3), ShapeError, "x_box"),
        (dict(u_box=[(1.0, -1.0)] * 2), ValidationError, "u_box"),
        (dict(n_grid=0), ValidationError, "n_grid"),
        (dict(n_grid=(2, 2)), ShapeError, "n_grid"),
        (dict(n_grid=1000), ValidationError, "n_grid"),
        (dict(t=math.inf), ValidationError, "t"),
        (dict(plant=object()), ParameterTypeError, "plant"),
    ]
    for change, exc, name in cases:
        args = {**dict(plant=plant, B_m=B_M, W=W, x_box=xb, u_box=ub), **change}
        with pytest.raises(exc, match=f"'{name}"):
            check_input_condition(args.pop("plant"), args.pop("B_m"), args.pop("W"), **args)

    class WrongOutputs(Ch2Plant):
        output_index = (0,)

    with pytest.raises(ShapeError, match="'plant.output_index'"):
        check_input_condition(WrongOutputs(), B_M, W, x_box=xb, u_box=ub)


def test_input_condition_on_the_library_ch2_plant():
    """The library's own chapter-2 plant object is accepted and gives the analytic answer."""
    from l1coord.models import Ch2MimoPlant

    near = check_input_condition(
        Ch2MimoPlant(),
        np.diag([1.0, 5.0]),
        -np.eye(2),
        x_box=[(-1, 1), (-1, 1), (-1, 1), (-1, 1)],
        u_box=[(-1, 1), (-10, 25)],
        n_grid=3,
    )
    far = check_input_condition(
        Ch2MimoPlant(),
        np.diag([1.0, 5.0]),
        -np.eye(2),
        x_box=[(2.0, 2.0), (0, 0), (0, 0), (0, 0)],
        u_box=[(3.8, 3.8), (0, 0)],
        n_grid=1,
    )
    # |x1 u1| <= 1 keeps 5 + cos(s) - s sin(s) > 0; s = 7.6 is past its first root 7.18
    assert near.holds and not far.holds
