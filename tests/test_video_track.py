"""`pftrack track` on videos and frame folders: silhouettes, mirroring, outputs, resume, bad inputs.

Small synthetic inputs: a gait-model walk rendered with the held-out shape at 150 px,
(a) as binary PNG masks, (b) composited on a textured, slightly noisy background as
JPEG frames and as an MP4, (c) the same walking right-to-left (frames flipped).
"""

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from pftrack.database import build_database
from pftrack.io.silhouettes import is_binary_frame, silhouettes
from pftrack.io.sources import open_source
from pftrack.pose import JOINTS, forward_kinematics, angles_from_joints
from pftrack.posesio import read_poses_csv
from pftrack.render.shapes import default_shapes
from pftrack.sources import default_motions
from pftrack.synthetic import walking_scene, write_video
from pftrack.videotrack import mirror_joints, mirror_states

N = 20
FPS = 15.0
PAD = 24
# Measured on these inputs (seeds 0 and 1, 120 particles x 4 layers; PNG, JPEG, MP4, mirrored):
# mean joint angle error after the two given frames 3.3-4.2 deg, largest root error 2.1-3.9 px;
# the bounds leave a margin.
MAX_JOINT_ERR_DEG = 8.0
# From --init auto (and automatic silhouettes), measured on the JPEG, MP4 and right-to-left inputs up to the
# left/right swap: 4.3 (JPEG), 4.7 (MP4), 4.9 deg (right-to-left), root within 2.2-4.5 px; all three came out
# with the labels swapped (19.7-20.5 deg as labelled), which this walk's silhouettes cannot show.
MAX_AUTO_ERR_DEG = 8.0
MAX_ROOT_ERR_PX = 6.0
MIN_IOU = 0.8


def run(*args):
    return subprocess.run([sys.executable, "-m", "pftrack", *map(str, args)], capture_output=True, text=True)


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    d = tmp_path_factory.mktemp("video_case")
    db = build_database(default_motions(3, 3.0, FPS, seed=0), default_shapes()[:2], fps=FPS)
    db.save(d / "db.npz")
    sc = walking_scene(N, FPS, seed=11, height_px=150, pad=PAD, even=True)
    masks, joints, frames = sc["masks"], sc["joints"], sc["frames"]
    H, W = masks.shape[1:]
    for sub in ("png", "jpg", "rtl"):
        (d / sub).mkdir()
    for k in range(N):
        cv2.imwrite(str(d / "png" / f"m{k}.png"), masks[k] * 255)
        cv2.imwrite(str(d / "jpg" / f"frame{k}.jpg"), frames[k], [cv2.IMWRITE_JPEG_QUALITY, 90])
        cv2.imwrite(str(d / "rtl" / f"frame{k}.jpg"), frames[k][:, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 90])
    write_video(d / "walk.mp4", frames, FPS)

    def labels(path, j):
        path.write_text(json.dumps({"frames": [{"joints": {n: [float(x), float(y)] for n, (x, y) in
                                                           zip(JOINTS, j[k])}} for k in range(2)]}))
    labels(d / "labels.json", joints)
    labels(d / "labels_rtl.json", mirror_joints(joints, W))
    return {"dir": d, "masks": masks, "joints": joints, "W": W, "H": H,
            "angles": angles_from_joints(joints)[0]}


def track(case, inp, out, *extra, init="labels.json"):
    d = case["dir"]
    a = ["--quiet", "track", *([inp] if not isinstance(inp, list) else inp), "--out", out, "--db", d / "db.npz",
         "--particles", "120", "--layers", "4"]
    return run(*(a + (["--init", d / init] if init else []) + list(extra)))


def errors(case, out, mirrored=False):
    t = read_poses_csv(Path(out) / "poses.csv")
    truth_j = mirror_joints(case["joints"], case["W"]) if mirrored else case["joints"]
    truth_a = angles_from_joints(truth_j)[0]
    ang = np.abs((t.angles[:, :10] - truth_a[:, :10] + 180) % 360 - 180).mean(axis=1)
    root = np.hypot(*(t.root - truth_j[:, 0]).T)
    return t, float(ang[2:].mean()), float(root.max())


def iou(a, b):
    a, b = a > 0, b > 0
    return (a & b).sum() / max(1, (a | b).sum())


# -- silhouettes ----------------------------------------------------------------------------------

