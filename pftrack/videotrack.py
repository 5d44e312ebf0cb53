"""The job of ``pftrack track INPUT... --out OUT_DIR``: frames folders and videos to poses.

Per input: silhouettes (:mod:`pftrack.io.silhouettes`, or ``--masks``), the walking
direction, the body model and the motion database (given, or the embedded
defaults), the two initial poses (``--init FILE``, or found from the silhouettes
by :func:`pftrack.track.initialise.auto_init`, the default), tracking, and the outputs
``poses.csv``, ``poses.json``, ``angles.png``, optional overlays and ``run.json``
(written last: an input whose ``run.json`` holds the same job key is done and is
skipped on a re-run unless ``force``). A batch writes ``OUT_DIR/summary.json``.

Mirroring convention
--------------------
The database walks toward +x. When the silhouette's centroid moves toward -x over
the first frames (or ``direction="rtl"``), every mask is flipped left-right for
tracking (``x' = W - 1 - x``, W the frame width) and the given initial poses with
it (joints ``x' = W - 1 - x``; angles ``a' = -a``; root ``x' = W - 1 - x``). The
track is mapped back the same way, so ``poses.csv`` is in the input's pixels and
its angles follow the image convention of ``DESIGN.md`` (positive: child toward
+x of the image). Left/right labels are never swapped: they stay the subject's
labels as given by ``--init`` (automatic initialisation works on the mirrored
masks and returns the poses of the mirrored frames directly).

Labels file (``--init labels.json``)
------------------------------------
``{"frames": [{"joints": {"root": [x, y], ..., "r_wrist": [x, y]}}, {"joints": {...}}]}``:
the 15 joints (``pftrack.pose.JOINTS``) of frames 0 and 1 in input pixels, y down
(a joint list of 15 ``[x, y]`` in ``JOINTS`` order is accepted too). A ``poses.csv``
whose frames 0 and 1 are complete is accepted as well.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import hashlib
import itertools
import json
import os
import re
import tempfile
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from .angles import wrap_deg
from .errors import ParseError, PftrackError
from .fileio import atomic_path, read_json, write_text_atomic
from .progress import DISABLED, Progress
from .pose import BONES, JOINTS, N_BONES, angles_from_joints, pack_state

INIT_FRAMES = 2
MAX_LABEL_COORD = 1e6        # pixels: no frame is that large; a larger coordinate is a corrupt label
DIRECTION_FRAMES = 10
DEFAULT_FPS = 25.0
DEFAULT_DB = {"walks": 20, "seconds": 4.0, "shapes": 15, "seed": 0}
BODY_WALK_SEED = (0, 7)
MODEL_KINDS = ("deformable", "cardboard")


@dataclass
class TrackOptions:
    """Settings of a ``pftrack track`` run shared by all its inputs."""

    db: str | None = None
    body: str | None = None
    init: str | None = None
    masks: str | None = None
    save_masks: bool = False
    overlay: str = "none"            # none, png, mp4
    fps: float | None = None
    segmentation: str = "auto"       # auto, binary, median (alias background), mog2, knn
    direction: str = "auto"          # auto, ltr, rtl
    settings: dict = field(default_factory=dict)
    seed: int = 0
    model_kind: str | None = None
    force: bool = False
    argv: list | None = None


# -- initial poses ---------------------------------------------------------------------------------

def _joints_entry(path, k, j) -> np.ndarray:
    where = f"frame {k}"
    if isinstance(j, dict) and "joints" in j:
        j = j["joints"]
    if isinstance(j, dict):
        unknown = sorted(set(j) - set(JOINTS))
        if unknown:
            raise ParseError(path, f"{where}: unknown joint name(s) {', '.join(map(repr, unknown[:3]))}")
        missing = [n for n in JOINTS if n not in j]
        if missing:
            raise ParseError(path, f"{where}: missing joint(s) {', '.join(missing[:4])}"
                                   f"{' ...' if len(missing) > 4 else ''} (all 15 of {', '.join(JOINTS)})")
        items = [(n, j[n]) for n in JOINTS]
    elif isinstance(j, list) and len(j) == len(JOINTS):
        items = list(zip(JOINTS, j))
    else:
        raise ParseError(path, f"{where}: expected 'joints': an object joint name -> [x, y] "
                               f"or a list of 15 [x, y]")
    def coordinate(c) -> bool:
        if isinstance(c, bool) or not isinstance(c, (int, float)):
            return False
        try:
            return abs(float(c)) <= MAX_LABEL_COORD     # False for NaN and inf too
        except OverflowError:                           # an integer beyond the float range
            return False

    out = np.empty((len(JOINTS), 2))
    for i, (n, v) in enumerate(items):
        if not (isinstance(v, (list, tuple)) and len(v) == 2 and all(coordinate(c) for c in v)):
            raise ParseError(path, f"{where}: joint {n}: expected [x, y], two finite numbers within "
                                   f"+-{MAX_LABEL_COORD:g} px, got {v!r}"[:200])
        out[i] = v
    return out


def read_labels_json(path: str | Path) -> np.ndarray:
    """The (2, 15, 2) joints of frames 0 and 1 of a labels file (format in the module doc)."""
    path = Path(path)
    d = read_json(path)
    frames = d.get("frames") if isinstance(d, dict) else None
    if not isinstance(frames, list):
        raise ParseError(path, "missing field 'frames' (a list of the first two frames, each "
                               "{\"joints\": {\"root\": [x, y], ...}})")
    if len(frames) < INIT_FRAMES:
        raise ParseError(path, f"'frames' has {len(frames)} entr{'y' if len(frames) == 1 else 'ies'}; "
                               "the joints of frames 0 and 1 are needed")
    return np.stack([_joints_entry(path, k, frames[k]) for k in range(INIT_FRAMES)])


def load_init(path: str | Path) -> np.ndarray:
    """The (2, 16) initial states in input pixels from a labels JSON or a poses.csv."""
    from .api import init_states_from_table
    from .posesio import read_poses_csv

    p = Path(path)
    if p.suffix.lower() == ".json":
        angles, _, root = angles_from_joints(read_labels_json(p))
        return pack_state(angles, root)
    return init_states_from_table(read_poses_csv(p), p)


def mirror_states(states: np.ndarray, width: int) -> np.ndarray:
    """States of the left-right mirrored image (an involution): angles negated, x' = W - 1 - x."""
    s = np.array(states, float, copy=True)
    s[..., :N_BONES] = wrap_deg(-s[..., :N_BONES])
    s[..., N_BONES] = width - 1 - s[..., N_BONES]
    return s


