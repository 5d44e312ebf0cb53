"""The public Python API in one place, and the file-to-file jobs behind ``pftrack track`` and ``evaluate``.

Everything a tracking script needs (``docs/api.md`` has a runnable example)::

    from pftrack.api import (MotionDatabase, build_database, default_motions, default_shapes,
                             load_model, Tracker, TrackerSettings, write_poses_csv, read_poses_csv)

:func:`track_folder` and :func:`evaluate_files` are the jobs of the two
commands, usable from Python too; the CLI only parses arguments and prints.
"""

from __future__ import annotations

import json
import platform
import time
from collections import Counter
from dataclasses import asdict
from pathlib import Path
from typing import Callable

import numpy as np

from . import __version__
from .body import CardboardModel, DeformableModel, build_from_render, load_model, save_model
from .database import MotionDatabase, build_database
from .errors import ParseError, PftrackError
from .evaluation.metrics import (FAILURE_DEG, FAILURE_RUN, frames_until_failure, per_frame_joint_error,
                                 per_frame_virtual_error)
from .fileio import write_text_atomic
from .io import open_frame_folder, read_mask
from .pose import N_DOF, pack_state
from .posesio import PoseTable, read_poses_csv, write_poses_csv
from .render.shapes import default_shapes, holdout_shape
from .sources import default_motions
from .track.tracker import TrackerSettings, TrackResult, Tracker

__all__ = [
    "CardboardModel", "DeformableModel", "MotionDatabase", "PoseTable", "TrackResult", "Tracker",
    "TrackerSettings", "build_database", "build_from_render", "default_motions", "default_shapes",
    "evaluate_files", "evaluate_tables", "holdout_shape", "init_states_from_table", "load_model",
    "open_frame_folder", "read_mask", "read_poses_csv", "save_model", "track_folder", "versions",
    "write_poses_csv",
]

INIT_FRAMES = 2
MODEL_KINDS = ("deformable", "cardboard")


def versions() -> dict:
    """Versions of pftrack and the libraries whose numbers a result depends on."""
    import cv2
    import numba
    import scipy

    return {"pftrack": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__, "opencv": cv2.__version__}


def init_states_from_table(table: PoseTable, path: str | Path = "<init>") -> np.ndarray:
    """The (2, 16) states [angles, root] of frames 0 and 1 of a ``poses.csv`` table.

    Raises
    ------
    ParseError
        A frame is missing or one of its 14 angles or its root is unknown.
    """
    out = np.empty((INIT_FRAMES, N_DOF))
    for t in range(INIT_FRAMES):
        rows = np.flatnonzero(table.frame == t)
        if rows.size == 0:
            raise ParseError(path, f"no row for frame {t}: the initial poses are those of frames 0 and 1")
        s = pack_state(table.angles[rows[0]], table.root[rows[0]])
        if not np.isfinite(s).all():
            raise ParseError(path, f"frame {t} has an unknown angle or root position "
                                   "(the initial poses need all 14 angles and root_x, root_y)")
        out[t] = s
    return out


def _database_summary(db: MotionDatabase) -> dict:
    return {"frames": len(db), "sequences": len(db.sequences), "motions": len(db.motions),
            "shapes": sorted({s.shape for s in db.sequences}), "fps": db.fps,
            "source": db.meta.get("source")}


def _checked_frames(frames, n_init: int = INIT_FRAMES):
    """The masks of ``frames``, refusing empty initial frames (their poses are given)."""
    for t, m in enumerate(frames):
        if t < n_init and not m.any():
            raise PftrackError(f"frame {t} ({frames.paths[t].name}) shows no silhouette: "
                               "the first two frames, whose poses --init gives, must show the person")
        yield m


