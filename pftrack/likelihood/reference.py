"""Slow, obviously-correct references for the likelihood kernels (tests and benchmarks only).

Coverage rule of ``reference_rasterize``: OpenCV's ``fillPoly`` with 8
fractional bits. OpenCV draws the polygon's outline as well as its interior,
so it also sets most pixels that the boundary passes through even when their
centre is outside; the kernel sets exactly the pixels whose centre is inside.
The two agree except on pixels within about one pixel of the boundary.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

from .api import invalid_energy, rasterize

_SHIFT = 8


def reference_rasterize(polys_one, shape) -> np.ndarray:
    """Union of polygons (M, K, 2) by ``cv2.fillPoly``, one polygon at a time, OR'ed.

    One call per polygon: ``fillPoly`` given several contours fills them as one
    even-odd region, which would punch holes where two body parts overlap.
    """
    p = np.asarray(polys_one, dtype=np.float64)
    if p.ndim == 2:
        p = p[None]
    out = np.zeros(tuple(shape), np.uint8)
    for poly in p:
        pts = np.round(poly * (1 << _SHIFT)).astype(np.int32)
        cv2.fillPoly(out, [pts], 1, lineType=cv2.LINE_8, shift=_SHIFT)
    return out


def reference_distance_transform(mask) -> np.ndarray:
    """``scipy.ndimage.distance_transform_edt`` of the background; ``inf`` for an empty mask."""
    m = np.asarray(mask) != 0
    if not m.any():
        return np.full(m.shape, np.inf)
    return ndimage.distance_transform_edt(~m)


def reference_energy(observed_mask, polys_one, raster: str = "opencv") -> float:
    """Eq. (13) the slow way: rasterise, scipy EDT of both silhouettes, NumPy mean.

    Parameters
    ----------
    observed_mask : (H, W) array_like
        Observed silhouette (region pixels).
    polys_one : (M, K, 2) array_like
        One posed body model.
    raster : {"opencv", "pftrack"}
        ``"opencv"`` rasterises with ``cv2.fillPoly`` (differs from the kernel on
        boundary pixels); ``"pftrack"`` with the package's own rasteriser, so the
        DT and the energy can be compared with the kernel exactly.
    """
    obs = np.asarray(observed_mask) != 0
    shape = obs.shape
    p = np.asarray(polys_one, dtype=np.float64)
    bad = invalid_energy(shape)
    if not np.isfinite(p).all() or np.abs(p).max() > 1e6:
        return bad
    if raster == "opencv":
        model = reference_rasterize(p, shape)
    elif raster == "pftrack":
        model = rasterize(p, shape)
    else:
        raise ValueError(f"raster must be 'opencv' or 'pftrack', got {raster!r}")
    if not model.any():
        return bad
    ci = reference_distance_transform(obs)
    cm = reference_distance_transform(model)
    return float(np.mean((cm - ci) ** 2))


def _dense_overlap(edges: np.ndarray, n_src: int) -> np.ndarray:
    """(n, n_src) lengths of overlap of intervals [edges[i], edges[i+1]) with source pixels [c - 0.5, c + 0.5)."""
    c = np.arange(n_src)[None, :]
    hi = np.minimum(edges[1:, None], c + 0.5)
    lo = np.maximum(edges[:-1, None], c - 0.5)
    return np.clip(hi - lo, 0.0, None)


def reference_area_cover(frame_mask, top: float, left: float, step: float, shape) -> np.ndarray:
    """Covered fraction of each cell of a grid laid on a frame, by dense overlap matrices.

    Cell (i, j) spans frame rows ``[top + i step, top + (i+1) step)`` and columns
    ``[left + j step, left + (j+1) step)`` (frame pixel r spans ``[r - 0.5, r + 0.5)``);
    the result is ``A_y @ mask @ A_x.T / step**2``, the former NumPy form of
    ``make_roi``'s resampling (``step = 1 / scale``; ``step = 2 / scale`` gives the
    half-resolution grid of the coarse likelihood level directly from the frame).
    """
    m = (np.asarray(frame_mask) != 0).astype(np.float64)
    h, w = shape
    ey = top + np.arange(h + 1) * step
    ex = left + np.arange(w + 1) * step
    return (_dense_overlap(ey, m.shape[0]) @ m @ _dense_overlap(ex, m.shape[1]).T) / (step * step)
