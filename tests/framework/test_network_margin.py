"""Delay margin of second-order consensus over the framework's network.

The law ``u_i = -sum_j a_ij ((q_i - q_j) + gamma (p_i - p_j))`` (``k_p = 1``,
``k_v = gamma``) on the undirected 6-cycle, with a uniform delay ``tau`` on every
link.  Its characteristic equation is

* neighbours delayed: ``det(s^2 I + (k_p + k_v s)(D - e^{-s tau} A)) = 0``;
* own state delayed too: ``det(s^2 I + (k_p + k_v s) L e^{-s tau}) = 0``
  (Olfati-Saber and Murray 2004).

On a regular graph (``D = d I``) both split over the eigenvalues ``mu`` of ``A``
(``lambda = d - mu`` of ``L``); the critical delay is the smallest ``tau`` at which a
root reaches ``s = i omega``, found here by root finding on ``|.|`` and the phase.
The framework's consensus converges at 95 % of it and diverges at 105 %.
"""

import numpy as np
import pytest
from _linear_agents import scenario_agents
from scipy.optimize import brentq

from l1coord.cooperative import Consensus
from l1coord.framework import Framework, L1Tracker, simulate_framework
from l1coord.framework.network import CommModel
from l1coord.graphs import cycle

N, KP, KV = 6, 1.0, 1.0  # Consensus(gamma = 1): k_p = 1, k_v = gamma
H = 2e-3


def _adjacency(n):
    a = np.zeros((n, n))
    for i in range(n):
        a[i, (i + 1) % n] = a[i, (i - 1) % n] = 1.0
    return a


def _roots(f, w_max=50.0, n=20001):
    w = np.linspace(1e-6, w_max, n)
    v = np.array([f(x) for x in w])
    return [brentq(f, a, b, xtol=1e-14) for a, b, fa, fb in zip(w, w[1:], v, v[1:]) if fa * fb < 0]


def _first_crossing(pairs):
    """Smallest tau over (omega, c) with e^{-i omega tau} = c, |c| = 1."""
    return min(((-np.angle(c)) % (2 * np.pi) / w, w) for w, c in pairs)


def critical_delay_neighbours(a):
    """Neighbours delayed, mode mu of A: mu e^{-i w tau} = g(w) := d - w^2 / (k_p + i k_v w)."""
    d = a.sum(axis=1)[0]
    pairs = []
    for mu in np.linalg.eigvalsh(a):

        def g(w, mu=mu):
            return d - w**2 / (KP + 1j * KV * w)

        def modulus(w, mu=mu):
            return abs(g(w)) ** 2 - mu**2

        pairs += [(w, g(w) / mu) for w in _roots(modulus)]
    return _first_crossing(pairs)


def critical_delay_self(lap):
    """Own state delayed, mode lambda of L: e^{-i w tau} = w^2 / (lambda (k_p + i k_v w))."""
    pairs = []
    for lam in np.linalg.eigvalsh(lap)[1:]:

        def modulus(w, lam=lam):
            return w**2 - lam * abs(KP + 1j * KV * w)

        pairs += [(w, w**2 / (lam * (KP + 1j * KV * w))) for w in _roots(modulus)]
    return _first_crossing(pairs)


def test_the_critical_delays_solve_the_characteristic_equations():
    a = _adjacency(N)
    deg = np.diag(a.sum(axis=1))
    lap = deg - a
    eye = np.eye(N)

    def neighbours(s, t):
        return s * s * eye + (KP + KV * s) * (deg - np.exp(-s * t) * a)

    def own(s, t):
        return s * s * eye + (KP + KV * s) * lap * np.exp(-s * t)

    for (tau, w), char in (
        (critical_delay_neighbours(a), neighbours),
        (critical_delay_self(lap), own),
    ):
        assert abs(np.linalg.det(char(1j * w, tau))) < 1e-8
        assert abs(np.linalg.det(char(1j * w, 0.9 * tau))) > 1e-3
    # the self-delayed form in closed form: omega^2 = lambda |k_p + i k_v omega|,
    # tau = atan(k_v omega / k_p) / omega, smallest at the largest lambda (4)
    w2 = (16 * KV**2 + np.sqrt(256 * KV**4 + 64 * KP**2)) / 2
    assert critical_delay_self(lap)[0] == pytest.approx(
        np.arctan(KV * np.sqrt(w2) / KP) / np.sqrt(w2)
    )


def _disagreement_trend(form, tau, t_final):
    rng = np.random.default_rng(3)
    fw = Framework(
        law=Consensus(gamma=KV),
        topology=cycle(N),
        agents=scenario_agents(N),
        tracker=L1Tracker(a_m=-10.0, k=50.0, T_s=H),
        q0=rng.normal(size=(N, 2)),
        p0=rng.normal(size=(N, 2)),
        comm=CommModel(tau=tau, delay_form=form),
    )
    res = simulate_framework(fw, t_final=t_final, h=H, record_every=50)
    q = res.q_ideal
    dis = np.linalg.norm(q - q.mean(axis=1, keepdims=True), axis=(1, 2))
    m = dis.size
    # the envelope over the last fifth against the fifth before it
    return dis[4 * m // 5 :].max() / dis[3 * m // 5 : 4 * m // 5].max()


@pytest.mark.parametrize(
    ("form", "t_final"), [("neighbours", 120.0), ("self", 60.0)]
)  # fmt: skip
def test_consensus_converges_below_the_critical_delay_and_diverges_above(form, t_final):
    a = _adjacency(N)
    if form == "neighbours":
        tau_c, _ = critical_delay_neighbours(a)
    else:
        tau_c, _ = critical_delay_self(np.diag(a.sum(axis=1)) - a)
    below = _disagreement_trend(form, round(0.95 * tau_c / H) * H, t_final)
    above = _disagreement_trend(form, round(1.05 * tau_c / H) * H, t_final)
    assert below < 0.9
    assert above > 1.1
