"""Resampling schemes as small functions over normalised weights and a passed Generator.

filterpy's ``systematic_resample`` and ``stratified_resample`` compute the
same indices but draw their offsets from the global NumPy RNG, which the
project never reads; these take a ``numpy.random.Generator`` and are tested
against filterpy's with the same offsets.
"""

from __future__ import annotations

import numpy as np

from ..errors import PftrackError


def normalise_log_weights(log_w: np.ndarray) -> np.ndarray:
    """Weights proportional to exp(log_w), summing to 1, computed without overflow.

    Non-finite log weights get weight 0; if none is finite the weights are uniform.
    """
    lw = np.asarray(log_w, dtype=float)
    finite = np.isfinite(lw)
    if not finite.any():
        return np.full(len(lw), 1.0 / len(lw))
    w = np.zeros(len(lw))
    f = lw[finite]
    with np.errstate(over="ignore"):
        # Log weights spanning more than the float range: the far ones are 0 anyway. A finite
        # value minus the largest is never NaN nor +inf (at worst -inf), so exp takes it as it is.
        d = f - f.max()
    w[finite] = np.exp(d)
    return w / w.sum()


def effective_sample_size(weights: np.ndarray) -> float:
    """Kish's effective sample size 1 / sum(w^2) of normalised weights."""
    w = np.asarray(weights, float)
    return float(1.0 / np.sum(w * w))


def _check(weights):
    w = np.asarray(weights, dtype=float)
    if w.ndim != 1 or len(w) == 0 or not np.isfinite(w).all() or (w < 0).any():
        raise PftrackError("resampling needs a non-empty vector of finite, non-negative weights")
    s = w.sum()
    if not s > 0:
        raise PftrackError("resampling weights sum to zero")
    return w / s


def _search(cumsum: np.ndarray, positions: np.ndarray) -> np.ndarray:
    cumsum = cumsum.copy()
    cumsum[-1] = 1.0  # rounding must not leave the last position past the end
    return np.searchsorted(cumsum, positions, side="right")


def systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices by systematic resampling: one uniform offset, N evenly spaced positions."""
    w = _check(weights)
    n = len(w)
    return _search(np.cumsum(w), (rng.random() + np.arange(n)) / n)


def stratified_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices by stratified resampling: one uniform position in each of N strata."""
    w = _check(weights)
    n = len(w)
    return _search(np.cumsum(w), (rng.random(n) + np.arange(n)) / n)
