"""Side-view angles of real CMU trials have the walking cycle's known shape."""

import cv2
import numpy as np
import pytest

from pftrack.angles import angle_diff_deg
from pftrack.mocap.amc import read_amc
from pftrack.mocap.asf import read_asf
from pftrack.mocap.bvh_export import write_bvh
from pftrack.mocap.load import find_trials, load_motion
from pftrack.motion3d import resample
from pftrack.pose import BONES
from pftrack.render.renderer import render_sequence
from pftrack.render.shapes import get_shape
from pftrack.sideview import side_motion, to_camera, walking_speed

from conftest import require_cmu

B = {b: i for i, b in enumerate(BONES)}


@pytest.fixture(scope="module")
def sides():
    cmu = require_cmu()
    out = {}
    for t in find_trials(cmu):
        out[t.trial] = side_motion(to_camera(load_motion(t.amc, asf=t.asf, fps=t.fps)))
    return out


def test_every_trial_walks_toward_plus_x_at_walking_speed(sides):
    for name, s in sides.items():
        assert 0.9 <= walking_speed(s) <= 1.7, name
        assert (np.diff(s.root[:, 0]) > -0.01 * 120 / s.fps).all(), name


def test_knee_flexion_peaks_in_swing_within_55_to_80_degrees(sides):
    for name, s in sides.items():
        for side in ("l", "r"):
            flex = angle_diff_deg(s.angles[:, B[f"{side}_thigh"]], s.angles[:, B[f"{side}_shin"]])
            # Flexion is thigh minus shin: the shin trails the thigh when the knee bends.
            assert 55 <= flex.max() <= 80, (name, side, flex.max())
            assert flex.min() > -15, (name, side, flex.min())


def test_thighs_swing_in_antiphase_with_walking_ranges(sides):
    for name, s in sides.items():
        l, r = s.angles[:, B["l_thigh"]], s.angles[:, B["r_thigh"]]
        assert np.corrcoef(l, r)[0, 1] < -0.6, name
        for a in (l, r):
            assert 30 <= a.max() - a.min() <= 95, (name, a.max() - a.min())
        # Upright walking: the torso leans a little, the virtual hip bones point down.
        assert np.abs(s.angles[:, B["torso"]]).mean() < 20, name
        assert np.abs(s.angles[:, B["v_l_hip"]]).max() < 90, name


def test_bvh_and_asf_amc_give_the_same_side_view_angles(tmp_path):
    cmu = require_cmu()
    asf, amc = cmu / "07" / "07.asf", cmu / "07" / "07_01.amc"
    skel = read_asf(asf)
    write_bvh(tmp_path / "07_01.bvh", skel, read_amc(amc, skel), fps=120.0)
    a = side_motion(to_camera(load_motion(amc, asf=asf)))
    b = side_motion(to_camera(load_motion(tmp_path / "07_01.bvh")))
    assert a.n_frames == b.n_frames
    assert np.abs(angle_diff_deg(a.angles, b.angles)).max() < 1e-5
    assert np.abs(a.root - b.root).max() < 1e-6


def test_real_trial_renders_one_person_per_frame():
    cmu = require_cmu()
    cam = resample(to_camera(load_motion(cmu / "35" / "35_01.amc", asf=cmu / "35" / "35.asf")), 30.0)
    for name in ("m_average", "f_skirt", "f_slim"):
        r = render_sequence(cam, get_shape(name), height_px=120)
        for k, m in enumerate(r.masks):
            n, _ = cv2.connectedComponents(m, connectivity=8)
            assert n == 2, (name, k, n - 1)
            x, y = np.round(r.joints2d[k, 0]).astype(int)
            assert m[y, x] == 255
