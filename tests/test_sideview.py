"""Side view: walking direction, the right-side camera, projection and resampling."""

import numpy as np
import pytest

from pftrack.angles import angle_diff_deg
from pftrack.errors import PftrackError
from pftrack.motion3d import RENDER_JOINT_INDEX as J, resample, segment_lengths
from pftrack.pose import BONES
from pftrack.sideview import (resample_side, side_motion, to_camera, walking_direction,
                              walking_speed)

from pftrack.synthetic import synthetic_walk


@pytest.mark.parametrize("heading", [0.0, 37.0, 163.0, -100.0])
def test_walking_direction_and_camera(heading):
    m = synthetic_walk(n_frames=240, fps=60.0, heading_deg=heading)
    d = walking_direction(m)
    h = np.deg2rad(heading)
    assert np.allclose(d, [np.cos(h), 0, np.sin(h)], atol=2e-3)
    cam = to_camera(m)
    # Every motion walks toward +x in the camera frame, and the right side is near (Z > 0).
    root = cam.joint("root")
    assert root[-1, 0] - root[0, 0] > 1.0
    assert (cam.joint("r_hip")[:, 2] > cam.joint("l_hip")[:, 2]).all()
    assert cam.positions[..., 1].min() == pytest.approx(0.0)


def test_side_angles_do_not_depend_on_heading():
    a = side_motion(to_camera(synthetic_walk(heading_deg=0.0)))
    b = side_motion(to_camera(synthetic_walk(heading_deg=123.0)))
    assert np.abs(angle_diff_deg(a.angles, b.angles)).max() < 1e-6
    assert walking_speed(a) == pytest.approx(1.3, rel=1e-3)


def test_side_angles_match_hand_computed_thigh():
    cam = to_camera(synthetic_walk())
    s = side_motion(cam)
    hip, knee = cam.joint("l_hip"), cam.joint("l_knee")
    dx, dy = knee[:, 0] - hip[:, 0], -(knee[:, 1] - hip[:, 1])  # image y is down
    assert np.allclose(s.angles[:, BONES.index("l_thigh")], np.degrees(np.arctan2(dx, dy)))


def test_resample_3d_keeps_bone_lengths_and_duration():
    m = to_camera(synthetic_walk(n_frames=121, fps=120.0))
    r = resample(m, 30.0)
    assert r.n_frames == 31 and r.fps == 30.0
    L = segment_lengths(r)
    assert np.allclose(L, np.median(segment_lengths(m), axis=0), atol=1e-9)
    # Every 4th frame of the original is reproduced (up to the median-length rebuild).
    assert np.allclose(r.positions[:, J["root"]], m.positions[::4, J["root"]])
    assert np.abs(r.positions - m.positions[::4]).max() < 1e-3


def test_resample_side_interpolates_on_the_circle():
    s = side_motion(to_camera(synthetic_walk(n_frames=3, fps=1.0)))
    s.angles = np.array([[170.0] * 14, [-170.0] * 14, [-150.0] * 14])
    r = resample_side(s, 2.0)
    assert r.n_frames == 5
    assert np.allclose(np.abs(r.angles[1]), 180.0)
    assert np.allclose(r.angles[3], -160.0)


def test_standing_still_has_no_direction():
    m = synthetic_walk(speed=0.0)
    with pytest.raises(PftrackError, match="walking direction"):
        walking_direction(m)
