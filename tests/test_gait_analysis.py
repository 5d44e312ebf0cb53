"""Gait analysis (pftrack.analysis): events on signals with known events, cycles, gait.json keys, the CLI."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pftrack.analysis.events import extrema_events
from pftrack.analysis.gait import analyse_poses, to_json
from pftrack.pose import BONE_INDEX
from pftrack.posesio import PoseTable, write_poses_csv

from conftest import require_cmu

ROOT = Path(__file__).resolve().parents[1]
FPS = 30.0
STRIDE_S = 1.1
LENGTHS = np.array([50, 20, 45, 45, 45, 45, 30, 25, 30, 25, 10, 10, 20, 20], float)


def walk_table(n=150, fps=FPS, noise_deg=0.0, rng=None, direction=1.0, status=None) -> PoseTable:
    """Straight legs swinging as sinusoids, a walking root: each ankle's forward offset is sin(thigh angle).

    Left thigh 25 sin(w t): its heel strikes (most ahead) at w t = pi/2 + 2 pi k, toe offs at 3 pi/2 + 2 pi k;
    the right leg half a cycle later.
    """
    t = np.arange(n) / fps
    w = 2 * np.pi / STRIDE_S
    ang = np.zeros((n, 14))
    for name, ph in (("l", 0.0), ("r", np.pi)):
        th = 25.0 * np.sin(w * t + ph)
        ang[:, BONE_INDEX[f"{name}_thigh"]] = th
        ang[:, BONE_INDEX[f"{name}_shin"]] = th - 10.0 * (1 + np.sin(w * t + ph - 1.0))
    ang[:, BONE_INDEX["torso"]] = 5.0
    if noise_deg:
        ang = ang + rng.normal(0.0, noise_deg, ang.shape)
    root = np.stack([200 + 60.0 * t, np.full(n, 100.0)], axis=1)
    ang, root = ang * direction, root * np.array([direction, 1.0])
    kw = {}
    if noise_deg or status is not None:
        kw = {"spread": np.full((n, 16), max(noise_deg, 0.1)), "energy": np.zeros(n),
              "status": status or ["ok"] * n}
    return PoseTable.from_angles(ang, root, LENGTHS, fps, **kw)


def true_events(n, fps=FPS):
    """Frame positions of the extrema of each ankle's forward offset sin(thigh) + sin(shin), found on a
    1000 times finer grid of the same formulas."""
    from scipy.signal import find_peaks

    t = np.arange(0, (n - 1) / fps, 1e-3 / fps)
    w = 2 * np.pi / STRIDE_S
    out = {}
    for side, ph in (("left", 0.0), ("right", np.pi)):
        th = np.deg2rad(25.0 * np.sin(w * t + ph))
        sh = th - np.deg2rad(10.0 * (1 + np.sin(w * t + ph - 1.0)))
        off = np.sin(th) + np.sin(sh)
        for kind, sign in (("heel_strike", 1), ("toe_off", -1)):
            p, _ = find_peaks(sign * off)
            out[(side, kind)] = t[p] * fps
    return out


def test_detector_finds_the_extrema_of_a_sinusoid():
    t = np.arange(120) / FPS
    sig = 0.4 * np.sin(2 * np.pi * t / STRIDE_S)
    events, _ = extrema_events(sig, FPS, 0.005, "left", lags_pct=(0.0, 0.0))
    hs = [e.position for e in events if e.kind == "heel_strike"]
    to = [e.position for e in events if e.kind == "toe_off"]
    want_hs = (0.25 + np.arange(4)) * STRIDE_S * FPS
    want_to = (0.75 + np.arange(3)) * STRIDE_S * FPS
    want_hs, want_to = want_hs[want_hs < 119], want_to[want_to < 119]
    assert len(hs) == len(want_hs) and len(to) == len(want_to)
    assert np.abs(np.array(hs) - want_hs).max() < 0.2
    assert np.abs(np.array(to) - want_to).max() < 0.2
    assert all(e.confidence > 0.7 for e in events)


def test_detector_on_a_noisy_sinusoid_stays_within_a_frame_and_is_less_confident():
    rng = np.random.default_rng(3)
    t = np.arange(150) / FPS
    clean = 0.4 * np.sin(2 * np.pi * t / STRIDE_S)
    noisy = clean + rng.normal(0, 0.03, len(t))
    ev_clean, _ = extrema_events(clean, FPS, 0.005, "right", lags_pct=(0.0, 0.0))
    ev_noisy, _ = extrema_events(noisy, FPS, 0.03, "right", lags_pct=(0.0, 0.0))
    assert [e.kind for e in ev_noisy] == [e.kind for e in ev_clean]
    err = [abs(a.position - b.position) for a, b in zip(ev_noisy, ev_clean)]
    assert np.mean(err) < 1.0 and max(err) < 2.0
    assert np.mean([e.confidence for e in ev_noisy]) < np.mean([e.confidence for e in ev_clean])


def test_the_lag_corrections_move_events_by_their_share_of_the_stride():
    t = np.arange(150) / FPS
    sig = 0.4 * np.sin(2 * np.pi * t / STRIDE_S)
    base, _ = extrema_events(sig, FPS, 0.005, "left", lags_pct=(0.0, 0.0))
    moved, _ = extrema_events(sig, FPS, 0.005, "left", lags_pct=(10.0, -10.0))
    stride = STRIDE_S * FPS
    for a, b in zip(base, moved):
        want = 0.1 * stride if a.kind == "heel_strike" else -0.1 * stride
        assert b.position - a.position == pytest.approx(want, abs=0.1)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_analysis_of_a_synthetic_walk_recovers_events_cadence_and_flexion(direction):
    n = 150
    g = analyse_poses(walk_table(n, direction=direction), FPS, lags_pct=(0.0, 0.0))
    truth = true_events(n)
    for (side, kind), want in truth.items():
        got = np.array([e.position for e in g.events if e.side == side and e.kind == kind])
        assert len(got) == len(want), (side, kind)
        assert np.abs(got - want).max() < 0.3
    doc = to_json(g)
    assert doc["walking_direction"] == ("+x" if direction > 0 else "-x")
    assert doc["cadence_steps_per_min"] == pytest.approx(120 / STRIDE_S, rel=0.01)
    for side in ("left", "right"):
        s = doc["summary"][side]
        assert s["stance_pct"] == pytest.approx(50.0, abs=1.0)   # a sinusoid: half ahead, half behind
        assert s["stride_time_s"] == pytest.approx(STRIDE_S, abs=0.02)
        # knee flexion = thigh - shin = 10 (1 + sin): range 20 deg, always flexed (positive)
        assert s["knee_flexion_range_deg"] == pytest.approx(20.0, abs=0.5)
        assert min(doc["curves"][side]["knee_flexion_deg"]["mean"]) > -0.5
        # hip flexion = thigh + torso: 25 sin + 5, range 50 deg
        assert s["hip_flexion_range_deg"] == pytest.approx(50.0, abs=1.0)
        assert len(doc["curves"][side]["hip_flexion_deg"]["mean"]) == 101
    assert doc["symmetry_index_pct"]["stance_pct"] < 2.0


def test_noisy_track_with_spread_keeps_events_within_a_frame():
    n = 150
    g = analyse_poses(walk_table(n, noise_deg=2.0, rng=np.random.default_rng(0)), FPS, lags_pct=(0.0, 0.0))
    errs = []
    for (side, kind), want in true_events(n).items():
        got = np.array([e.position for e in g.events if e.side == side and e.kind == kind])
        assert len(got) == len(want), (side, kind)
        errs += list(np.abs(got - want))
    assert np.mean(errs) < 1.0
    assert all(0.0 <= e.confidence <= 1.0 for e in g.events)


@pytest.mark.parametrize("how", ["lost", "coast", "no_silhouette", "nan"])
def test_lost_frames_break_cycles(how):
    n = 150
    status = ["ok"] * n
    gap = range(70, 74)
    for i in gap:
        status[i] = how if how != "nan" else "ok"
    table = walk_table(n, status=status)
    if how == "nan":
        table.joints[list(gap)] = np.nan
        table.angles[list(gap)] = np.nan
    g = analyse_poses(table, FPS, lags_pct=(0.0, 0.0))
    assert len(g.runs) == 2 and g.runs[0][1] == 70 and g.runs[1][0] == 74
    assert g.cycles, "cycles on either side of the gap are kept"
    for c in g.cycles:
        assert c.end <= 70 or c.start >= 74, "a cycle bends over the lost frames"
    full = analyse_poses(walk_table(n), FPS, lags_pct=(0.0, 0.0))
    assert len(g.cycles) < len(full.cycles)


def test_coasted_frames_end_a_run_and_the_other_statuses_do_not():
    """A hand-made track: three coasted frames (the tracker's most in a row) mid-walk split it into two
    runs and no cycle spans them; relabel and reinit frames, elsewhere, keep the run going."""
    n = 150
    status = ["ok"] * n
    status[20] = "reinit"
    status[40:45] = ["relabel"] * 5
    status[80:83] = ["coast"] * 3
    g = analyse_poses(walk_table(n, status=status), FPS, lags_pct=(0.0, 0.0))
    assert g.runs == [(0, 80), (83, n)]
    assert g.cycles and all(c.end <= 80 or c.start >= 83 for c in g.cycles)
    doc = to_json(g)
    assert doc["usable_runs"] == [{"start_frame": 0, "end_frame": 79}, {"start_frame": 83, "end_frame": n - 1}]
    assert doc["frames_excluded"] == 3
    kept = analyse_poses(walk_table(n, status=["ok" if s == "coast" else s for s in status]), FPS,
                         lags_pct=(0.0, 0.0))
    assert kept.runs == [(0, n)] and len(g.cycles) < len(kept.cycles)


# -- files, keys, docs, CLI --------------------------------------------------------------------

REQUIRED = {
    "top": ["cadence_steps_per_min", "events", "cycles", "summary", "curves", "labels_note"],
    "event": ["side", "kind", "frame", "time_s", "confidence"],
    "cycle": ["side", "start_frame", "end_frame", "stride_time_s", "stance_pct"],
    "summary": ["stride_time_s", "step_time_s", "stance_pct", "swing_pct", "double_support_pct", "step_length_leg",
                "knee_flexion_range_deg", "hip_flexion_range_deg"],
}


@pytest.fixture(scope="module")
def track_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("gait") / "track"
    d.mkdir()
    write_poses_csv(d / "poses.csv", walk_table(150, noise_deg=1.0, rng=np.random.default_rng(1)))
    (d / "run.json").write_text(json.dumps({"fps": FPS, "direction": "ltr",
                                            "initialisation": {"kind": "file", "path": "labels.json"}}))
    return d


def test_analyse_cli_end_to_end_writes_the_four_files(track_dir, tmp_path):
    from pftrack.cli import main

    assert main(["analyse", str(track_dir), "--out", str(tmp_path / "out"), "--stature-m", "1.8"]) == 0
    out = tmp_path / "out"
    doc = json.loads((out / "gait.json").read_text())
    for k in REQUIRED["top"]:
        assert k in doc
    assert doc["events"] and doc["cycles"]
    for e in doc["events"]:
        assert set(REQUIRED["event"]) <= set(e) and e["side"] in ("left", "right")
        assert e["kind"] in ("heel_strike", "toe_off")
    for c in doc["cycles"]:
        assert set(REQUIRED["cycle"]) <= set(c)
    for side in ("left", "right"):
        assert set(REQUIRED["summary"]) <= set(doc["summary"][side])
        for name in ("knee_flexion_deg", "hip_flexion_deg"):
            assert len(doc["curves"][side][name]["mean"]) == 101 == len(doc["curves"][side][name]["sd"])
    assert doc["labels_source"] == "user" and "labels.json" in doc["labels_note"]
    assert doc["walking_speed_m_per_s"] is not None and doc["summary"]["left"]["step_length_m"] is not None
    rows = (out / "gait.csv").read_text().splitlines()
    assert len(rows) == 1 + len(doc["cycles"])
    assert (out / "cycles.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = (out / "report.html").read_text()
    assert "data:image/png;base64," in page and "<table" in page and "src=\"http" not in page


def test_analyse_writes_beside_the_poses_by_default_and_reads_a_plain_poses_file(track_dir, tmp_path):
    from pftrack.analysis.files import analyse_track

    doc = analyse_track(track_dir)
    assert (track_dir / "report.html").is_file() and doc["labels_source"] == "user"
    plain = tmp_path / "truth.csv"
    write_poses_csv(plain, walk_table(120))
    doc = analyse_track(plain, tmp_path / "o")
    assert doc["labels_source"] == "as_labelled" and doc["fps"] == pytest.approx(FPS)


def test_every_written_key_is_documented(track_dir, tmp_path):
    from pftrack.analysis.files import analyse_track
    from pftrack.analysis.report import CSV_COLUMNS

    doc = analyse_track(track_dir, tmp_path, stature_m=1.7)
    text = (ROOT / "docs" / "formats.md").read_text()
    m = re.search(r"^## Gait report: `gait.json`, `gait.csv`\n(.*?)(?=^## |\Z)", text, flags=re.S | re.M)
    assert m, "docs/formats.md has no gait report section"
    sec = m.group(1)
    keys = set(doc) | set(doc["events"][0]) | set(doc["cycles"][0]) | set(doc["summary"]["left"]) \
        | set(doc["curves"]["left"]) | set(doc["curves"]["left"]["knee_flexion_deg"]) \
        | set(doc["symmetry_index_pct"]) | set(doc["method"]) | set(doc["usable_runs"][0]) | set(CSV_COLUMNS)
    missing = sorted(k for k in keys if f"`{k}`" not in sec)
    assert not missing, f"docs/formats.md does not name: {missing}"


@pytest.mark.parametrize("make, needle", [
    (lambda d: None, "no poses.csv"),
    (lambda d: (d / "poses.csv").write_text("frame,time_s\n0,0\n"), "missing column"),
])
def test_bad_input_is_a_one_line_error(tmp_path, make, needle):
    d = tmp_path / "t"
    d.mkdir()
    make(d)
    r = subprocess.run([sys.executable, "-m", "pftrack", "analyse", str(d)], capture_output=True, text=True)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr


def test_a_still_figure_is_refused(tmp_path):
    from pftrack.analysis.files import analyse_track
    from pftrack.errors import PftrackError

    t = walk_table(60)
    t.joints[..., 0] -= t.joints[:, :1, 0] - 200.0   # the root stands still
    write_poses_csv(tmp_path / "poses.csv", t)
    with pytest.raises(PftrackError, match="direction"):
        analyse_track(tmp_path)


# -- against mocap -------------------------------------------------------------------------------

def test_truth_of_a_cmu_trial_against_its_mocap_events():
    cmu = require_cmu()
    from pftrack.analysis.validate import run_validation

    (row,) = run_validation([str(cmu)], ["35_10"], 30.0, {})
    assert row["heel_strike_mae_frames"] <= 1.0 and row["toe_off_mae_frames"] <= 1.0
    assert row["cadence_error_pct"] <= 2.0 and row["stance_error_pts"] <= 3.0
    assert row["knee_rmse_deg"] <= 4.0 and row["hip_rmse_deg"] <= 4.0


def test_mocap_events_alternate_and_give_a_normal_stance():
    cmu = require_cmu()
    from pftrack.analysis.validate import mocap_reference
    from pftrack.mocap.load import find_trials
    from pftrack.sideview import to_camera

    trial = {t.trial: t for t in find_trials(cmu)}["07_01"]
    ref = mocap_reference(to_camera(trial.load()))
    for side in ("left", "right"):
        kinds = [e.kind for e in ref.events if e.side == side]
        assert all(a != b for a, b in zip(kinds, kinds[1:])), kinds
    stance = [c.stance_pct for c in ref.analysis.cycles]
    assert stance and all(55 < s < 70 for s in stance)


def test_a_walk_too_short_for_a_cycle_still_gets_its_files(tmp_path):
    from pftrack.analysis.files import analyse_track

    write_poses_csv(tmp_path / "poses.csv", walk_table(14, fps=15.0))
    doc = analyse_track(tmp_path, fps=15.0)
    assert doc["cycles"] == [] and doc["cadence_steps_per_min"] is None
    assert doc["curves"]["left"]["knee_flexion_deg"] == {"mean": [], "sd": []}
    for name in ("gait.json", "gait.csv", "cycles.png", "report.html"):
        assert (tmp_path / name).is_file()


def test_pftrack_track_writes_the_gait_report_and_survives_its_failure(tmp_path, monkeypatch):
    from pftrack.analysis import files
    from pftrack.database import build_database
    from pftrack.outputs import write_render
    from pftrack.render.renderer import render_sequence
    from pftrack.render.shapes import default_shapes
    from pftrack.sources import default_motions
    from pftrack.synthetic import synthetic_walk
    from pftrack.videotrack import TrackOptions, track_inputs

    write_render(tmp_path / "render", render_sequence(synthetic_walk(24), default_shapes()[0], height_px=100),
                 source="synthetic walk")
    build_database(default_motions(2, 1.0, 30.0, seed=0), default_shapes()[:1], fps=30.0).save(tmp_path / "db.npz")
    opts = TrackOptions(db=str(tmp_path / "db.npz"), init=str(tmp_path / "render" / "truth.csv"),
                        settings={"particles": 8, "layers": 1}, argv=["track"])
    track_inputs([str(tmp_path / "render" / "frames")], tmp_path / "t", opts)
    run = json.loads((tmp_path / "t" / "run.json").read_text())
    assert {"gait.json", "gait.csv", "cycles.png", "report.html"} <= set(run["outputs"])
    assert json.loads((tmp_path / "t" / "gait.json").read_text())["labels_source"] == "user"

    def broken(*a, **k):
        raise ValueError("boom")

    monkeypatch.setattr(files, "analyse_poses", broken)
    warnings = []
    opts.force = True
    track_inputs([str(tmp_path / "render" / "frames")], tmp_path / "t2", opts, warn=warnings.append)
    assert (tmp_path / "t2" / "poses.csv").is_file() and not (tmp_path / "t2" / "gait.json").exists()
    assert any("no gait analysis" in w and "boom" in w for w in warnings)


def test_validate_command_prints_truth_and_track_rows(tmp_path, capsys):
    cmu = require_cmu()
    from pftrack.analysis.validate import main, truth_table
    from pftrack.mocap.load import find_trials
    from pftrack.sideview import to_camera

    trial = {t.trial: t for t in find_trials(cmu)}["35_10"]
    write_poses_csv(tmp_path / "truth.csv", truth_table(to_camera(trial.load()), 30.0))
    assert main(["--mocap", str(cmu), "--trials", "35_10", "--track", f"35_10={tmp_path / 'truth.csv'}",
                 "--json", str(tmp_path / "v.json")]) == 0
    out = capsys.readouterr().out
    assert "| 35_10 | truth |" in out and "| 35_10 | track |" in out
    rows = json.loads((tmp_path / "v.json").read_text())
    assert rows[0]["heel_strike_mae_frames"] == pytest.approx(rows[1]["heel_strike_mae_frames"], abs=0.05)
    assert main(["--mocap", str(cmu), "--trials", "no_such_trial"]) == 2
