"""Chapter 3: canonical transformation, time-varying gain and disturbance cancellation."""

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
import sympy as sp

from l1coord.errors import L1CoordError, ParameterTypeError, ShapeError, ValidationError
from l1coord.ltv import (
    DesiredPolynomial,
    LTVDesign,
    LTVPlant,
    NumericalDifferentiation,
    controllability_indices,
    frozen_time_gain,
    simulate_reference,
    tabulate,
)
from l1coord.ltv import examples as ex

t = sp.Symbol("t", real=True)
# standard 8th-order central first-derivative weights (offsets -4..4)
FD8 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
GRID = np.linspace(0.0, 10.0, 41)


def fd_derivative(func, times, h=1e-2):
    return sum(w * func(times + k * h) for w, k in zip(FD8, range(-4, 5))) / h


@pytest.fixture(scope="module")
def examples():
    out = {}
    for make in (ex.two_state, ex.three_state, ex.two_input):
        e = make()
        out[e.name] = (e, e.design(check_points=101))
    return out


def closed_loop_error(design, times):
    data = design.evaluate(times)
    T_dot = fd_derivative(lambda s: design.transformation(s), times)
    A_cl = data.A - data.B @ data.K
    M = (data.T @ A_cl + T_dot) @ data.T_inv
    C = design.closed_loop_matrix()
    return np.abs(M - C).max() / max(np.linalg.norm(C), np.abs(M).max())


@pytest.mark.parametrize("name", ["two_state", "three_state", "two_input"])
def test_transformed_closed_loop_is_block_companion_symbolic(examples, name):
    _, design = examples[name]
    # T' by independent finite differences of T (error ~1e-12), not from the jets
    assert closed_loop_error(design, GRID) < 1e-9


@pytest.mark.parametrize("name", ["two_state", "three_state"])
def test_T_b_is_last_unit_vector(examples, name):
    e, design = examples[name]
    data = design.evaluate(GRID)
    n = e.plant.n_states
    TB = data.T @ data.B
    assert np.allclose(TB[:, :, 0], np.eye(n)[-1], atol=1e-12)


def test_mimo_block_structure(examples):
    e, design = examples["two_input"]
    assert design.indices == (2, 1)
    data = design.evaluate(GRID)
    TB = data.T @ data.B
    rows = design.input_rows()
    other = np.setdiff1d(np.arange(3), rows)
    assert np.abs(TB[:, other]).max() < 1e-12 * np.abs(TB).max()
    assert np.all(np.abs(np.linalg.det(data.Gamma)) > 1e-3)
    # (T A + T') T^-1 has the shift structure in the rows where no input enters
    T_dot = fd_derivative(lambda s: design.transformation(s), GRID)
    M = (data.T @ data.A + T_dot) @ data.T_inv
    assert np.allclose(M[:, 0], np.eye(3)[1], atol=1e-9)  # z_(1,1)' = z_(1,2)


def test_numerical_path_against_stated_accuracy(examples):
    e, design = examples["three_state"]
    p = e.plant
    for diff, tol in (
        (NumericalDifferentiation("cauchy", step=0.5, points=32), 1e-9),
        (NumericalDifferentiation("central", step=0.05, accuracy=8), 1e-6),
    ):
        num = LTVPlant.from_callables(p.A, p.B, p.d, differentiation=diff)
        d_num = LTVDesign(num, e.polynomials, horizon=e.horizon, check_points=21)
        K, K_ref = d_num.gain(GRID), design.gain(GRID)
        assert np.abs(K - K_ref).max() < tol * np.abs(K_ref).max()
        assert closed_loop_error(d_num, GRID) < tol


def test_numerical_derivatives_of_a_known_function():
    f = lambda s: np.array([[np.sin(2 * s)]])  # noqa: E731
    times = np.array([0.3, 1.7])
    exact = np.array([[2**k * math.sin(2 * s + k * math.pi / 2) for s in times] for k in range(6)])
    for diff, tol in (
        (NumericalDifferentiation("cauchy", step=0.5, points=32), 1e-10),
        (NumericalDifferentiation("central", step=0.05, accuracy=8), 1e-5),
    ):
        got = diff.derivatives("A", f, (1, 1), times, 5)[..., 0, 0]
        assert np.abs(got - exact).max() < tol * 32
    central = NumericalDifferentiation("central", step=0.05, accuracy=8)
    # rounding factor grows with the order (the accuracy degrades)
    factors = [central.rounding_factor(k) for k in range(1, 6)]
    assert all(a < b for a, b in zip(factors, factors[1:]))


