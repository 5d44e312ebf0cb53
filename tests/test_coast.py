"""Coasting through frames whose silhouette lost a limb (issue 14, item 3).

A gait-model walk (its own seed, the held-out body shape, neither in the database) is
rendered with its part masks; in a few frames mid-walk the pixels that only the right leg
covers are erased from the silhouette, as clutter of the trousers' colour does to a
segmentation. The tracker must coast through those frames on its motion model (status
``coast``) and resume within a few degrees of the track of the intact silhouettes, with the
left/right labels kept.
"""

import numpy as np
import pytest
from conftest import gait_model_case

from pftrack.errors import PftrackError
from pftrack.evaluation.metrics import per_frame_joint_error
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.pose import BONE_INDEX
from pftrack.render.renderer import render_sequence
from pftrack.render.shapes import holdout_shape
from pftrack.track.initialise import swap_left_right
from pftrack.track.tracker import Tracker, TrackerSettings, _incomplete

FPS = 30.0
N_FRAMES = 40
WALK_SEED = [4, 2]
ERASED = [18, 19, 20]
R_LEG = [BONE_INDEX["r_thigh"], BONE_INDEX["r_shin"]]


def _wrapped(a):
    return np.abs((np.asarray(a) + 180.0) % 360.0 - 180.0)


@pytest.fixture(scope="module")
def case():
    db, seq = gait_model_case(N_FRAMES, FPS, WALK_SEED)
    walk = sample_walk(load_default_gait_model(), N_FRAMES, FPS, np.random.default_rng(WALK_SEED))
    r = render_sequence(walk, holdout_shape(), height_px=200, parts=True)
    assert np.array_equal(r.masks > 0, seq.masks > 0)           # the same render, now with its parts
    others = np.zeros(r.masks.shape, bool)
    for part, pm in r.part_masks.items():
        if part != "r_leg":
            others |= pm > 0
    only_leg = (r.part_masks["r_leg"] > 0) & ~others
    return db, seq, only_leg


def _erase(seq, only_leg, frames):
    masks = seq.masks.copy()
    for t in frames:
        masks[t][only_leg[t]] = 0
    return masks


def _track(case, masks, **settings):
    db, seq, _ = case
    tr = Tracker(db, seq.bodies["deformable"], TrackerSettings(**settings), seed=0)
    return tr.track(iter(masks), seq.truth[:2])


@pytest.fixture(scope="module")
def clean(case):
    return _track(case, case[1].masks)


@pytest.fixture(scope="module")
def coasted(case):
    _, seq, only_leg = case
    return _track(case, _erase(seq, only_leg, ERASED))


def test_the_erased_frames_lost_a_fifth_of_the_silhouette(case):
    # The damage the test relies on: the right leg's own pixels are about a fifth of the person,
    # so the silhouette is well under the running level while an intact walk never is.
    _, seq, only_leg = case
    area = (seq.masks > 0).reshape(N_FRAMES, -1).sum(1).astype(float)
    lost = np.array([only_leg[t].sum() for t in ERASED]) / area[ERASED]
    assert np.all((lost > 0.15) & (lost < 0.3))


def test_intact_silhouettes_are_never_coasted(clean):
    assert "coast" not in clean.status
    assert set(clean.status) <= {"ok", "relabel"}


def test_frames_with_a_leg_erased_are_coasted(coasted):
    assert [coasted.status[t] for t in ERASED] == ["coast"] * len(ERASED)
    others = [s for t, s in enumerate(coasted.status) if t not in ERASED]
    assert "coast" not in others and "lost" not in others and "reinit" not in others


def test_coasting_resumes_near_the_clean_track_with_the_labels_kept(case, clean, coasted):
    _, seq, _ = case
    after = slice(ERASED[-1] + 1, None)
    e = per_frame_joint_error(coasted.states[after], seq.truth[after])
    e_clean = per_frame_joint_error(clean.states[after], seq.truth[after])
    e_swapped = per_frame_joint_error(coasted.states[after], swap_left_right(seq.truth)[after])
    assert np.mean(e) < np.mean(e_clean) + 2.0
    assert np.mean(e_swapped < e - 2.0) == 0.0                  # no frame closer to the exchanged labels
    # Through the erased frames the right leg follows the motion: within 10 degrees of the truth.
    leg = _wrapped(coasted.states[ERASED][:, R_LEG] - seq.truth[ERASED][:, R_LEG])
    assert leg.mean() < 10.0


def test_incomplete_silhouettes_are_coasted_while_they_last(case):
    # A run of incomplete silhouettes (clutter over the legs for a second) is coasted throughout by
    # default: re-initialising from a fragment would fit the fragment.
    _, seq, only_leg = case
    long_run = list(range(18, 26))
    res = _track(case, _erase(seq, only_leg, long_run))
    assert [res.status[t] for t in long_run] == ["coast"] * len(long_run)
    leg = _wrapped(res.states[long_run][:, R_LEG] - seq.truth[long_run][:, R_LEG])
    assert leg.mean() < 10.0


