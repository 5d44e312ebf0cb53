"""Exact Euclidean distance transform of a binary mask (numba kernel).

Felzenszwalb & Huttenlocher, "Distance transforms of sampled functions"
(Theory of Computing 8, 2012): the squared EDT is separable. Pass 1 gives,
per column, the distance to the nearest silhouette pixel in that column; for a
binary image this is a two-sweep count, no parabolas needed. Pass 2 takes,
per row, the lower envelope of the parabolas ``(p - q)^2 + g(q)^2``.

Everything is integer-valued until the final square root, so the result is
exact (the squared distances are exact integers; the envelope's breakpoints
are rationals with denominators <= 2W, far coarser than float64 rounding).

Columns without any silhouette pixel contribute no parabola (FH's "f = inf"),
so pass 2 only visits the columns the silhouette occupies: a person covers a
third to a half of the ROI's columns.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _column_pass(mask, g, cols):
    """Vertical distances to the silhouette into ``g`` (H, W) int32.

    Sweeps row by row (contiguous in memory) rather than column by column.
    Writes the indices of the columns that contain silhouette pixels into
    ``cols`` (W,) and returns their count (0 for an empty mask). Entries of
    columns without silhouette are left at ``H + W`` and must not be used.
    """
    H, W = mask.shape
    big = H + W
    for x in range(W):
        g[0, x] = 0 if mask[0, x] else big
    for y in range(1, H):
        for x in range(W):
            if mask[y, x]:
                g[y, x] = 0
            else:
                v = g[y - 1, x] + 1
                g[y, x] = v if v < big else big
    for y in range(H - 2, -1, -1):
        for x in range(W):
            v = g[y + 1, x] + 1
            if v < g[y, x]:
                g[y, x] = v
    n = 0
    for x in range(W):
        if g[0, x] < big:
            cols[n] = x
            n += 1
    return n


@numba.njit(cache=True, nogil=True)
def _envelope(grow, cols, ncols, v, z):
    """Lower envelope of the parabolas of one row; returns its size.

    ``v`` (W,) int32 receives the apex columns, ``z`` (W + 1,) float64 the
    breakpoints (parabola ``v[k]`` is lowest on ``z[k] <= p <= z[k + 1]``).
    Needs ``ncols >= 1``.
    """
    q = cols[0]
    v[0] = q
    z[0] = -np.inf
    z[1] = np.inf
    k = 0
    for i in range(1, ncols):
        q = cols[i]
        gq = grow[q]
        hq = gq * gq + q * q
        while True:
            r = v[k]
            gr = grow[r]
            s = (hq - (gr * gr + r * r)) / (2.0 * (q - r))
            if s <= z[k]:
                k -= 1  # z[0] = -inf stops this before k < 0
            else:
                break
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = np.inf
    return k + 1


@numba.njit(cache=True, nogil=True)
def _edt_kernel(mask, g, cols, v, z, out):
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
        _envelope(grow, cols, ncols, v, z)
        k = 0
        for p in range(W):
            while z[k + 1] < p:
                k += 1
            r = v[k]
            gr = grow[r]
            out[y, p] = math.sqrt((p - r) * (p - r) + gr * gr)