def mirror_joints(joints: np.ndarray, width: int) -> np.ndarray:
    j = np.array(joints, float, copy=True)
    j[..., 0] = width - 1 - j[..., 0]
    return j


def walking_direction(masks, min_shift: float = 2.0) -> str:
    """``ltr`` or ``rtl`` from the centroid's x motion over the given masks (ltr if unclear)."""
    xs = [float(np.nonzero(m)[1].mean()) for m in masks if m.any()]
    if len(xs) >= 2 and xs[-1] - xs[0] < -min_shift:
        return "rtl"
    return "ltr"


# -- default body model and database -----------------------------------------------------------------

def silhouette_height(mask: np.ndarray) -> float:
    rows = np.flatnonzero(mask.any(axis=1))
    return float(rows[-1] - rows[0] + 1) if rows.size else 0.0


def default_body(height_px: float, kind: str = "deformable", fps: float = 30.0):
    """A generic body model: frame 0 of a fixed gait-model walk, the held-out shape, rendered so that
    its silhouette is ``height_px`` tall (the observed person's)."""
    from .body.build import build_from_part_masks
    from .gait.model import load_default_gait_model
    from .gait.sample import sample_walk
    from .render.renderer import render_sequence
    from .render.shapes import holdout_shape

    walk = sample_walk(load_default_gait_model(), 2, fps, np.random.default_rng(list(BODY_WALK_SEED)))
    shape = holdout_shape()
    h = float(height_px)
    for _ in range(2):                      # standing height -> this frame's silhouette height
        r = render_sequence(walk, shape, height_px=h, parts=True)
        got = silhouette_height(r.masks[0])
        h *= height_px / got if got else 1.0
    return build_from_part_masks({p: m[0] for p, m in r.part_masks.items()}, r.joints2d[0, :15], kind=kind,
                                 source={"type": "default", "shape": shape.name, "height_px": height_px})


