"""Rewinding an incomplete start: the first frames tracked again, backward, from the settled track.

An automatic start on fragments of the person (clutter, a person walking into the frame) begins
the track from a poor pose, and the first frames stay off until the track settles on whole
silhouettes (cluttered seed 14: 7-23 deg until frame 13, then about 3). So the frames before the
first whole silhouettes are tracked again in reverse order, from the track's own poses a few
frames past them, coasting through the incomplete silhouettes as the forward track does. The
database is played backward for that pass (:meth:`pftrack.database.MotionDatabase.time_reversed`):
the retrieval matches chunks of frames in time order and the AR(2) models predict the next frame
from the two before, and a walk played backward matches no walk played forward.
"""

from __future__ import annotations

import numpy as np

#: Consecutive whole silhouettes that end an incomplete start.
WHOLE_RUN = 3
#: The percentile of the held frames' sizes that stands for a whole silhouette: above the median,
#: so that a start with more fragments than whole frames among those held is still seen as one.
REFERENCE_PERCENTILE = 75.0


def incomplete_start(sizes, area_frac: float, height_frac: float, run: int = WHOLE_RUN) -> int:
    """Where an incomplete start ends: the first frame of the first ``run`` whole silhouettes.

    Parameters
    ----------
    sizes : (F, 2) array_like
        Each start frame's silhouette area and height over those of the body model posed
        there (``pftrack.track.tracker.mask_size``); NaN where unknown.
    area_frac, height_frac : float
        A silhouette is whole when its area and height are at least these fractions of the
        frames' :data:`REFERENCE_PERCENTILE` th percentiles.
    run : int

    Returns
    -------
    int
        0 when frame 0 is whole (or nothing can be said), else the first frame of the first
        run of ``run`` whole frames; ``len(sizes)`` when there is none.
    """
    z = np.asarray(sizes, float).reshape(-1, 2)
    known = np.isfinite(z).all(axis=1)
    if len(z) == 0 or known.sum() < 2 * run or not known[0]:
        return 0
    ref = np.percentile(z[known], REFERENCE_PERCENTILE, axis=0)
    whole = known & (z[:, 0] >= area_frac * ref[0]) & (z[:, 1] >= height_frac * ref[1])
    if whole[0]:
        return 0
    for t in range(len(z) - run + 1):
        if whole[t:t + run].all():
            return t
    return len(z)


def splice_backward(forward: dict, backward: dict, end: int) -> list[int]:
    """Put the backward pass's frames ``0 .. end - 2`` into the forward track's lists, in place.

    ``backward``'s entry ``i`` is frame ``end - i`` (its entries 0 and 1, frames ``end`` and
    ``end - 1``, are the forward poses it started from, kept as they are). Both are dicts of
    equal keys whose values are per-frame sequences (arrays or lists). Returns the frames replaced.
    """
    frames = list(range(end - 1))
    for key, values in forward.items():
        back = backward[key]
        for t in frames:
            values[t] = back[end - t]
    return frames
