"""Margins of linear loops against closed forms and python-control, and the
simulated delay margin against the analytic one."""

import math
import warnings

import numpy as np
import pytest

from l1coord.analysis import (
    DelayCriterion,
    controller_state_space,
    equilibrium_input,
    equivalent_linear,
    linearize,
    loop_at_a_time_margins,
    loop_margins,
    margins,
    simulated_delay_margin,
)
from l1coord.errors import L1CoordError, ValidationError
from l1coord.filters import LowPassFilter
from l1coord.l1 import L1OutputFeedback, nominal_output_feedback
from l1coord.lti import StateSpace
from l1coord.models import Ch2MimoPlant, LinearPlant
from l1coord.references import Constant
from l1coord.scenarios import make
from l1coord.scenarios.ch2 import build_ch2
from l1coord.sim import simulate


def _static(K):
    return StateSpace(np.zeros((0, 0)), None, None, np.atleast_2d(K))


def _closed_form(a, K):
    wc = math.sqrt(K * K - a * a)
    return wc, (math.pi - math.atan(wc / a)) / wc


@pytest.mark.parametrize("a, K", [(1.0, 2.0), (0.5, 10.0), (3.0, 3.5)])
def test_first_order_loop_margin_is_the_closed_form(a, K):
    m = loop_margins(StateSpace([[-a]], [[1.0]], [[1.0]]), _static(-K))
    wc, tau = _closed_form(a, K)
    assert m.stable
    assert m.crossover_frequency == pytest.approx(wc, rel=1e-9)
    assert m.delay_margin == pytest.approx(tau, rel=1e-9)
    assert m.phase_margin / m.crossover_frequency == pytest.approx(m.delay_margin)
    assert math.isinf(m.gain_margin)


def test_gain_margin_of_a_third_order_lag():
    # L = K / (s + 1)^3: phase -pi at w = sqrt(3), |L| = K / 8 there
    K = 4.0
    P = StateSpace(
        [[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -1.0]],
        [[0.0], [0.0], [1.0]],
        [[1.0, 0.0, 0.0]],
    )
    m = loop_margins(P, _static(-K))
    assert m.phase_crossover_frequency == pytest.approx(math.sqrt(3.0), rel=1e-9)
    assert m.gain_margin == pytest.approx(8.0 / K, rel=1e-9)


def test_unstable_closed_loop_has_zero_delay_margin():
    m = loop_margins(StateSpace([[1.0]], [[1.0]], [[1.0]]), _static(-0.5))
    assert not m.stable and m.delay_margin == 0.0


def _ch2_design(k=80.0):
    return L1OutputFeedback(
        A_m=-100 * np.eye(2), B_m=np.diag([1.0, 5.0]), W=-np.eye(2), k=k, T_s=1e-5
    )


def test_equivalent_linear_controller_is_the_printed_pi_law():
    # u = B_m^-1 [k_g r + (k/s) k_g r - k y + (k A_m / s) y]: from y, -B_m^-1 k (1 - a_m/s)
    K = controller_state_space(_ch2_design())
    for w in (0.3, 7.0, 250.0):
        G = K.frequency_response([w])[0]
        expect = -np.diag([1.0, 0.2]) * 80.0 * (1.0 + 100.0 / (1j * w))
        np.testing.assert_allclose(G, expect, rtol=1e-12)


def test_margins_agree_with_python_control():
    import control

    P = linearize(Ch2MimoPlant(), np.zeros(4), [-1.0 / 60.0, 0.0])
    K = controller_state_space(_ch2_design())
    ours = loop_at_a_time_margins(P, K)
    for i, m in enumerate(ours):
        # channel i alone: the design and the plant are decoupled from y to u
        Pi = control.ss(P.A, P.B[:, [i]], P.C[[i], :], 0.0)
        Ki = control.ss(K.A[[i]][:, [i]], K.B[[i]][:, [i]], K.C[[i]][:, [i]], K.D[[i]][:, [i]])
        with warnings.catch_warnings():  # python-control evaluates the integrators at w = 0
            warnings.simplefilter("ignore", RuntimeWarning)
            gm, pm, wg, wp = control.margin(-Ki * Pi)
        assert m.crossover_frequency == pytest.approx(wp, rel=1e-6)
        assert math.degrees(m.phase_margin) == pytest.approx(pm, rel=1e-6)
    uniform = loop_margins(P, K)
    assert uniform.delay_margin == pytest.approx(min(m.delay_margin for m in ours), rel=1e-9)


