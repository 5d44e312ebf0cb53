"""Choosing the tracker's defaults on training data: objective weights, region size, particle budget.

``python -m pftrack.evaluation.tuning --mocap ../shared/data/cmu [../shared/data/cmu-more]
[--holdout trial|subject] [--method apf|optimizer] [--frames N] [--sweeps ...] [--json OUT]``

Tuning sequences are rendered from training trials with default body shapes
(never the held-out shape), and each is tracked against the database without
its own trial, so nothing tuned here sees the validation protocol's held-out
motion-and-shape combination twice. Each sweep changes one setting from the
defaults and reports the mean joint angle error (after the two given frames)
and seconds per frame.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

import numpy as np

from ..errors import PftrackError

TUNING_SEQUENCES = (("35_01", "f_average"), ("07_05", "m_heavy"), ("35_29", "m_tall_thin"),
                    ("39_01", "m_long_legs"))
MODELS = ("deformable", "cardboard")


def _sequences(mocap, frames: int, fps: float):
    from ..mocap.load import find_trials
    from ..render.shapes import get_shape
    from ..sideview import to_camera
    from .sequences import render_validation_sequence

    trials = {t.trial: t for folder in _folders(mocap) for t in find_trials(folder)}
    out = []
    for trial, shape in TUNING_SEQUENCES:
        if trial not in trials:
            continue
        t = trials[trial]
        cam = to_camera(t.load())
        seq = render_validation_sequence(cam, get_shape(shape), fps, kinds=MODELS,
                                         n_frames=None if frames <= 0 else frames)
        seq.subject = t.subject
        out.append(seq)
    if not out:
        raise PftrackError(f"none of the tuning trials {[s for s, _ in TUNING_SEQUENCES]} is in {mocap}")
    return out


def _folders(mocap) -> list[str]:
    return [mocap] if isinstance(mocap, str) else list(mocap)


def held_out_database(db, seq, holdout: str = "trial", subjects: dict | None = None):
    """The database without the sequence's trial (``trial``) or every trial of its subject (``subject``)."""
    if holdout == "trial":
        return db.without_motion(seq.motion)
    return db.without_motions(m for m in db.motions if (subjects or {}).get(m, m.split("_")[0]) == seq.subject)


def evaluate_settings(db, sequences, settings, seed: int = 0, frames: int | None = None,
                      model: str = "deformable", holdout: str = "trial", subjects: dict | None = None) -> dict:
    """Joint angle error (as labelled, best labelling, frames exchanged) and seconds per frame on each sequence."""
    from ..track.tracker import Tracker
    from .metrics import label_errors

    rows = []
    for seq in sequences:
        n = len(seq) if frames is None else min(frames, len(seq))
        tr = Tracker(held_out_database(db, seq, holdout, subjects), seq.bodies[model], settings, seed=seed)
        t0 = time.perf_counter()
        res = tr.track(seq.masks[:n], seq.truth[:2])
        dt = (time.perf_counter() - t0) / n
        le = label_errors(res.states[2:], seq.truth[2:n])
        f = le.figures()
        rows.append({"sequence": seq.name, "frames": n, "jae": f["jae_deg"],
                     "jae_relabelled": f["jae_relabelled_deg"], "frames_exchanged": f["frames_exchanged"],
                     "max": float(np.nanmax(le.per_frame)), "s_per_frame": dt,
                     "lost": res.status.count("lost"), "reinit": res.status.count("reinit")})
    return {"mean_jae": float(np.mean([r["jae"] for r in rows])),
            "mean_jae_relabelled": float(np.mean([r["jae_relabelled"] for r in rows])),
            "mean_frames_exchanged": float(np.mean([r["frames_exchanged"] for r in rows])),
            "mean_s_per_frame": float(np.mean([r["s_per_frame"] for r in rows])), "rows": rows}


