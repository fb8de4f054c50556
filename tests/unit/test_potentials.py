"""Potentials: closed forms, gradients against finite differences, kernels vs NumPy, params."""

import math

import numba
import numpy as np
import pytest
from scipy.integrate import quad

from l1coord import potentials as pt
from l1coord.errors import ValidationError
from l1coord.potentials import FlockingParams

P = FlockingParams()


def fd_grad(f, x, h=1e-6):
    g = np.zeros_like(x)
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = h
        g[k] = (f(x + e) - f(x - e)) / (2 * h)
    return g


def test_sigma_norm_spot_values():
    # direct textbook formula, independent of the cancellation-free form in the code
    assert P.d_alpha == pytest.approx((math.sqrt(1 + 0.1 * 49) - 1) / 0.1, rel=1e-14)
    assert P.r_alpha == pytest.approx((math.sqrt(1 + 0.1 * 8.4**2) - 1) / 0.1, rel=1e-14)
    assert P.d_alpha == pytest.approx(14.2899156, rel=1e-7)
    assert P.r_alpha == pytest.approx(18.3830936, rel=1e-7)
    z = np.array([[3.0, 4.0], [1e-5, 0.0]])
    np.testing.assert_allclose(
        pt.sigma_norm(z, 0.1), [(math.sqrt(1 + 2.5) - 1) / 0.1, 1e-10 / 2], rtol=1e-10
    )


def test_phi_alpha_vanishes_at_d_alpha_and_phi_at_zero():
    assert pt.phi_alpha(P.d_alpha, P) == pytest.approx(0.0, abs=1e-15)
    for a, b in [(5, 5), (1, 4), (2, 3)]:
        assert pt.phi(0.0, a, b) == pytest.approx(0.0, abs=1e-12)
    assert pt.phi_alpha(P.r_alpha * 1.0001, P) == 0.0
    assert pt.phi_alpha(1.0, P) < 0 < pt.phi_alpha(16.0, P)  # repulsive below d, attractive above


def test_bump_values_and_derivative():
    h = 0.2
    assert pt.bump_s(0.1, h) == 1.0 and pt.bump_s(1.0, h) == pytest.approx(0.0, abs=1e-15)
    assert pt.bump_s(0.6, h) == pytest.approx(0.5)
    for z in (0.3, 0.55, 0.9):
        fd = (pt.bump_s(z + 1e-7, h) - pt.bump_s(z - 1e-7, h)) / 2e-7
        assert pt.bump_derivative_s(z, h) == pytest.approx(fd, rel=1e-6)


@pytest.mark.parametrize("z", [0.0, 2.0, 3.676, 5.0, 10.0, 14.29, 16.0, 18.0, 18.38, 25.0])
def test_psi_alpha_against_adaptive_quadrature(z):
    ref = quad(
        lambda s: pt.phi_alpha_s(s, P.r_alpha, P.d_alpha, P.h_alpha, P.a, P.b, P.c),
        P.d_alpha,
        z,
        epsabs=1e-13,
        epsrel=1e-13,
        limit=200,
        points=[P.h_alpha * P.r_alpha, P.r_alpha] if z > P.r_alpha else None,
    )[0]
    assert pt.psi_alpha_s(z, P.r_alpha, P.d_alpha, P.h_alpha, P.a, P.b, P.c) == pytest.approx(
        ref, abs=1e-11
    )
    assert float(pt.psi_alpha(z, P)) == pytest.approx(ref, abs=1e-11)


def test_psi_alpha_derivative_is_phi_alpha_and_minimum_at_d():
    z = np.linspace(0.5, 20.0, 37)
    fd = (pt.psi_alpha(z + 1e-5, P) - pt.psi_alpha(z - 1e-5, P)) / 2e-5
    np.testing.assert_allclose(fd, pt.phi_alpha(z, P), atol=2e-8)
    assert pt.psi_alpha(P.d_alpha, P) == pytest.approx(0.0, abs=1e-14)
    assert np.all(pt.psi_alpha(z, P) >= -1e-14)


def test_psi_beta_and_fixed_against_quadrature():
    db = P.d_beta_sigma
    for z in (0.0, 2.0, 5.5, 6.0, 6.6, 9.0):
        ref = quad(
            lambda s: pt.phi_beta_s(s, db, P.h_beta), db, z, epsabs=1e-13, epsrel=1e-13, limit=200
        )[0]
        assert pt.psi_beta_s(z, db, P.h_beta) == pytest.approx(ref, abs=1e-11)
        assert float(pt.psi_beta(z, P)) == pytest.approx(ref, abs=1e-11)
    for z in (0.0, 7.0, 30.0):
        ref = quad(lambda s: pt.phi_s(s - P.d_alpha, P.a, P.b, P.c), P.d_alpha, z)[0]
        assert float(pt.psi_fixed(z, P)) == pytest.approx(ref, abs=1e-9)


