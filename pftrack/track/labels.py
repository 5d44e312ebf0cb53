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
  at that frame; exchanging the labels of the frames after it removes it;
- :func:`joint_labels`, the same decision over the legs' and the arms' labels
  together, with the arms' swing against the legs as a third cue: the tracker's
  decision for the deformable model;
- :func:`leg_bounces`, the frames where the legs met and parted again on the
  same side: a tracker whose legs stalled where they really crossed leaves no
  large second difference, but a walker's thigh difference never turns near
  zero. Both decisions charge keeping the labels across such a frame.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import find_peaks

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


def relabel_track(states: np.ndarray, legs: np.ndarray, arms: np.ndarray | None = None) -> np.ndarray:
    """A track (a copy) with the legs' labels exchanged where ``legs`` and the arms' where ``arms`` (per frame)."""
    s = np.array(states, float)
    for group, flip in (("legs", legs), ("arms", arms)):
        if flip is not None and np.any(flip):
            s[flip] = s[flip][:, _SWAP[group][:s.shape[-1]]]
    return s


def label_variants(state: np.ndarray) -> np.ndarray:
    """(4, ..., 16) the state(s) as given, arms exchanged, legs exchanged, both exchanged (in that order)."""
    return np.stack([relabel(state, legs=lg, arms=am) for lg in (False, True) for am in (False, True)])


# A walker's left-minus-right thigh angle swings between its extremes: over the true side-view
# tracks of the 42 CMU walks of ../shared and 8 gait-model walks (bench.labels.true_tracks, 200
# frames), with 0, 1.5 or 3 deg of noise per angle, every turn of the smoothed difference with a
# prominence of half its amplitude A (the 90th percentile of |difference|), 927 turns, lies 0.73 A or
# more beyond zero. A turn below BOUNCE_LEVEL x A is the legs bouncing off each other; keeping the
# labels across it costs BOUNCE_COST, more than changing both groups' labels there and the capped
# smoothness costs around it (docs/tracking.md, "Bounces").
BOUNCE_LEVEL = 0.35
BOUNCE_PROMINENCE = 0.5
BOUNCE_SMOOTH_S = 1.0 / 30.0
BOUNCE_COST = 100.0


def leg_bounces(states: np.ndarray, fps: float = 30.0, level: float = BOUNCE_LEVEL,
                prominence: float = BOUNCE_PROMINENCE) -> np.ndarray:
    """Frames where the thighs met and parted on the same side: the labels exchanged after them.

    The left-minus-right thigh angle (unknown frames bridged linearly) is smoothed by a
    Gaussian of ``BOUNCE_SMOOTH_S`` seconds; a turn of it (a peak of the difference or of
    its negative with a prominence of at least ``prominence`` x A, A its 90th percentile
    of magnitude) whose value lies less than ``level`` x A beyond zero, on the side it
    turns back from, is a bounce. Where the track's legs really crossed, the difference
    passes through zero and turns only near +-A.

    Parameters
    ----------
    states : (F, >=6) track (NaN rows where unknown)
    fps : float
    level, prominence : float
        Fractions of the amplitude A.

    Returns
    -------
    (B,) int array
        The frames p of the bounces, ascending: the legs' labels of frames p + 1 on are
        the ones exchanged with respect to frames up to p.
    """
    s = np.asarray(states, float)
    with np.errstate(invalid="ignore"):
        d = wrap_deg(s[:, BONE_INDEX["l_thigh"]] - s[:, BONE_INDEX["r_thigh"]])
    known = np.isfinite(d)
    if known.sum() < 5:
        return np.zeros(0, np.int64)
    t = np.arange(len(d))
    d = gaussian_filter1d(np.interp(t, t[known], d[known]), BOUNCE_SMOOTH_S * float(fps), mode="nearest")
    amp = float(np.percentile(np.abs(d), 90))
    if amp <= 0.0:
        return np.zeros(0, np.int64)
    found = []
    for sign in (1.0, -1.0):
        peaks, _ = find_peaks(sign * d, prominence=prominence * amp)
        found += [int(p) for p in peaks if sign * d[p] < level * amp]
    return np.array(sorted(found), np.int64)


