"""E_lik of Eq. (13) for many particles at once (numba parallel kernel).

Per particle: validate the vertices, map them to the scoring grid (identity at
full resolution; ``u' = u / 2 - 1/4`` on the half-resolution grid), rasterise
the union of its polygons, distance-transform the model silhouette, and
accumulate the squared difference with the observed DT on the fly (the model DT
is never stored). Particles are independent and each sums its pixels in a fixed
order, so the result does not depend on the number of threads.
"""

from __future__ import annotations

import numba
import numpy as np

from ._edt import SQ16_MAX, _column_pass, _envelope, _row_done, _row_owner, _row_sq16
from ._raster import _rasterize_union, _vertices_ok


@numba.njit(cache=True, nogil=True)
def _energy_one(polys, ci, sqrt_tab, mask, g, cnt, xs, ws, cols, v, zn, zd, pr, mark, hk, pg, d16, kv, kh, keep,
                px):
    """Mean squared DT difference of one pose (M, K, 2) against the observed DT ``ci`` (H, W).

    Returns ``-1.0`` when the model sets no pixel of the grid (the caller
    gives such poses the invalid energy). ``sqrt_tab[d2] = sqrt(d2)`` for every
    squared distance the region can hold (``(H-1)**2 + (W-1)**2``): a load is
    cheaper than a square root, and the table is built by ``numpy.sqrt`` so the
    values are the same. The rows of the model DT come from ``_row_sq16`` when
    the grid allows 16-bit squared distances (the default region and its half
    both do), else from the envelope; both are exact and the pixels are summed
    in the same order, so the energy is the same bit for bit either way.
    """
    r0, r1, c0, c1 = _rasterize_union(polys, mask, cnt, xs, ws)
    ncols = _column_pass(mask, g, cols, r0, r1, c0, c1)
    if ncols == 0:
        return -1.0
    H, W = mask.shape
    acc = 0.0
    if (H - 1) * (H - 1) + (W - 1) * (W - 1) <= SQ16_MAX:
        for y in range(H):
            _row_sq16(g[y], c0, c1, d16, kv, kh, keep, px)
            cirow = ci[y]
            for p in range(W):
                e = sqrt_tab[d16[p]] - cirow[p]
                acc += e * e
        return acc / (H * W)
    for y in range(H):
        grow = g[y]
        n, npr = _envelope(grow, cols, ncols, c0, c1, v, zn, zd, pr)
        _row_owner(grow, n, v, zn, zd, pr, npr, mark, hk, pg)
        cirow = ci[y]
        o = 0
        for p in range(W):
            o = max(o, mark[p])
            d = p - v[o]
            e = sqrt_tab[min(d * d + hk[o], pg[p])] - cirow[p]
            acc += e * e
        _row_done(n, v, zn, zd, pr, npr, mark, pg)
    return acc / (H * W)


@numba.njit(cache=True, nogil=True)
def _map_vertices(polys, sc, off, out):
    """``out = polys * sc + off`` (M, K, 2): region pixels to the scoring grid's pixels."""
    for m in range(polys.shape[0]):
        for k in range(polys.shape[1]):
            out[m, k, 0] = polys[m, k, 0] * sc + off
            out[m, k, 1] = polys[m, k, 1] * sc + off


@numba.njit(parallel=True, cache=True)
def _score_kernel(polys, sc, off, escale, ci, sqrt_tab, limit, invalid, masks, gs, cnts, xss, wss, colss,
                  vs, zns, zds, prs, marks, hks, pgs, d16s, kvs, khs, keeps, px, tps, out):
    """Energies of P poses ``polys`` (P, M, K, 2) into ``out`` (P,).

    Vertices are checked against ``limit`` in the coordinates given, then
    mapped by ``u * sc + off`` to the grid of ``ci`` (skipped for the identity,
    ``sc == 1, off == 0``; ``tps`` (threads, M, K, 2) holds the mapped copy), and
    each mean is multiplied by ``escale`` (1 leaves it bit for bit). Invalid
    poses get ``invalid`` as it is.

    Scratch arrays have a leading thread axis (>= the number of threads) and
    are indexed by ``numba.get_thread_id()``: nothing is allocated per particle.
    ``masks`` and ``gs`` may have spare rows beyond H (padding between threads);
    ``px`` (>= W,) int16 ``0, 1, 2, ...`` is shared (read only).
    """
    H = ci.shape[0]
    W = ci.shape[1]
    identity = sc == 1.0 and off == 0.0
    for i in numba.prange(polys.shape[0]):
        t = numba.get_thread_id()
        p = polys[i]
        if not _vertices_ok(p, limit):
            out[i] = invalid
            continue
        if not identity:
            _map_vertices(p, sc, off, tps[t])
            p = tps[t]
        e = _energy_one(p, ci, sqrt_tab, masks[t, :H], gs[t, :H], cnts[t], xss[t], wss[t], colss[t], vs[t],
                        zns[t], zds[t], prs[t], marks[t, :W + 1], hks[t], pgs[t], d16s[t, :W], kvs[t], khs[t],
                        keeps[t], px)
        out[i] = invalid if e < 0.0 else e * escale
