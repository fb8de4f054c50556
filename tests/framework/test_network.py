"""The communication model of the framework loop (l1coord.framework.network).

Oracles: the perfect model is the perfect loop bit for bit; with every message lost each
ideal agent is the closed-form sampled double integrator on its own; the measured
delivery ratios and ages match the configured loss and delay within their sampling
error; the sampled network converges to the perfect one as the step shrinks.
"""

import dataclasses

import numpy as np
import pytest
from _linear_agents import scenario_agents

from l1coord.cooperative import Consensus, LeaderConsensus
from l1coord.errors import ShapeError, ValidationError
from l1coord.framework import Framework, L1Tracker, simulate_framework
from l1coord.framework.network import CommModel, uniform01
from l1coord.graphs import complete, cycle

H = 1e-3


def _fw(n=4, topology=None, law=None, seed=3, **kw):
    rng = np.random.default_rng(seed)
    return Framework(
        law=law or Consensus(gamma=1.0),
        topology=topology or cycle(n),
        agents=scenario_agents(n),
        tracker=L1Tracker(a_m=-10.0, k=50.0, T_s=H),
        q0=rng.normal(size=(n, 2)),
        p0=rng.normal(size=(n, 2)),
        **kw,
    )


def test_the_perfect_model_is_the_perfect_loop_bit_for_bit():
    fw = _fw()
    a = simulate_framework(fw, t_final=0.3, h=H)
    for model in (CommModel(), CommModel(p_loss=0.0, tau=0.0, T_c=H)):
        assert model.is_perfect(H)
        b = simulate_framework(dataclasses.replace(fw, comm=model), t_final=0.3, h=H)
        for name in ("q_ideal", "p_ideal", "x", "u"):
            np.testing.assert_array_equal(a.signals[name], b.signals[name])
        assert "network" not in b.attrs


