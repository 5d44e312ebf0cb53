"""Choosing the posterior spread's calibration on the tuning sequences (training data only).

``python -m pftrack.evaluation.calibration --mocap ../shared/data/cmu ../shared/data/cmu-more --db DB30.npz
[--holdout subject] [--frames 0] [--json OUT]``

Tracks the tuning sequences (:data:`pftrack.evaluation.tuning.TUNING_SEQUENCES`, never
validated) with the default apf settings and the calibration switched off, then fits
per joint angle the (a, b) of :func:`pftrack.track.calibration.fit_spread_calibration`
and prints the coverage before and after, and the tuple to put into
``DEFAULT_SPREAD_CALIBRATION``. The validation coverage is what ``pftrack experiment``
reports (``within ±1σ / ±2σ``).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

import numpy as np


_MIRROR = {2: 4, 3: 5, 6: 8, 7: 9}        # l_thigh -> r_thigh, ... (bone order of DESIGN.md)
_MIRROR_INV = {v: k for k, v in _MIRROR.items()}


def run_calibration(mocap, db_path: str, holdout: str = "subject", frames: int = 0, out=print) -> dict:
    """Per joint angle: the fitted (a, b) and the coverage on the tuning tracks before and after."""
    from ..angles import wrap_deg
    from ..database import MotionDatabase
    from ..mocap.load import find_trials
    from ..pose import BONES, N_JOINT_ANGLES
    from ..track.calibration import calibrate_spread, coverage, fit_spread_calibration
    from ..track.tracker import Tracker, TrackerSettings
    from .tuning import _folders, _sequences, held_out_database

    folders = _folders(mocap)
    db = MotionDatabase.load(db_path)
    subjects = {t.trial: t.subject for f in folders for t in find_trials(f)}
    settings = replace(TrackerSettings(method="apf"), spread_calibration=None)
    errs, sigmas = [], []
    for seq in _sequences(folders, frames, db.fps):
        n = len(seq)
        res = Tracker(held_out_database(db, seq, holdout, subjects), seq.bodies["deformable"], settings) \
            .track(seq.masks[:n], seq.truth[:2])
        errs.append(wrap_deg(res.states[2:, :N_JOINT_ANGLES] - seq.truth[2:n, :N_JOINT_ANGLES]))
        sigmas.append(res.spread[2:, :N_JOINT_ANGLES])
        out(f"tracked {seq.name}: {n} frames")
    err, sig = np.concatenate(errs), np.concatenate(sigmas)
    # Left and right of a bone share one (a, b): which side is the near one depends on the walking
    # direction, not on the label, and the tuning walks do not cover both directions equally.
    pairs = []
    for j in range(N_JOINT_ANGLES):
        js = sorted({j, _MIRROR.get(j, j), _MIRROR_INV.get(j, j)})
        pairs.append(fit_spread_calibration(err[:, js], sig[:, js]))
    cal = calibrate_spread(sig, pairs)          # (N, 10): the joint angles only
    rows = []
    for j in range(N_JOINT_ANGLES):
        before, after = coverage(err[:, j], sig[:, j]), coverage(err[:, j], cal[:, j])
        rows.append({"bone": BONES[j], "a": pairs[j][0], "b_deg": pairs[j][1],
                     "before": before, "after": after})
        out(f"{BONES[j]:12s} a {pairs[j][0]:5.2f}  b {pairs[j][1]:5.2f}°  within 1σ/2σ "
            f"{100 * before[0]:3.0f}/{100 * before[1]:3.0f} % -> {100 * after[0]:3.0f}/{100 * after[1]:3.0f} %")
    all_before, all_after = coverage(err, sig), coverage(err, cal)
    out(f"{'all':12s} within 1σ/2σ {100 * all_before[0]:.0f}/{100 * all_before[1]:.0f} % -> "
        f"{100 * all_after[0]:.0f}/{100 * all_after[1]:.0f} %")
    out("DEFAULT_SPREAD_CALIBRATION = (" + ", ".join(f"({a:.2f}, {b:.2f})" for a, b in pairs) + ")")
    return {"pairs": pairs, "rows": rows, "before": all_before, "after": all_after,
            "frames": int(len(err)), "holdout": holdout,
            "errors_deg": np.round(err, 3).tolist(), "spread_deg": np.round(sig, 4).tolist()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.evaluation.calibration", description=__doc__.splitlines()[0])
    ap.add_argument("--mocap", required=True, nargs="+")
    ap.add_argument("--db", required=True, help="a database at the tuning fps built from --mocap")
    ap.add_argument("--holdout", choices=("trial", "subject"), default="subject")
    ap.add_argument("--frames", type=int, default=0, help="frames per sequence (0: the whole trial)")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    r = run_calibration(a.mocap, a.db, a.holdout, a.frames)
    if a.json:
        from ..fileio import write_text_atomic
        write_text_atomic(a.json, json.dumps(r, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
