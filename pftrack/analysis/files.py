"""The file edge of the gait analysis: a track folder (or a poses.csv) in, the four gait files out."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import PftrackError
from ..fileio import read_json
from .gait import analyse_poses, to_json
from .report import write_gait_outputs

AUTO_NOTE = ("left and right are arbitrary: the track started from an automatic initialisation, which cannot "
             "tell them apart in a binary silhouette, so 'left' may be the subject's right throughout "
             "(the two sides' figures are exchanged then)")
USER_NOTE = "left and right as in the start poses given by the user ({})"
FILE_NOTE = "no run.json beside the poses: left and right as labelled in the file"


def labels_from_run(run: dict | None) -> tuple[str, str]:
    """``(labels_source, labels_note)`` of a track from its ``run.json`` (None: a plain poses file)."""
    if not run:
        return "as_labelled", FILE_NOTE
    init = run.get("initialisation") or {}
    if init.get("kind") == "file":
        return "user", USER_NOTE.format(init.get("path", "a file"))
    return "automatic", AUTO_NOTE


def fps_from_times(frame: np.ndarray, time_s: np.ndarray) -> float | None:
    """The frame rate implied by a poses.csv's ``frame`` and ``time_s`` columns (None if they cannot tell).

    Frames over seconds between the first and the last timed row, to 6 significant digits (the
    precision of the file's numbers).
    """
    f, t = np.asarray(frame, float), np.asarray(time_s, float)
    ok = np.isfinite(t)
    if ok.sum() < 2 or t[ok][-1] <= t[ok][0]:
        return None
    return float(f"{(f[ok][-1] - f[ok][0]) / (t[ok][-1] - t[ok][0]):.6g}")


def resolve_poses(path: str | Path) -> tuple[Path, dict | None]:
    """The poses.csv of a track folder (or the file itself) and the folder's run.json, if any.

    Raises
    ------
    PftrackError
        The path is neither a poses file nor a folder holding ``poses.csv``.
    """
    p = Path(path)
    if p.is_dir():
        poses = p / "poses.csv"
        if not poses.is_file():
            raise PftrackError(f"{p}: no poses.csv in this folder (pass a `pftrack track` output folder "
                               "or a poses.csv file)")
    elif p.is_file():
        poses = p
    else:
        raise PftrackError(f"{p}: no such folder or file")
    run_path = poses.parent / "run.json"
    run = read_json(run_path) if run_path.is_file() and poses.name == "poses.csv" else None
    return poses, run


def analyse_track(path: str | Path, out_dir: str | Path | None = None, stature_m: float | None = None,
                  fps: float | None = None) -> dict:
    """Analyse a track folder (or a poses.csv) and write ``gait.json``, ``gait.csv``, ``cycles.png``,
    ``report.html``.

    Parameters
    ----------
    path : folder holding ``poses.csv`` (and ``run.json``), or a poses.csv file
    out_dir : where to write (default: beside the poses)
    stature_m : standing height in metres (adds metres to step length and speed)
    fps : frame rate; default ``run.json``'s, else from the ``time_s`` column

    Returns
    -------
    dict
        The ``gait.json`` document.

    Raises
    ------
    PftrackError
        Unreadable poses, no frame rate, a walk without a direction.
    """
    from ..posesio import read_poses_csv

    poses, run = resolve_poses(path)
    table = read_poses_csv(poses)
    if fps is None:
        fps = (run or {}).get("fps") or fps_from_times(table.frame, table.time_s)
    if fps is None or not math.isfinite(float(fps)):
        raise PftrackError(f"{poses}: cannot tell the frame rate (no run.json, no time_s): pass --fps")
    return analyse_and_write(table, float(fps), run, poses, out_dir if out_dir is not None else poses.parent,
                             stature_m)


def analyse_and_write(table, fps: float, run: dict | None, poses: str | Path, out_dir: str | Path,
                      stature_m: float | None = None) -> dict:
    """Analyse a PoseTable (``run``: its track's ``run.json`` content or None) and write the gait files.

    Returns the ``gait.json`` document. ``pftrack track`` calls this beside each input's poses.csv.
    """
    source, note = labels_from_run(run)
    g = analyse_poses(table, float(fps), direction=(run or {}).get("direction"), stature_m=stature_m,
                      labels_source=source, labels_note=note)
    g.source = str(poses)
    doc = to_json(g)
    write_gait_outputs(doc, out_dir)
    return doc
