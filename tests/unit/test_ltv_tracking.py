"""Chapter 3: practical tracking for slowly varying systems (our choice) and gain tables."""

import numpy as np
import pytest
import sympy as sp

from l1coord.errors import ShapeError, ValidationError
from l1coord.ltv import (
    LTVDesign,
    LTVPlant,
    TrackingDesign,
    simulate_reference,
    table_control,
    tabulate,
)
from l1coord.ltv import examples as ex


def run(omega, *, horizon=12.0):
    e = ex.two_state(omega=omega, disturbance=False)
    design = e.design(check_points=51)
    tracking = TrackingDesign(design, e.output)
    table = tabulate(
        design, np.linspace(0.0, horizon, 2401), disturbance="ignore", tracking=tracking
    )
    te = np.linspace(0.0, horizon, 241)
    res = simulate_reference(e.plant, table, e.x0, (0.0, horizon), t_eval=te, reference=1.0)
    return e, tracking, res


def test_lti_plant_tracks_constant_reference_exactly():
    _, _, res = run(0.0)
    assert np.abs(res.x[res.t > 9.0, 0] - 1.0).max() < 1e-6


def test_tracking_error_grows_with_rate_and_respects_bound():
    errors = []
    for omega in (0.25, 0.5, 1.0, 2.0):
        _, tracking, res = run(omega)
        err = np.abs(res.x[:, 0] - 1.0)
        errors.append(err[res.t > 6.0].max())
        bound = tracking.error_bound(res.t, 1.0)
        e0 = np.linalg.norm(tracking.canonical_error(res.t[:1], res.x[:1], 1.0))
        assert np.all(err <= bound.envelope(res.t, e0))
    assert all(a < b for a, b in zip(errors, errors[1:]))
    assert errors[0] > 1e-3  # slowly varying, not LTI: a residual error remains


def test_output_error_is_mapped_canonical_error():
    e, tracking, res = run(1.0, horizon=4.0)
    eps = tracking.canonical_error(res.t, res.x, 1.0)
    data = tracking.design.evaluate(res.t)
    y_err = np.einsum("ij,tjk,tk->ti", e.output, data.T_inv, eps)[:, 0]
    assert np.allclose(y_err, res.x[:, 0] - 1.0, atol=1e-8)


def test_disturbance_offset_cancelled_for_lti_plant_with_constant_d():
    t = sp.Symbol("t")
    A = sp.Matrix([[-0.5, 1.4], [1.0, 0.2]])
    plant = LTVPlant.from_sympy(A, [0, 1], [0.4, -0.3], t=t)
    e = ex.two_state(omega=0.0)
    design = LTVDesign(plant, e.polynomials, horizon=(0.0, 10.0), check_points=11)
    te = np.linspace(0.0, 10.0, 101)
    out = {}
    for cancel in (True, False):
        tr = TrackingDesign(design, [[1.0, 0.0]], cancel_disturbance=cancel)
        tab = tabulate(
            design,
            np.linspace(0, 10, 501),
            disturbance="cancel" if cancel else "ignore",
            tracking=tr,
        )
        res = simulate_reference(plant, tab, e.x0, (0.0, 10.0), t_eval=te, reference=0.5)
        out[cancel] = np.abs(res.x[te > 8.0, 0] - 0.5).max()
    assert out[True] < 1e-5 and out[False] > 1e-2


def test_table_kernel_matches_design():
    e = ex.two_state()
    design = e.design(check_points=51)
    tr = TrackingDesign(design, e.output)
    grid = np.linspace(0.0, 2.0, 401)
    table = tabulate(design, grid, disturbance="estimate", tracking=tr)
    p = table.pack()
    row = np.zeros(table.row_length())
    x, r = np.array([0.2, -0.1]), np.array([0.7])
    dest = np.array([[0.1, 0.3], [0.2, -0.4]])
    K, F, G = tr.gains([grid[37]])
    u = np.zeros(1)
    table_control(grid[37], x, r, dest, p, row, u)
    expected = -K[0] @ x + F[0] @ r - np.einsum("aij,aj->i", G[:, 0], dest)
    assert np.allclose(u, expected, rtol=1e-12)
    # between grid points the kernel interpolates linearly (error ~ dt^2 |K''| / 8)
    tm = 0.5 * (grid[37] + grid[38])
    K, F, G = tr.gains([tm])
    table_control(tm, x, r, dest, p, row, u)
    expected = -K[0] @ x + F[0] @ r - np.einsum("aij,aj->i", G[:, 0], dest)
    assert np.allclose(u, expected, rtol=1e-3)


def test_bad_tracking_inputs():
    e = ex.two_state(omega=0.0, disturbance=False)
    design = e.design(check_points=11)
    with pytest.raises(ShapeError):
        TrackingDesign(design, [[1.0, 0.0, 0.0]])
    # an output with a zero at s = 0: C A^-1 b = 0 (independent of the design)
    A = e.plant.values("A", [0.0])[0]
    b = e.plant.values("B", [0.0])[0][:, 0]
    v = np.linalg.solve(A, b)
    C = np.array([[v[1], -v[0]]])
    with pytest.raises(ValidationError, match="DC gain"):
        TrackingDesign(design, C)
    with pytest.raises(ValidationError, match="cancel"):
        tabulate(design, np.linspace(0, 1, 11), disturbance="cancel")
