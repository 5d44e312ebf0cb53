"""`pftrack track` and `pftrack evaluate` end to end, their input errors, the frames reader, and the docs."""

import json
import re
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from pftrack.body import save_model
from pftrack.database import build_database
from pftrack.errors import ParseError, PftrackError
from pftrack.evaluation.sequences import render_validation_sequence
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.io import list_frame_files, natural_key, open_frame_folder, read_mask
from pftrack.posesio import STATUSES, PoseTable, read_poses_csv, write_poses_csv
from pftrack.render.shapes import default_shapes, holdout_shape
from pftrack.sources import default_motions
from pftrack.track.tracker import PRIOR_FLOORS, TrackerSettings

ROOT = Path(__file__).resolve().parents[1]
N_FRAMES = 12
FPS = 30.0


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pftrack", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    """A rendered folder (unpadded names f0..f11), its truth, body models and a small database."""
    d = tmp_path_factory.mktemp("track_case")
    db = build_database(default_motions(3, 3.0, FPS, seed=0), default_shapes()[:2], fps=FPS)
    db.save(d / "db.npz")
    walk = sample_walk(load_default_gait_model(), N_FRAMES, FPS, np.random.default_rng([5, 1]))
    seq = render_validation_sequence(walk, holdout_shape(), FPS, height_px=160,
                                     kinds=("deformable", "cardboard"))
    (d / "frames").mkdir()
    for k, m in enumerate(seq.masks):
        assert cv2.imwrite(str(d / "frames" / f"f{k}.png"), m)
    write_poses_csv(d / "truth.csv", PoseTable(np.arange(N_FRAMES), np.arange(N_FRAMES) / FPS,
                                               seq.truth[:, :14], seq.joints))
    save_model(seq.bodies["deformable"], d / "body.json")
    save_model(seq.bodies["cardboard"], d / "card.json")
    return d


def track_args(case, out, *extra, frames=None, init=True):
    """``track`` arguments; flags in ``extra`` override the defaults (argparse keeps the last)."""
    a = ["--quiet", "track", frames or case / "frames", "--db", case / "db.npz", "--body", case / "body.json",
         "--out", out, "--particles", "150", "--layers", "4"]
    return a + (["--init", case / "truth.csv"] if init else []) + list(extra)


@pytest.fixture(scope="module")
def tracked(case):
    out = case / "out"
    r = run(*track_args(case, out, "--seed", "4"))
    assert r.returncode == 0, r.stderr
    return out, r


# -- the frames reader -----------------------------------------------------------------------------

def test_natural_sort_order(tmp_path):
    names = ["frame10.png", "frame9.png", "frame1.png", "Frame2.PNG", "frame100.jpg", "notes.txt",
             ".hidden.png", "frame0.bmp", "frame3.tiff"]
    for n in names:
        (tmp_path / n).write_bytes(b"")
    got = [p.name for p in list_frame_files(tmp_path)]
    assert got == ["frame0.bmp", "frame1.png", "Frame2.PNG", "frame3.tiff", "frame9.png", "frame10.png",
                   "frame100.jpg"]
    assert sorted(["a2b10", "a2b9", "a10b1"], key=natural_key) == ["a2b9", "a2b10", "a10b1"]


def test_read_mask_formats_and_thresholds(tmp_path):
    m = np.zeros((20, 30), np.uint8)
    m[5:15, 10:20] = 255
    for suffix in (".png", ".bmp", ".tif"):
        cv2.imwrite(str(tmp_path / f"m{suffix}"), m)
        np.testing.assert_array_equal(read_mask(tmp_path / f"m{suffix}"), m > 0)
    cv2.imwrite(str(tmp_path / "m.jpg"), m)                  # lossy: grey edges cut at mid-grey
    assert np.mean(read_mask(tmp_path / "m.jpg") != (m > 0)) < 0.01
    cv2.imwrite(str(tmp_path / "one.png"), (m > 0).astype(np.uint8))  # a 0/1 mask
    np.testing.assert_array_equal(read_mask(tmp_path / "one.png"), m > 0)
    cv2.imwrite(str(tmp_path / "c.png"), np.dstack([m, m * 0, m * 0]))  # colour: brightest channel
    np.testing.assert_array_equal(read_mask(tmp_path / "c.png"), m > 0)
    data = (tmp_path / "m.png").read_bytes()
    (tmp_path / "t.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(ParseError, match="not a readable image"):
        read_mask(tmp_path / "t.png")


def test_frame_folder_streams_and_checks_sizes(tmp_path):
    for k in range(3):
        cv2.imwrite(str(tmp_path / f"{k}.png"), np.full((10, 12 if k < 2 else 13), 255, np.uint8))
    frames = open_frame_folder(tmp_path)
    it = iter(frames)
    assert len(frames) == 3 and next(it).shape == (10, 12) and next(it).shape == (10, 12)
    with pytest.raises(ParseError, match="differs from the first frame"):
        next(it)
    with pytest.raises(PftrackError, match="not found"):
        open_frame_folder(tmp_path / "nope")


# -- track and evaluate end to end -----------------------------------------------------------------

def test_track_writes_poses_csv_with_status(case, tracked):
    out, r = tracked
    assert r.stdout == "" and r.stderr == ""            # --quiet, and stderr is not a terminal
    t = read_poses_csv(out / "poses.csv")
    assert len(t) == N_FRAMES and list(t.frame) == list(range(N_FRAMES))
    np.testing.assert_allclose(t.time_s, np.arange(N_FRAMES) / FPS, atol=1e-6)  # the database's fps
    assert t.status is not None and set(t.status) <= set(STATUSES) and t.status.count("ok") >= N_FRAMES - 2
    assert np.isfinite(t.angles).all() and np.isfinite(t.joints).all()
    assert t.spread is not None and np.isfinite(t.spread[2:]).all() and (t.spread[2:] > 0).any()
    assert np.isnan(t.energy[:2]).all() and np.isfinite(t.energy[2:]).all()
    truth = read_poses_csv(case / "truth.csv")
    np.testing.assert_allclose(t.angles[:2], truth.angles[:2], atol=1e-3)    # the given frames
    # Frames in natural order (f10 after f9): a lexicographic order would jump and lose the track.
    err = np.abs((t.angles[:, :10] - truth.angles[:, :10] + 180) % 360 - 180).mean(axis=1)
    assert err.max() < 10.0


def test_run_json_fields(case, tracked):
    out, _ = tracked
    run_ = json.loads((out / "run.json").read_text())
    assert run_["seed"] == 4 and run_["fps"] == FPS
    s = run_["settings"]
    # --layers counts the layers of each stage of the (default) partitioned search
    assert (s["method"], s["search"], s["dynamics"], s["particles"], s["stage_layers"]) == (
        "apf", "partitioned", "local", 150, 4)
    # Without --subject-in-database: the wider prior for people the database has never seen.
    assert (s["prior_min_std"], s["prior_min_std_arms"]) == PRIOR_FLOORS["unseen"]
    assert set(run_["versions"]) >= {"pftrack", "numpy", "scipy", "numba", "opencv"}
    assert run_["machine"]["cpus"] >= 1 and set(run_["machine"]) == {"cpus", "platform", "python", "cpu_model",
                                                                      "jit_target"}
    assert len(run_["frame_seconds"]) == N_FRAMES and all(x >= 0 for x in run_["frame_seconds"])
    assert sum(run_["frames_per_status"].values()) == N_FRAMES
    assert set(run_["frames_per_status"]) == set(STATUSES)
    inp = run_["inputs"]
    assert inp["frames"] == N_FRAMES and inp["first_frame"] == "f0.png" and inp["last_frame"] == "f11.png"
    assert Path(inp["database"]) == (case / "db.npz").resolve()
    assert Path(inp["init"]) == (case / "truth.csv").resolve()
    db = run_["database"]
    assert db["sequences"] == 6 and db["motions"] == 3 and db["fps"] == FPS and db["frames"] > 0
    assert run_["body"]["kind"] == "deformable"
    assert s["polish"] == ["legs", "arms"]      # a body built for the person and binary frames: the limbs' polish


def test_same_seed_same_poses_csv(case, tracked, tmp_path):
    out, _ = tracked
    r = run(*track_args(case, tmp_path / "again", "--seed", "4"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "again" / "poses.csv").read_bytes() == (out / "poses.csv").read_bytes()


def test_evaluate_text_and_json(case, tracked):
    out, _ = tracked
    r = run("evaluate", "--pred", out / "poses.csv", "--truth", case / "truth.csv")
    assert r.returncode == 0, r.stderr
    m = re.search(r"joint angle error: ([\d.]+) deg \(([\d.]+) deg after the 2 initial frames\)", r.stdout)
    assert m, r.stdout
    assert "virtual angle error:" in r.stdout and "frames until failure: " in r.stdout
    assert "frames per status: ok" in r.stdout
    rj = run("evaluate", "--pred", out / "poses.csv", "--truth", case / "truth.csv", "--json")
    res = json.loads(rj.stdout)
    assert res["joint_angle_error_deg"] == pytest.approx(float(m.group(1)), abs=0.006)
    assert res["joint_angle_error_after_init_deg"] == pytest.approx(float(m.group(2)), abs=0.006)
    per = res["per_frame"]
    assert len(per) == N_FRAMES and [p["frame"] for p in per] == list(range(N_FRAMES))
    # Recompute from the files: mean over frames of the mean |wrap| over the 10 joint angles.
    p, t = read_poses_csv(out / "poses.csv"), read_poses_csv(case / "truth.csv")
    e = np.abs((p.angles[:, :10] - t.angles[:, :10] + 180) % 360 - 180).mean(axis=1)
    np.testing.assert_allclose([q["joint_deg"] for q in per], e, atol=1e-9)
    assert res["joint_angle_error_deg"] == pytest.approx(e.mean())
    assert res["joint_angle_error_after_init_deg"] == pytest.approx(e[2:].mean())
    assert per[0]["joint_deg"] < 1e-3 and per[0]["status"] == "ok"
    assert res["frames_until_failure"] == N_FRAMES and res["frames_evaluated"] == N_FRAMES
    assert sum(res["frames_per_status"].values()) == N_FRAMES
    assert 0 <= res["virtual_angle_error_deg"] < 10


def test_evaluate_truth_against_itself_is_zero(case):
    r = run("evaluate", "--pred", case / "truth.csv", "--truth", case / "truth.csv", "--json")
    res = json.loads(r.stdout)
    assert res["joint_angle_error_deg"] == 0.0 and res["virtual_angle_error_deg"] == 0.0
    assert res["frames_per_status"] == {"unknown": N_FRAMES}   # truth has no status column


# -- bad inputs: one line, exit 2, no poses.csv ----------------------------------------------------

def _bad_inputs(case, tmp):
    """name -> (args, expected text in the message)."""
    (tmp / "empty").mkdir()
    (tmp / "empty" / "readme.txt").write_text("no images here")
    trunc = tmp / "trunc"
    trunc.mkdir()
    for p in list_frame_files(case / "frames"):
        (trunc / p.name).write_bytes(p.read_bytes())
    data = (trunc / "f3.png").read_bytes()
    (trunc / "f3.png").write_bytes(data[: len(data) // 2])
    sizes = tmp / "sizes"
    sizes.mkdir()
    for p in list_frame_files(case / "frames"):
        (sizes / p.name).write_bytes(p.read_bytes())
    m = read_mask(sizes / "f5.png")
    cv2.imwrite(str(sizes / "f5.png"), np.pad(m * 255, ((0, 3), (0, 0))))
    (tmp / "bad.npz").write_bytes(b"not a zip")
    (tmp / "bad.json").write_text("{not json")
    (tmp / "bad_init.csv").write_text("frame,time_s\n0,0\n")
    t = read_poses_csv(case / "truth.csv")
    t.angles[1, 3] = np.nan
    write_poses_csv(tmp / "nan_init.csv", t)
    short = PoseTable(t.frame[:5], t.time_s[:5], t.angles[:5], t.joints[:5])
    write_poses_csv(tmp / "short.csv", short)
    out = tmp / "out"
    base = lambda **kw: track_args(case, out, **kw)  # noqa: E731
    return {
        "missing folder": (base(frames=tmp / "nope"), "frames folder not found"),
        "no images": (base(frames=tmp / "empty"), "no images in"),
        "truncated image": (base(frames=trunc), "f3.png: not a readable image"),
        "frame sizes differ": (base(frames=sizes), "f5.png: frame size"),
        "bad db": (track_args(case, out, "--db", tmp / "bad.npz"), "not a readable .npz"),
        "missing db": (track_args(case, out, "--db", tmp / "none.npz"), "database file not found"),
        "bad body": (track_args(case, out, "--body", tmp / "bad.json"), "not valid JSON"),
        "bad init": (track_args(case, out, "--init", tmp / "bad_init.csv"), "missing column"),
        "init with unknown angle": (track_args(case, out, "--init", tmp / "nan_init.csv"),
                                    "frame 1 has an unknown angle"),
        "model kind mismatch": (track_args(case, out, "--model", "cardboard"),
                                "is a deformable body model but --model cardboard"),
        "cardboard file, deformable asked": (track_args(case, out, "--body", case / "card.json",
                                                        "--model", "deformable"),
                                             "is a cardboard body model"),
        "thorough optimizer": (track_args(case, out, "--effort", "thorough", "--method", "optimizer"),
                               "--effort thorough sets the partitioned apf search's budget"),
        "unknown setting": (track_args(case, out, "--set", "no_such_field=1"),
                            "--set 'no_such_field=1': use NAME=VALUE with a TrackerSettings field"),
        "mistyped setting": (track_args(case, out, "--set", "particles=many"),
                             "particles takes a value of type int"),
        "evaluate lengths": (["evaluate", "--pred", tmp / "short.csv", "--truth", case / "truth.csv"],
                             "the prediction has 5 frames and the truth 12"),
        "evaluate missing pred": (["evaluate", "--pred", tmp / "none.csv", "--truth", case / "truth.csv"],
                                  "file not found"),
    }


BAD = ["missing folder", "no images", "truncated image", "frame sizes differ", "bad db", "missing db",
       "bad body", "bad init", "init with unknown angle", "model kind mismatch",
       "cardboard file, deformable asked", "thorough optimizer", "unknown setting", "mistyped setting",
       "evaluate lengths", "evaluate missing pred"]


@pytest.mark.parametrize("name", BAD)
def test_bad_input_one_line_error_exit_2_and_no_output(name, case, tmp_path):
    args, needle = _bad_inputs(case, tmp_path)[name]
    r = run(*args)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pftrack: error: "), r.stderr
    assert needle in lines[0], lines[0]
    assert not (tmp_path / "out" / "poses.csv").exists() and not (tmp_path / "out" / "run.json").exists()
    assert not list((tmp_path).glob("out/.*"))          # no temporary files left either


def test_thorough_effort_reaches_the_tracker(case, tmp_path):
    # --effort thorough sets the budget and the legs' wider floor; an explicit --layers still wins, and
    # --subject-in-database keeps its tight floors.
    from pftrack.track.tracker import THOROUGH_LEG_FLOOR, THOROUGH_SEARCH

    a = track_args(case, tmp_path / "o", "--effort", "thorough", "--layers", "1")
    del a[a.index("--particles"):a.index("--particles") + 2]
    r = run(*a)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "o" / "run.json").read_text())["settings"]
    assert (s["particles"], s["stage_layers"], s["restarts"]) == (THOROUGH_SEARCH["particles"], 1,
                                                                   THOROUGH_SEARCH["restarts"])
    assert (s["prior_min_std"], s["prior_min_std_arms"]) == (THOROUGH_LEG_FLOOR, PRIOR_FLOORS["unseen"][1])
    assert s["dynamics_min_std"] == THOROUGH_SEARCH["dynamics_min_std"] > TrackerSettings().dynamics_min_std
    assert THOROUGH_LEG_FLOOR > PRIOR_FLOORS["unseen"][0]
    from pftrack.track.tracker import effort_settings

    seen = effort_settings("thorough", subject_in_database=True)
    assert (seen["prior_min_std"], seen["prior_min_std_arms"]) == PRIOR_FLOORS["seen"]
    with pytest.raises(PftrackError, match="unknown search effort"):
        effort_settings("fast")


def test_set_reaches_the_tracker_after_the_other_options(case, tmp_path):
    # --set wins over --particles (given by track_args) and takes JSON for sequences.
    a = track_args(case, tmp_path / "o", "--set", "particles=7", "--set", "weights=[50, 1, 0.5]",
                   "--set", "fill_unobservable=true")
    r = run(*a)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "o" / "run.json").read_text())["settings"]
    assert (s["particles"], s["weights"], s["fill_unobservable"]) == (7, [50, 1, 0.5], True)
    assert TrackerSettings().fill_unobservable is False


def test_cardboard_body_tracks(case, tmp_path):
    r = run(*track_args(case, tmp_path / "o", "--body", case / "card.json", "--model", "cardboard",
                        "--method", "apf", "--dynamics", "global", "--subject-in-database"))
    assert r.returncode == 0, r.stderr
    run_ = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run_["body"]["kind"] == "cardboard" and run_["settings"]["dynamics"] == "global"
    assert run_["settings"]["polish"] == []
    assert (run_["settings"]["prior_min_std"], run_["settings"]["prior_min_std_arms"]) == PRIOR_FLOORS["seen"]
    assert np.isfinite(read_poses_csv(tmp_path / "o" / "poses.csv").angles).all()


# -- docs ------------------------------------------------------------------------------------------

def test_cli_reference_is_generated_from_the_parser():
    from pftrack.cli_docs import render_cli_reference

    text = render_cli_reference()
    for cmd in ("pftrack track", "pftrack evaluate", "pftrack db build", "pftrack body build"):
        assert f"## `{cmd}`" in text
    assert (ROOT / "docs" / "cli.md").read_text() == text, \
        "docs/cli.md is stale: run `python -m pftrack.cli_docs > docs/cli.md`"
    r = subprocess.run([sys.executable, "-m", "pftrack.cli_docs"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout == text


def test_api_example_runs(tmp_path, monkeypatch, capsys):
    md = (ROOT / "docs" / "api.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", md, re.S)
    assert len(blocks) == 1
    monkeypatch.chdir(tmp_path)
    ns = {}
    exec(compile(blocks[0], str(ROOT / "docs" / "api.md"), "exec"), ns)
    assert ns["states"].shape == (12, 16) and np.isfinite(ns["states"]).all()
    assert len(ns["status"]) == 12 and ns["spread"].shape == (12, 16)
    t = read_poses_csv(tmp_path / "poses.csv")
    assert len(t) == 12 and t.status == ns["status"]
    assert ns["errors"]["joint_angle_error_deg"] < 8.0
    assert "joint angle error" in capsys.readouterr().out
