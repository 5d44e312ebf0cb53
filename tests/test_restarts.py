"""Restarts: the mean of several tracks of a sequence (pftrack.track.restarts), checked against hand-made
tracks, and the tracker's restarts against single tracks run one by one."""

import numpy as np
import pytest
from conftest import gait_model_case

from pftrack.errors import PftrackError
from pftrack.pose import BONE_INDEX, N_DOF
from pftrack.track.labels import relabel
from pftrack.track.restarts import align_labels, combine_tracks, reference_track
from pftrack.track.tracker import Tracker, TrackerSettings

F = 6


def _walk(seed=0):
    rng = np.random.default_rng(seed)
    s = np.zeros((F, N_DOF))
    s[:, :14] = rng.uniform(-40, 40, (F, 14))
    s[:, BONE_INDEX["l_thigh"]] = 25.0               # the legs and arms far apart, so labels are unambiguous
    s[:, BONE_INDEX["r_thigh"]] = -25.0
    s[:, BONE_INDEX["l_upper_arm"]] = 20.0
    s[:, BONE_INDEX["r_upper_arm"]] = -20.0
    s[:, 14:] = rng.uniform(50, 150, (F, 2))
    return s


def test_reference_is_the_lowest_total_energy_over_common_frames():
    e = np.array([[1.0, 1.0, 9.0], [2.0, 1.5, np.nan], [1.0, 1.2, 0.0]])
    # Over frames 0 and 1 (all finite): totals 2.0, 3.5, 2.2 -> the first; frame 2 is not counted.
    assert reference_track(e) == 0
    assert reference_track(np.array([[3.0, 1.0], [1.0, 1.0]])) == 1


def test_align_labels_undoes_exchanges_frame_by_frame():
    ref = _walk()
    other = ref + 0.5
    other[1] = relabel(other[1], legs=True)
    other[3] = relabel(other[3], arms=True)
    other[4] = relabel(other[4], legs=True, arms=True)
    other[5] = np.nan
    aligned, variant = align_labels(other, ref)
    np.testing.assert_array_equal(variant, [0, 2, 0, 1, 3, 0])
    np.testing.assert_allclose(aligned[:5], ref[:5] + 0.5)
    assert np.isnan(aligned[5]).all()


def test_combine_is_the_mean_of_relabelled_tracks_and_the_spread_adds_the_variance_between():
    ref = _walk()
    a, b = ref + 1.0, ref - 3.0
    b_swapped = b.copy()
    b_swapped[2:4] = relabel(b[2:4], legs=True)       # the second track's legs exchanged in two frames
    sp = np.full((2, F, N_DOF), 2.0)
    e = np.array([np.full(F, 1.0), np.full(F, 2.0)])  # the first is the reference
    c = combine_tracks([a, b_swapped], sp, e)
    assert c.reference == 0 and c.exchanged == {"legs": 2, "arms": 0}
    np.testing.assert_allclose(c.states, ref - 1.0)                   # (a + b) / 2
    # within 2^2, between ((+2)^2 + (-2)^2) / 2 = 4
    np.testing.assert_allclose(c.spread, np.sqrt(4.0 + 4.0))
    np.testing.assert_allclose(c.energy, 1.5)


def test_combine_averages_across_the_angle_wrap():
    s1, s2 = _walk(), _walk()
    s1[:, BONE_INDEX["torso"]] = 179.0
    s2[:, BONE_INDEX["torso"]] = -177.0                  # 4 degrees further on, across the wrap
    c = combine_tracks([s1, s2], np.zeros((2, F, N_DOF)), np.zeros((2, F)))
    np.testing.assert_allclose(c.states[:, BONE_INDEX["torso"]], -179.0)


def test_combine_skips_missing_frames_and_keeps_the_reference_unknown():
    s1, s2 = _walk(), _walk() + 2.0
    s2[1] = np.nan
    s1[4] = np.nan
    e = np.array([np.zeros(F), np.ones(F)])
    c = combine_tracks([s1, s2], np.ones((2, F, N_DOF)), e)
    np.testing.assert_allclose(c.states[1], s1[1])                    # only the reference there
    assert np.isnan(c.states[4]).all()                                 # the reference has none
    np.testing.assert_allclose(c.states[[0, 2, 3, 5]], s1[[0, 2, 3, 5]] + 1.0)


def test_restarts_setting_is_checked():
    with pytest.raises(PftrackError, match="restarts"):
        TrackerSettings(restarts=0)
    with pytest.raises(PftrackError, match="optimizer"):
        TrackerSettings(method="optimizer", restarts=2)


@pytest.fixture(scope="module")
def case():
    return gait_model_case(12, 30.0, [1, 1])


def test_tracker_restarts_equal_the_combined_single_tracks(case):
    # Two restarts with seed 3 are the mean of the single tracks of seeds 3 and 4, run one by one.
    db, seq = case
    body = seq.bodies["deformable"]
    kw = dict(particles=40)
    singles = [Tracker(db, body, TrackerSettings(**kw), seed=s).track(iter(seq.masks), seq.truth[:2])
               for s in (3, 4)]
    done = []
    r = Tracker(db, body, TrackerSettings(restarts=2, **kw), seed=3).track(iter(seq.masks), seq.truth[:2],
                                                                           progress=done.append)
    assert not np.allclose(singles[0].states[2:], singles[1].states[2:])    # the seeds do differ
    c = combine_tracks([x.states for x in singles], [x.spread for x in singles], [x.energy for x in singles])
    np.testing.assert_allclose(r.states, c.states, atol=1e-9)
    np.testing.assert_allclose(r.spread, c.spread, atol=1e-9)
    assert r.status == singles[c.reference].status
    np.testing.assert_allclose(r.joints, body.joints(r.states), atol=1e-9)
    assert r.labels["restarts"]["seeds"] == [3, 4]
    assert r.settings["restarts"] == 2 and r.settings["seed"] == 3
    # The progress runs once over the frames across both passes, never backwards.
    assert done == sorted(done) and done[-1] == len(seq.masks) - 1