SWEEPS = {
    "weights": [(1.0, 1.0, 1.0), (10.0, 1.0, 0.3), (30.0, 1.0, 0.3), (30.0, 1.0, 1.0), (100.0, 1.0, 0.3)],
    # The cardboard model's E_lik at the true pose is several times the deformable one's (its
    # trapezoids cannot follow the silhouette), so its likelihood weight is chosen on its own.
    "cardboard_weights": [(1.0, 1.0, 0.3), (2.0, 1.0, 0.3), (4.0, 1.0, 0.3), (8.0, 1.0, 0.3),
                          (15.0, 1.0, 0.3), (30.0, 1.0, 0.3)],
    "region_size": [20, 40, 60, 120],
    "particles": [(100, 5), (300, 3), (300, 5), (600, 5), (1000, 5)],
    # Leave-subject-out (docs/tracking.md, "Labels"): how far the local models, learned from other
    # people, may overrule the silhouette.
    "robust_k": [0.0, 3.0, 5.0, 8.0],
    "prior_min_std": [3.0, 5.0, 8.0],
    "dynamics_min_std": [2.0, 4.0],
    # The MAP search (issue 13, docs/tracking.md "Why partitioned"): each value a set of settings.
    "search": [{"method": "optimizer"}, {"search": "flat", "particles": 300, "layers": 5},
               {"particles": 100}, {"particles": 100, "stage_layers": 3},
               {"particles": 150, "refine_sweeps": 0, "coarse_layers": 0},
               {"particles": 150, "coarse_layers": 0}, {"particles": 150, "refine_sweeps": 12, "coarse_layers": 0},
               {"particles": 200, "coarse_layers": 0}, {"particles": 150, "coarse_layers": 3},
               {"particles": 150, "refine_sweeps": 12, "coarse_layers": 3}],
}


def run_tuning(mocap, db_path: str | None, frames: int = 60, fps: float = 30.0,
               sweeps=("weights", "region_size", "particles", "cardboard_weights"), out=print,
               holdout: str = "trial", method: str = "apf") -> dict:
    """Run the sweeps; returns every figure (and prints a line per setting).

    ``holdout="subject"`` tracks each tuning sequence against the database without any
    trial of its subject (the protocol users' data meet); ``"trial"`` without its trial.
    """
    from ..database import MotionDatabase, build_database
    from ..render.shapes import default_shapes
    from ..sources import motions_from_folders
    from ..track.tracker import TrackerSettings

    from ..mocap.load import find_trials

    db = (MotionDatabase.load(db_path) if db_path else
          build_database(motions_from_folders(_folders(mocap)), default_shapes(), fps=fps, jobs=2))
    subjects = {t.trial: t.subject for folder in _folders(mocap) for t in find_trials(folder)}
    seqs = _sequences(mocap, frames, fps)
    base = TrackerSettings(method=method)
    results = {}
    for sweep in sweeps:
        results[sweep] = []
        for value in SWEEPS[sweep]:
            model = "deformable"
            if sweep == "particles":
                s = replace(base, particles=value[0], layers=value[1])
            elif isinstance(value, dict):
                s = replace(base, **value)
            elif sweep == "cardboard_weights":
                s, model = replace(base, weights=value), "cardboard"
            else:
                s = replace(base, **{sweep: value})
            r = evaluate_settings(db, seqs, s, frames=frames if frames > 0 else None, model=model,
                                  holdout=holdout, subjects=subjects)
            results[sweep].append({"value": value, **r})
            per = ", ".join(f"{x['sequence']} {x['jae']:.2f}" for x in r["rows"])
            out(f"{sweep}={value}: mean JAE {r['mean_jae']:.2f} deg (best labelling "
                f"{r['mean_jae_relabelled']:.2f}, {100 * r['mean_frames_exchanged']:.0f} % exchanged), "
                f"{r['mean_s_per_frame']:.3f} s/frame ({per})")
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.evaluation.tuning", description=__doc__.splitlines()[0])
    ap.add_argument("--mocap", required=True, nargs="+", help="mocap folder(s)")
    ap.add_argument("--holdout", choices=("trial", "subject"), default="trial",
                    help="database without the sequence's trial or without its whole subject")
    ap.add_argument("--method", choices=("apf", "optimizer"), default="apf")
    ap.add_argument("--db", help="a database at the tuning fps built from --mocap (default: build it)")
    ap.add_argument("--frames", type=int, default=60, help="frames per sequence (0: the whole trial)")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--sweeps", nargs="+", default=list(SWEEPS), choices=list(SWEEPS))
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    r = run_tuning(a.mocap, a.db, a.frames, a.fps, a.sweeps, holdout=a.holdout, method=a.method)
    if a.json:
        from ..fileio import write_text_atomic
        write_text_atomic(a.json, json.dumps(r, indent=2, default=list) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