def track_folder(frames_dir: str | Path, db_path: str | Path, body_path: str | Path,
                 out_dir: str | Path, init_path: str | Path | None, settings: TrackerSettings | None = None,
                 seed: int = 0, model_kind: str | None = None, fps: float | None = None,
                 progress: Callable[[int, int], None] | None = None, warn: Callable[[str], None] | None = None,
                 argv: list[str] | None = None) -> dict:
    """Track a folder of silhouette masks and write ``out_dir/poses.csv`` and ``out_dir/run.json``.

    Parameters
    ----------
    frames_dir : folder of PNG/JPEG/BMP/TIFF masks, tracked in natural sort order
    db_path : motion database ``.npz`` (``pftrack db build``)
    body_path : body model JSON (``pftrack body build``), in the frames' pixel scale
    out_dir : output folder (created; nothing is written unless the whole run succeeds)
    init_path : ``poses.csv`` whose frames 0 and 1 give the initial states (required for now)
    settings : TrackerSettings (defaults if None)
    seed : seed of the tracker's Generator
    model_kind : "deformable" or "cardboard"; must match the body file (None: the file's kind)
    fps : frame rate for ``time_s`` (default: the database's)
    progress : called as ``progress(done, total)`` after each frame
    warn : called with warnings (e.g. a body model of another scale than the frames)

    Returns
    -------
    dict
        The content of ``run.json``.
    """
    settings = settings or TrackerSettings()
    frames = open_frame_folder(frames_dir)
    if init_path is None:
        raise PftrackError("--init TRUTH.csv is required: give the poses of the first two frames in a "
                           "poses.csv file (automatic initialisation is not available yet)")
    if len(frames) < INIT_FRAMES + 1:
        raise PftrackError(f"{frames_dir} has {len(frames)} image(s); tracking needs at least "
                           f"{INIT_FRAMES + 1} (two given initial frames and one to track)")
    init = init_states_from_table(read_poses_csv(init_path), init_path)
    body = load_model(body_path)
    if model_kind is not None and model_kind not in MODEL_KINDS:
        raise PftrackError(f"unknown body model kind {model_kind!r} (choose {', '.join(MODEL_KINDS)})")
    if model_kind is not None and body.kind != model_kind:
        raise PftrackError(f"{body_path} is a {body.kind} body model but --model {model_kind} was asked: "
                           f"pass --model {body.kind}, or build a {model_kind} model with "
                           f"`pftrack body build --model {model_kind}`")
    db = MotionDatabase.load(db_path)
    fps = float(fps) if fps is not None else float(db.fps)
    if warn and abs(fps - db.fps) > 1e-6 * db.fps:
        warn(f"warning: --fps {fps:g} differs from the database's {db.fps:g} fps; "
             "the local dynamics are learnt at the database's rate")

    def checked():
        for t, m in enumerate(_checked_frames(frames)):
            if t == 0 and warn:
                rows = np.flatnonzero(m.any(axis=1))
                h = float(rows[-1] - rows[0] + 1) if rows.size else 0.0
                if h and not 0.75 <= h / body.height_px <= 1.33:
                    warn(f"warning: the first frame's silhouette is {h:g} px tall, the body model "
                         f"{body.height_px:g} px: build the body model at the frames' scale")
            yield m

    def on_frame(t):
        if progress:
            progress(t + 1, len(frames))

    t0 = time.perf_counter()
    tracker = Tracker(db, body, settings, seed=seed)
    t1 = time.perf_counter()
    result = tracker.track(checked(), init, progress=on_frame)
    t2 = time.perf_counter()
    run = {
        "pftrack_run": 1,
        "command": argv,
        "inputs": {"frames_dir": str(Path(frames_dir).resolve()), "frames": len(frames),
                   "first_frame": frames.paths[0].name, "last_frame": frames.paths[-1].name,
                   "database": str(Path(db_path).resolve()), "body": str(Path(body_path).resolve()),
                   "init": str(Path(init_path).resolve())},
        **track_record(result, settings, seed, fps, body, db, t1 - t0, t2 - t1),
        "outputs": ["poses.csv", "run.json"],
    }
    out = Path(out_dir)
    write_poses_csv(out / "poses.csv", result.to_table(fps))
    write_text_atomic(out / "run.json", json.dumps(run, indent=2) + "\n")
    return run


