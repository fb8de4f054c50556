"""A cooperative law of the user's own, in the ideal network and inside the framework."""

import importlib.util
import pathlib

import numpy as np
import pytest

from l1coord.cooperative import Consensus, UserLaw, simulate_ideal
from l1coord.errors import KernelError, ParameterTypeError, ValidationError
from l1coord.framework import Framework, NominalTracker, simulate_framework
from l1coord.graphs import ProximityTopology, complete, cycle
from l1coord.models.agents import UserAgent

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"


def consensus_returned(t, q, p, prm, indptr, indices, weights, leader):
    # u_i = -sum_j a_ij ((q_i - q_j) + gamma (p_i - p_j)), written as the user would
    u = np.zeros_like(q)
    for i in range(q.shape[0]):
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            u[i] -= weights[e] * ((q[i] - q[j]) + prm[0] * (p[i] - p[j]))
    return u


def consensus_in_place(t, q, p, prm, indptr, indices, weights, leader, out):
    n, dim = q.shape
    for i in range(n):
        for k in range(dim):
            out[i, k] = 0.0
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            for k in range(dim):
                out[i, k] -= weights[e] * ((q[i, k] - q[j, k]) + prm[0] * (p[i, k] - p[j, k]))


def _example():
    spec = importlib.util.spec_from_file_location("example_user_law", EXAMPLES / "user_law.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# the law users copy from the example
cucker_smale = _example().cucker_smale


def double_integrator(t, x, u, p):
    return np.concatenate((x[2:4], u))


def _states(n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(-3, 3, (n, 2)), rng.normal(size=(n, 2))


@pytest.mark.parametrize("accel", [consensus_returned, consensus_in_place])
def test_user_consensus_equals_the_built_in_law(accel):
    # the same formula through the user path (return and in-place forms) and the library
    # kernel: equal up to the rounding of one accumulation order
    q0, p0 = _states(6, 1)
    kw = dict(topology=cycle(6), t_final=2.0, h=0.01, record_every=10)
    ref = simulate_ideal(Consensus(gamma=1.5), q0, p0, **kw)
    got = simulate_ideal(UserLaw(accel, params=[1.5]), q0, p0, **kw)
    assert got.status == ref.status == "success"
    np.testing.assert_allclose(got.q, ref.q, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got.p, ref.p, rtol=1e-12, atol=1e-12)
    plain = simulate_ideal(UserLaw(accel, params=[1.5]), q0, p0, compiled=False, **kw)
    np.testing.assert_array_equal(plain.q, got.q)


def test_cucker_smale_conserves_momentum_and_aligns():
    # on the complete graph psi is symmetric, so sum_i u_i = 0 (mean velocity constant),
    # and with beta < 1/2 the velocities align (Cucker and Smale 2007, Theorem 1)
    q0, p0 = _states(8, 2)
    law = UserLaw(cucker_smale, params=[4.0, 0.25])
    run = simulate_ideal(law, q0, p0, topology=complete(8), t_final=20.0, h=0.01, record_every=50)
    mean = run.p.mean(axis=1)
    np.testing.assert_allclose(mean, np.broadcast_to(p0.mean(axis=0), mean.shape), atol=1e-12)
    spread = np.linalg.norm(run.p - mean[:, None, :], axis=2).max(axis=1)
    assert spread[-1] < 0.05 * spread[0]
    assert np.all(np.diff(spread) <= 1e-12)  # the velocity spread never grows


def test_user_law_inside_the_framework_is_the_ideal_run(tmp_path):
    # the framework's ideal network reads only ideal states: with a user law it is the
    # ideal-only run of the same law, bit for bit, and the trackers follow it
    q0, p0 = _states(5, 3)
    law = UserLaw(cucker_smale, params=[2.0, 0.25])
    fw = Framework(
        law=law,
        topology=complete(5),
        agents=[
            UserAgent(f=double_integrator, dim=2, nominal=(np.zeros((2, 2)), np.eye(2)))
            for _ in range(5)
        ],
        tracker=NominalTracker(a_m=-10.0),
        q0=q0,
        p0=p0,
    )
    res = simulate_framework(fw, t_final=2.0, h=0.01, record_every=10)
    ideal = simulate_ideal(law, q0, p0, topology=complete(5), t_final=2.0, h=0.01, record_every=10)
    np.testing.assert_array_equal(res.q_ideal, ideal.q)
    np.testing.assert_array_equal(res.p_ideal, ideal.p)
    assert res.ok
    # both are the one result type, saved with named dimensions
    import xarray as xr

    from l1coord.sim import SimulationResult

    assert isinstance(res, SimulationResult) and isinstance(ideal, SimulationResult)
    # the same grid of record times (k h against j (10 h): equal up to rounding)
    np.testing.assert_allclose(ideal.time, res.time, rtol=0, atol=1e-12)
    with xr.open_dataset(res.save(tmp_path / "fw.nc")) as ds:
        assert ds["q"].dims == ds["q_ideal"].dims == ("time", "agent", "axis")
        assert ds["x"].dims == ("time", "agent", "state")
        assert ds["q_leader"].dims == ("time", "axis") and ds.attrs["status"] == "success"
        assert list(ds["axis"].values) == ["x", "y"] and ds["q"].attrs["units"] == "m"
        np.testing.assert_array_equal(ds["q_ideal"].values, ideal.q)
    with xr.open_dataset(ideal.save(tmp_path / "ideal.nc")) as ds:
        np.testing.assert_array_equal(ds["p"].values, res.p_ideal)
    # a double integrator under its exact nominal model lags its ideal agent only through
    # the first-order reference model (a_m = -10): errors of order max|u^c| / 10^2
    assert res.tracking_error().max() < 0.05


def test_user_law_bad_inputs_name_the_argument():
    with pytest.raises(ParameterTypeError, match="accel"):
        UserLaw(lambda t, q: q)
    with pytest.raises(ParameterTypeError, match="params|float"):
        UserLaw(cucker_smale, params="fast")

    def wrong_shape(t, q, p, prm, indptr, indices, weights, leader):
        return np.zeros(q.shape[0])

    q0, p0 = _states(4, 4)
    with pytest.raises(KernelError, match=r"wrong_shape.*shape \(4, 2\)"):
        simulate_ideal(UserLaw(wrong_shape), q0, p0, topology=cycle(4), t_final=0.1, h=0.01)
    ranged = UserLaw(cucker_smale, params=[1.0, 0.25], proximity_radius=2.0)
    with pytest.raises(ParameterTypeError, match="ProximityTopology"):
        simulate_ideal(ranged, q0, p0, topology=cycle(4), t_final=0.1, h=0.01)
    with pytest.raises(ValidationError, match="proximity_radius"):
        simulate_ideal(ranged, q0, p0, topology=ProximityTopology(3.0), t_final=0.1, h=0.01)
