"""Left/right labels on people the database has never seen: a few leave-subject-out cases, three figures each.

``python -m pftrack.bench.identity --mocap ../shared/data/cmu ../shared/data/cmu-more --db DB30.npz
[--cases 39_07:holdout_m_broad 07_10:unseen_m_thin_long ...] [--method apf] [--frames 100]
[--set robust_k=0 relabel=0 ...] [--json OUT]``

Each case is a trial rendered at the database's rate with a body shape (by name; the
``unseen_shapes`` are outside the database's presets) and tracked from its true first two
frames against the database without *any* trial of its subject. Printed per case: the
joint angle error as labelled, with the better whole-track labelling, the frames
exchanged (DESIGN.md), the statuses and the frames not ``ok``. ``--set`` overrides
``TrackerSettings`` fields, so each of the label steps can be switched off to see what
it does (``relabel=0``, ``repair_start=0``, ``reinit_labels=0``, ``robust_k=0``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from ..errors import PftrackError
from ..track.overrides import parse_overrides

DEFAULT_CASES = ("07_10:unseen_m_thin_long", "35_03:holdout_m_broad", "39_02:unseen_m_thin_long",
                 "39_07:holdout_m_broad", "07_01:unseen_f_broad", "35_12:unseen_m_thin_long",
                 "39_04:unseen_f_broad", "35_31:unseen_f_broad")


def run_identity_benchmark(mocap, db_path: str, cases=DEFAULT_CASES, method: str = "apf",
                           frames: int = 100, overrides: dict | None = None, out=print) -> dict:
    """Track each ``trial:shape`` case leave-subject-out; returns (and prints) the three figures per case."""
    from ..database import MotionDatabase
    from ..evaluation.metrics import label_errors
    from ..evaluation.sequences import render_validation_sequence
    from ..mocap.load import find_trials
    from ..render.shapes import get_shape
    from ..sideview import to_camera
    from ..track.tracker import Tracker, TrackerSettings

    db = MotionDatabase.load(db_path)
    trials = {t.trial: t for folder in mocap for t in find_trials(folder)}
    subject = {name: t.subject for name, t in trials.items()}
    settings = TrackerSettings(method=method, **(overrides or {}))
    rows = []
    for case in cases:
        trial, _, shape = case.partition(":")
        if trial not in trials:
            raise PftrackError(f"trial {trial} is not in {', '.join(map(str, mocap))}")
        seq = render_validation_sequence(to_camera(trials[trial].load()), get_shape(shape), db.fps,
                                         n_frames=frames)
        held_out = db.without_motions(m for m in db.motions if subject.get(m) == subject[trial])
        t0 = time.perf_counter()
        res = Tracker(held_out, seq.bodies["deformable"], settings).track(seq.masks, seq.truth[:2])
        f = label_errors(res.states[2:], seq.truth[2:]).figures()
        row = {"case": case, "subject": subject[trial], "frames": len(seq), **f,
               "status_counts": {s: res.status.count(s) for s in sorted(set(res.status))},
               "not_ok": [i for i, s in enumerate(res.status) if s != "ok"], "labels": res.labels,
               "seconds": time.perf_counter() - t0}
        rows.append(row)
        out(f"{case:28s} as labelled {f['jae_deg']:5.2f}°  best labelling {f['jae_relabelled_deg']:5.2f}°  "
            f"exchanged {100 * f['frames_exchanged']:3.0f} %  {row['status_counts']}  "
            f"not ok {row['not_ok'][:10]}")
    mean = {k: float(np.mean([r[k] for r in rows])) for k in ("jae_deg", "jae_relabelled_deg", "frames_exchanged")}
    out(f"{'mean of ' + str(len(rows)):28s} as labelled {mean['jae_deg']:5.2f}°  best labelling "
        f"{mean['jae_relabelled_deg']:5.2f}°  exchanged {100 * mean['frames_exchanged']:3.1f} %")
    return {"method": method, "overrides": overrides or {}, "cases": rows, "mean": mean}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.identity", description=__doc__.splitlines()[0])
    ap.add_argument("--mocap", nargs="+", required=True, help="mocap folder(s)")
    ap.add_argument("--db", required=True, help="database built from --mocap (e.g. pftrack db build ... --fps 30)")
    ap.add_argument("--cases", nargs="+", default=list(DEFAULT_CASES), metavar="TRIAL:SHAPE")
    ap.add_argument("--method", choices=("apf", "optimizer"), default="apf")
    ap.add_argument("--frames", type=int, default=100, help="cap on each case's frames")
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE", help="TrackerSettings overrides")
    ap.add_argument("--json", help="write the figures here")
    a = ap.parse_args(argv)
    try:
        r = run_identity_benchmark(a.mocap, a.db, a.cases, a.method, a.frames, parse_overrides(a.set))
    except PftrackError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.json:
        from ..fileio import write_text_atomic
        write_text_atomic(a.json, json.dumps(r, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
