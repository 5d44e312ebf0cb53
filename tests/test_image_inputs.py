"""Images and videos as they come: broken files, mask encodings, frames that cannot show a person.

Each case has a defined outcome (docs/reliability.md, case 2), checked through the reading
path (``read_image`` / ``read_mask`` / the frame sources / ``PersonCheck``) against an
independent reference (the mask the file was written from), and, for the frame-level
cases, through ``pftrack track`` on one tiny synthetic sequence whose frames mix them.
"""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from pftrack.errors import ParseError
from pftrack.io.frames import MAX_FOREGROUND_FRACTION, MIN_PERSON_HEIGHT, PersonCheck
from pftrack.io.images import read_image, read_mask
from pftrack.io.silhouettes import silhouettes
from pftrack.io.sources import open_source, open_video
from pftrack.pose import JOINTS
from pftrack.posesio import read_poses_csv

FPS = 15.0
N = 12
LEFT = 40            # margin left of the walk, where frame 6's second person stands
RIGHT_CUT = 103      # the walk's content is cut here: frames 8-11 touch or cross the right border
PAD = 12


def run(*args):
    return subprocess.run([sys.executable, "-m", "pftrack", *map(str, args)], capture_output=True, text=True)


def person_mask(h=60, w=40):
    """A simple person-like 0/1 silhouette: head, torso, two legs."""
    m = np.zeros((h, w), np.uint8)
    cx = w // 2
    cv2.circle(m, (cx, h // 10 + 1), max(2, h // 12), 1, -1)
    m[h // 5: h // 2, cx - w // 6: cx + w // 6] = 1
    m[h // 2: h - 1, cx - w // 6: cx - 1] = 1
    m[h // 2: h - 1, cx + 1: cx + w // 6] = 1
    return m


def write(path, img, *params):
    assert cv2.imwrite(str(path), img, list(params)), path
    return path


# -- unreadable files --------------------------------------------------------------------------

@pytest.mark.parametrize("suffix", [".png", ".jpg"])
def test_zero_byte_image_is_a_clear_error(tmp_path, suffix):
    p = tmp_path / f"f0{suffix}"
    p.write_bytes(b"")
    for reader in (read_image, read_mask):
        with pytest.raises(ParseError, match=r"empty file \(0 bytes\)") as e:
            reader(p)
        assert str(p) in str(e.value)


@pytest.mark.parametrize("suffix", [".png", ".jpg"])
@pytest.mark.parametrize("keep", [0.1, 0.5, 0.9, 0.99])
def test_truncated_image_is_one_clear_error(tmp_path, capfd, suffix, keep):
    """Cut anywhere: a ParseError naming the file, and nothing from the decoder on stderr."""
    full = write(tmp_path / f"full{suffix}", person_mask() * 255)
    data = full.read_bytes()
    p = tmp_path / f"cut{suffix}"
    p.write_bytes(data[: int(len(data) * keep)])
    capfd.readouterr()
    with pytest.raises(ParseError, match="not a readable image") as e:
        read_mask(p)
    assert str(p) in str(e.value)
    assert capfd.readouterr().err == ""


def test_truncated_frame_in_a_folder_names_the_frame(tmp_path):
    for k in range(3):
        write(tmp_path / f"m{k}.png", person_mask() * 255)
    data = (tmp_path / "m1.png").read_bytes()
    (tmp_path / "m1.png").write_bytes(data[:-20])
    frames = iter(open_source(tmp_path))
    assert next(frames).shape == (60, 40)            # frame 0 was read before the bad one
    with pytest.raises(ParseError, match="m1.png: not a readable image"):
        next(frames)


def _video(path, n=20, size=(80, 60)):
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), FPS, size)
    for k in range(n):
        f = np.zeros((size[1], size[0], 3), np.uint8)
        f[10:50, 2 * k: 2 * k + 20] = 255
        vw.write(f)
    vw.release()
    return path


@pytest.mark.parametrize("case,needle", [
    ("zero-byte", "empty file (0 bytes): not a video"),
    ("truncated", "OpenCV cannot open this video"),
    ("not a video", "OpenCV cannot open this video"),
])
def test_broken_videos_are_clear_errors(tmp_path, capfd, case, needle):
    good = _video(tmp_path / "good.mp4")
    assert len(open_video(good)) == 20 and sum(1 for _ in open_video(good)) == 20
    p = tmp_path / "bad.mp4"
    data = good.read_bytes()
    p.write_bytes({"zero-byte": b"", "truncated": data[: len(data) // 2],
                   "not a video": b"\x00\x00\x00\x18ftypmp42 garbage" * 20}[case])
    capfd.readouterr()
    with pytest.raises(ParseError) as e:
        open_source(p)
    assert str(e.value).startswith(f"{p}: ") and needle in str(e.value)
    assert capfd.readouterr().err == ""


# -- mask encodings ----------------------------------------------------------------------------

def _blurred(m):
    """Anti-aliased version of a 0/1 mask: float coverage in [0, 1]."""
    return cv2.GaussianBlur(m.astype(np.float64), (5, 5), 1.2)


MASK = np.pad(person_mask(), 10)


@pytest.mark.parametrize("encoding", ["8-bit 0/255", "8-bit 0/1", "8-bit 0/128", "8-bit 0/100", "8-bit 200/255",
                                      "16-bit 0/65535", "16-bit 0/1", "16-bit 0/255", "16-bit 0/4095",
                                      "BGR white", "BGR red", "BGRA white", "jpeg 0/255"])
def test_two_level_masks_give_the_written_mask(tmp_path, encoding):
    m = MASK
    kind, levels = encoding.split(" ")
    lo, hi = (int(v) for v in levels.split("/")) if "/" in levels else (0, 255)
    img = np.where(m > 0, hi, lo)
    if kind == "16-bit":
        img = img.astype(np.uint16)
    else:
        img = img.astype(np.uint8)
    if kind.startswith("BGR"):
        colour = {"white": (1, 1, 1), "red": (0, 0, 1)}[levels]
        img = np.dstack([img * c for c in colour]).astype(np.uint8)
        if kind == "BGRA":
            img = np.dstack([img, np.full(m.shape, 255, np.uint8)])
    p = write(tmp_path / ("m.jpg" if kind == "jpeg" else "m.png"), img)
    got = read_mask(p)
    if kind == "jpeg":   # lossy: at most a few edge pixels differ
        assert np.mean(got != m) < 0.01
    else:
        np.testing.assert_array_equal(got, m)
    # The tracking path reads the same foreground (grey or not, forced binary).
    _, masks = silhouettes(open_source(tmp_path), "binary")
    np.testing.assert_array_equal(next(iter(masks)), got)


@pytest.mark.parametrize("depth,peak", [("8-bit", 255), ("8-bit", 128), ("16-bit", 65535)])
def test_anti_aliased_masks_are_cut_at_half_coverage(tmp_path, depth, peak):
    """Grey edges: foreground where the coverage is above one half (pixels within one grey level of
    one half may go either way)."""
    cover = _blurred(MASK)
    img = np.round(cover * peak).astype(np.uint16 if depth == "16-bit" else np.uint8)
    got = read_mask(write(tmp_path / "aa.png", img))
    sure = np.abs(cover - 0.5) > 2.0 / min(peak, 255)
    np.testing.assert_array_equal(got[sure], (cover > 0.5)[sure])
    assert np.unique(img).size > 10                     # really anti-aliased


def test_colour_masks_in_the_track_path(tmp_path):
    """A white-on-black colour file is a binary input; a red-on-black one is not grey, so `auto`
    segments it against its median background, which gives the same silhouette (a binary input
    forced with --silhouettes binary gives it exactly)."""
    walkers = []
    for k in range(6):
        m = np.zeros((80, 120), np.uint8)
        m[10:70, 10 + 12 * k: 50 + 12 * k] = person_mask()
        walkers.append(m)
    for name, colour in (("white", (255, 255, 255)), ("red", (0, 0, 255))):
        d = tmp_path / name
        d.mkdir()
        for k, m in enumerate(walkers):
            write(d / f"f{k}.png", np.dstack([m * c for c in colour]).astype(np.uint8))
        kind, masks = silhouettes(open_source(d), "auto")
        masks = list(masks)
        assert (kind == "binary") == (name == "white"), kind
        for got, m in zip(masks, walkers):
            iou = (got & m).sum() / (got | m).sum()
            assert iou > (0.999 if name == "white" else 0.9), (name, iou)


# -- frames that cannot show a person ----------------------------------------------------------

def test_all_black_and_all_white_frames(tmp_path):
    check = PersonCheck()
    black = read_mask(write(tmp_path / "b.png", np.zeros((50, 40), np.uint8)))
    white = read_mask(write(tmp_path / "w.png", np.full((50, 40), 255, np.uint8)))
    assert not black.any() and white.all()
    assert not check(black).any() and not check(white).any()
    assert check.summary() == {"mostly_foreground": {"frames": 1, "first": 1}}
    assert "100% of the frame is foreground" in check.reasons[1]
    # The limit: a frame just at MAX_FOREGROUND_FRACTION is kept, just above it emptied.
    m = np.zeros((100, 100), np.uint8)
    m.reshape(-1)[: int(MAX_FOREGROUND_FRACTION * m.size)] = 1
    assert check(m).sum() == m.sum()
    m.reshape(-1)[: int(MAX_FOREGROUND_FRACTION * m.size) + 1] = 1
    assert not check(m).any()


def test_two_people_keep_the_larger_with_its_own_pixels():
    big, small = person_mask(80, 50), person_mask(40, 24)
    hole = big.copy()
    hole[30:34, 24:26] = 0                                   # a hole: kept as a hole, not filled
    frame = np.zeros((100, 160), np.uint8)
    frame[10:90, 90:140] = hole
    frame[50:90, 10:34] = small
    speck = frame.copy()
    speck[2:4, 60:62] = 1
    for f in (frame, speck):
        want = np.zeros_like(frame)
        want[10:90, 90:140] = hole
        np.testing.assert_array_equal(PersonCheck()(f), want)
    # The smaller person is the larger one when alone.
    alone = np.zeros_like(frame)
    alone[50:90, 10:34] = small
    np.testing.assert_array_equal(PersonCheck()(alone), alone)


@pytest.mark.parametrize("height", [MIN_PERSON_HEIGHT - 5, MIN_PERSON_HEIGHT - 1, MIN_PERSON_HEIGHT,
                                    MIN_PERSON_HEIGHT + 10])
def test_tiny_person_below_the_minimum_height_is_emptied(height):
    frame = np.zeros((120, 100), np.uint8)
    frame[50:50 + height, 40:40 + max(4, height // 2)] = person_mask(height, max(4, height // 2))
    rows = np.flatnonzero(frame.any(axis=1))
    true_height = rows[-1] - rows[0] + 1
    check = PersonCheck()
    got = check(frame)
    if true_height < MIN_PERSON_HEIGHT:
        assert not got.any() and check.summary() == {"too_small": {"frames": 1, "first": 0}}
        assert f"{true_height} px tall" in check.reasons[0]
    else:
        np.testing.assert_array_equal(got, frame)


@pytest.mark.parametrize("side", ["left", "right", "top", "bottom"])
def test_person_touching_or_cut_by_the_border_is_kept(side):
    m = person_mask(80, 40)
    cut = {"left": m[:, 12:], "right": m[:, :-12], "top": m[3:], "bottom": m[:-8]}[side]
    frame = np.zeros((100, 80), np.uint8)
    y0 = 0 if side == "top" else 100 - cut.shape[0] if side == "bottom" else 10
    x0 = 0 if side == "left" else 80 - cut.shape[1] if side == "right" else 20
    frame[y0:y0 + cut.shape[0], x0:x0 + cut.shape[1]] = cut
    np.testing.assert_array_equal(PersonCheck()(frame), frame)


# -- through `pftrack track` -------------------------------------------------------------------

@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    """12 frames of a rendered walk, each stored differently, with the frame-level cases mixed in:

    0 8-bit, 1 16-bit, 2 0/1, 3 all black, 4 0/128 anti-aliased, 5 all white, 6 a second, smaller
    person at the left, 7 the person 15 px tall, 8 JPEG, 9 BGR colour file, 8-11 cut by the right
    border (the walk's right edge reaches x = 104 of the content, the frame ends at 103).
    """
    from pftrack.database import build_database
    from pftrack.evaluation.sequences import render_validation_sequence
    from pftrack.gait.model import load_default_gait_model
    from pftrack.gait.sample import sample_walk
    from pftrack.render.shapes import default_shapes, holdout_shape
    from pftrack.sources import default_motions

    d = tmp_path_factory.mktemp("mixed")
    build_database(default_motions(3, 3.0, FPS, seed=0), default_shapes()[:2], fps=FPS).save(d / "db.npz")
    walk = sample_walk(load_default_gait_model(), N, FPS, np.random.default_rng([11, 1]))
    seq = render_validation_sequence(walk, holdout_shape(), FPS, height_px=100, kinds=())
    h = seq.masks.shape[1]
    H, W = h + 2 * PAD, LEFT + RIGHT_CUT
    person = np.zeros((N, H, W), np.uint8)
    person[:, PAD:PAD + h, LEFT:] = seq.masks[:, :, :RIGHT_CUT] > 0
    joints = seq.joints + [LEFT, PAD]
    assert all(person[k][:, -1].any() for k in range(8, 12)) and not person[:8, :, -1].any()
    frames = d / "frames"
    frames.mkdir()
    m = person
    write(frames / "f00.png", m[0] * 255)
    write(frames / "f01.png", m[1].astype(np.uint16) * 65535)
    write(frames / "f02.png", m[2])
    write(frames / "f03.png", np.zeros((H, W), np.uint8))
    write(frames / "f04.png", np.round(_blurred(m[4]) * 128).astype(np.uint8))
    write(frames / "f05.png", np.full((H, W), 255, np.uint8))
    two = m[6].copy()
    small = cv2.resize(seq.masks[6], None, fx=0.6, fy=0.6, interpolation=cv2.INTER_NEAREST) > 0
    sh, sw = small.shape
    assert not two[H - PAD - sh:H - PAD, 2:2 + sw].any()          # the second person stands apart
    two[H - PAD - sh:H - PAD, 2:2 + sw] = small
    write(frames / "f06.png", two * 255)
    rows, cols = np.nonzero(m[7])
    tiny = cv2.resize(m[7][rows.min():rows.max() + 1, cols.min():cols.max() + 1], None, fx=0.15, fy=0.15,
                      interpolation=cv2.INTER_AREA)
    t7 = np.zeros((H, W), np.uint8)
    t7[rows.max() - tiny.shape[0]:rows.max(), cols.min():cols.min() + tiny.shape[1]] = tiny
    write(frames / "f07.png", t7 * 255)
    write(frames / "f08.jpg", m[8] * 255, cv2.IMWRITE_JPEG_QUALITY, 90)
    write(frames / "f09.png", np.dstack([m[9] * 255] * 3))
    write(frames / "f10.png", m[10] * 255)
    write(frames / "f11.png", m[11] * 255)
    (d / "labels.json").write_text(json.dumps({"frames": [{"joints": {n: [float(x), float(y)] for n, (x, y) in
                                                                     zip(JOINTS, joints[k])}} for k in range(2)]}))
    out = d / "out"
    r = run("track", frames, "--out", out, "--db", d / "db.npz", "--init", d / "labels.json",
            "--particles", "80", "--layers", "3")
    return {"dir": d, "frames": frames, "out": out, "run": r, "joints": joints, "person": person, "H": H, "W": W,
            "tiny_height": int(tiny.any(axis=1).sum())}


def test_mixed_frames_track_with_the_defined_statuses(mixed):
    r = mixed["run"]
    assert r.returncode == 0, r.stderr
    t = read_poses_csv(mixed["out"] / "poses.csv")
    assert len(t) == N
    assert mixed["tiny_height"] < MIN_PERSON_HEIGHT
    for k in (3, 5, 7):
        assert t.status[k] == "no_silhouette" and np.isnan(t.angles[k]).all(), (k, t.status)
    others = [k for k in range(N) if k not in (3, 5, 7)]
    assert all(t.status[k] in ("ok", "lost", "reinit") for k in others), t.status
    assert np.isfinite(t.angles[others]).all() and np.isfinite(t.joints[others]).all()
    # The larger person of frame 6 is tracked (the smaller stands ~80 px to the left), and the
    # person cut by the border in frames 8-11 is followed.
    root_err = np.hypot(*(t.root - mixed["joints"][:, 0]).T)
    assert root_err[6] < 8.0 and root_err[8:].max() < 10.0, root_err
    run_ = json.loads((mixed["out"] / "run.json").read_text())
    assert run_["silhouettes"] == "binary"
    assert run_["frames_emptied"] == {"mostly_foreground": {"frames": 1, "first": 5},
                                      "too_small": {"frames": 1, "first": 7}}
    warnings = [ln for ln in r.stderr.splitlines() if "marked no_silhouette" in ln]
    assert len(warnings) == 2 and "first: frame 5" in warnings[0] and "first: frame 7" in warnings[1], r.stderr


def test_mixed_frames_tracked_silhouettes_are_the_written_ones(mixed):
    """--save-masks writes what was tracked: each frame's decoded person, whatever its encoding."""
    out = mixed["dir"] / "out_masks"
    r = run("track", mixed["frames"], "--out", out, "--db", mixed["dir"] / "db.npz",
            "--init", mixed["dir"] / "labels.json", "--particles", "20", "--layers", "1", "--save-masks")
    assert r.returncode == 0, r.stderr
    saved = [cv2.imread(str(out / "masks" / f"{k:06d}.png"), cv2.IMREAD_GRAYSCALE) > 0 for k in range(N)]
    person = mixed["person"] > 0
    for k in (0, 1, 2, 6, 9, 10, 11):
        np.testing.assert_array_equal(saved[k], person[k], err_msg=f"frame {k}")
    for k in (4, 8):                                            # anti-aliased, JPEG: edges only
        assert np.mean(saved[k] != person[k]) < 0.01
    for k in (3, 5, 7):
        assert not saved[k].any()


@pytest.mark.parametrize("case,needle", [
    ("all white first frame", "frame 0 (f00.png) shows no silhouette (100% of the frame is foreground"),
    ("tiny person", "frame 0 (f00.png) shows no silhouette (the silhouette is"),
])
def test_first_frames_without_a_person_are_one_line_errors(mixed, tmp_path, case, needle):
    d = tmp_path / "in"
    d.mkdir()
    for p in sorted(mixed["frames"].iterdir())[:4]:
        (d / p.name).write_bytes(p.read_bytes())
    if case == "all white first frame":
        write(d / "f00.png", np.full((mixed["H"], mixed["W"]), 255, np.uint8))
    else:
        for p in sorted(d.iterdir()):
            (d / p.name).write_bytes((mixed["frames"] / "f07.png").read_bytes())
    r = run("--quiet", "track", d, "--out", tmp_path / "o", "--db", mixed["dir"] / "db.npz",
            "--init", mixed["dir"] / "labels.json")
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and needle in lines[0], r.stderr
    assert not (tmp_path / "o" / "poses.csv").exists()


@pytest.mark.parametrize("case", ["zero-byte", "truncated"])
def test_broken_video_through_track_is_one_line(mixed, tmp_path, case):
    good = _video(tmp_path / "good.mp4")
    p = tmp_path / "v.mp4"
    p.write_bytes(b"" if case == "zero-byte" else good.read_bytes()[:1000])
    r = run("--quiet", "track", p, "--out", tmp_path / "o", "--db", mixed["dir"] / "db.npz",
            "--init", mixed["dir"] / "labels.json")
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and str(p) in lines[0], r.stderr
    assert ("empty file (0 bytes)" if case == "zero-byte" else "OpenCV cannot open") in lines[0]


# -- long input: the memory benchmark's parts (python -m pftrack.bench.memory) -------------------

def test_peak_rss_of_a_child_sees_its_allocation(tmp_path):
    """The benchmark's measure: a child that touches 200 MiB more shows 200 MiB more peak RSS. Both
    children allocate more than this process's own peak, which a child's ru_maxrss inherits through
    vfork + exec (pftrack.bench.memory.parent_floor)."""
    from pftrack.bench.memory import parent_floor, peak_rss_of

    base = parent_floor() // 2 ** 20 + 50
    code = "import numpy as np; a = np.ones({} * 2**20, np.uint8); print(a.sum())"
    small, _, rc0 = peak_rss_of([sys.executable, "-c", code.format(base)], tmp_path / "a.txt")
    big, _, rc1 = peak_rss_of([sys.executable, "-c", code.format(base + 200)], tmp_path / "b.txt")
    assert rc0 == rc1 == 0
    assert 195 * 2 ** 20 < big - small < 205 * 2 ** 20, (small, big)


def test_memory_benchmark_walk_loops_in_place(tmp_path):
    """The looped walk stays inside its window (never cut: no frame touches the side borders), its
    joints follow the silhouette, and the frames written are the loop repeated."""
    from pftrack.bench.memory import make_loop, write_input

    masks, joints = make_loop(n_frames=8, height_px=60)
    assert masks.shape[0] == 8 and masks.shape[1] % 2 == 0 and masks.shape[2] % 2 == 0
    assert not masks[:, :, 0].any() and not masks[:, :, -1].any()
    for m, j in zip(masks, joints):
        ys, xs = np.nonzero(m)
        assert xs.min() - 3 <= j[0, 0] <= xs.max() + 3 and ys.min() <= j[0, 1] <= ys.max()
    d = write_input(tmp_path / "f", masks, 20, "folder")
    got = [read_mask(p) for p in sorted(d.iterdir())]
    assert len(got) == 20
    for t in (0, 7, 8, 19):
        np.testing.assert_array_equal(got[t], masks[t % 8])
