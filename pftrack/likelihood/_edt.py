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
  Only the pruned columns need that ``min`` (for every other column the
  envelope is already <= ``g(p)^2``), so their ``g^2`` goes to a row buffer
  that is ``BIG`` elsewhere.

Pass 1 only sweeps the bounding box of the silhouette (rows above and below it
have closed forms); pass 2 evaluates each row's envelope without a
data-dependent branch: each parabola's first pixel ``floor(z_k) + 1`` is marked
and a running maximum gives every pixel its parabola.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: "No pruned column here" in ``pg`` (see ``_row_owner``): above every squared
#: distance a grid can hold.
BIG = np.int64(1) << 62


@numba.njit(cache=True, nogil=True)
def _column_pass(mask, g, cols, r0, r1, c0, c1):
    """Vertical distances to the silhouette into ``g`` (H, W) int32.

    ``r0..r1`` x ``c0..c1`` (inclusive) is a box containing every silhouette
    pixel. Only its columns are written: inside the box by a downward and an
    upward sweep, row by row (contiguous, branch-free, so they vectorise);
    above and below it by the closed forms ``g(r0) + (r0 - y)`` and
    ``g(r1) + (y - r1)`` (the nearest pixel of a column is its top or bottom
    one). Columns of the box without silhouette get values >= ``H + W``;
    columns outside the box are not touched and must not be read. Writes the
    indices of the columns that contain silhouette pixels into ``cols`` (W,)
    and returns their count (0 for an empty box, ``r0 > r1``).
    """
    H, W = mask.shape
    if r0 > r1:
        return 0
    big = np.int32(H + W)
    one = np.int32(1)
    zero = np.int32(0)
    # Row views and int32 constants let LLVM vectorise the sweeps.
    g0 = g[r0, c0:c1 + 1]
    m0 = mask[r0, c0:c1 + 1]
    bw = c1 - c0 + 1
    for x in range(bw):
        g0[x] = zero if m0[x] != 0 else big
    for y in range(r0 + 1, r1 + 1):
        prev = g[y - 1, c0:c1 + 1]
        cur = g[y, c0:c1 + 1]
        my = mask[y, c0:c1 + 1]
        for x in range(bw):
            cur[x] = zero if my[x] != 0 else prev[x] + one
    for y in range(r1 - 1, r0 - 1, -1):
        nxt = g[y + 1, c0:c1 + 1]
        cur = g[y, c0:c1 + 1]
        for x in range(bw):
            cur[x] = min(cur[x], nxt[x] + one)
    for y in range(r0):
        cur = g[y, c0:c1 + 1]
        d = np.int32(r0 - y)
        for x in range(bw):
            cur[x] = g0[x] + d
    g1 = g[r1, c0:c1 + 1]
    for y in range(r1 + 1, H):
        cur = g[y, c0:c1 + 1]
        d = np.int32(y - r1)
        for x in range(bw):
            cur[x] = g1[x] + d
    n = 0
    for x in range(bw):
        if g0[x] < big:
            cols[n] = c0 + x
            n += 1
    return n


@numba.njit(cache=True, nogil=True)
def _envelope(grow, cols, ncols, c0, c1, v, zn, zd, pr):
    """Lower envelope of the parabolas of one row; returns ``(size >= 1, pruned)``.

    ``grow`` (W,) is the row of pass 1 (read only in columns ``c0..c1``, the
    box of ``_column_pass``). ``v`` (W,) receives the apex columns; parabola
    ``v[k]`` is lowest from breakpoint ``zn[k] / zd[k]`` (``zd > 0``; ``k = 0``
    means from minus infinity) to breakpoint ``k + 1``. The pruned columns
    (module docstring) go to ``pr`` (W,), their count is returned. Needs
    ``ncols >= 1``. Columns ``c0`` and ``c1`` are never pruned: their outer
    neighbour has no silhouette pixel (or is off the grid).
    """
    k = -1
    npr = 0
    for i in range(ncols):
        q = cols[i]
        gq = np.int64(grow[q])
        # A data-dependent branch, but a well predicted one: pruned columns come
        # in runs (the interior of a run of silhouette pixels). A branch-free
        # split into two lists measured slower.
        if c0 < q < c1 and gq >= grow[q - 1] and gq >= grow[q + 1]:
            pr[npr] = q  # never strictly nearest except to pixel q itself (module docstring)
            npr += 1
            continue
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
    return k + 1, npr


