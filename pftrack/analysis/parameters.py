"""Gait cycles and spatiotemporal parameters from events, and per-cycle angle curves.

A cycle of a leg runs from one of its heel strikes to the next inside one run of usable frames,
with exactly one toe off of that leg and at most one heel strike of the other between them (else
an event was missed or spurious and the stretch is no cycle).
Its stance is the part before the same leg's toe off; double support is the sum of the initial
(heel strike to the other leg's toe off) and terminal (the other leg's heel strike to this leg's
toe off) parts. The step time of a leg is the time from the other leg's heel strike to its own.
The symmetry index of a parameter is ``200 |L - R| / (L + R)`` % (Robinson et al. 1987).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .events import SIDES, GaitEvent

N_POINTS = 101  # a normalised cycle: 0, 1, ..., 100 % of the stride
MAX_STRIDE_S = 3.0  # a longer "stride" is a missed step, not a cycle


@dataclass
class Cycle:
    """One gait cycle of one leg (positions in frames of the sequence, sub-frame)."""

    side: str
    start: float
    end: float
    fps: float
    toe_off: float | None = None
    double_support_pct: float = float("nan")
    step_time_s: float = float("nan")
    step_length_leg: float = float("nan")
    curves: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def stride_time_s(self) -> float:
        return (self.end - self.start) / self.fps

    @property
    def stance_pct(self) -> float:
        return float("nan") if self.toe_off is None else 100.0 * (self.toe_off - self.start) / (self.end - self.start)

    def range_deg(self, name: str) -> float:
        c = self.curves.get(name)
        return float(np.nanmax(c) - np.nanmin(c)) if c is not None and np.isfinite(c).any() else float("nan")


def _first(events: list[GaitEvent], side: str, kind: str, after: float, before: float) -> GaitEvent | None:
    for e in events:
        if e.side == side and e.kind == kind and after < e.position < before:
            return e
    return None


def _last(events: list[GaitEvent], side: str, kind: str, before: float, after: float) -> GaitEvent | None:
    found = None
    for e in events:
        if e.side == side and e.kind == kind and after < e.position < before:
            found = e
    return found


def normalise_cycle(values: np.ndarray, start: float, end: float, n: int = N_POINTS) -> np.ndarray:
    """Resample ``values`` (per frame) between sub-frame positions ``start`` and ``end`` to ``n`` points."""
    rows = np.arange(len(values), dtype=float)
    return np.interp(np.linspace(start, end, n), rows, np.asarray(values, float))


def build_cycles(events: list[GaitEvent], fps: float, offsets: dict[str, np.ndarray],
                 angle_series: dict[str, dict[str, np.ndarray]]) -> list[Cycle]:
    """The cycles of both legs, with their stance, double support, step and normalised curves.

    Parameters
    ----------
    events : list of GaitEvent
        Sorted by time.
    fps : float
    offsets : {"left": (F,), "right": (F,)}
        Smoothed forward ankle offsets in leg lengths (step length at heel strike).
    angle_series : {side: {curve name: (F,) degrees}}

    Returns
    -------
    list of Cycle, sorted by start.
    """
    cycles = []
    for side in SIDES:
        other = SIDES[1 - SIDES.index(side)]
        hs = [e for e in events if e.side == side and e.kind == "heel_strike"]
        for a, b in zip(hs, hs[1:]):
            if a.segment != b.segment or (b.position - a.position) / fps > MAX_STRIDE_S:
                continue
            seg = [e for e in events if e.segment == a.segment]
            inside = [(e.side, e.kind) for e in seg if a.position < e.position < b.position]
            if inside.count((side, "toe_off")) != 1 or inside.count((other, "heel_strike")) > 1:
                continue  # not one complete cycle: a missed or a spurious event
            c = Cycle(side=side, start=a.position, end=b.position, fps=fps)
            to = _first(seg, side, "toe_off", a.position, b.position)
            c.toe_off = None if to is None else to.position
            hs_other = _first(seg, other, "heel_strike", a.position, b.position)
            to_other = _first(seg, other, "toe_off", a.position, b.position)
            if to is not None and hs_other is not None and to_other is not None \
                    and to_other.position < hs_other.position < to.position:
                ds = (to_other.position - a.position) + (to.position - hs_other.position)
                c.double_support_pct = 100.0 * ds / (b.position - a.position)
            prev_other = _last(seg, other, "heel_strike", b.position, a.position)
            if prev_other is not None:
                c.step_time_s = (b.position - prev_other.position) / fps
            i = int(round(b.position))
            c.step_length_leg = float(offsets[side][i] - offsets[other][i])
            c.curves = {name: normalise_cycle(v, a.position, b.position)
                        for name, v in angle_series[side].items()}
            cycles.append(c)
    cycles.sort(key=lambda c: c.start)
    return cycles


def _mean(values) -> float:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    return float(v.mean()) if len(v) else float("nan")


def side_summary(cycles: list[Cycle], side: str, curve_names=("knee_flexion_deg", "hip_flexion_deg")) -> dict:
    """Means over one leg's cycles: the ``summary`` entry of ``gait.json`` for that side."""
    cs = [c for c in cycles if c.side == side]
    stance = _mean(c.stance_pct for c in cs)
    out = {"cycles": len(cs),
           "stride_time_s": _mean(c.stride_time_s for c in cs),
           "step_time_s": _mean(c.step_time_s for c in cs),
           "stance_pct": stance,
           "swing_pct": 100.0 - stance if math.isfinite(stance) else float("nan"),
           "double_support_pct": _mean(c.double_support_pct for c in cs),
           "step_length_leg": _mean(c.step_length_leg for c in cs)}
    for name in curve_names:
        out[name.replace("_deg", "_range_deg")] = _mean(c.range_deg(name) for c in cs)
    return out


def mean_curves(cycles: list[Cycle], side: str, names=("knee_flexion_deg", "hip_flexion_deg")) -> dict:
    """``{name: {"mean": [101], "sd": [101]}}`` over one leg's cycles (empty lists without a cycle)."""
    out = {}
    for name in names:
        stack = np.array([c.curves[name] for c in cycles if c.side == side and name in c.curves])
        if len(stack) == 0:
            out[name] = {"mean": [], "sd": []}
            continue
        out[name] = {"mean": np.nanmean(stack, axis=0),
                     "sd": np.nanstd(stack, axis=0, ddof=1) if len(stack) > 1 else np.zeros(N_POINTS)}
    return out


def symmetry_index_pct(left: float, right: float) -> float:
    """``200 |L - R| / (L + R)``, NaN if either is unknown or their sum is zero."""
    if not (math.isfinite(left) and math.isfinite(right)) or left + right == 0:
        return float("nan")
    return 200.0 * abs(left - right) / abs(left + right)


def cadence_steps_per_min(cycles: list[Cycle]) -> float:
    """Steps per minute: 60 over the mean step time, else 120 over the mean stride time."""
    step = _mean(c.step_time_s for c in cycles)
    if math.isfinite(step) and step > 0:
        return 60.0 / step
    stride = _mean(c.stride_time_s for c in cycles)
    return 120.0 / stride if math.isfinite(stride) and stride > 0 else float("nan")
