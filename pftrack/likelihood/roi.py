"""Region of interest of an observed silhouette, scaled to a canonical height.

The likelihood costs O(H * W) per particle (a full distance transform of the
model), so the region is kept small and of a fixed height whatever the
subject's size in the frame: the silhouette's bounding box is scaled so its
height is ``DEFAULT_HEIGHT`` = 100 px (the height the motion database renders
its silhouettes at) and padded by ``DEFAULT_MARGIN`` = 10 % of that height on
every side, giving about 120 x 60-90 px for a walking person. The margin lets
a model limb that sticks out of the observed silhouette still be seen (and
penalised) by the energy; what falls outside the region is clipped.

The map from frame to region pixels is isotropic, ``u = s (x - x0)``,
``v = s (y - y0)`` (pixel centres at integer coordinates in both), so
body-model polygons in frame coordinates map into the region exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import PftrackError
from ._resample import _area_cover, _bbox_kernel

DEFAULT_HEIGHT = 100
DEFAULT_MARGIN = 0.10


@dataclass(frozen=True)
class Roi:
    """Frame-to-region map ``(u, v) = scale * ((x, y) - offset)``.

    Attributes
    ----------
    offset : (float, float)
        Frame point (x0, y0) that lands on the centre of region pixel (0, 0).
    scale : float
        Region pixels per frame pixel.
    shape : (int, int)
        Region (H, W).
    """

    offset: tuple[float, float]
    scale: float
    shape: tuple[int, int]

    @property
    def matrix(self) -> np.ndarray:
        """The 2 x 3 affine matrix frame -> region (as ``cv2.warpAffine`` takes it)."""
        s = self.scale
        x0, y0 = self.offset
        return np.array([[s, 0.0, -s * x0], [0.0, s, -s * y0]])

    def to_roi(self, points) -> np.ndarray:
        """Map (..., 2) frame points (x, y) to region pixels."""
        p = np.asarray(points, dtype=np.float64)
        return (p - np.asarray(self.offset)) * self.scale

    def to_frame(self, points) -> np.ndarray:
        """Map (..., 2) region points back to frame pixels."""
        p = np.asarray(points, dtype=np.float64)
        return p / self.scale + np.asarray(self.offset)


def _bbox(mask: np.ndarray) -> tuple[int, int, int, int]:
    """Bounding box (r0, r1, c0, c1) of a (H, W) uint8 0/1 mask."""
    r0, r1, c0, c1 = _bbox_kernel(mask)
    if r0 > r1:
        raise PftrackError("the silhouette mask is empty: no foreground pixel to build a region of interest "
                           "around (check the segmentation of this frame)")
    return int(r0), int(r1), int(c0), int(c1)


def _checked_mask(mask) -> np.ndarray:
    """The mask as a C-contiguous (H, W) uint8 0/1 array (no copy for a contiguous bool or 0/1 uint8 one)."""
    m = np.asarray(mask)
    if m.ndim != 2:
        raise PftrackError(f"a silhouette mask must be a 2-D array, got shape {m.shape}")
    if m.dtype == np.bool_ and m.flags.c_contiguous:
        return m.view(np.uint8)
    if m.dtype == np.uint8 and m.flags.c_contiguous:
        # Rendered and segmented masks are 0/1 (or 0/255): the kernels only test != 0.
        return m
    return np.ascontiguousarray(m != 0).view(np.uint8)


def canonical_scale(mask, height_px: float = DEFAULT_HEIGHT) -> float:
    """Scale that brings the silhouette's bounding-box height to ``height_px``.

    The bounding box of rows ``r0..r1`` is ``r1 - r0 + 1`` pixels high (pixel
    extents, not centre distances).
    """
    r0, r1, _, _ = _bbox(_checked_mask(mask))
    return float(height_px) / (r1 - r0 + 1)


def _check_params(canonical_height, margin) -> None:
    if not (canonical_height >= 4 and math.isfinite(canonical_height)):
        raise PftrackError(f"canonical height must be at least 4 px, got {canonical_height}")
    if not (0 <= margin <= 2):
        raise PftrackError(f"margin must be a fraction of the height in [0, 2], got {margin}")


def roi_coverage(mask, canonical_height: float = DEFAULT_HEIGHT,
                 margin: float = DEFAULT_MARGIN) -> tuple[Roi, np.ndarray]:
    """The region of :func:`make_roi` and the covered fraction of each region pixel.

    Parameters and errors as :func:`make_roi`.

    Returns
    -------
    roi : Roi
    coverage : (h, w) numpy.ndarray of float64
        Fraction in [0, 1] of each region pixel's footprint (a square of
        ``1 / scale`` frame pixels) covered by foreground; ``make_roi``'s mask
        is ``cover_to_mask(coverage)``. The down-sampled observation of the
        coarse likelihood level is the block mean of this
        (:func:`pftrack.likelihood.api.coarse_mask`).
    """
    _check_params(canonical_height, margin)
    m = _checked_mask(mask)
    r0, r1, c0, c1 = _bbox(m)
    s = float(canonical_height) / (r1 - r0 + 1)
    pad = int(round(margin * canonical_height))
    h = int(round(canonical_height)) + 2 * pad
    bw = (c1 - c0 + 1) * s
    w = int(math.ceil(bw - 1e-9)) + 2 * pad
    # Region pixel j spans frame [left + j / s, left + (j + 1) / s); the box is
    # centred horizontally in the region and starts ``pad`` pixels from the top.
    top = (r0 - 0.5) - pad / s
    left = (c0 - 0.5) - (w - bw) / 2.0 / s
    roi = Roi(offset=(left + 0.5 / s, top + 0.5 / s), scale=s, shape=(h, w))

    # Only the frame pixels the region can touch take part.
    fy0 = max(int(math.floor(top)), 0)
    fy1 = min(int(math.ceil(top + h / s)) + 1, m.shape[0])
    fx0 = max(int(math.floor(left)), 0)
    fx1 = min(int(math.ceil(left + w / s)) + 1, m.shape[1])
    crop = m[fy0:fy1, fx0:fx1]
    ey = (top - fy0) + np.arange(h + 1) / s
    ex = (left - fx0) + np.arange(w + 1) / s
    # Frame pixel c of the crop spans [c - 0.5, c + 0.5) in crop coordinates; the
    # kernel computes (A_y @ crop @ A_x.T) * s^2 with A the overlap lengths, skipping zeros.
    cover = np.empty((h, w), np.float64)
    _area_cover(crop, ey, ex, s * s, np.empty((h, crop.shape[1]), np.float64), cover)
    return roi, cover


def cover_to_mask(coverage) -> np.ndarray:
    """Region mask from covered fractions: set where at least half is covered (uint8 0/1).

    The ``1e-9`` slack keeps an exact half (e.g. two of four pixels at scale 1/2)
    from falling below the threshold by rounding.
    """
    return (np.asarray(coverage) >= 0.5 - 1e-9).astype(np.uint8)


def make_roi(mask, canonical_height: float = DEFAULT_HEIGHT,
             margin: float = DEFAULT_MARGIN) -> tuple[Roi, np.ndarray]:
    """Crop and scale an observed frame silhouette to the likelihood's region.

    Parameters
    ----------
    mask : (H, W) array_like
        Frame silhouette, nonzero = foreground.
    canonical_height : float
        Height in region pixels of the silhouette's bounding box.
    margin : float
        Padding on every side, as a fraction of ``canonical_height`` (rounded
        to whole region pixels).

    Returns
    -------
    roi : Roi
        The frame-to-region map.
    roi_mask : (h, w) numpy.ndarray of uint8
        The silhouette resampled into the region: a region pixel is set when at
        least half of its footprint (a square of ``1 / scale`` frame pixels)
        is covered by foreground. This is exact area averaging (what
        ``cv2.resize(..., INTER_AREA)`` does when shrinking) at an arbitrary,
        isotropic scale; ``cv2.resize`` would need integer output sizes in both
        axes and so a slightly different scale in x and in y.

    Raises
    ------
    pftrack.errors.PftrackError
        The mask is empty or not 2-D, or an argument is out of range.
    """
    roi, cover = roi_coverage(mask, canonical_height, margin)
    return roi, cover_to_mask(cover)
