"""`pftrack demo`: the main job on the embedded default, needing nothing outside the package."""

import json

import numpy as np

from pftrack.angles import wrap_deg
from pftrack.cli import main
from pftrack.posesio import read_poses_csv
from pftrack.render.shapes import default_shapes


def test_demo_tracks_a_held_out_walk_and_reports_its_error(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--frames", "16", "--seed", "3"]) == 0
    line = capsys.readouterr().out
    assert "joint angle error" in line
    report = json.loads((out / "report.json").read_text())
    # The body shape is held out: not one of the database's shapes.
    assert report["shape"] not in {s.name for s in default_shapes()}
    pred, truth = read_poses_csv(out / "poses.csv"), read_poses_csv(out / "truth.csv")
    assert len(pred) == len(truth) == 16 and pred.status.count("ok") + pred.status.count("reinit") >= 14
    # The reported error is the DESIGN.md metric recomputed from the two files (after the given frames).
    jae = np.abs(wrap_deg(pred.angles[2:, :10] - truth.angles[2:, :10])).mean()
    assert abs(report["joint_angle_error_deg"] - jae) < 1e-3
    assert jae < 8.0
    for f in ("frames", "body.json", "database.npz", "run.json", "meta.json"):
        assert (out / f).exists(), f
