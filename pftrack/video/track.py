"""The tracking stage: the tracker over the masks as tracked, and its poses back in input pixels."""

from __future__ import annotations

from typing import Callable, Iterable

import numpy as np

from ..pose import N_BONES
from ..posesio import PoseTable
from .normalise import Orientation


def stage_settings(settings, silhouettes: str):
    """The tracker's settings for masks made as ``silhouettes`` says (run.json ``silhouettes``): ``binary``,
    ``masks`` or ``background``.

    The limbs' polish left to its default (``polish`` None) is turned off for masks segmented here against
    a background: it trusts the silhouettes, and on the cluttered scenes it made the tracks worse
    (docs/gait_analysis.md, "The limbs' finishing pass"). Asked for by name, it stays.
    """
    from dataclasses import replace

    return replace(settings, polish=()) if settings.polish is None and silhouettes == "background" else settings


def run_tracker(masks: Iterable[np.ndarray], states0: np.ndarray, db, body, settings, seed: int,
                bar: Callable[[int], None] | None = None, unobservable: Iterable[np.ndarray] | None = None):
    """Track ``masks`` (as tracked) from ``states0``; returns the tracker's ``TrackResult``.

    ``bar(done)`` is called after each frame; ``unobservable``: each mask's unobservable pixels, as
    tracked (``Tracker.track``).
    """
    from ..track.tracker import Tracker

    tracker = Tracker(db, body, settings, seed=seed)
    return tracker.track(masks, states0, progress=(lambda t: bar(t + 1)) if bar is not None else None,
                         unobservable=unobservable)


def poses_table(result, frame: Orientation, fps: float) -> PoseTable:
    """The track as a ``poses.csv`` table in the input's pixels and angle convention."""
    states, joints = frame.states(result.states), frame.joints(result.joints)
    n = len(states)
    return PoseTable(frame=np.arange(n), time_s=np.arange(n) / fps, angles=states[:, :N_BONES],
                     joints=joints, spread=result.spread, energy=result.energy, status=list(result.status))