def test_every_message_lost_leaves_each_ideal_agent_on_its_own():
    # leader consensus: agent i alone obeys u_i = a_0 - b_i ((q_i - q_0) + g (p_i - p_0)),
    # held over each step and integrated exactly (the sampled double integrator)
    n, g = 4, 1.5
    b = np.array([1.0, 0.0, 2.0, 0.5])
    leader = np.array([[0.5, -1.0], [1.0, 0.5], [0.2, 0.0]])
    fw = _fw(
        n,
        topology=complete(n),
        law=LeaderConsensus(gamma=g, b=b),
        leader=leader,
        comm=CommModel(p_loss=1.0, seed=4),
    )
    res = simulate_framework(fw, t_final=1.0, h=H, record_every=10)
    stats = res.attrs["network"]
    assert stats["sent"].sum() == n * (n - 1) * 1001 and stats["delivered"].sum() == 0
    for i in range(n):
        q, p = fw.q0[i].copy(), fw.p0[i].copy()
        for k in range(1000):
            t = k * H
            q0 = leader[0] + leader[1] * t + 0.5 * leader[2] * t * t
            p0 = leader[1] + leader[2] * t
            u = leader[2] - b[i] * ((q - q0) + g * (p - p0))
            q = q + H * p + 0.5 * H * H * u
            p = p + H * u
            if (k + 1) % 10 == 0:
                np.testing.assert_allclose(res.q_ideal[(k + 1) // 10, i], q, rtol=0, atol=1e-12)
                np.testing.assert_allclose(res.p_ideal[(k + 1) // 10, i], p, rtol=0, atol=1e-12)


def test_the_sampled_network_converges_to_the_perfect_one():
    # one step of delay and a held law: first order in h
    errs = []
    for h in (2e-3, 1e-3):
        fw = _fw(n=5)
        fw = dataclasses.replace(fw, tracker=L1Tracker(a_m=-10.0, k=50.0, T_s=h))
        a = simulate_framework(fw, t_final=2.0, h=h, record_every=int(0.1 / h))
        b = simulate_framework(
            dataclasses.replace(fw, comm=CommModel(tau=h)),
            t_final=2.0,
            h=h,
            record_every=int(0.1 / h),
        )
        errs.append(np.abs(a.q_ideal - b.q_ideal).max())
    assert errs[1] < 0.01
    assert 1.6 < errs[0] / errs[1] < 2.4


def _link_means(stats):
    off = ~np.eye(stats["sent"].shape[0], dtype=bool)
    return stats["mean_age"][off], (stats["delivered"] / np.maximum(stats["sent"], 1))[off]


def test_bernoulli_delivery_ratio_and_age_match_p_and_tau():
    n, p, n_d, n_c = 8, 0.3, 20, 3  # tau = 20 h, T_c = 3 h
    fw = _fw(n, topology=complete(n), comm=CommModel(tau=n_d * H, T_c=n_c * H, p_loss=p, seed=11))
    res = simulate_framework(fw, t_final=3.0, h=H, record_every=100)
    st = res.attrs["network"]
    sent = st["sent"].sum()
    assert sent == n * (n - 1) * 1001  # steps 0, 3, .., 3000
    # the loss of each message is an independent Bernoulli(p)
    assert abs(st["delivery_ratio"] - (1 - p)) < 4 * np.sqrt(p * (1 - p) / sent)
    # the age at a step: n_d + r + n_c G steps, r uniform in 0..n_c-1, G ~ Geometric
    expected = H * (n_d + (n_c - 1) / 2 + n_c * p / (1 - p))
    ages, _ = _link_means(st)
    se = ages.std(ddof=1) / np.sqrt(ages.size)  # links are independent
    assert abs(ages.mean() - expected) < 4 * se + 1e-9
    assert st["max_age"][~np.eye(n, dtype=bool)].min() >= n_d * H
    assert st["stale"].sum() == 0 and st["expired"].sum() == 0


def test_gilbert_elliott_loss_rate_is_the_stationary_one():
    n, p_gb, p_bg, p_good, p_bad = 8, 0.05, 0.25, 0.02, 0.9
    model = CommModel(
        loss="gilbert_elliott", p_gb=p_gb, p_bg=p_bg, p_loss_good=p_good, p_loss_bad=p_bad, seed=2
    )
    res = simulate_framework(_fw(n, topology=complete(n), comm=model), t_final=3.0, h=H,
                             record_every=100)  # fmt: skip
    _, ratios = _link_means(res.attrs["network"])
    pi_b = p_gb / (p_gb + p_bg)
    expected = 1 - (pi_b * p_bad + (1 - pi_b) * p_good)
    se = ratios.std(ddof=1) / np.sqrt(ratios.size)
    assert abs(ratios.mean() - expected) < 4 * se
    # bursts: a Bernoulli channel of the same rate would have a far smaller spread
    assert ratios.std() > 1.5 * np.sqrt(expected * (1 - expected) / 3000)


def test_exponential_jitter_expires_the_tail_and_reorders():
    n, tau, mean, cap = 6, 0.01, 0.005, 0.02
    model = CommModel(tau=tau, jitter="exponential", jitter_scale=mean, max_delay=cap, seed=5)
    res = simulate_framework(_fw(n, topology=complete(n), comm=model), t_final=2.0, h=H,
                             record_every=100)  # fmt: skip
    st = res.attrs["network"]
    sent = st["sent"].sum()
    p_exp = np.exp(-(cap - tau) / mean)
    frac = st["expired"].sum() / sent
    assert abs(frac - p_exp) < 4 * np.sqrt(p_exp * (1 - p_exp) / sent)
    assert st["stale"].sum() > 0  # jitter beyond T_c = h reorders messages
    assert st["max_age_total"] <= cap + 20 * H
    off = ~np.eye(n, dtype=bool)
    assert st["max_age"][off].min() >= tau


def test_uniform_draws_are_uniform_and_reproducible():
    u = np.array([uniform01(7, 1, i, j, k) for i in range(4) for j in range(5) for k in range(500)])
    assert u.min() > 0 and u.max() < 1
    assert abs(u.mean() - 0.5) < 4 * np.sqrt(1 / 12 / u.size)
    assert abs((u < 0.1).mean() - 0.1) < 4 * np.sqrt(0.09 / u.size)
    assert uniform01(7, 1, 2, 3, 4) == uniform01(7, 1, 2, 3, 4) != uniform01(8, 1, 2, 3, 4)


def test_a_loss_decided_on_the_bits_is_the_loss_decided_on_the_draw():
    # _draw(b, k) < p exactly when _bits(b, k) < _below(p), for every p, compiled too:
    # probabilities on either side of each draw's value, and the ends
    from numba import njit

    from l1coord.framework.network import _below, _bits, _draw

    rng = np.random.default_rng(5)
    bases = rng.integers(0, 2**32, 300)
    draws = np.array([_draw(int(b), 17) for b in bases])
    ps = np.concatenate([draws, np.nextafter(draws, 0), np.nextafter(draws, 1)])
    ps = np.concatenate([ps, [0.0, 1.0, 2.0**-33, 0.1, 0.5, 1 - 2.0**-33]])
    compiled = njit(lambda b, k, p: _bits(b, k) < _below(p))
    for b in bases[:40]:
        for p in ps:
            assert (_draw(int(b), 17) < p) == (_bits(int(b), 17) < _below(p))
            assert compiled(int(b), 17, p) == (_bits(int(b), 17) < _below(p))
    assert _below(0.0) == 0 and _below(1.0) == 2**32


def test_the_hash_is_lowbias32_compiled_in_python_and_on_arrays():
    from numba import njit

    from l1coord.framework.network import _S_DELAY, _S_GE, _S_LOSS, _base, _mix32, link_bases

    def lowbias32(x):  # C. Wellons' finaliser in unsigned 32-bit arithmetic
        x = np.asarray(x, np.uint32)
        with np.errstate(over="ignore"):
            x ^= x >> np.uint32(16)
            x *= np.uint32(0x7FEB352D)
            x ^= x >> np.uint32(15)
            x *= np.uint32(0x846CA68B)
            x ^= x >> np.uint32(16)
        return x.astype(np.int64)

    x = np.random.default_rng(0).integers(0, 2**32, 2000, dtype=np.int64)
    compiled = njit(lambda v: np.array([_mix32(e) for e in v]))
    assert np.array_equal(lowbias32(x), compiled(x))
    assert [_mix32(int(e)) for e in x[:200]] == lowbias32(x[:200]).tolist()
    for seed in (0, 3, 2**40 + 5):
        n = 6
        scalar = [[_base(seed, s, i, j) for s in (_S_LOSS, _S_GE, _S_DELAY)] for i in range(n)
                  for j in range(n)]  # fmt: skip
        assert np.array_equal(link_bases(seed, n), np.array(scalar).T)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"tau": -0.1}, "tau"),
        ({"p_loss": 1.5}, "p_loss"),
        ({"p_gb": -0.1}, "p_gb"),
        ({"jitter": "gauss"}, "jitter"),
        ({"jitter_scale": -1.0}, "jitter_scale"),
        ({"hold": "linear"}, "hold"),
        ({"max_delay": 0.01, "tau": 0.02}, "max_delay"),
    ],
)
def test_bad_settings_are_one_line_errors_naming_them(kwargs, name):
    with pytest.raises(ValidationError) as err:
        CommModel(**kwargs)
    assert name in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("model", "name"),
    [
        (CommModel(T_c=1.5e-3), "T_c"),
        (CommModel(tau=2.0), "tau"),
        (CommModel(tau=0.01, clock_offsets=[0.0, 0.0]), "clock_offsets"),
        (CommModel(T_c=4e-3, clock_offsets=[0.0, 1e-3, 5e-3, 0.0]), "clock_offsets"),
    ],
)
def test_settings_that_do_not_fit_the_run_are_refused(model, name):
    with pytest.raises((ValidationError, ShapeError)) as err:
        simulate_framework(_fw(comm=model), t_final=1.0, h=H)
    assert name in str(err.value) and "\n" not in str(err.value)


