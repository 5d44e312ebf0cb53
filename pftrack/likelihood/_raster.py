"""Scanline polygon rasteriser (numba kernel).

Coverage rule: pixel (row i, column j) has its centre at (x=j, y=i) and is set
when that centre lies inside the polygon under the **nonzero winding rule**.
Ties are broken half-open, like most GPU rasterisers: an edge covers the rows
``ylo <= y < yhi`` and a span between two crossings covers the columns
``xa <= x < xb``. So a centre exactly on a left or top boundary is inside, on a
right or bottom boundary outside, and two polygons sharing an edge never both
claim (nor both miss) a pixel on it. Zero-area polygons draw nothing.

Nonzero (rather than even-odd) because body-part contours built from offset
curves can fold over themselves at a sharply bent joint; the fold is then
filled instead of punched out as a hole.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _fill_polygon(poly, mask, cnt, xs, ws):
    """OR one closed polygon (K, 2) into ``mask`` (H, W) uint8.

    ``cnt`` (H,) int32, ``xs`` (H, K) float64 and ``ws`` (H, K) int8 are
    scratch: per-row crossing lists (a row meets each edge at most once, so K
    slots per row suffice). Vertices must be finite and of moderate size (the
    caller checks); coordinates far outside the grid are clipped here.

    Returns the bounding box ``(r0, r1, c0, c1)`` (inclusive) of the pixels it
    set, or ``(H, -1, W, -1)`` when it set none.
    """
    H, W = mask.shape
    K = poly.shape[0]
    ymin = np.inf
    ymax = -np.inf
    for k in range(K):
        y = poly[k, 1]
        if y < ymin:
            ymin = y
        if y > ymax:
            ymax = y
    # Rows whose centre line y satisfies ymin <= y < ymax, clipped to the grid
    # in floating point before any cast so huge coordinates cannot overflow.
    fr0 = max(math.ceil(ymin), 0.0)
    fr1 = min(math.ceil(ymax) - 1.0, H - 1.0)
    br0 = H
    br1 = -1
    bc0 = W
    bc1 = -1
    if fr0 > fr1:
        return br0, br1, bc0, bc1
    r0 = int(fr0)
    r1 = int(fr1)
    for y in range(r0, r1 + 1):
        cnt[y] = 0
    for k in range(K):
        x0 = poly[k, 0]
        y0 = poly[k, 1]
        kn = k + 1 if k + 1 < K else 0
        x1 = poly[kn, 0]
        y1 = poly[kn, 1]
        if y0 == y1:
            continue  # horizontal edges never cross a centre line half-openly
        if y0 < y1:
            lo = y0
            hi = y1
            w = 1
        else:
            lo = y1
            hi = y0
            w = -1
        fa = max(math.ceil(lo), fr0)
        fb = min(math.ceil(hi) - 1.0, fr1)
        if fa > fb:
            continue
        dxdy = (x1 - x0) / (y1 - y0)
        for y in range(int(fa), int(fb) + 1):
            c = cnt[y]
            xs[y, c] = x0 + (y - y0) * dxdy
            ws[y, c] = w
            cnt[y] = c + 1
    for y in range(r0, r1 + 1):
        n = cnt[y]
        # Insertion sort: a body-part contour meets a row 2-6 times.
        for i in range(1, n):
            xv = xs[y, i]
            wv = ws[y, i]
            j = i - 1
            while j >= 0 and xs[y, j] > xv:
                xs[y, j + 1] = xs[y, j]
                ws[y, j + 1] = ws[y, j]
                j -= 1
            xs[y, j + 1] = xv
            ws[y, j + 1] = wv
        wind = 0
        for i in range(n - 1):
            wind += ws[y, i]
            if wind != 0:
                fa = max(math.ceil(xs[y, i]), 0.0)
                fb = min(math.ceil(xs[y, i + 1]) - 1.0, W - 1.0)
                if fa <= fb:
                    a = int(fa)
                    b = int(fb)
                    for x in range(a, b + 1):
                        mask[y, x] = 1
                    br0 = min(br0, y)
                    br1 = max(br1, y)
                    bc0 = min(bc0, a)
                    bc1 = max(bc1, b)
    return br0, br1, bc0, bc1


@numba.njit(cache=True, nogil=True)
def _rasterize_union(polys, mask, cnt, xs, ws):
    """Clear ``mask`` and OR the M polygons ``polys`` (M, K, 2) into it.

    Returns the bounding box ``(r0, r1, c0, c1)`` of the set pixels (inclusive;
    ``r0 > r1`` when none is set).
    """
    H, W = mask.shape
    mask[:, :] = 0
    r0 = H
    r1 = -1
    c0 = W
    c1 = -1
    for m in range(polys.shape[0]):
        a0, a1, b0, b1 = _fill_polygon(polys[m], mask, cnt, xs, ws)
        r0 = min(r0, a0)
        r1 = max(r1, a1)
        c0 = min(c0, b0)
        c1 = max(c1, b1)
    return r0, r1, c0, c1


@numba.njit(cache=True, nogil=True)
def _vertices_ok(polys, limit):
    """True when every vertex is finite and within ``limit`` of the origin per axis.

    Written as ``not (abs(v) <= limit)`` so NaN fails the test.
    """
    for m in range(polys.shape[0]):
        for k in range(polys.shape[1]):
            for d in range(2):
                if not (abs(polys[m, k, d]) <= limit):
                    return False
    return True
