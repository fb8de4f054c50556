"""Coordination metrics: closed forms on small configurations and brute-force cross-checks."""

import math

import numpy as np
import pytest

from l1coord import potentials as pt
from l1coord.errors import ShapeError, ValidationError
from l1coord.graphs import FixedTopology, ProximityTopology, path
from l1coord.metrics.coordination import (
    cohesion_radius,
    consensus_disagreement,
    deviation_energy,
    formation_error,
    hamiltonian,
    leader_tracking_error,
    min_distance,
    relative_connectivity,
    velocity_mismatch,
)
from l1coord.potentials import FlockingParams

P = FlockingParams()


def test_velocity_mismatch_closed_form_and_trajectory():
    p = np.array([[1.0, 0.0], [-1.0, 0.0], [3.0, 3.0]])
    mean = p.mean(0)
    assert velocity_mismatch(p) == pytest.approx(((p - mean) ** 2).sum() / 3)
    traj = np.stack([p, np.ones((3, 2))])
    np.testing.assert_allclose(velocity_mismatch(traj), [velocity_mismatch(p), 0.0])


def test_deviation_energy_on_line_and_lattice():
    line = np.array([[0.0, 0.0], [6.0, 0.0], [12.0, 0.0]])  # edges (0,1), (1,2); 12 > r
    assert deviation_energy(line, 7.0, 8.4) == pytest.approx((1 + 1) / (2 + 1))
    tri = 7.0 * np.array([[0.0, 0.0], [1.0, 0.0], [0.5, math.sqrt(3) / 2]])
    assert deviation_energy(tri, 7.0, 8.4) == pytest.approx(0.0, abs=1e-20)
    alone = np.array([[0.0, 0.0], [100.0, 0.0]])
    assert deviation_energy(alone, 7.0, 8.4) == 0.0
    with pytest.raises(ValidationError):
        deviation_energy(line, 9.0, 8.4)


def test_relative_connectivity_matches_laplacian_rank():
    rng = np.random.default_rng(0)
    q = np.vstack([rng.uniform(0, 10, (6, 2)), rng.uniform(100, 110, (4, 2))])
    c = relative_connectivity(q, r=8.4)
    g = ProximityTopology(8.4).at(q=q)
    assert c == pytest.approx(np.linalg.matrix_rank(g.laplacian()) / 9)
    assert c == relative_connectivity(topology=g)
    assert c < 1.0
    assert relative_connectivity(topology=path(5)) == 1.0
    np.testing.assert_allclose(relative_connectivity(np.stack([q, q]), r=8.4), [c, c])
    with pytest.raises(ValidationError):
        relative_connectivity(q)


def test_cohesion_min_distance_disagreement():
    q = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 3.0], [4.0, 3.0]])
    assert cohesion_radius(q) == pytest.approx(2.5)
    assert min_distance(q) == pytest.approx(3.0)
    assert consensus_disagreement(q) == pytest.approx(2.5)
    assert consensus_disagreement(np.ones((5, 3))) == 0.0
    rng = np.random.default_rng(1)
    x = rng.normal(size=(7, 40, 3))
    brute = [np.min(np.linalg.norm(s[:, None] - s[None], axis=2) + np.eye(40) * 1e9) for s in x]
    np.testing.assert_allclose(min_distance(x), brute, rtol=1e-14)


def test_formation_and_leader_errors():
    c = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 1.0]])
    assert formation_error(c + [5.0, -2.0], c) == pytest.approx(0.0, abs=1e-15)
    q = c.copy()
    q[2] += [0.0, 3.0]
    # mean shifts by 1 in y: deviations -1, -1, 2
    assert formation_error(q, c) == pytest.approx(math.sqrt((1 + 1 + 4) / 3))
    x0 = np.array([1.0, 1.0])
    assert leader_tracking_error(c, x0) == pytest.approx(math.sqrt(2))
    assert leader_tracking_error(c, x0, "centroid") == pytest.approx(np.linalg.norm(c.mean(0) - x0))
    assert leader_tracking_error(c, x0, "rms") == pytest.approx(math.sqrt((2 + 2 + 0) / 3))
    with pytest.raises(ValidationError):
        leader_tracking_error(c, x0, "median")
    with pytest.raises(ShapeError):
        formation_error(q, c[:2])


