"""Automatic initialisation (`--init auto`, the default of `pftrack track`) and the canonical-height scaling.

Rendered gait-model walks with the held-out body shape, a small database of other
gait-model walks at 15 fps. A binary side-view silhouette of a left/right-symmetric body
is the same with the subject's left and right swapped, so on those the poses are checked
up to that swap; a body with one thick leg (the silhouettes then show which leg is which)
checks that the scoring picks the right assignment when the frames tell.
"""

import dataclasses
import json
import cv2
import numpy as np
import pytest

from pftrack.cli import main
from pftrack.database import build_database
from pftrack.errors import PftrackError
from pftrack.evaluation.metrics import per_frame_joint_error
from pftrack.evaluation.sequences import render_validation_sequence
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.likelihood import rasterize
from pftrack.pose import BONES, JOINTS, angles_from_joints, forward_kinematics
from pftrack.posesio import read_poses_csv
from pftrack.render.shapes import default_shapes, holdout_shape
from pftrack.sources import default_motions
from pftrack.track.initialise import auto_init, swap_left_right
from pftrack.videotrack import default_body, mirror_joints, silhouette_height

FPS = 15.0
SEEDS = (10, 11, 12)
# Measured on these walks (seeds 10-13 and, with 10 frames, 10-17; 8 walks x 3 shapes at 15 fps, K = 4
# frames scored): frames 0-1 joint angle error up to the left/right swap 2.5-4.7 deg, root error at most
# 2.4 px at 150 px; the plain silhouettes chose the subject's own labels for 2 of seeds 10-13 (chance).
# With one leg twice as thick: 1.6-4.1 deg against the truth, 9.6-28 deg against the swapped truth.
MAX_INIT_ERR_DEG = 7.0
MAX_ROOT_FRAC = 0.03
# Measured for the end-to-end tracks below (16 frames, 120 particles x 4 layers, seed 11): 4.2 and 4.3 deg
# up to the swap (both came out swapped: 19 deg against the truth as labelled), largest root error 1.8 and
# 1.5 % of the silhouette height, mean joint error 1.7 % of it, at 120 and 300 px.
MAX_TRACK_ERR_DEG = 7.0
MAX_TRACK_ROOT_FRAC = 0.04


def jae(pred, truth) -> float:
    """DESIGN.md joint angle error of (F, >=10) angles."""
    return float(np.nanmean(per_frame_joint_error(pred, truth)))


def up_to_swap(pred, truth) -> tuple[float, float]:
    """(error, error against the truth with left and right swapped)."""
    return jae(pred, truth), jae(pred, swap_left_right(np.asarray(truth)[:, :14]))


@pytest.fixture(scope="module")
def db():
    return build_database(default_motions(8, 3.0, FPS, seed=0), default_shapes()[:3], fps=FPS)


def walk_seq(seed, n=8, height=150.0):
    walk = sample_walk(load_default_gait_model(), n, FPS, np.random.default_rng([seed, 1]))
    return render_validation_sequence(walk, holdout_shape(), FPS, height_px=height, kinds=())


# -- the left/right swap ---------------------------------------------------------------------------

def test_swap_relabels_the_same_joints():
    """Swapping the angles of a body with equal left and right lengths gives the same joints relabelled."""
    rng = np.random.default_rng(0)
    s = np.concatenate([rng.uniform(-40, 40, (5, 14)), rng.uniform(0, 100, (5, 2))], axis=1)
    np.testing.assert_array_equal(swap_left_right(swap_left_right(s)), s)
    assert swap_left_right(s)[0, BONES.index("r_shin")] == s[0, BONES.index("l_shin")]
    lengths = np.array([30, 12, 25, 24, 25, 24, 16, 14, 16, 14, 3, 3, 28, 28], float)
    j = forward_kinematics(s[:, :14], s[:, 14:], lengths)
    js = forward_kinematics(swap_left_right(s)[:, :14], s[:, 14:], lengths)
    perm = [JOINTS.index(n.replace("l_", "#").replace("r_", "l_").replace("#", "r_")) for n in JOINTS]
    np.testing.assert_allclose(js, j[:, perm], atol=1e-9)


# -- auto_init on rendered walks --------------------------------------------------------------------

