"""A finishing pass over a track's limbs from the silhouettes alone: each limb's bounded correction.

The local models are learnt from other people. Where a walker differs from them (subject 07 keeps the
trailing knee straight in late stance, other people bend it), the static prior and the AR(2) dynamics,
fed with the track's own estimates, hold the track to their bend although the silhouette shows the
straight leg: E_lik at the true pose is lower than at the track's in most of those frames
(docs/gait_analysis.md, "The knee's bias"). This pass lets the silhouettes have the last word on the
limbs without giving the other people's models a vote:

1. while tracking, at every frame whose silhouette is trusted (status ``ok``), each limb of a group
   (a leg's thigh and shin, an arm's upper arm and forearm) is turned by the pair of offsets that
   minimises E_lik plus a weak Gaussian cost on their size, by a compass search over the two bones
   (:func:`limb_offsets`) with the rest of the pose held; the track itself goes on from its own
   estimate, so nothing here feeds the next frame's prediction;
2. after the track (and its left/right decision), the offsets are applied (:func:`polish_track`),
   interpolated over the frames the tracker did not trust so that the limbs do not jump there.

The offsets are bounded (:data:`LIMB_RANGES`) and nothing moves a limb's labels: the track's left/right
decisions stand. ``TrackerSettings.polish`` names the groups.

A dynamic programme over a 1-degree grid of offsets with a smoothness cost between frames did about
as well on the tuning trials (2D knee flexion RMSE 3.35 against 3.43 degrees) for ten times the evaluations
(docs/gait_analysis.md, "The limbs' finishing pass").
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import PftrackError
from ..pose import BONE_INDEX

# Per group, the two limbs' (proximal, distal) bones, left first.
LIMBS: dict[str, tuple[tuple[str, str], tuple[str, str]]] = {
    "legs": (("l_thigh", "l_shin"), ("r_thigh", "r_shin")),
    "arms": (("l_upper_arm", "l_forearm"), ("r_upper_arm", "r_forearm")),
}
# Per group, the largest offset (degrees) of the proximal and of the distal bone.
LIMB_RANGES: dict[str, tuple[float, float]] = {"legs": (8.0, 15.0), "arms": (10.0, 15.0)}
FIRST_STEP = 4.0    # degrees: the compass's first step ...
LAST_STEP = 0.5     # ... halved after a step that improves nothing, until below this
# The eight compass directions in the plane of a limb's two bone angles.
_DIRECTIONS = np.array([(a, b) for a in (-1.0, 0.0, 1.0) for b in (-1.0, 0.0, 1.0) if (a, b) != (0.0, 0.0)])


def limb_bones(group: str) -> np.ndarray:
    """(2, 2) state columns of the group's limbs: row 0 the left's (proximal, distal), row 1 the right's."""
    if group not in LIMBS:
        raise PftrackError(f"unknown limb group {group!r} to polish (choose {', '.join(LIMBS)})")
    return np.array([[BONE_INDEX[b] for b in limb] for limb in LIMBS[group]], np.int64)


def limb_offsets(lik: Callable[[np.ndarray], np.ndarray], state: np.ndarray, bones: np.ndarray,
                 ranges: tuple[float, float], weight: float, shrink_sd: float,
                 first_step: float = FIRST_STEP, last_step: float = LAST_STEP) -> np.ndarray:
    """(2, 2) per limb, the offsets of its two bones that minimise ``weight * E_lik + |o|^2 / shrink_sd^2``.

    A compass search per limb from zero offsets: the eight neighbours at the current step, a move to
    the best if it improves, else the step halves; the two limbs are searched side by side, each with
    the other at the estimate, and every round's candidates of both are scored by one call of ``lik``.
    Offsets stay within ``[-ranges[0], ranges[0]] x [-ranges[1], ranges[1]]``.

    Parameters
    ----------
    lik : callable
        The frame's likelihood: (P, 16) states -> (P,) E_lik.
    state : (16,) array
        The frame's estimate.
    bones : (2, 2) int array
        :func:`limb_bones`: per limb, the columns the offsets turn.
    ranges : (float, float)
        Largest offsets of the proximal and of the distal bone, degrees.
    weight : float
        E_lik's weight (the objective's), against the size cost.
    shrink_sd : float
        Degrees: the offsets' size cost's standard deviation.
    """
    x0 = np.asarray(state, float)
    if not (weight > 0 and shrink_sd > 0 and first_step >= last_step > 0):
        raise PftrackError(f"the limb search needs weight > 0, shrink_sd > 0 and first_step >= last_step > 0, got "
                           f"{weight}, {shrink_sd}, {first_step} and {last_step}")
    bound = np.asarray(ranges, float)

    def energy(limbs: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        x = np.repeat(x0[None], len(offsets), axis=0)
        x[np.arange(len(offsets))[:, None], bones[limbs]] += offsets
        return weight * np.asarray(lik(x), float) + np.sum(offsets * offsets, axis=1) / shrink_sd ** 2

    best = np.zeros((2, 2))
    cur = np.repeat(energy(np.array([0]), best[:1]), 2)      # both limbs start at the estimate itself
    step = np.full(2, float(first_step))
    while np.any(step >= last_step):
        active = np.flatnonzero(step >= last_step)
        cand = np.concatenate([np.clip(best[k] + step[k] * _DIRECTIONS, -bound, bound) for k in active])
        limbs = np.repeat(active, len(_DIRECTIONS))
        e = energy(limbs, cand).reshape(len(active), len(_DIRECTIONS))
        for row, k in enumerate(active):
            j = int(np.argmin(e[row]))
            if e[row, j] < cur[k]:
                best[k], cur[k] = cand[row * len(_DIRECTIONS) + j], e[row, j]
            else:
                step[k] /= 2.0
    return best


def polish_track(states: np.ndarray, offsets: dict[int, np.ndarray], group: str, exchanged=()) -> np.ndarray:
    """The track (a copy) with each limb of ``group`` turned by its offsets.

    Parameters
    ----------
    states : (T, 16) array
        The track; rows that are not finite (no silhouette) stay as they are.
    offsets : dict
        Frame -> (2, 2) :func:`limb_offsets`, for the frames whose silhouette was trusted; the others
        take the offsets interpolated linearly in time between their neighbours (held at the ends).
    group : str
        ``"legs"`` or ``"arms"``.
    exchanged : iterable of int
        Frames whose left/right labels of ``group`` were exchanged after their offsets were found
        (the track-level decision): their two limbs' offsets change places.
    """
    s = np.array(states, float)
    bones = limb_bones(group)
    frames = np.array(sorted(t for t in offsets if 0 <= t < len(s)), np.int64)
    if len(frames) == 0:
        return s
    table = np.stack([np.asarray(offsets[t], float) for t in frames])          # (n, 2 limbs, 2 bones)
    swap = np.isin(frames, np.asarray(list(exchanged), np.int64))
    table[swap] = table[swap, ::-1]
    good = np.isfinite(s).all(axis=1)
    t = np.arange(len(s))
    for limb in range(2):
        for b in range(2):
            s[good, bones[limb, b]] += np.interp(t, frames, table[:, limb, b])[good]
    return s