def test_binary_frames_detected_jpeg_too(case):
    m = case["masks"][3] * 255
    assert is_binary_frame(m) and is_binary_frame(case["masks"][3])
    ok, buf = cv2.imencode(".jpg", m, [cv2.IMWRITE_JPEG_QUALITY, 75])
    assert is_binary_frame(cv2.imdecode(buf, cv2.IMREAD_UNCHANGED))
    f = cv2.imread(str(case["dir"] / "jpg" / "frame3.jpg"))
    assert not is_binary_frame(f)


@pytest.mark.parametrize("inp", ["jpg", "walk.mp4"])
def test_background_silhouettes_iou(case, inp):
    kind, masks = silhouettes(open_source(case["dir"] / inp))
    masks = list(masks)
    assert kind == "background" and len(masks) == N
    ious = [iou(m, t) for m, t in zip(masks, case["masks"])]
    assert min(ious) >= MIN_IOU, ious


# -- mirroring -----------------------------------------------------------------------------------

def test_mirror_round_trip_and_kinematics(case):
    j = case["joints"]
    a, lengths, root = angles_from_joints(j)
    s = np.concatenate([a, root], axis=1)
    W = case["W"]
    np.testing.assert_allclose(mirror_states(mirror_states(s, W), W), s, atol=1e-9)
    np.testing.assert_allclose(mirror_joints(mirror_joints(j, W), W), j)
    m = mirror_states(s, W)
    np.testing.assert_allclose(forward_kinematics(m[:, :14], m[:, 14:], lengths), mirror_joints(j, W), atol=1e-6)


# -- tracking end to end ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def png_run(case):
    out = case["dir"] / "out_png"
    r = track(case, case["dir"] / "png", out)
    assert r.returncode == 0, r.stderr
    return out, r


def test_binary_folder_tracks_with_default_body(case, png_run):
    out, _ = png_run
    t, ang, root = errors(case, out)
    assert len(t) == N and t.status.count("ok") >= N - 2
    assert ang < MAX_JOINT_ERR_DEG and root < MAX_ROOT_ERR_PX, (ang, root)
    run_ = json.loads((out / "run.json").read_text())
    assert run_["silhouettes"] == "binary" and not run_["mirrored"] and run_["body"]["source"].startswith("default")
    assert run_["settings"]["polish"] == []             # the default body is not the person's: no limbs' polish
    assert 0.9 < run_["body"]["height_px"] / (np.ptp(np.flatnonzero(case["masks"][0].any(1))) + 1) < 1.1
    assert run_["fps"] == FPS
    pj = json.loads((out / "poses.json").read_text())
    assert len(pj["frames"]) == N and set(pj["frames"][5]["joints"]) == set(JOINTS)
    assert pj["frames"][5]["joints"]["root"] == pytest.approx(list(t.root[5]), abs=1e-3)
    assert (out / "angles.png").stat().st_size > 1000
    summary = json.loads((out / "summary.json").read_text())
    assert [e["status"] for e in summary["inputs"]] == ["done"]


def test_resume_skips_then_force_redoes(case, png_run):
    out, _ = png_run
    before = (out / "poses.csv").stat().st_mtime_ns
    r = track(case, case["dir"] / "png", out)
    assert r.returncode == 0, r.stderr
    assert (out / "poses.csv").stat().st_mtime_ns == before
    assert json.loads((out / "summary.json").read_text())["inputs"][0]["status"] == "skipped"
    r = track(case, case["dir"] / "png", out, "--force")
    assert r.returncode == 0 and (out / "poses.csv").stat().st_mtime_ns != before
    assert json.loads((out / "summary.json").read_text())["inputs"][0]["status"] == "done"


def test_video_tracks_maps_back_with_overlays_and_masks(case, tmp_path):
    out = tmp_path / "v"
    r = track(case, case["dir"] / "walk.mp4", out, "--save-masks", "--overlay", "png")
    assert r.returncode == 0, r.stderr
    t, ang, root = errors(case, out)
    assert ang < MAX_JOINT_ERR_DEG and root < MAX_ROOT_ERR_PX, (ang, root)
    run_ = json.loads((out / "run.json").read_text())
    assert run_["silhouettes"] == "background" and run_["fps"] == pytest.approx(FPS)
    saved = sorted((out / "masks").glob("*.png"))
    assert len(saved) == N
    assert min(iou(cv2.imread(str(p), 0), m) for p, m in zip(saved, case["masks"])) >= MIN_IOU
    ov = sorted((out / "overlay").glob("*.png"))
    assert len(ov) == N and cv2.imread(str(ov[0])).shape == (case["H"], case["W"], 3)