def _bounce_steps(frames: np.ndarray, bounces: np.ndarray) -> np.ndarray:
    """(K,) bool: whether a bounce lies between sample k - 1 and sample k of ``frames``."""
    step = np.zeros(len(frames), bool)
    if len(bounces) and len(frames) > 1:
        k = np.searchsorted(frames, bounces, side="right")   # first sample after each bounce
        step[k[(k > 0) & (k < len(frames))]] = True
    return step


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


def _triple_costs(d: np.ndarray, t: np.ndarray, sigma: float, cap: float) -> np.ndarray:
    """(K - 2, 2, 2, 2) capped second-difference cost of samples k-2, k-1, k with labels (a, b, c)."""
    sign = np.array([1.0, -1.0])[:, None, None]                      # a label flips the (K, 2) differences
    y0 = sign[None, None, :] * d[None, None, None, 2:]
    y1 = sign[None, :, None] * d[None, None, None, 1:-1]
    y2 = sign[:, None, None] * d[None, None, None, :-2]
    r = _second_difference((y0, y1, y2), (t[None, None, None, 2:, None], t[None, None, None, 1:-1, None],
                                          t[None, None, None, :-2, None]))
    return np.moveaxis(np.minimum(np.sum(r * r, axis=-1) / sigma ** 2, cap), -1, 0)


def _limb_differences(s: np.ndarray, group: str) -> np.ndarray:
    """(F, 2) left-minus-right differences of the group's two limb angles, over sqrt(2)."""
    (l1, r1), (l2, r2) = [(BONE_INDEX[a], BONE_INDEX[b]) for a, b in GROUPS[group][:2]]
    with np.errstate(invalid="ignore"):
        return np.stack([wrap_deg(s[:, l1] - s[:, r1]), wrap_deg(s[:, l2] - s[:, r2])], axis=1) / np.sqrt(2.0)


