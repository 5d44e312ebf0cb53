"""A finishing pass over a track's limbs from the silhouettes alone: each limb's smooth correction.

The local models are learnt from other people. Where a walker differs from them (subject 07 keeps the
trailing knee straight in late stance, other people bend it), the static prior and the AR(2) dynamics,
fed with the track's own estimates, hold the track to their bend although the silhouette shows the
straight leg: E_lik at the true pose is lower than at the track's in most of those frames
(docs/gait_analysis.md, "The knee's bias"). This pass lets the silhouettes have the last word on the
limbs without giving the other people's models a vote:

1. while tracking, at every frame whose silhouette is trusted (status ``ok``), each limb of a group
   (a leg's thigh and shin, an arm's upper arm and forearm) is turned by every pair of offsets on a
   grid around the estimate, and E_lik of each is kept (:func:`limb_costs`), the rest of the pose held;
2. after the track (and its left/right decision), each limb's offsets over time are chosen by dynamic
   programming (:func:`smooth_offsets`): E_lik, plus a Gaussian cost on the offsets' change from frame to
   frame (the correction is a slowly varying field, not a new motion) and a weak one on their size.

The offsets are bounded (:data:`LIMB_RANGES`), the frames the tracker did not trust carry no evidence
(the smoothness bridges them), and nothing moves a limb's labels: the track's left/right decisions
stand. ``TrackerSettings.polish`` names the groups.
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
GRID_STEP = 1.0   # degrees between the grid's offsets


def offset_grid(proximal: float, distal: float, step: float = GRID_STEP) -> np.ndarray:
    """(K, 2) every pair of offsets (degrees) in [-proximal, proximal] x [-distal, distal] on a ``step`` grid.

    Zero is always on the grid (the estimate itself).
    """
    if not (step > 0 and proximal >= 0 and distal >= 0):
        raise PftrackError(f"an offset grid needs step > 0 and ranges >= 0, got {step}, {proximal}, {distal}")
    a = step * np.arange(-np.floor(proximal / step), np.floor(proximal / step) + 1)
    b = step * np.arange(-np.floor(distal / step), np.floor(distal / step) + 1)
    return np.stack(np.meshgrid(a, b, indexing="ij"), axis=-1).reshape(-1, 2)


def limb_bones(group: str) -> np.ndarray:
    """(2, 2) state columns of the group's limbs: row 0 the left's (proximal, distal), row 1 the right's."""
    if group not in LIMBS:
        raise PftrackError(f"unknown limb group {group!r} to polish (choose {', '.join(LIMBS)})")
    return np.array([[BONE_INDEX[b] for b in limb] for limb in LIMBS[group]], np.int64)


def limb_costs(lik: Callable[[np.ndarray], np.ndarray], state: np.ndarray, bones: np.ndarray,
               offsets: np.ndarray) -> np.ndarray:
    """(2, K) E_lik of ``state`` with each limb's two bones turned by each of the (K, 2) ``offsets``.

    Parameters
    ----------
    lik : callable
        The frame's likelihood: (P, 16) states -> (P,) E_lik.
    state : (16,) array
        The frame's estimate.
    bones : (2, 2) int array
        :func:`limb_bones`: per limb, the columns the offsets turn.
    offsets : (K, 2) array
        :func:`offset_grid`.

    Returns
    -------
    (2, K) ndarray, one limb turned at a time (the other at the estimate); one call of ``lik`` scores both.
    """
    k = len(offsets)
    x = np.repeat(np.asarray(state, float)[None], 2 * k, axis=0)
    for limb in range(2):
        x[limb * k:(limb + 1) * k, bones[limb]] += offsets
    return np.asarray(lik(x), float).reshape(2, k)