def test_right_to_left_walk_is_mirrored_and_mapped_back(case, tmp_path):
    out = tmp_path / "rtl"
    r = track(case, case["dir"] / "rtl", out, init="labels_rtl.json")
    assert r.returncode == 0, r.stderr
    run_ = json.loads((out / "run.json").read_text())
    assert run_["mirrored"] and run_["direction"] == "rtl"
    t, ang, root = errors(case, out, mirrored=True)
    assert ang < MAX_JOINT_ERR_DEG and root < MAX_ROOT_ERR_PX, (ang, root)
    # Angles in the input image are the negated angles of the left-to-right walk.
    np.testing.assert_allclose(t.angles[:2, :10], -case["angles"][:2, :10], atol=1e-3)


@pytest.mark.parametrize("inp,mirrored", [("jpg", False), ("walk.mp4", False), ("rtl", True)])
def test_automatic_silhouettes_and_init_recover_the_truth(case, tmp_path, inp, mirrored):
    """The whole default path (background model, --init auto, default body and fitted scale) on the JPEG
    frames, the MP4 and the right-to-left walk: the rendered truth, up to the left/right label swap a binary
    side-view silhouette cannot resolve, in the input's pixels."""
    from pftrack.track.initialise import swap_left_right

    out = tmp_path / "auto"
    r = track(case, case["dir"] / inp, out, init=None)
    assert r.returncode == 0, r.stderr
    run_ = json.loads((out / "run.json").read_text())
    assert run_["silhouettes"] == "background" and run_["initialisation"]["kind"] == "auto"
    assert run_["mirrored"] == mirrored
    t = read_poses_csv(out / "poses.csv")
    truth_j = mirror_joints(case["joints"], case["W"]) if mirrored else case["joints"]
    truth_a = angles_from_joints(truth_j)[0]
    errs = [float(np.abs((t.angles[2:, :10] - a[2:, :10] + 180) % 360 - 180).mean())
            for a in (truth_a, swap_left_right(truth_a))]
    root = float(np.hypot(*(t.root - truth_j[:, 0]).T).max())
    assert min(errs) < MAX_AUTO_ERR_DEG and root < MAX_ROOT_ERR_PX, (errs, root)


