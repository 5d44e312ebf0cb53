"""The left/right labels of a track: the exchange symmetry and the track-level labelling decision.

A side-view binary silhouette looks (almost) the same with the subject's left and
right legs, or arms, exchanged; only the motion tells the labellings apart. Two
tools follow from that:

- :func:`label_variants`, the four labellings of one pose (legs and arms
  exchanged or not), for the steps of the frame loop that must choose between
  them by continuity (re-initialisation);
- :func:`consistent_labels`, a Viterbi decision over the whole track, per limb
  group, of where the labels must be exchanged so that the limbs move smoothly.
  A tracker that let the legs "bounce" off each other where they really crossed
  (or jumped to the exchanged pose after a loss) leaves a large second difference
  at that frame; exchanging the labels of the frames after it removes it.
"""

from __future__ import annotations

import numpy as np

from ..angles import wrap_deg
from ..pose import BONE_INDEX, N_DOF

GROUPS = {
    "legs": (("l_thigh", "r_thigh"), ("l_shin", "r_shin"), ("v_l_hip", "v_r_hip")),
    "arms": (("l_upper_arm", "r_upper_arm"), ("l_forearm", "r_forearm"), ("v_l_shoulder", "v_r_shoulder")),
}

# Viterbi costs, in units of the second difference's noise: a second difference of the limb
# differences costs (r / SIGMA)^2 up to CAP (one wild frame must not force an exchange), and every
# change of labelling SWITCH_COST[group]. The arms swing less than the legs, so their bounce stands
# less above the noise and a change of their labels must pay more. Chosen on truth tracks with
# exchanges cut in and noise added (docs/tracking.md, "Labels").
DEFAULT_SIGMA_DEG = 4.0
DEFAULT_CAP = 25.0
SWITCH_COST = {"legs": 10.0, "arms": 20.0}
# The groups the tracker's track-level decision looks at. Not the arms: they swing little and over
# the trunk they are barely observed, so their estimates jitter about as much as a bounce; on a
# default-path video test (tests/test_video_track.py) the arms' decision exchanged a correct track's
# last 8 frames (arm errors 17-25 degrees instead of 2-4). The arms take
# their labelling by continuity at a re-initialisation, and after the legs' decision by their
# coupling to the legs (coupled_arm_labels).
TRACK_GROUPS = ("legs",)


def swap_index(group: str) -> np.ndarray:
    """(16,) state index that exchanges the left and right bones of ``group`` (``legs`` or ``arms``)."""
    idx = np.arange(N_DOF)
    for left, right in GROUPS[group]:
        idx[BONE_INDEX[left]], idx[BONE_INDEX[right]] = BONE_INDEX[right], BONE_INDEX[left]
    return idx


_SWAP = {g: swap_index(g) for g in GROUPS}


def relabel(states: np.ndarray, legs: bool = False, arms: bool = False) -> np.ndarray:
    """States with the legs and/or the arms' left and right exchanged (a copy).

    Parameters
    ----------
    states : (..., 16) or (..., 14) array
    legs, arms : bool
        Which groups to exchange.
    """
    s = np.array(states, float)
    n = s.shape[-1]
    for g, on in (("legs", legs), ("arms", arms)):
        if on:
            s = s[..., _SWAP[g][:n]]
    return s


def label_variants(state: np.ndarray) -> np.ndarray:
    """(4, 16) the state as given, legs exchanged, arms exchanged, both exchanged."""
    return np.stack([relabel(state, legs=lg, arms=am) for lg in (False, True) for am in (False, True)])