def consistent_labels(states: np.ndarray, group: str, fixed: int = 2, fps: float = 30.0,
                      sigma: float = DEFAULT_SIGMA_DEG, cap: float = DEFAULT_CAP,
                      switch_cost: float | None = None, bounce_cost: float = BOUNCE_COST) -> np.ndarray:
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
    difference spans them. For the legs, keeping the labels across a bounce
    (:func:`leg_bounces`) costs ``bounce_cost`` more.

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
    bounce_cost : float
        0: bounces are not looked for.

    Returns
    -------
    (F,) bool
        True where the frame's ``group`` labels should be exchanged.
    """
    s = np.asarray(states, float)
    switch_cost = SWITCH_COST[group] if switch_cost is None else float(switch_cost)

    def decide(x, bounces):
        out = np.zeros(len(x), bool)
        diff = _limb_differences(x, group)
        for frames, h, fixed_k in _phases(x, fps, fixed):
            unary = np.zeros((len(frames), 2))
            unary[fixed_k, 1] = np.inf                                      # fixed: as given
            steps = (switch_cost * (1.0 - np.eye(2))
                     + bounce_cost * _bounce_steps(frames, bounces)[:, None, None] * np.eye(2))
            out[frames] = _viterbi(_triple_costs(diff[frames], frames.astype(float) / h, sigma, cap),
                                   unary, steps) == 1
        return out

    flip = decide(s, ())
    if group == "legs" and bounce_cost > 0.0:
        x = relabel_track(s, flip)
        bounces = leg_bounces(x, fps)
        if len(bounces):
            flip ^= decide(x, bounces)
    return flip


def _phases(s: np.ndarray, fps: float, fixed: int):
    """Per phase of the 30 fps sampling grid: the known frames (3 at least), the step h, which are fixed."""
    known = np.isfinite(s).all(axis=1)
    h = max(1, int(round(float(fps) / 30.0)))
    # Every phase needs its own anchor: its first two samples keep their labels, so the first
    # 2h frames are trusted (67 ms at any rate) besides the given start.
    fixed = max(int(fixed), 2 * h) if h > 1 else int(fixed)
    for phase in range(h):
        frames = np.flatnonzero(known & (np.arange(len(s)) % h == phase))
        if len(frames) >= 3:
            yield frames, h, frames < fixed


def _viterbi(trip: np.ndarray, unary: np.ndarray, switch: np.ndarray) -> np.ndarray:
    """The sequence of states (K,) of least total cost, second order (Viterbi over pairs of states).

    ``trip[k - 2, a, b, c]`` costs states a, b, c at samples k-2, k-1, k; ``unary[k, c]`` state c at
    sample k (inf: not allowed); ``switch[b, c]`` a step from b to c, or ``switch[k, b, c]`` the step
    from sample k - 1 to sample k. Ties go to the lower state.
    """
    n, m = unary.shape
    switch = np.broadcast_to(switch, (n, m, m))
    cost = unary[0][:, None] + unary[1][None, :] + switch[1]        # cost[a, b]: samples k-2, k-1
    back = np.zeros((n, m, m), np.int64)
    for k in range(2, n):
        total = cost[:, :, None] + trip[k - 2]                       # (a, b, c)
        back[k] = np.argmin(total, axis=0)
        cost = np.min(total, axis=0) + switch[k] + unary[k][None, :]
    b, c = np.unravel_index(int(np.argmin(cost)), cost.shape)
    states = np.zeros(n, np.int64)
    states[-1], states[-2] = c, b
    for k in range(n - 1, 1, -1):
        states[k - 2] = back[k, states[k - 1], states[k]]
    return states


# The arms swing against the legs: over the true side-view tracks of the 42 CMU walks of ../shared
# (bench.labels.true_tracks, 120 disjoint 30-frame windows) the left-minus-right upper-arm angle
# correlates with the left-minus-right thigh angle at -0.83 or below, median -0.97. Cost of a frame
# whose arms swing *with* the legs: the product of the two differences over COUPLING_SCALE_DEG2
# (10 deg of arm difference against 20 of thighs costs 1).
COUPLING_SCALE_DEG2 = 200.0
# The arms' smoothness weighs half the legs' (over the trunk their estimates jitter about as much as
# a bounce), and a change of either group's labels costs the same: where both groups jumped, the
# coupling, not a cheaper switch, must say which one to exchange. Chosen on truth tracks with
# exchanges of either group cut in and noise added (python -m pftrack.bench.labels,
# docs/tracking.md "Labels").
JOINT_ARM_WEIGHT = 0.5
JOINT_SWITCH_COST = 15.0


def joint_labels(states: np.ndarray, fixed: int = 2, fps: float = 30.0,
                 sigma: float = DEFAULT_SIGMA_DEG, cap: float = DEFAULT_CAP,
                 legs_switch: float = JOINT_SWITCH_COST, arm_weight: float = JOINT_ARM_WEIGHT,
                 arms_switch: float = JOINT_SWITCH_COST,
                 coupling_scale: float = COUPLING_SCALE_DEG2,
                 bounce_cost: float = BOUNCE_COST) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, whether the legs' and the arms' labels must be exchanged, decided together (Viterbi).

    The legs-only decision (:func:`consistent_labels`) cannot tell a bounce of the legs
    from a thigh estimate that lagged for a few frames (under a coat, say) and then
    caught up: both leave one large second difference. The arms can: a real exchange of
    the legs' labels that the arms do not follow makes them swing *with* the legs from
    there on, and exchanging both makes the arms jump. So the hidden state of a frame
    is the pair (legs' labelling, arms' labelling), and its cost is the legs' capped
    smoothness cost (as :func:`consistent_labels`), ``arm_weight`` times the arms',
    the coupling cost ``max(0, a g) / coupling_scale`` of a frame whose arms swing
    with the legs (a, g: the left-minus-right upper-arm and thigh angles after both
    labellings; near a crossing of either pair it vanishes) and the switch costs of
    each group; keeping the legs' labels across a bounce (:func:`leg_bounces`)
    costs ``bounce_cost``. Samples every ``round(fps / 30)`` frames, one Viterbi
    per phase; the coupling of a phase's sample stands for its ``h`` frames.

    Parameters
    ----------
    states : (F, 16) track (NaN rows where unknown)
    fixed : int
        Frames before ``fixed`` keep their labels (at a step h > 1, at least 2h).
    fps : float
    sigma, cap : float
        Second-difference noise (degrees) and the cap of one sample's cost.
    legs_switch, arms_switch : float
        Cost of a change of either group's labelling.
    arm_weight : float
        Weight of the arms' smoothness cost against the legs'.
    coupling_scale : float
        Degrees squared.
    bounce_cost : float
        0: bounces are not looked for.

    Returns
    -------
    legs, arms : (F,) bool
        True where the frame's labels of that group should be exchanged.
    """
    s = np.asarray(states, float)
    args = (fixed, fps, sigma, cap, legs_switch, arm_weight, arms_switch, coupling_scale)
    legs, arms = _joint_pass(s, *args)
    if bounce_cost > 0.0:
        # Bounces the smoothness decision left (a jump it undid may look like one before it).
        x = relabel_track(s, legs, arms)
        bounces = leg_bounces(x, fps)
        if len(bounces):
            legs2, arms2 = _joint_pass(x, *args, bounces=bounces, bounce_cost=bounce_cost)
            legs, arms = legs ^ legs2, arms ^ arms2
    return legs, arms