def test_integrator_channel_closed_form():
    # channel 2 of the equivalent L1 loop: L = 0.3 k / 5 (s + 100) / s^2
    c = 0.06 * 80.0
    w2 = (c * c + math.sqrt(c**4 + 4 * c * c * 1e4)) / 2
    wc = math.sqrt(w2)
    tau = math.atan(wc / 100.0) / wc
    P = StateSpace([[0.0]], [[0.3]], [[1.0]])
    # z' = -100 y, u = (80 / 5) (z - y)
    K = StateSpace([[0.0]], [[-100.0]], [[16.0]], [[-16.0]])
    m = loop_margins(P, K)
    assert m.crossover_frequency == pytest.approx(wc, rel=1e-9)
    assert m.delay_margin == pytest.approx(tau, rel=1e-9)


def test_simulated_margin_equals_the_closed_form_within_5_percent():
    a, K = 1.0, 2.0
    case = (
        LinearPlant(A=[[-a]], B=[[1.0]], x0=[1.0]),
        nominal_output_feedback([[-K]], [[1.0]], k_g=[[0.0]], T_s=1e-3),
        Constant([0.0]),
    )
    res = simulated_delay_margin(
        case,
        t_final=40.0,
        tau_max=3.0,
        h=1e-3,
        method="exact",
        criterion=DelayCriterion(tolerance=1e-3, target="zero"),
        rel_tol=1e-3,
    )
    _, tau = _closed_form(a, K)
    assert res.bracketed and res.passes_without_delay
    assert res.margin <= res.upper
    assert abs(res.margin / tau - 1.0) < 0.05
    # the tracking rule asks for the stated accuracy within the horizon: a smaller margin
    strict = simulated_delay_margin(
        case,
        t_final=40.0,
        tau_max=3.0,
        h=1e-3,
        method="exact",
        criterion=DelayCriterion(tolerance=0.05, target="zero", rule="tracking"),
        rel_tol=1e-2,
    )
    assert strict.margin < res.margin


def test_nominal_ch2_design_simulated_margin_within_10_percent_of_its_linearisation():
    values = dict(make("ch2-mimo", amplitude=0.0).values)
    plant, _, ref = build_ch2(values)
    nom = nominal_output_feedback(
        -100 * np.eye(2),
        np.diag([6.0, 0.3]),
        A_nom=np.diag([-0.5, 0.0]),
        d_nom=[0.1, 0.0],
        T_s=1e-4,
    )
    x_op = np.zeros(4)
    u_op, _ = equilibrium_input(plant, nom, x_op)
    lin = linearize(plant, x_op, u_op, t=10.0)  # the e^(-3t) disturbance has died out
    analytic = loop_margins(lin, controller_state_space(nom))
    assert analytic.delay_margin == pytest.approx(math.pi / 200.0, rel=1e-6)  # integrator
    res = simulated_delay_margin(
        (plant, nom, ref),
        t_final=3.0,
        tau_max=0.05,
        h=1e-4,
        criterion=DelayCriterion(tolerance=1e-3, target="zero"),
        rel_tol=5e-3,
    )
    assert abs(res.margin / analytic.delay_margin - 1.0) < 0.10


def test_l1_at_small_T_s_is_its_equivalent_linear_controller():
    diffs = []
    for T_s in (1e-4, 1e-5):
        plant, ctrl, ref = build_ch2(dict(make("ch2-mimo", T_s=T_s).values))
        a = simulate(plant, ctrl, ref, t_final=4.0, record_every=10)
        b = simulate(plant, equivalent_linear(ctrl), ref, t_final=4.0, record_every=10)
        after = a.time >= 2.0
        diffs.append(np.abs(a["y"][after] - b["y"][after]).max())
    assert diffs[1] < 2e-3  # about 1e-3 at T_s = 1e-5
    assert diffs[0] > 5 * diffs[1]  # and the gap closes with T_s


def test_equivalent_linear_refuses_a_custom_filter():
    filt = LowPassFilter(StateSpace(-20 * np.eye(2), 20 * np.eye(2), np.eye(2)))
    ctrl = L1OutputFeedback(
        A_m=-100 * np.eye(2), B_m=np.eye(2), W=-np.eye(2), k=80.0, T_s=1e-4, filter=filt
    )
    with pytest.raises(ValidationError, match="filter"):
        equivalent_linear(ctrl)


@pytest.mark.parametrize("kw", [dict(tolerance=-1.0), dict(rule="fast"), dict(window=0.0)])
def test_bad_criterion_is_refused(kw):
    with pytest.raises(L1CoordError):
        DelayCriterion(**kw)


def test_margins_refuse_a_non_square_loop():
    with pytest.raises(L1CoordError, match="L"):
        margins(StateSpace([[-1.0]], [[1.0, 1.0]], [[1.0]]))