def default_database(fps: float, cache_dir: Path, warn=None, progress: Progress | None = None):
    """The embedded default database at ``fps`` (sampled from the gait model), cached in ``cache_dir``.

    ``progress`` draws a bar over the rendered (walk, shape) pairs while it is built.
    """
    from .database import MotionDatabase, build_database
    from .render.shapes import default_shapes
    from .sources import default_motions

    c = DEFAULT_DB
    path = Path(cache_dir) / f"default_db_{fps:g}fps_{c['walks']}w_{c['shapes']}s_seed{c['seed']}.npz"
    if path.exists():
        try:
            return MotionDatabase.load(path), path
        except PftrackError:
            pass                           # a damaged cache is rebuilt
    if warn:
        warn(f"building the default motion database at {fps:g} fps (cached in {path.parent})")
    bar = (progress or DISABLED).bar("default database", c["walks"] * c["shapes"], unit="walks")
    db = build_database(default_motions(c["walks"], c["seconds"], fps, seed=c["seed"]),
                        default_shapes()[:c["shapes"]], fps=fps, jobs=2, progress=bar)
    bar.close()
    db.meta.update(source="embedded gait model", seed=c["seed"])
    with atomic_path(path) as tmp:
        db.save(tmp)
    return db, path


# -- outputs -------------------------------------------------------------------------------------

_SKELETON_COLOURS = {"torso": (0, 255, 255), "head": (0, 255, 255), "l_": (0, 0, 255), "r_": (255, 128, 0),
                     "v_": (0, 200, 0)}


_CONTOUR_COLOUR = (255, 255, 255)


def model_contours(body, states: np.ndarray, mirror_width: int | None = None) -> np.ndarray:
    """The posed body model's outlines of every frame, (T, M, K, 2) in input pixels.

    Deformable model: M = 5 part contours; cardboard: M = 10 trapezoids. ``states``
    are the tracker's (in the mirrored image when ``mirror_width`` is given: the
    outlines are mirrored back, ``x' = W - 1 - x``). Frames without a pose are NaN.
    """
    from .body import polygons

    states = np.asarray(states, float)
    good = np.isfinite(states).all(axis=1)
    out = None
    if good.any():
        p = polygons(body, states[good])
        out = np.full((len(states),) + p.shape[1:], np.nan)
        out[good] = p
    else:
        out = np.full((len(states), 1, 1, 2), np.nan)
    if mirror_width is not None:
        out[..., 0] = mirror_width - 1 - out[..., 0]
    return out