def test_multirate_with_an_imperfect_network_is_refused():
    with pytest.raises(ValidationError, match="ideal_every"):
        simulate_framework(_fw(comm=CommModel(tau=0.01)), t_final=1.0, h=H, ideal_every=2)


def test_real_exchange_applies_the_law_to_the_measured_real_states():
    # u^c = y*' - K_q (p^id - v) must be the consensus law on the real (q, v) of that step
    n, g = 4, 1.0
    fw = _fw(n, exchange="real")
    res = simulate_framework(fw, t_final=0.5, h=H, record_every=5)
    uc = res.y_star_dot - fw.K_q * (res.p_ideal - res.v)
    q, v = res.q, res.v
    law = np.zeros_like(q)
    for i in range(n):
        for j in ((i + 1) % n, (i - 1) % n):  # the cycle
            law[:, i] -= (q[:, i] - q[:, j]) + g * (v[:, i] - v[:, j])
    np.testing.assert_allclose(uc, law, rtol=0, atol=1e-9)
    # the architectures differ through the tracking errors only (same law, same agents)
    ideal = simulate_framework(_fw(n), t_final=0.5, h=H, record_every=5)
    diff = np.abs(res.q - ideal.q).max()
    assert 0 < diff < 3 * ideal.tracking_error().max()
    with pytest.raises(ValidationError, match="exchange"):
        _fw(n, exchange="measured")