def _joint_pass(s, fixed, fps, sigma, cap, legs_switch, arm_weight, arms_switch, coupling_scale,
                bounces=(), bounce_cost=0.0):
    """One Viterbi of :func:`joint_labels` (keeping the legs' labels across ``bounces`` costs ``bounce_cost``)."""
    n = len(s)
    legs_out, arms_out = np.zeros(n, bool), np.zeros(n, bool)
    dl, da = _limb_differences(s, "legs"), _limb_differences(s, "arms")
    # The upper arms' and thighs' differences are the first columns of da and dl, each over sqrt(2).
    p = np.nan_to_num(2.0 * da[:, 0] * dl[:, 0] / coupling_scale)
    # State q = 2 * legs + arms; the coupling's sign flips with either labelling.
    q_legs, q_arms = np.array([0, 0, 1, 1]), np.array([0, 1, 0, 1])
    parity = np.where((q_legs + q_arms) % 2 == 0, 1.0, -1.0)
    switch = (legs_switch * (q_legs[:, None] != q_legs[None, :])
              + arms_switch * (q_arms[:, None] != q_arms[None, :]))          # (4 from, 4 to)
    keep_legs = (q_legs[:, None] == q_legs[None, :]).astype(float)
    for frames, h, fixed_k in _phases(s, fps, fixed):
        t, dl_p, da_p = frames.astype(float) / h, dl[frames], da[frames]
        unary = h * np.maximum(parity[None, :] * p[frames, None], 0.0)      # (K, 4)
        unary[fixed_k, 1:] = np.inf                                         # fixed: as given
        lc, ac = _triple_costs(dl_p, t, sigma, cap), _triple_costs(da_p, t, sigma, cap)
        # trip[k - 2, a, b, c]: the smoothness cost of the pair states a, b, c of samples k-2, k-1, k.
        trip = (lc[:, q_legs[:, None, None], q_legs[None, :, None], q_legs[None, None, :]]
                + arm_weight * ac[:, q_arms[:, None, None], q_arms[None, :, None], q_arms[None, None, :]])
        steps = switch + bounce_cost * _bounce_steps(frames, bounces)[:, None, None] * keep_legs
        lab = _viterbi(trip, unary, steps)
        legs_out[frames], arms_out[frames] = q_legs[lab] == 1, q_arms[lab] == 1
    return legs_out, arms_out
