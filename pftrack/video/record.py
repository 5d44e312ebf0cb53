"""What a tracking run records: the fields of ``run.json`` and the ``--verbose`` line."""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..environment import machine, versions
from ..posesio import STATUSES


def database_summary(db) -> dict:
    """The ``run.json`` ``database`` record: size, shapes, rate, source."""
    return {"frames": len(db), "sequences": len(db.sequences), "motions": len(db.motions),
            "shapes": sorted({s.shape for s in db.sequences}), "fps": db.fps,
            "source": db.meta.get("source"), "resampled_from_fps": db.meta.get("resampled_from_fps")}


def track_record(result, settings, seed: int, fps: float, body, db, setup_s: float, tracking_s: float) -> dict:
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
        "database": database_summary(db),
        "versions": versions(),
        "machine": machine(),
        # The four statuses always, and any other the tracker reported (e.g. a newer tracker's).
        "frames_per_status": {s: counts.get(s, 0) for s in STATUSES}
                             | dict(sorted(counts.items())),
        # Every change of left/right labels the tracker made (docs/tracking.md, "Labels").
        "labels": result.labels or {"relabelled": {}, "start_repairs": []},
        # Frames whose likelihood took the prediction where the background has the person's colours.
        "unobservable_filled_frames": list(getattr(result, "filled_frames", [])),
        "seconds": {"setup": round(setup_s, 4), "tracking": round(tracking_s, 4),
                    "per_frame_mean": round(float(np.mean(result.seconds)), 5)},
        "frame_seconds": [round(float(s), 5) for s in result.seconds],
    }


def _resolved(p) -> str | None:
    return str(Path(p).resolve()) if p else None


def inputs_record(name: str, path: Path, source, n_frames: int, shape: tuple[int, int], db_path, opts,
                  init_path) -> dict:
    """The ``run.json`` ``inputs`` record: what was tracked, with what database, body, start and masks."""
    return {"name": name, "path": _resolved(path), "kind": source.kind, "frames": n_frames,
            "first_frame": source.frame_name(0), "last_frame": source.frame_name(n_frames - 1),
            "width": int(shape[1]), "height": int(shape[0]),
            "frames_dir": _resolved(path),
            "database": _resolved(db_path),
            "body": _resolved(opts.body) or "default",
            "init": _resolved(init_path) or "auto",
            "masks": _resolved(opts.masks)}


def run_log(name: str, run: dict) -> str:
    """The ``--verbose`` line of a tracked input: segmentation, direction, fps, database, body, timing."""
    inp, sec = run["inputs"], run["seconds"]
    seg = run["silhouettes"] + (f" ({run['background_model']})" if run.get("background_model") else "")
    aligned = run.get("input_kind", {}).get("kind") == "aligned"
    how = run.get("direction_method", {}).get("method")
    return (f"{name}: {'aligned silhouettes ' if aligned else ''}silhouettes {seg}; direction {run['direction']}"
            f"{f' (by {how})' if aligned else ''}"
            f"{' (mirrored for tracking)' if run['mirrored'] else ''}; {run['fps']:g} fps; "
            f"database {inp['database']} ({run['database']['frames']} frames); "
            f"body {inp['body']} ({run['body']['kind']}, {run['body']['height_px']:.1f} px); "
            f"{inp['frames']} frames in {sec['total']:.1f} s (setup {sec['setup']:.1f} s, "
            f"tracking {sec['tracking']:.1f} s, {sec['per_frame_mean']:.3f} s per frame)")
