"""python-control and SciPy systems wherever l1coord accepts an LTI system.

Oracles: closed-form L1 norms of first-order entries, python-control's own evaluation of
its transfer functions, and the same computation done on l1coord's own objects.
"""

import control
import numpy as np
import pytest
import scipy.signal

from l1coord.errors import ParameterTypeError, ValidationError
from l1coord.filters import LowPassFilter, chapter2_filter
from l1coord.l1 import (
    L1ProjectionStateFeedback,
    L1StateFeedback,
    ProjectionBound,
    check_filter_requirements,
    l1_norm,
)
from l1coord.l1.design import first_order_filter, l1_stability_lambda, min_filter_bandwidth
from l1coord.l1.norm import l1_norm_details
from l1coord.lti import StateSpace, TransferFunction, as_state_space

S_POINTS = np.array([0.3j, 1.0 + 2.0j, 7.0j, -0.5 + 10.0j])


def _eval(ss: StateSpace, s: complex) -> np.ndarray:
    return ss.C @ np.linalg.solve(s * np.eye(ss.n_states) - ss.A, ss.B) + ss.D


def _mimo_tf():
    """[[1/(s+2), (2s+1)/(s^2+3s+2)], [s/(s+4), 3/(s+5)]]."""
    return control.tf(
        [[[1.0], [2.0, 1.0]], [[1.0, 0.0], [3.0]]],
        [[[1.0, 2.0], [1.0, 3.0, 2.0]], [[1.0, 4.0], [1.0, 5.0]]],
    )


DISCRETE = [
    pytest.param(lambda: control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1), id="ss-dt0.1"),
    pytest.param(lambda: control.tf([1.0], [1.0, -0.5], dt=True), id="tf-dtTrue"),
    pytest.param(
        lambda: control.tf(
            [[[1.0], [0.0]], [[0.0], [1.0]]], [[[1.0, 0.5], [1.0]], [[1.0], [1.0, 0.5]]], dt=0.01
        ),
        id="tf-mimo-dt0.01",
    ),
]


# -- conversion -------------------------------------------------------------------------
def test_siso_tf_and_ss_convert_exactly():
    G = control.tf([2.0, 1.0], [1.0, 3.0, 2.0])
    ss = as_state_space(G)
    for s in S_POINTS:
        assert _eval(ss, s)[0, 0] == pytest.approx(complex(G(s)), rel=1e-12)
    H = control.ss([[-1.0, 2.0], [0.0, -3.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.5]])
    ours = StateSpace.from_control(H)
    np.testing.assert_array_equal(ours.A, H.A)
    np.testing.assert_array_equal(ours.D, H.D)


def test_mimo_tf_realised_entry_by_entry():
    G = _mimo_tf()
    ss = as_state_space(G)
    assert (ss.n_outputs, ss.n_inputs) == (2, 2)
    assert ss.n_states == 1 + 2 + 1 + 1  # sum of the denominators' degrees
    for s in S_POINTS:
        np.testing.assert_allclose(_eval(ss, s), G(s), rtol=1e-12)
    assert sorted(np.round(ss.poles().real, 9)) == [-5.0, -4.0, -2.0, -2.0, -1.0]


def test_mimo_ss_and_static_gain():
    rng = np.random.default_rng(4)
    A = np.diag([-1.0, -2.0, -3.0]) + 0.1 * rng.normal(size=(3, 3))
    H = control.ss(A, rng.normal(size=(3, 2)), rng.normal(size=(2, 3)), np.zeros((2, 2)))
    ss = as_state_space(H)
    for s in S_POINTS:
        np.testing.assert_allclose(_eval(ss, s), H(s), rtol=1e-12)
    gain = as_state_space(control.ss([], [], [], [[1.0, -2.0]]))  # static gain, dt=None
    assert gain.n_states == 0 and gain.D.tolist() == [[1.0, -2.0]]


def test_round_trips_through_control_and_scipy():
    ours = StateSpace(
        [[-1.0, 2.0], [-2.0, -1.0]], [[1.0, 0.0], [0.0, 1.0]], [[1.0, 1.0]], [[0.0, 0.25]]
    )
    to_c = ours.to_control()
    assert isinstance(to_c, control.StateSpace) and to_c.dt == 0
    to_s = ours.to_scipy()
    assert isinstance(to_s, scipy.signal.StateSpace) and to_s.dt is None
    for back in (StateSpace.from_control(to_c), StateSpace.from_scipy(to_s)):
        for key in "ABCD":
            np.testing.assert_array_equal(getattr(back, key), getattr(ours, key))
    for s in S_POINTS:
        np.testing.assert_allclose(to_c(s), _eval(ours, s), rtol=1e-13)
    # copies, not views of our read-only arrays
    to_s.A[0, 0] = 5.0
    assert ours.A[0, 0] == -1.0