def test_database_at_another_rate_is_resampled_to_the_video(case, tmp_path):
    """A 30 fps database on 15 fps frames: resampled to 15 fps (every other row), so it tracks as well."""
    db30 = build_database(default_motions(3, 3.0, 30.0, seed=0), default_shapes()[:2], fps=30.0)
    db30.save(tmp_path / "db30.npz")
    out = tmp_path / "o"
    r = run("--quiet", "track", case["dir"] / "png", "--out", out, "--db", tmp_path / "db30.npz",
            "--init", case["dir"] / "labels.json", "--particles", "120", "--layers", "4", "--fps", FPS)
    assert r.returncode == 0, r.stderr
    rec = json.loads((out / "run.json").read_text())["database"]
    assert rec["fps"] == pytest.approx(FPS) and rec["resampled_from_fps"] == pytest.approx(30.0)
    assert rec["frames"] == sum((s.n_frames - 1) // 2 + 1 for s in db30.sequences)
    t, ang, root = errors(case, out)
    assert ang < MAX_JOINT_ERR_DEG and root < MAX_ROOT_ERR_PX, (ang, root)


def test_frame_without_person_is_no_silhouette_and_tracking_goes_on(case, tmp_path):
    d = tmp_path / "gap"
    d.mkdir()
    for p in sorted((case["dir"] / "png").iterdir()):
        (d / p.name).write_bytes(p.read_bytes())
    cv2.imwrite(str(d / "m10.png"), np.zeros_like(case["masks"][0]))
    r = track(case, d, tmp_path / "o")
    assert r.returncode == 0, r.stderr
    t = read_poses_csv(tmp_path / "o" / "poses.csv")
    assert t.status[10] == "no_silhouette" and np.isnan(t.angles[10]).all()
    assert t.status[11:].count("ok") >= len(t.status[11:]) - 1 and np.isfinite(t.angles[11:]).all()


def test_masks_from_elsewhere(case, tmp_path):
    r = track(case, case["dir"] / "jpg", tmp_path / "o", "--masks", case["dir"] / "png")
    assert r.returncode == 0, r.stderr
    run_ = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run_["silhouettes"] == "masks"
    _, ang, root = errors(case, tmp_path / "o")
    assert ang < MAX_JOINT_ERR_DEG and root < MAX_ROOT_ERR_PX


# -- bad inputs ------------------------------------------------------------------------------------

def _bad(case, tmp):
    d = case["dir"]
    (tmp / "empty").mkdir()
    (tmp / "empty" / "notes.txt").write_text("nothing")
    for name in ("trunc", "sizes"):
        (tmp / name).mkdir()
        for p in sorted((d / "png").iterdir()):
            (tmp / name / p.name).write_bytes(p.read_bytes())
    data = (tmp / "trunc" / "m4.png").read_bytes()
    (tmp / "trunc" / "m4.png").write_bytes(data[: len(data) // 2])
    cv2.imwrite(str(tmp / "sizes" / "m6.png"), np.pad(case["masks"][6] * 255, ((0, 2), (0, 0))))
    (tmp / "bad.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42 this is not a video" * 10)
    lab = json.loads((d / "labels.json").read_text())
    del lab["frames"][1]["joints"]["l_knee"]
    (tmp / "missing.json").write_text(json.dumps(lab))
    return {
        "missing path": (tmp / "nope", "not found"),
        "no images": (tmp / "empty", "no images in"),
        "truncated image": (tmp / "trunc", "m4.png: not a readable image"),
        "frame sizes differ": (tmp / "sizes", "m6.png: frame size"),
        "unreadable video": (tmp / "bad.mp4", "OpenCV cannot"),
        "labels missing joints": (d / "png", "frame 1: missing joint(s) l_knee"),
    }


@pytest.mark.parametrize("name", ["missing path", "no images", "truncated image", "frame sizes differ",
                                  "unreadable video", "labels missing joints"])
def test_bad_input_one_line_exit_2(case, tmp_path, name):
    inp, needle = _bad(case, tmp_path)[name]
    init = tmp_path / "missing.json" if name == "labels missing joints" else case["dir"] / "labels.json"
    r = track(case, inp, tmp_path / "out", "--init", init)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("pftrack: error: "), r.stderr
    assert needle in lines[0], lines[0]
    assert not (tmp_path / "out" / "poses.csv").exists()


def test_without_init_the_track_starts_automatically(case, tmp_path):
    r = track(case, case["dir"] / "png", tmp_path / "o", init=None)
    assert r.returncode == 0, r.stderr
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run["inputs"]["init"] == "auto" and run["initialisation"]["kind"] == "auto"


def test_batch_marks_bad_inputs_failed_and_finishes_the_others(case, tmp_path):
    _bad(case, tmp_path)
    coll = tmp_path / "coll"
    coll.mkdir()
    (coll / "good").mkdir()
    for p in sorted((case["dir"] / "png").iterdir()):
        (coll / "good" / p.name).write_bytes(p.read_bytes())
    (coll / "bad.mp4").write_bytes((tmp_path / "bad.mp4").read_bytes())
    inits = tmp_path / "inits"
    inits.mkdir()
    for n in ("good", "trunc", "sizes", "bad"):
        (inits / f"{n}.json").write_bytes((case["dir"] / "labels.json").read_bytes())
    out = tmp_path / "out"
    r = track(case, [coll, tmp_path / "trunc", tmp_path / "sizes", tmp_path / "nope"], out, "--init", inits,
              init=None)
    assert r.returncode == 2
    s = {e["name"]: e for e in json.loads((out / "summary.json").read_text())["inputs"]}
    assert set(s) == {"good", "bad", "trunc", "sizes", "nope"}
    assert s["good"]["status"] == "done" and (out / "good" / "poses.csv").exists()
    for n, needle in (("bad", "OpenCV cannot"), ("trunc", "not a readable image"), ("sizes", "frame size"),
                      ("nope", "not found")):
        assert s[n]["status"] == "failed" and needle in s[n]["reason"], s[n]
    assert len([ln for ln in r.stderr.splitlines() if ln.startswith("pftrack: error: ")]) == 4


def test_the_limbs_polish_is_off_by_default_for_masks_segmented_here():
    from pftrack.track.tracker import TrackerSettings
    from pftrack.video.track import stage_settings

    default = TrackerSettings()
    assert stage_settings(default, "background").polish == ()
    assert stage_settings(default, "binary").polish is None and stage_settings(default, "masks").polish is None
    asked = TrackerSettings(polish=("legs",))
    assert stage_settings(asked, "background").polish == ("legs",)
