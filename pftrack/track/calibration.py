"""Calibrating the particle search's posterior spread against training tracks.

The spread of the annealed cloud measures how sharply the objective pins a DOF in
this frame, not how far the estimate is from the truth: part of the error is a
bias the cloud cannot see (a limb hidden behind the trunk follows a prior learned
from other people). So the reported spread is

    sigma_cal = sqrt((a_j sigma)^2 + b_j^2)

per joint angle j: ``a_j`` tempers the cloud's own spread and ``b_j`` (degrees) adds
the error the cloud does not see. Both are chosen on training tracks only (the
tuning sequences, never validated) so that 68.3 % of true angles fall within
±1 sigma_cal and 95.4 % within ±2 sigma_cal (:func:`fit_spread_calibration`);
``python -m pftrack.evaluation.calibration`` makes those tracks and prints the
figures written into :data:`DEFAULT_SPREAD_CALIBRATION`.
"""

from __future__ import annotations

import numpy as np

from ..pose import N_JOINT_ANGLES

COVER_1 = 0.6827
COVER_2 = 0.9545

#: (a, b) per joint angle, in bone order (torso, head, l/r thigh and shin, l/r upper arm and forearm; a
#: bone's left and right share theirs). Chosen on the four tuning sequences, leave-subject-out, 60 frames:
#: ``python -m pftrack.evaluation.calibration --mocap ../shared/data/cmu ../shared/data/cmu-more
#: --db DB30.npz --frames 60`` (refitted 2026-12-25 for the 30-particle search with coarse compass sweeps:
#: there 40 % / 64 % within 1σ / 2σ before, 69 % / 94 % after; docs/tracking.md, "Posterior spread").
#: None reports the cloud's spread as it is.
DEFAULT_SPREAD_CALIBRATION: tuple[tuple[float, float], ...] | None = (
    (1.19, 0.75), (1.06, 0.75), (0.84, 2.25), (0.89, 1.50), (0.84, 2.25), (0.89, 1.50),
    (0.25, 7.50), (0.25, 7.00), (0.25, 7.50), (0.25, 7.00))


def coverage(err: np.ndarray, sigma: np.ndarray) -> tuple[float, float]:
    """Fractions of |err| within 1 and 2 sigma (finite, positive sigma only)."""
    err, sigma = np.abs(np.asarray(err, float)), np.asarray(sigma, float)
    ok = np.isfinite(err) & np.isfinite(sigma) & (sigma > 0)
    if not ok.any():
        return float("nan"), float("nan")
    z = err[ok] / sigma[ok]
    return float(np.mean(z <= 1.0)), float(np.mean(z <= 2.0))


def fit_spread_calibration(err: np.ndarray, sigma: np.ndarray,
                           a_grid=None, b_grid=None) -> tuple[float, float]:
    """(a, b) whose ``sqrt((a sigma)^2 + b^2)`` covers 68.3 % / 95.4 % of ``|err|`` at 1 / 2 sigma.

    A grid search over a (tempering, 0.25-16) and b (added degrees, 0-20) minimising the
    squared coverage misses; ties go to the smaller b (the least added).

    Parameters
    ----------
    err : (N,) errors of one DOF (degrees)
    sigma : (N,) the cloud's spread at the same frames

    Returns
    -------
    (a, b)
    """
    err, sigma = np.abs(np.asarray(err, float)).ravel(), np.asarray(sigma, float).ravel()
    ok = np.isfinite(err) & np.isfinite(sigma) & (sigma >= 0)
    err, sigma = err[ok], sigma[ok]
    if len(err) == 0:
        return 1.0, 0.0
    a_grid = np.geomspace(0.25, 16.0, 73) if a_grid is None else np.asarray(a_grid, float)
    b_grid = np.linspace(0.0, 20.0, 81) if b_grid is None else np.asarray(b_grid, float)
    best, best_cost = (1.0, 0.0), np.inf
    for b in b_grid:
        s = np.sqrt((a_grid[:, None] * sigma[None]) ** 2 + b * b)          # (A, N)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(s > 0, err[None] / s, np.where(err[None] > 0, np.inf, 0.0))
        c1, c2 = (z <= 1.0).mean(axis=1), (z <= 2.0).mean(axis=1)
        cost = (c1 - COVER_1) ** 2 + (c2 - COVER_2) ** 2
        i = int(np.argmin(cost))
        if cost[i] < best_cost - 1e-12:
            best, best_cost = (float(a_grid[i]), float(b)), float(cost[i])
    return best


def calibrate_spread(spread: np.ndarray, calibration) -> np.ndarray:
    """The calibrated spread of (F, 16) or (16,) cloud spreads; non-joint DOF unchanged."""
    out = np.array(spread, float, copy=True)
    if calibration is None:
        return out
    ab = np.asarray(calibration, float)
    if ab.shape != (N_JOINT_ANGLES, 2):
        raise ValueError(f"a spread calibration is 10 (a, b) pairs, got shape {ab.shape}")
    s = out[..., :N_JOINT_ANGLES]
    out[..., :N_JOINT_ANGLES] = np.sqrt((ab[:, 0] * s) ** 2 + ab[:, 1] ** 2)
    return out