def smooth_offsets(costs: np.ndarray, offsets: np.ndarray, weight: float, step_sd: float,
                   shrink_sd: float) -> np.ndarray:
    """(T, 2) the offsets of one limb over a track that minimise the pass's energy (Viterbi).

    The energy of offsets o_0 .. o_{T-1} (each a row of ``offsets``) is

        sum_t weight * costs[t, o_t] + |o_t|^2 / shrink_sd^2 + sum_{t>0} |o_t - o_{t-1}|^2 / step_sd^2,

    a frame whose costs are not finite adding nothing but its shrinkage (no evidence).

    Parameters
    ----------
    costs : (T, K) array
        Per frame, E_lik at each offset (:func:`limb_costs`); NaN rows where the frame is not trusted.
    offsets : (K, 2) array
    weight : float
        E_lik's weight (the objective's, so that the costs are on the scale of its other terms).
    step_sd, shrink_sd : float
        Degrees: the standard deviation of the offsets' change per frame, and of their size.
    """
    c = np.asarray(costs, float)
    o = np.asarray(offsets, float)
    if c.ndim != 2 or o.ndim != 2 or c.shape[1] != len(o):
        raise PftrackError(f"costs (T, K) and offsets (K, 2) do not match: {c.shape} and {o.shape}")
    if not (step_sd > 0 and shrink_sd > 0 and weight >= 0):
        raise PftrackError(f"the polish needs step_sd > 0, shrink_sd > 0 and weight >= 0, got {step_sd}, "
                           f"{shrink_sd} and {weight}")
    n = len(c)
    if n == 0:
        return np.zeros((0, 2))
    finite = np.isfinite(c).all(axis=1, keepdims=True)
    # Each frame's costs from its own minimum: a constant per frame changes no choice and keeps sums small.
    data = np.where(finite, weight * (c - np.where(finite, c, 0.0).min(axis=1, keepdims=True)), 0.0)
    unary = data + np.sum(o * o, axis=1)[None] / shrink_sd ** 2
    d = o[:, None, :] - o[None, :, :]
    trans = np.sum(d * d, axis=-1) / step_sd ** 2              # [now, before]
    acc = unary[0].copy()
    back = np.zeros((n, len(o)), np.int64)
    rows = np.arange(len(o))
    for t in range(1, n):
        m = trans + acc[None, :]
        back[t] = np.argmin(m, axis=1)
        acc = m[rows, back[t]] + unary[t]
    k = np.empty(n, np.int64)
    k[-1] = int(np.argmin(acc))
    for t in range(n - 1, 0, -1):
        k[t - 1] = back[t, k[t]]
    return o[k]


def polish_track(states: np.ndarray, costs: dict[int, np.ndarray], group: str, weight: float, step_sd: float,
                 shrink_sd: float, exchanged=()) -> np.ndarray:
    """The track (a copy) with each limb of ``group`` turned by its :func:`smooth_offsets`.

    Parameters
    ----------
    states : (T, 16) array
        The track; rows that are not finite (no silhouette) stay as they are.
    costs : dict
        Frame -> (2, K) :func:`limb_costs` on the grid ``offset_grid(*LIMB_RANGES[group])``; frames
        without an entry carry no evidence.
    group : str
        ``"legs"`` or ``"arms"``.
    weight, step_sd, shrink_sd : float
        As :func:`smooth_offsets`.
    exchanged : iterable of int
        Frames whose left/right labels of ``group`` were exchanged after their costs were taken
        (the track-level decision): their two limbs' costs change places.
    """
    s = np.array(states, float)
    bones, grid = limb_bones(group), offset_grid(*LIMB_RANGES[group])
    table = np.full((len(s), 2, len(grid)), np.nan)
    for t, c in costs.items():
        if 0 <= t < len(s):
            table[t] = c
    swap = np.array([t for t in exchanged if 0 <= t < len(s)], np.int64)
    table[swap] = table[swap, ::-1]
    good = np.isfinite(s).all(axis=1)
    for limb in range(2):
        off = smooth_offsets(table[:, limb], grid, weight, step_sd, shrink_sd)
        s[np.ix_(good, bones[limb])] += off[good]
    return s
