"""The image likelihood E_lik of the paper's Eq. (13) on numba kernels.

``SilhouetteLikelihood(observed_roi_mask).score(polys)`` gives the energies of
P posed body models (P, M, K, 2 polygons in region pixels); ``make_roi`` crops
and scales an observed frame silhouette to the region; ``rasterize`` and
``distance_transform`` are the project's one rasteriser and one distance
transform. See ``docs/likelihood.md``.
"""

from pathlib import Path as _Path

from .._numba_cache import invalidate_if_changed as _invalidate

# _energy's kernel calls _raster's and _edt's: a change in either must drop the cache.
_invalidate(_Path(__file__).parent, ["_raster.py", "_edt.py", "_energy.py", "_resample.py"])

from .api import (COORD_LIMIT, LEVELS, SilhouetteLikelihood, coarse_mask,  # noqa: E402
                  distance_transform, invalid_energy, rasterize)
from .roi import (DEFAULT_HEIGHT, DEFAULT_MARGIN, Roi, canonical_scale, cover_to_mask,  # noqa: E402
                  make_roi, roi_coverage)

__all__ = [
    "COORD_LIMIT", "DEFAULT_HEIGHT", "DEFAULT_MARGIN", "LEVELS", "Roi", "SilhouetteLikelihood",
    "canonical_scale", "coarse_mask", "cover_to_mask", "distance_transform", "invalid_energy", "make_roi",
    "rasterize", "roi_coverage",
]
