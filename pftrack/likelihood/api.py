"""Public entry points of the silhouette likelihood (thin wrappers over the kernels)."""

from __future__ import annotations

import numba
import numpy as np

from ..errors import PftrackError
from ._edt import BIG as _BIG
from ._edt import _edt_kernel
from ._energy import _score_kernel
from ._raster import _rasterize_union
from .roi import cover_to_mask

#: Vertices farther than this (pixels, per axis, from the ROI origin) make a
#: pose invalid; it keeps every float->int conversion of the rasteriser safe.
COORD_LIMIT = 1.0e6


def invalid_energy(shape) -> float:
    """The energy given to invalid poses on a region of ``shape`` (H, W).

    ``H**2 + W**2``: both DTs lie in ``[0, sqrt((H-1)**2 + (W-1)**2)]`` so every
    valid energy is at most ``(H-1)**2 + (W-1)**2``, strictly less. It is
    finite, so ``exp(-beta * E)`` weights just underflow to 0.
    """
    h, w = shape
    return float(h * h + w * w)


def _as_mask(mask, name="mask") -> np.ndarray:
    a = np.asarray(mask)
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"{name} must be a non-empty 2-D array (H, W), got shape {a.shape}")
    if a.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be boolean or numeric, got dtype {a.dtype}")
    return np.ascontiguousarray(a != 0, dtype=np.uint8)


def _as_shape(shape) -> tuple[int, int]:
    try:
        h, w = (int(s) for s in shape)
    except (TypeError, ValueError):
        raise ValueError(f"shape must be (H, W), got {shape!r}") from None
    if h < 1 or w < 1:
        raise ValueError(f"shape must be positive, got {(h, w)}")
    return h, w


def _as_polys(polys, ndim: int) -> np.ndarray:
    a = np.asarray(polys)
    if a.dtype.kind not in "biuf":
        raise TypeError(f"polygon vertices must be real numbers, got dtype {a.dtype}")
    layout = "(P, M, K, 2)" if ndim == 4 else "(M, K, 2)"
    if a.ndim != ndim or a.shape[-1] != 2:
        raise ValueError(f"polygons must be an array {layout} of (x, y) vertices, got shape {a.shape}")
    if a.shape[-2] < 3 or a.shape[-3] < 1:
        raise ValueError(f"polygons need M >= 1 polygons of K >= 3 vertices, got shape {a.shape}")
    return np.ascontiguousarray(a, dtype=np.float64)


_PAD = 64      # spare elements past each work array's end (cache-line apart between threads)


