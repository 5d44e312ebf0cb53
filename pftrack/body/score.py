"""Scoring poses against an observed frame: the public entry point of the likelihood for trackers.

``PoseScorer(frame_mask, model).score(states)`` poses the body model (already
in the frame's pixel scale) at P states, maps its polygons into the
likelihood's region of interest and returns the P energies of Eq. (13);
``score(states, level=1)`` does the same on the region down-sampled by 2 (a
coarse, cheaper energy on the same scale, for early annealing layers).

``score`` poses on the numba kernels (:func:`pftrack.body.skinning.pose_roi`:
model pixels straight to region pixels, into a buffer the scorer keeps) and
hands that array to the energy kernel unchecked; :func:`polygons` (NumPy,
``model.pose``) stays the reference that ``polygons_roi`` and the tests use.
"""

from __future__ import annotations

import numpy as np

from ..likelihood import DEFAULT_HEIGHT, DEFAULT_MARGIN, SilhouetteLikelihood, cover_to_mask, roi_coverage
from .model import BodyModel, DeformableModel
from .skinning import as_states, pose_roi


def polygons(model: BodyModel, states) -> np.ndarray:
    """Posed polygons of a body model, (P, M, K, 2) in the model's pixels.

    Deformable: M = 5 part contours of K vertices; cardboard: M = 10 trapezoids of 4.
    Non-finite states give non-finite vertices (the likelihood scores them invalid).
    """
    with np.errstate(invalid="ignore", over="ignore"):
        return model.pose(states)


class PoseScorer:
    """Energies of poses of a body model against one observed frame silhouette.

    Parameters
    ----------
    frame_mask : (H, W) array_like
        Observed silhouette in frame pixels (nonzero = foreground).
    model : DeformableModel or CardboardModel
        Body model in the frame's pixel scale (``model.scaled(...)`` it first if needed).
    canonical_height, margin : float
        Region of interest parameters of :func:`pftrack.likelihood.make_roi`.

    Attributes
    ----------
    roi : pftrack.likelihood.Roi
    likelihood : pftrack.likelihood.SilhouetteLikelihood
    invalid_energy : float
        The energy of invalid poses (larger than every valid energy, finite).

    Raises
    ------
    pftrack.errors.PftrackError
        The observed silhouette is empty.
    """

    def __init__(self, frame_mask, model: BodyModel, canonical_height: float = DEFAULT_HEIGHT,
                 margin: float = DEFAULT_MARGIN):
        self.model = model
        self.roi, cover = roi_coverage(frame_mask, canonical_height, margin)
        # The coverage is kept for level 1: its block means down-sample the observation exactly.
        self.likelihood = SilhouetteLikelihood(cover_to_mask(cover), roi=self.roi, coverage=cover)
        self.invalid_energy = float(self.likelihood.invalid_energy)
        self._layout = ((len(model.weights), model.K) if isinstance(model, DeformableModel)
                        else (len(model.trapezoids), model.K))
        self._polys: np.ndarray | None = None

    def polygons_roi(self, states) -> np.ndarray:
        """(P, M, K, 2) posed polygons in region-of-interest pixels."""
        return self.roi.to_roi(polygons(self.model, states))

    def score(self, states, level: int = 0) -> np.ndarray:
        """Energies (P,) of (P, 16) states (a single (16,) state gives shape (1,)).

        Parameters
        ----------
        states : (P, 16) or (16,) array_like
        level : {0, 1}
            0: Eq. (13) on the region of interest. 1: Eq. (13) on the region
            down-sampled by 2 (observation down-sampled, polygons halved, exact
            DTs on the half grid; a quarter of the pixels), **multiplied by 4**
            so that it is on the same scale as level 0 (distances counted in
            level-0 pixels). The half-resolution observation and its DT are
            built on the first level-1 call and kept. See
            :meth:`pftrack.likelihood.SilhouetteLikelihood.score`.

        Returns
        -------
        numpy.ndarray
            (P,) energies. States with a non-finite value, or whose model lies
            wholly outside the region (or beyond the likelihood's coordinate
            limit), get ``invalid_energy`` (the same at both levels); nothing
            raises for a bad state.
        """
        s = as_states(states)
        polys, finite = pose_roi(self.model, s, self.roi.offset, self.roi.scale, out=self._buffer(len(s)))
        if not finite.any():
            # Nothing to score: no likelihood call, so level 1 never builds (or fails on) its grid.
            return np.full(len(s), self.invalid_energy)
        # A non-finite state's polygons are all NaN, which the kernel scores invalid_energy. Angles like
        # 1e300 make sin/cos lose all meaning but stay finite; the kernel's own checks (non-finite,
        # beyond COORD_LIMIT, nothing in the region) cover the rest.
        return self.likelihood._score_array(polys, level)

    def _buffer(self, n: int) -> np.ndarray:
        """(n, M, K, 2) view of a kept polygon buffer: posing writes into it, so no pages are touched anew per
        call. Like the likelihood's own scratch, it makes a scorer unsafe to share between threads."""
        if self._polys is None or len(self._polys) < n:
            m, k = self._layout
            self._polys = np.empty((max(n, 1), m, k, 2), np.float64)
        return self._polys[:n]

    def score_one(self, state, level: int = 0) -> float:
        """Energy of one (16,) state."""
        return float(self.score(np.asarray(state, float)[None], level)[0])