def test_lti_gain_equals_scipy_and_ackermann():
    A0 = np.array([[0.2, 1.0, 0.0], [0.0, -0.3, 1.0], [1.0, 2.0, 0.5]])
    b0 = np.array([[0.0], [0.5], [1.0]])
    roots = [-1.0, -2.0, -3.0]
    plant = LTVPlant.from_sympy(sp.Matrix(A0), sp.Matrix(b0), t=t)
    design = LTVDesign(
        plant, DesiredPolynomial.from_roots(roots), horizon=(0.0, 1.0), check_points=5
    )
    K = design.gain([0.0, 0.7])
    K_scipy = scipy.signal.place_poles(A0, b0, roots).gain_matrix
    ctrb = np.hstack([np.linalg.matrix_power(A0, k) @ b0 for k in range(3)])
    pA = (A0 + np.eye(3)) @ (A0 + 2 * np.eye(3)) @ (A0 + 3 * np.eye(3))
    K_ack = np.linalg.inv(ctrb)[-1] @ pA
    assert np.allclose(K[0], K_scipy, rtol=1e-9, atol=1e-9)
    assert np.allclose(K[1], K_ack, rtol=1e-9, atol=1e-9)
    assert np.allclose(frozen_time_gain(plant, design.polynomials, [0.0])[0], K_scipy)


def test_mimo_lti_assigns_all_eigenvalues():
    e = ex.two_input(omega=0.0)
    design = e.design(check_points=5)
    data = design.evaluate([0.0])
    eig = np.sort_complex(np.linalg.eigvals(data.A[0] - data.B[0] @ data.K[0]))
    assert np.allclose(eig, [-4.0, -3.0, -2.0], atol=1e-8)


def test_state_decays_at_assigned_rate():
    e = ex.three_state(disturbance=False)
    design = e.design(check_points=101)
    table = tabulate(design, np.linspace(0, 8, 4001), disturbance="ignore")
    te = np.linspace(0.0, 8.0, 161)
    res = simulate_reference(e.plant, table, e.x0, (0.0, 8.0), t_eval=te)
    data = design.evaluate(te)
    C = design.closed_loop_matrix()
    z0 = data.T[0] @ e.x0
    closed = np.array([Ti @ scipy.linalg.expm(C * s) @ z0 for Ti, s in zip(data.T_inv, te)])
    assert np.abs(res.x - closed).max() < 1e-7 * np.abs(e.x0).max()
    # envelope: the slowest desired eigenvalue (-2) sets the decay of log|x|
    late = te > 3.0
    slope = np.polyfit(te[late], np.log(np.linalg.norm(res.x[late], axis=1)), 1)[0]
    assert -2.3 < slope < -1.7


@pytest.mark.parametrize("name", ["two_state", "three_state", "two_input"])
def test_cancellation_leaves_companion_dynamics(examples, name):
    e, design = examples[name]
    te = np.linspace(0.0, 6.0, 61)
    table = tabulate(design, np.linspace(0, 6, 3001), disturbance="cancel")
    res = simulate_reference(e.plant, table, e.x0, (0.0, 6.0), t_eval=te)
    xi = design.canonical_state(te, res.x)
    C = design.closed_loop_matrix()
    pred = np.array([scipy.linalg.expm(C * s) @ xi[0] for s in te])
    assert np.abs(xi - pred).max() < 1e-7 * np.abs(xi[0]).max()
    # without the cancellation term the disturbance drives xi away from companion dynamics
    bare = simulate_reference(
        e.plant, tabulate(design, table.times, disturbance="ignore"), e.x0, (0.0, 6.0), t_eval=te
    )
    xi_b = design.canonical_state(te, bare.x)
    pred_b = np.array([scipy.linalg.expm(C * s) @ xi_b[0] for s in te])
    assert np.abs(xi_b - pred_b).max() > 1e-2
    assert np.all(np.isfinite(res.x)) and np.abs(res.x).max() < 10.0


def test_control_law_matches_table(examples):
    e, design = examples["two_state"]
    x = np.array([0.3, -0.2])
    u = design.control(1.25, x)
    data = design.evaluate([1.25])
    dd = e.plant.derivatives("d", [1.25], design.max_index - 1)[:, 0, :, 0]
    expected = -data.K[0] @ x - np.einsum("aij,aj->i", data.G[:, 0], dd)
    assert np.allclose(u, expected)
    assert np.allclose(design.control(1.25, x, cancel_disturbance=False), -data.K[0] @ x)


def test_frozen_time_design_unstable_ltv_design_stable():
    e = ex.markus_yamabe()
    times = np.linspace(0.0, 10.0, 2001)
    K_frozen = frozen_time_gain(e.plant, e.polynomials, times)
    # Cayley-Hamilton: p(A(t)) = 0, so Ackermann's frozen-time gain vanishes
    assert np.abs(K_frozen).max() < 1e-12
    from l1coord.ltv import frozen_time_table

    te = np.linspace(0.0, 10.0, 101)
    frozen = simulate_reference(
        e.plant, frozen_time_table(e.plant, e.polynomials, times), e.x0, (0.0, 10.0), t_eval=te
    )
    closed = np.exp(te / 2)[:, None] * np.column_stack([np.cos(te), -np.sin(te)])
    assert np.allclose(frozen.x, closed, rtol=1e-7, atol=1e-7)
    # every frozen-time closed loop is Hurwitz, yet the state grows like e^(t/2)
    A = e.plant.values("A", times)
    assert np.all(np.linalg.eigvals(A).real < 0)
    design = e.design(check_points=201)
    ltv = simulate_reference(
        e.plant, tabulate(design, times, disturbance="ignore"), e.x0, (0.0, 10.0), t_eval=te
    )
    assert np.linalg.norm(ltv.x[-1]) < 0.5 and np.linalg.norm(frozen.x[-1]) > 100


