"""Per-step cost of flocking Algorithm 1 on the proximity graph, from 100 to 1,000,000 agents.

What is measured
----------------
One semi-implicit Euler step ``p += h u(q, p); q += h p`` of Olfati-Saber's
Algorithm 1 (standard parameters of :class:`l1coord.potentials.FlockingParams`,
2-D), *including* the neighbour search (agents within ``r = 8.4``), for three
implementations run on the same states:

* **ours, threaded** (the run's subject): :func:`l1coord.cooperative.simulate_ideal`'s
  threaded integrator (``parallel=True``;
  :func:`~l1coord.cooperative.ideal.compiled_integrator` with ``threaded=True``), on all of
  Numba's threads (two here): the candidate scan of the neighbour search, its transpose and
  the pair forces shared among them, each agent's force summed from its own row; the
  same result as the serial integrator bit for bit (checked here on every size);
* **ours, serial**: the serial integrator, compiled with Numba and loaded from the on-disk
  cache: dense-grid
  cell list (counting sort by linear cell index, three contiguous range scans
  per agent), CSR neighbours with sorted rows, each unordered pair evaluated
  once, the pair terms in vectorised blocks; one core.  For both, time per step = wall
  time of a multi-step call divided by its step count (the loop does one extra force
  evaluation at the end to check for collisions; it is included);
* **dense NumPy**: all pairs as ``(N, N, 2)`` arrays (up to 1,000 agents);
* **cKDTree**: ``scipy.spatial.cKDTree.query_pairs`` each step, then vectorised
  NumPy over the pairs (``np.bincount`` to accumulate the antisymmetric forces),
  on one core (``query_pairs`` has no parallel mode).

Agents start on a square lattice of spacing 5.5 with uniform jitter of +-1, so
each has 5-10 neighbours; velocities are N(0, 0.5^2).  All three give the same
state after one step (checked to 1e-9 relative by :func:`agreement`, which the
test suite also runs on small flocks; the script exits with status 1 when the
check fails).  Reported: best-of-repeats
per-step times, ratios, the least-squares growth exponent of our time over
N = 1,000 ... 100,000, agent-updates per second at 1,000,000 agents, and the
bytes per agent of every array our step uses (the compiled loop allocates
nothing per step).

Targets (for the threaded integrator): at N = 10,000 at least 10x faster per step than
cKDTree; at N = 1,000,000 at least 10^7 agent-updates per second; growth at most N^1.15;
memory linear in N.  Set the thread count with ``NUMBA_NUM_THREADS``; idle threads spin
between the integrator's parallel sections unless ``OMP_WAIT_POLICY=PASSIVE``, which costs
the threads their gain at 10,000 agents.

Run: ``python benchmarks/flocking_scale.py`` (two to three minutes, most of it the
cKDTree steps at 100,000 and 1,000,000 agents, plus about a minute for the first compile
of the two integrators when the cache is empty).
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.spatial import cKDTree

from l1coord.cooperative import FlockingAlgorithm1
from l1coord.cooperative.ideal import EULER, compiled_integrator, network
from l1coord.cooperative.neighbors import cell_list_work_size
from l1coord.potentials import FlockingParams, bump, phi_alpha
from l1coord.sim.codegen import first_call

PARAMS = FlockingParams()
H = 0.01
SIZES = (100, 1_000, 10_000, 100_000, 1_000_000)
DENSE_MAX = 1_000


def initial_state(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    side = int(math.ceil(math.sqrt(n)))
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n]
    q = 5.5 * g + rng.uniform(-1.0, 1.0, (n, 2))
    p = rng.normal(scale=0.5, size=(n, 2))
    return np.ascontiguousarray(q), np.ascontiguousarray(p)


# -- reference implementations ---------------------------------------------------------
def _pair_terms(dq, dp, prm: FlockingParams):
    r2 = np.einsum("...k,...k->...", dq, dq)
    z = r2 / (np.sqrt(1.0 + prm.eps * r2) + 1.0)
    g = phi_alpha(z, prm) / np.sqrt(1.0 + prm.eps * r2)
    a = bump(z / prm.r_alpha, prm.h_alpha)
    return g[..., None] * dq + a[..., None] * dp


def step_dense(q, p, prm: FlockingParams):
    dq = q[None, :, :] - q[:, None, :]  # q_j - q_i at [i, j]
    dp = p[None, :, :] - p[:, None, :]
    r2 = np.einsum("ijk,ijk->ij", dq, dq)
    mask = r2 < prm.r * prm.r
    np.fill_diagonal(mask, False)
    f = _pair_terms(dq, dp, prm) * mask[..., None]
    u = f.sum(axis=1)
    p2 = p + H * u
    return q + H * p2, p2


def step_kdtree(q, p, prm: FlockingParams):
    pairs = cKDTree(q).query_pairs(prm.r, output_type="ndarray")
    dq = q[pairs[:, 0]] - q[pairs[:, 1]]
    keep = np.einsum("ik,ik->i", dq, dq) < prm.r * prm.r  # strict, as Olfati-Saber
    pairs = pairs[keep]
    i, j = pairs[:, 0], pairs[:, 1]
    f = _pair_terms(q[j] - q[i], p[j] - p[i], prm)  # force on i from j; -f on j
    n = q.shape[0]
    u = np.empty_like(q)
    for k in range(2):
        u[:, k] = np.bincount(i, f[:, k], n) - np.bincount(j, f[:, k], n)
    p2 = p + H * u
    return q + H * p2, p2


# -- ours --------------------------------------------------------------------------------
class Ours:
    """Our integrator: the serial one, or (``threaded``) the threaded one."""

    def __init__(self, threaded: bool = False):
        self.law = FlockingAlgorithm1(PARAMS)
        self.fn = compiled_integrator(self.law, threaded=threaded)
        # the first call compiles or loads, under the module's lock: a second process
        # running the benchmark (the test suite's workers) waits and loads the machine code
        with first_call(self.fn.__module__):
            self.run(*initial_state(40), 1)

    def run(self, q, p, steps):
        n = q.shape[0]
        q, p = q.copy(), p.copy()
        rec_q = np.zeros((2, n, 2))
        rec_p = np.zeros((2, n, 2))
        info = np.zeros(4, np.int64)
        net = network(self.law, n, 2)
        self.fn(net, q, p, H, 0, steps, EULER, steps, rec_q, rec_p, info)
        if info[0] != 0:
            raise RuntimeError(f"status {info.tolist()}")
        return q, p

    @staticmethod
    def bytes_per_agent(n: int) -> float:
        dim = 2
        state = 2 * n * dim * 8  # q, p
        scratch = 7 * n * dim * 8  # a1..a4, qs, ps, vs of the RK/Euler loop
        records = 2 * 2 * n * dim * 8  # two recorded rows of q and p
        csr = (n + 1) * 8 + 16 * n * (8 + 8)  # indptr, indices + weights (16 per agent)
        work = cell_list_work_size(n, dim) * 8
        return (state + scratch + records + csr + work) / n


#: Largest difference after one step (velocities, and positions divided by ``h``), relative
#: to the largest velocity.
TOLERANCE = 1e-9


def agreement(
    n: int, ours: Ours | None = None, threaded: Ours | None = None, seed: int = 0
) -> float:
    """Largest difference after one step of ours (serial and threaded) and dense NumPy
    (``n <= DENSE_MAX``) from cKDTree, relative to the largest velocity; infinite when the
    threaded integrator differs from the serial one in any bit."""
    ours = Ours() if ours is None else ours
    threaded = Ours(threaded=True) if threaded is None else threaded
    q, p = initial_state(n, seed)
    qo, po = ours.run(q, p, 1)
    qt, pt = threaded.run(q, p, 1)
    if not (np.array_equal(qt, qo) and np.array_equal(pt, po)):
        return math.inf
    qk, pk = step_kdtree(q, p, PARAMS)
    scale = np.abs(pk).max()
    diffs = [np.abs(po - pk).max(), np.abs(qo - qk).max() / H]
    if n <= DENSE_MAX:
        qd, pd = step_dense(q, p, PARAMS)
        diffs += [np.abs(pd - pk).max(), np.abs(qd - qk).max() / H]
    return float(np.max(diffs) / scale)  # a NaN anywhere propagates


def best_time(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> int:
    import numba

    t0 = time.perf_counter()
    ours, threaded = Ours(), Ours(threaded=True)
    q, p = initial_state(100)
    ours.run(q, p, 1)
    threaded.run(q, p, 1)
    compile_s = time.perf_counter() - t0
    print(
        "first call of our two integrators (compile, or load from the on-disk cache): "
        f"{compile_s:.2f} s; threads: {numba.get_num_threads()}"
    )

    results = {}
    for n in SIZES:
        q, p = initial_state(n)
        tree = cKDTree(q)
        nb = (sum(len(x) for x in tree.query_ball_point(q, PARAMS.r * (1 - 1e-12))) - n) / n
        diff = agreement(n, ours, threaded)  # after one step
        steps = max(10, int(2_000_000 / n))
        t_thr = best_time(lambda q=q, p=p, steps=steps: threaded.run(q, p, steps), 5) / steps
        t_ours = best_time(lambda q=q, p=p, steps=steps: ours.run(q, p, steps), 5) / steps
        reps = 7 if n <= 10_000 else 3  # best of several: the 2 cores are shared
        t_kd = best_time(lambda q=q, p=p: step_kdtree(q, p, PARAMS), reps)
        t_dense = (
            best_time(lambda q=q, p=p: step_dense(q, p, PARAMS), 3) if n <= DENSE_MAX else math.nan
        )
        results[n] = dict(
            neighbours=nb,
            threaded=t_thr,
            ours=t_ours,
            kdtree=t_kd,
            dense=t_dense,
            diff=diff,
            bytes=Ours.bytes_per_agent(n),
        )

    print(
        f"\n{'N':>9} {'nbrs':>5} {'threaded [us]':>13} {'serial [us]':>11} "
        f"{'cKDTree [us]':>13} {'dense [us]':>11} {'kd/thr':>7} {'kd/ser':>7} "
        f"{'ser/thr':>7} {'dense/thr':>9} {'max rel diff':>12} {'B/agent':>8}"
    )
    for n, r in results.items():
        dense = f"{r['dense'] * 1e6:11.1f}" if not math.isnan(r["dense"]) else f"{'-':>11}"
        ratio_d = (
            f"{r['dense'] / r['threaded']:9.1f}" if not math.isnan(r["dense"]) else f"{'-':>9}"
        )
        print(
            f"{n:>9} {r['neighbours']:5.2f} {r['threaded'] * 1e6:13.1f} {r['ours'] * 1e6:11.1f} "
            f"{r['kdtree'] * 1e6:13.1f} {dense} {r['kdtree'] / r['threaded']:7.1f} "
            f"{r['kdtree'] / r['ours']:7.1f} {r['ours'] / r['threaded']:7.2f} {ratio_d} "
            f"{r['diff']:12.1e} {r['bytes']:8.0f}"
        )
    ns = np.array([n for n in SIZES if 1_000 <= n <= 100_000], float)
    times = np.array([results[int(n)]["threaded"] for n in ns])
    slope = np.polyfit(np.log(ns), np.log(times), 1)[0]
    speedup = results[10_000]["kdtree"] / results[10_000]["threaded"]
    print(f"\ngrowth exponent of the threaded integrator, N = 1,000 ... 100,000: {slope:.3f}")
    print("  (target <= 1.15)")
    print(f"speed-up over cKDTree at N = 10,000: {speedup:.2f}x threaded (target >= 10x), ", end="")
    print(f"{results[10_000]['kdtree'] / results[10_000]['ours']:.2f}x serial")
    ok = slope <= 1.15 and speedup >= 10
    big = max(SIZES)
    if big >= 1_000_000:
        rate = big / results[big]["threaded"]
        print(
            f"agent-updates per second at N = {big:,}: {rate:.3g} threaded (target >= 1e7), "
            f"{big / results[big]['ours']:.3g} serial"
        )
        ok = ok and rate >= 1e7
    print(
        "memory: bytes per agent of our arrays is constant in N (linear memory): "
        + ", ".join(f"{results[n]['bytes']:.0f}" for n in SIZES)
    )
    print("targets met" if ok else "TARGETS NOT MET")
    worst = float(np.max([r["diff"] for r in results.values()]))
    agree = worst <= TOLERANCE  # a NaN fails
    print(
        f"agreement (largest relative difference {worst:.1e}, tolerance {TOLERANCE:g}; "
        "threaded and serial equal bit for bit):",
        "ok" if agree else "FAILED",
    )
    return 0 if agree else 1


if __name__ == "__main__":
    raise SystemExit(main())