@pytest.mark.parametrize("seed", SEEDS)
def test_auto_init_recovers_the_first_poses_up_to_left_right(db, seed):
    seq = walk_seq(seed)
    body = default_body(silhouette_height(seq.masks[0]), fps=FPS)
    r = auto_init(seq.masks, db, body, seed=0)
    assert r.states.shape == (2, 16) and r.frames_used == 4 and r.candidates == 2 * 40
    err, err_sw = up_to_swap(r.states, seq.truth[:2])
    # One assignment for both frames (temporal consistency): frame by frame the closer of truth and
    # swapped truth is the same one.
    per = [up_to_swap(r.states[t:t + 1], seq.truth[t:t + 1]) for t in range(2)]
    assert (per[0][0] < per[0][1]) == (per[1][0] < per[1][1]), per
    assert min(err, err_sw) < MAX_INIT_ERR_DEG, (err, err_sw)
    height = silhouette_height(seq.masks[0])
    assert np.hypot(*(r.states[:, 14:] - seq.truth[:2, 14:]).T).max() < MAX_ROOT_FRAC * height
    rec = r.record()
    assert rec["kind"] == "auto" and db.sequences[db.seq[rec["database_row"]]].name == rec["database_sequence"]
    assert json.loads(json.dumps(rec)) == rec


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_auto_init_picks_the_leg_assignment_the_silhouettes_show(db, seed):
    """With the left leg twice as thick the swapped assignment draws another silhouette: it must lose."""
    seq = walk_seq(seed)
    body = default_body(silhouette_height(seq.masks[0]), fps=FPS)
    local = body.local.copy()
    local[1, :, :, 1] *= 2.0                                  # PARTS[1] = l_leg, its perpendicular extent
    asym = dataclasses.replace(body, local=local)
    masks = np.stack([rasterize(asym.pose(x[None])[0], seq.masks.shape[1:]) for x in seq.truth])
    r = auto_init(masks, db, asym, seed=0)
    err, err_sw = up_to_swap(r.states, seq.truth[:2])
    assert err < MAX_INIT_ERR_DEG and err_sw > err + 5.0, (err, err_sw)
    assert r.swap_margin > 5.0


def test_auto_init_is_deterministic_and_refuses_an_empty_first_frame(db):
    seq = walk_seq(SEEDS[0])
    body = default_body(silhouette_height(seq.masks[0]), fps=FPS)
    a = auto_init(seq.masks, db, body, seed=3)
    b = auto_init(seq.masks, db, body, seed=3)
    np.testing.assert_array_equal(a.states, b.states)
    masks = seq.masks.copy()
    masks[1] = 0
    with pytest.raises(PftrackError, match="frame 1 shows no silhouette"):
        auto_init(masks, db, body)


# -- pftrack track end to end: default --init auto, input pixels at 120 and 300 px, mirrored -------------

def write_frames(d, masks, pad=20):
    d.mkdir(parents=True)
    for k, m in enumerate(masks):
        cv2.imwrite(str(d / f"f{k:03d}.png"), np.pad(m, pad) * 255)


@pytest.fixture(scope="module")
def db_file(db, tmp_path_factory):
    p = tmp_path_factory.mktemp("autoinit_db") / "db.npz"
    db.save(p)
    return p


@pytest.mark.parametrize("height,rtl", [(120.0, False), (300.0, True)])
def test_track_default_auto_init_in_input_pixels(db_file, tmp_path, capsys, height, rtl):
    """Poses come back in the input frame's pixels whatever the person's size (the likelihood works at a
    canonical 100 px inside), from the automatic initialisation, for either walking direction."""
    n, pad = 16, 20
    seq = walk_seq(SEEDS[1], n=n, height=height)
    masks = (seq.masks > 0).astype(np.uint8)
    joints = seq.joints + pad
    W = masks.shape[2] + 2 * pad
    if rtl:
        masks, joints = masks[:, :, ::-1], mirror_joints(joints, W)
    write_frames(tmp_path / "frames", masks, pad)
    out = tmp_path / "out"
    code = main(["--quiet", "track", str(tmp_path / "frames"), "--out", str(out), "--db", str(db_file),
                 "--particles", "120", "--layers", "4"])
    assert code == 0, capsys.readouterr().err
    rec = json.loads((out / "run.json").read_text())
    assert rec["inputs"]["init"] == "auto" and rec["initialisation"]["kind"] == "auto"
    assert rec["mirrored"] == rtl and rec["initialisation"]["database_sequence"]
    t = read_poses_csv(out / "poses.csv")
    truth_angles = angles_from_joints(joints)[0]
    err, err_sw = up_to_swap(t.angles, truth_angles)
    assert min(err, err_sw) < MAX_TRACK_ERR_DEG, (err, err_sw)
    h = silhouette_height(masks[0])
    assert np.hypot(*(t.root - joints[:, 0]).T).max() < MAX_TRACK_ROOT_FRAC * h
    # The whole skeleton in input pixels: every joint near the true one (or its swapped label).
    perm = [JOINTS.index(s.replace("l_", "#").replace("r_", "l_").replace("#", "r_")) for s in JOINTS]
    d = min(np.hypot(*(t.joints - joints).T).mean(), np.hypot(*(t.joints - joints[:, perm]).T).mean())
    assert d < 0.04 * h, d


def test_track_without_a_person_in_frame_0_says_so(db_file, tmp_path, capsys):
    seq = walk_seq(SEEDS[0])
    masks = (seq.masks > 0).astype(np.uint8)
    masks[0] = 0
    write_frames(tmp_path / "frames", masks)
    code = main(["track", str(tmp_path / "frames"), "--out", str(tmp_path / "out"), "--db", str(db_file)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "frame 0" in lines[0] and "no silhouette" in lines[0], lines
    assert not (tmp_path / "out" / "poses.csv").exists()
