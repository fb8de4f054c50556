"""Flocking laws on ideal agents (dissertation ch. 6; Olfati-Saber, IEEE TAC 51(3), 2006).

Ideal agents are double integrators ``q_i' = p_i``, ``p_i' = u_i``.  Every kernel
has the uniform signature of :mod:`l1coord.cooperative`::

    status = kernel(t, q, p, prm, indptr, indices, weights, leader, out)

``q, p, out`` of shape ``(N, dim)``; ``prm`` from the law's ``pack()``; CSR
``(indptr, indices, weights)``: row ``i`` lists the agents ``i`` listens to (for
the proximity laws, the agents within ``r``, weight 1, from
:mod:`l1coord.cooperative.neighbors`); ``leader = [q_r, p_r, a_r]`` (length
``3 dim``).  ``out`` receives ``u``; the return value is ``-1``, or the index of
an agent found in collision (coincident with a neighbour, or inside an obstacle)
— the force there is not defined and must not be trusted.

Laws
----
Algorithm 1 (Olfati-Saber eq. (23)), :class:`FlockingAlgorithm1`::

    u_i = sum_j w_ij phi_alpha(||q_j - q_i||_sigma) n_ij + sum_j w_ij a_ij(q) (p_j - p_i)
    n_ij = (q_j - q_i)/sqrt(1 + eps ||q_j - q_i||^2),  a_ij = rho_h(||q_j - q_i||_sigma / r_alpha)

Algorithm 2 (eq. (24)), :class:`FlockingAlgorithm2`: Algorithm 1 plus the
navigational feedback ``-c1 (q_i - q_r) - c2 (p_i - p_r)`` to the gamma-agent.

Algorithm 3 (section VII, eq. (59)), :class:`FlockingAlgorithm3`: gains
``c1_alpha, c2_alpha`` on the alpha terms, beta-agents of spheres and walls::

    u_i += c1_beta sum_k phi_beta(||qh_ik - q_i||_sigma) nh_ik + c2_beta sum_k b_ik (ph_ik - p_i)
    b_ik = rho_h(||qh_ik - q_i||_sigma / d_beta),  k with ||qh_ik - q_i|| < r'

with, for a ball (centre ``y``, radius ``R``), ``mu = R/||q_i - y||``,
``a = (q_i - y)/||q_i - y||``, ``qh = mu q_i + (1 - mu) y``,
``ph = mu (I - a a^T) p_i``; for a wall (point ``y``, unit normal ``a`` into
free space), ``qh = q_i - ((q_i - y).a) a``, ``ph = (I - a a^T) p_i``; plus the
gamma term ``-c1 (q_i - q_r) - c2 (p_i - p_r)`` (or ``-c1 sigma_1(q_i - q_r)``,
``sigma_1(z) = z/sqrt(1 + ||z||^2)``, with ``bounded_navigation``).

Fixed graph (our ``ch6-flocking-fixed`` variant), :class:`FixedGraphFlocking`::

    u_i = sum_j w_ij [phi(||q_j - q_i||_sigma - d_alpha) n_ij + (p_j - p_i)]  (+ gamma term)

without the ``rho_h`` cutoff, so an edge keeps its force beyond ``r``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit, prange
from numba.extending import overload, register_jitable

from .._validate import as_array, as_vector, positive
from ..errors import ParameterTypeError, ShapeError, ValidationError, describe
from ..graphs import FixedTopology, ProximityTopology, SwitchingTopology
from ..potentials import (
    N_FLOCKING_PARAMS,
    P_A,
    P_B,
    P_C,
    P_C1,
    P_C2,
    P_D_ALPHA,
    P_D_BETA_SIGMA,
    P_EPS,
    P_H_ALPHA,
    P_H_BETA,
    P_R_ALPHA,
    P_R_BETA,
    FlockingParams,
    _cos_quarter,
    bump_s,
    phi_beta_s,
    phi_s,
    sigma_factor_r2,
    sigma_norm_r2,
)
from .base import CooperativeLaw, library_law_kernels
from .neighbors import _threaded, parallel_parts

__all__ = [
    "FlockingAlgorithm1",
    "FlockingAlgorithm2",
    "FlockingAlgorithm3",
    "FixedGraphFlocking",
    "flocking_alpha_accel",
    "flocking_gamma_accel",
    "flocking_beta_accel",
    "flocking_fixed_accel",
    "flocking_alpha_symmetric_accel",
    "flocking_gamma_symmetric_accel",
    "flocking_beta_symmetric_accel",
    "flocking_alpha_threaded_accel",
    "flocking_gamma_threaded_accel",
    "flocking_beta_threaded_accel",
    "ALG3_HEADER",
]

ALG3_HEADER = N_FLOCKING_PARAMS + 8
"""Offset of the obstacle data in :meth:`FlockingAlgorithm3.pack`."""


# ------------------------------------------------------------------------------------
# kernels
# ------------------------------------------------------------------------------------
@register_jitable
def _alpha_pair(r2, eps, apb, amb, c, h, d_alpha, inv_ra, kb):
    # (phi_alpha(z) / sqrt(1 + eps r2), rho_h(z / r_alpha)) of one pair, z = ||q_j - q_i||_sigma:
    # one sigma-norm root, one bump polynomial and one sigmoid root per pair; (0, 0) beyond r
    root = math.sqrt(1.0 + eps * r2)
    z = r2 / (root + 1.0)
    x = z * inv_ra
    if x >= 1.0:
        return 0.0, 0.0
    rho = 1.0
    if x >= h:
        cq = _cos_quarter((x - h) * kb)  # rho_h = cos^2(pi (x - h) / (2 (1 - h)))
        rho = cq * cq
    s = z - d_alpha + c
    return rho * 0.5 * (apb * s / math.sqrt(1.0 + s * s) + amb) / root, rho


@register_jitable
def _alpha_constants(prm):
    h = prm[P_H_ALPHA]
    return (
        prm[P_EPS],
        prm[P_A] + prm[P_B],
        prm[P_A] - prm[P_B],
        prm[P_C],
        h,
        prm[P_D_ALPHA],
        1.0 / prm[P_R_ALPHA],
        0.5 * math.pi / (1.0 - h),
    )


@register_jitable
def _alpha_terms(q, p, prm, indptr, indices, weights, out, c1a, c2a):
    # every entry of row i adds its term, times its weight, to out[i], rows ascending,
    # entries in order (see _alpha_sum)
    return _alpha_sum(q, p, prm, indptr, indices, weights, out, c1a, c2a, False)


_PAIR_BLOCK = 256  # pairs per block of the vectorised evaluation

_PAIR_BLOCK_MIN = 16


@register_jitable
def _alpha_pairs(r2, rho, count, eps, apb, amb, c, h, d_alpha, inv_ra, kb):
    # _alpha_pair of r2[:count] without branches, in place: the g of each pair into r2, its
    # rho_h into rho.  For x < 1 these are _alpha_pair's operations (below h the bump's
    # polynomial at 0 is exactly 1); for x >= 1, rho = 0 and the caller skips the pair as
    # it skips _alpha_pair's (0, 0).  Compiled with error_model="numpy" the loop is
    # vectorised; Python's error model checks every division for zero, which keeps it
    # scalar, and no divisor here can be zero (each is at least 1).
    for e in range(count):
        root = math.sqrt(1.0 + eps * r2[e])
        z = r2[e] / (root + 1.0)
        x = z * inv_ra
        cq = _cos_quarter(max(x - h, 0.0) * kb)
        b = 0.0 if x >= 1.0 else cq * cq
        s = z - d_alpha + c
        r2[e] = b * 0.5 * (apb * s / math.sqrt(1.0 + s * s) + amb) / root
        rho[e] = b


_VECTORISED: list = []


def _pair_block(r2, rho, count, eps, apb, amb, c, h, d_alpha, inv_ra, kb):
    """The pair terms of one block (:func:`_alpha_pairs`).

    Compiled code calls :func:`_alpha_pairs` compiled on its own with
    ``error_model="numpy"``, so the loop is vectorised; plain Python runs the plain
    function.
    """
    _alpha_pairs(r2, rho, count, eps, apb, amb, c, h, d_alpha, inv_ra, kb)


@overload(_pair_block)
def _pair_block_compiled(r2, rho, count, eps, apb, amb, c, h, d_alpha, inv_ra, kb):
    if not _VECTORISED:
        _VECTORISED.append(njit(error_model="numpy")(_alpha_pairs))
    fn = _VECTORISED[0]

    def impl(r2, rho, count, eps, apb, amb, c, h, d_alpha, inv_ra, kb):
        fn(r2, rho, count, eps, apb, amb, c, h, d_alpha, inv_ra, kb)

    return impl


@register_jitable
def _alpha_rows_2d(q, p, i0, i1, indptr, indices, out, c1a, c2a, consts, status):
    # the pair terms of the upper entries (j > i) of rows i0 .. i1 - 1, one pair at a time
    eps, apb, amb, c, h, d_alpha, inv_ra, kb = consts
    for i in range(i0, i1):
        qi0 = q[i, 0]
        qi1 = q[i, 1]
        pi0 = p[i, 0]
        pi1 = p[i, 1]
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            if j <= i:
                continue
            d0 = q[j, 0] - qi0
            d1 = q[j, 1] - qi1
            r2 = d0 * d0 + d1 * d1
            if r2 == 0.0 and status < 0:
                status = i
            g, rho = _alpha_pair(r2, eps, apb, amb, c, h, d_alpha, inv_ra, kb)
            if rho == 0.0:
                continue
            g = c1a * 1.0 * g
            aij = c2a * 1.0 * rho
            f0 = g * d0 + aij * (p[j, 0] - pi0)
            f1 = g * d1 + aij * (p[j, 1] - pi1)
            out[i, 0] += f0
            out[i, 1] += f1
            out[j, 0] -= f0
            out[j, 1] -= f1
    return status


@register_jitable
def _alpha_blocks_2d(q, p, indptr, indices, gbuf, rbuf, out, c1a, c2a, consts):
    # _alpha_rows_2d over all rows, in blocks of whole rows with at most len(gbuf) entries:
    # the squared distances of a block's pairs are gathered, their terms evaluated by the
    # vectorised _pair_block, then added row by row in the same order as _alpha_rows_2d, so
    # the sums are the same floating-point operations in the same order.  A row longer
    # than the block is done by _alpha_rows_2d.
    n = q.shape[0]
    eps, apb, amb, c, h, d_alpha, inv_ra, kb = consts
    cap = gbuf.shape[0]
    status = -1
    i0 = 0
    while i0 < n:
        k = 0
        i1 = i0
        while i1 < n and k + (indptr[i1 + 1] - indptr[i1]) <= cap:
            qi0 = q[i1, 0]
            qi1 = q[i1, 1]
            for e in range(indptr[i1], indptr[i1 + 1]):
                j = indices[e]
                d0 = q[j, 0] - qi0
                d1 = q[j, 1] - qi1
                r2 = d0 * d0 + d1 * d1
                up = j > i1
                if up and r2 == 0.0 and status < 0:
                    status = i1
                gbuf[k] = r2  # kept only for an upper entry
                k += up
            i1 += 1
        if i1 == i0:
            status = _alpha_rows_2d(
                q, p, i0, i0 + 1, indptr, indices, out, c1a, c2a, consts, status
            )
            i0 += 1
            continue
        _pair_block(gbuf, rbuf, k, eps, apb, amb, c, h, d_alpha, inv_ra, kb)
        k = 0
        for i in range(i0, i1):
            qi0 = q[i, 0]
            qi1 = q[i, 1]
            pi0 = p[i, 0]
            pi1 = p[i, 1]
            for e in range(indptr[i], indptr[i + 1]):
                j = indices[e]
                if j <= i:
                    continue
                g = gbuf[k]
                rho = rbuf[k]
                k += 1
                if rho == 0.0:
                    continue
                g = c1a * 1.0 * g
                aij = c2a * 1.0 * rho
                f0 = g * (q[j, 0] - qi0) + aij * (p[j, 0] - pi0)
                f1 = g * (q[j, 1] - qi1) + aij * (p[j, 1] - pi1)
                out[i, 0] += f0
                out[i, 1] += f1
                out[j, 0] -= f0
                out[j, 1] -= f1
        i0 = i1
    return status


@register_jitable
def _alpha_rows(q, p, i0, i1, indptr, indices, weights, out, c1a, c2a, consts, status, upper):
    # the pair terms of rows i0 .. i1 - 1, one pair at a time, in any dimension.  upper
    # (the symmetric kernels, _alpha_rows_2d's any-dimension form): each unordered pair
    # once, entry j > i, its term added to i and subtracted from j, unit weights; else (the
    # per-law kernels, _alpha_terms) every entry's term, times its weight, added to its row
    dim = q.shape[1]
    eps, apb, amb, c, h, d_alpha, inv_ra, kb = consts
    for i in range(i0, i1):
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            if upper and j <= i:
                continue
            r2 = 0.0
            for k in range(dim):
                dq = q[j, k] - q[i, k]
                r2 += dq * dq
            if r2 == 0.0 and status < 0:
                status = i
            g, rho = _alpha_pair(r2, eps, apb, amb, c, h, d_alpha, inv_ra, kb)
            if rho == 0.0:
                continue
            w = 1.0 if upper else weights[e]
            g = c1a * w * g
            aij = c2a * w * rho
            for k in range(dim):
                f = g * (q[j, k] - q[i, k]) + aij * (p[j, k] - p[i, k])
                out[i, k] += f
                if upper:
                    out[j, k] -= f
    return status


@register_jitable
def _alpha_blocks(q, p, indptr, indices, weights, gbuf, rbuf, out, c1a, c2a, consts, upper):
    # _alpha_rows over all rows, in blocks of whole rows with at most len(gbuf) entries:
    # the squared distances of a block's pairs are gathered, their terms evaluated by the
    # vectorised _pair_block, then added row by row in _alpha_rows's order, so the sums
    # are the same floating-point operations in the same order.  A row longer than the
    # block is done by _alpha_rows.  (The symmetric kernels' 2-D form, _alpha_blocks_2d,
    # without loops over the axes, is about 1.3x faster in 2-D.)
    n, dim = q.shape
    eps, apb, amb, c, h, d_alpha, inv_ra, kb = consts
    cap = gbuf.shape[0]
    status = -1
    i0 = 0
    while i0 < n:
        k = 0
        i1 = i0
        while i1 < n and k + (indptr[i1 + 1] - indptr[i1]) <= cap:
            for e in range(indptr[i1], indptr[i1 + 1]):
                j = indices[e]
                r2 = 0.0
                for a in range(dim):
                    dq = q[j, a] - q[i1, a]
                    r2 += dq * dq
                kept = j > i1 or not upper
                if kept and r2 == 0.0 and status < 0:
                    status = i1
                gbuf[k] = r2  # kept only for an entry whose term is evaluated
                k += kept
            i1 += 1
        if i1 == i0:
            status = _alpha_rows(
                q, p, i0, i0 + 1, indptr, indices, weights, out, c1a, c2a, consts, status, upper
            )
            i0 += 1
            continue
        _pair_block(gbuf, rbuf, k, eps, apb, amb, c, h, d_alpha, inv_ra, kb)
        k = 0
        for i in range(i0, i1):
            for e in range(indptr[i], indptr[i + 1]):
                j = indices[e]
                if upper and j <= i:
                    continue
                g = gbuf[k]
                rho = rbuf[k]
                k += 1
                if rho == 0.0:
                    continue
                w = 1.0 if upper else weights[e]
                g = c1a * w * g
                aij = c2a * w * rho
                for a in range(dim):
                    f = g * (q[j, a] - q[i, a]) + aij * (p[j, a] - p[i, a])
                    out[i, a] += f
                    if upper:
                        out[j, a] -= f
        i0 = i1
    return status


@register_jitable
def _alpha_terms_symmetric(q, p, prm, indptr, indices, weights, out, c1a, c2a):
    # each unordered pair once: row i, entries j > i; f_ij is added to i and subtracted from j.
    # f_ji = -f_ij exactly (r2 and the differences are exact under negation) and every
    # out[i] receives its terms in the order of _alpha_terms (rows ascending, j ascending
    # within a row), so the sums are the same floating-point operations in the same order.
    return _alpha_sum(q, p, prm, indptr, indices, weights, out, c1a, c2a, True)


@register_jitable
def _alpha_sum(q, p, prm, indptr, indices, weights, out, c1a, c2a, upper):
    # the alpha terms into out (zeroed first): upper, each pair once (_alpha_terms_symmetric),
    # else every entry with its weight (_alpha_terms).  When weights has room past the
    # graph's entries for two blocks of at least _PAIR_BLOCK_MIN, the pair terms are
    # evaluated in vectorised blocks there, with the same floating-point operations in the
    # same order.
    n, dim = q.shape
    consts = _alpha_constants(prm)
    for i in range(n):
        for k in range(dim):
            out[i, k] = 0.0
    nnz = indptr[n]
    room = min(_PAIR_BLOCK, (weights.shape[0] - nnz) // 2)
    two_d = upper and dim == 2  # the common case, without inner loops over the axes
    if room >= _PAIR_BLOCK_MIN:
        gbuf = weights[nnz : nnz + room]
        rbuf = weights[nnz + room : nnz + 2 * room]
        if two_d:
            return _alpha_blocks_2d(q, p, indptr, indices, gbuf, rbuf, out, c1a, c2a, consts)
        return _alpha_blocks(
            q, p, indptr, indices, weights, gbuf, rbuf, out, c1a, c2a, consts, upper
        )
    if two_d:
        return _alpha_rows_2d(q, p, 0, n, indptr, indices, out, c1a, c2a, consts, -1)
    return _alpha_rows(q, p, 0, n, indptr, indices, weights, out, c1a, c2a, consts, -1, upper)


@register_jitable
def _alpha_rows_own(q, p, i0, i1, indptr, indices, gbuf, rbuf, out, c1a, c2a, consts, status):
    # rows i0 .. i1 - 1 of a symmetric unit-weight CSR, each from its own entries: out[i] is
    # zeroed and receives the term of every entry of row i in entry order, computed from
    # row i (f_ij; an entry j < i gives -f_ji exactly), so it is what
    # _alpha_terms_symmetric's additions and subtractions give, bit for bit.  The terms are
    # evaluated in vectorised blocks of whole rows of up to len(gbuf) entries (a longer
    # row one entry at a time).  Returns the first row with a zero distance to a later
    # agent, or status (-1 for none yet)
    n, dim = q.shape
    eps, apb, amb, c, h, d_alpha, inv_ra, kb = consts
    cap = gbuf.shape[0]
    i = i0
    while i < i1:
        k = 0
        r = i
        while r < i1 and k + (indptr[r + 1] - indptr[r]) <= cap:
            for e in range(indptr[r], indptr[r + 1]):
                j = indices[e]
                r2 = 0.0
                for a in range(dim):
                    dq = q[j, a] - q[r, a]
                    r2 += dq * dq
                if r2 == 0.0 and j > r and status < 0:
                    status = r
                gbuf[k] = r2
                k += 1
            r += 1
        if r > i:
            _pair_block(gbuf, rbuf, k, eps, apb, amb, c, h, d_alpha, inv_ra, kb)
        k = 0
        for row in range(i, max(r, i + 1)):
            for a in range(dim):
                out[row, a] = 0.0
            for e in range(indptr[row], indptr[row + 1]):
                j = indices[e]
                if r > i:
                    g = gbuf[k]
                    rho = rbuf[k]
                    k += 1
                else:  # a row longer than the block
                    r2 = 0.0
                    for a in range(dim):
                        dq = q[j, a] - q[row, a]
                        r2 += dq * dq
                    if r2 == 0.0 and j > row and status < 0:
                        status = row
                    g, rho = _alpha_pair(r2, eps, apb, amb, c, h, d_alpha, inv_ra, kb)
                if rho == 0.0:
                    continue
                g = c1a * 1.0 * g
                aij = c2a * 1.0 * rho
                for a in range(dim):
                    out[row, a] += g * (q[j, a] - q[row, a]) + aij * (p[j, a] - p[row, a])
        i = max(r, i + 1)
    return status


@register_jitable
def _alpha_rows_own_2d(q, p, i0, i1, indptr, indices, gbuf, rbuf, out, c1a, c2a, consts):
    # _alpha_rows_own in 2-D, without loops over the axes (the same operations)
    eps, apb, amb, c, h, d_alpha, inv_ra, kb = consts
    cap = gbuf.shape[0]
    status = -1
    i = i0
    while i < i1:
        k = 0
        r = i
        while r < i1 and k + (indptr[r + 1] - indptr[r]) <= cap:
            qr0 = q[r, 0]
            qr1 = q[r, 1]
            for e in range(indptr[r], indptr[r + 1]):
                j = indices[e]
                d0 = q[j, 0] - qr0
                d1 = q[j, 1] - qr1
                r2 = d0 * d0 + d1 * d1
                if r2 == 0.0 and j > r and status < 0:
                    status = r
                gbuf[k] = r2
                k += 1
            r += 1
        if r == i:  # a row longer than the block: one entry at a time
            status = _alpha_rows_own(
                q, p, i, i + 1, indptr, indices, gbuf[:0], rbuf[:0], out, c1a, c2a, consts, status
            )
            i += 1
            continue
        _pair_block(gbuf, rbuf, k, eps, apb, amb, c, h, d_alpha, inv_ra, kb)
        k = 0
        for row in range(i, r):
            qr0 = q[row, 0]
            qr1 = q[row, 1]
            pr0 = p[row, 0]
            pr1 = p[row, 1]
            o0 = 0.0
            o1 = 0.0
            for e in range(indptr[row], indptr[row + 1]):
                g = gbuf[k]
                rho = rbuf[k]
                k += 1
                if rho == 0.0:
                    continue
                j = indices[e]
                g = c1a * 1.0 * g
                aij = c2a * 1.0 * rho
                o0 += g * (q[j, 0] - qr0) + aij * (p[j, 0] - pr0)
                o1 += g * (q[j, 1] - qr1) + aij * (p[j, 1] - pr1)
            out[row, 0] = o0
            out[row, 1] = o1
        i = r
    return status


@_threaded
def _alpha_parallel(q, p, prm, indptr, indices, weights, out, c1a, c2a):
    # _alpha_terms_symmetric's result (and _alpha_terms's on a unit-weight symmetric CSR), bit
    # for bit, with the rows cut into parallel_parts(n) parts shared among threads when
    # compiled inside a parallel=True function (_alpha_rows_own per part).  Each part's
    # scratch (two blocks and its status) lies in weights past indptr[-1]; without room
    # for blocks of _PAIR_BLOCK_MIN, the serial kernel
    # (one return at the end: Numba inlines this function into its caller)
    n, dim = q.shape
    consts = _alpha_constants(prm)
    nnz = indptr[n]
    parts = parallel_parts(n)
    room = (weights.shape[0] - nnz) // parts
    blk = min(_PAIR_BLOCK, (room - 1) // 2)
    status = -1
    if blk < _PAIR_BLOCK_MIN:
        status = _alpha_sum(q, p, prm, indptr, indices, weights, out, c1a, c2a, True)
    else:
        for b in prange(parts):
            base = nnz + b * room
            i0 = b * n // parts
            i1 = (b + 1) * n // parts
            gbuf = weights[base : base + blk]
            rbuf = weights[base + blk : base + 2 * blk]
            if dim == 2:
                st = _alpha_rows_own_2d(
                    q, p, i0, i1, indptr, indices, gbuf, rbuf, out, c1a, c2a, consts
                )
            else:
                st = _alpha_rows_own(
                    q, p, i0, i1, indptr, indices, gbuf, rbuf, out, c1a, c2a, consts, -1
                )
            weights[base + 2 * blk] = st
        for b in range(parts - 1, -1, -1):  # the first part's status that is an agent
            st = weights[nnz + b * room + 2 * blk]
            if st >= 0.0:
                status = int(st)
    return status


@register_jitable
def _gamma_terms(q, p, leader, c1, c2, bounded, out):
    n, dim = q.shape
    for i in range(n):
        scale = 1.0
        if bounded:
            r2 = 0.0
            for k in range(dim):
                dq = q[i, k] - leader[k]
                r2 += dq * dq
            scale = 1.0 / math.sqrt(1.0 + r2)
        for k in range(dim):
            out[i, k] += -c1 * scale * (q[i, k] - leader[k]) - c2 * (p[i, k] - leader[dim + k])


@register_jitable
def flocking_alpha_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    """Olfati-Saber Algorithm 1 (eq. (23)); ``prm`` =
    :meth:`~l1coord.potentials.params.FlockingParams.pack`.

    Returns -1 or a colliding agent.
    """
    return _alpha_terms(q, p, prm, indptr, indices, weights, out, 1.0, 1.0)


@register_jitable
def flocking_gamma_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    """Olfati-Saber Algorithm 2 (eq. (24)): Algorithm 1 + ``-c1 (q_i - q_r) - c2 (p_i - p_r)``."""
    status = _alpha_terms(q, p, prm, indptr, indices, weights, out, 1.0, 1.0)
    _gamma_terms(q, p, leader, prm[P_C1], prm[P_C2], False, out)
    return status


@register_jitable
def flocking_beta_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    """Olfati-Saber Algorithm 3 (section VII): alpha, beta (spheres and walls) and gamma terms.

    ``prm`` = :meth:`FlockingAlgorithm3.pack`.  Returns -1 or the first agent
    found coincident with a neighbour or on/inside an obstacle.
    """
    o = N_FLOCKING_PARAMS
    status = _alpha_terms(q, p, prm, indptr, indices, weights, out, prm[o], prm[o + 1])
    return _beta_gamma_terms(q, p, prm, leader, out, status)


@register_jitable
def _beta_gamma_terms(q, p, prm, leader, out, status):
    # obstacle (beta) and navigation (gamma) terms of Algorithm 3, added to out
    n, dim = q.shape
    o = N_FLOCKING_PARAMS
    c1b, c2b = prm[o + 2], prm[o + 3]
    bounded = prm[o + 4] != 0.0
    n_sph = int(prm[o + 5])
    n_wall = int(prm[o + 6])
    eps = prm[P_EPS]
    hb = prm[P_H_BETA]
    db = prm[P_D_BETA_SIGMA]
    rb = prm[P_R_BETA]
    base_w = ALG3_HEADER + n_sph * (dim + 1)
    for i in range(n):
        for kk in range(n_sph + n_wall):
            if kk < n_sph:
                off = ALG3_HEADER + kk * (dim + 1)
                rad = prm[off + dim]
                dist2 = 0.0
                for k in range(dim):
                    dq = q[i, k] - prm[off + k]
                    dist2 += dq * dq
                dist = math.sqrt(dist2)
                if dist <= rad:
                    if status < 0:
                        status = i
                    continue
                if dist - rad >= rb:
                    continue
                mu = rad / dist
                ap = 0.0
                for k in range(dim):
                    ap += (q[i, k] - prm[off + k]) / dist * p[i, k]
                r2 = 0.0
                for k in range(dim):
                    dq = (1.0 - mu) * (prm[off + k] - q[i, k])  # qh - q_i
                    r2 += dq * dq
                z = sigma_norm_r2(r2, eps)
                g = c1b * phi_beta_s(z, db, hb) * sigma_factor_r2(r2, eps)
                bik = c2b * bump_s(z / db, hb)
                for k in range(dim):
                    ak = (q[i, k] - prm[off + k]) / dist
                    ph = mu * (p[i, k] - ap * ak)
                    out[i, k] += g * (1.0 - mu) * (prm[off + k] - q[i, k]) + bik * (ph - p[i, k])
            else:
                off = base_w + (kk - n_sph) * (2 * dim)
                s = 0.0
                ap = 0.0
                for k in range(dim):
                    s += (q[i, k] - prm[off + k]) * prm[off + dim + k]
                    ap += prm[off + dim + k] * p[i, k]
                if s <= 0.0:
                    if status < 0:
                        status = i
                    continue
                if s >= rb:
                    continue
                r2 = s * s
                z = sigma_norm_r2(r2, eps)
                g = c1b * phi_beta_s(z, db, hb) * sigma_factor_r2(r2, eps)
                bik = c2b * bump_s(z / db, hb)
                for k in range(dim):
                    ak = prm[off + dim + k]
                    out[i, k] += g * (-s * ak) + bik * (-ap * ak)
    _gamma_terms(q, p, leader, prm[P_C1], prm[P_C2], bounded, out)
    return status


@register_jitable
def flocking_alpha_symmetric_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    """Algorithm 1 on a symmetric unit-weight CSR, each pair evaluated once.

    For the disk graph written by :mod:`l1coord.cooperative.neighbors`
    (symmetric, weights 1, rows ascending): the alpha term of pair ``{i, j}``,
    ``f_ij = phi_alpha(||q_j - q_i||_sigma) n_ij + a_ij (p_j - p_i)``, is computed
    once and added to ``u_i`` and subtracted from ``u_j`` (``f_ji = -f_ij``,
    Olfati-Saber 2006, eq. (23)).  Every ``u_i`` receives its terms in the same
    order as :func:`flocking_alpha_accel`, so the result is the same to the last
    bit (checked in the tests), at about half the cost.  The entries of ``weights``
    are not read.  When ``weights`` has room past the graph's ``indptr[-1]``
    entries (the slots the neighbour search also uses as scratch; the loops' graph
    buffers have it), the pair terms are evaluated there in vectorised blocks of up to
    256 pairs: the same operations, so the same result, in about 0.6 of the time.
    Returns -1 or the first agent in collision, as the per-law kernels.  This is the
    kernel the compiled loops bind for :class:`FlockingAlgorithm1`.
    """
    return _alpha_terms_symmetric(q, p, prm, indptr, indices, weights, out, 1.0, 1.0)


@register_jitable
def flocking_gamma_symmetric_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    """Algorithm 2 on a symmetric unit-weight CSR (as :func:`flocking_alpha_symmetric_accel`),
    equal to :func:`flocking_gamma_accel` to the last bit."""
    status = _alpha_terms_symmetric(q, p, prm, indptr, indices, weights, out, 1.0, 1.0)
    _gamma_terms(q, p, leader, prm[P_C1], prm[P_C2], False, out)
    return status


@register_jitable
def flocking_beta_symmetric_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    """Algorithm 3 on a symmetric unit-weight CSR (as :func:`flocking_alpha_symmetric_accel`),
    equal to :func:`flocking_beta_accel` to the last bit."""
    o = N_FLOCKING_PARAMS
    status = _alpha_terms_symmetric(q, p, prm, indptr, indices, weights, out, prm[o], prm[o + 1])
    return _beta_gamma_terms(q, p, prm, leader, out, status)


@register_jitable
def flocking_alpha_threaded_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    """:func:`flocking_alpha_symmetric_accel` with its rows shared among threads.

    Inside a function compiled with ``parallel=True`` (the threaded ideal-network
    integrator, ``simulate_ideal(..., parallel=True)``), the agents are cut into
    :func:`~l1coord.cooperative.neighbors.parallel_parts` parts that run on all threads.
    Each agent's sum is formed from its own row, every entry's term evaluated from that
    row (so each pair is evaluated twice, once per end); the entries of row ``i`` below
    ``i`` give ``-f_ji`` exactly, in the order in which the symmetric kernel subtracts
    them, so the result is the symmetric kernel's bit for bit, whatever the number of
    threads (tested).  The pair terms are evaluated in vectorised blocks in the free
    slots of ``weights`` past ``indptr[-1]``, a share per part; without room for them
    it is the symmetric kernel itself.  Elsewhere it runs on one thread, with the same
    result.
    """
    return _alpha_parallel(q, p, prm, indptr, indices, weights, out, 1.0, 1.0)


@register_jitable
def flocking_gamma_threaded_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    """:func:`flocking_gamma_symmetric_accel` with its alpha terms shared among threads (as
    :func:`flocking_alpha_threaded_accel`), equal to it to the last bit."""
    status = _alpha_parallel(q, p, prm, indptr, indices, weights, out, 1.0, 1.0)
    _gamma_terms(q, p, leader, prm[P_C1], prm[P_C2], False, out)
    return status


@register_jitable
def flocking_beta_threaded_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    """:func:`flocking_beta_symmetric_accel` with its alpha terms shared among threads (as
    :func:`flocking_alpha_threaded_accel`), equal to it to the last bit."""
    o = N_FLOCKING_PARAMS
    status = _alpha_parallel(q, p, prm, indptr, indices, weights, out, prm[o], prm[o + 1])
    return _beta_gamma_terms(q, p, prm, leader, out, status)


@register_jitable
def flocking_fixed_accel(t, q, p, prm, indptr, indices, weights, leader, out):
    """Fixed-graph flocking: ``sum_j w_ij [phi(||q_j - q_i||_sigma - d_alpha) n_ij + (p_j - p_i)]``.

    ``prm`` = :meth:`FixedGraphFlocking.pack`; its last entry switches the
    gamma term on (nonzero) or off.
    """
    n, dim = q.shape
    eps = prm[P_EPS]
    a = prm[P_A]
    b = prm[P_B]
    c = prm[P_C]
    d_alpha = prm[P_D_ALPHA]
    status = -1
    for i in range(n):
        for k in range(dim):
            out[i, k] = 0.0
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            w = weights[e]
            r2 = 0.0
            for k in range(dim):
                dq = q[j, k] - q[i, k]
                r2 += dq * dq
            if r2 == 0.0 and status < 0:
                status = i
            z = sigma_norm_r2(r2, eps)
            g = w * phi_s(z - d_alpha, a, b, c) * sigma_factor_r2(r2, eps)
            for k in range(dim):
                out[i, k] += g * (q[j, k] - q[i, k]) + w * (p[j, k] - p[i, k])
    if prm[N_FLOCKING_PARAMS] != 0.0:
        _gamma_terms(q, p, leader, prm[P_C1], prm[P_C2], False, out)
    return status


# ------------------------------------------------------------------------------------
# laws
# ------------------------------------------------------------------------------------
def check_states(q0, p0) -> tuple[np.ndarray, np.ndarray]:
    """Validate initial positions and velocities: finite, shape ``(N, dim)``, ``dim`` 2 or 3, same
    shape.

    Shared by every law of :mod:`l1coord.cooperative`.
    """
    q0 = as_array("q0", q0, ndim=2)
    if q0.shape[0] < 1 or q0.shape[1] not in (2, 3):
        raise ShapeError(
            describe("q0", "positions of shape (N, dim), N >= 1, dim 2 or 3", f"shape {q0.shape}")
        )
    p0 = as_array("p0", p0, shape=q0.shape)
    return q0, p0


def _check_params(params) -> FlockingParams:
    if not isinstance(params, FlockingParams):
        raise ParameterTypeError(describe("params", "a FlockingParams", type(params).__name__))
    return params


def _proximity_ok(topology, radius: float) -> None:
    if not isinstance(topology, ProximityTopology):
        raise ParameterTypeError(
            describe(
                "topology",
                f"a ProximityTopology (radius r = {radius!r})",
                type(topology).__name__,
                hint="Algorithms 1-3 use the proximity graph of radius r",
            )
        )
    if not math.isclose(topology.radius, radius, rel_tol=1e-12):
        raise ValidationError(
            describe("topology.radius", f"the flocking range r = {radius!r}", topology.radius)
        )


class AbstractProximityFlocking(CooperativeLaw):
    """What Algorithms 1 and 2 share: their ``params`` and the proximity graph of radius ``r``.

    Abstract: the concrete laws are :class:`FlockingAlgorithm1` and
    :class:`FlockingAlgorithm2`, which set ``kernel``, ``uses_leader`` and ``loop_kernels``.
    """

    params: FlockingParams

    def __post_init__(self):
        _check_params(self.params)

    @property
    def proximity_radius(self) -> float:
        """Euclidean neighbour range ``r`` of the proximity graph."""
        return self.params.r

    def pack(self) -> np.ndarray:
        """:meth:`~l1coord.potentials.params.FlockingParams.pack`."""
        return self.params.pack()

    def validate(self, q0, p0, topology) -> None:
        """Check initial states ``(N, dim)`` and that ``topology`` is the proximity graph of radius
        ``r``."""
        check_states(q0, p0)
        _proximity_ok(topology, self.params.r)


@dataclass(frozen=True)
class FlockingAlgorithm1(AbstractProximityFlocking):
    """Olfati-Saber Algorithm 1 (eq. (23); dissertation ch. 6), on the proximity graph of radius
    ``r``.

    Parameters
    ----------
    params : FlockingParams
    """

    params: FlockingParams = FlockingParams()

    kernel: ClassVar = staticmethod(flocking_alpha_accel)
    uses_leader: ClassVar[bool] = False

    def loop_kernels(self) -> dict:
        """``law_accel``: :func:`flocking_alpha_symmetric_accel` (on the disk graph)."""
        return library_law_kernels(self, flocking_alpha_symmetric_accel)

    def threaded_loop_kernels(self) -> dict:
        """``law_accel``: :func:`flocking_alpha_threaded_accel`."""
        return library_law_kernels(self, flocking_alpha_threaded_accel)


@dataclass(frozen=True)
class FlockingAlgorithm2(AbstractProximityFlocking):
    """Olfati-Saber Algorithm 2 (eq. (24)): Algorithm 1 plus ``-c1 (q_i - q_r) - c2 (p_i - p_r)``.

    The gamma-agent ``(q_r, p_r, a_r)`` travels in the ``leader`` array;
    ``c1, c2`` come from :class:`~l1coord.potentials.FlockingParams`.
    """

    params: FlockingParams = FlockingParams()

    kernel: ClassVar = staticmethod(flocking_gamma_accel)
    uses_leader: ClassVar[bool] = True

    def loop_kernels(self) -> dict:
        """``law_accel``: :func:`flocking_gamma_symmetric_accel` (on the disk graph)."""
        return library_law_kernels(self, flocking_gamma_symmetric_accel)

    def threaded_loop_kernels(self) -> dict:
        """``law_accel``: :func:`flocking_gamma_threaded_accel`."""
        return library_law_kernels(self, flocking_gamma_threaded_accel)


def _points(name: str, value, dim_hint: int | None) -> np.ndarray:
    if value is None:
        return np.zeros((0, dim_hint or 0))
    arr = as_array(name, np.atleast_2d(value), ndim=2)
    if arr.shape[0] and arr.shape[1] not in (2, 3):
        raise ShapeError(describe(name, "points of shape (K, 2) or (K, 3)", f"shape {arr.shape}"))
    return arr


@dataclass(frozen=True, eq=False)
class FlockingAlgorithm3(CooperativeLaw):
    """Olfati-Saber Algorithm 3 (section VII): flocking with obstacle avoidance.

    Parameters
    ----------
    params : FlockingParams
        ``h_beta``, ``d_beta`` (``d'``), ``r_beta`` (``r'``), ``c1, c2`` (gamma).
    sphere_centres : (K, dim) array_like, optional
    sphere_radii : (K,) array_like, optional
        Balls (discs in 2-D, spheres in 3-D), radii ``> 0``.
    wall_points : (W, dim) array_like, optional
    wall_normals : (W, dim) array_like, optional
        Half-space walls ``{x : (x - y).a <= 0}``; normals point into free space
        and are normalised here.
    c1_alpha, c2_alpha, c1_beta, c2_beta : float
        Gains of the alpha and beta terms, ``> 0``.  Defaults (our choice):
        ``c1_alpha = c2_alpha = 1`` (Algorithm 3 without obstacles is
        Algorithm 2), ``c1_beta = 10``, ``c2_beta = 2 sqrt(10)``.
    bounded_navigation : bool
        Use ``-c1 sigma_1(q_i - q_r)`` in the gamma term.
    """

    params: FlockingParams = FlockingParams()
    sphere_centres: np.ndarray | None = None
    sphere_radii: np.ndarray | None = None
    wall_points: np.ndarray | None = None
    wall_normals: np.ndarray | None = None
    c1_alpha: float = 1.0
    c2_alpha: float = 1.0
    c1_beta: float = 10.0
    c2_beta: float = 2.0 * math.sqrt(10.0)
    bounded_navigation: bool = False

    kernel: ClassVar = staticmethod(flocking_beta_accel)
    uses_leader: ClassVar[bool] = True

    def loop_kernels(self) -> dict:
        """``law_accel``: :func:`flocking_beta_symmetric_accel` (on the disk graph)."""
        return library_law_kernels(self, flocking_beta_symmetric_accel)

    def threaded_loop_kernels(self) -> dict:
        """``law_accel``: :func:`flocking_beta_threaded_accel`."""
        return library_law_kernels(self, flocking_beta_threaded_accel)

    def __post_init__(self):
        _check_params(self.params)
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        centres = _points("sphere_centres", self.sphere_centres, None)
        radii = (
            np.zeros(0)
            if self.sphere_radii is None
            else as_vector("sphere_radii", self.sphere_radii)
        )
        if radii.shape[0] != centres.shape[0]:
            raise ShapeError(
                describe(
                    "sphere_radii", f"{centres.shape[0]} radii (one per centre)", radii.shape[0]
                )
            )
        if np.any(radii <= 0):
            raise ValidationError(describe("sphere_radii", "positive radii", radii.tolist()))
        points = _points("wall_points", self.wall_points, None)
        normals = _points("wall_normals", self.wall_normals, None)
        if normals.shape != points.shape:
            raise ShapeError(
                describe(
                    "wall_normals",
                    f"shape {points.shape} (as wall_points)",
                    f"shape {normals.shape}",
                )
            )
        norms = np.linalg.norm(normals, axis=1) if normals.size else np.zeros(0)
        if np.any(norms <= 0):
            raise ValidationError(describe("wall_normals", "nonzero normals", normals.tolist()))
        if centres.shape[0] and points.shape[0] and centres.shape[1] != points.shape[1]:
            raise ShapeError(
                describe(
                    "wall_points", f"dimension {centres.shape[1]} (as the spheres)", points.shape[1]
                )
            )
        set_("sphere_centres", centres)
        set_("sphere_radii", radii)
        set_("wall_points", points)
        set_("wall_normals", normals / norms[:, None] if normals.size else normals)
        for name in ("c1_alpha", "c2_alpha", "c1_beta", "c2_beta"):
            set_(name, positive(name, getattr(self, name)))
        if not isinstance(self.bounded_navigation, bool):
            raise ParameterTypeError(
                describe("bounded_navigation", "a bool", self.bounded_navigation)
            )

    @property
    def proximity_radius(self) -> float:
        """Euclidean neighbour range ``r`` of the proximity graph."""
        return self.params.r

    @property
    def obstacle_dim(self) -> int | None:
        """Dimension of the obstacles, or None without obstacles."""
        for arr in (self.sphere_centres, self.wall_points):
            if arr.shape[0]:
                return int(arr.shape[1])
        return None

    def pack(self) -> np.ndarray:
        """``FlockingParams.pack()`` then ``c1_alpha, c2_alpha, c1_beta, c2_beta, bounded,
        n_spheres, n_walls, dim``, then per sphere ``centre (dim), radius``, then per
        wall ``point (dim), normal (dim)``."""
        dim = self.obstacle_dim or 0
        head = [
            self.c1_alpha,
            self.c2_alpha,
            self.c1_beta,
            self.c2_beta,
            float(self.bounded_navigation),
            self.sphere_radii.shape[0],
            self.wall_points.shape[0],
            dim,
        ]
        sph = (
            np.hstack([self.sphere_centres, self.sphere_radii[:, None]]).ravel()
            if self.sphere_radii.size
            else np.zeros(0)
        )
        wal = (
            np.hstack([self.wall_points, self.wall_normals]).ravel()
            if self.wall_points.size
            else np.zeros(0)
        )
        return np.concatenate([self.params.pack(), np.array(head, float), sph, wal])

    def validate(self, q0, p0, topology) -> None:
        """Check states, the proximity graph, the obstacles' dimension and that no agent starts on
        or inside an obstacle."""
        q0, _ = check_states(q0, p0)
        _proximity_ok(topology, self.params.r)
        dim = self.obstacle_dim
        if dim is not None and dim != q0.shape[1]:
            raise ShapeError(
                describe("q0", f"positions in {dim}-D (as the obstacles)", f"shape {q0.shape}")
            )
        for k in range(self.sphere_radii.shape[0]):
            dist = np.linalg.norm(q0 - self.sphere_centres[k], axis=1)
            bad = np.flatnonzero(dist <= self.sphere_radii[k])
            if bad.size:
                raise ValidationError(
                    describe(
                        "q0",
                        f"every agent outside obstacle {k} (ball of radius "
                        f"{self.sphere_radii[k]!r} at {self.sphere_centres[k].tolist()})",
                        f"agent {int(bad[0])} at {q0[bad[0]].tolist()}",
                    )
                )
        for k in range(self.wall_points.shape[0]):
            s = (q0 - self.wall_points[k]) @ self.wall_normals[k]
            bad = np.flatnonzero(s <= 0)
            if bad.size:
                raise ValidationError(
                    describe(
                        "q0",
                        f"every agent on the free side of wall {k}",
                        f"agent {int(bad[0])} at {q0[bad[0]].tolist()}",
                    )
                )


@dataclass(frozen=True)
class FixedGraphFlocking(CooperativeLaw):
    """Flocking on a fixed, connected graph without the ``rho_h`` cutoff (our ``ch6-flocking-fixed``
    choice).

    ``u_i = sum_j w_ij [phi(||q_j - q_i||_sigma - d_alpha) n_ij + (p_j - p_i)]``,
    the negative gradient of ``sum_edges w_ij psi(||q_j - q_i||_sigma)`` with
    ``psi`` the no-cutoff pair potential (:func:`l1coord.potentials.psi_fixed`)
    plus velocity agreement; with ``navigation=True`` the gamma term of
    Algorithm 2 is added.

    Parameters
    ----------
    params : FlockingParams
    navigation : bool
    """

    params: FlockingParams = FlockingParams()
    navigation: bool = False

    kernel: ClassVar = staticmethod(flocking_fixed_accel)

    def loop_kernels(self) -> dict:
        """``law_accel``: :func:`flocking_fixed_accel`."""
        return library_law_kernels(self, flocking_fixed_accel)

    def threaded_loop_kernels(self) -> None:
        """``None``: the fixed-graph law has no threaded kernel."""
        return None

    def __post_init__(self):
        _check_params(self.params)
        if not isinstance(self.navigation, bool):
            raise ParameterTypeError(describe("navigation", "a bool", self.navigation))

    @property
    def uses_leader(self) -> bool:
        """True with navigational feedback."""
        return self.navigation

    proximity_radius: ClassVar[None] = None

    def pack(self) -> np.ndarray:
        """``FlockingParams.pack()`` followed by the navigation flag (1.0 or 0.0)."""
        return np.concatenate([self.params.pack(), [1.0 if self.navigation else 0.0]])

    def validate(self, q0, p0, topology) -> None:
        """Check states and that the fixed (or every scheduled) graph is connected and
        undirected."""
        q0, _ = check_states(q0, p0)
        graphs = fixed_graphs(topology, q0.shape[0])
        for g in graphs:
            if g.is_directed or not g.is_connected():
                raise ValidationError(
                    describe(
                        "topology",
                        "a connected undirected graph (the fixed-graph flocking "
                        "potential needs symmetric edges)",
                        "a directed or disconnected graph",
                    )
                )


def fixed_graphs(topology, n: int) -> tuple:
    """The fixed graph(s) of a FixedTopology or SwitchingTopology on ``n`` agents (validated)."""
    if isinstance(topology, FixedTopology):
        graphs = (topology,)
    elif isinstance(topology, SwitchingTopology):
        graphs = topology.graphs
    else:
        raise ParameterTypeError(
            describe("topology", "a FixedTopology or SwitchingTopology", type(topology).__name__)
        )
    if graphs[0].n != n:
        raise ShapeError(
            describe("topology", f"a graph on {n} agents (as q0)", f"{graphs[0].n} agents")
        )
    return graphs