@numba.njit(cache=True, nogil=True)
def _row_owner(grow, n, v, zn, zd, pr, npr, mark, hk, pg):
    """Prepare the evaluation of one row's envelope (see ``_row_sq``).

    Parabola ``k`` is the nearest for the pixels ``p`` with
    ``z_k < p <= z_(k+1)`` (the breakpoints strictly increase), i.e. from
    ``s_k = floor(z_k) + 1``. ``floor(num / den)`` is exact in floating point:
    for a non-integer quotient the distance to the next integer is >= 1/den,
    more than the rounding error ``|num / den| * 2**-53`` while ``|num| < 2**53``.
    Sets ``mark[s_k] = k`` (``mark`` (W + 1,) all 0 on entry), so that a
    running maximum of ``mark`` gives each pixel its parabola without a data
    dependent branch, ``hk[k] = g(v[k])^2``, and ``pg[q] = g(q)^2`` for the
    pruned columns (``pg`` all ``BIG`` on entry). ``_row_done`` restores both.
    """
    W = mark.shape[0] - 1
    for k in range(n):
        r = v[k]
        gr = np.int64(grow[r])
        hk[k] = gr * gr
    for k in range(1, n):
        f = math.floor(np.float64(zn[k]) / np.float64(zd[k])) + 1.0
        s = int(min(max(f, 0.0), np.float64(W)))
        mark[s] = k
    for i in range(npr):
        q = pr[i]
        gq = np.int64(grow[q])
        pg[q] = gq * gq


@numba.njit(cache=True, nogil=True)
def _row_done(n, v, zn, zd, pr, npr, mark, pg):
    """Undo ``_row_owner``'s writes to ``mark`` and ``pg`` (cheaper than clearing them)."""
    W = mark.shape[0] - 1
    for k in range(1, n):
        f = math.floor(np.float64(zn[k]) / np.float64(zd[k])) + 1.0
        s = int(min(max(f, 0.0), np.float64(W)))
        mark[s] = 0
    for i in range(npr):
        pg[pr[i]] = BIG


@numba.njit(cache=True, nogil=True)
def _row_sq(grow, n, v, zn, zd, pr, npr, d2, mark, hk, pg):
    """Squared distances of one row into ``d2`` (W,) from its envelope.

    ``d2[p] = min((p - v[o])^2 + g(v[o])^2, pg[p])`` with ``o`` the running
    maximum of ``mark``: the envelope's value, or a pruned column's own
    ``g^2`` (module docstring).
    """
    W = d2.shape[0]
    _row_owner(grow, n, v, zn, zd, pr, npr, mark, hk, pg)
    o = 0
    for p in range(W):
        o = max(o, mark[p])
        d = p - v[o]
        d2[p] = min(d * d + hk[o], pg[p])
    _row_done(n, v, zn, zd, pr, npr, mark, pg)


@numba.njit(cache=True, nogil=True)
def _edt_kernel(mask, g, cols, v, zn, zd, pr, d2, mark, hk, pg, out):
    """Euclidean distance of each pixel of ``mask`` to its nearest nonzero pixel.

    ``out`` (H, W) float64; all ``inf`` when the mask is empty.
    """
    H, W = mask.shape
    ncols = _column_pass(mask, g, cols, 0, H - 1, 0, W - 1)
    if ncols == 0:
        out[:, :] = np.inf
        return
    for y in range(H):
        grow = g[y]
        n, npr = _envelope(grow, cols, ncols, 0, W - 1, v, zn, zd, pr)
        _row_sq(grow, n, v, zn, zd, pr, npr, d2, mark, hk, pg)
        for p in range(W):
            out[y, p] = math.sqrt(d2[p])
