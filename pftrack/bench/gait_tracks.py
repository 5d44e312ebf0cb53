"""The gait report's tracked sequences, made and validated in one command (docs/gait_analysis.md).

``python -m pftrack.bench.gait_tracks --mocap ../shared/data/cmu ../shared/data/cmu-more --work DIR
[--trials 07_01 07_02 35_01 35_10 39_01 39_05] [--effort thorough] [--set NAME=VALUE ...] [--seed S]
[--name NAME] [--jobs 2]``

Per trial, as a user would with the command line (each step cached in ``DIR``): a 30 fps database
without any trial of the trial's subject (5 body shapes), the trial rendered with the held-out shape
``holdout_m_broad`` (``--parts``), a body model built from its frame 0, and the track from its true
frames 0 and 1 into ``DIR/NAME_TRIAL``; then the validation table of
:mod:`pftrack.analysis.validate` for the tracks (and the truth) against the mocap, and each track's joint
angle error against the render's truth three ways (as labelled, best labelling, frames exchanged). ``--set``
overrides ``TrackerSettings`` fields after ``--effort``'s, as in :mod:`pftrack.bench.identity`.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from ..errors import PftrackError
from ..track.overrides import parse_overrides

DEFAULT_TRIALS = ("07_01", "07_02", "35_01", "35_10", "39_01", "39_05")
SHAPE = "holdout_m_broad"
FPS = 30.0
DB_SHAPES = 5


def _pftrack(*args) -> None:
    r = subprocess.run([sys.executable, "-m", "pftrack", "--quiet", *map(str, args)], capture_output=True, text=True)
    if r.returncode != 0:
        raise PftrackError(f"pftrack {' '.join(map(str, args[:3]))} failed: {r.stderr.strip()[-400:]}")


def subject_trials(found: dict, subject: str) -> list[str]:
    """Every trial of ``subject`` among ``found`` (name -> Trial): all of them leave the database, those in
    sub-folders too (the sessions before 2026-12-22 excluded only a folder's top level, so subject 35's
    trials under ``cmu/35/30fps/`` stayed in)."""
    return sorted(n for n, t in found.items() if t.subject == subject)


def prepare(mocap: list[str], work: Path, trials: list[str]) -> dict:
    """Databases, renders and body models of ``trials`` in ``work`` (made once); trial -> its Trial."""
    from ..mocap.load import find_trials

    found = {t.trial: t for folder in mocap for t in find_trials(folder)}
    missing = [t for t in trials if t not in found]
    if missing:
        raise PftrackError(f"trial(s) {', '.join(missing)} not in {', '.join(mocap)}")
    work.mkdir(parents=True, exist_ok=True)
    for subject in sorted({found[t].subject for t in trials}):
        db = work / f"db_{subject}.npz"
        if not db.is_file():
            _pftrack("db", "build", "--mocap", *mocap, "--exclude", *subject_trials(found, subject), "--fps", FPS, "--shapes", DB_SHAPES,
                     "--out", db)
    for name in trials:
        t, render = found[name], work / f"r_{name}"
        if not (render / "truth.csv").is_file():
            _pftrack("render", "--motion", t.amc, "--asf", t.asf, "--fps", FPS, "--shape", SHAPE, "--parts",
                     "--out", render)
        body = work / f"body_{name}.json"
        if not body.is_file():
            _pftrack("body", "build", "--from-render", render, "--frame", 0, "--out", body)
    return {n: found[n] for n in trials}


def _track_one(job) -> str:
    from ..api import track_folder
    from ..track.tracker import TrackerSettings

    work, name, subject, settings, seed, out = job
    track_folder(work / f"r_{name}" / "frames", work / f"db_{subject}.npz", work / f"body_{name}.json", out,
                 init_path=work / f"r_{name}" / "truth.csv", settings=TrackerSettings(**settings), seed=seed,
                 fps=FPS)
    return str(out)


def run(mocap: list[str], work: Path, trials: list[str], settings: dict, seed: int, name: str,
        jobs: int = 2) -> str:
    """Make the tracks and return the validation table (markdown)."""
    from ..analysis.validate import format_table, run_validation

    found = prepare(mocap, work, trials)
    jobs_ = [(work, t, found[t].subject, settings, seed, work / f"{name}_{t}") for t in trials]
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as ex:
        list(ex.map(_track_one, jobs_))
    rows = run_validation(mocap, trials, FPS, {t: str(work / f"{name}_{t}") for t in trials})
    return format_table(rows) + "\n\n" + tracking_errors(work, trials, name)


def tracking_errors(work: Path, trials: list[str], name: str) -> str:
    """The tracks' joint angle errors against their renders' truth, three ways (DESIGN.md): as labelled,
    with the better whole-track labelling, and the fraction of frames exchanged (frames 2 on)."""
    import numpy as np

    from ..evaluation.metrics import label_errors
    from ..posesio import read_poses_csv

    lines = ["| trial | joint angle error (°) | best labelling (°) | frames exchanged |", "|---|---|---|---|"]
    figs = []
    for t in trials:
        truth, track = read_poses_csv(work / f"r_{t}" / "truth.csv"), read_poses_csv(work / f"{name}_{t}" / "poses.csv")
        n = min(len(truth.frame), len(track.frame))
        f = label_errors(track.angles[2:n], truth.angles[2:n]).figures()
        figs.append(f)
        lines.append(f"| {t} | {f['jae_deg']:.2f} | {f['jae_relabelled_deg']:.2f} | {f['frames_exchanged']:.1%} |")
    m = {k: float(np.mean([f[k] for f in figs])) for k in figs[0]}
    lines.append(f"| **mean of {len(figs)}** | {m['jae_deg']:.2f} | {m['jae_relabelled_deg']:.2f} | "
                 f"{m['frames_exchanged']:.1%} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from ..track.tracker import EFFORTS, effort_settings

    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.gait_tracks", description=__doc__.splitlines()[0])
    ap.add_argument("--mocap", nargs="+", required=True, help="mocap folders (../shared/data/cmu ...)")
    ap.add_argument("--work", required=True, type=Path, help="folder for databases, renders, bodies and tracks")
    ap.add_argument("--trials", nargs="+", default=list(DEFAULT_TRIALS))
    ap.add_argument("--effort", choices=EFFORTS, default="default")
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE", help="TrackerSettings overrides")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--name", default="t", help="tracks go to WORK/NAME_TRIAL (default t)")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    try:
        settings = {**effort_settings(args.effort), **parse_overrides(args.set)}
        print(f"settings: {json.dumps(settings)} seed {args.seed}")
        print(run(args.mocap, args.work, args.trials, settings, args.seed, args.name, args.jobs))
    except PftrackError as e:
        print(f"gait_tracks: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
