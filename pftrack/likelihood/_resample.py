"""Bounding box and area resampling of a frame silhouette into the region (numba kernels).

The region-of-interest set-up runs once per frame between parallel likelihood
calls. Its former NumPy form (``A_y @ crop @ A_x.T`` with dense overlap
matrices) went through multithreaded BLAS, whose spinning threads fought
numba's OpenMP threads for the two cores (10-25 ms per frame in a tracker
instead of < 1 ms). These kernels are serial, touch each frame pixel of the
crop once, and skip the zero overlaps.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _bbox_kernel(mask):
    """Bounding box ``(r0, r1, c0, c1)`` (inclusive) of the nonzero pixels of ``mask`` (H, W) uint8.

    ``r0 > r1`` when the mask is empty. Each row is first OR-reduced (a loop
    that vectorises); only rows with a pixel are searched for their ends.
    """
    H, W = mask.shape
    r0 = H
    r1 = -1
    c0 = W
    c1 = -1
    for y in range(H):
        row = mask[y]
        acc = np.uint8(0)
        for x in range(W):
            acc |= row[x]
        if acc == 0:
            continue
        if r0 == H:
            r0 = y
        r1 = y
        a = 0
        while row[a] == 0:
            a += 1
        b = W - 1
        while row[b] == 0:
            b -= 1
        c0 = min(c0, a)
        c1 = max(c1, b)
    return r0, r1, c0, c1


@numba.njit(cache=True, nogil=True)
def _overlap_row(e0, e1, n, idx, wt):
    """Overlaps of the interval ``[e0, e1)`` with source pixels ``c`` (spanning ``[c - 0.5, c + 0.5)``).

    The same expression as the dense overlap matrix, ``min(e1, c + 0.5) -
    max(e0, c - 0.5)``, for the pixels it can be positive on; writes their
    indices and weights into ``idx``, ``wt`` and returns their count.
    """
    a = max(int(np.floor(e0 + 0.5)), 0)
    b = min(int(np.floor(e1 + 0.5)), n - 1)
    k = 0
    for c in range(a, b + 1):
        o = min(e1, c + 0.5) - max(e0, c - 0.5)
        if o > 0.0:
            idx[k] = c
            wt[k] = o
            k += 1
    return k


@numba.njit(cache=True, nogil=True)
def _area_cover(crop, ey, ex, s2, tmp, cover):
    """Covered fraction of every region pixel, ``cover`` (h, w) float64.

    ``crop`` (Hc, Wc) uint8 is the part of the frame mask the region can touch;
    region row ``i`` spans crop rows ``[ey[i], ey[i+1])`` and column ``j`` crop
    columns ``[ex[j], ex[j+1])`` (crop pixel ``c`` spans ``[c - 0.5, c + 0.5)``);
    ``s2`` is the squared scale (area of a frame pixel in region pixels).
    ``tmp`` (h, Wc) float64 is scratch: rows first, then columns.
    """
    h, w = cover.shape
    hc, wc = crop.shape
    nmax = max(hc, wc) + 2
    idx = np.empty(nmax, np.int64)
    wt = np.empty(nmax, np.float64)
    for i in range(h):
        k = _overlap_row(ey[i], ey[i + 1], hc, idx, wt)
        t = tmp[i]
        for c in range(wc):
            t[c] = 0.0
        for q in range(k):
            r = idx[q]
            o = wt[q]
            src = crop[r]
            for c in range(wc):
                if src[c] != 0:
                    t[c] += o
    for j in range(w):
        k = _overlap_row(ex[j], ex[j + 1], wc, idx, wt)
        for i in range(h):
            acc = 0.0
            for q in range(k):
                acc += tmp[i, idx[q]] * wt[q]
            cover[i, j] = acc * s2
