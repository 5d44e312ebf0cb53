"""The command line: help, clear one-line errors, and the foundation's commands end to end."""

import json
import re
import shlex
import subprocess
import sys

import cv2
import numpy as np
import pytest

from pftrack.cli import build_parser, main
from pftrack.cli_docs import _walk
from pftrack.database import MotionDatabase
from pftrack.posesio import read_poses_csv

from conftest import require_cmu


def run(*args):
    return subprocess.run([sys.executable, "-m", "pftrack", *args], capture_output=True, text=True)


@pytest.mark.parametrize("cmd", [[], ["db"], ["db", "build"], ["render"], ["gait", "fit"], ["demo"],
                                 ["body", "build"], ["bench", "likelihood"], ["track"], ["evaluate"]])
def test_help_for_every_command(cmd):
    r = run(*cmd, "--help")
    assert r.returncode == 0 and "usage: pftrack" in r.stdout


PARSERS = dict(_walk(build_parser(), ()))


@pytest.mark.parametrize("path", list(PARSERS), ids=lambda p: " ".join(("pftrack",) + p))
def test_help_says_what_it_does_in_one_line_and_shows_an_example_the_parser_accepts(path):
    parser = PARSERS[path]
    text = parser.format_help()
    summary = (parser.description or "").split("\n\n")[0]
    # One sentence on one line: a full stop at the end and no sentence break before it.
    assert summary.endswith(".") and "\n" not in summary and len(summary) <= 100, summary
    assert not re.search(r"[.!?;]\s", summary), f"more than one sentence: {summary!r}"
    assert summary in text.splitlines()
    m = re.search(r"^example:\n  (pftrack .+)$", text, flags=re.M)
    assert m, f"no example in `{' '.join(('pftrack',) + path)} --help`"
    argv = shlex.split(m.group(1))[1:]
    assert tuple(argv[:len(path)]) == path, f"the example of {path} runs another command: {m.group(1)}"
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:
        pytest.fail(f"the parser refuses its own example {m.group(1)!r} (exit {e.code})")
    assert callable(args.func)


@pytest.mark.parametrize("args, needle", [
    (["db", "build", "--default", "--fps", "0", "--out", "x.npz"], "positive"),
    (["db", "build", "--mocap", "/nonexistent", "--fps", "30", "--out", "x.npz"], "not found"),
    (["db", "info", "/nonexistent.npz"], "not found"),
    (["render", "--motion", "/nonexistent.amc", "--out", "o"], "nonexistent.amc"),
    (["db", "build", "--default", "--fps", "30", "--shapes", "99", "--out", "x.npz"], "only 15"),
])
def test_bad_input_gives_one_line_error_and_nonzero_exit(args, needle, tmp_path):
    r = subprocess.run([sys.executable, "-m", "pftrack", *args], capture_output=True, text=True,
                       cwd=tmp_path)
    assert r.returncode == 2
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert len([l for l in r.stderr.splitlines() if l.startswith("pftrack")]) >= 1
    assert not list(tmp_path.glob("*.npz"))


def test_db_build_from_a_mocap_folder_without_trials_csv(tmp_path, capsys):
    cmu = require_cmu()
    out = tmp_path / "db.npz"
    assert main(["db", "build", "--mocap", str(cmu / "07"), "--fps", "30", "--shapes", "2",
                 "--jobs", "1", "--out", str(out)]) == 0
    db = MotionDatabase.load(out)
    # 6 trials of subject 07 at 120 fps (no trials.csv there: AMC taken as 120 fps), 2 shapes.
    assert len(db.sequences) == 12 and db.fps == 30.0
    n_120 = {"07_01": 316, "07_02": 329, "07_05": 517, "07_09": 306, "07_10": 301, "07_11": 315}
    for s in db.sequences:
        assert s.n_frames == (n_120[s.motion] - 1) // 4 + 1
    assert main(["db", "info", str(out)]) == 0
    assert json.loads(capsys.readouterr().out)["frames"] == len(db)


def test_render_a_trial(tmp_path):
    cmu = require_cmu()
    out = tmp_path / "r"
    assert main(["render", "--motion", str(cmu / "07" / "07_01.amc"), "--asf",
                 str(cmu / "07" / "07.asf"), "--fps", "30", "--height", "120", "--parts",
                 "--out", str(out)]) == 0
    meta = json.loads((out / "meta.json").read_text())
    frames = sorted((out / "frames").glob("*.png"))
    assert len(frames) == meta["frames"] == 79
    truth = read_poses_csv(out / "truth.csv")
    assert len(truth) == 79 and np.isfinite(truth.angles).all()
    mask = cv2.imread(str(frames[10]), cv2.IMREAD_UNCHANGED)
    assert mask.shape == (meta["image_size"][1], meta["image_size"][0])
    assert set(np.unique(mask)) <= {0, 255}
    # The person's height in the frame is about the requested 120 px (walking lowers it a bit).
    rows = np.flatnonzero(mask.any(axis=1))
    assert 100 <= rows[-1] - rows[0] + 1 <= 125
    # The root lies inside the silhouette, and the parts cover the silhouette.
    x, y = np.round(truth.root[10]).astype(int)
    assert mask[y, x] == 255
    union = np.zeros_like(mask)
    for part in ("torso", "l_leg", "r_leg", "l_arm", "r_arm"):
        union |= cv2.imread(str(out / "parts" / part / frames[10].name), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(union > 0, mask > 0)


@pytest.mark.parametrize("given, missing", [([], "--mocap or --default, --fps, --out"),
                                            (["--fps", "30"], "--mocap or --default, --out"),
                                            (["--def", "--out", "x.npz"], "--fps")])
def test_db_build_names_every_missing_required_option(given, missing, capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["db", "build", *given])
    assert e.value.code == 2
    assert capsys.readouterr().err.strip().endswith(f"the following arguments are required: {missing}")
