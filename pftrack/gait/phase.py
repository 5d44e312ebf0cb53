"""Gait cycle detection and a phase that runs linearly through each cycle.

A cycle starts where ``l_thigh - r_thigh`` crosses zero upwards: the two
thighs pass each other with the left one swinging forward (left mid-swing).
Zero crossings are used rather than peaks because the signal is steepest
there, so the crossing time is the best-determined instant of the cycle, and
linear interpolation between frames locates it to a small fraction of a frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import PftrackError

# Hysteresis as a fraction of the signal's standard deviation: a crossing only
# counts after the signal has been clearly negative and becomes clearly
# positive, so mocap jitter around zero cannot split a cycle in two.
_HYSTERESIS = 0.3


def upward_crossings(signal, fps: float, hysteresis: float = _HYSTERESIS) -> np.ndarray:
    """Times of the upward zero crossings of a roughly periodic signal.

    Parameters
    ----------
    signal : (F,) array_like
        Samples at ``fps``; its mean over the complete cycles is removed first.
    fps : float
        Sample rate; the first sample is at time 0.
    hysteresis : float
        Band, in standard deviations of the signal, that the signal must leave
        below and then above zero for a crossing to count.

    Returns
    -------
    numpy.ndarray
        Crossing times in seconds, increasing, located by linear interpolation
        between the two samples that straddle zero.
    """
    raw = np.asarray(signal, dtype=float)
    times = _crossings(raw - raw.mean(), fps, hysteresis)
    if len(times) >= 2:
        # The mean over a partial cycle is biased by the unfinished part;
        # re-centre on the mean over the complete cycles and detect again.
        i0, i1 = int(np.ceil(times[0] * fps)), int(np.floor(times[-1] * fps))
        times = _crossings(raw - raw[i0:i1 + 1].mean(), fps, hysteresis)
    return times


def _crossings(s: np.ndarray, fps: float, hysteresis: float) -> np.ndarray:
    band = hysteresis * s.std()
    times: list[float] = []
    armed = False  # the signal has been below -band since the last crossing
    candidate: float | None = None
    for i in range(len(s) - 1):
        if s[i] < -band:
            armed = True
            candidate = None
        if armed and s[i] < 0.0 <= s[i + 1]:
            candidate = (i + (0.0 - s[i]) / (s[i + 1] - s[i])) / fps
        if armed and candidate is not None and s[i + 1] > band:
            times.append(candidate)
            armed = False
            candidate = None
    return np.asarray(times)


@dataclass
class GaitCycles:
    """Cycles of one trial.

    Attributes
    ----------
    starts : (M,) float array
        Cycle start times in seconds (M >= 2).
    cycles : (F,) float array
        Unwrapped phase in cycles per frame: 0 at ``starts[0]``, k at
        ``starts[k]``, linear in between, extrapolated with the nearest cycle's
        period before the first and after the last start. The phase in [0, 1)
        is ``cycles % 1``.
    """

    starts: np.ndarray
    cycles: np.ndarray

    @property
    def phase(self) -> np.ndarray:
        """(F,) phase in [0, 1)."""
        return np.mod(self.cycles, 1.0)

    @property
    def cadence(self) -> float:
        """Mean cycles per second over the complete cycles."""
        return float((len(self.starts) - 1) / (self.starts[-1] - self.starts[0]))

    @property
    def n_complete(self) -> int:
        return len(self.starts) - 1


def phase_from_starts(times, starts) -> np.ndarray:
    """Unwrapped phase (in cycles) at ``times`` given cycle start times.

    Linear within each cycle; outside ``[starts[0], starts[-1]]`` it is
    extrapolated with the period of the first or last cycle.
    """
    starts = np.asarray(starts, dtype=float)
    if len(starts) < 2:
        raise PftrackError("need at least two cycle starts to define a phase")
    k = np.arange(len(starts), dtype=float)
    t = np.asarray(times, dtype=float)
    out = np.interp(t, starts, k)
    lo, hi = t < starts[0], t > starts[-1]
    out[lo] = (t[lo] - starts[0]) / (starts[1] - starts[0])
    out[hi] = k[-1] + (t[hi] - starts[-1]) / (starts[-1] - starts[-2])
    return out


def detect_cycles(l_thigh_deg, r_thigh_deg, fps: float, name: str = "") -> GaitCycles:
    """Gait cycles from the two thigh angles of a side-view walk.

    Parameters
    ----------
    l_thigh_deg, r_thigh_deg : (F,) array_like
        Thigh angles in degrees (``pftrack.pose`` convention).
    fps : float
        Frame rate.
    name : str
        Trial name for error messages.

    Returns
    -------
    GaitCycles

    Raises
    ------
    PftrackError
        If fewer than two cycle starts are found (the trial holds less than
        one complete gait cycle, or the legs do not alternate).
    """
    diff = np.asarray(l_thigh_deg, float) - np.asarray(r_thigh_deg, float)
    starts = upward_crossings(diff, fps)
    if len(starts) < 2:
        raise PftrackError(f"{name or 'motion'}: found {len(starts)} gait cycle start(s) in "
                           f"{len(diff)} frames; a walk of at least one full cycle is needed")
    cycles = phase_from_starts(np.arange(len(diff)) / fps, starts)
    return GaitCycles(starts=starts, cycles=cycles)
