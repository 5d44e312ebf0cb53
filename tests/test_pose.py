"""The 2D pose model: angle convention, forward kinematics, inverse, error metric."""

import numpy as np
import pytest

from pftrack.angles import angle_diff_deg, circular_mean_deg, interp_circular_deg, wrap_deg
from pftrack.pose import (BONES, JOINT_INDEX, JOINTS, angles_from_joints, forward_kinematics,
                          joint_angle_error, virtual_angle_error)


def test_names_and_order_follow_design():
    assert BONES[:10] == ("torso", "head", "l_thigh", "l_shin", "r_thigh", "r_shin",
                          "l_upper_arm", "l_forearm", "r_upper_arm", "r_forearm")
    assert BONES[10:] == ("v_l_hip", "v_r_hip", "v_l_shoulder", "v_r_shoulder")
    assert len(JOINTS) == 15 and JOINTS[0] == "root"


def test_angle_convention_hand_cases():
    # y is down. A thigh swung forward: knee ahead (+x) and below the hip -> positive.
    j = np.zeros((15, 2))
    j[JOINT_INDEX["neck"]] = (1.0, -1.0)          # torso leaning forward 45 deg (up-resting)
    j[JOINT_INDEX["head_top"]] = (1.0, -2.0)      # head straight up: 0
    j[JOINT_INDEX["l_hip"]] = (0.0, 0.5)          # virtual hip straight down: 0
    j[JOINT_INDEX["l_knee"]] = (0.5, 0.5 + 0.5 * np.sqrt(3))  # 30 deg forward of down
    j[JOINT_INDEX["l_ankle"]] = (0.5 - 1.0, 0.5 + 0.5 * np.sqrt(3))  # shin pointing back, horizontal: -90
    j[JOINT_INDEX["r_hip"]] = (0.0, 0.5)
    j[JOINT_INDEX["r_knee"]] = (0.0, 1.5)
    j[JOINT_INDEX["r_ankle"]] = (0.0, 2.5)
    for s in ("l", "r"):
        j[JOINT_INDEX[f"{s}_shoulder"]] = (0.0, -1.0)
        j[JOINT_INDEX[f"{s}_elbow"]] = (0.0, 0.0)
        j[JOINT_INDEX[f"{s}_wrist"]] = (0.0, 1.0)
    a, L, root = angles_from_joints(j)
    d = dict(zip(BONES, a))
    assert d["torso"] == pytest.approx(45.0)
    assert d["head"] == pytest.approx(0.0)
    assert d["l_thigh"] == pytest.approx(30.0)
    assert d["l_shin"] == pytest.approx(-90.0)
    assert d["v_l_hip"] == pytest.approx(0.0)
    assert d["v_l_shoulder"] == pytest.approx(0.0)
    assert L[BONES.index("torso")] == pytest.approx(np.sqrt(2))
    # A bone pointing exactly against its rest direction is +180, never -180.
    j2 = j.copy()
    j2[JOINT_INDEX["head_top"]] = (1.0, 0.0)
    a2, _, _ = angles_from_joints(j2)
    assert a2[BONES.index("head")] == 180.0


def test_fk_round_trip_many_poses():
    rng = np.random.default_rng(0)
    a = rng.uniform(-179, 179, (200, 14))
    root = rng.normal(0, 50, (200, 2))
    L = rng.uniform(5, 40, 14)
    j = forward_kinematics(a, root, L)
    assert j.shape == (200, 15, 2)
    a2, L2, r2 = angles_from_joints(j)
    assert np.abs(angle_diff_deg(a2, a)).max() < 1e-9
    assert np.allclose(L2, L) and np.allclose(r2, root)


def test_wrap_and_circular_helpers():
    assert wrap_deg(180.0) == 180.0 and wrap_deg(-180.0) == 180.0
    assert wrap_deg(190.0) == pytest.approx(-170.0)
    assert angle_diff_deg(-179.0, 179.0) == pytest.approx(2.0)
    assert circular_mean_deg([170.0, -170.0]) == pytest.approx(180.0)
    # interpolation across the wrap takes the short way
    out = interp_circular_deg([0.5], [0.0, 1.0], [[170.0], [-170.0]])
    assert abs(angle_diff_deg(out[0, 0], 180.0)) < 1e-9


def test_joint_angle_error_is_mean_over_ten_joint_angles():
    t = np.zeros((3, 14))
    p = np.zeros((3, 14))
    p[:, 0] = 10.0        # torso off by 10 in every frame
    p[:, 12] = 90.0       # a virtual angle: not counted in the joint angle error
    p[0, 2] = 359.0       # wraps to -1
    assert joint_angle_error(p, t) == pytest.approx((3 * 10.0 + 1.0) / 30)
    assert virtual_angle_error(p, t) == pytest.approx(90.0 / 4)
