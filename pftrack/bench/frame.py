"""Per-frame work outside the likelihood: each stage of a tracked frame, timed on a real sequence.

``python -m pftrack.bench.frame --db DB.npz [--mocap DIR] [--trial 35_10] [--frames 60]
[--method apf] [--repeats 1] [--set NAME=VALUE ...] [--json]``

A sequence is rendered at the database's frame rate with the held-out body shape
(a CMU trial with ``--mocap``, left out of the database; without it the crude
analytic walk of :func:`pftrack.synthetic.synthetic_walk`) and tracked by the real
:class:`~pftrack.track.tracker.Tracker`, started from its true first two frames.
Every stage the tracker calls is wrapped with a clock, so the figures are those of
the tracker's own calls, in its own order and with its own caches:

- ``feature``: the silhouette feature of the frame (from its row and column counts, whose
  pass over the mask is in ``rest``);
- ``set_feature``: its squared feature distance to every database row;
- ``query``: the chunk query (the prediction's pose distances, chunk sums, Eq. 5-7);
- ``nearest``: the N nearest distinct poses of the region;
- ``prior``: the local static prior;
- ``dynamics``: the local AR(2) fit (clips and cross-validation);
- ``set_pose``: the estimate's pose distance to every row, for later queries;
- ``scorer_setup``: building the frame's likelihood (distance transform, region of interest);
- ``search_overhead``: the MAP search's own work (sampling, energies of the priors,
  annealing schedule, resampling), i.e. its time minus the time inside the likelihood;
- ``likelihood``: the time inside the likelihood's calls (reported, not counted as overhead);
- ``rest``: the frame's wall time minus all of the above (the mask's counts and centroid,
  objective set-up, loss test).

Each figure is the median over the searched frames (frame 2 on; the first two are the
given start) of that frame's time in the stage, in milliseconds; ``outside_likelihood``
is the median of each frame's wall time minus its likelihood time.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from contextlib import ExitStack, contextmanager
from unittest import mock

import numpy as np

STAGES = ("feature", "set_feature", "query", "nearest", "prior", "dynamics", "set_pose",
          "scorer_setup", "search_overhead", "likelihood", "rest")
# Stages that are the local models' and retrieval's work (pftrack/local, pftrack/features).
LOCAL_STAGES = ("feature", "set_feature", "query", "nearest", "prior", "dynamics", "set_pose")


class _Clock:
    """Seconds per stage, accumulated for the current frame (nested stages are not subtracted)."""

    def __init__(self):
        self.frames: list[dict[str, float]] = []
        self.current: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.current[stage] = self.current.get(stage, 0.0) + time.perf_counter() - t0

    def next_frame(self) -> None:
        self.frames.append(self.current)
        self.current = {}


def _timed(clock: _Clock, stage: str, fn):
    def wrapper(*args, **kwargs):
        with clock(stage):
            return fn(*args, **kwargs)
    return wrapper


def _timed_tracker(db, body, settings, clock: _Clock):
    """A Tracker whose stages report to ``clock`` (the classes and functions it calls, wrapped)."""
    from ..track import tracker as tracker_mod

    class TimedCache(tracker_mod.FrameDistanceCache):
        set_feature = _timed(clock, "set_feature", tracker_mod.FrameDistanceCache.set_feature)
        set_pose = _timed(clock, "set_pose", tracker_mod.FrameDistanceCache.set_pose)
        query = _timed(clock, "query", tracker_mod.FrameDistanceCache.query)

    class TimedTracker(tracker_mod.Tracker):
        _nearest = _timed(clock, "nearest", tracker_mod.Tracker._nearest)
        _prior = _timed(clock, "prior", tracker_mod.Tracker._prior)
        _fit_dynamics = _timed(clock, "dynamics", tracker_mod.Tracker._fit_dynamics)

        def _search(self, objective, x0, model, rng):
            # The search's own time is its wall time minus the likelihood's, measured inside it.
            lik_before = clock.current.get("likelihood", 0.0)
            t0 = time.perf_counter()
            out = super()._search(objective, x0, model, rng)
            spent = time.perf_counter() - t0 - (clock.current.get("likelihood", 0.0) - lik_before)
            clock.current["search_overhead"] = clock.current.get("search_overhead", 0.0) + spent
            return out

    tr = TimedTracker(db, body, settings, seed=0)
    base_factory = tr.scorer_factory

    def factory(mask, model):
        with clock("scorer_setup"):
            lik = base_factory(mask, model)
        return _timed(clock, "likelihood", lik)

    tr.scorer_factory = factory
    patches = [mock.patch.object(tracker_mod, "FrameDistanceCache", TimedCache),
               mock.patch.object(tracker_mod, "feature_from_counts",
                                 _timed(clock, "feature", tracker_mod.feature_from_counts))]
    return tr, patches


def _sequence(db, mocap, trial, frames):
    from ..evaluation.sequences import render_validation_sequence
    from ..render.shapes import holdout_shape

    if mocap:
        from ..errors import PftrackError
        from ..mocap.load import find_trials
        from ..sideview import to_camera

        trials = {t.trial: t for t in find_trials(mocap)}
        if trial not in trials:
            raise PftrackError(f"trial {trial} is not in {mocap}")
        motion = to_camera(trials[trial].load())
        if trial in db.motions:
            db = db.without_motion(trial)
    else:
        from ..synthetic import synthetic_walk

        motion = synthetic_walk(n_frames=frames, fps=db.fps)
    return db, render_validation_sequence(motion, holdout_shape(), db.fps, n_frames=frames)


def run_frame_benchmark(db, mocap: str | None = None, trial: str = "35_10", frames: int = 60,
                        method: str = "apf", repeats: int = 1, overrides: dict | None = None) -> dict:
    """Track one rendered sequence ``repeats`` times with every stage timed.

    Parameters
    ----------
    db : MotionDatabase
    mocap : folder of CMU trials, optional (without it: the analytic synthetic walk)
    trial : the trial to render from ``mocap`` (removed from ``db``)
    frames : frames to render and track
    method : search method of the tracker
    repeats : tracks of the sequence; the medians are over the searched frames of all
    overrides : TrackerSettings fields to change from the defaults

    Returns
    -------
    dict
        ``ms_median`` stage -> median ms per searched frame, ``outside_likelihood_ms_median``,
        ``local_ms_median`` (the sum of the local-model stages' medians), ``frame_ms_median``,
        and the set-up (database rows, chunk length, frames).
    """
    from ..track.tracker import TrackerSettings

    db, seq = _sequence(db, mocap, trial, frames)
    n = min(frames, len(seq))
    settings = TrackerSettings(**{"method": method, **(overrides or {})})
    per_frame: list[dict[str, float]] = []
    for _ in range(repeats):
        clock = _Clock()
        tr, patches = _timed_tracker(db, seq.bodies["deformable"], settings, clock)
        with ExitStack() as stack:
            for p in patches:
                stack.enter_context(p)
            res = tr.track(seq.masks[:n], seq.truth[:2], progress=lambda t: clock.next_frame())
        for t in range(2, n):
            f = dict(clock.frames[t])
            f["frame"] = float(res.seconds[t])
            f["rest"] = f["frame"] - sum(f.get(s, 0.0) for s in STAGES if s != "rest")
            f["outside_likelihood"] = f["frame"] - f.get("likelihood", 0.0)
            per_frame.append(f)

    def med(key):
        return 1e3 * float(np.median([f.get(key, 0.0) for f in per_frame]))

    stages = {s: med(s) for s in STAGES}
    return {"sequence": seq.name, "database_rows": len(db), "fps": db.fps, "method": method,
            "chunk_k": tr.index.k, "region": settings.region_size, "frames": n, "repeats": repeats,
            "searched_frames": len(per_frame), "ms_median": stages,
            "local_ms_median": sum(stages[s] for s in LOCAL_STAGES),
            "outside_likelihood_ms_median": med("outside_likelihood"),
            "frame_ms_median": med("frame")}


def main(argv=None) -> int:
    from ..database import MotionDatabase
    from ..track.overrides import parse_overrides

    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.frame", description=__doc__.splitlines()[0])
    ap.add_argument("--db", required=True, help="motion database (.npz)")
    ap.add_argument("--mocap", help="folder of CMU trials to render --trial from (default: a synthetic walk)")
    ap.add_argument("--trial", default="35_10")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--method", default="apf", choices=["apf", "optimizer"])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE", help="TrackerSettings overrides")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    r = run_frame_benchmark(MotionDatabase.load(a.db), a.mocap, a.trial, a.frames, a.method, a.repeats,
                            parse_overrides(a.set))
    if a.json:
        print(json.dumps(r, indent=2))
        return 0
    print(f"per-frame stages, {r['sequence']}, {r['searched_frames']} searched frames, database "
          f"{r['database_rows']} rows at {r['fps']:g} fps (k={r['chunk_k']}, N={r['region']}), "
          f"{r['method']}; median ms per frame:")
    for s in STAGES:
        print(f"  {s:16s} {r['ms_median'][s]:8.2f}")
    print(f"  local models (sum of the first {len(LOCAL_STAGES)}): {r['local_ms_median']:.2f}")
    print(f"  outside the likelihood: {r['outside_likelihood_ms_median']:.2f}  "
          f"(whole frame {r['frame_ms_median']:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