def test_real_exchange_under_a_proximity_law_gives_each_agent_its_neighbourhood():
    # u^c = y*' - K_q (p^id - v) must be Algorithm 2 on the real (q, v) of that step, with
    # agent i's row over the agents within the radius of it: the exchange assembles every
    # agent's view from its messages and evaluates all of them in one call of the law.
    # Oracle: the law's formula on the whole group with the disk graph found by NumPy.
    from l1coord.cooperative import FlockingAlgorithm2
    from l1coord.cooperative.flocking import flocking_gamma_accel
    from l1coord.graphs import ProximityTopology
    from l1coord.potentials import FlockingParams

    n = 7
    prm = FlockingParams(d=1.0, r=1.4, c1=0.5)
    rng = np.random.default_rng(2)
    q0 = np.column_stack([np.arange(n) * 0.9, 0.3 * rng.normal(size=n)])
    leader = np.array([[3.0, 0.0], [0.2, 0.1], [0.0, 0.0]])
    fw = Framework(
        law=FlockingAlgorithm2(prm),
        topology=ProximityTopology(prm.r),
        agents=scenario_agents(n),
        tracker=L1Tracker(a_m=-10.0, k=50.0, T_s=H),
        q0=q0,
        p0=0.2 * rng.normal(size=(n, 2)),
        leader=leader,
        exchange="real",
        comm=CommModel(p_loss=0.0, seed=1),
    )
    res = simulate_framework(fw, t_final=0.4, h=H, record_every=20)
    uc = res.y_star_dot - fw.K_q * (res.p_ideal - res.v)
    law = FlockingAlgorithm2(prm).pack()
    degrees = []
    for r, t in enumerate(res.time):
        q, v = res.q[r], res.v[r]
        d2 = ((q[:, None, :] - q[None, :, :]) ** 2).sum(-1)
        near = (d2 < prm.r**2) & ~np.eye(n, dtype=bool)
        indptr = np.concatenate([[0], np.cumsum(near.sum(1))])
        indices = np.nonzero(near)[1].astype(np.int64)
        lead = np.concatenate([leader[0] + leader[1] * t, leader[1], leader[2]])
        expect = np.zeros((n, 2))
        flocking_gamma_accel(t, q, v, law, indptr, indices, np.ones(indices.size), lead, expect)
        np.testing.assert_allclose(uc[r], expect, rtol=0, atol=1e-9)
        degrees.append(near.sum(1))
    degrees = np.array(degrees)  # the views differ in size at every record
    assert degrees.max() >= 2 and (degrees.max(1) > degrees.min(1)).all()


