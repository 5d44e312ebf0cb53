"""Heel strike and toe off per leg by the coordinate method of Zeni et al. (2008), on smoothed signals.

Zeni, Richards and Higginson (2008, Gait & Posture 27:710) time heel strike at the frame where the
heel is most ahead of the pelvis along the walking direction and toe off where the toe is most
behind it. The 2D pose has an ankle but no heel or toe, so the signal here is the ankle's forward
offset from the root, in leg lengths; it is smoothed by a constant-acceleration Kalman filter with
an RTS smoother (:mod:`pftrack.analysis.smoothing`), weighted by the track's posterior spread. The
extremum is located to a fraction of a frame where the smoothed velocity crosses zero; its timing
standard deviation is ``sd(velocity) / |acceleration|`` there, and the event's confidence is the
probability, under that Gaussian, that the event lies within one frame of the estimate.

The ankle leaves its most posterior place before the toe leaves the floor, so the toe-off
estimate is moved later by a fixed fraction of the stride (:data:`TOE_OFF_LAG_PCT`), and heel
strike likewise by :data:`HEEL_STRIKE_LAG_PCT`; both were measured against mocap foot contacts
(``docs/gait_analysis.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .smoothing import Smoothed, smooth_trajectory

SIDES = ("left", "right")
KINDS = ("heel_strike", "toe_off")
# Timing corrections, % of the median stride of the segment: measured on subjects 07 and 35 (docs/gait_analysis.md).
HEEL_STRIKE_LAG_PCT = 2.4
TOE_OFF_LAG_PCT = 5.3
JERK_STD_LEG_PER_S3 = 60.0  # white jerk of the ankle-offset model, leg lengths / s^3
DEFAULT_MEASUREMENT_STD_LEG = 0.005  # when the track gives no spread (e.g. true poses)
MIN_PROMINENCE_FRACTION = 0.3  # of the signal's 5-95 % range
MIN_EVENT_GAP_S = 0.35  # two events of one kind on one leg are at least this far apart


@dataclass
class GaitEvent:
    """One gait event.

    Attributes
    ----------
    side : "left" or "right"
    kind : "heel_strike" or "toe_off"
    position : float
        Sub-frame position, in frames of the sequence (row index of the table).
    time_s : float
    confidence : float
        Probability that the event lies within one frame of ``position``.
    segment : int
        Index of the run of usable frames it was found in.
    """

    side: str
    kind: str
    position: float
    time_s: float
    confidence: float
    segment: int

    @property
    def frame(self) -> int:
        """The nearest frame."""
        return int(math.floor(self.position + 0.5))


def _zero_crossing(v: np.ndarray, i: int) -> float:
    """Sub-frame place near sample ``i`` where ``v`` crosses zero (``i`` itself if it does not)."""
    for a in (i - 1, i):
        if 0 <= a < len(v) - 1 and v[a] != v[a + 1] and v[a] * v[a + 1] <= 0:
            return a + v[a] / (v[a] - v[a + 1])
    return float(i)


def _confidence(sm: Smoothed, pos: float, fps: float) -> float:
    i = int(round(min(max(pos, 0), len(sm.position) - 1)))
    acc = abs(sm.acceleration[i])
    if not acc > 0:
        return 0.0
    sigma_frames = sm.velocity_std[i] / acc * fps
    if not sigma_frames > 0:
        return 1.0
    return float(math.erf(1.0 / (math.sqrt(2.0) * sigma_frames)))


def extrema_events(signal: np.ndarray, fps: float, measurement_std: np.ndarray | float, side: str,
                   segment: int = 0, offset: int = 0, jerk_std: float = JERK_STD_LEG_PER_S3,
                   lags_pct: tuple[float, float] | None = None) -> tuple[list[GaitEvent], Smoothed]:
    """Heel strikes (maxima) and toe offs (minima) of one leg's forward ankle offset.

    Parameters
    ----------
    signal : (F,) array_like
        Forward offset of the ankle from the root, along the walking direction, in leg lengths;
        one run of usable frames (NaN allowed inside, it is bridged by the smoother).
    fps : float
    measurement_std : float or (F,) array_like
        Standard deviation of each sample of ``signal``.
    side : "left" or "right"
    segment : int
        Index recorded in the events.
    offset : int
        Row index of the run's first frame in the whole sequence.
    jerk_std : float
        Process noise of the smoother.
    lags_pct : (float, float), optional
        Heel-strike and toe-off corrections, % of the run's median stride; default the module's.

    Returns
    -------
    events : list of GaitEvent
        Sorted by time.
    smoothed : Smoothed
    """
    from scipy.signal import find_peaks

    lags = (HEEL_STRIKE_LAG_PCT, TOE_OFF_LAG_PCT) if lags_pct is None else lags_pct
    sm = smooth_trajectory(signal, 1.0 / fps, measurement_std, jerk_std)
    x = sm.position
    lo, hi = np.percentile(x, [5, 95])
    prom = max(MIN_PROMINENCE_FRACTION * (hi - lo), 1e-9)
    gap = max(1, int(round(MIN_EVENT_GAP_S * fps)))
    found: dict[str, list[float]] = {}
    for kind, sign in zip(KINDS, (1.0, -1.0)):
        peaks, _ = find_peaks(sign * x, prominence=prom, distance=gap)
        found[kind] = [_zero_crossing(sm.velocity, int(p)) for p in peaks]
    hs = found["heel_strike"]
    stride = float(np.median(np.diff(hs))) if len(hs) >= 2 else float("nan")
    events = []
    for kind, lag in zip(KINDS, lags):
        shift = lag / 100.0 * stride if math.isfinite(stride) else 0.0
        for p in found[kind]:
            q = min(max(p + shift, 0.0), len(x) - 1.0)
            events.append(GaitEvent(side=side, kind=kind, position=offset + q, time_s=(offset + q) / fps,
                                    confidence=_confidence(sm, p, fps), segment=segment))
    events.sort(key=lambda e: e.position)
    return events, sm