def test_transfer_function_to_control_and_scipy():
    tf = TransferFunction([1.0, -2.0, 5.0], [1.0, 1.0, 4.0, 2.0])
    c, sp = tf.to_control(), tf.to_scipy()
    assert c.dt == 0 and isinstance(sp, scipy.signal.TransferFunction)
    for s in S_POINTS:
        exact = np.polyval(tf.num, s) / np.polyval(tf.den, s)
        assert complex(c(s)) == pytest.approx(exact, rel=1e-13)
    np.testing.assert_allclose(sp.num, tf.num)
    np.testing.assert_allclose(sp.den, tf.den)
    # a constant transfer function is a pure gain with no state (no spurious pole at 0)
    assert TransferFunction([3.0], [2.0]).to_state_space().n_states == 0
    assert l1_norm(TransferFunction([3.0], [2.0])) == 1.5


def test_from_methods_refuse_other_kinds():
    with pytest.raises(ParameterTypeError, match="python-control"):
        StateSpace.from_control(scipy.signal.lti([1.0], [1.0, 1.0]))
    with pytest.raises(ParameterTypeError, match="scipy.signal.lti"):
        StateSpace.from_scipy(control.tf([1.0], [1.0, 1.0]))


def test_improper_control_tf_refused_naming_the_entry():
    with pytest.raises(ValidationError, match="proper") as info:
        as_state_space(control.tf([1.0, 0.0, 1.0], [1.0, 1.0]))
    assert "argument 'system'" in str(info.value)
    G = control.tf([[[1.0], [1.0, 0.0, 0.0]]], [[[1.0, 1.0], [1.0, 1.0]]])
    with pytest.raises(ValidationError, match=r"'system\[0, 1\]'.*numerator degree 2"):
        l1_norm(G)