# ---------------------------------------------------------------- bad inputs
def test_uncontrollable_at_a_time_reports_time_and_singular_value():
    plant = LTVPlant.from_sympy([[0, 1], [-1, 0]], [0, t - 1], t=t)
    with pytest.raises(ValidationError, match=r"t=1\.0.*smallest singular value"):
        LTVDesign(plant, DesiredPolynomial([1.0, 3.0, 2.0]), horizon=(0.0, 2.0), check_points=401)
    plant2 = LTVPlant.from_sympy([[0, t - 1], [0, 1]], [0, 1], t=t)
    with pytest.raises(ValidationError, match=r"t=1\.0.*singular value"):
        LTVDesign(plant2, DesiredPolynomial([1.0, 3.0, 2.0]), horizon=(0.0, 2.0), check_points=401)


def test_changing_controllability_indices_are_refused():
    A = [[0, 1, 0], [0, 0, 1], [1, 0, 0]]
    plant = LTVPlant.from_sympy(A, [[0, 0], [1, 0], [0, t - 1]], t=t)
    with pytest.raises(ValidationError, match="fixed over the horizon"):
        controllability_indices(plant, np.linspace(0.0, 2.0, 401))


def test_bad_polynomials_refused():
    with pytest.raises(ValidationError, match="Hurwitz"):
        DesiredPolynomial([1.0, -1.0, 2.0])
    with pytest.raises(ValidationError, match="Hurwitz"):
        DesiredPolynomial.from_roots([-1.0, 0.0])
    with pytest.raises(ValidationError, match="monic"):
        DesiredPolynomial([2.0, 3.0, 1.0])
    with pytest.raises(ValidationError, match="conjugate"):
        DesiredPolynomial.from_roots([-1 + 1j, -2.0])
    e = ex.two_state()
    with pytest.raises(ShapeError, match="degrees"):
        LTVDesign(e.plant, DesiredPolynomial([1.0, 1.0]), horizon=(0.0, 1.0))
    with pytest.raises(ShapeError, match="one per input"):
        LTVDesign(e.plant, [e.polynomials[0]] * 2, horizon=(0.0, 1.0))
    with pytest.raises(ParameterTypeError):
        LTVDesign(e.plant, [1.0, 3.0, 2.0], horizon=(0.0, 1.0))


def test_inconsistent_shapes_and_non_smooth_data_refused():
    with pytest.raises(ShapeError):
        LTVPlant.from_sympy([[0, 1], [1, 0]], [0, 1, 2], t=t)
    with pytest.raises(ShapeError):
        LTVPlant.from_sympy([[0, 1, 0], [1, 0, 0]], [0, 1], t=t)
    with pytest.raises(ShapeError):
        LTVPlant.from_sympy([[0, 1], [1, 0]], [0, 1], [0, 1, 0], t=t)
    with pytest.raises(ShapeError):
        LTVPlant.from_callables(
            lambda s: np.eye(2), lambda s: np.ones(3), differentiation=NumericalDifferentiation()
        )
    for bad in (
        sp.Abs(sp.sin(t)),
        sp.Heaviside(t - 1),
        sp.sign(t),
        sp.Max(t, 1),
        sp.Piecewise((t, t < 1), (1, True)),
    ):
        with pytest.raises(ValidationError, match="smooth"):
            LTVPlant.from_sympy([[0, 1], [bad, 0]], [0, 1], t=t)
    a = sp.Symbol("a")
    with pytest.raises(ValidationError, match="free symbols"):
        LTVPlant.from_sympy([[0, 1], [a, 0]], [0, 1], t=t)
    with pytest.raises(ValidationError, match="differentiation"):
        LTVPlant(A=lambda s: np.eye(2), B=lambda s: np.ones(2))
    with pytest.raises(ValidationError):
        NumericalDifferentiation("forward")
    with pytest.raises(ValidationError):
        NumericalDifferentiation("central", accuracy=3)
    plant = LTVPlant.from_sympy([[0, 1], [sp.sqrt(t), 0]], [0, 1], t=t)
    with pytest.raises(ValidationError, match="non-finite derivative"):
        plant.derivatives("A", [0.0, 1.0], 2)


def test_cauchy_path_needs_complex_callables():
    import math as m

    plant = LTVPlant.from_callables(
        lambda s: np.array([[0.0, 1.0], [m.sin(s), 0.0]]),
        lambda s: np.array([0.0, 1.0]),
        differentiation=NumericalDifferentiation("cauchy", step=0.5, points=16),
    )
    with pytest.raises(ParameterTypeError, match="complex"):
        plant.derivatives("A", [0.0], 2)
    assert issubclass(ParameterTypeError, L1CoordError)
