"""The outputs stage (pftrack.video.outputs, pftrack.video.overlay): the files of a tracked input."""

import json

import cv2
import numpy as np
import pytest

from pftrack.evaluation.sequences import render_validation_sequence
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.io.sources import open_source
from pftrack.posesio import PoseTable, read_poses_csv
from pftrack.render.shapes import holdout_shape
from pftrack.video.options import TrackOptions
from pftrack.video.outputs import POSES_JSON_META, saving_masks, write_outputs
from pftrack.video.overlay import draw_skeleton

FPS, N = 25.0, 40


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    d = tmp_path_factory.mktemp("outputs")
    w = sample_walk(load_default_gait_model(), N, FPS, np.random.default_rng([4, 1]))
    seq = render_validation_sequence(w, holdout_shape(), FPS, height_px=100, kinds=())
    (d / "frames").mkdir()
    for k, m in enumerate(seq.masks):
        assert cv2.imwrite(str(d / "frames" / f"{k:03d}.png"), m * 255)
    status = ["ok"] * N
    status[7] = "lost"
    table = PoseTable(np.arange(N), np.arange(N) / FPS, seq.truth[:, :14], seq.joints,
                      energy=np.linspace(1, 2, N), status=status)
    return d, seq, table


def new_run():
    return {**{k: {"k": k} for k in POSES_JSON_META}, "fps": FPS,
            "outputs": ["poses.csv", "poses.json", "angles.png", "run.json"]}


def test_poses_files_hold_the_track_and_every_output_is_listed(walk, tmp_path):
    d, seq, table = walk
    run = new_run()
    said = []
    write_outputs(tmp_path, "w", table, run, open_source(d / "frames"), TrackOptions(overlay="png", save_masks=True),
                  contours=None, warn=said.append)
    back = read_poses_csv(tmp_path / "poses.csv")
    assert np.allclose(back.angles, table.angles, atol=1e-3) and back.status == table.status
    doc = json.loads((tmp_path / "poses.json").read_text())
    assert len(doc["frames"]) == N and set(doc["meta"]) == set(POSES_JSON_META)
    assert doc["frames"][7]["status"] == "lost"
    assert cv2.imread(str(tmp_path / "angles.png")) is not None
    overlays = sorted((tmp_path / "overlay").iterdir())
    assert len(overlays) == N and cv2.imread(str(overlays[0])).shape[:2] == seq.masks.shape[1:]
    out = run["outputs"]
    assert out[:5] == ["poses.csv", "poses.json", "angles.png", "masks/", "overlay/"] and out[-1] == "run.json"
    for f in out:
        if f not in ("masks/", "run.json"):               # masks/ is written while tracking, run.json last
            assert (tmp_path / f.rstrip("/")).exists(), f
    assert said == [] or all("gait analysis" in s for s in said)


def test_an_mp4_overlay_and_no_overlay(walk, tmp_path):
    d, _, table = walk
    run = new_run()
    write_outputs(tmp_path / "a", "w", table, run, open_source(d / "frames"), TrackOptions(overlay="mp4"))
    assert "overlay.mp4" in run["outputs"] and len(open_source(tmp_path / "a" / "overlay.mp4")) == N
    run = new_run()
    write_outputs(tmp_path / "b", "w", table, run, open_source(d / "frames"), TrackOptions())
    assert not any(f.startswith("overlay") for f in run["outputs"]) and not (tmp_path / "b" / "overlay").exists()


def test_saving_masks_passes_them_through(tmp_path):
    masks = [np.eye(8, dtype=np.uint8), np.ones((8, 8), np.uint8)]
    got = list(saving_masks(masks, tmp_path))
    assert all(g is m for g, m in zip(got, masks))
    assert np.array_equal(cv2.imread(str(tmp_path / "000000.png"), cv2.IMREAD_GRAYSCALE), masks[0] * 255)


def test_draw_skeleton_draws_only_a_known_pose(walk):
    _, seq, _ = walk
    img = seq.masks[0] * 255
    drawn = draw_skeleton(img, seq.joints[0])
    assert drawn.shape == img.shape + (3,)
    # The bones are coloured (the silhouette and background are grey): left red, right blue.
    assert (drawn[..., 2] > drawn[..., 0] + 100).any() and (drawn[..., 0] > drawn[..., 2] + 100).any()
    unknown = seq.joints[0].copy()
    unknown[3] = np.nan
    assert np.array_equal(draw_skeleton(img, unknown), cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
