"""The limbs' finishing pass (track.polish): each limb's smooth, bounded correction chosen by E_lik alone.

References: the dynamic programme against brute force over every sequence of offsets; the costs
against direct calls of the likelihood; on rendered walks, a shin (a leg) biased by a constant
brought back by the real likelihood of the silhouettes, and the tracker's pass moving nothing but
the polished limbs, by no more than their ranges.
"""

import itertools

import numpy as np
import pytest
from conftest import gait_model_case

from pftrack.errors import PftrackError
from pftrack.pose import BONE_INDEX, N_DOF
from pftrack.track.polish import (LIMB_RANGES, limb_bones, limb_costs, offset_grid, polish_track,
                                  smooth_offsets)

FPS = 30.0


def _energy(costs, grid, seq, weight, step_sd, shrink_sd):
    e = 0.0
    for t, k in enumerate(seq):
        if np.isfinite(costs[t]).all():
            e += weight * (costs[t, k] - costs[t].min())
        e += np.sum(grid[k] ** 2) / shrink_sd ** 2
        if t:
            e += np.sum((grid[k] - grid[seq[t - 1]]) ** 2) / step_sd ** 2
    return e


def test_offset_grid_spans_both_ranges_with_zero_on_it():
    g = offset_grid(8.0, 15.0)
    assert g.shape == (17 * 31, 2)
    assert np.any(np.all(g == 0.0, axis=1))
    assert g[:, 0].min() == -8 and g[:, 0].max() == 8 and g[:, 1].min() == -15 and g[:, 1].max() == 15
    assert len(np.unique(g, axis=0)) == len(g)
    assert offset_grid(2.5, 1.0, step=1.0).shape == (5 * 3, 2)
    with pytest.raises(PftrackError):
        offset_grid(1.0, 1.0, step=0.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_smooth_offsets_is_the_brute_force_minimum(seed):
    rng = np.random.default_rng(seed)
    grid = offset_grid(1.0, 1.0, step=2.0)          # 9 pairs of offsets
    costs = rng.random((4, len(grid)))
    if seed == 2:
        costs[1] = np.nan                            # a frame without evidence
    args = (30.0, 1.5, 3.0)
    got = smooth_offsets(costs, grid, *args)
    energies = {seq: _energy(costs, grid, seq, *args) for seq in itertools.product(range(len(grid)), repeat=4)}
    best = min(energies, key=energies.get)
    index = {tuple(row): k for k, row in enumerate(grid)}
    assert _energy(costs, grid, [index[tuple(r)] for r in got], *args) == pytest.approx(energies[best], abs=1e-12)


def test_loose_smoothness_takes_each_frames_own_best_and_no_evidence_bridges():
    grid = offset_grid(3.0, 3.0)
    target = np.array([[2.0, -1.0], [3.0, 0.0], [0.0, 0.0], [-2.0, 2.0]])
    costs = np.array([np.sum((grid - o) ** 2, axis=1) for o in target])
    got = smooth_offsets(costs, grid, 10.0, 1e6, 1e6)
    np.testing.assert_array_equal(got, target)
    # Frame 1 without evidence between two frames at (2, 2): tight smoothness carries it there.
    costs = np.array([np.sum((grid - (2.0, 2.0)) ** 2, axis=1)] * 3)
    costs[1] = np.nan
    got = smooth_offsets(costs, grid, 10.0, 1.0, 1e6)
    np.testing.assert_array_equal(got[1], [2.0, 2.0])
    with pytest.raises(PftrackError):
        smooth_offsets(costs, grid[:-1], 10.0, 1.0, 1.0)
    with pytest.raises(PftrackError):
        smooth_offsets(costs, grid, 10.0, 0.0, 1.0)


def test_limb_costs_score_each_limb_turned_alone():
    seen = []

    def lik(x):
        seen.append(np.array(x))
        return np.sum((x - np.arange(N_DOF)) ** 2, axis=1)

    state = np.arange(N_DOF, dtype=float) + 0.5
    bones, grid = limb_bones("legs"), offset_grid(2.0, 3.0)
    c = limb_costs(lik, state, bones, grid)
    assert c.shape == (2, len(grid)) and len(seen) == 1          # one call scores both limbs
    for limb in range(2):
        for k, o in enumerate(grid):
            x = state.copy()
            x[bones[limb]] += o
            assert c[limb, k] == pytest.approx(lik(x[None])[0])
    moved = np.flatnonzero(np.any(seen[0] != state, axis=0))
    assert set(moved) == {BONE_INDEX[b] for b in ("l_thigh", "l_shin", "r_thigh", "r_shin")}
    with pytest.raises(PftrackError):
        limb_bones("tails")


def test_polish_track_follows_a_bias_and_swaps_the_costs_of_exchanged_frames():
    n = 12
    grid = offset_grid(*LIMB_RANGES["legs"])
    bones = limb_bones("legs")
    bias = np.array([[3.0, -6.0], [-2.0, 5.0]])           # the left leg's and the right's true correction
    states = np.zeros((n, N_DOF))
    states[5] = np.nan                                      # no silhouette
    costs = {t: np.array([np.sum((grid - b) ** 2, axis=1) for b in bias]) for t in range(n) if t != 5}
    # Frames 7 and 8 were relabelled after their costs were taken: the costs hold the other leg's.
    exchanged = [7, 8]
    for t in exchanged:
        costs[t] = costs[t][::-1].copy()
    got = polish_track(states, costs, "legs", 30.0, 5.0, 1e3, exchanged=exchanged)
    assert np.isnan(got[5]).all()
    good = np.arange(n) != 5
    for limb in range(2):
        np.testing.assert_allclose(got[good][:, bones[limb]], np.tile(bias[limb], (good.sum(), 1)), atol=0.0)
    others = np.setdiff1d(np.arange(N_DOF), bones.ravel())
    assert np.all(got[good][:, others] == 0.0)


# ---- with the real likelihood of rendered silhouettes ----------------------------------------

@pytest.fixture(scope="module")
def walk():
    db, seq = gait_model_case(30, FPS, [5, 1])
    return db, seq


def test_the_silhouettes_bring_a_biased_leg_back(walk):
    from pftrack.body.score import PoseScorer

    _, seq = walk
    body = seq.bodies["deformable"]
    truth = np.asarray(seq.truth, float)
    track = truth.copy()
    track[:, BONE_INDEX["l_thigh"]] += 4.0                  # a knee held bent: thigh ahead, shin behind
    track[:, BONE_INDEX["l_shin"]] -= 7.0
    grid, bones = offset_grid(*LIMB_RANGES["legs"]), limb_bones("legs")
    costs = {t: limb_costs(PoseScorer(seq.masks[t], body).score, track[t], bones, grid) for t in range(len(track))}
    got = polish_track(track, costs, "legs", 30.0, 5.0, 20.0)
    for bone in ("l_thigh", "l_shin"):
        i = BONE_INDEX[bone]
        before = np.abs(track[:, i] - truth[:, i]).mean()
        after = np.abs(got[:, i] - truth[:, i]).mean()
        assert after < 0.4 * before, (bone, before, after)
    # The right leg was right: the pass leaves it within a degree or two.
    for bone in ("r_thigh", "r_shin"):
        i = BONE_INDEX[bone]
        assert np.abs(got[:, i] - truth[:, i]).mean() < 2.0


def test_the_trackers_pass_moves_only_the_polished_limbs_within_their_ranges(walk):
    from pftrack.track.tracker import Tracker, TrackerSettings

    db, seq = walk
    body = seq.bodies["deformable"]
    res = {}
    for polish in ((), ("legs",)):
        tr = Tracker(db, body, TrackerSettings(polish=polish), seed=3)
        res[polish] = tr.track(iter(seq.masks), seq.truth[:2])
    a, b = res[()].states, res[("legs",)].states
    bones = limb_bones("legs")
    others = np.setdiff1d(np.arange(N_DOF), bones.ravel())
    np.testing.assert_array_equal(a[:, others], b[:, others])
    d = np.abs(b[:, bones.ravel()] - a[:, bones.ravel()])
    assert np.all(d[:, [0, 2]] <= LIMB_RANGES["legs"][0]) and np.all(d[:, [1, 3]] <= LIMB_RANGES["legs"][1])
    assert res[()].status == res[("legs",)].status
    np.testing.assert_allclose(res[("legs",)].joints, body.joints(b))


@pytest.mark.parametrize("kw", [{"polish": ("tails",)}, {"polish": ("legs", "legs")}, {"polish_step_sd": 0.0},
                                {"polish_shrink_sd": -1.0}])
def test_bad_polish_settings_are_one_line_errors(kw):
    from pftrack.track.tracker import TrackerSettings

    with pytest.raises(PftrackError, match="polish"):
        TrackerSettings(**kw)
