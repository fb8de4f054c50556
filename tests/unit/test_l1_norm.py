"""Tests of the L1 norm against closed forms and independent numerical integrals."""

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.signal

from l1coord.errors import L1CoordError, ParameterTypeError, ValidationError
from l1coord.l1.norm import l1_norm, l1_norm_details
from l1coord.lti import StateSpace, TransferFunction


@pytest.mark.parametrize("a", [0.01, 0.5, 3.0, 250.0])
def test_first_order_lag(a):
    # 1/(s+a): g = e^(-a t) >= 0, norm = 1/a.
    assert l1_norm(TransferFunction([1.0], [1.0, a])) == pytest.approx(1.0 / a, rel=1e-6)


@pytest.mark.parametrize("w", [0.2, 1.0, 40.0])
def test_high_pass_includes_feedthrough(w):
    # s/(s+w) = 1 - w/(s+w): |D| = 1 plus integral of w e^(-w t) = 1.
    assert l1_norm(TransferFunction([1.0, 0.0], [1.0, w])) == pytest.approx(2.0, rel=1e-6)


@pytest.mark.parametrize("zeta", [0.03, 0.2, 0.5, 0.9])
@pytest.mark.parametrize("w", [0.7, 12.0])
def test_underdamped_second_order(zeta, w):
    # Alternating sums of the step-response overshoots: (1+q)/(1-q).
    q = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))
    expected = (1.0 + q) / (1.0 - q)
    got = l1_norm(TransferFunction([w * w], [1.0, 2 * zeta * w, w * w]), rtol=1e-8)
    assert got == pytest.approx(expected, rel=1e-8)
    assert got <= expected * (1 + 1e-12)  # truncation only ever underestimates


def test_rtol_is_met_and_error_bound_is_honest():
    zeta, w = 0.1, 3.0
    q = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))
    expected = (1.0 + q) / (1.0 - q)
    for rtol in (1e-3, 1e-6, 1e-10):
        d = l1_norm_details(TransferFunction([w * w], [1.0, 2 * zeta * w, w * w]), rtol=rtol)
        assert abs(d.norm - expected) <= rtol * expected
        assert d.norm <= expected + 1e-12 <= d.norm + d.error_bound + 1e-12
        assert d.error_bound <= 0.5 * rtol * d.norm


def test_repeated_pole_with_zero_crossing():
    # (1-s)/(s+1)^2: g = (2t - 1) e^(-t), zero at t = 1/2; integral |g| = 4 e^(-1/2) - 1.
    got = l1_norm(TransferFunction([-1.0, 1.0], [1.0, 2.0, 1.0]), rtol=1e-9)
    assert got == pytest.approx(4.0 * math.exp(-0.5) - 1.0, rel=1e-9)
    # 1/(s+1)^2: t e^(-t) >= 0, norm = G(0) = 1.
    got = l1_norm(TransferFunction([1.0], [1.0, 2.0, 1.0]), rtol=1e-9)
    assert got == pytest.approx(1.0, rel=1e-9)


@pytest.mark.parametrize("a", [10.0, 1000.0, 1e5])
def test_stiff_two_exponentials(a):
    # g = e^(-t) - 2 e^(-a t) crosses zero at t* = ln 2 / (a - 1).
    def F(t):
        return (1.0 - math.exp(-t)) - 2.0 / a * (1.0 - math.exp(-a * t))

    t_star = math.log(2.0) / (a - 1.0)
    expected = F(math.inf) - 2.0 * F(t_star)
    sys = StateSpace(np.diag([-1.0, -a]), [[1.0], [1.0]], [[1.0, -2.0]])
    d = l1_norm_details(sys, rtol=1e-9)
    assert d.norm == pytest.approx(expected, rel=1e-9)
    assert d.n_steps < 5000


def test_two_zeros_in_close_succession():
    # g = e^(-t) - 3 e^(-2t) + 2.2 e^(-3t) has zeros at x = e^(-t) roots of 1 - 3x + 2.2x^2
    # with x in (0, 1): both in (0, 1) -> g > 0, < 0, > 0.
    roots = np.roots([2.2, -3.0, 1.0])
    assert np.all((roots > 0) & (roots < 1))
    zeros = np.sort(-np.log(roots))
    coeffs, rates = np.array([1.0, -3.0, 2.2]), np.array([1.0, 2.0, 3.0])

    def F(t):
        return float(np.sum(coeffs / rates * (1.0 - np.exp(-rates * t))))

    z1, z2 = zeros
    expected = abs(F(z1)) + abs(F(z2) - F(z1)) + abs(F(math.inf) - F(z2))
    sys = StateSpace(np.diag(-rates), np.ones((3, 1)), coeffs[None, :])
    assert l1_norm(sys, rtol=1e-9) == pytest.approx(expected, rel=1e-9)
    assert expected > abs(F(math.inf)) * 1.01  # the sign changes matter


