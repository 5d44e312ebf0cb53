"""The gait tracks' benchmark (pftrack.bench.gait_tracks): which trials leave the database, bad input."""

import csv

from conftest import require_cmu

from pftrack.bench import gait_tracks
from pftrack.mocap.load import find_trials


def test_every_trial_of_the_subject_leaves_the_database():
    # Against the listing itself: subject 35's trials lie in 35/ and 35/30fps/; all must be excluded.
    cmu = require_cmu()
    found = {t.trial: t for t in find_trials(cmu)}
    with open(cmu / "trials.csv", newline="") as f:
        listed = sorted(r["trial"] for r in csv.DictReader(f) if r["subject"] == "35")
    assert gait_tracks.subject_trials(found, "35") == listed
    assert any("/" in p for p in (str(found[n].amc.relative_to(cmu).parent) for n in listed))
    assert not set(gait_tracks.subject_trials(found, "07")) & set(listed)


def test_unknown_trial_is_a_one_line_error(tmp_path, capsys):
    cmu = require_cmu()
    assert gait_tracks.main(["--mocap", str(cmu), "--work", str(tmp_path), "--trials", "99_01"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "99_01" in err[0]
    assert not list(tmp_path.iterdir())                 # nothing made for a bad request


def test_tracking_errors_show_an_exchanged_track_three_ways(tmp_path):
    # A track equal to the truth but with the legs exchanged from frame 6 on: as labelled it is off,
    # with the better whole-track labelling it is still off for frames 2-5, and half its scored frames
    # count as exchanged (frames 2 on are scored: 4 of 8).
    import numpy as np

    from pftrack.pose import BONE_INDEX
    from pftrack.posesio import PoseTable, write_poses_csv
    from pftrack.track.labels import relabel

    n = 10
    a = np.zeros((n, 14))
    a[:, BONE_INDEX["l_thigh"]], a[:, BONE_INDEX["r_thigh"]] = 25.0, -25.0
    a[:, BONE_INDEX["l_shin"]], a[:, BONE_INDEX["r_shin"]] = 10.0, -30.0
    lengths = np.full(14, 20.0)
    root = np.tile([100.0, 100.0], (n, 1))
    b = a.copy()
    b[6:] = relabel(a[6:], legs=True)
    (tmp_path / "r_x").mkdir()
    (tmp_path / "t_x").mkdir()
    write_poses_csv(tmp_path / "r_x" / "truth.csv", PoseTable.from_angles(a, root, lengths, 30.0))
    write_poses_csv(tmp_path / "t_x" / "poses.csv", PoseTable.from_angles(b, root, lengths, 30.0))
    row = gait_tracks.tracking_errors(tmp_path, ["x"], "t").splitlines()[2]
    cells = [c.strip() for c in row.strip("|").split("|")]
    # Exchanged frames: 2 of the 10 joint angles off by 50 and 40 degrees -> mean (50 + 50 + 40 + 40) / 10 = 18.
    assert cells[0] == "x" and float(cells[1]) == 18.0 * 4 / 8
    assert float(cells[2]) == 18.0 * 4 / 8          # relabelling the whole track moves the error to frames 2-5
    assert cells[3] == "50.0%"
