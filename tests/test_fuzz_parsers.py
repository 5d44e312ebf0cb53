"""Every parser under fuzzing: mutated real files and generated input.

Each case either parses to a consistent result (finite numbers, the declared
frame count, ...) or raises ``pftrack.errors.PftrackError`` naming the file and,
for line-oriented text (ASF, AMC, BVH, poses.csv, trials.csv), the line. Any
other exception or a hang fails. Depth: ``PFTRACK_FUZZ_EXAMPLES`` examples per
hypothesis test (default 20; see docs/reliability.md for a deep run). The
number of cases tried is printed at the end of this module and stored in the
pytest cache under ``pftrack/fuzz_cases``.

Seeds: the CMU ASF/AMC files beside the project (skipped when absent; only
mutated copies are written, to a temporary folder), and files the project's
own writers produce (BVH export, poses.csv, body model JSON, database npz,
gait model JSON, body shape JSON, joints JSON), and a labels JSON (``--init``).
"""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import json
import math
import os
import random
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fuzz_helpers import (CMU_DIR, COUNTER, FUZZ_EXAMPLES, TEXT_OPS, WHOLE_FILE_OPS, apply_mutations,
                          dump_json, expect_parse_or_error, mutate_json, mutate_text)
from pftrack.errors import PftrackError
from pftrack.mocap.amc import read_amc
from pftrack.mocap.asf import read_asf
from pftrack.mocap.bvh import read_bvh
from pftrack.mocap.load import load_motion, read_trials_csv
from pftrack.pose import JOINTS
from pftrack.posesio import STATUSES, PoseTable, format_poses_csv, read_poses_csv

FUZZ = settings(max_examples=FUZZ_EXAMPLES, deadline=None, database=None,
                derandomize="PFTRACK_FUZZ_EXAMPLES" not in os.environ,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])
OPS = st.lists(st.tuples(st.sampled_from(TEXT_OPS + WHOLE_FILE_OPS), st.integers(0, 2 ** 32 - 1)),
               min_size=1, max_size=3)
