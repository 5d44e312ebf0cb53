"""The public Python API in one place, and the file-to-file jobs behind ``pftrack track`` and ``evaluate``.

Everything a tracking script needs (``docs/api.md`` has a runnable example)::

    from pftrack.api import (MotionDatabase, build_database, default_motions, default_shapes,
                             load_model, Tracker, TrackerSettings, write_poses_csv, read_poses_csv)

:func:`track_folder` and :func:`evaluate_files` are the jobs of the two
commands, usable from Python too; the CLI only parses arguments and prints.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict
from pathlib import Path
from typing import Callable

import numpy as np

from .body import CardboardModel, DeformableModel, build_from_render, load_model, save_model
from .database import MotionDatabase, build_database
from .errors import PftrackError
from .evaluation.metrics import (EXCHANGE_MARGIN_DEG, FAILURE_DEG, FAILURE_RUN, frames_until_failure,
                                 label_errors, per_frame_virtual_error)
from .io import open_frame_folder, read_mask
from .posesio import PoseTable, read_poses_csv, write_poses_csv
from .render.shapes import default_shapes, holdout_shape
from .sources import default_motions
from .track.tracker import TrackerSettings, TrackResult, Tracker, prior_floor_settings
from .video.labels import init_states_from_table
from .video.options import INIT_FRAMES, TrackOptions
from .video.pipeline import track_input
from .video.record import track_record, versions  # noqa: F401 - track_record: kept importable from here

__all__ = [
    "CardboardModel", "DeformableModel", "MotionDatabase", "PoseTable", "TrackResult", "Tracker",
    "TrackerSettings", "build_database", "build_from_render", "default_motions", "default_shapes",
    "evaluate_files", "evaluate_tables", "holdout_shape", "init_states_from_table", "load_model",
    "open_frame_folder", "prior_floor_settings", "read_mask", "read_poses_csv", "save_model", "track_folder",
    "versions", "write_poses_csv",
]


def track_folder(frames_dir: str | Path, db_path: str | Path | None = None, body_path: str | Path | None = None,
                 out_dir: str | Path = "track_out", init_path: str | Path | None = None,
                 settings: TrackerSettings | None = None, seed: int = 0, model_kind: str | None = None,
                 fps: float | None = None, progress: Callable[[int, int], None] | None = None,
                 warn: Callable[[str], None] | None = None, argv: list[str] | None = None) -> dict:
    """Track one frames folder (or video) exactly as ``pftrack track`` does; write its outputs to ``out_dir``.

    Parameters
    ----------
    frames_dir : folder of frames (masks or plain images, natural sort order) or a video file
    db_path : motion database ``.npz`` (``pftrack db build``); None: the embedded default
    body_path : body model JSON (``pftrack body build``); None: a generic model fitted to the silhouette
    out_dir : output folder (``poses.csv``, ``poses.json``, ``angles.png``, ``run.json``)
    init_path : labels JSON or ``poses.csv`` giving frames 0 and 1; None: automatic initialisation
    settings : TrackerSettings (defaults if None)
    seed : seed of the tracker's Generator
    model_kind : "deformable" or "cardboard"; must match the body file (None: the file's kind)
    fps : frame rate (default: the video's, else the database's, else 25)
    progress : called as ``progress(done, total)`` after each frame
    warn : called with warnings (e.g. a body model of another scale than the frames)

    Returns
    -------
    dict
        The content of ``run.json``.
    """
    opts = TrackOptions(db=None if db_path is None else str(db_path),
                        body=None if body_path is None else str(body_path),
                        init=None if init_path is None else str(init_path),
                        fps=fps, settings=asdict(settings or TrackerSettings()), seed=int(seed),
                        model_kind=model_kind, argv=argv)
    path = Path(frames_dir)
    return track_input(path.stem, path, Path(out_dir), opts, progress=progress, warn=warn)


def _mean(a) -> float | None:
    a = np.asarray(a, float)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else None


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def evaluate_tables(pred: PoseTable, truth: PoseTable, n_init: int = INIT_FRAMES,
                    threshold: float = FAILURE_DEG, run: int = FAILURE_RUN) -> dict:
    """Errors of a track against the truth (``DESIGN.md`` definitions).

    Frames are matched by their ``frame`` column, which must hold the same frames in both.
    Means are over the frames where both poses are known (``None`` if there is none).
    ``after_init`` leaves out frames 0 .. n_init-1, whose poses a tracker is usually given.
    Left/right labels (DESIGN.md): over all frames, ``joint_angle_error_relabelled_deg`` is the
    better of the two whole-track labellings and ``frames_exchanged`` the fraction of frames whose
    error against the truth with left and right exchanged is more than 2 degrees below the error
    against the truth (:func:`pftrack.evaluation.metrics.label_errors`).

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
    lab = label_errors(pred.angles, truth.angles)
    joint = lab.per_frame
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
        "joint_angle_error_relabelled_deg": _finite(lab.jae_relabelled_deg),
        "frames_exchanged": _finite(lab.frames_exchanged),
        "exchange_margin_deg": EXCHANGE_MARGIN_DEG,
        "virtual_angle_error_deg": _mean(virtual),
        "virtual_angle_error_after_init_deg": _mean(virtual[later]),
        "init_frames": n_init,
        "frames_until_failure": int(fail),
        "failure_rule": {"threshold_deg": threshold, "run": run},
        "frames_per_status": dict(counts),
        "per_frame": [{"frame": int(f), "joint_deg": _mean([j]), "joint_exchanged_deg": _mean([jx]),
                       "virtual_deg": _mean([v]), "status": s or None}
                      for f, j, jx, v, s in zip(pred.frame, joint, lab.per_frame_exchanged, virtual, status)],
    }


def evaluate_files(pred_path: str | Path, truth_path: str | Path, **kw) -> dict:
    """:func:`evaluate_tables` on two ``poses.csv`` files."""
    res = evaluate_tables(read_poses_csv(pred_path), read_poses_csv(truth_path), **kw)
    return {"pred": str(pred_path), "truth": str(truth_path)} | res