def _longest_coast(status) -> int:
    longest = run = 0
    for s in status:
        run = run + 1 if s == "coast" else 0
        longest = max(longest, run)
    return longest


def test_coasting_is_limited_to_its_budgets_in_a_row(case):
    # "In a row": the frame after a spent budget is searched (here re-initialised); a frame
    # still incomplete after that may start a new run, never a longer one.
    _, seq, only_leg = case
    long_run = list(range(18, 26))
    res = _track(case, _erase(seq, only_leg, long_run), coast_frames=3, coast_incomplete_frames=5)
    assert [res.status[t] for t in long_run[:5]] == ["coast"] * 5
    assert res.status[long_run[5]] != "coast" and _longest_coast(res.status) == 5
    res = _track(case, _erase(seq, only_leg, long_run), coast_frames=3, coast_incomplete_frames=0)
    assert [res.status[t] for t in long_run[:3]] == ["coast"] * 3          # never less than coast_frames
    assert res.status[long_run[3]] != "coast" and _longest_coast(res.status) == 3


def test_coasting_off_marks_no_frame_coast(case):
    _, seq, only_leg = case
    res = _track(case, _erase(seq, only_leg, ERASED), coast_frames=0, coast_incomplete_frames=0)
    assert "coast" not in res.status


def test_incomplete_compares_with_the_median_of_the_good_frames():
    sizes = [(1000.0, 100.0), (1100.0, 101.0), (900.0, 99.0)]     # median (1000, 100)
    assert not _incomplete((1000.0, 100.0), sizes, 0.8, 0.85)
    assert _incomplete((790.0, 100.0), sizes, 0.8, 0.85)
    assert not _incomplete((810.0, 100.0), sizes, 0.8, 0.85)
    assert _incomplete((1000.0, 84.0), sizes, 0.8, 0.85)
    assert not _incomplete((10.0, 1.0), sizes[:2], 0.8, 0.85)     # fewer than 3 good frames: no level yet


@pytest.mark.parametrize("bad", [{"coast_frames": -1}, {"coast_incomplete_frames": -2}, {"coast_gain": 0.5},
                                 {"coast_area": 1.5}, {"coast_height": -0.1}])
def test_bad_coast_settings_are_refused(bad):
    with pytest.raises(PftrackError, match="coast"):
        TrackerSettings(**bad)


if __name__ == "__main__":
    # The figures of docs/video_tracking.md, "Coasting": `python tests/test_coast.py [--sizes]` (one track per gain).
    import sys

    from pftrack.track.tracker import mask_size

    c = case.__wrapped__() if hasattr(case, "__wrapped__") else case._get_wrapped_function()()
    _, seq, only_leg = c
    damaged = _erase(seq, only_leg, ERASED)
    body = seq.bodies["deformable"]
    area = (seq.masks > 0).reshape(N_FRAMES, -1).sum(1)
    ratio = np.array([mask_size(seq.masks[t] > 0, body, seq.truth[t])[0] for t in range(N_FRAMES)])
    erased = [mask_size(damaged[t] > 0, body, seq.truth[t])[0] for t in ERASED]
    print(f"area over its median, intact: {(area / np.median(area)).min():.2f} to {(area / np.median(area)).max():.2f};"
          f" over the model's at the true pose: intact {ratio.min():.3f} to {ratio.max():.3f}, erased frames "
          f"{min(erased):.3f} to {max(erased):.3f}")
    if "--sizes" in sys.argv:
        sys.exit(0)
    clean_e = per_frame_joint_error(_track(c, seq.masks).states, seq.truth)
    print(f"intact masks: error {clean_e[2:].mean():.2f} deg, after frame {ERASED[-1]} "
          f"{clean_e[ERASED[-1] + 1:].mean():.2f} deg")
    for gain in (0.0, 4.0, 16.0, 100.0, 1000.0):
        res = _track(c, damaged, **({"coast_frames": 0, "coast_incomplete_frames": 0} if gain == 0
                                    else {"coast_gain": gain}))
        e = per_frame_joint_error(res.states, seq.truth)
        leg = _wrapped(res.states[ERASED][:, R_LEG] - seq.truth[ERASED][:, R_LEG]).max(axis=0)
        print(f"coast_gain {gain:g}{' (coasting off)' if gain == 0 else ''}: statuses "
              f"{[res.status[t] for t in ERASED]}, error in the erased frames {np.round(e[ERASED], 1).tolist()} "
              f"deg, right thigh / shin at most {leg[0]:.1f} / {leg[1]:.1f} deg off, after "
              f"{e[ERASED[-1] + 1:].mean():.2f} deg, all {e[2:].mean():.2f} deg")
