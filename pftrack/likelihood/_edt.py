"""Exact Euclidean distance transform of a binary mask (numba kernel).

Felzenszwalb & Huttenlocher, "Distance transforms of sampled functions"
(Theory of Computing 8, 2012): the squared EDT is separable. Pass 1 gives,
per column, the distance to the nearest silhouette pixel in that column; for a
binary image this is a two-sweep count, no parabolas needed. Pass 2 takes,
per row, the lower envelope of the parabolas ``(p - q)^2 + g(q)^2``.

Everything is done in integers: the squared distances are exact, and the
envelope's breakpoints ``num / den`` are kept as integer pairs and compared by
cross-multiplication (no division, no rounding). Only the final square root is
floating point, and it is correctly rounded, so the result equals SciPy's.

Two prunings keep pass 2 short without changing its result:

- columns without any silhouette pixel contribute no parabola (FH's
  ``f = inf``); a person covers a third to a half of the region's columns;
- a column whose pass-1 value is >= both neighbours' (an interior pixel of a
  run of silhouette pixels, a plateau, a peak) adds no parabola: for any pixel
  p != q the neighbour on p's side is strictly nearer (``(p-q±1)^2 + g^2``
  beats ``(p-q)^2 + g_q^2`` when ``g <= g_q``), and pixel q itself is covered by
  taking ``min(envelope(p), g(p)^2)``, ``g(p)^2`` being an upper bound that is
  exact whenever parabola p is the nearest. Silhouette rows are mostly runs.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _column_pass(mask, g, cols):
    """Vertical distances to the silhouette into ``g`` (H, W) int32.

    Sweeps row by row (contiguous, branch-free, so it vectorises) rather than
    column by column. Writes the indices of the columns that contain
    silhouette pixels into ``cols`` (W,) and returns their count (0 for an
    empty mask). Entries of other columns are >= ``H + W`` and must not be used.
    """
    H, W = mask.shape
    big = np.int32(H + W)
    one = np.int32(1)
    zero = np.int32(0)
    # Row views and int32 constants let LLVM vectorise the sweeps.
    g0 = g[0]
    m0 = mask[0]
    for x in range(W):
        g0[x] = zero if m0[x] != 0 else big
    for y in range(1, H):
        prev = g[y - 1]
        cur = g[y]
        my = mask[y]
        for x in range(W):
            cur[x] = zero if my[x] != 0 else prev[x] + one
    for y in range(H - 2, -1, -1):
        nxt = g[y + 1]
        cur = g[y]
        for x in range(W):
            cur[x] = min(cur[x], nxt[x] + one)
    n = 0
    for x in range(W):
        if g[0, x] < big:
            cols[n] = x
            n += 1
    return n


@numba.njit(cache=True, nogil=True)
def _envelope(grow, cols, ncols, v, zn, zd):
    """Lower envelope of the parabolas of one row; returns its size (>= 1).

    ``grow`` (W,) is the row of pass 1. ``v`` (W,) receives the apex columns;
    parabola ``v[k]`` is lowest from breakpoint ``zn[k] / zd[k]`` (``zd > 0``;
    ``k = 0`` means from minus infinity) to breakpoint ``k + 1``. Needs
    ``ncols >= 1``.
    """
    last = grow.shape[0] - 1
    k = -1
    for i in range(ncols):
        q = cols[i]
        gq = np.int64(grow[q])
        if 0 < q < last and gq >= grow[q - 1] and gq >= grow[q + 1]:
            continue  # never strictly nearest except to pixel q itself (module docstring)
        hq = gq * gq + q * q
        num = np.int64(0)
        den = np.int64(1)
        while k >= 0:
            r = v[k]
            gr = np.int64(grow[r])
            num = hq - (gr * gr + r * r)
            den = 2 * (q - r)
            # Pop parabola k when the new one undercuts it before it starts.
            if k > 0 and num * zd[k] <= zn[k] * den:
                k -= 1
            else:
                break
        k += 1
        v[k] = q
        zn[k] = num
        zd[k] = den
    return k + 1


@numba.njit(cache=True, nogil=True)
def _edt_kernel(mask, g, cols, v, zn, zd, out):
    """Euclidean distance of each pixel of ``mask`` to its nearest nonzero pixel.

    ``out`` (H, W) float64; all ``inf`` when the mask is empty.
    """
    H, W = mask.shape
    ncols = _column_pass(mask, g, cols)
    if ncols == 0:
        out[:, :] = np.inf
        return
    for y in range(H):
        grow = g[y]
        n = _envelope(grow, cols, ncols, v, zn, zd)
        k = 0
        for p in range(W):
            while k + 1 < n and zn[k + 1] < p * zd[k + 1]:
                k += 1
            r = v[k]
            gr = np.int64(grow[r])
            gp = np.int64(grow[p])
            out[y, p] = math.sqrt(min((p - r) * (p - r) + gr * gr, gp * gp))
