"""Delay margin of the framework's tracking loops by simulation, against the closed form.

Agent ``q' = v``, ``v' = alpha v + beta u`` per axis, with the nominal tracker on its exact
model: ``u = (y*' + a_m (v - y*) - alpha v) / beta``, ``y* = p^id + K_q (q^id - q)``,
``y*' = u^c + K_q (p^id - v)``.  With the ideal signals exogenous (ideal agents exchange only
ideal states), the loop broken at the agent's input is

    L(s) = ((K_q + alpha - a_m) s - a_m K_q) / (s (s - alpha)),

and with ``a_m = alpha`` it is ``K_q / s``: the delayed integrator ``e' = -K_q e(t - tau)``,
stable exactly for ``tau < pi / (2 K_q)``.
"""

import math

import numpy as np
import pytest
from _linear_agents import ALPHA, BETA, linear_agent
from scipy.optimize import brentq

from l1coord.analysis import DelayCriterion, framework_delay_margin
from l1coord.cooperative import Consensus
from l1coord.errors import ValidationError
from l1coord.framework import Framework, NominalTracker
from l1coord.graphs import cycle
from l1coord.models.agents import UserAgent

K_Q = 2.0


def _framework(a_m, n=3):
    rng = np.random.default_rng(4)
    q0 = rng.normal(size=(n, 2))
    p0 = rng.normal(size=(n, 2))
    x0 = np.hstack([q0 + 0.5, p0])  # real agents start off their ideal agents
    agent = UserAgent(f=linear_agent, dim=2, nominal=(ALPHA * np.eye(2), BETA * np.eye(2)))
    return Framework(
        law=Consensus(gamma=1.0),
        topology=cycle(n),
        agents=[agent] * n,
        tracker=NominalTracker(a_m=a_m),
        q0=q0,
        p0=p0,
        x0=x0,
        K_q=K_Q,
    )


def _analytic_margin(a_m):
    """Delay margin PM / omega_c of L(s) above, from its frequency response."""

    def L(w):
        s = 1j * w
        return ((K_Q + ALPHA - a_m) * s - a_m * K_Q) / (s * (s - ALPHA))

    wc = brentq(lambda w: abs(L(w)) - 1.0, 1e-3, 1e3)
    pm = math.pi + np.angle(L(wc))
    return pm / wc


def test_closed_form_of_the_cancelled_loop():
    assert _analytic_margin(ALPHA) == pytest.approx(math.pi / (2 * K_Q), rel=1e-9)


@pytest.mark.parametrize("a_m", [ALPHA, -20.0])
def test_simulated_margin_matches_the_loop_broken_at_the_agent_input(a_m):
    expected = _analytic_margin(a_m)
    res = framework_delay_margin(
        _framework(a_m),
        t_final=40.0,
        h=1e-2,
        tau_max=2.0 * expected,
        criterion=DelayCriterion(tolerance=1e-3, window=10.0),
        rel_tol=0.01,
    )
    assert res.bracketed and res.passes_without_delay
    assert res.margin == pytest.approx(expected, rel=0.05)
    assert res.margin < res.upper
    # the search's own record: every delay at or below the margin passed, every failing
    # delay lies at or above the reported upper bound
    for tau, ok, _ in res.evaluations:
        assert ok == (tau <= res.margin) or (not ok and tau >= res.upper)


def test_bad_criterion_is_refused():
    fw = _framework(ALPHA)
    with pytest.raises(ValidationError, match="criterion.target"):
        framework_delay_margin(
            fw, t_final=1.0, h=1e-2, tau_max=0.1, criterion=DelayCriterion(target="zero")
        )
    with pytest.raises(ValidationError, match="criterion.outputs"):
        framework_delay_margin(
            fw, t_final=1.0, h=1e-2, tau_max=0.1, criterion=DelayCriterion(outputs=(5,))
        )
    with pytest.raises(ValidationError, match="framework"):
        framework_delay_margin("fw", t_final=1.0, h=1e-2, tau_max=0.1)