def test_hamiltonian_against_all_pairs_sum():
    rng = np.random.default_rng(2)
    q = rng.uniform(0, 25, (12, 2))
    p = rng.normal(size=(12, 2))
    iu = np.triu_indices(12, 1)
    z = pt.sigma_norm(q[iu[1]] - q[iu[0]], P.eps)
    brute = pt.psi_alpha(z, P).sum() + 0.5 * (p**2).sum()  # every unordered pair once
    assert hamiltonian(q, p, P) == pytest.approx(brute, rel=1e-12)
    # fixed-graph variant: edges of the graph, no cutoff
    g = path(12)
    e = g.edges()
    zz = pt.sigma_norm(q[e[:, 1]] - q[e[:, 0]], P.eps)
    assert hamiltonian(q, p, P, topology=g) == pytest.approx(
        pt.psi_fixed(zz, P).sum() + 0.5 * (p**2).sum(), rel=1e-12
    )
    np.testing.assert_allclose(
        hamiltonian(np.stack([q, q]), np.stack([p, 0 * p]), P),
        [brute, brute - 0.5 * (p**2).sum()],
        rtol=1e-12,
    )
    with pytest.raises(ShapeError):
        hamiltonian(q, p[:5], P)


def test_bad_shapes():
    with pytest.raises(ShapeError):
        velocity_mismatch(np.zeros(3))
    with pytest.raises(ShapeError):
        cohesion_radius(np.zeros((2, 2, 2, 2)))
    with pytest.raises(ValidationError):
        min_distance(np.zeros((1, 2)))
    with pytest.raises(ValidationError):
        relative_connectivity(topology=FixedTopology(np.zeros((1, 1))))


@pytest.mark.parametrize("block", [1 << 21, 7])  # one block of snapshots; several blocks
def test_batched_pair_metrics_match_per_snapshot_oracles(monkeypatch, block):
    """The all-pairs path of small groups, batched over snapshots, against per-snapshot
    oracles: Laplacian rank of the disk graph, brute-force distances, and the k-d tree path."""
    import l1coord.metrics.coordination as mc

    rng = np.random.default_rng(4)
    # 30 snapshots of 12 agents spread so that the disk graph has 1 to several components
    q = rng.uniform(0, 1, (30, 12, 2)) * np.linspace(5.0, 60.0, 30)[:, None, None]
    q[3, 1] = q[3, 0]  # two agents at the same place
    monkeypatch.setattr(mc, "_DENSE_BLOCK", block)
    r, d = 8.4, 7.0
    conn = relative_connectivity(q, r=r)
    energy = deviation_energy(q, d, r)
    dmin = min_distance(q)
    rank = [np.linalg.matrix_rank(ProximityTopology(r).at(q=s).laplacian()) / 11 for s in q]
    np.testing.assert_array_equal(conn, rank)
    assert conn.min() < 1.0 and conn.max() == 1.0  # both kinds of snapshot occur
    for s, e, m in zip(q, energy, dmin):
        dist = np.linalg.norm(s[:, None] - s[None], axis=2)[np.triu_indices(12, 1)]
        near = dist[dist < r]
        assert e == pytest.approx(((near - d) ** 2).sum() / (near.size + 1), rel=1e-13)
        assert m == pytest.approx(dist.min(), rel=1e-15, abs=0.0)
    assert dmin[3] == 0.0
    monkeypatch.setattr(mc, "_DENSE_MAX_AGENTS", 0)  # the k-d tree path
    np.testing.assert_array_equal(relative_connectivity(q, r=r), conn)
    np.testing.assert_allclose(deviation_energy(q, d, r), energy, rtol=1e-13)
    np.testing.assert_allclose(min_distance(q), dmin, rtol=1e-15)