def draw_skeleton(img: np.ndarray, joints: np.ndarray, contours: np.ndarray | None = None) -> np.ndarray:
    """The frame (BGR) with a pose drawn: the body model's outlines and the 14 bones.

    Parameters
    ----------
    img : (H, W) or (H, W, 3) uint8
    joints : (15, 2)
        Joints in ``JOINTS`` order; nothing is drawn when one is not finite.
    contours : (M, K, 2), optional
        The posed model's closed outlines (:func:`model_contours`), drawn thin in white
        under the bones (left red, right blue, virtual green).
    """
    from .pose import BONE_CHILD, BONE_PARENT

    out = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img.copy()
    if not np.isfinite(joints).all():
        return out
    th = max(1, round(out.shape[0] / 150))
    if contours is not None and np.isfinite(contours).all():
        # Sub-pixel vertices (4 fractional bits) keep thin outlines smooth.
        pts = [np.round(c * 16).astype(np.int32) for c in contours]
        cv2.polylines(out, pts, True, _CONTOUR_COLOUR, max(1, th // 2), cv2.LINE_AA, shift=4)
    for b, name in enumerate(BONES):
        col = next(v for k, v in _SKELETON_COLOURS.items() if name.startswith(k))
        a, c = joints[BONE_PARENT[b]], joints[BONE_CHILD[b]]
        cv2.line(out, tuple(int(round(v)) for v in a), tuple(int(round(v)) for v in c), col, th, cv2.LINE_AA)
    for p in joints:
        cv2.circle(out, tuple(int(round(v)) for v in p), th + 1, (255, 255, 255), -1, cv2.LINE_AA)
    return out


def plot_angles(path: Path, table) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for b in range(10):
        axes[0 if b < 2 or b >= 6 else 1].plot(table.time_s, table.angles[:, b], label=BONES[b])
    axes[0].set_title("torso, head and arms")
    axes[1].set_title("legs")
    for ax in axes:
        ax.set_ylabel("angle (deg)")
        ax.legend(fontsize=7, ncol=4)
        ax.grid(alpha=0.3)
    axes[1].set_xlabel("time (s)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=80)
    plt.close(fig)


def _poses_json_frames(table):
    """The ``frames`` entries of ``poses.json``, one at a time."""
    def num(v):
        return None if not np.isfinite(v) else round(float(v), 4)

    for k in range(len(table)):
        yield {
            "frame": int(table.frame[k]), "time_s": num(table.time_s[k]),
            "status": table.status[k] if table.status else None,
            "energy": num(table.energy[k]) if table.energy is not None else None,
            "angles_deg": {b: num(table.angles[k, i]) for i, b in enumerate(BONES)},
            "joints": {j: [num(table.joints[k, i, 0]), num(table.joints[k, i, 1])] for i, j in enumerate(JOINTS)},
            "spread": ([num(v) for v in table.spread[k]] if table.spread is not None else None),
        }


def write_poses_json(path: Path, table, meta: dict) -> None:
    """Write ``poses.json`` ({"pftrack_poses": 1, "meta": ..., "frames": [...]}) atomically, a frame per line.

    Streamed frame by frame: building the whole document first cost about 14 kB of memory per frame.
    """
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write('{"pftrack_poses": 1,\n "meta": ' + json.dumps(meta) + ',\n "frames": [')
        for k, fr in enumerate(_poses_json_frames(table)):
            f.write(("\n  " if k == 0 else ",\n  ") + json.dumps(fr))
        f.write("\n ]}\n")


def _write_png(path: Path, img: np.ndarray) -> None:
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise PftrackError(f"cannot encode {path}")
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.tobytes())


# -- one input -----------------------------------------------------------------------------------

def job_key(path: Path, opts: TrackOptions) -> str:
    d = asdict(opts)
    for k in ("force", "argv"):
        d.pop(k)
    d["input"] = str(Path(path).resolve())
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


def is_done(out_dir: Path, key: str) -> bool:
    try:
        return json.loads((Path(out_dir) / "run.json").read_text()).get("job_key") == key
    except (OSError, ValueError, AttributeError):
        return False


def _init_for(name: str, path: Path, init: str | None, n_inputs: int) -> Path | None:
    """The init file of an input (--init FILE for one input, --init DIR/<name>.json|.csv), or None
    for automatic initialisation (--init auto, the default)."""
    if init is None or init == "auto":
        return None
    ip = Path(init)
    if not ip.is_dir():
        if n_inputs > 1:
            raise PftrackError("--init FILE gives the poses of one input; with several inputs pass "
                               "--init DIR holding <name>.json (or .csv) per input, or --init auto")
        return ip
    for c in (ip / f"{name}.json", ip / f"{name}.csv", ip / f"{path.stem}.json", ip / f"{path.stem}.csv"):
        if c.is_file():
            return c
    raise PftrackError(f"--init {ip}: no {name}.json or {name}.csv for this input "
                       "(add its labels, or track it with --init auto)")


def track_input(name: str, path: Path, out_dir: Path, opts: TrackOptions, n_inputs: int = 1,
                cache_dir: Path | None = None, progress: Progress | None = None,
                warn: Callable | None = None) -> dict:
    """Track one frames folder or video into ``out_dir``; returns the content of ``run.json``.

    ``progress`` (:class:`pftrack.progress.Progress`) draws a bar per long step:
    the background model, the tracked frames, the overlays.
    """
    from .api import track_record
    from .body import load_model
    from .database import MotionDatabase
    from .io.frames import PersonCheck, list_frame_files
    from .io.silhouettes import binarize, resolve_method, silhouettes
    from .io.sources import FolderSource, open_source
    from .posesio import PoseTable, write_poses_csv
    from .track.tracker import TrackerSettings, Tracker

    t_start = time.perf_counter()
    progress = progress or DISABLED
    path = Path(path)
    out_dir = Path(out_dir)
    source = open_source(path)
    init_path = _init_for(name, path, opts.init, n_inputs)
    if len(source) < INIT_FRAMES + 1:
        raise PftrackError(f"{path} has {len(source)} frame(s); tracking needs at least "
                           f"{INIT_FRAMES + 1} (two given initial frames and one to track)")
    init = load_init(init_path) if init_path is not None else None
    if opts.model_kind is not None and opts.model_kind not in MODEL_KINDS:
        raise PftrackError(f"unknown body model kind {opts.model_kind!r}")
    body = None
    if opts.body:
        body = load_model(opts.body)
        if opts.model_kind is not None and body.kind != opts.model_kind:
            raise PftrackError(f"{opts.body} is a {body.kind} body model but --model {opts.model_kind} was "
                               f"asked: pass --model {body.kind}, or build a {opts.model_kind} model with "
                               f"`pftrack body build --model {opts.model_kind}`")
    db = db_path = None
    if opts.db:
        db_path = Path(opts.db)
        db = MotionDatabase.load(db_path)
    fps = float(opts.fps or source.fps or (db.fps if db is not None else DEFAULT_FPS))
    # Silhouettes.
    if opts.masks:
        mdir = Path(opts.masks)
        if n_inputs > 1:
            mdir = mdir / name
        msrc = FolderSource(mdir, list_frame_files(mdir))
        if len(msrc) != len(source):
            raise PftrackError(f"{mdir} has {len(msrc)} masks but {path} has {len(source)} frames")
        seg_kind, bg_model, masks = "masks", None, (binarize(m) for m in msrc)
    else:
        bg_model = resolve_method(source, opts.segmentation)
        bar = progress.bar(f"{name}: {bg_model} background", len(source))
        seg_kind, masks = silhouettes(source, bg_model, progress=bar)
        bar.close()
        bg_model = None if seg_kind == "binary" else bg_model
    person = PersonCheck()          # all-foreground and tiny silhouettes emptied, largest component kept
    masks = map(person, masks)
    head = list(itertools.islice(masks, DIRECTION_FRAMES))
    W = head[0].shape[1]
    for t in range(INIT_FRAMES):
        if not head[t].any():
            why = f" ({person.reasons[t]})" if t in person.reasons else ""
            raise PftrackError(f"frame {t} ({source.frame_name(t)}) shows no silhouette{why}: "
                               "frames 0 and 1 must show the person (tracking starts from their poses)")
    direction = opts.direction if opts.direction != "auto" else walking_direction(head, max(2.0, 0.005 * W))
    mirrored = direction == "rtl"
    h0 = silhouette_height(head[0])
    if body is None:
        body = default_body(h0, opts.model_kind or "deformable", fps)
    elif warn and not 0.75 <= h0 / body.height_px <= 1.33:
        warn(f"warning: the first frame's silhouette is {h0:g} px tall, the body model "
             f"{body.height_px:g} px: build the body model at the frames' scale")
    if db is None:
        db, db_path = default_database(fps, cache_dir or out_dir / ".cache", warn, progress)
    elif abs(fps - db.fps) > 1e-6 * db.fps:
        # The local AR(2) models must be learnt at the video's rate.
        db = db.resampled(fps)
        if warn:
            warn(f"note: the database ({db.meta['resampled_from_fps']:g} fps) was resampled to the video's "
                 f"{fps:g} fps (features interpolated; `pftrack db build --fps {fps:g}` renders them exactly)")

    mask_dir = out_dir / "masks"

    def stream():
        for t, m in enumerate(itertools.chain(head, masks)):
            if opts.save_masks:
                _write_png(mask_dir / f"{t:06d}.png", m * 255)
            yield m[:, ::-1] if mirrored else m

    settings = TrackerSettings(**opts.settings)
    if init is None:
        from .track.initialise import auto_init
        from .track.objective import default_weights

        t_init = time.perf_counter()
        auto = auto_init([m[:, ::-1] if mirrored else m for m in head], db, body,
                         weights=settings.weights or default_weights(body.kind), seed=opts.seed)
        states0, init_record = auto.states, auto.record() | {"seconds": round(time.perf_counter() - t_init, 3)}
    else:
        states0 = mirror_states(init, W) if mirrored else init
        init_record = {"kind": "file", "path": str(Path(init_path).resolve())}
    width_factor = None
    if not opts.body:
        from .body.build import fit_width

        body, width_factor, _ = fit_width(body, [m[:, ::-1] if mirrored else m for m in head[:INIT_FRAMES]],
                                          states0)
    t1 = time.perf_counter()
    tracker = Tracker(db, body, settings, seed=opts.seed)
    bar = progress.bar(f"{name}: tracking", len(source))
    result = tracker.track(stream(), states0, progress=lambda t: bar(t + 1))
    bar.close()
    t2 = time.perf_counter()
    for line in person.warnings() if warn else ():
        warn(f"warning: {name}: {line}")
    states, joints = result.states, result.joints
    if mirrored:
        states, joints = mirror_states(states, W), mirror_joints(joints, W)
    n = len(states)
    table = PoseTable(frame=np.arange(n), time_s=np.arange(n) / fps, angles=states[:, :N_BONES],
                      joints=joints, spread=result.spread, energy=result.energy, status=list(result.status))
    outputs = ["poses.csv", "poses.json", "angles.png", "run.json"]
    run = {
        "pftrack_run": 1,
        "command": opts.argv,
        "job_key": job_key(path, opts),
        "inputs": {"name": name, "path": str(path.resolve()), "kind": source.kind, "frames": n,
                   "first_frame": source.frame_name(0), "last_frame": source.frame_name(n - 1),
                   "width": int(W), "height": int(head[0].shape[0]),
                   "frames_dir": str(path.resolve()),
                   "database": str(Path(db_path).resolve()),
                   "body": str(Path(opts.body).resolve()) if opts.body else "default",
                   "init": str(Path(init_path).resolve()) if init_path is not None else "auto",
                   "masks": str(Path(opts.masks).resolve()) if opts.masks else None},
        "initialisation": init_record,
        "silhouettes": seg_kind, "background_model": bg_model, "frames_emptied": person.summary(),
        "direction": direction, "mirrored": mirrored,
        "mirror_convention": "x' = W - 1 - x for joints and root, angles negated, left/right labels kept",
        **track_record(result, settings, opts.seed, fps, body, db, t1 - t_start, t2 - t1),
        "outputs": outputs,
    }
    run["body"]["source"] = "file" if opts.body else "default (fitted to the silhouette height and width)"
    run["body"]["width_factor"] = width_factor
    write_poses_csv(out_dir / "poses.csv", table)
    meta = {k: run[k] for k in ("inputs", "silhouettes", "direction", "mirrored", "mirror_convention",
                                "fps", "seed", "settings", "body")}
    write_poses_json(out_dir / "poses.json", table, meta)
    plot_angles(out_dir / "angles.png", table)
    try:  # the gait report beside the poses; its failure must not lose them
        from .analysis.files import analyse_and_write
        from .analysis.report import GAIT_FILES

        analyse_and_write(table, fps, run, out_dir / "poses.csv", out_dir)
        outputs[3:3] = GAIT_FILES
    except Exception as e:  # noqa: BLE001 - any failure of the analysis is only a warning here
        if warn:
            warn(f"warning: {name}: no gait analysis written ({e})")
    if opts.overlay != "none":
        # Posed frame by frame: the outlines of a whole long video would cost ~8 kB per frame.
        def polys(t, states=result.states, w=W if mirrored else None):
            return model_contours(body, states[t:t + 1], w)[0]

        _write_overlays(out_dir, source, joints, opts.overlay, fps, polys,
                        progress.bar(f"{name}: overlay", n))
        outputs.insert(3, "overlay/" if opts.overlay == "png" else "overlay.mp4")
    if opts.save_masks:
        outputs.insert(3, "masks/")
    run["seconds"]["total"] = round(time.perf_counter() - t_start, 4)
    write_text_atomic(out_dir / "run.json", json.dumps(run, indent=2) + "\n")
    return run


def _write_overlays(out_dir: Path, source, joints, kind: str, fps: float, contours=None, bar=None) -> None:
    """``overlay/NNNNNN.png`` or ``overlay.mp4``: every frame with its pose (:func:`draw_skeleton`);
    ``contours(t)`` gives frame t's model outlines."""
    def frames():
        for t, img in enumerate(source):
            yield t, draw_skeleton(img, joints[t], None if contours is None else contours(t))
            if bar:
                bar(t + 1)

    if kind == "png":
        for t, frame in frames():
            _write_png(out_dir / "overlay" / f"{t:06d}.png", frame)
        return
    writer = None
    with atomic_path(out_dir / "overlay.mp4") as tmp:
        try:
            for _, frame in frames():
                if writer is None:
                    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps,
                                             (frame.shape[1], frame.shape[0]))
                writer.write(frame)
        finally:
            if writer is not None:
                writer.release()


# -- a batch ---------------------------------------------------------------------------------------

class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`track_inputs`; ``summary`` is what ``summary.json`` holds now."""

    def __init__(self, summary: dict):
        super().__init__()
        self.summary = summary


# Write errors that would fail every later input as well: they stop the batch.
_FATAL_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS}
_TEMP_RANDOM = re.compile(r"[a-z0-9_]{8}")


def is_atomic_temp(filename: str) -> bool:
    """Is this the name of a temporary file of :func:`pftrack.fileio.atomic_path`?

    Those are ``.<name>.<8 random characters><the name's suffixes, or .tmp>``; one is
    left behind only when its process was killed (``kill -9``) while writing.
    """
    if not filename.startswith("."):
        return False
    f = filename[1:]
    for i, ch in enumerate(f):
        if ch == "." and i > 0:
            name, rest = f[:i], f[i + 1:]
            if _TEMP_RANDOM.fullmatch(rest[:8]) and rest[8:] == ("".join(Path(name).suffixes) or ".tmp"):
                return True
    return False


def remove_stale_temps(folder: Path, subfolders=("overlay", "masks")) -> int:
    """Delete the temporary files killed runs left in ``folder`` (and its ``subfolders``); how many."""
    n = 0
    for d in [Path(folder)] + [Path(folder) / s for s in subfolders]:
        try:
            files = [f for f in d.iterdir() if is_atomic_temp(f.name) and f.is_file()]
        except OSError:
            continue
        for f in files:
            with contextlib.suppress(OSError):
                f.unlink()
                n += 1
    return n


def _check_writable(folder: Path) -> None:
    """Refuse an output folder that cannot be written before any input is tracked."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".pftrack-write-test.", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise PftrackError(f"cannot write to the output folder {folder}: {e.strerror or e}") from None


def run_log(name: str, run: dict) -> str:
    """The ``--verbose`` line of a tracked input: segmentation, direction, fps, database, body, timing."""
    inp, sec = run["inputs"], run["seconds"]
    seg = run["silhouettes"] + (f" ({run['background_model']})" if run.get("background_model") else "")
    return (f"{name}: silhouettes {seg}; direction {run['direction']}"
            f"{' (mirrored for tracking)' if run['mirrored'] else ''}; {run['fps']:g} fps; "
            f"database {inp['database']} ({run['database']['frames']} frames); "
            f"body {inp['body']} ({run['body']['kind']}, {run['body']['height_px']:.1f} px); "
            f"{inp['frames']} frames in {sec['total']:.1f} s (setup {sec['setup']:.1f} s, "
            f"tracking {sec['tracking']:.1f} s, {sec['per_frame_mean']:.3f} s per frame)")


def _track_task(name: str, path: Path, odir: Path, opts: TrackOptions, n_inputs: int, cache_dir: Path,
                progress: Progress | None = None, warn: Callable | None = None) -> dict:
    """Track one input of a batch, here, in a worker process or on a Dask worker.

    Returns its summary entry fields, plus ``messages`` (the warnings, when no live
    ``warn`` was given) and ``log`` (:func:`run_log`) for the caller to print.
    """
    from .runner import checkpoint

    messages: list[str] = []
    t0 = time.perf_counter()
    res: dict = {}
    # Every progress update (each frame) is a point where a Ctrl-C stops the input.
    progress = (progress or Progress(enabled=False)).with_check(checkpoint)
    try:
        remove_stale_temps(odir)
        run = track_input(name, path, odir, opts, n_inputs=n_inputs, cache_dir=cache_dir,
                          progress=progress, warn=warn or messages.append)
        res.update(status="done", frames=run["inputs"]["frames"], frames_per_status=run["frames_per_status"],
                   mirrored=run["mirrored"], per_frame_s=run["seconds"]["per_frame_mean"],
                   log=run_log(name, run))
    except PftrackError as e:
        cause = e.__cause__
        res.update(status="failed", reason=str(e),
                   fatal=isinstance(cause, OSError) and cause.errno in _FATAL_ERRNOS)
    res["seconds"] = round(time.perf_counter() - t0, 3)
    res["messages"] = messages
    return res


def track_inputs(inputs, out_dir, opts: TrackOptions, progress: Progress | None = None, warn=None, say=None,
                 jobs: int = 1, dask: str | None = None) -> dict:
    """Track every input (frames folders, videos, collections); write and return ``summary.json``.

    One frames folder or video is written directly in ``out_dir``; several (or a
    collection folder) under ``out_dir/<name>/``. An input that fails is recorded with
    its reason and the others go on, except after a full disk or a read-only file
    system (PftrackError). ``summary.json`` is rewritten as each input finishes, so it
    stays consistent when the run is stopped.

    Parameters
    ----------
    inputs : list of paths
    out_dir : path
    opts : TrackOptions
    progress : pftrack.progress.Progress, optional
        Bars (per step with ``jobs=1``, per input otherwise) and the ``--verbose`` log.
    warn, say : callable, optional
        Print a warning, a line of the normal output.
    jobs : int
        Inputs tracked at once in worker processes (:func:`pftrack.parallel.process_pool`).
    dask : str, optional
        Address of a Dask scheduler: one task per input there (the workers must see the
        same paths: ``pip install 'pftrack[dask]'``).

    Raises
    ------
    Interrupted
        Ctrl-C; ``summary.json`` lists the inputs done so far, the others as
        ``interrupted``.
    """
    from .io.sources import expand_inputs
    from .runner import run_tasks

    progress = progress or DISABLED
    out = Path(out_dir)
    named = expand_inputs(inputs)
    single = len(named) == 1 and len(inputs) == 1 and Path(named[0][1]) == Path(inputs[0])
    _check_writable(out)
    remove_stale_temps(out, subfolders=(".cache",))
    entries, tasks, todo = [], [], []
    for name, path in named:
        odir = out if single else out / name
        entry = {"name": name, "input": str(path), "out": str(odir), "status": "pending"}
        entries.append(entry)
        if not opts.force and is_done(odir, job_key(path, opts)):
            entry.update(status="skipped", reason="already done (use --force to redo)", seconds=0.0)
            if say:
                say(f"{name}: already done, skipped (--force to redo)")
        else:
            # Absolute paths: a Dask worker does not run in this directory.
            todo.append(entry)
            tasks.append((name, Path(path).absolute(), odir.absolute(), opts, len(named),
                          (out / ".cache").absolute()))

    def write_summary() -> dict:
        summary = {"pftrack_summary": 1, "command": opts.argv, "inputs": entries,
                   "counts": dict(Counter(e["status"] for e in entries))}
        if not single or entries[0]["status"] != "failed":
            write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
        return summary

    parallel = bool(dask) or (jobs > 1 and len(tasks) > 1)
    batch_bar = progress.bar("inputs", len(tasks), unit="inputs") if parallel else None
    finished = 0

    def on_result(i: int, res: dict) -> None:
        nonlocal finished
        entry = todo[i]
        for m in res.pop("messages"):
            if warn:
                warn(f"{entry['name']}: {m}")
        log, fatal, per_frame = res.pop("log", None), res.pop("fatal", False), res.pop("per_frame_s", None)
        entry.update(res)
        finished += 1
        if batch_bar:
            batch_bar(finished)
        if log:
            progress.log(log)
        if say and entry["status"] == "done":
            st = ", ".join(f"{k} {v}" for k, v in entry["frames_per_status"].items() if v)
            say(f"{entry['name']}: wrote {entry['out']}/poses.csv: {entry['frames']} frames ({st}), "
                f"{per_frame:.3f} s per frame")
        if fatal:
            raise PftrackError(entry["reason"] + (" (the batch stopped; re-run the same command to resume)"
                                                  if len(named) > 1 else ""))
        write_summary()

    try:
        run_tasks(_track_task, tasks, on_result, jobs=jobs, dask=dask,
                  local_fn=functools.partial(_track_task, progress=progress, warn=warn))
    except KeyboardInterrupt:
        for e in todo:
            if e["status"] == "pending":
                e["status"] = "interrupted"
        summary = {}
        with contextlib.suppress(PftrackError):
            summary = write_summary()
        raise Interrupted(summary) from None
    except PftrackError:
        with contextlib.suppress(PftrackError):
            write_summary()
        raise
    finally:
        if batch_bar:
            batch_bar.close()
    return write_summary()
