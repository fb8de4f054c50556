"""The network study of a sweep: curves from a sweep Dataset, its table and figure."""

import numpy as np
import xarray as xr

from l1coord.sweeps.spec import SweepSpec
from l1coord.sweeps.study import network_curves, write_studies


def _dataset():
    tau = np.array([0.0, 0.05, 0.1])
    p = np.array([0.0, 0.2])
    seed = np.array([0, 1])
    shape = (3, 2, 2)
    rng = np.random.default_rng(0)
    l1 = rng.uniform(size=shape)
    nom = rng.uniform(size=shape)
    status = np.full(shape, "success", dtype=object)
    status[2, 1, 0] = "diverged"
    dims = ("tau", "p_loss", "seed")
    ds = xr.Dataset(
        {
            "coordination_error_vs_perfect_network.l1.final": (dims, l1),
            "coordination_error_vs_perfect_network.nominal.final": (dims, nom),
            "status": (dims, status),
        },
        coords={"tau": tau, "p_loss": p, "seed": seed},
    )
    return ds, l1, nom


def test_curves_are_means_over_the_successful_seeds():
    ds, l1, nom = _dataset()
    curves = network_curves(ds)
    assert [(c.tracker, c.fixed["p_loss"]) for c in curves] == [
        ("l1", 0.0),
        ("l1", 0.2),
        ("nominal", 0.0),
        ("nominal", 0.2),
    ]
    c = curves[1]
    assert c.axis == "tau"
    np.testing.assert_allclose(c.error[:2], l1[:2, 1].mean(axis=1))
    assert c.error[2] == l1[2, 1, 1]  # the diverged seed is left out
    np.testing.assert_allclose(curves[2].error, nom[:, 0].mean(axis=1))


def test_a_network_sweep_writes_the_table_and_the_figure(tmp_path):
    ds, _, _ = _dataset()
    sweep = SweepSpec("ch7-consensus-network", grid={"tau": [0.0, 0.05, 0.1], "p_loss": [0.0, 0.2]})
    files = write_studies(sweep, ds, tmp_path)
    assert set(files) == {"network_study.csv", "figures/network_study.png"}
    rows = (tmp_path / "network_study.csv").read_text().splitlines()
    assert rows[0] == "tracker,p_loss,tau,mean_final_coordination_error"
    assert len(rows) == 1 + 4 * 3
    assert (tmp_path / "figures" / "network_study.png").stat().st_size > 1000
