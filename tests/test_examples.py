"""Every script in examples/ runs, with small arguments, and prints or draws what it says."""

import re
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from pftrack.database import MotionDatabase
from pftrack.pose import joint_angle_error
from pftrack.posesio import read_poses_csv

from conftest import CMU_DIR, require_cmu

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(p.name for p in EXAMPLES.glob("*.py"))


def run_example(name: str, *args, cwd) -> str:
    r = subprocess.run([sys.executable, str(EXAMPLES / name), *map(str, args)], cwd=cwd,
                       capture_output=True, text=True)
    assert r.returncode == 0, f"examples/{name} {' '.join(map(str, args))} failed:\n{r.stderr}"
    return r.stdout


def test_every_example_says_what_it_shows_and_how_to_run_it():
    assert {"track_rendered.py", "build_database.py", "compare_methods.py", "render_strip.py",
            "body_model_figure.py"} <= set(SCRIPTS)
    for name in SCRIPTS:
        text = (EXAMPLES / name).read_text(encoding="utf-8")
        doc = re.match(r'"""(.*?)"""', text, flags=re.S)
        assert doc, f"examples/{name} has no module docstring"
        assert f"python examples/{name}" in doc.group(1), f"examples/{name}'s docstring shows no command"
        r = subprocess.run([sys.executable, str(EXAMPLES / name), "--help"], capture_output=True, text=True)
        assert r.returncode == 0 and r.stdout.startswith("usage:"), r.stderr


def test_track_rendered_prints_the_error_of_the_poses_it_writes(tmp_path):
    out = run_example("track_rendered.py", "--frames", 8, "--walks", 2, "--shapes", 1, "--particles", 40,
                      "--layers", 2, "--out", "poses.csv", cwd=tmp_path)
    printed = float(re.search(r"joint angle error ([0-9.]+) deg", out).group(1))
    pred, truth = read_poses_csv(tmp_path / "poses.csv"), read_poses_csv(tmp_path / "poses_truth.csv")
    assert len(pred) == len(truth) == 8 and pred.status is not None
    # The two given frames are the truth; the printed figure is the error of the written track.
    np.testing.assert_allclose(pred.angles[:2], truth.angles[:2], atol=1e-3)
    assert printed == pytest.approx(joint_angle_error(pred.angles[2:], truth.angles[2:]), abs=0.006)
    assert printed < 8.0


def test_build_database_from_a_small_mocap_folder(tmp_path):
    if (CMU_DIR / "trials.csv").is_file():
        from pftrack.mocap.amc import read_amc
        from pftrack.mocap.asf import read_asf
        from pftrack.mocap.bvh_export import write_bvh

        cmu = CMU_DIR / "07"
        folder = tmp_path / "mocap"
        folder.mkdir()
        # One AMC+ASF trial (linked, not copied) and one BVH written from another trial.
        (folder / "07.asf").symlink_to(cmu / "07.asf")
        (folder / "07_01.amc").symlink_to(cmu / "07_01.amc")
        skel = read_asf(cmu / "07.asf")
        write_bvh(folder / "07_02.bvh", skel, read_amc(cmu / "07_02.amc", skel), fps=120)
        args = ["--mocap", folder]
        # 120 fps trials of 316 and 329 frames resampled to 30 fps keep every 4th frame.
        frames = {"07_01": (316 - 1) // 4 + 1, "07_02": (329 - 1) // 4 + 1}
    else:
        # Without the CMU data: walks of the embedded gait model, 1 s at 30 fps each.
        args = ["--default", "--walks", 2, "--seconds", 1]
        frames = {"gait_000": 30, "gait_001": 30}
    out = run_example("build_database.py", *args, "--fps", 30, "--shapes", 2, "--out", "db.npz", cwd=tmp_path)
    db = MotionDatabase.load(tmp_path / "db.npz")
    assert sorted(db.motions) == sorted(frames) and db.fps == 30.0
    assert {s.motion: s.n_frames for s in db.sequences} == frames
    assert len(db) == 2 * sum(frames.values())                     # two body shapes
    assert f"{len(db)} rows" in out and all(m in out for m in frames)


def test_compare_methods_prints_both_methods_and_saves_the_plot(tmp_path):
    out = run_example("compare_methods.py", "--sequences", 1, "--frames", 4, "--walks", 2, "--shapes", 1,
                      "--particles", 20, "--layers", 1, "--max-evals", 20, "--out", "cmp.png", cwd=tmp_path)
    lines = out.splitlines()
    assert "apf JAE (deg)" in lines[0] and "optimizer JAE (deg)" in lines[0]
    row = lines[1].split()
    jae_apf, s_apf, jae_opt, s_opt = map(float, row[-4:])
    assert 0 <= jae_apf < 15 and 0 <= jae_opt < 15 and s_apf > 0 and s_opt > 0
    assert lines[2].split()[1:] == row[-4:]                      # one sequence: the mean is that row
    img = cv2.imread(str(tmp_path / "cmp.png"))
    assert img is not None and img.shape[0] > 100 and img.shape[1] > 300


def test_render_strip(tmp_path):
    cmu = require_cmu()
    run_example("render_strip.py", "--motion", cmu / "07" / "07_01.amc", "--asf", cmu / "07" / "07.asf",
                "--shapes", "m_average", "f_skirt", "--frames", 2, "--height", 60, "--out", "strip.png",
                cwd=tmp_path)
    img = cv2.imread(str(tmp_path / "strip.png"))
    # Per shape a 28 px label over one row of tiles; each tile is 2 * int(0.45 * 60) px wide plus a 2 px border.
    assert img.shape[1] == 2 * (2 * int(0.45 * 60) + 4)
    assert img.shape[0] >= 2 * (28 + 60 + 4)                    # two rows, each at least the person's height
    assert (img[:, :, 2] > img[:, :, 0] + 100).any()             # the right side's bones are drawn red


def test_body_model_figure(tmp_path):
    out = run_example("body_model_figure.py", "--frames", 0, 7, "--out", "b.png", cwd=tmp_path)
    iou = {kind: [float(x) for x in re.findall(r"frame \d+ ([0-9.]+)", line)]
           for kind, line in re.findall(r"IoU (\w+)\s*: (.*)", out)}
    # docs/body_models.md: built from frame 0, the deformable model covers that frame almost exactly
    # (0.983) and fits better than the cardboard one at other frames.
    assert iou["deformable"][0] > 0.95
    assert iou["deformable"][1] > iou["cardboard"][1]
    img = cv2.imread(str(tmp_path / "b.png"))
    assert img is not None and img.shape[0] > img.shape[1] / 4


def test_overlay_figure_draws_the_tracked_frames(tmp_path):
    """The README picture: one tile per asked frame, side by side, of the video's height or less."""
    out = tmp_path / "overlay.png"
    printed = run_example("overlay_figure.py", "--out", out, "--frames", 3, 9, cwd=tmp_path)
    img = cv2.imread(str(out))
    assert img is not None and img.shape[1] == 2 * 140 and img.shape[0] > 100, img.shape
    assert "wrote" in printed
