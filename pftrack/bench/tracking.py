"""Tracking speed and accuracy of both search methods on one held-out sequence, side by side.

``python -m pftrack.bench.tracking --mocap ../shared/data/cmu --trial 35_10 [--frames 100]
[--repeats 3] [--db DB30.npz] [--json]``

The trial is rendered at 30 fps with the held-out body shape (``holdout_shape``) and tracked against
the database without that trial, from its true first two frames; the methods alternate within each
repeat so that both see the same machine load. Reports the median seconds per frame (frames per
second) and the joint angle error of each.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from ..errors import PftrackError


def run_tracking_benchmark(mocap: str, trial: str, frames: int = 100, repeats: int = 3,
                           db_path: str | None = None, fps: float = 30.0,
                           methods=("apf", "optimizer"), **settings) -> dict:
    from ..database import MotionDatabase, build_database
    from ..evaluation.metrics import per_frame_joint_error
    from ..evaluation.sequences import render_validation_sequence
    from ..mocap.load import find_trials
    from ..render.shapes import default_shapes, holdout_shape
    from ..sideview import to_camera
    from ..sources import motions_from_folders
    from ..track.tracker import Tracker, TrackerSettings, prior_floor_settings

    # Only the trial leaves the database, its subject's other trials stay: the prior floors for that.
    settings = {**prior_floor_settings(True), **settings}
    trials = {t.trial: t for t in find_trials(mocap)}
    if trial not in trials:
        raise PftrackError(f"trial {trial} is not in {mocap}")
    t = trials[trial]
    db = (MotionDatabase.load(db_path) if db_path else
          build_database(motions_from_folders([mocap]), default_shapes(), fps=fps, jobs=2))
    db = db.without_motion(trial)
    seq = render_validation_sequence(to_camera(t.load()), holdout_shape(), fps,
                                     n_frames=frames)
    n = min(frames, len(seq))
    out = {m: {"s_per_frame": [], "jae": []} for m in methods}
    for _ in range(repeats):
        for m in methods:
            tr = Tracker(db, seq.bodies["deformable"], TrackerSettings(method=m, **settings), seed=0)
            t0 = time.perf_counter()
            res = tr.track(seq.masks[:n], seq.truth[:2])
            out[m]["s_per_frame"].append((time.perf_counter() - t0) / n)
            out[m]["jae"].append(float(np.nanmean(per_frame_joint_error(res.states[2:], seq.truth[2:n]))))
    summary = {"sequence": seq.name, "frames": n, "database_rows": len(db), "repeats": repeats,
               "settings": settings}
    for m in methods:
        s = float(np.median(out[m]["s_per_frame"]))
        summary[m] = {"s_per_frame_median": s, "fps": 1.0 / s, "jae_deg": out[m]["jae"][0],
                      "s_per_frame_runs": out[m]["s_per_frame"]}
    if "apf" in methods and "optimizer" in methods:
        summary["optimizer_over_apf_time"] = summary["optimizer"]["s_per_frame_median"] / summary["apf"]["s_per_frame_median"]
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.tracking", description=__doc__.splitlines()[0])
    ap.add_argument("--mocap", required=True)
    ap.add_argument("--trial", default="35_10")
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--db")
    ap.add_argument("--methods", nargs="+", default=["apf", "optimizer"], choices=["apf", "optimizer"])
    ap.add_argument("--particles", type=int)
    ap.add_argument("--layers", type=int)
    ap.add_argument("--shrink", type=float, help="apf diffusion shrink per layer")
    ap.add_argument("--dynamics", choices=["local", "global"])
    ap.add_argument("--ess", type=float, help="apf effective sample size fraction")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    settings = {k: v for k, v in (("particles", a.particles), ("layers", a.layers),
                                  ("diffusion_shrink", a.shrink), ("ess_fraction", a.ess),
                                  ("dynamics", a.dynamics)) if v is not None}
    r = run_tracking_benchmark(a.mocap, a.trial, a.frames, a.repeats, a.db, methods=tuple(a.methods),
                               **settings)
    if a.json:
        print(json.dumps(r, indent=2))
        return 0
    print(f"tracking {r['sequence']}, {r['frames']} frames at 30 fps, database {r['database_rows']} rows, "
          f"median of {r['repeats']}:")
    for m in a.methods:
        x = r[m]
        print(f"  {m:9s}: {x['s_per_frame_median']:.3f} s/frame ({x['fps']:.2f} frames/s), "
              f"joint angle error {x['jae_deg']:.2f} deg {settings or ''}")
    if "optimizer_over_apf_time" in r:
        print(f"  optimizer / apf time per frame: {r['optimizer_over_apf_time']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