def track_record(result: TrackResult, settings: TrackerSettings, seed: int, fps: float, body, db,
                 setup_s: float, tracking_s: float) -> dict:
    """The ``run.json`` fields every tracking job records: settings, seed, fps, body, database,
    versions, frames per status and timings."""
    counts = Counter(result.status)
    return {
        # The tracker's own copy: defaults it resolved (the body kind's weights) are filled in.
        "settings": ({k: v for k, v in result.settings.items() if k != "seed"} if result.settings
                     else asdict(settings)),
        "seed": int(seed),
        "fps": fps,
        "body": {"kind": body.kind, "K": body.K, "height_px": body.height_px},
        "database": _database_summary(db),
        "versions": versions(),
        "frames_per_status": {s: counts.get(s, 0) for s in ("ok", "lost", "reinit", "no_silhouette")},
        "seconds": {"setup": round(setup_s, 4), "tracking": round(tracking_s, 4),
                    "per_frame_mean": round(float(np.mean(result.seconds)), 5)},
        "frame_seconds": [round(float(s), 5) for s in result.seconds],
    }


def _mean(a) -> float | None:
    a = np.asarray(a, float)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else None


def evaluate_tables(pred: PoseTable, truth: PoseTable, n_init: int = INIT_FRAMES,
                    threshold: float = FAILURE_DEG, run: int = FAILURE_RUN) -> dict:
    """Errors of a track against the truth (``DESIGN.md`` definitions).

    Frames are matched by their ``frame`` column, which must hold the same frames in both.
    Means are over the frames where both poses are known (``None`` if there is none).
    ``after_init`` leaves out frames 0 .. n_init-1, whose poses a tracker is usually given.

    Raises
    ------
    PftrackError
        The two tables do not hold the same frames.
    """
    if len(pred) != len(truth) or not np.array_equal(pred.frame, truth.frame):
        if len(pred) != len(truth):
            raise PftrackError(f"the prediction has {len(pred)} frames and the truth {len(truth)}: "
                               "evaluate a track against the truth of the same frames")
        k = int(np.flatnonzero(pred.frame != truth.frame)[0])
        raise PftrackError(f"row {k + 1}: the prediction's frame {int(pred.frame[k])} is the truth's "
                           f"frame {int(truth.frame[k])}; the two files must list the same frames")
    joint = per_frame_joint_error(pred.angles, truth.angles)
    virtual = per_frame_virtual_error(pred.angles, truth.angles)
    later = pred.frame >= n_init
    status = pred.status if pred.status is not None else [""] * len(pred)
    counts = Counter(s or "unknown" for s in status)
    fail = frames_until_failure(joint, threshold, run)
    return {
        "frames": len(pred),
        "frames_evaluated": int(np.isfinite(joint).sum()),
        "joint_angle_error_deg": _mean(joint),
        "joint_angle_error_after_init_deg": _mean(joint[later]),
        "virtual_angle_error_deg": _mean(virtual),
        "virtual_angle_error_after_init_deg": _mean(virtual[later]),
        "init_frames": n_init,
        "frames_until_failure": int(fail),
        "failure_rule": {"threshold_deg": threshold, "run": run},
        "frames_per_status": dict(counts),
        "per_frame": [{"frame": int(f), "joint_deg": _mean([j]), "virtual_deg": _mean([v]),
                       "status": s or None}
                      for f, j, v, s in zip(pred.frame, joint, virtual, status)],
    }


def evaluate_files(pred_path: str | Path, truth_path: str | Path, **kw) -> dict:
    """:func:`evaluate_tables` on two ``poses.csv`` files."""
    res = evaluate_tables(read_poses_csv(pred_path), read_poses_csv(truth_path), **kw)
    return {"pred": str(pred_path), "truth": str(truth_path)} | res