@pytest.mark.parametrize(
    "kw",
    [
        dict(tau=4 * H, p_loss=0.2),
        dict(tau=2 * H, p_loss=0.4, hold="extrapolate", delay_form="self"),
        dict(T_c=3 * H, clock_offsets="random", tau=H, p_loss=0.0),
        dict(p_loss=0.5),
    ],
    ids=["delay", "extrapolate-self", "sampled-lossless", "no-delay"],
)
def test_proximity_views_all_at_once_equal_the_per_link_pass(kw):
    # Under a proximity law with Bernoulli loss and one delay the exchange handles every
    # receiver's links all at once; Gilbert-Elliott loss that never leaves its good state
    # draws the same losses (the loss stream, the good state's probability) and takes the
    # per-link pass.  The two must give the same run and the same statistics, bit for bit.
    from l1coord.cooperative import FlockingAlgorithm2
    from l1coord.graphs import ProximityTopology
    from l1coord.potentials import FlockingParams

    n = 7
    prm = FlockingParams(d=1.0, r=1.4, c1=0.5)
    rng = np.random.default_rng(2)
    fw = Framework(
        law=FlockingAlgorithm2(prm),
        topology=ProximityTopology(prm.r),
        agents=scenario_agents(n),
        tracker=L1Tracker(a_m=-10.0, k=50.0, T_s=H),
        q0=np.column_stack([np.arange(n) * 0.9, 0.3 * rng.normal(size=n)]),
        p0=0.2 * rng.normal(size=(n, 2)),
        leader=np.array([[3.0, 0.0], [0.2, 0.1], [0.0, 0.0]]),
    )
    p = kw.pop("p_loss")
    bernoulli = CommModel(p_loss=p, seed=3, **kw)
    good_only = CommModel(loss="gilbert_elliott", p_gb=0.0, p_loss_good=p, seed=3, **kw)
    runs = [
        simulate_framework(dataclasses.replace(fw, comm=m), t_final=0.4, h=H, record_every=10)
        for m in (bernoulli, good_only)
    ]
    a, b = runs
    for name in ("q_ideal", "p_ideal", "x", "u"):
        np.testing.assert_array_equal(a.signals[name], b.signals[name])
    sa, sb = a.attrs["network"], b.attrs["network"]
    assert sa.keys() == sb.keys()
    for key in sa:
        np.testing.assert_array_equal(sa[key], sb[key])
    assert sa["delivered"].sum() > 0
    assert (sa["lost"].sum() > 0) == (p > 0)
    perfect = simulate_framework(fw, t_final=0.4, h=H, record_every=10)
    assert not np.array_equal(perfect.signals["q_ideal"], a.signals["q_ideal"])


def test_loops_of_different_trackers_bind_one_compiled_exchange():
    """Over an imperfect network every loop of one law calls the law's one compiled
    exchange (``comm_accel`` with the law inside), not a copy of its own."""
    from l1coord.framework import NominalTracker
    from l1coord.framework.core import _law_kernels, _loop
    from l1coord.framework.template import exchange_module

    fw = _fw(comm=CommModel(p_loss=0.2, seed=1))
    shared = exchange_module(_law_kernels(fw.law, comm=True)).comm_accel
    modules = []
    for tracker in (fw.tracker, NominalTracker()):
        controller = tracker.controller_for(fw.agents[0])
        module, _, kernels = _loop(fw, [controller], delay=False, comm=True)
        assert kernels["comm_accel"].compiled
        assert module.comm_accel is shared  # linked (Kernel.linked): the function itself
        modules.append(module)
    assert modules[0] is not modules[1]
