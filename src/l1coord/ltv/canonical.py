r"""Canonical (Frobenius) transformation and time-varying eigenvalue assignment.

This implements the eigenvalue assignment of the dissertation's chapter 3 (section 3.2, and
the stabilization of disturbed systems of section 3.2.1), reconstructed from the chapter's
introduction (section 3.1) after Valasek & Olgac, "Efficient pole placement technique for
linear time-variant SISO systems" (IEE Proc. Control Theory Appl., 1995) and "Efficient
eigenvalue assignment for general linear MIMO systems" (Automatica 31(11), 1995).  For the plant
``x' = A(t) x + B(t) u + d(t)`` with ``n`` states and ``m`` inputs ``b_1 .. b_m``:

* controllability vectors ``q_(l,1) = b_l``, ``q_(l,k+1) = A q_(l,k) - q_(l,k)'``;
* controllability indices ``mu_1 .. mu_m`` by the lexicographic (Luenberger) search: visit
  ``q_(1,1), .., q_(m,1), q_(1,2), ..`` and keep each vector that is independent of those kept
  (once ``q_(l,k)`` depends on them, column ``l`` is finished).  One input gives ``mu = (n,)``.
  The indices are assumed **fixed over the horizon**; this is checked on a grid;
* ``Q = [q_(1,1) .. q_(1,mu_1) | .. | q_(m,1) .. q_(m,mu_m)]`` uniformly nonsingular (checked
  on the grid, reporting the time and smallest singular value where it fails);
* ``t_(j,1)`` = row ``sigma_j = mu_1 + .. + mu_j`` of ``Q^-1``,
  ``t_(j,k+1) = t_(j,k) A + t_(j,k)'``,
  ``T = [t_(1,1); ..; t_(1,mu_1); ..; t_(m,mu_m)]``.  Then ``z = T x`` is in block Frobenius
  form: ``z_(j,k)' = z_(j,k+1)`` for ``k < mu_j`` (``t_(j,k) B = 0``) and
  ``z_(j,mu_j)' = t_(j,mu_j+1) x + Gamma_j u``, ``Gamma = [t_(j,mu_j) B]_j`` nonsingular; for
  one input ``T b = e_n`` and ``Gamma = 1``;
* time-varying Ackermann gain for the desired polynomial of block ``j``,
  ``s^mu_j + p_(j,mu_j-1) s^(mu_j-1) + .. + p_(j,0)``:
  ``K(t) = Gamma^-1 [t_(j,mu_j+1) + sum_i p_(j,i) t_(j,i+1)]_j``, control ``u = -K(t) x``; the
  closed loop in ``z`` is the constant block-companion matrix, i.e.
  ``(T A_cl + T') T^-1 = blockdiag(companion(p_j))`` with ``A_cl = A - B K``;
* disturbance cancellation (section 3.2.1): ``xi_(j,1) = z_(j,1)``, ``xi_(j,k+1) = xi_(j,k)'``,
  i.e. ``xi = T x + w`` with ``w_(j,1) = 0``, ``w_(j,k+1) = w_(j,k)' + t_(j,k) d``; the
  disturbance collects in the last row of each block, and
  ``u = -K x - Gamma^-1 sum_a L_a d^(a)`` cancels it, leaving ``xi' = blockdiag(companion) xi``.
  Because ``T`` and ``T^-1`` are uniformly bounded and ``w`` is bounded when ``d`` and its first
  ``mu - 1`` derivatives are, ``x = T^-1 (xi - w)`` stays bounded.

Derivatives of ``A``, ``B``, ``d`` come from the plant (exact on the SymPy path); ``Q^-1`` and
all derivatives of ``t_(j,k)`` are built **numerically** from the derivatives of ``Q`` by the
Leibniz rule (see ``l1coord.ltv._jets``), never by symbolic inversion.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from math import comb

import numpy as np
import scipy.linalg

from .._validate import as_vector, finite_float, positive, positive_int
from ..errors import ParameterTypeError, ShapeError, ValidationError, describe
from ._jets import jet_inv, jet_mul, jet_shift
from .plant import LTVPlant

__all__ = [
    "DesiredPolynomial",
    "block_companion",
    "controllability_indices",
    "CanonicalData",
    "LTVDesign",
    "frozen_time_gain",
]


@dataclass(frozen=True)
class DesiredPolynomial:
    r"""Monic Hurwitz polynomial ``s^n + p_(n-1) s^(n-1) + .. + p_0``.

    Parameters
    ----------
    coefficients : array_like
        ``[1, p_(n-1), .., p_0]`` (descending powers, as :func:`numpy.poly`), leading 1.

    Raises
    ------
    ValidationError
        Not monic, degree below 1, or a root with non-negative real part.
    """

    coefficients: np.ndarray

    def __post_init__(self):
        c = as_vector("coefficients", self.coefficients)
        if c.size < 2:
            raise ValidationError(
                describe("coefficients", "a polynomial of degree >= 1", c.tolist())
            )
        if c[0] != 1.0:
            raise ValidationError(
                describe(
                    "coefficients",
                    "a monic polynomial (leading 1)",
                    c.tolist(),
                    hint="divide by the leading coefficient",
                )
            )
        roots = np.roots(c)
        if np.any(roots.real >= 0):
            raise ValidationError(
                describe(
                    "coefficients",
                    "a Hurwitz polynomial (every root with negative real part)",
                    f"roots {np.round(roots, 6).tolist()}",
                )
            )
        object.__setattr__(self, "coefficients", c)

    @classmethod
    def from_roots(cls, roots) -> DesiredPolynomial:
        """Polynomial with the given roots (complex roots in conjugate pairs)."""
        r = np.atleast_1d(np.asarray(roots, dtype=complex))
        if r.ndim != 1 or r.size < 1 or not np.all(np.isfinite(r)):
            raise ValidationError(describe("roots", "a non-empty list of finite numbers", roots))
        c = np.poly(r)
        scale = max(1.0, float(np.abs(c).max()))
        if np.any(np.abs(c.imag) > 1e-9 * scale):
            raise ValidationError(describe("roots", "complex roots in conjugate pairs", r.tolist()))
        return cls(c.real.copy())

    @property
    def degree(self) -> int:
        return self.coefficients.size - 1

    @property
    def p(self) -> np.ndarray:
        """Ascending coefficients ``[p_0, .., p_(n-1)]``."""
        return self.coefficients[:0:-1].copy()

    @property
    def roots(self) -> np.ndarray:
        return np.roots(self.coefficients)

    def companion(self) -> np.ndarray:
        """Frobenius companion matrix: ones above the diagonal, last row ``-[p_0 .. p_(n-1)]``."""
        n = self.degree
        C = np.zeros((n, n))
        C[:-1, 1:] = np.eye(n - 1)
        C[-1] = -self.p
        return C


def _as_polynomials(polynomials) -> tuple[DesiredPolynomial, ...]:
    if isinstance(polynomials, DesiredPolynomial):
        return (polynomials,)
    if (
        isinstance(polynomials, Sequence)
        and polynomials
        and all(isinstance(p, DesiredPolynomial) for p in polynomials)
    ):
        return tuple(polynomials)
    raise ParameterTypeError(
        describe(
            "polynomials", "a DesiredPolynomial or a sequence of them (one per input)", polynomials
        )
    )


def block_companion(polynomials) -> np.ndarray:
    """``blockdiag(companion(p_1), .., companion(p_m))``: the assigned closed loop."""
    return scipy.linalg.block_diag(*[p.companion() for p in _as_polynomials(polynomials)])


def _check_grid(horizon, check_points) -> tuple[tuple[float, float], int, np.ndarray]:
    if not isinstance(horizon, (tuple, list)) or len(horizon) != 2:
        raise ParameterTypeError(describe("horizon", "a pair (t0, t1)", horizon))
    t0, t1 = finite_float("horizon[0]", horizon[0]), finite_float("horizon[1]", horizon[1])
    if not t1 > t0:
        raise ValidationError(describe("horizon", "t1 > t0", horizon))
    npts = positive_int("check_points", check_points)
    if npts < 2:
        raise ValidationError(describe("check_points", "at least 2", check_points))
    return (t0, t1), npts, np.linspace(t0, t1, npts)


def _controllability_vectors(
    plant: LTVPlant, times: np.ndarray, count: int, order: int = 0
) -> list[list[np.ndarray]]:
    """Jets ``q[l][b-1]`` (order ``order``) of ``q_(l,b)``, ``b = 1..count``."""
    top = order + count - 1
    Bj = plant.derivatives("B", times, top)
    Aj = plant.derivatives("A", times, max(top - 1, 0))
    out = []
    for l in range(plant.n_inputs):
        q = Bj[:, :, :, l : l + 1]
        col = [q]
        for _ in range(count - 1):
            o = q.shape[0] - 2
            q = jet_mul(Aj, q, o) - jet_shift(q)[: o + 1]
            col.append(q)
        out.append([c[: order + 1] for c in col])
    return out


def _select(vectors: list[np.ndarray], n: int, m: int, rtol: float) -> tuple[int, ...]:
    """Lexicographic search at one time; ``vectors[l][b]`` are columns (n,)."""
    kept: list[np.ndarray] = []
    mu = [0] * m
    done = [False] * m
    for b in range(n):
        for l in range(m):
            if done[l] or len(kept) == n:
                continue
            v = vectors[l][b]
            cand = np.column_stack(kept + [v])
            norms = np.linalg.norm(cand, axis=0)
            if norms[-1] == 0.0:
                done[l] = True
                continue
            sv = np.linalg.svd(cand / norms, compute_uv=False)
            if sv[-1] > rtol:
                kept.append(v)
                mu[l] += 1
            else:
                done[l] = True
    return tuple(mu)


def controllability_indices(plant: LTVPlant, times, *, rtol: float = 1e-8) -> tuple[int, ...]:
    """Controllability indices ``(mu_1 .. mu_m)`` of the LTV plant, required fixed on ``times``.

    Uses the time-varying controllability vectors ``q_(l,k+1) = A q_(l,k) - q_(l,k)'`` and the
    lexicographic search (Valasek & Olgac 1995, MIMO; dissertation section 3.2).  Independence
    is decided by the smallest singular value of the column-normalised candidate matrix
    against ``rtol``.

    Raises
    ------
    ValidationError
        The plant is not controllable at some grid time (fewer than ``n`` independent vectors;
        time and smallest singular value reported), or the indices change over the grid (the
        construction assumes fixed indices).
    """
    rtol = positive("rtol", rtol)
    times = np.atleast_1d(np.asarray(times, dtype=np.float64))
    n, m = plant.n_states, plant.n_inputs
    vecs = _controllability_vectors(plant, times, n)
    first = None
    for i, t in enumerate(times):
        at = [[vecs[l][b][0, i, :, 0] for b in range(n)] for l in range(m)]
        mu = _select(at, n, m, rtol)
        if sum(mu) < n:
            full = np.column_stack([at[l][b] for b in range(n) for l in range(m)])
            sv = np.linalg.svd(full, compute_uv=False)
            raise ValidationError(
                describe(
                    "plant",
                    "a plant controllable at every time of the horizon",
                    f"only {sum(mu)} of {n} independent controllability vectors at "
                    f"t={float(t)!r} (smallest singular value of the controllability vectors "
                    f"{sv[n - 1]:.3e})",
                )
            )
        if first is None:
            first = (t, mu)
        elif mu != first[1]:
            raise ValidationError(
                describe(
                    "plant",
                    "controllability indices fixed over the horizon (the MIMO construction "
                    "assumes it)",
                    f"indices {first[1]} at t={float(first[0])!r} but {mu} at t={float(t)!r}",
                )
            )
    return first[1]


@dataclass(frozen=True, eq=False)
class CanonicalData:
    r"""Everything the closed loop needs at a grid of times (result of :meth:`LTVDesign.evaluate`).

    Attributes
    ----------
    times : (nt,)
    T, T_dot : (nt, n, n)
        Transformation ``z = T x`` and its derivative.
    T_inv : (nt, n, n)
    Gamma : (nt, m, m)
        Rows ``sigma_j`` of ``T B``.
    K : (nt, m, n)
        Gain of ``u = -K x``.
    G : (q, nt, m, n)
        Cancellation gains: ``u_d = -sum_a G[a] d^(a)``, ``q = max mu``.
    W : (q, nt, n, n)
        Offsets of the canonical state: ``xi = T x + sum_a W[a] d^(a)``.
    A, B : (nt, n, n), (nt, n, m)
        Plant data on the grid.
    """

    times: np.ndarray
    T: np.ndarray
    T_dot: np.ndarray
    T_inv: np.ndarray
    Gamma: np.ndarray
    K: np.ndarray
    G: np.ndarray
    W: np.ndarray
    A: np.ndarray
    B: np.ndarray


@dataclass(frozen=True, eq=False)
class LTVDesign:
    r"""Time-varying eigenvalue assignment with disturbance cancellation (chapter 3).

    Parameters
    ----------
    plant : LTVPlant
    polynomials : DesiredPolynomial or sequence of them
        One desired polynomial per input; block ``j`` has degree ``mu_j`` (for one input,
        degree ``n``).
    horizon : (t0, t1)
        Interval on which the assumptions (fixed indices, uniformly nonsingular ``Q``,
        nonsingular ``Gamma``) are checked, on ``check_points`` equally spaced times.
    check_points : int
    rtol : float
        Rank tolerance: ``Q(t)`` counts as singular when
        ``sigma_min(Q) <= rtol * sigma_max(Q)``.

    Notes
    -----
    The construction and equations are those of the module docstring (Valasek & Olgac 1995;
    dissertation sections 3.2 and 3.2.1, reconstructed).  The control is ``u = -K(t) x``
    (minus sign), plus the cancellation term ``-Gamma^-1 sum_a L_a d^(a)`` when ``d`` is known.
    """

    plant: LTVPlant
    polynomials: tuple
    horizon: tuple = (0.0, 10.0)
    check_points: int = 401
    rtol: float = 1e-8
    indices: tuple = field(init=False)
    min_singular_value: float = field(init=False)
    min_singular_time: float = field(init=False)

    def __post_init__(self):
        if not isinstance(self.plant, LTVPlant):
            raise ParameterTypeError(describe("plant", "an LTVPlant", self.plant))
        polys = _as_polynomials(self.polynomials)
        object.__setattr__(self, "polynomials", polys)
        horizon, npts, grid = _check_grid(self.horizon, self.check_points)
        object.__setattr__(self, "horizon", horizon)
        object.__setattr__(self, "check_points", npts)
        rtol = positive("rtol", self.rtol)
        object.__setattr__(self, "rtol", rtol)
        m = self.plant.n_inputs
        if len(polys) != m:
            raise ShapeError(
                describe(
                    "polynomials", f"{m} desired polynomial(s), one per input", f"{len(polys)}"
                )
            )
        mu = controllability_indices(self.plant, grid, rtol=rtol)
        degs = tuple(p.degree for p in polys)
        if degs != mu:
            raise ShapeError(
                describe(
                    "polynomials", f"degrees {mu} (the controllability indices)", f"degrees {degs}"
                )
            )
        object.__setattr__(self, "indices", mu)
        Q = self._Q_jet(grid, 0)[0]
        sv = np.linalg.svd(Q, compute_uv=False)
        ratio = sv[:, -1] / sv[:, 0]
        i = int(np.argmin(ratio))
        object.__setattr__(self, "min_singular_value", float(sv[i, -1]))
        object.__setattr__(self, "min_singular_time", float(grid[i]))
        if ratio[i] <= rtol:
            raise ValidationError(
                describe(
                    "plant",
                    "a uniformly nonsingular controllability matrix Q(t) on the horizon",
                    f"smallest singular value {sv[i, -1]:.3e} (relative {ratio[i]:.3e}) at "
                    f"t={float(grid[i])!r}",
                )
            )
        data = self.evaluate(grid)
        gsv = np.linalg.svd(data.Gamma, compute_uv=False)
        j = int(np.argmin(gsv[:, -1] / gsv[:, 0]))
        if gsv[j, -1] <= rtol * gsv[j, 0]:
            raise ValidationError(
                describe(
                    "plant",
                    "a nonsingular input matrix Gamma(t) of the canonical form",
                    f"smallest singular value {gsv[j, -1]:.3e} at t={float(grid[j])!r}",
                )
            )

    # ------------------------------------------------------------------ properties
    @property
    def n_states(self) -> int:
        return self.plant.n_states

    @property
    def n_inputs(self) -> int:
        return self.plant.n_inputs

    @property
    def max_index(self) -> int:
        """``max mu``; the cancellation needs ``d`` differentiable ``max_index - 1`` times."""
        return max(self.indices)

    def closed_loop_matrix(self) -> np.ndarray:
        """The assigned constant closed loop in canonical coordinates (block companion)."""
        return block_companion(self.polynomials)

    def input_rows(self) -> np.ndarray:
        """Indices ``sigma_j - 1`` (0-based) of the rows where the inputs enter."""
        return np.cumsum(self.indices) - 1

    # ------------------------------------------------------------------ computation
    def _Q_jet(self, times: np.ndarray, order: int) -> np.ndarray:
        mu = self.indices
        vecs = _controllability_vectors(self.plant, times, max(mu), order)
        cols = [vecs[l][b] for l in range(self.n_inputs) for b in range(mu[l])]
        return np.concatenate(cols, axis=-1)

    def evaluate(self, times) -> CanonicalData:
        """Transformation, gains and cancellation gains on ``times`` (see :class:`CanonicalData`).

        Raises
        ------
        ValidationError
            ``Q`` is singular at one of the times.
        """
        times = np.atleast_1d(np.asarray(times, dtype=np.float64))
        if times.ndim != 1 or not np.all(np.isfinite(times)):
            raise ValidationError(describe("times", "a finite 1-D array", times))
        mu, n, m = self.indices, self.n_states, self.n_inputs
        q = max(mu)
        Qj = self._Q_jet(times, q)
        sv = np.linalg.svd(Qj[0], compute_uv=False)
        bad = sv[:, -1] <= self.rtol * sv[:, 0]
        if np.any(bad):
            i = int(np.argmax(bad))
            raise ValidationError(
                describe(
                    "times",
                    "times where Q(t) is nonsingular",
                    f"smallest singular value {sv[i, -1]:.3e} at t={float(times[i])!r}",
                )
            )
        Yj = jet_inv(Qj)
        Aj = self.plant.derivatives("A", times, q)
        Bj = self.plant.derivatives("B", times, 0)
        sigma = np.cumsum(mu)
        tj: list[list[np.ndarray]] = []  # tj[j][k-1]: jet of t_(j,k), k = 1..mu_j+1
        for j in range(m):
            t1 = Yj[:, :, sigma[j] - 1 : sigma[j], :]
            rows = [t1]
            for _ in range(mu[j]):
                cur = rows[-1]
                o = cur.shape[0] - 2
                rows.append(jet_mul(cur, Aj, o) + jet_shift(cur)[: o + 1])
            tj.append(rows)
        T = np.concatenate([tj[j][k][0] for j in range(m) for k in range(mu[j])], axis=-2)
        T_dot = np.concatenate([tj[j][k][1] for j in range(m) for k in range(mu[j])], axis=-2)
        TB = T @ Bj[0]
        Gamma = TB[:, sigma - 1, :]
        Gi = np.linalg.inv(Gamma)
        nt = times.size
        R = np.empty((nt, m, n))
        L = np.zeros((q, nt, m, n))
        W = np.zeros((q, nt, n, n))

        def wcoef(j: int, k: int, a: int) -> np.ndarray:
            # coefficient of d^(a) in w_(j,k) = sum_{i=1}^{k-1} (t_(j,i) d)^(k-1-i)
            acc = np.zeros((nt, 1, n))
            for i in range(1, k - a):
                acc += comb(k - 1 - i, a) * tj[j][i - 1][k - 1 - i - a]
            return acc

        start = 0
        for j in range(m):
            p = self.polynomials[j].p
            R[:, j] = (tj[j][mu[j]][0] + sum(p[i] * tj[j][i][0] for i in range(mu[j])))[:, 0]
            for a in range(mu[j]):
                row = wcoef(j, mu[j] + 1, a) + sum(p[i] * wcoef(j, i + 1, a) for i in range(mu[j]))
                L[a, :, j] = row[:, 0]
                for k in range(1, mu[j] + 1):
                    W[a, :, start + k - 1] = wcoef(j, k, a)[:, 0]
            start += mu[j]
        K = Gi @ R
        G = Gi[None] @ L
        return CanonicalData(
            times=times,
            T=T,
            T_dot=T_dot,
            T_inv=np.linalg.inv(T),
            Gamma=Gamma,
            K=K,
            G=G,
            W=W,
            A=Aj[0],
            B=Bj[0],
        )

    def gain(self, times) -> np.ndarray:
        """``K(t)`` on ``times``: ``(nt, m, n)``; the control is ``u = -K(t) x``."""
        return self.evaluate(times).K

    def transformation(self, times) -> np.ndarray:
        """``T(t)`` on ``times``: ``(nt, n, n)``, ``z = T x``."""
        return self.evaluate(times).T

    def disturbance_derivatives(self, times) -> np.ndarray:
        """``d^(a)(t)``, ``a = 0 .. max_index - 1``, from the plant: ``(q, nt, n)``."""
        return self.plant.derivatives("d", times, self.max_index - 1)[..., 0]

    def canonical_state(self, times, states, *, disturbance: bool = True) -> np.ndarray:
        """``xi = T x + w`` (``w`` from the plant's known ``d``; ``w = 0`` without it).

        Parameters
        ----------
        times : (nt,)
        states : (nt, n)
        disturbance : bool
            Include ``w``; requires a plant with ``d``.
        """
        data = self.evaluate(times)
        x = np.asarray(states, dtype=np.float64)
        if x.shape != (data.times.size, self.n_states):
            raise ShapeError(
                describe(
                    "states", f"shape ({data.times.size}, {self.n_states})", f"shape {x.shape}"
                )
            )
        xi = np.einsum("tij,tj->ti", data.T, x)
        if disturbance and self.plant.d is not None:
            dd = self.disturbance_derivatives(data.times)
            xi = xi + np.einsum("atij,atj->ti", data.W, dd)
        return xi

    def feedforward(self, times) -> np.ndarray:
        """Cancellation input ``u_d(t) = -sum_a G_a d^(a)`` for the known ``d``: ``(nt, m)``."""
        data = self.evaluate(times)
        if self.plant.d is None:
            return np.zeros((data.times.size, self.n_inputs))
        dd = self.disturbance_derivatives(data.times)
        return -np.einsum("atij,atj->ti", data.G, dd)

    def control(self, t: float, x, *, cancel_disturbance: bool = True) -> np.ndarray:
        """Control law ``u(t, x) = -K(t) x + u_d(t)`` at one time (``u_d`` if requested).

        ``u_d = -Gamma^-1 sum_a L_a d^(a)`` is the cancellation term of section 3.2.1; it needs the
        plant's ``d`` (``cancel_disturbance=False`` gives the pure feedback ``-K x``).
        """
        t = finite_float("t", t)
        x = as_vector("x", x, self.n_states)
        data = self.evaluate([t])
        u = -data.K[0] @ x
        if cancel_disturbance and self.plant.d is not None:
            u = u + self.feedforward([t])[0]
        return u


def frozen_time_gain(plant: LTVPlant, polynomials, times) -> np.ndarray:
    r"""Frozen-time (pointwise LTI) pole-placement gain, the classical baseline.

    At each ``t`` the pair ``(A(t), B(t))`` is treated as constant.  One input: Ackermann's
    formula ``k^T = e_n^T [b, A b, .., A^(n-1) b]^-1 p(A)``; several inputs:
    :func:`scipy.signal.place_poles` with the roots of all polynomials.  Frozen-time stability
    at every ``t`` does **not** imply stability of the time-varying loop (see
    :func:`l1coord.ltv.examples.markus_yamabe`).

    Returns
    -------
    ndarray
        ``(nt, m, n)``; the control is ``u = -K x``.
    """
    polys = _as_polynomials(polynomials)
    times = np.atleast_1d(np.asarray(times, dtype=np.float64))
    A = plant.values("A", times)
    B = plant.values("B", times)
    n, m = plant.n_states, plant.n_inputs
    if sum(p.degree for p in polys) != n:
        raise ShapeError(describe("polynomials", f"total degree {n}", sum(p.degree for p in polys)))
    K = np.empty((times.size, m, n))
    for i in range(times.size):
        if m == 1:
            b = B[i]
            ctrb = np.hstack([np.linalg.matrix_power(A[i], k) @ b for k in range(n)])
            c = polys[0].coefficients
            pA = sum(c[k] * np.linalg.matrix_power(A[i], n - k) for k in range(n + 1))
            K[i] = np.linalg.solve(ctrb.T, np.eye(n)[:, -1]) @ pA
        else:
            import scipy.signal  # (on first use: it takes most of a second to import)

            roots = np.concatenate([p.roots for p in polys])
            K[i] = scipy.signal.place_poles(A[i], B[i], roots).gain_matrix
    return K
