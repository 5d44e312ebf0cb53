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

#: Grids whose largest squared distance ``(H-1)**2 + (W-1)**2`` is at most this
#: take the 16-bit row pass (``_row_sq16``); larger ones the envelope.
SQ16_MAX = 32767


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
def _window_nonempty(grow, q, c0, c1, W):
    """1 if parabola ``q`` of the row can be the strict minimum somewhere but at ``q`` itself (``_row_sq16``), else 0.

    The scalar form of ``_row_sq16``'s window test, with the neighbours outside
    ``c0..c1`` (not read) imposing nothing.
    """
    gq = np.int64(grow[q])
    h = gq * gq
    a = 0
    b = W - 1
    if q > c0:
        gl = np.int64(grow[q - 1])
        a = max(a, q - ((gl * gl - h) >> 1))
    if q < c1:
        gr = np.int64(grow[q + 1])
        b = min(b, q - ((h - gr * gr - 2) >> 1) - 1)
    return np.uint8((a < b) | ((a == b) & (a != q)))


@numba.njit(cache=True, nogil=True)
def _row_sq16(grow, c0, c1, d16, kv, kh, keep, px):
    """Squared distances of one row into ``d16`` (W,) int16: window-pruned brute force.

    The alternative to the envelope (``_envelope`` + ``_row_sq``) for grids
    whose squared distances fit in 16 bits (``SQ16_MAX``): the minimum over the
    parabolas ``(p - q)^2 + g(q)^2`` of the row is taken by full-row vector
    passes (16 pixels per AVX2 instruction) over the few parabolas that can
    win anywhere, which costs less than building the envelope (a branchy
    stack) and evaluating it (a running maximum and gathers).

    Which parabolas can win: compared with its left neighbour ``q - 1``,
    parabola ``q`` is strictly lower only at ``p >= q + ceil(dl / 2)``,
    ``dl = g(q)^2 - g(q-1)^2``; compared with its right neighbour only at
    ``p <= q - floor((dr - 2) / 2) - 1``, ``dr = g(q)^2 - g(q+1)^2`` (expand the
    squares: the difference of two neighbouring parabolas is linear in p).
    Ties go to the left neighbour and are strict on the right, so of the
    parabolas attaining a pixel's minimum the leftmost one of a run of
    neighbours is never excluded: every pixel keeps one of its minimisers. A
    parabola whose window is empty is dropped; one whose window is its own
    pixel only is covered by ``d16[q] = g(q)^2`` (the same argument as the
    plateau pruning of the module docstring). On body silhouettes about 14 of
    the ~45 columns of a row remain (the envelope's pruning keeps ~29).
    Columns of the box without silhouette (``g >= H + W``) always have an empty
    window; columns outside ``c0..c1`` are not read.

    ``kv``, ``kh`` (>= c1 - c0 + 5,) int16 and ``keep`` (>= W,) uint8 are
    scratch; ``px`` (>= W,) int16 holds
    ``0, 1, 2, ...``. Needs ``(H-1)^2 + (W-1)^2 <= SQ16_MAX``: then no sum
    below overflows (``|p - q| <= W - 1``, ``g(q) <= H - 1`` for a kept column).
    """
    W = d16.shape[0]
    top = np.int16(SQ16_MAX)
    top32 = np.int32(SQ16_MAX)
    for p in range(W):
        d16[p] = top
    # Row views indexed from 0 and int32 arithmetic let LLVM vectorise the two
    # loops below (the values fit: g <= 2 H + W even in empty box columns).
    gb = grow[c0:c1 + 1]
    db = d16[c0:c1 + 1]
    for i in range(c1 - c0 + 1):
        gq = gb[i]
        db[i] = np.int16(min(gq * gq, top32))  # g(q)^2: exact for a pixel whose own parabola wins
    n = c1 - c0 - 1
    if n > 0:
        gm = grow[c0:c1 - 1]
        gc = grow[c0 + 1:c1]
        gp = grow[c0 + 2:c1 + 1]
        kq = keep[c0 + 1:c1]
        wm = np.int32(W - 1)
        one = np.int32(1)
        two = np.int32(2)
        zero = np.int32(0)
        base = np.int32(c0 + 1)
        for i in range(n):
            q = np.int32(i) + base
            h = gc[i] * gc[i]
            gl = gm[i]
            gr = gp[i]
            a = max(q - ((gl * gl - h) >> one), zero)  # q + ceil(dl / 2); >> 1 is floor(/ 2) for negatives too
            b = min(q - ((h - gr * gr - two) >> one) - one, wm)
            kq[i] = np.uint8((a < b) | ((a == b) & (a != q)))
    # The box's edge columns have a neighbour on one side only.
    keep[c0] = _window_nonempty(grow, c0, c0, c1, W)
    keep[c1] = _window_nonempty(grow, c1, c0, c1, W)
    nk = 0
    for q in range(c0, c1 + 1):
        # Branch-free compaction: always write, advance only for a useful window.
        kv[nk] = np.int16(q)
        kh[nk] = d16[q]
        nk += keep[q]
    if nk == 0:
        return
    # Pad to a multiple of 4 with the last parabola (min is idempotent) so each
    # pass below takes four parabolas: a quarter of the loads and stores of d16.
    while nk % 4 != 0:
        kv[nk] = kv[nk - 1]
        kh[nk] = kh[nk - 1]
        nk += 1
    for k in range(0, nk, 4):
        v0 = kv[k]
        h0 = kh[k]
        v1 = kv[k + 1]
        h1 = kh[k + 1]
        v2 = kv[k + 2]
        h2 = kh[k + 2]
        v3 = kv[k + 3]
        h3 = kh[k + 3]
        for p in range(W):
            x = px[p]
            # Explicit int16 casts: numba widens int16 arithmetic to int64, which
            # would not vectorise on AVX2; the values fit (docstring).
            a0 = np.int16(x - v0)
            a1 = np.int16(x - v1)
            a2 = np.int16(x - v2)
            a3 = np.int16(x - v3)
            m = min(min(np.int16(np.int16(a0 * a0) + h0), np.int16(np.int16(a1 * a1) + h1)),
                    min(np.int16(np.int16(a2 * a2) + h2), np.int16(np.int16(a3 * a3) + h3)))
            d16[p] = min(d16[p], m)


@numba.njit(cache=True, nogil=True)
def _edt_kernel(mask, g, cols, v, zn, zd, pr, d2, mark, hk, pg, d16, kv, kh, keep, px, out):
    """Euclidean distance of each pixel of ``mask`` to its nearest nonzero pixel.

    ``out`` (H, W) float64; all ``inf`` when the mask is empty. Rows go through
    ``_row_sq16`` when the grid is small enough (``SQ16_MAX``), else through the
    envelope; both are exact.
    """
    H, W = mask.shape
    ncols = _column_pass(mask, g, cols, 0, H - 1, 0, W - 1)
    if ncols == 0:
        out[:, :] = np.inf
        return
    small = (H - 1) * (H - 1) + (W - 1) * (W - 1) <= SQ16_MAX
    for y in range(H):
        grow = g[y]
        if small:
            _row_sq16(grow, 0, W - 1, d16, kv, kh, keep, px)
            for p in range(W):
                out[y, p] = math.sqrt(d16[p])
        else:
            n, npr = _envelope(grow, cols, ncols, 0, W - 1, v, zn, zd, pr)
            _row_sq(grow, n, v, zn, zd, pr, npr, d2, mark, hk, pg)
            for p in range(W):
                out[y, p] = math.sqrt(d2[p])
