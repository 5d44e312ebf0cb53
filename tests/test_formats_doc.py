"""docs/formats.md names every column, member and field that the writers produce, so the page cannot drift.

Each test writes a file with the real writer (on small synthetic data, no mocap needed) and checks that the
page names each of its columns, members or keys in backticks.
"""

import json
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from pftrack.pose import JOINTS

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / "docs" / "formats.md").read_text(encoding="utf-8")


def section(title: str) -> str:
    """The text of the ``## title`` section of the page."""
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", DOC, flags=re.S | re.M)
    assert m, f"docs/formats.md has no section '## {title}'"
    return m.group(1)


def assert_named(keys, text: str, what: str) -> None:
    missing = [k for k in keys if f"`{k}`" not in text]
    assert not missing, f"docs/formats.md does not name these {what}: {missing}"


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A 5-frame render (with parts), its body model and a 2-walk database, on disk."""
    from pftrack.body import build_from_render, save_model
    from pftrack.database import build_database
    from pftrack.outputs import write_render
    from pftrack.render.renderer import render_sequence
    from pftrack.render.shapes import default_shapes
    from pftrack.sources import default_motions
    from pftrack.synthetic import synthetic_walk

    d = tmp_path_factory.mktemp("formats")
    meta = write_render(d / "render", render_sequence(synthetic_walk(5), default_shapes()[0], height_px=100,
                                                      parts=True), source="synthetic walk")
    body = build_from_render(d / "render", 0)
    save_model(body, d / "body.json")
    db = build_database(default_motions(2, 1.0, 30.0, seed=0), default_shapes()[:1], fps=30.0)
    db.meta.update(source="embedded gait model", seed=0)   # what `pftrack db build --default` adds
    db.save(d / "db.npz")
    return SimpleNamespace(dir=d, meta=meta, body=body, db=db)


def test_poses_csv_columns_are_listed_verbatim():
    from pftrack.posesio import PoseTable, format_poses_csv

    n = 2
    table = PoseTable(frame=np.arange(n), time_s=np.arange(n) / 30.0, angles=np.zeros((n, 14)),
                      joints=np.zeros((n, 15, 2)))
    base = format_poses_csv(table).splitlines()[0]
    table.spread, table.energy, table.status = np.ones((n, 16)), np.ones(n), ["ok", "lost"]
    full = format_poses_csv(table).splitlines()[0]
    text = section("`poses.csv`")
    assert full.startswith(base + ",")
    assert f"\n{base}\n" in text, "the base header line of poses.csv is not in the doc verbatim"
    assert f"\n{full[len(base) + 1:]}\n" in text, "the tracker columns of poses.csv are not in the doc verbatim"
    assert f"first {len(base.split(','))} columns" in text
    assert f"adds {len(full.split(',')) - len(base.split(','))} columns" in text


def test_database_members_dtypes_and_header_fields(small_run):
    text = section("Motion database (`.npz`)")
    with np.load(small_run.dir / "db.npz") as z:
        members = {k: z[k] for k in z.files}
    assert_named(members, text, "database members")
    assert f"It holds {len(members)} members" in text
    for name, a in members.items():
        if name != "header":
            row = re.search(rf"^\| `{name}` \| (\w+) \|", text, flags=re.M)
            assert row and row.group(1) == a.dtype.name, f"dtype of {name}: doc {row and row.group(1)}, file {a.dtype}"
    header = json.loads(str(members["header"]))
    assert_named(header, text, "header fields")
    assert_named(header["meta"], text, "header meta fields")
    assert_named(header["sequences"][0], text, "sequence table fields")
    assert f'`"{header["format"]}"`' in text and f"`{header['version']}`" in text


def test_body_model_fields(small_run):
    from pftrack.body import build_from_render, save_model

    text = section("Body model (`.json`)")
    save_model(build_from_render(small_run.dir / "render", 0, kind="cardboard"), small_run.dir / "cm.json")
    save_model(small_run.body.scaled(2.0), small_run.dir / "dm_scaled.json")
    for name in ("body.json", "cm.json", "dm_scaled.json"):
        d = json.loads((small_run.dir / name).read_text())
        assert_named(d, text, f"{d['kind']} body model fields")
        assert_named(d["source"], text, "body model source fields")
        for part in d.get("parts", {}).values():
            assert_named(part, text, "part fields")
        assert f'`"{d["kind"]}"`' in text


def test_gait_model_fields(tmp_path):
    from pftrack.gait.model import EXTRA_ANGLES, ROOT_CHANNELS, load_default_gait_model

    load_default_gait_model().save(tmp_path / "g.json")
    d = json.loads((tmp_path / "g.json").read_text())
    text = section("Gait model (`.json`)")
    assert_named(d, text, "gait model fields")
    assert_named(d["meta"], text, "gait model meta fields")
    assert_named(EXTRA_ANGLES + ROOT_CHANNELS, text, "channels beyond the 14 bones")
    assert f"C = {len(d['channels'])} channels" in text


def test_the_labels_example_is_read_by_the_labels_reader(tmp_path):
    from pftrack.videotrack import load_init, read_labels_json

    text = section("Labels (`.json`): the two initial poses")
    block = re.search(r"```json\n(.*?)```", text, flags=re.S).group(1)
    (tmp_path / "labels.json").write_text(block)
    joints = read_labels_json(tmp_path / "labels.json")
    assert joints.shape == (2, 15, 2)
    assert joints[1, JOINTS.index("root")].tolist() == [215.0, 190.0]
    assert np.isfinite(load_init(tmp_path / "labels.json")).all()


def test_render_meta_fields(small_run):
    assert_named(json.loads((small_run.dir / "render" / "meta.json").read_text()),
                 section("Render folder: `meta.json`"), "meta.json fields")


def test_track_outputs_fields(small_run):
    from pftrack.api import track_folder
    from pftrack.videotrack import TrackOptions, track_inputs

    d = small_run.dir
    opts = TrackOptions(db=str(d / "db.npz"), body=str(d / "body.json"), init=str(d / "render" / "truth.csv"),
                        settings={"particles": 12, "layers": 2}, argv=["track"])
    track_inputs([str(d / "render" / "frames")], d / "track", opts)
    text = section("`pftrack track` outputs: `run.json`, `summary.json`, `poses.json`")
    run = json.loads((d / "track" / "run.json").read_text())
    assert_named(run, text, "run.json fields")
    for key in ("inputs", "settings", "body", "database", "versions", "frames_per_status", "seconds"):
        assert_named(run[key], text, f"run.json {key} fields")
    summary = json.loads((d / "track" / "summary.json").read_text())
    assert_named(summary, text, "summary.json fields")
    assert_named(summary["inputs"][0], text, "summary.json entry fields")
    poses = json.loads((d / "track" / "poses.json").read_text())
    assert_named(poses, text, "poses.json fields")
    assert_named(poses["meta"], text, "poses.json meta fields")
    assert_named(poses["frames"][0], text, "poses.json frame fields")
    # The library job behind `pftrack demo` writes the shared part of the record.
    from pftrack.track.tracker import TrackerSettings

    api_run = track_folder(d / "render" / "frames", d / "db.npz", d / "body.json", d / "api",
                           init_path=d / "render" / "truth.csv", settings=TrackerSettings(particles=12, layers=2))
    assert set(api_run) <= set(run)
    assert_named(api_run["inputs"], text, "track_folder run.json inputs")


def test_experiment_results_fields(small_run, monkeypatch):
    from pftrack.evaluation import protocol
    from pftrack.evaluation.sequences import render_validation_sequence
    from pftrack.render.shapes import default_shapes
    from pftrack.sources import default_motions

    # A two-sequence run of the real protocol on gait-model walks: the database's walks stand in for
    # mocap trials, and each validation sequence is a short rendered walk of another seed.
    walk = default_motions(1, 0.1, 30.0, seed=5)[0]
    seq = render_validation_sequence(walk, default_shapes()[0], 30.0, height_px=100,
                                     kinds=("deformable", "cardboard"))
    monkeypatch.setattr(protocol, "eligible_trials",
                        lambda mocap, fps: [SimpleNamespace(trial=m, subject=f"s{k}")
                                            for k, m in enumerate(small_run.db.motions)])
    monkeypatch.setattr(protocol, "_sequence", lambda task: seq)
    cfg = protocol.ExperimentConfig(mocap=str(small_run.dir), n_sequences=2, n_shapes=1,
                                    db=str(small_run.dir / "db.npz"), particles=8, layers=1, max_evals=8,
                                    apf_budgets=[[8, 1]], optimizer_budgets=[8], speed_sequences=1)
    protocol.run_experiment(cfg, small_run.dir / "exp", log=lambda m: None)
    r = json.loads((small_run.dir / "exp" / "results.json").read_text())
    text = section("`pftrack experiment`: `results.json`")
    assert_named(r, text, "results.json fields")
    assert_named(r["config"], text, "config fields")
    assert_named(r["config"]["machine"], text, "machine fields")
    assert_named(r["conditions"][0], text, "condition fields")
    assert_named(r["sequences"][0], text, "sequence fields")
    res = r["sequences"][0]["results"]
    assert len(res) == 8 and "`LD+DM/apf`" in text
    assert_named(res["LD+DM/apf"], text, "per-condition result fields")
    assert_named(res["LD+DM/apf"]["calibration"], text, "calibration fields")
    assert_named(r["speed_accuracy"][0], text, "speed_accuracy fields")
    st = r["statistics"][0]
    assert_named(st, text, "statistics fields")
    assert_named(st["wilcoxon"], text, "wilcoxon fields")
    assert_named(st["wins"], text, "wins fields")
    assert_named(r["summary"]["LD+DM/apf"], text, "summary fields")