def _raster_work(n: int, h: int, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The raster kernel's work arrays (row counts, crossings, winding signs), ``n`` copies."""
    return (np.zeros((n, h + _PAD), np.int32), np.zeros((n, h, k + _PAD), np.float64),
            np.zeros((n, h, k + _PAD), np.int8))


class _Scratch:
    """Work arrays of the raster and DT kernels, ``n`` copies (one per thread).

    Copies are padded apart by at least a cache line so two threads never
    write to the same line (false sharing).
    """

    def __init__(self, n: int, shape, k: int):
        h, w = shape
        self.k = k
        wp = w + _PAD
        # Spare rows, not padded rows: the kernels slice ``[t, :h]``, which keeps
        # each thread's copy C-contiguous (so the sweeps vectorise).
        spare = -(-_PAD // w) + 1
        self.mask = np.zeros((n, h + spare, w), np.uint8)
        self.g = np.zeros((n, h + spare, w), np.int32)
        self.cnt, self.xs, self.ws = _raster_work(n, h, k)
        self.cols = np.zeros((n, wp), np.int32)
        self.v = np.zeros((n, wp), np.int32)
        self.zn = np.zeros((n, wp), np.int64)
        self.zd = np.ones((n, wp), np.int64)
        self.pr = np.zeros((n, wp), np.int32)
        self.d2 = np.zeros((n, wp), np.int64)
        self.mark = np.zeros((n, wp), np.int64)
        self.hk = np.zeros((n, wp), np.int64)
        self.pg = np.full((n, wp), _BIG, np.int64)  # kept all-BIG between rows by the kernels
        self.tp = np.zeros((n, 1, 1, 2), np.float64)  # mapped vertices (coarse level), sized by ``polys``
        # 16-bit row pass (_row_sq16): squared distances of a row, kept parabolas, pixel indices.
        self.d16 = np.zeros((n, wp), np.int16)
        self.kv = np.zeros((n, wp), np.int16)
        self.kh = np.zeros((n, wp), np.int16)
        self.keep = np.zeros((n, wp), np.uint8)
        self.px = np.arange(min(wp, 32767), dtype=np.int16)  # only read on grids narrower than 182 px

    def vertex_buffer(self, m: int, k: int) -> np.ndarray:
        """(n, m, k, 2) scratch for mapped vertices; reallocated only when the polygon layout changes."""
        if self.tp.shape[1:3] != (m, k):
            self.tp = np.zeros((self.tp.shape[0], m, k, 2), np.float64)
        return self.tp


def rasterize(polys, shape) -> np.ndarray:
    """Rasterise the union of closed polygons.

    Parameters
    ----------
    polys : (M, K, 2) or (K, 2) array_like
        M closed polygons of K vertices (x right, y down, pixel centres at
        integer coordinates); the last vertex joins the first.
    shape : (int, int)
        Output (H, W).

    Returns
    -------
    numpy.ndarray
        (H, W) uint8, 1 where a pixel centre is inside some polygon (nonzero
        winding, half-open ties: see ``docs/likelihood.md``).
    """
    a = np.asarray(polys)
    if a.ndim == 2:
        a = a[None]
    a = _as_polys(a, 3)
    h, w = _as_shape(shape)
    out = np.empty((h, w), np.uint8)
    if not np.isfinite(a).all():
        raise ValueError("polygon vertices must be finite")
    # Clipping to the limit only moves vertices that are far off the grid anyway.
    a = np.clip(a, -COORD_LIMIT, COORD_LIMIT)
    # Only the raster's work arrays: the whole _Scratch, sized for the distance transform
    # too, cost as much as the raster itself.
    cnt, xs, ws = _raster_work(1, h, a.shape[1])
    _rasterize_union(a, out, cnt[0], xs[0], ws[0])
    return out


def distance_transform(mask) -> np.ndarray:
    """Exact Euclidean distance of every pixel to the nearest nonzero pixel.

    Parameters
    ----------
    mask : (H, W) array_like
        Silhouette; nonzero is foreground.

    Returns
    -------
    numpy.ndarray
        (H, W) float64, 0 on the silhouette; all ``inf`` for an empty mask.
        Equals ``scipy.ndimage.distance_transform_edt(mask == 0)``.
    """
    m = _as_mask(mask)
    h, w = m.shape
    out = np.empty((h, w), np.float64)
    s = _Scratch(1, (h, w), 3)
    _edt_kernel(m, s.g[0, :h], s.cols[0], s.v[0], s.zn[0], s.zd[0], s.pr[0], s.d2[0, :w], s.mark[0, :w + 1], s.hk[0],
                s.pg[0], s.d16[0, :w], s.kv[0], s.kh[0], s.keep[0], s.px, out)
    return out


#: Levels of :meth:`SilhouetteLikelihood.score`: 0 the region itself, 1 the region down-sampled by 2.
LEVELS = (0, 1)


def coarse_mask(observed_mask, coverage=None) -> np.ndarray:
    """The observed region silhouette down-sampled by 2 (the grid of level 1).

    Parameters
    ----------
    observed_mask : (H, W) array_like
        Region silhouette (nonzero = foreground).
    coverage : (H, W) array_like, optional
        The fraction of each region pixel's footprint covered by the frame
        silhouette (what :func:`pftrack.likelihood.roi.roi_coverage` returns;
        ``observed_mask`` is its threshold at 1/2). Without it the mask's 0/1
        values stand in for it.

    Returns
    -------
    numpy.ndarray
        (ceil(H/2), ceil(W/2)) uint8. Coarse pixel (i, j) is the block of region
        pixels ``2i..2i+1`` x ``2j..2j+1`` (a row or column past an odd edge is
        empty) and is set when the block's mean coverage is >= 1/2. With the
        frame coverage this is exactly the rule of ``make_roi`` at half the scale:
        the four footprints tile the coarse pixel's footprint, so their mean is
        its covered fraction.
    """
    m = _as_mask(observed_mask, "observed_mask")
    c = m.astype(np.float64) if coverage is None else np.asarray(coverage, np.float64)
    if c.shape != m.shape:
        raise ValueError(f"coverage must have the mask's shape {m.shape}, got {c.shape}")
    h, w = m.shape
    pad = np.zeros((h + h % 2, w + w % 2))
    pad[:h, :w] = c
    block = pad[0::2, 0::2] + pad[1::2, 0::2] + pad[0::2, 1::2] + pad[1::2, 1::2]
    # Same slack as make_roi's threshold (an exact half must not fall below by rounding).
    return (block * 0.25 >= 0.5 - 1e-9).astype(np.uint8)


class SilhouetteLikelihood:
    """E_lik of the paper's Eq. (13) against one observed silhouette.

    ``E = mean over the region of (C_M - C_I)**2`` with ``C_I`` the distance
    transform of the observed mask and ``C_M`` that of the rasterised model.
    ``score(polys, level=1)`` gives the same on the region down-sampled by 2.

    Parameters
    ----------
    observed_mask : (H, W) array_like
        The observed silhouette in region-of-interest pixels (see
        :func:`pftrack.likelihood.roi.make_roi`). The region is the whole array.
    roi : pftrack.likelihood.roi.Roi, optional
        The frame-to-region map the mask came from, kept for callers that
        build polygons in frame coordinates (``roi.to_roi``).
    coverage : (H, W) array_like, optional
        Covered fraction of each region pixel (:func:`pftrack.likelihood.roi.roi_coverage`);
        used only to down-sample the observation for level 1 (:func:`coarse_mask`).

    Raises
    ------
    pftrack.errors.PftrackError
        The observed mask has no foreground pixel.
    """

    def __init__(self, observed_mask, roi=None, coverage=None):
        m = _as_mask(observed_mask, "observed_mask")
        if not m.any():
            raise PftrackError("the observed silhouette is empty: there is nothing to match a body model to "
                               "(check the segmentation of this frame)")
        self.observed = m
        self.shape = m.shape
        self.roi = roi
        self.observed_dt = distance_transform(m)
        self.invalid_energy = invalid_energy(self.shape)
        h, w = self.shape
        self._sqrt_tab = np.sqrt(np.arange((h - 1) ** 2 + (w - 1) ** 2 + 1, dtype=np.float64))
        self._scratch: _Scratch | None = None
        self._coverage = coverage
        self._coarse: SilhouetteLikelihood | None = None

    @classmethod
    def from_frame_mask(cls, mask, canonical_height=None, margin=None):
        """Build from a full-frame mask: crop and scale it with ``make_roi`` first."""
        from .roi import DEFAULT_HEIGHT, DEFAULT_MARGIN, roi_coverage

        roi, cover = roi_coverage(mask, DEFAULT_HEIGHT if canonical_height is None else canonical_height,
                                  DEFAULT_MARGIN if margin is None else margin)
        return cls(cover_to_mask(cover), roi=roi, coverage=cover)

    @property
    def coarse(self) -> "SilhouetteLikelihood":
        """The likelihood on the region down-sampled by 2 (level 1), built on first use.

        Its ``observed`` is :func:`coarse_mask` of this one's, its
        ``observed_dt`` the exact DT of that, on the half grid.

        Raises
        ------
        pftrack.errors.PftrackError
            The silhouette is too thin to leave any pixel at half resolution.
        """
        if self._coarse is None:
            cm = coarse_mask(self.observed, self._coverage)
            if not cm.any():
                raise PftrackError("the observed silhouette vanishes at half resolution (level 1): it is too "
                                   "small or thin; score it at level 0")
            self._coarse = SilhouetteLikelihood(cm)
        return self._coarse

    def _buffers(self, m: int, k: int) -> _Scratch:
        # Sized for the most threads numba may ever run, so set_num_threads
        # between calls never outgrows them; rebuilt only when K grows.
        n = numba.config.NUMBA_NUM_THREADS
        if self._scratch is None or self._scratch.k < k or self._scratch.mask.shape[0] < n:
            self._scratch = _Scratch(n, self.shape, k)
        self._scratch.vertex_buffer(m, k)
        return self._scratch

    def _run(self, a: np.ndarray, sc: float, off: float, escale: float, invalid: float) -> np.ndarray:
        out = np.empty(a.shape[0], np.float64)
        if a.shape[0] == 0:
            return out
        s = self._buffers(a.shape[1], a.shape[2])
        _score_kernel(a, sc, off, escale, self.observed_dt, self._sqrt_tab, COORD_LIMIT, invalid, s.mask, s.g,
                      s.cnt, s.xs, s.ws, s.cols, s.v, s.zn, s.zd, s.pr, s.mark, s.hk, s.pg, s.d16, s.kv, s.kh,
                      s.keep, s.px, s.tp, out)
        return out

    def score(self, polys, level: int = 0) -> np.ndarray:
        """Energies of P posed body models.

        Parameters
        ----------
        polys : (P, M, K, 2) array_like
            Per particle, M closed polygons of K vertices in region pixels
            (level-0 pixels at every level).
        level : {0, 1}
            0: Eq. (13) on the region. 1: Eq. (13) on the region down-sampled by
            2 (a quarter of the pixels, about a third of the time): the vertices
            are mapped to the half grid by ``u' = u / 2 - 1/4`` (pixel centres at
            integers on both grids), the observation is :func:`coarse_mask`, both
            DTs are exact on that grid, and the mean squared difference is
            **multiplied by 4**, i.e. distances are counted in region (level-0)
            pixels, so the energies of both levels are on the same scale
            (``E_1 ~ E_0``; a given ``beta`` means about the same at both).

        Returns
        -------
        numpy.ndarray
            (P,) float64 energies >= 0. Poses with a non-finite vertex, a
            vertex beyond ``COORD_LIMIT``, or no pixel inside the grid get
            ``self.invalid_energy`` (the same value at both levels), which
            exceeds every valid energy of either level. At level 1 a model
            smaller than about two pixels can set no half-grid pixel and so be
            invalid there while valid at level 0.
        """
        return self._score_array(_as_polys(polys, 4), level)

    def _score_array(self, a: np.ndarray, level: int = 0) -> np.ndarray:
        """:meth:`score` of polygons already in the kernel's layout, unchecked.

        For callers inside pftrack that build ``a`` themselves (``PoseScorer``):
        a C-contiguous float64 (P, M, K, 2) array with M >= 1 and K >= 3, as
        ``_as_polys`` returns; anything else is undefined behaviour in the kernel.
        """
        if level == 0:
            return self._run(a, 1.0, 0.0, 1.0, self.invalid_energy)
        if level == 1:
            # Valid coarse energies are <= 4 ((H'-1)^2 + (W'-1)^2) <= (H-1)^2 + (W-1)^2 with H' = ceil(H/2).
            return self.coarse._run(a, 0.5, -0.25, 4.0, self.invalid_energy)
        raise ValueError(f"level must be one of {LEVELS}, got {level!r}")

    def score_one(self, polys, level: int = 0) -> float:
        """Energy of one posed body model (M, K, 2)."""
        return float(self.score(np.asarray(polys)[None], level)[0])
