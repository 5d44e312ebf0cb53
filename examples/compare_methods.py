"""Compare the two MAP searches, annealed particle search (apf) and Powell optimizer, on a few rendered walks.

What it shows: the same sequences, database, body models and seed, tracked once with
``TrackerSettings(method="apf")`` and once with ``method="optimizer"``. It prints a table of joint angle error
and seconds per frame for each sequence, and saves a plot of the per-frame joint angle error (one panel per
sequence, both methods). The sequences are gait-model walks with the held-out body shape by default, or CMU
trials with ``--mocap`` and ``--trials`` (each tracked against the database without its own trial). The
experiment behind the paper's comparisons, with statistics, is ``pftrack experiment``
(docs/results.md).

Run (no data needed). The default run took 4 min 53 s here, mostly the optimizer at about 3 s per frame, on a
shared 2-core machine (``time nice -n 10 python examples/compare_methods.py``): apf 2.97 deg at 0.29 s per
frame, optimizer 2.20 deg at 3.12 s, mean of three 30-frame walks. The second command (the test's arguments)
took 6.8 s::

    python examples/compare_methods.py --out compare_methods.png
    python examples/compare_methods.py --sequences 1 --frames 4 --walks 2 --shapes 1 --particles 20 \
        --layers 1 --max-evals 20 --out /tmp/cmp.png
    python examples/compare_methods.py --mocap ../shared/data/cmu --trials 35_10 07_05 --db /tmp/db30.npz \
        --frames 60 --out /tmp/cmp_cmu.png
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from pftrack.errors import PftrackError
from pftrack.evaluation.metrics import per_frame_joint_error
from pftrack.evaluation.sequences import render_validation_sequence
from pftrack.fileio import atomic_path
from pftrack.render.shapes import holdout_shape
from pftrack.track.tracker import TrackerSettings

# The sibling example holds the steps both scripts share (the script's folder is on sys.path).
from track_rendered import INIT_FRAMES, add_common_arguments, load_database, load_walk, track_sequence

METHODS = ("apf", "optimizer")


def compare(db, seq, args) -> dict:
    """Per-frame joint errors and seconds per frame of both methods on one sequence."""
    out = {}
    for method in METHODS:
        settings = TrackerSettings(method=method, particles=args.particles, layers=args.layers,
                                   max_evals=args.max_evals)
        r = track_sequence(db, seq, settings, args.seed)
        out[method] = {"per_frame": per_frame_joint_error(r.states, seq.truth),
                       "s_per_frame": float(np.mean(r.seconds[INIT_FRAMES:]))}
    return out


def table(rows: list[tuple[str, dict]]) -> str:
    """Joint angle error after the two given frames and seconds per frame, per sequence and on average."""
    head = f"{'sequence':<34}" + "".join(f"{m + ' JAE (deg)':>21}{m + ' s/frame':>19}" for m in METHODS)
    lines = [head]
    means = {m: ([], []) for m in METHODS}
    for name, res in rows:
        cells = ""
        for m in METHODS:
            jae = float(np.nanmean(res[m]["per_frame"][INIT_FRAMES:]))
            means[m][0].append(jae)
            means[m][1].append(res[m]["s_per_frame"])
            cells += f"{jae:>21.2f}{res[m]['s_per_frame']:>19.3f}"
        lines.append(f"{name:<34}{cells}")
    lines.append(f"{'mean':<34}" + "".join(f"{np.mean(means[m][0]):>21.2f}{np.mean(means[m][1]):>19.3f}"
                                           for m in METHODS))
    return "\n".join(lines)


def plot(rows: list[tuple[str, dict]], fps: float, path: str) -> None:
    """One panel per sequence: per-frame joint angle error of both methods over time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), 1, figsize=(7, 2.2 * len(rows)), sharex=True, squeeze=False)
    for ax, (name, res) in zip(axes[:, 0], rows):
        for m in METHODS:
            e = res[m]["per_frame"]
            ax.plot(np.arange(len(e)) / fps, e, label=f"{m} ({np.nanmean(e[INIT_FRAMES:]):.2f} deg)")
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("joint error (deg)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_common_arguments(p)
    p.add_argument("--sequences", type=int, default=3, help="gait-model walks to track (default 3)")
    p.add_argument("--trials", nargs="+", metavar="TRIAL", help="with --mocap: the trials to track")
    p.add_argument("--out", default="compare_methods.png", metavar="PNG",
                   help="plot file (default compare_methods.png)")
    a = p.parse_args(argv)
    if a.frames < INIT_FRAMES + 1:
        p.error(f"--frames must be at least {INIT_FRAMES + 1}")
    if (a.mocap is None) != (a.trials is None):
        p.error("--mocap and --trials go together")
    try:
        db_all = load_database(a.fps, a.seed, a.walks, a.shapes, a.db)
        fps = db_all.fps
        rows = []
        names = a.trials or [None] * a.sequences
        for k, trial in enumerate(names):
            motion = load_walk(a.frames, fps, a.seed + 100 + k, a.mocap, trial)
            db = db_all.without_motion(trial) if trial in db_all.motions else db_all
            seq = render_validation_sequence(motion, holdout_shape(), fps, height_px=a.height, n_frames=a.frames)
            rows.append((seq.name, compare(db, seq, a)))
            print(f"tracked {seq.name} ({len(seq)} frames) with {', '.join(METHODS)}", file=sys.stderr)
        plot(rows, fps, a.out)
    except PftrackError as e:
        print(f"compare_methods: error: {e}", file=sys.stderr)
        return 2
    print(table(rows))
    print(f"(joint angle error over frames {INIT_FRAMES}..{a.frames - 1}; apf {a.particles} particles x "
          f"{a.layers} layers, optimizer {a.max_evals} evaluations; seed {a.seed}; plot in {a.out})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
