"""Track a rendered walk with the Python API and print its joint angle error against the rendered truth.

What it shows: the whole method from Python, without files in between.

1. A walk: sampled from the embedded gait model by default, or a CMU trial with ``--mocap`` and ``--trial``.
2. The walk rendered as silhouettes with the held-out body shape (none of the database's shapes), and the
   person's body model built from frame 0.
3. A motion database: built from other gait-model walks, or loaded with ``--db`` (less the tracked trial).
4. ``pftrack.api.Tracker`` started from the true poses of frames 0 and 1, as in the paper.
5. The errors against the truth (``DESIGN.md`` definitions), and the poses written to ``--out`` as
   ``poses.csv``.

Run (no data needed; 6.8 s here for the default 30 frames, measured with
``time python examples/track_rendered.py``)::

    python examples/track_rendered.py
    python examples/track_rendered.py --frames 12 --walks 3 --shapes 2 --particles 100 --layers 3

On a CMU trial against a prebuilt 30 fps database (the trial is removed from it first)::

    python examples/track_rendered.py --mocap ../shared/data/cmu --trial 35_10 --db /tmp/db30.npz --frames 60
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from pftrack.api import (MotionDatabase, PoseTable, Tracker, TrackerSettings, build_database, default_motions,
                         default_shapes, holdout_shape, write_poses_csv)
from pftrack.errors import PftrackError
from pftrack.evaluation.metrics import per_frame_joint_error, per_frame_virtual_error
from pftrack.evaluation.sequences import render_validation_sequence
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk

INIT_FRAMES = 2  # frames whose true poses start the track


def load_walk(frames: int, fps: float, seed: int, mocap: str | None = None, trial: str | None = None):
    """The motion to track, in the side camera's frame: a CMU trial, or a gait-model walk.

    The gait-model walk draws from the seed sequence [seed, 1], which the database walks
    (``default_motions(..., seed=seed)``) never use: the tracked walk is not in the database.
    """
    if mocap is None:
        walk = sample_walk(load_default_gait_model(), frames, fps, np.random.default_rng([seed, 1]))
        walk.name = f"gait_walk_seed{seed}"
        return walk
    from pftrack.mocap.load import find_trials
    from pftrack.sideview import to_camera

    trials = {t.trial: t for t in find_trials(mocap)}
    if trial not in trials:
        raise PftrackError(f"--trial {trial!r} is not a trial of {mocap} (e.g. {', '.join(sorted(trials)[:3])})")
    motion = to_camera(trials[trial].load())
    motion.name = trial
    return motion


def load_database(fps: float, seed: int, walks: int, shapes: int, db_path: str | None = None,
                  leave_out: str | None = None) -> MotionDatabase:
    """The training database: ``db_path`` without ``leave_out``, or gait-model walks x default shapes."""
    if db_path is not None:
        db = MotionDatabase.load(db_path)
        return db.without_motion(leave_out) if leave_out in db.motions else db
    return build_database(default_motions(walks, 3.0, fps, seed=seed), default_shapes()[:shapes], fps=fps)


def track_sequence(db: MotionDatabase, seq, settings: TrackerSettings, seed: int):
    """Track a rendered sequence from its first two true states; returns the ``TrackResult``."""
    tracker = Tracker(db, seq.bodies["deformable"], settings, seed=seed)
    return tracker.track(iter(seq.masks), init_states=seq.truth[:INIT_FRAMES])


def errors(result, seq) -> tuple[float, float]:
    """Mean joint and virtual angle errors (degrees) after the two given frames."""
    later = slice(INIT_FRAMES, None)
    return (float(np.nanmean(per_frame_joint_error(result.states, seq.truth)[later])),
            float(np.nanmean(per_frame_virtual_error(result.states, seq.truth)[later])))


def add_common_arguments(p: argparse.ArgumentParser) -> None:
    """The options this example shares with ``compare_methods.py``."""
    p.add_argument("--frames", type=int, default=30, help="frames to render and track (default 30)")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate (default 30; a --db gives its own)")
    p.add_argument("--seed", type=int, default=0, help="seed of the walks and the tracker (default 0)")
    p.add_argument("--walks", type=int, default=6, help="gait-model walks in the built database (default 6)")
    p.add_argument("--shapes", type=int, default=3, help="body shapes in the built database (default 3)")
    p.add_argument("--db", metavar="DB.npz", help="a prebuilt database instead (pftrack db build)")
    p.add_argument("--mocap", metavar="DIR", help="mocap folder of --trial (default: gait-model walks)")
    p.add_argument("--height", type=float, default=160.0, help="person height in pixels (default 160)")
    p.add_argument("--particles", type=int, default=150, help="apf: particles per layer (default 150)")
    p.add_argument("--layers", type=int, default=4, help="apf: annealing layers (default 4)")
    p.add_argument("--max-evals", type=int, default=300, help="optimizer: evaluations per frame (default 300)")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_common_arguments(p)
    p.add_argument("--trial", help="with --mocap: the trial to track (e.g. 35_10)")
    p.add_argument("--method", choices=("apf", "optimizer"), default="apf", help="MAP search (default apf)")
    p.add_argument("--out", metavar="POSES.csv", help="also write the track as poses.csv")
    a = p.parse_args(argv)
    if a.frames < INIT_FRAMES + 1:
        p.error(f"--frames must be at least {INIT_FRAMES + 1}")
    if (a.mocap is None) != (a.trial is None):
        p.error("--mocap and --trial go together")
    try:
        db = load_database(a.fps, a.seed, a.walks, a.shapes, a.db, leave_out=a.trial)
        fps = db.fps
        motion = load_walk(a.frames, fps, a.seed, a.mocap, a.trial)
        seq = render_validation_sequence(motion, holdout_shape(), fps, height_px=a.height, n_frames=a.frames)
        settings = TrackerSettings(method=a.method, particles=a.particles, layers=a.layers, max_evals=a.max_evals)
        result = track_sequence(db, seq, settings, a.seed)
    except PftrackError as e:
        print(f"track_rendered: error: {e}", file=sys.stderr)
        return 2
    jae, vae = errors(result, seq)
    print(f"tracked {seq.name}: {len(seq)} frames at {fps:g} fps with {a.method}, database of {len(db)} rows "
          f"({len(db.motions)} motions x {len({s.shape for s in db.sequences})} shapes)")
    print("statuses: " + ", ".join(f"{s} {result.status.count(s)}" for s in dict.fromkeys(result.status)))
    print(f"joint angle error {jae:.2f} deg, virtual angle error {vae:.2f} deg "
          f"(frames {INIT_FRAMES}..{len(seq) - 1}); {np.mean(result.seconds[INIT_FRAMES:]):.3f} s per frame")
    if a.out:
        write_poses_csv(a.out, result.to_table(fps))
        truth = PoseTable(frame=np.arange(len(seq)), time_s=np.arange(len(seq)) / fps,
                          angles=seq.truth[:, :14], joints=seq.joints)
        write_poses_csv(f"{a.out.removesuffix('.csv')}_truth.csv", truth)
        print(f"wrote {a.out} and its truth beside it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