@pytest.mark.parametrize("dim", [2, 3])
def test_gradients_equal_finite_differences(dim):
    rng = np.random.default_rng(dim)
    qj = rng.normal(size=dim)
    delta = rng.normal(size=dim)
    centre, radius = np.full(dim, 10.0), 2.0
    point, normal = np.zeros(dim), np.eye(dim)[0]
    cases = [
        (
            lambda x: pt.sigma_norm(x, 0.1),
            lambda x: pt.sigma_norm_grad(x, 0.1),
            rng.normal(size=dim) * 3,
        ),
        (
            lambda x: pt.alpha_potential(x, qj, P),
            lambda x: pt.alpha_potential_grad(x, qj, P),
            qj + 4.5 * np.eye(dim)[1] + 0.3,
        ),
        (
            lambda x: pt.alpha_potential(x, qj, P),
            lambda x: pt.alpha_potential_grad(x, qj, P),
            qj + np.full(dim, 7.5 / math.sqrt(dim)),
        ),  # in the bump region
        (
            lambda x: pt.fixed_alpha_potential(x, qj, P),
            lambda x: pt.fixed_alpha_potential_grad(x, qj, P),
            qj + np.full(dim, 6.0),
        ),
        (
            lambda x: pt.sphere_potential(x, centre, radius, P),
            lambda x: pt.sphere_potential_grad(x, centre, radius, P),
            centre + np.full(dim, 2.0),
        ),
        (
            lambda x: pt.wall_potential(x, point, normal, P),
            lambda x: pt.wall_potential_grad(x, point, normal, P),
            np.r_[1.7, np.ones(dim - 1)],
        ),
        (
            lambda x: pt.formation_potential(x, qj, delta, 2.0),
            lambda x: pt.formation_potential_grad(x, qj, delta, 2.0),
            rng.normal(size=dim),
        ),
        (
            lambda x: pt.distance_formation_potential(x, qj, 1.5, 2.0),
            lambda x: pt.distance_formation_potential_grad(x, qj, 1.5, 2.0),
            rng.normal(size=dim),
        ),
        (
            lambda x: pt.collision_pair_potential(x, qj, 2.0, 0.5),
            lambda x: pt.collision_pair_potential_grad(x, qj, 2.0, 0.5),
            qj + np.eye(dim)[0] * 0.9 + 0.1,
        ),
    ]
    for value, grad, x in cases:
        g = grad(x)
        assert np.all(np.isfinite(g)) and np.linalg.norm(g) > 1e-6  # not a trivial zero
        np.testing.assert_allclose(g, fd_grad(value, x), rtol=1e-6, atol=1e-8)


def test_collision_function_shape_and_collision_signal():
    R, rs = 2.0, 0.5
    assert pt.collision_s(2.5, R, rs) == 0.0 and pt.collision_ds_s(2.5, R, rs) == 0.0
    assert pt.collision_s(0.5, R, rs) == math.inf and pt.collision_s(0.3, R, rs) == math.inf
    assert pt.collision_ds_s(0.5, R, rs) == -math.inf
    assert pt.collision_s(0.5 + 1e-6, R, rs) > 1e10  # unbounded towards r_s
    s = np.linspace(0.51, 1.99, 50)
    v = pt.collision_potential(s, R, rs)
    assert np.all(np.diff(v) < 0)
    np.testing.assert_allclose(v, [pt.collision_s(x, R, rs) for x in s], rtol=1e-14)
    np.testing.assert_allclose(
        pt.collision_potential_derivative(s, R, rs),
        (pt.collision_potential(s + 1e-7, R, rs) - pt.collision_potential(s - 1e-7, R, rs)) / 2e-7,
        rtol=1e-5,
    )
    assert np.isinf(pt.collision_potential(np.array([0.5, 0.1]), R, rs)).all()
    assert np.isnan(
        pt.collision_pair_potential_grad(np.zeros(2), np.array([0.4, 0.0]), R, rs)
    ).all()


def test_scalar_kernels_compile_and_agree_with_numpy():
    args = (P.r_alpha, P.d_alpha, P.h_alpha, P.a, P.b, P.c)
    jit_psi = numba.njit(pt.psi_alpha_s)
    jit_phi = numba.njit(pt.phi_alpha_s)
    jit_beta = numba.njit(pt.psi_beta_s)
    for z in (1.0, 10.0, 17.0, 30.0):
        assert jit_psi(z, *args) == pytest.approx(float(pt.psi_alpha(z, P)), abs=1e-12)
        assert jit_phi(z, *args) == pytest.approx(float(pt.phi_alpha(z, P)), abs=1e-14)
        assert jit_beta(z / 3, P.d_beta_sigma, P.h_beta) == pytest.approx(
            float(pt.psi_beta(z / 3, P)), abs=1e-12
        )


def test_flocking_params_defaults_pack_and_validation():
    assert (P.r, P.d_beta, P.r_beta) == pytest.approx((8.4, 4.2, 5.04))
    assert P.c2 == pytest.approx(2 * math.sqrt(P.c1))
    v = P.pack()
    assert v.dtype == np.float64 and v.shape == (pt.N_FLOCKING_PARAMS,)
    assert v[pt.P_D_ALPHA] == P.d_alpha and v[pt.P_R_ALPHA] == P.r_alpha
    assert v[pt.P_R] == 8.4 and v[pt.P_C] == 0.0
    for bad in (
        dict(r=0.0),
        dict(r=-1.0),
        dict(d=9.0, r=8.4),
        dict(d=8.4, r=8.4),
        dict(a=6.0),
        dict(a=0.0),
        dict(eps=0.0),
        dict(h_alpha=1.0),
        dict(c1=-1.0),
        dict(d_beta=5.0, r_beta=5.0),
    ):
        with pytest.raises(ValidationError):
            FlockingParams(**bad)
    assert FlockingParams(a=1.0, b=4.0).c == pytest.approx(3 / 4)
