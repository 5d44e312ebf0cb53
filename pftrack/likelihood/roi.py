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
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        raise PftrackError("the silhouette mask is empty: no foreground pixel to build a region of interest "
                           "around (check the segmentation of this frame)")
    cols = np.flatnonzero(mask.any(axis=0))
    return int(rows[0]), int(rows[-1]), int(cols[0]), int(cols[-1])


def _checked_mask(mask) -> np.ndarray:
    m = np.asarray(mask)
    if m.ndim != 2:
        raise PftrackError(f"a silhouette mask must be a 2-D array, got shape {m.shape}")
    return m != 0


def canonical_scale(mask, height_px: float = DEFAULT_HEIGHT) -> float:
    """Scale that brings the silhouette's bounding-box height to ``height_px``.

    The bounding box of rows ``r0..r1`` is ``r1 - r0 + 1`` pixels high (pixel
    extents, not centre distances).
    """
    r0, r1, _, _ = _bbox(_checked_mask(mask))
    return float(height_px) / (r1 - r0 + 1)


def _overlap(edges: np.ndarray, n_src: int) -> np.ndarray:
    """(n, n_src) lengths of overlap of target intervals [edges[i], edges[i+1]) with source pixels."""
    c = np.arange(n_src)[None, :]
    hi = np.minimum(edges[1:, None], c + 0.5)
    lo = np.maximum(edges[:-1, None], c - 0.5)
    return np.clip(hi - lo, 0.0, None)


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
    if not (canonical_height >= 4 and math.isfinite(canonical_height)):
        raise PftrackError(f"canonical height must be at least 4 px, got {canonical_height}")
    if not (0 <= margin <= 2):
        raise PftrackError(f"margin must be a fraction of the height in [0, 2], got {margin}")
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

    # Only the frame pixels the region can touch take part in the products.
    fy0 = max(int(math.floor(top)), 0)
    fy1 = min(int(math.ceil(top + h / s)) + 1, m.shape[0])
    fx0 = max(int(math.floor(left)), 0)
    fx1 = min(int(math.ceil(left + w / s)) + 1, m.shape[1])
    crop = m[fy0:fy1, fx0:fx1].astype(np.float64)
    ey = (top - fy0) + np.arange(h + 1) / s
    ex = (left - fx0) + np.arange(w + 1) / s
    # Frame pixel c of the crop spans [c - 0.5, c + 0.5) in crop coordinates.
    cover = (_overlap(ey, crop.shape[0]) @ crop @ _overlap(ex, crop.shape[1]).T) * (s * s)
    return roi, (cover >= 0.5 - 1e-9).astype(np.uint8)