# -- the L1 norm ---------------------------------------------------------------------------
def test_l1_norm_of_control_systems_against_closed_forms():
    assert l1_norm(control.tf([1.0], [1.0, 2.0])) == pytest.approx(0.5, rel=1e-6)
    assert l1_norm(control.ss([[-5.0]], [[1.0]], [[2.0]], [[0.0]])) == pytest.approx(0.4, rel=1e-6)
    # Entries of _mimo_tf: 1/(s+2) -> 1/2.  (2s+1)/((s+1)(s+2)) = -1/(s+1) + 3/(s+2) has
    # g(t) = 3e^-2t - e^-t, positive before t = ln 3 and negative after: 2/3 + 1/6 = 5/6.
    # s/(s+4) = 1 - 4/(s+4) -> |D| + 1 = 2.  3/(s+5) -> 3/5.
    d = l1_norm_details(_mimo_tf(), rtol=1e-9)
    np.testing.assert_allclose(d.integrals, [[0.5, 5.0 / 6.0], [1.0, 0.6]], rtol=1e-8)
    np.testing.assert_allclose(d.feedthrough, [[0.0, 0.0], [1.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(d.row_sums, [0.5 + 5.0 / 6.0, 2.6], rtol=1e-8)
    assert l1_norm(_mimo_tf(), rtol=1e-9) == pytest.approx(2.6, rel=1e-8)


def test_l1_norm_same_for_every_form_of_one_system():
    G = control.tf([1.0, -2.0, 5.0], [1.0, 1.0, 4.0, 2.0])
    ours = TransferFunction([1.0, -2.0, 5.0], [1.0, 1.0, 4.0, 2.0])
    ref = l1_norm(ours, rtol=1e-9)
    for form in (
        G,
        control.ss(G),
        scipy.signal.lti([1.0, -2.0, 5.0], [1.0, 1.0, 4.0, 2.0]),
        ours.to_state_space().to_control(),
        ours.to_state_space().to_scipy(),
    ):
        assert l1_norm(form, rtol=1e-9) == pytest.approx(ref, rel=1e-8)


# -- discrete time is refused everywhere ------------------------------------------------------
@pytest.mark.parametrize("make", DISCRETE)
def test_discrete_time_refused_by_every_consumer(make):
    def state_feedback(D):
        return L1StateFeedback(
            A_m=[[-1.0, 0.0], [0.0, -2.0]],
            B_m=[[1.0], [1.0]],
            C=[[1.0, 0.0]],
            K=10.0,
            T_s=1e-3,
            D=D,
            unmatched="none",
        )

    def projection(D):
        return L1ProjectionStateFeedback(
            A_m=[[0.0, 1.0], [-25.0, -10.0]],
            b=[0.0, 1.0],
            c=[1.0, 0.0],
            k=60.0,
            Gamma=1e4,
            theta_bound=ProjectionBound(40.0),
            sigma_bound=ProjectionBound(5.0),
            omega_range=(0.5, 1.5),
            D=D,
        )

    consumers = [
        l1_norm,
        as_state_space,
        LowPassFilter,
        StateSpace.from_control,
        lambda D: l1_stability_lambda([[-1.0]], [1.0], D, 0.5),
        lambda D: check_filter_requirements(10.0, D, (0.5, 2.0)),
        state_feedback,
        projection,
    ]
    for consume in consumers:
        with pytest.raises(ParameterTypeError, match="continuous-time") as info:
            consume(make())
        assert "dt=" in str(info.value), consume


# -- filters, design checks, state feedback -----------------------------------------------
def test_low_pass_filter_from_control():
    filt = LowPassFilter(control.tf([10.0], [1.0, 10.0]))
    assert filt.size == 1 and filt.dc_gain()[0, 0] == pytest.approx(1.0)
    mimo = chapter2_filter(20.0, -np.eye(2))
    from_c = LowPassFilter(mimo.system.to_control())
    t = np.linspace(0.0, 0.5, 6)
    np.testing.assert_allclose(from_c.step_response(t), mimo.step_response(t), atol=1e-14)
    diag = control.tf(
        [[[20.0], [0.0]], [[0.0], [20.0]]], [[[1.0, 20.0], [1.0]], [[1.0], [1.0, 20.0]]]
    )
    np.testing.assert_allclose(
        LowPassFilter(diag).step_response(t), mimo.step_response(t), atol=1e-12
    )
    with pytest.raises(ValidationError, match="unit DC gain"):
        LowPassFilter(control.tf([5.0], [1.0, 10.0]))


def test_design_checks_accept_control_filters():
    A_m, b = [[0.0, 1.0], [-2.0, -3.0]], [0.0, 1.0]
    ours = l1_stability_lambda(A_m, b, first_order_filter(40.0), 2.0)
    for filt in (
        control.tf([40.0], [1.0, 40.0]),
        control.ss([[-40.0]], [[40.0]], [[1.0]], 0),
        scipy.signal.lti([40.0], [1.0, 40.0]),
    ):
        chk = l1_stability_lambda(A_m, b, filt, 2.0)
        assert chk.g_norm == pytest.approx(ours.g_norm, rel=1e-9)
        assert chk.satisfied == ours.satisfied
    search = min_filter_bandwidth(A_m, b, 2.0, filter_factory=lambda k: control.tf([k], [1.0, k]))
    assert search.found
    assert search.bandwidth == pytest.approx(min_filter_bandwidth(A_m, b, 2.0).bandwidth)
    with pytest.raises(ValidationError, match="'filter'.*strictly proper"):
        l1_stability_lambda(A_m, b, control.tf([1.0, 40.0], [1.0, 40.0]), 2.0)


def test_state_feedback_accepts_control_D():
    integrators = control.tf(
        [[[1.0], [0.0]], [[0.0], [1.0]]], [[[1.0, 0.0], [1.0]], [[1.0], [1.0, 0.0]]]
    )
    ours = StateSpace(np.zeros((2, 2)), np.eye(2), np.eye(2))
    K = [[10.0, 1.0], [0.0, 8.0]]
    a = check_filter_requirements(K, integrators, (0.5, 2.0), n_grid=11)
    b = check_filter_requirements(K, ours, (0.5, 2.0), n_grid=11)
    assert a.max_pole_real == pytest.approx(b.max_pole_real, rel=1e-12)
    assert a.max_dc_error == pytest.approx(b.max_dc_error, abs=1e-12)
    kw = dict(
        A_m=[[-1.0, 0.0], [0.0, -2.0]],
        B_m=[[1.0], [1.0]],
        C=[[1.0, 0.0]],
        K=10.0,
        T_s=1e-3,
        unmatched="none",
    )
    default = L1StateFeedback(**kw)
    given = L1StateFeedback(**kw, D=control.tf([1.0], [1.0, 0.0]))
    np.testing.assert_allclose(
        given.filter_system().frequency_response([0.1, 1.0, 10.0]),
        default.filter_system().frequency_response([0.1, 1.0, 10.0]),
        rtol=1e-12,
    )
    proj = dict(
        A_m=[[0.0, 1.0], [-25.0, -10.0]],
        b=[0.0, 1.0],
        c=[1.0, 0.0],
        k=60.0,
        Gamma=1e4,
        theta_bound=ProjectionBound(40.0),
        sigma_bound=ProjectionBound(5.0),
        omega_range=(0.5, 1.5),
    )
    a = L1ProjectionStateFeedback(**proj)
    b = L1ProjectionStateFeedback(**proj, D=control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]]))
    np.testing.assert_array_equal(a.pack(1e-4), b.pack(1e-4))
