"""Body models (DM, CM): building, posing, JSON files, and the pose-scoring entry point."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from pftrack.angles import wrap_deg
from pftrack.body import (CardboardModel, DeformableModel, PoseScorer, build_from_annotation, build_from_render,
                          load_model, model_to_dict, polygons, read_joints_json, save_model)
from pftrack.body.build import hidden_limbs, read_mask_png, split_parts
from pftrack.errors import ParseError, PftrackError
from pftrack.likelihood import rasterize
from pftrack.outputs import write_render
from pftrack.pose import BONE_INDEX as BI, JOINTS, PARTS, angles_from_joints, pack_state
from pftrack.posesio import read_poses_csv
from pftrack.render.renderer import render_sequence
from pftrack.render.shapes import get_shape
from pftrack.synthetic import synthetic_walk

from conftest import require_cmu

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def walk(tmp_path_factory) -> Path:
    """A synthetic walk rendered with part masks: 32 frames, person 200 px tall."""
    d = tmp_path_factory.mktemp("walk")
    write_render(d, render_sequence(synthetic_walk(32), get_shape("m_average"), height_px=200, parts=True))
    return d


@pytest.fixture(scope="module")
def truth(walk):
    return read_poses_csv(walk / "truth.csv")


@pytest.fixture(scope="module")
def dm(walk):
    return build_from_render(walk, 0, "deformable")


@pytest.fixture(scope="module")
def cm(walk):
    return build_from_render(walk, 0, "cardboard")


def state_of(truth, f) -> np.ndarray:
    return pack_state(truth.angles[f], truth.joints[f, 0])


def frame_mask(walk, f) -> np.ndarray:
    return read_mask_png(walk / "frames" / f"{f:06d}.png")


def iou(a, b) -> float:
    a, b = np.asarray(a) != 0, np.asarray(b) != 0
    return float((a & b).sum() / (a | b).sum())


def is_simple(poly) -> bool:
    """No two non-adjacent edges of the closed polygon cross (proper intersections)."""
    p = np.asarray(poly, float)
    q = np.roll(p, -1, axis=0)
    k = len(p)

    def orient(a, b, c):
        return np.sign((b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1])
                       - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0]))

    a, b, c, d = p[:, None], q[:, None], p[None], q[None]
    cross = (orient(a, b, c) * orient(a, b, d) < 0) & (orient(c, d, a) * orient(c, d, b) < 0)
    i, j = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    adjacent = (np.abs(i - j) <= 1) | (np.abs(i - j) == k - 1)
    return not (cross & ~adjacent).any()


def test_is_simple_detects_a_bow_tie():
    assert is_simple([[0, 0], [4, 0], [4, 4], [0, 4]])
    assert not is_simple([[0, 0], [4, 4], [4, 0], [0, 4]])


# -- posing ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["deformable", "cardboard"])
def test_pose_round_trip_joints_give_back_the_state(walk, truth, kind):
    model = build_from_render(walk, 3, kind)
    rng = np.random.default_rng(1)
    states = np.repeat(state_of(truth, 3)[None], 20, 0)
    states[:, :14] += rng.uniform(-40, 40, (20, 14))
    states[:, 14:] += rng.uniform(-30, 30, (20, 2))
    angles, lengths, root = angles_from_joints(model.joints(states))
    np.testing.assert_allclose(wrap_deg(angles - states[:, :14]), 0, atol=1e-9)
    np.testing.assert_allclose(root, states[:, 14:], atol=1e-9)
    np.testing.assert_allclose(lengths, np.broadcast_to(model.lengths, lengths.shape), atol=1e-9)
    # The model's lengths are the source frame's true bone lengths.
    np.testing.assert_allclose(model.lengths, angles_from_joints(truth.joints[3])[1], atol=1e-9)
    polys = polygons(model, states)
    assert polys.shape == ((20, 5, 64, 2) if kind == "deformable" else (20, 10, 4, 2))
    # Vectorised posing equals posing one state at a time.
    np.testing.assert_allclose(polys[7], polygons(model, states[7])[0], atol=1e-12)


def test_deformable_at_its_source_pose_reproduces_each_part_mask(walk, truth):
    model = build_from_render(walk, 6)
    polys = polygons(model, state_of(truth, 6)[None])[0]
    for i, p in enumerate(PARTS):
        part = read_mask_png(walk / "parts" / p / "000006.png")
        assert iou(rasterize(polys[i], part.shape), part) >= 0.85, p


def test_binding_weights_blend_only_around_the_middle_joint(dm, truth):
    w = dm.weights[PARTS.index("r_leg")]
    assert w.min() == 0.0 and w.max() == 1.0
    assert ((w > 0.05) & (w < 0.95)).sum() >= 4  # a band, not a hard switch
    # Vertices near the hip follow the thigh, vertices near the ankle the shin.
    poly = polygons(dm, state_of(truth, 0)[None])[0, PARTS.index("r_leg")]
    j = truth.joints[0]
    near_hip = np.linalg.norm(poly - j[JOINTS.index("r_hip")], axis=1) < 15
    near_ankle = np.linalg.norm(poly - j[JOINTS.index("r_ankle")], axis=1) < 15
    assert near_hip.any() and near_ankle.any()
    assert (w[near_hip] == 0).all() and (w[near_ankle] == 1).all()


@pytest.mark.parametrize("part, b1, b2, sign, max_flex", [
    ("r_leg", "r_thigh", "r_shin", -1, 75), ("l_leg", "l_thigh", "l_shin", -1, 75),
    ("r_arm", "r_upper_arm", "r_forearm", 1, 60), ("l_arm", "l_upper_arm", "l_forearm", 1, 60)])
@pytest.mark.parametrize("source", [0, 6, 12])
def test_limbs_bend_without_gaps_or_self_intersection(walk, part, b1, b2, sign, max_flex, source):
    model = build_from_render(walk, source)
    s0 = np.array(model.source["state"])
    i = PARTS.index(part)
    rest = polygons(model, s0[None])[0, i]
    rest_step = np.linalg.norm(rest - np.roll(rest, -1, 0), axis=1).max()
    states = []
    for thigh in (-25.0, 0.0, 25.0):
        for flex in np.arange(0, max_flex + 1, 5.0):  # knee bends back, elbow forward
            s = s0.copy()
            s[BI[b1]], s[BI[b2]] = thigh, thigh + sign * flex
            states.append(s)
    for s, poly in zip(states, polygons(model, np.array(states))[:, i]):
        step = np.linalg.norm(poly - np.roll(poly, -1, 0), axis=1).max()
        assert step <= 2.0 * rest_step, (s[BI[b1]], s[BI[b2]], step, rest_step)
        assert is_simple(poly), (s[BI[b1]], s[BI[b2]])


def test_scaled_model_poses_scaled(dm, cm, truth):
    s = state_of(truth, 4)[None].copy()
    for model in (dm, cm):
        half = model.scaled(0.5)
        s2 = s.copy()
        s2[:, 14:] *= 0.5
        np.testing.assert_allclose(polygons(half, s2), 0.5 * polygons(model, s), atol=1e-9)
        assert half.height_px == 0.5 * model.height_px and half.kind == model.kind
    with pytest.raises(ValueError):
        dm.scaled(0)


# -- overlap with the rendered silhouettes ----------------------------------------------------------

def test_models_overlap_the_rendered_silhouette_at_own_and_other_frames(walk, truth):
    k = 2
    dm, cm = (build_from_render(walk, k, kind) for kind in ("deformable", "cardboard"))
    res = {}
    for f in (k, k + 5, k + 10, k + 20):
        mask = frame_mask(walk, f)
        s = state_of(truth, f)[None]
        res[f] = (iou(rasterize(polygons(dm, s)[0], mask.shape), mask),
                  iou(rasterize(polygons(cm, s)[0], mask.shape), mask))
    for f, (d, c) in res.items():
        assert d >= 0.9, (f, res)
        assert c >= 0.75, (f, res)   # CM measured ~0.85 (no feet, straight patches)
        assert d > c + 0.03, (f, res)


def test_models_from_real_mocap_overlap_other_frames(tmp_path):
    cmu = require_cmu()
    from pftrack.mocap.load import load_motion
    from pftrack.motion3d import resample
    from pftrack.sideview import to_camera

    amc = cmu / "07" / "07_01.amc"
    if not amc.is_file():
        pytest.skip(f"{amc} not found")
    cam = resample(to_camera(load_motion(amc, asf=cmu / "07" / "07.asf")), 30.0)
    res = render_sequence(cam, get_shape("m_average"), height_px=200, parts=True)
    write_render(tmp_path, res)
    table = read_poses_csv(tmp_path / "truth.csv")
    model = build_from_render(tmp_path, 10)
    ious = []
    for f in (10, 15, 20):
        mask = read_mask_png(tmp_path / "frames" / f"{f:06d}.png")
        ious.append(iou(rasterize(polygons(model, state_of(table, f)[None])[0], mask.shape), mask))
    # Real 3D motion: the 2D bone lengths change a little out of the sagittal plane.
    assert min(ious) >= 0.85, ious


# -- JSON --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["deformable", "cardboard"])
def test_json_round_trip(walk, truth, tmp_path, kind):
    model = build_from_render(walk, 1, kind)
    path = tmp_path / "body.json"
    save_model(model, path)
    back = load_model(path)
    assert type(back) is type(model) and back.K == model.K and back.height_px == model.height_px
    assert back.source["frame"] == 1 and len(back.source["state"]) == 16
    s = np.stack([state_of(truth, f) for f in (1, 9, 17)])
    np.testing.assert_allclose(polygons(back, s), polygons(model, s), atol=1e-4)
    assert not list(tmp_path.glob(".body.json.*"))  # atomic write leaves no temporary file


def _bad(tmp_path, text, name="bad.json") -> str:
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(ParseError) as e:
        load_model(p)
    assert str(p) in str(e.value)
    return str(e.value)


def test_bad_model_files_give_parse_errors_naming_file_and_field(walk, tmp_path):
    with pytest.raises(ParseError, match="file not found"):
        load_model(tmp_path / "missing.json")
    assert "JSON" in _bad(tmp_path, "{not json")
    assert "format" in _bad(tmp_path, json.dumps({"format": "something-else"}))
    good = model_to_dict(build_from_render(walk, 0))
    assert "version" in _bad(tmp_path, json.dumps({**good, "version": 99}))
    assert "kind" in _bad(tmp_path, json.dumps({**good, "kind": "plasticine"}))
    assert "lengths" in _bad(tmp_path, json.dumps({**good, "lengths": [1.0] * 13}))
    parts = {k: v for k, v in good["parts"].items() if k != "l_arm"}
    assert "l_arm" in _bad(tmp_path, json.dumps({**good, "parts": parts}))
    p = json.loads(json.dumps(good))
    p["parts"]["torso"]["local"] = p["parts"]["torso"]["local"][:-1]
    assert "parts.torso.local" in _bad(tmp_path, json.dumps(p))
    p = json.loads(json.dumps(good))
    p["parts"]["r_leg"]["weights"][0] = 1.5
    assert "r_leg.weights" in _bad(tmp_path, json.dumps(p))
    p = json.loads(json.dumps(good))
    p["parts"]["r_leg"]["weights"][0] = float("nan")
    assert "non-finite" in _bad(tmp_path, json.dumps(p))
    cm = model_to_dict(build_from_render(walk, 0, "cardboard"))
    traps = {k: v for k, v in cm["trapezoids"].items() if k != "r_shin"}
    assert "r_shin" in _bad(tmp_path, json.dumps({**cm, "trapezoids": traps}))


# -- from an annotated frame -------------------------------------------------------------------------

def _joints_file(tmp_path, joints, as_list=False) -> Path:
    p = tmp_path / ("jl.json" if as_list else "jd.json")
    if as_list:
        p.write_text(json.dumps([list(map(float, xy)) for xy in joints]))
    else:
        p.write_text(json.dumps({"joints": {n: list(map(float, joints[i])) for i, n in enumerate(JOINTS)}}))
    return p


def test_annotated_frame_builds_a_model_that_fits_it(walk, truth, tmp_path):
    f = 10
    mask_png = walk / "frames" / f"{f:06d}.png"
    jd, jl = _joints_file(tmp_path, truth.joints[f]), _joints_file(tmp_path, truth.joints[f], as_list=True)
    np.testing.assert_array_equal(read_joints_json(jd), read_joints_json(jl))
    dm = build_from_annotation(mask_png, jd)
    np.testing.assert_array_equal(dm.local, build_from_annotation(mask_png, jl).local)
    cm = build_from_annotation(mask_png, jd, kind="cardboard")
    assert isinstance(dm, DeformableModel) and isinstance(cm, CardboardModel)
    mask = frame_mask(walk, f)
    s = state_of(truth, f)[None]
    assert iou(rasterize(polygons(dm, s)[0], mask.shape), mask) >= 0.9
    assert iou(rasterize(polygons(cm, s)[0], mask.shape), mask) >= 0.7
    # The split covers the silhouette and gives each part something.
    parts = split_parts(mask, truth.joints[f])
    np.testing.assert_array_equal(np.logical_or.reduce(list(parts.values())), mask)


def test_hidden_arm_is_replicated_from_the_visible_one(walk, truth, tmp_path):
    f = 22  # the far (left) arm swings back behind the trunk, the near one is out in front
    mask = frame_mask(walk, f)
    mask_png = walk / "frames" / f"{f:06d}.png"
    assert hidden_limbs(split_parts(mask, truth.joints[f])) == {"l_arm": "r_arm"}
    jd = _joints_file(tmp_path, truth.joints[f])
    dm = build_from_annotation(mask_png, jd)
    assert dm.source["replicated"] == {"l_arm": "r_arm"}
    la, ra = PARTS.index("l_arm"), PARTS.index("r_arm")
    np.testing.assert_array_equal(dm.local[la], dm.local[ra])
    # The copy sits on the hidden arm's own bones: it covers that arm's true (rendered) extent.
    true_l_arm = read_mask_png(walk / "parts" / "l_arm" / f"{f:06d}.png")
    for model in (dm, build_from_annotation(mask_png, jd, kind="cardboard")):
        polys = polygons(model, state_of(truth, f)[None])[0]
        sel = [la] if model.kind == "deformable" else [BI["l_upper_arm"], BI["l_forearm"]]
        assert iou(rasterize(polys[sel], mask.shape), true_l_arm) >= 0.5, model.kind


def test_bad_joints_files_give_parse_errors(tmp_path, walk):
    def bad(text, needle):
        p = tmp_path / "j.json"
        p.write_text(text)
        with pytest.raises(ParseError) as e:
            read_joints_json(p)
        assert str(p) in str(e.value) and needle in str(e.value), str(e.value)

    bad("{", "JSON")
    bad(json.dumps({"points": []}), "joints")
    bad(json.dumps([[0, 0]] * 14), "15")
    bad(json.dumps({"joints": {n: [0, 0] for n in JOINTS[:-1]}}), "r_wrist")
    bad(json.dumps({"joints": {**{n: [0, 0] for n in JOINTS}, "l_knew": [1, 1]}}), "l_knew")
    bad(json.dumps({"joints": {**{n: [0, 0] for n in JOINTS}, "neck": ["a", 1]}}), "neck")
    with pytest.raises(ParseError, match="file not found"):
        read_joints_json(tmp_path / "none.json")
    with pytest.raises(ParseError, match="not a readable image"):
        (tmp_path / "m.png").write_text("no png")
        build_from_annotation(tmp_path / "m.png", tmp_path / "none.json")


def test_render_folder_errors(tmp_path, walk):
    with pytest.raises(PftrackError, match="not found"):
        build_from_render(tmp_path / "nowhere")
    with pytest.raises(PftrackError, match="--parts"):
        build_from_render(tmp_path)
    with pytest.raises(PftrackError, match="no frame 999"):
        build_from_render(walk, 999)
    with pytest.raises(PftrackError, match="kind"):
        build_from_render(walk, 0, "plasticine")


# -- scoring -----------------------------------------------------------------------------------------

def test_invalid_states_get_the_invalid_energy(walk, truth, dm, cm):
    for model in (dm, cm):
        sc = PoseScorer(frame_mask(walk, 8), model)
        s0 = state_of(truth, 8)
        bad = np.repeat(s0[None], 6, 0)
        bad[0, 3] = np.nan
        bad[1, 14] = np.inf
        bad[2, 5] = -np.inf
        bad[3, 14] += 5000.0       # wholly outside the region
        bad[4, 15] = 1e12          # beyond the likelihood's coordinate limit
        bad[5, :14] = 1e300        # absurd but finite angles: scored or invalid, never a crash
        e = sc.score(np.vstack([s0[None], bad]))
        assert e.shape == (7,) and np.isfinite(e).all()
        assert e[0] < sc.invalid_energy
        np.testing.assert_array_equal(e[1:6], sc.invalid_energy)
        assert e[6] <= sc.invalid_energy
        assert sc.score(s0).shape == (1,) and sc.score_one(s0) == e[0]
    with pytest.raises(ValueError):
        sc.score(np.zeros((3, 15)))


def test_the_likelihood_is_informative_about_the_true_pose(walk, truth, dm):
    steps = np.array([-4.0, -2.0, 0.0, 2.0, 4.0])
    singles = [14, 15] + [BI[b] for b in ("torso", "l_thigh", "l_shin", "r_thigh", "r_shin")]
    combos = [(14, 15), (BI["r_thigh"], BI["r_shin"]), (BI["l_thigh"], BI["r_thigh"])]
    for f in (10, 20):  # the model is built from frame 0
        sc = PoseScorer(frame_mask(walk, f), dm)
        s0 = state_of(truth, f)
        for i in singles:
            s = np.repeat(s0[None], len(steps), 0)
            s[:, i] += steps
            best = steps[np.argmin(sc.score(s))]
            assert abs(best) <= 2.0, (f, i, best)
        for i, j in combos:
            di, dj = (g.ravel() for g in np.meshgrid(steps, steps, indexing="ij"))
            s = np.repeat(s0[None], len(di), 0)
            s[:, i] += di
            s[:, j] += dj
            k = np.argmin(sc.score(s))
            assert abs(di[k]) <= 2.0 and abs(dj[k]) <= 2.0, (f, i, j, di[k], dj[k])


# -- command line and example ------------------------------------------------------------------------

def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pftrack", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_body_build(walk, truth, tmp_path):
    out = tmp_path / "dm.json"
    r = run("body", "build", "--from-render", str(walk), "--frame", "4", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert load_model(out).source["frame"] == 4
    jd = _joints_file(tmp_path, truth.joints[4])
    r = run("body", "build", "--mask", str(walk / "frames" / "000004.png"), "--joints", str(jd),
            "--model", "cardboard", "--out", str(tmp_path / "cm.json"))
    assert r.returncode == 0, r.stderr
    assert load_model(tmp_path / "cm.json").kind == "cardboard"
    r = run("body", "build", "--mask", str(walk / "frames" / "000004.png"), "--out", str(tmp_path / "x.json"))
    assert r.returncode == 2 and "--joints" in r.stderr and "Traceback" not in r.stderr
    r = run("body", "build", "--from-render", str(tmp_path / "nowhere"), "--out", str(tmp_path / "x.json"))
    assert r.returncode == 2 and "not found" in r.stderr and "Traceback" not in r.stderr


def test_cli_bench_likelihood_json():
    r = run("bench", "likelihood", "--particles", "30", "--repeats", "1", "--json")
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["particles"] == 30 and res["numba_parallel"] > 0


def test_example_figure_script_runs(tmp_path):
    out = tmp_path / "fig.png"
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "body_model_figure.py"), "--out", str(out),
                        "--frames", "0", "6"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert cv2.imread(str(out)) is not None and "IoU deformable" in r.stdout


def _walk_seq(shape_name, n=10):
    from pftrack.evaluation.sequences import render_validation_sequence
    from pftrack.gait.model import load_default_gait_model
    from pftrack.gait.sample import sample_walk
    from pftrack.render.shapes import get_shape

    walk = sample_walk(load_default_gait_model(), n, 30.0, np.random.default_rng([4, 1]))
    return render_validation_sequence(walk, get_shape(shape_name), 30.0, height_px=200, kinds=())


def test_widened_scales_the_distance_across_the_bones_only():
    from pftrack.body import polygons
    from pftrack.pose import forward_kinematics, unpack_state
    from pftrack.videotrack import default_body

    body = default_body(200.0)
    x = np.zeros((1, 16))
    x[0, 14:] = (100.0, 100.0)                        # upright: every bone vertical
    for model in (body, body.scaled(1.0)):
        p1, p2 = polygons(model, x)[0], polygons(model.widened(2.0), x)[0]
        ang, root = unpack_state(x)
        j = forward_kinematics(ang, root, model.lengths)[0]
        torso = 0                                      # PARTS[0] is the torso, its bones vertical
        cx = j[0, 0]
        np.testing.assert_allclose(p2[torso][:, 0] - cx, 2.0 * (p1[torso][:, 0] - cx), atol=1e-6)
        np.testing.assert_allclose(p2[torso][:, 1], p1[torso][:, 1], atol=1e-6)
    np.testing.assert_array_equal(body.widened(1.0).local, body.local)


@pytest.mark.parametrize("shape_name,wider", [("m_heavy", True), ("f_coat", True)])
def test_fit_width_lowers_the_energy_on_frames_it_did_not_see(shape_name, wider):
    from pftrack.body.build import fit_width
    from pftrack.body.score import PoseScorer
    from pftrack.videotrack import default_body, silhouette_height

    seq = _walk_seq(shape_name)
    body = default_body(silhouette_height(seq.masks[0]))
    fitted, f, energies = fit_width(body, seq.masks[:2], seq.truth[:2])
    assert (f > 1.05) == wider and len(energies) == 9

    def e(m):
        return np.mean([PoseScorer(seq.masks[t], m).score(seq.truth[t][None])[0] for t in range(2, len(seq))])

    assert e(fitted) < 0.9 * e(body), (e(fitted), e(body))
