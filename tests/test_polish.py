"""The limbs' finishing pass (track.polish): each limb's bounded correction chosen by E_lik alone.

References: the compass search against SciPy's bounded minimiser on smooth likelihoods; the
interpolation against NumPy's; on rendered walks, a leg biased by a constant brought back by the real
likelihood of the silhouettes, and the tracker's pass moving nothing but the polished limbs, by no
more than their ranges.
"""

from dataclasses import replace

import numpy as np
import pytest
from conftest import gait_model_case
from scipy.optimize import minimize

from pftrack.errors import PftrackError
from pftrack.pose import BONE_INDEX, N_DOF
from pftrack.track.polish import LIMB_RANGES, limb_bones, limb_offsets, polish_track

FPS = 30.0


def _bowl(centres: dict, bones):
    """A smooth, non-separable E_lik with its minimum at ``centres[limb]`` offsets from zero, per limb."""
    def lik(x):
        e = np.zeros(len(x))
        for limb, c in centres.items():
            d = x[:, bones[limb]] - c
            e += d[:, 0] ** 2 + 0.5 * d[:, 1] ** 2 + 0.6 * d[:, 0] * d[:, 1] + 0.02 * d[:, 1] ** 4 / 100
        return e / 100.0
    return lik


@pytest.mark.parametrize("centres", [{0: (3.0, -6.5), 1: (-1.5, 4.0)}, {0: (0.0, 0.0), 1: (7.2, -11.3)}])
def test_limb_offsets_find_the_minimum_scipy_finds(centres):
    bones = limb_bones("legs")
    lik = _bowl(centres, bones)
    ranges, weight, shrink = LIMB_RANGES["legs"], 30.0, 20.0
    got = limb_offsets(lik, np.zeros(N_DOF), bones, ranges, weight, shrink)
    for limb in range(2):
        def f(o, limb=limb):
            x = np.zeros((1, N_DOF))
            x[0, bones[limb]] = o
            return weight * lik(x)[0] + np.sum(o ** 2) / shrink ** 2
        ref = minimize(f, np.zeros(2), method="L-BFGS-B", bounds=[(-ranges[0], ranges[0]), (-ranges[1], ranges[1])])
        np.testing.assert_allclose(got[limb], ref.x, atol=0.6)           # the compass stops at 0.5 degrees
        assert f(got[limb]) <= f(np.zeros(2))


def test_limb_offsets_stay_within_the_ranges_and_move_only_their_limb():
    bones = limb_bones("arms")
    seen = []
    lik0 = _bowl({0: (40.0, -3.0)}, bones)                      # the left arm's minimum far beyond its range

    def lik(x):
        seen.append(np.array(x))
        return lik0(x)

    state = np.arange(N_DOF, dtype=float)
    got = limb_offsets(lambda x: lik(x - state), state, bones, LIMB_RANGES["arms"], 30.0, 1e6)
    assert got[0, 0] == LIMB_RANGES["arms"][0]                   # held at its bound
    np.testing.assert_array_equal(got[1], [0.0, 0.0])            # the right arm's energy is flat: no move
    moved = np.flatnonzero(np.any(np.concatenate(seen) != 0.0, axis=0))        # seen: the states less the estimate
    assert set(moved) <= {BONE_INDEX[b] for b in ("l_upper_arm", "l_forearm", "r_upper_arm", "r_forearm")}
    with pytest.raises(PftrackError):
        limb_offsets(lik, state, bones, LIMB_RANGES["arms"], 30.0, 0.0)
    with pytest.raises(PftrackError):
        limb_bones("tails")


def test_polish_track_interpolates_untrusted_frames_and_swaps_exchanged_ones():
    n = 12
    bones = limb_bones("legs")
    states = np.zeros((n, N_DOF))
    states[5] = np.nan                                          # no silhouette
    left, right = np.array([3.0, -6.0]), np.array([-2.0, 5.0])
    offsets = {t: np.stack([left * t / 10, right]) for t in (2, 3, 4, 7, 8, 9, 10)}
    exchanged = [7, 8]                   # relabelled after their offsets were found: they hold the other leg's
    for t in exchanged:
        offsets[t] = offsets[t][::-1].copy()
    got = polish_track(states, offsets, "legs", exchanged=exchanged)
    assert np.isnan(got[5]).all()
    good = np.arange(n) != 5
    trusted = np.array([2, 3, 4, 7, 8, 9, 10])
    for b in range(2):
        want = np.interp(np.arange(n), trusted, left[b] * trusted / 10)
        np.testing.assert_allclose(got[good, bones[0, b]], want[good])
        np.testing.assert_allclose(got[good, bones[1, b]], right[b])
    others = np.setdiff1d(np.arange(N_DOF), bones.ravel())
    assert np.all(got[good][:, others] == 0.0)
    np.testing.assert_array_equal(polish_track(states, {}, "legs"), states)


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
    bones = limb_bones("legs")
    offsets = {t: limb_offsets(PoseScorer(seq.masks[t], body).score, track[t], bones, LIMB_RANGES["legs"], 30.0, 20.0)
               for t in range(len(track))}
    got = polish_track(track, offsets, "legs")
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


@pytest.mark.parametrize("kw", [{"polish": ("tails",)}, {"polish": ("legs", "legs")}, {"polish": "legs"},
                                {"polish_shrink_sd": -1.0}])
def test_bad_polish_settings_are_one_line_errors(kw):
    from pftrack.track.tracker import TrackerSettings

    with pytest.raises(PftrackError, match="polish"):
        TrackerSettings(**kw)


def test_the_default_polish_is_resolved_by_body(walk):
    """On with a deformable body built for the person; off with the default body and the cardboard model."""
    from pftrack.evaluation.sequences import render_validation_sequence
    from pftrack.gait.model import load_default_gait_model
    from pftrack.gait.sample import sample_walk
    from pftrack.render.shapes import holdout_shape
    from pftrack.track.tracker import Tracker, TrackerSettings, own_body
    from pftrack.video.body import default_body

    db, seq = walk
    assert TrackerSettings().polish is None
    assert seq.bodies["deformable"].source["type"] == "render" and own_body(seq.bodies["deformable"])
    assert Tracker(db, seq.bodies["deformable"]).settings.polish == ("legs", "arms")
    default = default_body(150.0, "deformable", FPS)
    assert not own_body(default) and not own_body(default.scaled(1.3))
    assert Tracker(db, default).settings.polish == ()
    annotated = replace(seq.bodies["deformable"], source={"type": "annotation", "mask": "m.png"})
    assert not own_body(annotated) and not own_body(replace(seq.bodies["deformable"], source={}))
    motion = sample_walk(load_default_gait_model(), 3, FPS, np.random.default_rng(0))
    cardboard = render_validation_sequence(motion, holdout_shape(), FPS, kinds=("cardboard",)).bodies["cardboard"]
    assert Tracker(db, cardboard).settings.polish == ()
    assert Tracker(db, default, TrackerSettings(polish=("arms",))).settings.polish == ("arms",)   # asked: kept


def test_the_polish_takes_a_json_list_or_null_on_the_command_line():
    from pftrack.track.overrides import parse_overrides
    from pftrack.track.tracker import TrackerSettings

    s = TrackerSettings(**parse_overrides(['polish=["legs"]']))
    assert s.polish == ("legs",)
    assert TrackerSettings(**parse_overrides(["polish=null"])).polish is None
