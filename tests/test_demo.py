"""`pftrack demo`: the main job on the embedded default, through the job of `pftrack track`, needing nothing
outside the package."""

import json

import numpy as np

from pftrack.angles import wrap_deg
from pftrack.cli import main
from pftrack.posesio import read_poses_csv
from pftrack.render.shapes import default_shapes
from pftrack.track.initialise import swap_left_right

# The target for the demo (90 frames: 2.5-2.8 deg measured for seeds 0-2, see docs/video_tracking.md);
# this short walk is held to the same bound, up to the left/right labelling automatic initialisation
# cannot see in a binary silhouette.
MAX_ERR_DEG = 6.0


def test_demo_tracks_a_held_out_walk_as_track_does_and_reports_its_error(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--frames", "16", "--seed", "3"]) == 0
    line = capsys.readouterr().out
    assert "joint angle error" in line and "frames/s" in line
    report = json.loads((out / "report.json").read_text())
    # The body shape is held out: not one of the database's shapes.
    assert report["shape"] not in {s.name for s in default_shapes()}
    pred, truth = read_poses_csv(out / "poses.csv"), read_poses_csv(out / "truth.csv")
    assert len(pred) == len(truth) == 16 and pred.status.count("ok") + pred.status.count("relabel") + pred.status.count("reinit") >= 14
    # The reported errors are the DESIGN.md metric recomputed from the two files, over every frame
    # (frames 0 and 1 are estimates too: nothing was given).
    jae = np.abs(wrap_deg(pred.angles[:, :10] - truth.angles[:, :10])).mean()
    jae_sw = np.abs(wrap_deg(pred.angles[:, :10] - swap_left_right(truth.angles)[:, :10])).mean()
    assert abs(report["joint_angle_error_deg"] - jae) < 1e-3
    assert abs(report["joint_angle_error_left_right_swapped_deg"] - jae_sw) < 1e-3
    assert report["left_right"] == ("as the truth" if jae <= jae_sw else "swapped")
    assert abs(report["joint_angle_error_up_to_left_right_deg"] - min(jae, jae_sw)) < 1e-3
    e = np.abs(wrap_deg(pred.angles[:, :10] - truth.angles[:, :10])).mean(axis=1)
    e_sw = np.abs(wrap_deg(pred.angles[:, :10] - swap_left_right(truth.angles)[:, :10])).mean(axis=1)
    assert abs(report["frames_exchanged"] - np.mean(e_sw < e - 2.0)) < 1e-3
    assert min(jae, jae_sw) < MAX_ERR_DEG, (jae, jae_sw)
    # The same job as `pftrack track DIR/frames --out DIR` with its defaults.
    run = json.loads((out / "run.json").read_text())
    assert run["inputs"]["init"] == "auto" and run["initialisation"]["kind"] == "auto"
    assert run["inputs"]["body"] == "default" and run["job_key"]
    assert report["initialisation"] == run["initialisation"]
    for f in ("frames", "truth.csv", "meta.json", "poses.csv", "poses.json", "angles.png", "run.json",
              "summary.json"):
        assert (out / f).exists(), f