def _second_difference(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Constant-velocity residual of the newest of three samples at frames t2 < t1 < t0, per frame.

    With unit spacing this is the second difference y0 - 2 y1 + y2. Across a gap the
    miss of the extrapolation is divided by the gap once (not squared, as an
    acceleration would be), so that a jump to the exchanged pose inside a few lost
    frames still stands out.
    """
    y0, y1, y2 = y
    t0, t1, t2 = t
    v2 = wrap_deg(y1 - y2) / (t1 - t2)
    return (wrap_deg(y0 - y1) - v2 * (t0 - t1)) / (t0 - t1)


def consistent_labels(states: np.ndarray, group: str, fixed: int = 2, fps: float = 30.0,
                      sigma: float = DEFAULT_SIGMA_DEG, cap: float = DEFAULT_CAP,
                      switch_cost: float | None = None) -> np.ndarray:
    """Per frame, whether ``group``'s labels must be exchanged for the smoothest motion (Viterbi).

    Only the left-minus-right difference of each limb angle changes under the
    exchange (the sum does not), so the decision looks at the differences alone:
    the hidden state of a frame is its labelling l in {0: as tracked, 1: exchanged},
    and the cost of the labellings of three consecutive samples is the squared
    second difference of the (thigh, shin) or (upper arm, forearm) differences over
    ``sigma``^2, capped at ``cap``, plus ``switch_cost`` per change of labelling.
    Samples are taken every ``round(fps / 30)`` frames (one Viterbi per phase), so
    that a bounce of the limbs stands above the estimates' frame-to-frame noise at
    any frame rate. Frames without an estimate (NaN) are skipped: the second
    difference spans them.

    Parameters
    ----------
    states : (F, 16) track (NaN rows where unknown)
    group : ``legs`` or ``arms``
    fixed : int
        Frames before ``fixed`` keep their labels (the given start poses); at a
        sampling step h > 1, at least the first 2h.
    fps : float
        Frame rate of the track.
    sigma, cap : float
    switch_cost : float, optional
        Default ``SWITCH_COST[group]``.

    Returns
    -------
    (F,) bool
        True where the frame's ``group`` labels should be exchanged.
    """
    s = np.asarray(states, float)
    out = np.zeros(len(s), bool)
    switch_cost = SWITCH_COST[group] if switch_cost is None else float(switch_cost)
    (l1, r1), (l2, r2) = [(BONE_INDEX[a], BONE_INDEX[b]) for a, b in GROUPS[group][:2]]
    with np.errstate(invalid="ignore"):
        diff = np.stack([wrap_deg(s[:, l1] - s[:, r1]), wrap_deg(s[:, l2] - s[:, r2])], axis=1) / np.sqrt(2.0)
    known = np.isfinite(s).all(axis=1)
    h = max(1, int(round(float(fps) / 30.0)))
    # Every phase needs its own anchor: its first two samples keep their labels, so the first
    # 2h frames are trusted (67 ms at any rate) besides the given start.
    fixed = max(int(fixed), 2 * h) if h > 1 else int(fixed)
    for phase in range(h):
        frames = np.flatnonzero(known & (np.arange(len(s)) % h == phase))
        if len(frames) >= 3:
            out[frames] = _viterbi(diff[frames], frames.astype(float) / h, frames < fixed,
                                   sigma, cap, switch_cost)
    return out


# The arms swing against the legs: in every CMU walk of ../shared (42 trials, 30-frame windows) the
# left-minus-right upper-arm angle correlates with the left-minus-right thigh angle at -0.49 or below,
# -0.9 to -0.99 typically. Cost of a frame whose arms swing *with* the legs: the product of the two
# differences over COUPLING_SCALE_DEG2 (10 deg of arm difference against 20 of thighs costs 1).
COUPLING_SCALE_DEG2 = 200.0
COUPLING_SWITCH_COST = 10.0


def coupled_arm_labels(states: np.ndarray, fixed: int = 2, scale: float = COUPLING_SCALE_DEG2,
                       switch_cost: float = COUPLING_SWITCH_COST) -> np.ndarray:
    """Per frame, whether the arms' labels must be exchanged so that they swing against the legs (Viterbi).

    Over the trunk the two arms look alike, so an arm track can trade their labels for a stretch while
    the motion stays smooth (a smoothness decision, :func:`consistent_labels`, cannot see it). Walking
    couples them to the legs instead: the arm on the side of the forward leg is back. Each frame's
    labelling l (0: as tracked, 1: arms exchanged) costs ``max(0, s_l a_t g_t) / scale`` with a_t the
    left-minus-right upper-arm angle, g_t the left-minus-right thigh angle, s_0 = 1, s_1 = -1; every
    change of labelling costs ``switch_cost``. Near a crossing of either pair the cost vanishes, so the
    labels are decided where the swing is clear. Frames without an estimate cost nothing.

    Parameters
    ----------
    states : (F, 16) track, legs' labels already decided
    fixed : frames before ``fixed`` keep their labels (the given start poses)
    scale : degrees squared
    switch_cost : float

    Returns
    -------
    (F,) bool
        True where the frame's arm labels should be exchanged.
    """
    s = np.asarray(states, float)
    with np.errstate(invalid="ignore"):
        a = wrap_deg(s[:, BONE_INDEX["l_upper_arm"]] - s[:, BONE_INDEX["r_upper_arm"]])
        g = wrap_deg(s[:, BONE_INDEX["l_thigh"]] - s[:, BONE_INDEX["r_thigh"]])
    p = np.nan_to_num(a * g / float(scale))
    emit = np.stack([np.maximum(p, 0.0), np.maximum(-p, 0.0)], axis=1)     # (F, 2)
    n = len(s)
    out = np.zeros(n, bool)
    if n == 0:
        return out
    cost = emit[0].copy()
    back = np.zeros((n, 2), np.int64)         # the labelling of t - 1 that each labelling of t came from
    for t in range(n):
        if t > 0:
            move = cost[::-1] + switch_cost
            back[t] = np.where(cost <= move, [0, 1], [1, 0])
            cost = np.minimum(cost, move) + emit[t]
        if t < fixed:
            cost[1] = np.inf
    lab = int(np.argmin(cost))
    for t in range(n - 1, -1, -1):
        out[t] = bool(lab)
        lab = int(back[t, lab])
    return out


def _viterbi(d: np.ndarray, t: np.ndarray, fixed: np.ndarray, sigma: float, cap: float,
             switch_cost: float) -> np.ndarray:
    """Labels (K,) minimising the capped second-difference cost of ``d`` (K, 2) flipped where l = 1."""
    n = len(d)
    y = (d, -d)
    cost = np.full(4, np.inf)                    # pair state 2 * l_{k-1} + l_k
    for a in (0, 1):
        for b in (0, 1):
            if not ((a and fixed[0]) or (b and fixed[1])):
                cost[2 * a + b] = switch_cost * (a != b)
    back = np.zeros((n, 4), np.int64)
    for k in range(2, n):
        new = np.full(4, np.inf)
        for b in (0, 1):
            for c in (0, 1):
                if c and fixed[k]:
                    continue
                for a in (0, 1):
                    prev = 2 * a + b
                    if not np.isfinite(cost[prev]):
                        continue
                    r = _second_difference((y[c][k], y[b][k - 1], y[a][k - 2]), (t[k], t[k - 1], t[k - 2]))
                    e = cost[prev] + min(float(r @ r) / sigma ** 2, cap) + switch_cost * (b != c)
                    if e < new[2 * b + c]:
                        new[2 * b + c], back[k, 2 * b + c] = e, prev
        cost = new
    pair = int(np.argmin(cost))
    labels = np.zeros(n, bool)
    labels[n - 1], labels[n - 2] = pair % 2, pair // 2
    for k in range(n - 1, 1, -1):
        pair = back[k, pair]
        labels[k - 2] = pair // 2
    return labels