# Deterministic sweep: every mutation op on every seed file, this many positions each.
SWEEP = max(1, FUZZ_EXAMPLES // 10)


def require_cmu() -> Path:
    if not (CMU_DIR / "trials.csv").is_file():
        pytest.skip(f"CMU mocap data not found at {CMU_DIR.resolve()} (read-only input, not shipped)")
    return CMU_DIR


# --------------------------------------------------------------------------- infrastructure

@pytest.fixture(scope="module", autouse=True)
def report_case_count(request):
    """Print the number of cases this module tried and store it in the pytest cache."""
    yield
    data = COUNTER.as_dict()
    if getattr(request.config, "cache", None) is not None:
        request.config.cache.set("pftrack/fuzz_cases", data)
    tr = request.config.pluginmanager.get_plugin("terminalreporter")
    cap = request.config.pluginmanager.get_plugin("capturemanager")
    if tr is not None:
        with cap.global_and_fixture_disabled() if cap is not None else contextlib.nullcontext():
            tr.write_line("")
            tr.write_line(COUNTER.summary())


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


_n = itertools.count()


def write_case(folder: Path, data: bytes, suffix: str, name: str | None = None) -> Path:
    """Write one mutated input (a fresh file per case, so a parser cannot cache by name)."""
    p = folder / (name or f"case{next(_n):06d}{suffix}")
    p.write_bytes(data)
    return p


def declared_frames(data: bytes) -> int:
    """Number of AMC frame-number lines (a single integer) in the text, or -1 if not UTF-8."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return -1
    n = 0
    for line in text.replace("\r\n", "\n").replace("\r", "\n").split("\n"):
        s = line.split("#", 1)[0].strip()
        try:
            int(s)
        except ValueError:
            continue
        n += 1
    return n


# --------------------------------------------------------------------------- validators

def check_skeleton(skel) -> None:
    assert math.isfinite(skel.units_to_m) and skel.units_to_m > 0
    assert np.isfinite(skel.root_position).all() and np.isfinite(skel.root_orientation).all()
    assert sorted(skel.topological_order()) == sorted(skel.bones), "bones outside the hierarchy"
    for b in skel.bones.values():
        assert np.isfinite(b.direction).all() and np.isfinite(b.axis).all()
        assert math.isfinite(b.length) and b.length >= 0
        assert len(b.limits) in (0, len(b.dof))


def check_amc(data: bytes, skel):
    def validate(m):
        assert m.n_frames >= 1
        assert m.n_frames == declared_frames(data), "parsed frames differ from the frame lines"
        for name, arr in m.channels.items():
            assert arr.shape == (m.n_frames, skel.dof_count(name))
            assert np.isfinite(arr).all(), f"non-finite channel {name}"
    return validate


def check_motion(n_frames: int | None = None):
    def validate(m):
        assert m.positions.ndim == 3 and m.positions.shape[1:] == (19, 3)
        assert np.isfinite(m.positions).all(), "non-finite joint positions"
        assert math.isfinite(m.fps) and m.fps > 0
        if n_frames is not None:
            assert m.n_frames == n_frames
    return validate


def check_bvh(data: bytes):
    def validate(b):
        assert b.frames.shape == (b.n_frames, b.n_channels)
        assert np.isfinite(b.frames).all()
        assert math.isfinite(b.frame_time) and b.frame_time > 0
        assert math.isfinite(b.units_to_m) and b.units_to_m > 0
        for j in b.joints:
            assert np.isfinite(j.offset).all()
            assert j.end_site is None or np.isfinite(j.end_site).all()
        # The rows announced by "Frames:" are the rows read.
        text = data.decode("utf-8-sig").replace("\r\n", "\n").replace("\r", "\n")
        announced = [ln for ln in text.split("\n") if ln.strip().lower().startswith("frames:")]
        assert int(announced[0].split(":", 1)[1]) == b.n_frames
    return validate


def check_poses(data: bytes):
    def validate(t: PoseTable):
        n = len(t)
        assert t.angles.shape == (n, 14) and t.joints.shape == (n, 15, 2) and t.time_s.shape == (n,)
        for a in (t.time_s, t.angles, t.joints, t.spread, t.energy):
            if a is not None:
                assert not np.isinf(a).any(), "an infinite value was read (expected finite or NaN)"
        assert t.frame.dtype.kind == "i"
        if t.status is not None:
            assert all(s in STATUSES or s == "" for s in t.status)
        # One table row per non-blank data line (a multi-line quoted cell aside, csv rows are lines).
        text = data.decode("utf-8-sig").replace("\r\n", "\n").replace("\r", "\n")
        rows = [r for r in csv.reader(io.StringIO(text)) if any(c.strip() for c in r)]
        assert n == len(rows) - 1
    return validate


def check_body(m) -> None:
    from pftrack.body.model import CardboardModel, DeformableModel

    assert np.isfinite(m.lengths).all() and (m.lengths >= 0).all()
    assert math.isfinite(m.height_px) and m.height_px > 0
    if isinstance(m, DeformableModel):
        assert np.isfinite(m.local).all() and np.isfinite(m.weights).all()
        assert ((m.weights >= 0) & (m.weights <= 1)).all()
    else:
        assert isinstance(m, CardboardModel) and np.isfinite(m.trapezoids).all()


def check_database(db) -> None:
    assert db.check() is None and len(db) >= 1
    assert math.isfinite(db.fps) and db.fps > 0


def check_gait(g) -> None:
    for a in (g.mean, g.speed_slope, g.components, g.trial_scores, g.noise_std, g.segment_lengths,
              g.bone_lengths_2d):
        assert np.isfinite(a).all()


def check_shape(s) -> None:
    L = s.segment_lengths()
    assert np.isfinite(L).all() and (L > 0).all()


def check_trials(trials) -> None:
    names = [t.trial for t in trials]
    assert len(set(names)) == len(names)
    for t in trials:
        assert t.amc.is_file() and (t.asf is None or t.asf.is_file())
        assert t.fps is None or (math.isfinite(t.fps) and t.fps > 0)
        assert t.frames is None or (isinstance(t.frames, int) and t.frames > 0)


def check_joints(j) -> None:
    assert j.shape == (15, 2) and np.isfinite(j).all()


def json_syntax_bad(data: bytes) -> bool:
    try:
        json.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        return False
    except ValueError:
        return True
    return False


def skeleton_level(e) -> bool:
    """Errors found after parsing, about the skeleton as a whole (no single line to blame)."""
    return "cannot find render joints" in str(e)


# --------------------------------------------------------------------------- seed files

def _head_frames(amc: Path, n: int) -> bytes:
    """The header and the first ``n`` frames of an AMC file, bytes as in the file (LF or CRLF)."""
    out, frames = [], 0
    for line in amc.read_bytes().splitlines(keepends=True):
        s = line.strip()
        if s.isdigit():
            frames += 1
            if frames > n:
                break
        out.append(line)
    return b"".join(out)


@pytest.fixture(scope="module")
def cmu_seeds(work):
    """Small real inputs: both CMU skeletons and 3-frame heads of an LF and a CRLF trial."""
    cmu = require_cmu()
    asfs = {"07": cmu / "07" / "07.asf", "35": cmu / "35" / "35.asf"}
    amcs = {"07": _head_frames(cmu / "07" / "07_01.amc", 3),          # LF
            "35": _head_frames(cmu / "35" / "35_01.amc", 3),          # CRLF
            "35c": _head_frames(cmu / "35" / "30fps" / "35_05.amc", 3)}  # '#' comments
    skels = {k: read_asf(p) for k, p in asfs.items()}
    return {"asf": {k: p.read_bytes() for k, p in asfs.items()}, "asf_paths": asfs,
            "amc": amcs, "skel": skels}


@pytest.fixture(scope="module")
def bvh_seeds(cmu_seeds, work):
    """BVH files the project's exporter writes from the real trials."""
    from pftrack.mocap.bvh_export import write_bvh

    out = {}
    for k, subject in (("07", "07"), ("35", "35")):
        amc_path = write_case(work, cmu_seeds["amc"][k], ".amc", f"seed_{k}.amc")
        skel = cmu_seeds["skel"][subject]
        p = work / f"seed_{k}.bvh"
        write_bvh(p, skel, read_amc(amc_path, skel), fps=120.0)
        out[k] = p.read_bytes()
    return out


@pytest.fixture(scope="module")
def walk_render():
    from pftrack.evaluation.sequences import render_validation_sequence
    from pftrack.render.shapes import get_shape
    from pftrack.synthetic import synthetic_walk

    return render_validation_sequence(synthetic_walk(n_frames=4, fps=30.0), get_shape("m_average"), 30.0,
                                      height_px=100.0, kinds=("deformable", "cardboard"))


@pytest.fixture(scope="module")
def poses_seeds(walk_render):
    seq = walk_render
    n = len(seq)
    body = seq.bodies["deformable"]
    base = PoseTable.from_angles(seq.truth[:, :14], seq.truth[:, 14:], body.lengths, fps=30.0)
    spread = np.abs(np.random.default_rng(0).normal(size=(n, 16)))
    spread[0] = np.nan
    energy = np.linspace(0.5, 2.0, n)
    energy[1] = np.nan
    status = ["ok", "lost", "reinit", "no_silhouette"][:n]
    tracker = PoseTable(base.frame, base.time_s, base.angles.copy(), base.joints.copy(),
                        spread=spread, energy=energy, status=status)
    tracker.angles[-1] = np.nan  # an unknown frame: empty cells
    return {"truth": format_poses_csv(base).encode(), "tracker": format_poses_csv(tracker).encode()}


@pytest.fixture(scope="module")
def body_seeds(walk_render):
    from pftrack.body.model import format_model_json

    return {k: json.loads(format_model_json(m)) for k, m in walk_render.bodies.items()}


@pytest.fixture(scope="module")
def db_seed(work):
    from pftrack.database import build_database
    from pftrack.render.shapes import get_shape
    from pftrack.sideview import to_camera
    from pftrack.synthetic import synthetic_walk

    db = build_database([to_camera(synthetic_walk(n_frames=8, fps=30.0))], [get_shape("m_average")],
                        fps=30.0, height_px=60)
    p = work / "seed_db.npz"
    db.save(p)
    return p.read_bytes()


@pytest.fixture(scope="module")
def gait_seed(work):
    from pftrack.gait.model import load_default_gait_model

    p = work / "seed_gait.json"
    load_default_gait_model().save(p)
    return json.loads(p.read_text())


SHAPE_SEEDS = [{"base": "f_slim", "name": "me", "stature": 0.97, "skirt": True},
               {"sex": "female", "thigh_r": [0.08, 0.05], "coat": True, "coat_length": 1.2}]


@pytest.fixture(scope="module")
def joints_seeds(walk_render):
    j = walk_render.joints[0]
    return [{"joints": {n: [float(x), float(y)] for n, (x, y) in zip(JOINTS, j)}},
            [[float(x), float(y)] for x, y in j]]


@pytest.fixture(scope="module")
def labels_seeds(walk_render):
    """`--init labels.json` files: frames 0 and 1 by joint name, and as joint lists (both forms)."""
    j = walk_render.joints[:2, :15]
    named = [{"joints": {n: [float(x), float(y)] for n, (x, y) in zip(JOINTS, f)}} for f in j]
    lists = [[[float(x), float(y)] for x, y in f] for f in j]
    return [{"frames": named}, {"frames": [{"joints": lists[0]}, lists[1]], "note": "list form"}]


# --------------------------------------------------------------------------- the per-format cases

def run_asf(work, data: bytes):
    p = write_case(work, data, ".asf")
    return expect_parse_or_error("asf", read_asf, p, lambda s: check_skeleton(s), needs_line=True)


def run_amc(work, data: bytes, skel, asf_path: Path):
    p = write_case(work, data, ".amc")
    expect_parse_or_error("amc", lambda q: read_amc(q, skel), p, check_amc(data, skel), needs_line=True)
    n = declared_frames(data)
    expect_parse_or_error("load_motion(amc)", lambda q: load_motion(q, asf=asf_path), p,
                          check_motion(n if n > 0 else None), needs_line=True)


def run_bvh(work, data: bytes):
    p = write_case(work, data, ".bvh")
    expect_parse_or_error("bvh", read_bvh, p, check_bvh(data), needs_line=True)
    expect_parse_or_error("load_motion(bvh)", load_motion, p, check_motion(), needs_line=True,
                          line_optional=skeleton_level)


def run_poses(work, data: bytes):
    p = write_case(work, data, ".csv")
    return expect_parse_or_error("poses.csv", read_poses_csv, p, check_poses(data), needs_line=True)


def _json_case(work, parser, fn, data: bytes, validate):
    p = write_case(work, data, ".json")
    bad = json_syntax_bad(data)
    expect_parse_or_error(parser, fn, p, validate, needs_line=False)
    if bad:  # a JSON syntax error must say where
        try:
            fn(p)
        except PftrackError as e:
            assert getattr(e, "line", None) is not None or "line" in str(e), str(e)


def run_body(work, data: bytes):
    from pftrack.body.model import load_model

    _json_case(work, "body model json", load_model, data, check_body)


def run_gait(work, data: bytes):
    from pftrack.gait.model import GaitModel

    _json_case(work, "gait model json", GaitModel.load, data, check_gait)


def run_shape(work, data: bytes):
    from pftrack.render.shapes import shape_from_json

    _json_case(work, "body shape json", shape_from_json, data, check_shape)


def run_joints(work, data: bytes):
    from pftrack.body.build import read_joints_json

    _json_case(work, "joints json", read_joints_json, data, check_joints)


def expected_labels(data: bytes):
    """The (2, 15, 2) joints a labels file holds, extracted independently of pftrack, or None."""
    try:
        doc = json.loads(data.decode("utf-8"))
        frames = doc["frames"][:2]
        out = []
        for f in frames:
            f = f["joints"] if isinstance(f, dict) and "joints" in f else f
            out.append([f[n] for n in JOINTS] if isinstance(f, dict) else f)
        return np.array(out, float)
    except (ValueError, TypeError, KeyError, IndexError, AttributeError, OverflowError):
        return None


def check_labels(data: bytes):
    def validate(j):
        from pftrack.videotrack import MAX_LABEL_COORD

        assert j.shape == (2, 15, 2) and np.isfinite(j).all() and (np.abs(j) <= MAX_LABEL_COORD).all()
        np.testing.assert_array_equal(j, expected_labels(data))
    return validate


def check_init(data: bytes):
    def validate(s):
        assert s.shape == (2, 16) and np.isfinite(s).all()
        np.testing.assert_array_equal(s[:, 14:], expected_labels(data)[:, 0])   # the root joint
        assert ((s[:, :14] > -180) & (s[:, :14] <= 180)).all()
    return validate


def labels_error_names_the_field(e) -> None:
    """A labels error names the field ('frames', frame k, joint n) or is about the file as a whole."""
    reason = getattr(e, "reason", str(e))
    assert (getattr(e, "line", None) is not None or "frame" in reason or "cannot read" in reason
            or "not found" in reason), f"error does not name the field: {e}"


def run_labels(work, data: bytes):
    from pftrack.videotrack import load_init, read_labels_json

    p = write_case(work, data, ".json")
    expect_parse_or_error("labels json", read_labels_json, p, check_labels(data),
                          check_error=labels_error_names_the_field)
    expect_parse_or_error("labels json -> init states", load_init, p, check_init(data),
                          check_error=labels_error_names_the_field)


def run_db(work, data: bytes):
    from pftrack.database import MotionDatabase

    p = write_case(work, data, ".npz")
    expect_parse_or_error("database npz", MotionDatabase.load, p, check_database)


_trials_dirs = itertools.count()


def run_trials(work, data: bytes):
    """trials.csv in a folder whose 07/ and 35/ link to the real data (nothing copied)."""
    cmu = require_cmu()
    d = work / f"trials{next(_trials_dirs):05d}"
    d.mkdir()
    for sub in ("07", "35"):
        (d / sub).symlink_to((cmu / sub).resolve(), target_is_directory=True)
    (d / "trials.csv").write_bytes(data)
    expect_parse_or_error("trials.csv", lambda q: read_trials_csv(q.parent), d / "trials.csv",
                          check_trials, needs_line=True)


# --------------------------------------------------------------------------- the seeds parse

def test_seed_files_parse(work, cmu_seeds, bvh_seeds, poses_seeds, body_seeds, db_seed, gait_seed,
                          joints_seeds, labels_seeds):
    """The unmutated seeds are valid: the fuzzing starts from files that parse."""
    for data in cmu_seeds["asf"].values():
        assert run_asf(work, data) is not None
    for k, data in cmu_seeds["amc"].items():
        skel = cmu_seeds["skel"][k[:2]]
        p = write_case(work, data, ".amc")
        assert read_amc(p, skel).n_frames == 3
        assert load_motion(p, asf=cmu_seeds["asf_paths"][k[:2]]).n_frames == 3
    for data in bvh_seeds.values():
        p = write_case(work, data, ".bvh")
        assert read_bvh(p).n_frames == 3
    for data in poses_seeds.values():
        assert run_poses(work, data) is not None
    from pftrack.body.model import load_model
    from pftrack.body.build import read_joints_json
    from pftrack.database import MotionDatabase
    from pftrack.gait.model import GaitModel
    from pftrack.render.shapes import shape_from_json

    for doc in body_seeds.values():
        load_model(write_case(work, dump_json(doc), ".json"))
    MotionDatabase.load(write_case(work, db_seed, ".npz"))
    GaitModel.load(write_case(work, dump_json(gait_seed), ".json"))
    for doc in SHAPE_SEEDS:
        shape_from_json(write_case(work, dump_json(doc), ".json"))
    for doc in joints_seeds:
        read_joints_json(write_case(work, dump_json(doc), ".json"))
    from pftrack.videotrack import read_labels_json

    for doc in labels_seeds:
        data = dump_json(doc)
        np.testing.assert_array_equal(read_labels_json(write_case(work, data, ".json")), expected_labels(data))
    assert read_trials_csv(CMU_DIR)


# --------------------------------------------------------------------------- deterministic sweep

@pytest.mark.parametrize("op", TEXT_OPS + WHOLE_FILE_OPS)
def test_every_mutation_of_mocap_files(op, work, cmu_seeds, bvh_seeds):
    """Each mutation op at a few positions of each ASF, AMC and BVH seed."""
    for s in range(SWEEP):
        for data in cmu_seeds["asf"].values():
            run_asf(work, mutate_text(data, op, s))
        for k, data in cmu_seeds["amc"].items():
            run_amc(work, mutate_text(data, op, s), cmu_seeds["skel"][k[:2]], cmu_seeds["asf_paths"][k[:2]])
        for data in bvh_seeds.values():
            run_bvh(work, mutate_text(data, op, s))


@pytest.mark.parametrize("op", TEXT_OPS + WHOLE_FILE_OPS)
def test_every_mutation_of_project_files(op, work, poses_seeds, body_seeds, gait_seed, joints_seeds,
                                         labels_seeds):
    """Each mutation op on poses.csv and on the text of every JSON format."""
    for s in range(SWEEP):
        for data in poses_seeds.values():
            run_poses(work, mutate_text(data, op, s))
        for doc in body_seeds.values():
            run_body(work, mutate_text(dump_json(doc), op, s))
        run_gait(work, mutate_text(dump_json(gait_seed), op, s))
        for doc in SHAPE_SEEDS:
            run_shape(work, mutate_text(dump_json(doc), op, s))
        for doc in joints_seeds:
            run_joints(work, mutate_text(dump_json(doc), op, s))
        for doc in labels_seeds:
            run_labels(work, mutate_text(dump_json(doc), op, s))


@pytest.mark.parametrize("op", TEXT_OPS + WHOLE_FILE_OPS)
def test_every_mutation_of_trials_csv(op, work):
    cmu = require_cmu()
    data = (cmu / "trials.csv").read_bytes()
    for s in range(SWEEP):
        run_trials(work, mutate_text(data, op, s))


def test_missing_and_unreadable_files(work):
    """A path that does not exist, or is a folder, is a PftrackError naming it, for every reader."""
    from pftrack.body.build import read_joints_json
    from pftrack.body.model import load_model
    from pftrack.database import MotionDatabase
    from pftrack.gait.model import GaitModel
    from pftrack.render.shapes import shape_from_json
    from pftrack.videotrack import load_init, read_labels_json

    readers = {"labels json": read_labels_json, "labels json -> init states": load_init, "asf": read_asf, "bvh": read_bvh, "poses.csv": read_poses_csv, "body model json": load_model,
               "database npz": MotionDatabase.load, "gait model json": GaitModel.load,
               "body shape json": shape_from_json, "joints json": read_joints_json,
               "load_motion(bvh)": load_motion}
    folder = work / "a_folder.bvh"
    folder.mkdir(exist_ok=True)
    for name, fn in readers.items():
        for p in (work / "does_not_exist.bvh", folder):
            expect_parse_or_error(name, fn, p, lambda r: pytest.fail(f"{name} read a missing file"))


# --------------------------------------------------------------------------- hypothesis: mutated files

@FUZZ
@given(ops=OPS, which=st.sampled_from(["07", "35"]))
def test_fuzz_asf(work, cmu_seeds, ops, which):
    run_asf(work, apply_mutations(cmu_seeds["asf"][which], ops))


@FUZZ
@given(ops=OPS, which=st.sampled_from(["07", "35", "35c"]))
def test_fuzz_amc(work, cmu_seeds, ops, which):
    run_amc(work, apply_mutations(cmu_seeds["amc"][which], ops), cmu_seeds["skel"][which[:2]],
            cmu_seeds["asf_paths"][which[:2]])


@FUZZ
@given(ops=OPS, which=st.sampled_from(["07", "35"]))
def test_fuzz_bvh(work, bvh_seeds, ops, which):
    run_bvh(work, apply_mutations(bvh_seeds[which], ops))


@FUZZ
@given(ops=OPS, which=st.sampled_from(["truth", "tracker"]))
def test_fuzz_poses_csv(work, poses_seeds, ops, which):
    run_poses(work, apply_mutations(poses_seeds[which], ops))


@FUZZ
@given(ops=OPS)
def test_fuzz_trials_csv(work, ops):
    cmu = require_cmu()
    run_trials(work, apply_mutations((cmu / "trials.csv").read_bytes(), ops))


JSON_MUT = st.tuples(st.integers(0, 2 ** 32 - 1), st.lists(st.tuples(st.sampled_from(TEXT_OPS),
                                                                      st.integers(0, 2 ** 32 - 1)),
                                                            max_size=1))


@FUZZ
@given(mut=JSON_MUT, kind=st.sampled_from(["deformable", "cardboard"]))
def test_fuzz_body_model_json(work, body_seeds, mut, kind):
    seed, ops = mut
    run_body(work, apply_mutations(dump_json(mutate_json(body_seeds[kind], seed)), ops))


@FUZZ
@given(mut=JSON_MUT)
def test_fuzz_gait_model_json(work, gait_seed, mut):
    seed, ops = mut
    run_gait(work, apply_mutations(dump_json(mutate_json(gait_seed, seed)), ops))


@FUZZ
@given(mut=JSON_MUT, which=st.sampled_from([0, 1]))
def test_fuzz_body_shape_json(work, mut, which):
    seed, ops = mut
    run_shape(work, apply_mutations(dump_json(mutate_json(SHAPE_SEEDS[which], seed)), ops))


@FUZZ
@given(mut=JSON_MUT, which=st.sampled_from([0, 1]))
def test_fuzz_joints_json(work, joints_seeds, mut, which):
    seed, ops = mut
    run_joints(work, apply_mutations(dump_json(mutate_json(joints_seeds[which], seed)), ops))


@FUZZ
@given(mut=JSON_MUT, which=st.sampled_from([0, 1]))
def test_fuzz_labels_json(work, labels_seeds, mut, which):
    seed, ops = mut
    run_labels(work, apply_mutations(dump_json(mutate_json(labels_seeds[which], seed)), ops))


def _labels_doc(edit):
    """A labels document with one named, hand-made damage."""
    f = {n: [10.0 + i, 20.0 + i] for i, n in enumerate(JOINTS)}
    doc = {"frames": [{"joints": dict(f)}, {"joints": dict(f)}]}
    j1 = doc["frames"][1]["joints"]
    if edit == "missing joint":
        del j1["l_knee"]
    elif edit == "unknown joint":
        j1["l_toe"] = [1.0, 2.0]
    elif edit == "string coordinate":
        j1["r_wrist"] = ["10", 20]
    elif edit == "bool coordinate":
        j1["r_wrist"] = [True, 20]
    elif edit == "NaN":
        j1["neck"] = [float("nan"), 3.0]
    elif edit == "Infinity":
        j1["neck"] = [float("inf"), 3.0]
    elif edit == "huge float":
        j1["neck"] = [1e300, 3.0]
    elif edit == "huge integer":
        j1["neck"] = [10 ** 400, 3]
    elif edit == "three values":
        j1["neck"] = [1.0, 2.0, 3.0]
    elif edit == "null joint":
        j1["neck"] = None
    elif edit == "joints not an object":
        doc["frames"][1]["joints"] = "all of them"
    elif edit == "list of 14":
        doc["frames"][1] = [[1.0, 2.0]] * 14
    elif edit == "one frame":
        del doc["frames"][1]
    elif edit == "frames an object":
        doc["frames"] = {"0": doc["frames"][0]}
    elif edit == "no frames":
        doc = {"joints": f}
    elif edit == "top-level list":
        doc = [doc]
    return doc


LABEL_DAMAGE = {
    "missing joint": "frame 1: missing joint(s) l_knee", "unknown joint": "frame 1: unknown joint name(s) 'l_toe'",
    "string coordinate": "frame 1: joint r_wrist: expected [x, y]", "bool coordinate": "frame 1: joint r_wrist",
    "NaN": "frame 1: joint neck", "Infinity": "frame 1: joint neck", "huge float": "frame 1: joint neck",
    "huge integer": "frame 1: joint neck", "three values": "frame 1: joint neck", "null joint": "frame 1: joint neck",
    "joints not an object": "frame 1: expected 'joints'", "list of 14": "frame 1: expected 'joints'",
    "one frame": "'frames' has 1 entry", "frames an object": "missing field 'frames'",
    "no frames": "missing field 'frames'", "top-level list": "missing field 'frames'",
}


@pytest.mark.parametrize("edit", sorted(LABEL_DAMAGE))
def test_labels_json_damage_names_the_file_and_the_field(work, edit):
    from pftrack.errors import ParseError
    from pftrack.videotrack import load_init, read_labels_json

    p = write_case(work, json.dumps(_labels_doc(edit)).encode(), ".json")
    for reader in (read_labels_json, load_init):
        with pytest.raises(ParseError) as e:
            reader(p)
        assert str(e.value).startswith(f"{p}: ") and LABEL_DAMAGE[edit] in str(e.value), str(e.value)
    COUNTER.add("labels json", "error")


def _npz_members(data: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


DB_EDITS = ("truncate", "flip", "nan_angles", "inf_features", "huge_root", "drop_member", "reshape",
            "seq_shift", "frame_shuffle", "header_garbage", "header_version", "header_no_sequences",
            "header_fps", "header_bad_sequence", "empty", "not_zip", "pickle_object")


def mutate_db(data: bytes, edit: str, seed: int) -> bytes:
    r = random.Random(seed)
    if edit == "truncate":
        return data[:r.randrange(len(data) + 1)]
    if edit == "flip":
        b = bytearray(data)
        for _ in range(r.randint(1, 3)):
            i = r.randrange(len(b))
            b[i] ^= r.randint(1, 255)
        return bytes(b)
    if edit == "empty":
        return b""
    if edit == "not_zip":
        return b"angles,root\n1,2\n"
    a = _npz_members(data)
    header = json.loads(str(a["header"]))
    n = len(a["angles"])
    i = r.randrange(n)
    if edit == "nan_angles":
        a["angles"][i, r.randrange(14)] = np.nan
    elif edit == "inf_features":
        a["features"][i, r.randrange(a["features"].shape[1])] = np.inf
    elif edit == "huge_root":
        a["root"] = a["root"].astype(np.float64)
        a["root"][i] = 1e308 * 10  # inf in float64, and float32 on load
    elif edit == "drop_member":
        del a[r.choice(sorted(a))]
    elif edit == "reshape":
        k = r.choice(["angles", "root", "features", "seq", "frame", "lengths"])
        a[k] = a[k][: max(0, len(a[k]) - 1)]
    elif edit == "seq_shift":
        a["seq"] = a["seq"] + 1
    elif edit == "frame_shuffle":
        a["frame"] = a["frame"][::-1].copy()
    elif edit == "header_garbage":
        a["header"] = np.array("{not json")
    elif edit == "header_version":
        header["version"] = r.choice([0, 2, "1", None])
    elif edit == "header_no_sequences":
        header.pop("sequences")
    elif edit == "header_fps":
        header["fps"] = r.choice(["fast", None, -30.0, 0.0, float("nan"), float("inf"), [30]])
    elif edit == "header_bad_sequence":
        s = header["sequences"][0]
        field = r.choice(sorted(s))
        s[field] = r.choice([None, "x", -1, 10 ** 9, 1.5, [1]])
    elif edit == "pickle_object":
        a["angles"] = np.array([object()] * 3, dtype=object)
    if edit.startswith("header_") and edit != "header_garbage":
        a["header"] = np.array(json.dumps(header))
    if edit == "pickle_object":
        buf = io.BytesIO()
        np.savez(buf, **a)  # an object array needs pickle; the loader must refuse it
        return buf.getvalue()
    return _npz_bytes(a)


@pytest.mark.parametrize("edit", DB_EDITS)
def test_every_database_edit(work, db_seed, edit):
    for s in range(SWEEP):
        run_db(work, mutate_db(db_seed, edit, s))


@FUZZ
@given(edits=st.lists(st.tuples(st.sampled_from(DB_EDITS), st.integers(0, 2 ** 32 - 1)), min_size=1, max_size=2))
def test_fuzz_database(work, db_seed, edits):
    data = db_seed
    for edit, seed in edits:
        try:
            data = mutate_db(data, edit, seed)
        except Exception:  # noqa: BLE001 - the mutator (not the loader) failed on a broken file
            break  # a structured edit of an already broken file: test what we have
    run_db(work, data)


# --------------------------------------------------------------------------- hypothesis: generated input

@FUZZ
@given(data=st.binary(max_size=400))
def test_fuzz_arbitrary_bytes(work, cmu_seeds, data):
    """Arbitrary bytes given to every reader."""
    run_asf(work, data)
    run_amc(work, data, cmu_seeds["skel"]["07"], cmu_seeds["asf_paths"]["07"])
    run_bvh(work, data)
    run_poses(work, data)
    run_body(work, data)
    run_gait(work, data)
    run_shape(work, data)
    run_joints(work, data)
    run_labels(work, data)
    run_db(work, data)


NUMBER_TOKENS = st.sampled_from(["0", "1", "-2.5", "1e308", "1e400", "nan", "inf", "3", "²", "١", "1e9",
                                 "x", "", "+1", "-0"])
AMC_BONES = ["root", "lowerback", "rfemur", "rtibia", "lfemur", "head", "rclavicle", "nobone"]


@FUZZ
@given(lines=st.lists(st.one_of(
    st.builds(lambda n: str(n), st.integers(-2, 5)),
    st.sampled_from([":FULLY-SPECIFIED", ":DEGREES", ":RADIANS", ":OTHER", "# comment", ""]),
    st.builds(lambda b, v: " ".join([b] + v), st.sampled_from(AMC_BONES), st.lists(NUMBER_TOKENS, max_size=7)),
    NUMBER_TOKENS), max_size=30))
def test_fuzz_amc_grammar(work, cmu_seeds, lines):
    """AMC files built from the format's own tokens (frame numbers, keywords, bone lines)."""
    data = "\n".join(lines).encode()
    run_amc(work, data, cmu_seeds["skel"]["07"], cmu_seeds["asf_paths"]["07"])


BVH_WORDS = st.sampled_from(["HIERARCHY", "ROOT", "JOINT", "End", "Site", "{", "}", "OFFSET", "CHANNELS",
                             "Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation",
                             "MOTION", "Frames:", "Frame", "Time:", "hip", "knee", "6", "3", "0", "7", "²",
                             "1.5", "-1e9", "1e400", "nan", "0.0083333"])


@FUZZ
@given(lines=st.lists(st.lists(BVH_WORDS, max_size=8).map(" ".join), max_size=25))
def test_fuzz_bvh_grammar(work, lines):
    """BVH files built from the format's own words."""
    run_bvh(work, ("\n".join(lines)).encode())


@FUZZ
@given(values=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=16, max_size=16),
       n=st.integers(1, 3))
def test_poses_csv_round_trip(work, values, n):
    """Any floats written by the writer read back: finite to 6 digits, non-finite as NaN (empty cell)."""
    v = np.array(values)
    angles = np.tile(v[:14], (n, 1))
    joints = np.tile(np.r_[v, v[:14]].reshape(15, 2), (n, 1, 1))
    table = PoseTable(frame=np.arange(n), time_s=np.arange(n) / 30.0, angles=angles, joints=joints,
                      spread=np.tile(v, (n, 1)), energy=np.full(n, v[0]), status=["ok"] * n)
    p = write_case(work, format_poses_csv(table).encode(), ".csv")
    back = expect_parse_or_error("poses.csv", read_poses_csv, p, needs_line=True)
    assert back is not None
    for a, b in ((table.angles, back.angles), (table.joints, back.joints), (table.spread, back.spread),
                 (table.energy, back.energy)):
        fin = np.isfinite(a)
        assert np.isnan(b[~fin]).all()
        np.testing.assert_allclose(b[fin], a[fin], rtol=1e-5, atol=0)


@FUZZ
@given(cells=st.lists(st.text(max_size=6), min_size=1, max_size=60), header_cut=st.integers(0, 70))
def test_fuzz_poses_csv_cells(work, poses_seeds, cells, header_cut):
    """A real header, then rows of arbitrary text cells (and headers with columns cut off)."""
    header = poses_seeds["tracker"].split(b"\n", 1)[0].decode().split(",")
    head = ",".join(header[:len(header) - header_cut] if header_cut < len(header) else header)
    row = ",".join(c.replace("\n", " ") for c in cells)
    data = (head + "\n" + row + "\n").encode("utf-8", "surrogatepass")
    run_poses(work, data)


@pytest.mark.parametrize("text", ['{"a": ' + "9" * 5000 + "}", "[" * 100000 + "]" * 100000])
def test_json_python_refuses_is_a_parse_error(tmp_path, text):
    """Python's own limits (4,300-digit integers, recursion depth) become the project's error."""
    from pftrack.errors import ParseError
    from pftrack.fileio import read_json

    p = tmp_path / "x.json"
    p.write_text(text)
    with pytest.raises(ParseError, match="x.json"):
        read_json(p)
