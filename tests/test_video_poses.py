"""The tracking stage (pftrack.video.track) with the orientation: a right-to-left walk tracked as mirrored
comes back in the input's pixels and angle convention."""

from types import SimpleNamespace

import numpy as np
import pytest

from pftrack.angles import wrap_deg
from pftrack.database import build_database
from pftrack.evaluation.sequences import render_validation_sequence
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.pose import N_BONES
from pftrack.render.shapes import default_shapes, holdout_shape
from pftrack.sources import default_motions
from pftrack.track.tracker import TrackerSettings
from pftrack.video.initialise import given_start
from pftrack.video.normalise import Orientation, mirror_joints, mirror_states, orientation
from pftrack.video.track import poses_table, run_tracker

FPS, N = 15.0, 8
# Measured on this walk (30 particles x 3 layers): about 3 deg and 2 px; the bounds leave a margin.
MAX_ERR_DEG, MAX_ROOT_PX = 8.0, 6.0


def test_poses_table_maps_the_track_back_to_the_input():
    rng = np.random.default_rng(0)
    states = rng.uniform(-40, 40, (3, N_BONES + 2))
    joints = rng.uniform(0, 90, (3, 15, 2))
    res = SimpleNamespace(states=states, joints=joints, spread=None, energy=np.ones(3), status=["ok"] * 3)
    t = poses_table(res, Orientation("rtl", 100), 10.0)
    assert np.allclose(t.angles, mirror_states(states, 100)[:, :N_BONES])
    assert np.allclose(t.joints, mirror_joints(joints, 100))
    assert np.allclose(t.time_s, [0.0, 0.1, 0.2]) and t.status == ["ok"] * 3
    same = poses_table(res, Orientation("ltr", 100), 10.0)
    assert np.allclose(same.angles, states[:, :N_BONES]) and np.allclose(same.joints, joints)


@pytest.mark.parametrize("rtl", [False, True])
def test_a_walk_either_way_is_tracked_in_input_pixels(rtl):
    db = build_database(default_motions(3, 3.0, FPS, seed=0), default_shapes()[:2], fps=FPS, height_px=100)
    walk = sample_walk(load_default_gait_model(), N, FPS, np.random.default_rng([21, 1]))
    seq = render_validation_sequence(walk, holdout_shape(), FPS, height_px=100, kinds=("deformable",))
    W = seq.masks.shape[2]
    masks = [m[:, ::-1] for m in seq.masks] if rtl else list(seq.masks)
    truth = mirror_states(seq.truth, W) if rtl else seq.truth
    frame = orientation(masks)
    assert frame.direction == ("rtl" if rtl else "ltr")
    start = given_start(truth[:2], "labels.json", frame)
    done = []
    res = run_tracker(frame.masks(masks), start.states, db, seq.bodies["deformable"],
                      TrackerSettings(particles=30, layers=3), seed=0, bar=done.append)
    assert done == list(range(1, N + 1))
    t = poses_table(res, frame, FPS)
    err = np.abs(wrap_deg(t.angles[2:, :10] - truth[2:, :10])).mean()
    root = np.linalg.norm(t.root[2:] - truth[2:, N_BONES:], axis=1).max()
    assert err < MAX_ERR_DEG and root < MAX_ROOT_PX, (err, root)
