"""Error metrics of a track against the truth (``DESIGN.md`` definitions)."""

from __future__ import annotations

from dataclasses import dataclass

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


# -- left/right labels (DESIGN.md "Left/right labels") -------------------------------------------

EXCHANGE_MARGIN_DEG = 2.0
"""A frame counts as exchanged when the exchanged truth is closer by more than this (DESIGN.md)."""
EXCHANGED_SEQUENCE_FRACTION = 0.10
"""A sequence counts as exchanged (``sequences_exchanged``) above this fraction of exchanged frames."""


@dataclass(frozen=True)
class LabelErrors:
    """The three left/right figures of one track, and the per-frame errors behind them.

    Attributes
    ----------
    jae_deg : float
        Joint angle error as labelled (mean over frames; NaN if no frame is known).
    jae_relabelled_deg : float
        The better of the two whole-track labellings: the smaller of ``jae_deg`` and the mean error
        against the truth with left and right exchanged in every frame.
    frames_exchanged : float
        Fraction of the frames (with both errors known) whose error against the exchanged truth is
        more than ``margin_deg`` below the error against the truth.
    per_frame : (F,) numpy.ndarray
        Per-frame joint angle error against the truth.
    per_frame_exchanged : (F,) numpy.ndarray
        Per-frame joint angle error against the exchanged truth.
    """

    jae_deg: float
    jae_relabelled_deg: float
    frames_exchanged: float
    per_frame: np.ndarray
    per_frame_exchanged: np.ndarray

    def figures(self) -> dict:
        """The three figures as a dict (``jae_deg``, ``jae_relabelled_deg``, ``frames_exchanged``)."""
        return {"jae_deg": self.jae_deg, "jae_relabelled_deg": self.jae_relabelled_deg,
                "frames_exchanged": self.frames_exchanged}


def label_errors(pred_states, true_states, margin_deg: float = EXCHANGE_MARGIN_DEG) -> LabelErrors:
    """Joint angle error as labelled, with the best whole-track labelling, and the frames exchanged.

    A side-view binary silhouette is unchanged when the subject's left and right limbs are
    exchanged, so a track can follow the motion with the wrong labels; these three figures tell
    a wrong labelling (of the whole track, or from some frame on) from a tracking error.

    Parameters
    ----------
    pred_states, true_states : (F, >=10) arrays
        Estimated and true states or angles; only the 10 joint angles are used (NaN: unknown).
    margin_deg : float
        How much closer the exchanged truth must be for a frame to count as exchanged.

    Returns
    -------
    LabelErrors
    """
    from ..track.initialise import swap_left_right

    p = np.asarray(pred_states, float)[:, :N_JOINT_ANGLES]
    t = np.asarray(true_states, float)[:, :N_JOINT_ANGLES]
    e = per_frame_joint_error(p, t)
    e_x = per_frame_joint_error(p, swap_left_right(t))
    both = np.isfinite(e) & np.isfinite(e_x)
    if not both.any():
        nan = float("nan")
        return LabelErrors(nan, nan, nan, e, e_x)
    jae, jae_x = float(e[both].mean()), float(e_x[both].mean())
    return LabelErrors(jae_deg=jae, jae_relabelled_deg=min(jae, jae_x),
                       frames_exchanged=float(np.mean(e_x[both] < e[both] - margin_deg)),
                       per_frame=e, per_frame_exchanged=e_x)
