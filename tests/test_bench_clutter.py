"""The cluttered-scene benchmark's own logic (pftrack.bench.clutter): scoring, the figure, the aligned writer."""

import cv2
import numpy as np
import pytest

from pftrack.bench import clutter
from pftrack.errors import PftrackError
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.pose import angles_from_joints
from pftrack.posesio import PoseTable, write_poses_csv
from pftrack.render.renderer import render_sequence
from pftrack.render.shapes import holdout_shape
from pftrack.track.labels import relabel

N = 6


@pytest.fixture(scope="module")
def render():
    walk = sample_walk(load_default_gait_model(), N, 30.0, np.random.default_rng([9, 1]))
    return render_sequence(walk, holdout_shape(), height_px=80)


def _write_track(out, angles, joints, status):
    out.mkdir(parents=True, exist_ok=True)
    write_poses_csv(out / "poses.csv", PoseTable(frame=np.arange(N), time_s=np.arange(N) / 30.0, angles=angles,
                                                 joints=joints, spread=np.zeros((N, 16)), energy=np.ones(N),
                                                 status=status))


def _case(tmp_path, render):
    case = tmp_path / "s0"
    case.mkdir()
    joints = render.joints2d[:, :15]
    np.savez_compressed(case / "truth.npz", masks=render.masks, joints=joints)
    return case, joints, angles_from_joints(joints)[0]


def test_score_counts_statuses_and_takes_the_better_labelling(tmp_path, render):
    case, joints, angles = _case(tmp_path, render)
    status = ["ok", "ok", "coast", "lost", "reinit", "relabel"]
    _write_track(tmp_path / "exact", angles, joints, status)
    r = clutter.score(case, tmp_path / "exact")
    assert (r["frames"], r["lost"], r["reinit"], r["coast"]) == (6, 1, 1, 1)
    assert r["lost_or_reinit"] == pytest.approx(2 / 6)
    assert r["jae_deg"] == pytest.approx(0.0, abs=1e-3) and r["best_labelling_deg"] == pytest.approx(0.0, abs=1e-3)
    assert r["frames_exchanged"] == 0.0
    # The whole track with left and right exchanged: wrong as labelled, exact with the other labelling.
    _write_track(tmp_path / "swapped", relabel(angles, legs=True, arms=True), joints, ["ok"] * N)
    r = clutter.score(case, tmp_path / "swapped")
    assert r["jae_deg"] > 2.0 and r["best_labelling_deg"] == pytest.approx(0.0, abs=1e-3)
    # A walker's left and right limbs are apart in most frames: those count as exchanged.
    assert r["frames_exchanged"] > 0.5


def test_figure_puts_overlay_frames_above_their_masks(tmp_path, render):
    _, joints, angles = _case(tmp_path, render)
    out = tmp_path / "out"
    _write_track(out, angles, joints, ["ok"] * N)
    (out / "overlay").mkdir()
    (out / "masks").mkdir()
    for k in range(N):
        m = (render.masks[k] > 0).astype(np.uint8) * 255
        assert cv2.imwrite(str(out / "overlay" / f"{k:06d}.png"), cv2.cvtColor(m, cv2.COLOR_GRAY2BGR))
        assert cv2.imwrite(str(out / "masks" / f"{k:06d}.png"), m)
    png = tmp_path / "fig.png"
    clutter.figure(out, [1, 4], png, height=60)
    img = cv2.imread(str(png), cv2.IMREAD_COLOR)
    assert img.shape[0] == 120                                 # the overlay row above the mask row
    left = img[60:, : (img.shape[1] - 4) // 2]                 # the first tile's mask: the person is in it
    assert (left > 127).any()
    clutter.figure(out, [2], tmp_path / "skel.png", height=60, skeleton_on_mask=True)
    skel = cv2.imread(str(tmp_path / "skel.png"), cv2.IMREAD_COLOR)[:60]
    assert (np.ptp(skel.astype(int), axis=2) > 60).any()       # coloured bones on the grey mask
    with pytest.raises(PftrackError, match="--overlay png --save-masks"):
        clutter.figure(out, [N + 3], png)


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert clutter.main(["figure", str(tmp_path / "none"), "--frames", "1", "--png", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pftrack.bench.clutter:") and "\n" not in err


def test_aligned_writer_gives_dataset_style_masks(tmp_path):
    clutter.write_aligned(tmp_path / "al", size=64, n_frames=5)
    files = sorted((tmp_path / "al").glob("*.png"))
    assert len(files) == 5
    for f in files:
        m = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) > 127
        assert m.shape == (64, 64) and m[0].any() and m[-1].any()          # top and bottom rows touched
        assert abs(np.nonzero(m)[1].mean() - 31.5) <= 1.0                  # centred on the column centroid
