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
