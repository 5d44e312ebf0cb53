"""poses.csv: the one pose format, written and read back, with clear errors."""

import numpy as np
import pytest

from pftrack.errors import ParseError
from pftrack.posesio import BASE_COLUMNS, PoseTable, read_poses_csv, write_poses_csv


def _table(n=5, tracker=False):
    rng = np.random.default_rng(1)
    kw = {}
    if tracker:
        kw = dict(spread=rng.uniform(0, 3, (n, 16)), energy=rng.uniform(0, 9, n),
                  status=["ok"] * (n - 1) + ["lost"])
    return PoseTable.from_angles(rng.uniform(-90, 90, (n, 14)), rng.uniform(0, 300, (n, 2)),
                                 rng.uniform(10, 40, 14), fps=30, **kw)


def test_round_trip_truth_and_tracker(tmp_path):
    for tracker in (False, True):
        t = _table(tracker=tracker)
        write_poses_csv(tmp_path / "p.csv", t)
        header = (tmp_path / "p.csv").read_text().splitlines()[0].split(",")
        assert header[:len(BASE_COLUMNS)] == BASE_COLUMNS
        assert header[2] == "torso_deg" and header[16] == "root_x"
        r = read_poses_csv(tmp_path / "p.csv")
        assert np.allclose(r.angles, t.angles, rtol=1e-5, atol=1e-4)
        assert np.allclose(r.joints, t.joints, rtol=1e-5, atol=1e-3)
        assert (r.frame == t.frame).all()
        if tracker:
            assert r.status == t.status and np.allclose(r.energy, t.energy, rtol=1e-5)


def test_unknown_values_are_empty_cells(tmp_path):
    t = _table()
    t.angles[2, 3] = np.nan
    write_poses_csv(tmp_path / "p.csv", t)
    line = (tmp_path / "p.csv").read_text().splitlines()[3]
    assert ",," in line and "nan" not in line.lower()
    assert np.isnan(read_poses_csv(tmp_path / "p.csv").angles[2, 3])


@pytest.mark.parametrize("mutate, msg, line", [
    (lambda L: [L[0].replace("torso_deg", "torsoo")] + L[1:], "missing column", 1),
    (lambda L: L[:3] + [L[3].replace(L[3].split(",")[4], "abc", 1)] + L[4:], "not a number", 4),
    (lambda L: L[:2] + [",".join(L[2].split(",")[:7])] + L[3:], "cells", 3),
    (lambda L: L[:2] + [L[2].replace(L[2].split(",")[3], "inf", 1)] + L[3:], "not finite", 3),
])
def test_malformed_files_name_file_and_line(tmp_path, mutate, msg, line):
    write_poses_csv(tmp_path / "p.csv", _table())
    lines = (tmp_path / "p.csv").read_text().splitlines()
    (tmp_path / "bad.csv").write_text("\n".join(mutate(lines)) + "\n")
    with pytest.raises(ParseError) as e:
        read_poses_csv(tmp_path / "bad.csv")
    assert msg in str(e.value) and f"bad.csv:{line}" in str(e.value)


def test_empty_and_missing_files(tmp_path):
    (tmp_path / "e.csv").write_text("")
    with pytest.raises(ParseError, match="empty"):
        read_poses_csv(tmp_path / "e.csv")
    with pytest.raises(ParseError, match="not found"):
        read_poses_csv(tmp_path / "nope.csv")
    (tmp_path / "b.csv").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ParseError):
        read_poses_csv(tmp_path / "b.csv")
