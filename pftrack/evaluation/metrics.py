"""Error metrics of a track against the truth (``DESIGN.md`` definitions)."""

from __future__ import annotations

import numpy as np

from ..angles import wrap_deg
from ..pose import N_BONES, N_JOINT_ANGLES

FAILURE_DEG = 15.0
FAILURE_RUN = 5


def per_frame_joint_error(pred_states, true_states) -> np.ndarray:
    """(F,) mean over the 10 joint angles of |wrap(pred - true)| (NaN where unknown)."""
    p = np.asarray(pred_states, float)[:, :N_JOINT_ANGLES]
    t = np.asarray(true_states, float)[:, :N_JOINT_ANGLES]
    return np.abs(wrap_deg(p - t)).mean(axis=1)


def per_frame_virtual_error(pred_states, true_states) -> np.ndarray:
    """(F,) mean over the 4 virtual angles of |wrap(pred - true)|."""
    p = np.asarray(pred_states, float)[:, N_JOINT_ANGLES:N_BONES]
    t = np.asarray(true_states, float)[:, N_JOINT_ANGLES:N_BONES]
    return np.abs(wrap_deg(p - t)).mean(axis=1)


def frames_until_failure(per_frame: np.ndarray, threshold: float = FAILURE_DEG,
                         run: int = FAILURE_RUN) -> int:
    """The first frame after which the error stays above ``threshold`` for ``run`` frames,
    or the sequence length if that never happens."""
    e = np.asarray(per_frame, float)
    above = np.nan_to_num(e, nan=np.inf) > threshold
    for i in range(len(e) - run + 1):
        if above[i:i + run].all():
            return i
    return len(e)


def spread_calibration(pred_states, spread, true_states) -> dict:
    """Fraction of true joint angles inside the estimate's ±1σ and ±2σ bands."""
    p = np.asarray(pred_states, float)[:, :N_JOINT_ANGLES]
    s = np.asarray(spread, float)[:, :N_JOINT_ANGLES]
    t = np.asarray(true_states, float)[:, :N_JOINT_ANGLES]
    ok = np.isfinite(p).all(1) & np.isfinite(s).all(1) & (s > 0).all(1)
    if not ok.any():
        return {"within_1sigma": float("nan"), "within_2sigma": float("nan")}
    d = np.abs(wrap_deg(p[ok] - t[ok])) / s[ok]
    return {"within_1sigma": float((d <= 1).mean()), "within_2sigma": float((d <= 2).mean())}