def test_mimo_max_row_sum_with_feedthrough():
    # g00 = e^-t (1), g01 = 2 e^-2t (1), g10 = -3 e^-3t (1), g11 = 0.
    A = np.diag([-1.0, -2.0, -3.0])
    B = [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]]
    C = [[1.0, 2.0, 0.0], [0.0, 0.0, -3.0]]
    D = [[0.5, 0.0], [1.0, -0.25]]
    d = l1_norm_details(StateSpace(A, B, C, D), rtol=1e-9)
    np.testing.assert_allclose(d.integrals, [[1.0, 1.0], [1.0, 0.0]], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(d.feedthrough, np.abs(D))
    np.testing.assert_allclose(d.row_sums, [2.5, 2.25], rtol=1e-8)
    assert d.norm == pytest.approx(2.5, rel=1e-8)
    # Not the maximum column sum (3.5) nor the total.
    assert d.norm != pytest.approx(3.5, rel=1e-3)
    # Flip which row is larger through the feed-through.
    D2 = [[0.5, 0.0], [1.0, -2.0]]
    assert l1_norm(StateSpace(A, B, C, D2), rtol=1e-9) == pytest.approx(4.0, rel=1e-8)


def test_scipy_lti_objects_accepted():
    assert l1_norm(scipy.signal.lti([1.0], [1.0, 4.0])) == pytest.approx(0.25, rel=1e-6)
    zpk = scipy.signal.ZerosPolesGain([0.0], [-2.0], 1.0)  # s/(s+2)
    assert l1_norm(zpk) == pytest.approx(2.0, rel=1e-6)
    ss = scipy.signal.StateSpace([[-5.0]], [[1.0]], [[2.0]], [[0.0]])
    assert l1_norm(ss) == pytest.approx(0.4, rel=1e-6)


def test_duck_typed_python_control_state_space():
    class Foreign:  # the attributes python-control's StateSpace exposes
        A = np.array([[-2.0]])
        B = np.array([[1.0]])
        C = np.array([[3.0]])
        D = np.array([[0.0]])
        dt = 0

    assert l1_norm(Foreign()) == pytest.approx(1.5, rel=1e-6)


def test_random_systems_against_dense_quadrature():
    rng = np.random.default_rng(12345)
    for _ in range(3):
        n = 3
        # Stable A with complex poles: rotate a block-diagonal real form.
        sigma = rng.uniform(0.3, 2.0, n)
        A = np.diag(-sigma)
        A[0, 1], A[1, 0] = 2.5, -2.5
        T = rng.normal(size=(n, n)) + 3 * np.eye(n)
        A = T @ A @ np.linalg.inv(T)
        b = rng.normal(size=(n, 1))
        c = rng.normal(size=(1, n))
        t = np.linspace(0.0, 60.0 / sigma.min(), 200_001)
        _, y = scipy.signal.impulse((A, b, c, [[0.0]]), T=t)
        brute = scipy.integrate.simpson(np.abs(y), x=t)
        assert l1_norm(StateSpace(A, b, c), rtol=1e-8) == pytest.approx(brute, rel=2e-5)


def test_l1_norm_bounds_the_frequency_response():
    sys = TransferFunction([1.0, -2.0, 5.0], [1.0, 1.0, 4.0, 2.0])
    norm = l1_norm(sys)
    resp = StateSpace(*scipy.signal.tf2ss(sys.num, sys.den)).frequency_response(
        np.linspace(0.0, 20.0, 2001)
    )
    assert np.max(np.abs(resp)) <= norm * (1 + 1e-6)


def test_zero_system_and_pure_gain():
    assert l1_norm(StateSpace(np.diag([-1.0, -2.0]), np.zeros((2, 1)), [[1.0, 1.0]])) == 0.0
    # A static gain (its dynamics not excited): only the feed-through counts.
    assert l1_norm(StateSpace([[-1.0]], [[0.0, 0.0]], [[1.0]], [[1.5, -2.0]])) == pytest.approx(3.5)


@pytest.mark.parametrize("den", [[1.0, -1.0], [1.0, 0.0], [1.0, 0.0, 4.0]])
def test_unstable_or_marginal_refused_naming_poles(den):
    with pytest.raises(ValidationError, match="pole") as info:
        l1_norm(TransferFunction([1.0], den))
    assert "argument 'system'" in str(info.value)
    assert isinstance(info.value, ValueError)


def test_improper_refused():
    with pytest.raises(ValidationError, match="proper"):
        l1_norm(scipy.signal.lti([1.0, 0.0, 1.0], [1.0, 1.0]))
    with pytest.raises(ValidationError, match="proper"):
        TransferFunction([1.0, 0.0, 1.0], [1.0, 1.0])


def test_bad_arguments_named():
    with pytest.raises(ParameterTypeError, match="'system'"):
        l1_norm("1/(s+1)")
    with pytest.raises(ValidationError, match="'rtol'"):
        l1_norm(TransferFunction([1.0], [1.0, 1.0]), rtol=0.0)
    with pytest.raises(ValidationError, match="'rtol'"):
        l1_norm(TransferFunction([1.0], [1.0, 1.0]), rtol=2.0)
    with pytest.raises(L1CoordError, match="'max_steps'"):
        l1_norm(TransferFunction([1.0], [1.0, 1.0]), max_steps=0)
    with pytest.raises(ValidationError, match="max_steps"):
        # Lightly damped mode far from the origin: too much work for the limit.
        l1_norm(TransferFunction([1.0], [1.0, 2e-4, 1e4]), max_steps=10_000)
    with pytest.raises(ParameterTypeError, match="continuous"):
        l1_norm(scipy.signal.dlti([1.0], [1.0, 0.5]))
