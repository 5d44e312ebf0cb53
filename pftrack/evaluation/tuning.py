"""Choosing the tracker's defaults on training data: objective weights, region size, particle budget.

``python -m pftrack.evaluation.tuning --mocap ../shared/data/cmu [../shared/data/cmu-more]
[--holdout trial|subject|trial+shape|subject+shape] [--method apf|optimizer] [--frames N] [--sweeps ...]
[--sequences tuning|extended] [--seeds 0 1 2] [--jobs N --db DB.npz] [--json OUT]``

Tuning sequences are rendered from training trials with default body shapes
(never the held-out shape), and each is tracked against the database without
its own trial, so nothing tuned here sees the validation protocol's held-out
motion-and-shape combination twice. Each sweep changes one setting from the
defaults and reports the mean joint angle error (after the two given frames)
and seconds per frame. With ``--seeds`` every sequence is tracked once per tracker seed and the
mean is over sequences and seeds (a single apf track moves by up to 2° with its seed, more than
most choices here are worth: docs/results.md, "Machines"), with each seed's own mean beside it.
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
#: Four more training trials with default shapes (``--sequences extended``), for choices whose
#: differences are within the four's noise. Their trials are not among the experiment's
#: validation sequences (seed 0, both protocols), nor are they excluded from its choice.
EXTENDED_SEQUENCES = TUNING_SEQUENCES + (("07_11", "f_petite"), ("35_05", "m_short_stocky"),
                                         ("35_30", "f_heavy"), ("39_04", "m_athletic"))
MODELS = ("deformable", "cardboard")


def _sequences(mocap, frames: int, fps: float, cases=TUNING_SEQUENCES, render: bool = True):
    """The tuning sequences of ``cases`` found in ``mocap``, rendered (``render=False``: their
    (trial, shape) pairs only, in the same order)."""
    from ..mocap.load import find_trials
    from ..render.shapes import get_shape
    from ..sideview import to_camera
    from .sequences import render_validation_sequence

    trials = {t.trial: t for folder in _folders(mocap) for t in find_trials(folder)}
    out = []
    for trial, shape in cases:
        if trial not in trials:
            continue
        if not render:
            out.append((trial, shape))
            continue
        t = trials[trial]
        cam = to_camera(t.load())
        seq = render_validation_sequence(cam, get_shape(shape), fps, kinds=MODELS,
                                         n_frames=None if frames <= 0 else frames)
        seq.subject = t.subject
        out.append(seq)
    if not out:
        raise PftrackError(f"none of the tuning trials {[s for s, _ in cases]} is in {mocap}")
    return out


def _folders(mocap) -> list[str]:
    return [mocap] if isinstance(mocap, str) else list(mocap)


#: ``--holdout`` values: what each tuning sequence's database lacks. ``+shape``: also the sequence's
#: body shape (every trial rendered with it), as for a user whose body the database does not hold,
#: without spending the bodies kept for validation (``render.shapes.unseen_shapes``) on tuning.
HOLDOUTS = ("trial", "subject", "trial+shape", "subject+shape")


def held_out_database(db, seq, holdout: str = "trial", subjects: dict | None = None):
    """The database without the sequence's trial (``trial``) or every trial of its subject
    (``subject``); with ``+shape``, also without every sequence of the sequence's body shape."""
    if holdout not in HOLDOUTS:
        raise PftrackError(f"holdout {holdout!r}: use one of {', '.join(HOLDOUTS)}")
    whom, _, shape = holdout.partition("+")
    if whom == "trial":
        out = db.without_motion(seq.motion)
    else:
        out = db.without_motions(m for m in db.motions
                                 if (subjects or {}).get(m, m.split("_")[0]) == seq.subject)
    if shape:
        out = out.subset([k for k, s in enumerate(out.sequences) if s.shape != seq.shape])
    return out


def _track_row(db, seq, settings, seed: int, frames: int | None, model: str, holdout: str,
               subjects: dict | None) -> dict:
    """One tuning sequence tracked with ``settings``: its three error figures and seconds per frame."""
    from ..track.tracker import Tracker
    from .metrics import label_errors

    n = len(seq) if frames is None else min(frames, len(seq))
    tr = Tracker(held_out_database(db, seq, holdout, subjects), seq.bodies[model], settings, seed=seed)
    t0 = time.perf_counter()
    res = tr.track(seq.masks[:n], seq.truth[:2])
    dt = (time.perf_counter() - t0) / n
    le = label_errors(res.states[2:], seq.truth[2:n])
    f = le.figures()
    return {"sequence": seq.name, "seed": int(seed), "frames": n, "jae": f["jae_deg"],
            "jae_relabelled": f["jae_relabelled_deg"], "frames_exchanged": f["frames_exchanged"],
            "max": float(np.nanmax(le.per_frame)), "s_per_frame": dt,
            "lost": res.status.count("lost"), "reinit": res.status.count("reinit")}


def _summary(rows: list[dict]) -> dict:
    seeds = sorted({r.get("seed", 0) for r in rows})
    per_seed = {str(k): float(np.mean([r["jae"] for r in rows if r.get("seed", 0) == k])) for k in seeds}
    return {"mean_jae": float(np.mean([r["jae"] for r in rows])), "mean_jae_per_seed": per_seed,
            "mean_jae_relabelled": float(np.mean([r["jae_relabelled"] for r in rows])),
            "mean_frames_exchanged": float(np.mean([r["frames_exchanged"] for r in rows])),
            "mean_s_per_frame": float(np.mean([r["s_per_frame"] for r in rows])), "rows": rows}


def evaluate_settings(db, sequences, settings, seed: int = 0, frames: int | None = None,
                      model: str = "deformable", holdout: str = "trial", subjects: dict | None = None) -> dict:
    """Joint angle error (as labelled, best labelling, frames exchanged) and seconds per frame on each sequence."""
    return _summary([_track_row(db, seq, settings, seed, frames, model, holdout, subjects) for seq in sequences])


# A tuning worker's database and sequences (``--jobs``): loaded and rendered once per process.
_WORKER: dict = {}


def _init_worker(db_path: str, mocap, frames: int, fps: float, cases, holdout: str, subjects: dict) -> None:
    try:
        import numba
        numba.set_num_threads(1)    # the workers share the cores, as in ``pftrack experiment --jobs``
    except Exception:  # noqa: BLE001 - numba without threading layer: nothing to limit
        pass
    from ..database import MotionDatabase

    _WORKER.update(db=MotionDatabase.load(db_path), seqs=_sequences(mocap, frames, fps, cases),
                   holdout=holdout, subjects=subjects, frames=frames if frames > 0 else None)
    _warm_up(_WORKER["db"], _WORKER["seqs"][0])


def _warm_up(db, seq, n: int = 5) -> None:
    """A few untimed frames, so that loading the compiled kernels is not charged to the first setting."""
    from ..track.tracker import Tracker, TrackerSettings

    for method in ("apf", "optimizer"):
        Tracker(db, seq.bodies["deformable"], TrackerSettings(method=method)).track(seq.masks[:n], seq.truth[:2])


def _worker_row(i: int, settings, model: str, seed: int = 0) -> dict:
    w = _WORKER
    return _track_row(w["db"], w["seqs"][i], settings, seed, w["frames"], model, w["holdout"], w["subjects"])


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
    # The floors of the legs (with torso and head) and of the arms together (2026-12-22).
    "prior_floors": [{"prior_min_std": 3.0, "prior_min_std_arms": None},
                     {"prior_min_std": 3.0, "prior_min_std_arms": 10.0},
                     {"prior_min_std": 3.0, "prior_min_std_arms": 20.0},
                     {"prior_min_std": 5.0, "prior_min_std_arms": 10.0},
                     {"prior_min_std": 5.0, "prior_min_std_arms": 20.0},
                     {"prior_min_std": 5.0, "prior_min_std_arms": 30.0}],
    # The legs' floor again at the arms' 20, once the labels were decided with the arms (2026-12-22).
    "legs_floor": [{"prior_min_std": f, "prior_min_std_arms": 20.0} for f in (5.0, 6.5, 8.0)],
    "dynamics_min_std": [2.0, 3.0, 4.0, 5.0, 6.0],
    # The shins' own floors (2026-12-25, issue 15): the knee's bias comes from other people's local models.
    "shins_floors": [{"prior_min_std_shins": None, "dynamics_min_std_shins": None},
                     {"prior_min_std_shins": 8.0, "dynamics_min_std_shins": 4.0},
                     {"prior_min_std_shins": 12.0, "dynamics_min_std_shins": 4.0}],
    # The MAP search (issue 13, docs/tracking.md "Why partitioned"): each value a set of settings.
    "search": [{"method": "optimizer"}, {"search": "flat", "particles": 300, "layers": 5},
               {"particles": 100}, {"particles": 100, "stage_layers": 3},
               {"particles": 150, "refine_sweeps": 0, "coarse_layers": 0},
               {"particles": 150, "coarse_layers": 0}, {"particles": 150, "refine_sweeps": 12, "coarse_layers": 0},
               {"particles": 200, "coarse_layers": 0}, {"particles": 150, "coarse_layers": 3},
               {"particles": 150, "refine_sweeps": 12, "coarse_layers": 3}],
    # The particle budget of the partitioned search (docs/tracking.md, "The particle budget"):
    # with the compass search at the end, fewer particles and one layer per stage.
    "budget": [{"particles": 150, "stage_layers": 2, "coarse_layers": 3}, {"method": "optimizer"},
               {"particles": 100, "stage_layers": 2, "coarse_layers": 3},
               {"particles": 50, "stage_layers": 2, "coarse_layers": 3},
               {"particles": 50, "stage_layers": 2, "coarse_layers": 3, "refine_sweeps": 3},
               {"particles": 100, "stage_layers": 1, "coarse_layers": 2},
               {"particles": 50, "stage_layers": 1, "coarse_layers": 1},
               {"particles": 50, "stage_layers": 1, "coarse_layers": 2},
               {"particles": 50, "stage_layers": 1, "coarse_layers": 2, "refine_sweeps": 8},
               {"particles": 30, "stage_layers": 1, "coarse_layers": 2}],
    # The legs' layer at half resolution too (only the arms' and the compass search at full), once the
    # bookkeeping had been cut (2026-12-22): the default against one coarse layer more.
    "coarse": [{"coarse_layers": 2}, {"coarse_layers": 3}],
    # Compass sweeps against particles (2026-12-22): the compass search still improves most DOF at its
    # sixth sweep, so more sweeps, paid for with fewer particles.
    "sweeps": [{"refine_sweeps": 6}, {"refine_sweeps": 8}, {"particles": 30, "refine_sweeps": 8},
               {"particles": 30, "refine_sweeps": 10}],
    # The arms, apf's weakest bones against the optimizer (2026-12-24): a second layer on them alone.
    "arms": [{"stages": ("trunk", "legs", "arms")}, {"stages": ("trunk", "legs", "arms", "arms")}],
    # The compass search's first sweeps on the half-resolution region (issue 13's time ratio, 2026-12-25):
    # the compass is about half of apf's likelihood time, its first sweeps take its largest steps.
    "compass_coarse": [{"refine_coarse_sweeps": 0}, {"refine_coarse_sweeps": 2}, {"refine_coarse_sweeps": 3},
                       {"refine_coarse_sweeps": 6}, {"refine_coarse_sweeps": 3, "refine_sweeps": 8}],
    # The time the coarse sweeps save, spent or kept (2026-12-25): with fewer particles, toward a third of
    # the optimizer's time.
    "compass_budget": [{"refine_coarse_sweeps": 0}, {"refine_coarse_sweeps": 3},
                       {"particles": 30, "refine_coarse_sweeps": 0},
                       {"particles": 30, "refine_coarse_sweeps": 3},
                       {"particles": 30, "refine_coarse_sweeps": 3, "refine_sweeps": 8}],
    # The compass's last steps (2026-12-25, bodies outside the database): Powell from apf's estimate
    # still lowers its energy by 12-15 % on every frame, moving each angle 0.2-0.6 deg; an improving
    # DOF keeps its step, so the last sweeps probe as coarsely as the first.
    # subject+shape, 8 sequences x 3 seeds: the default 3.89, 0.7 4.13, 0.5 4.30, step 0.35 and 0.7 4.22,
    # the optimizer 3.56 deg: contracting steps is worse, so the other way, further travel.
    "compass_steps": [{}, {"refine_success_factor": 0.7}, {"refine_success_factor": 0.5},
                      {"refine_step": 0.35, "refine_success_factor": 0.7}, {"method": "optimizer"}],
    # 3.89, 3.98, 3.91, 3.91, 3.88: the compass's travel is not it either.
    "compass_travel": [{}, {"refine_step": 0.75}, {"refine_step": 1.0}, {"refine_success_factor": 1.5},
                       {"refine_success_factor": 2.0}],
    # In the same frames, Powell from the prediction ends 9 % lower than apf in 3 of 4 frames; apf's
    # tracks lose the arms for tens of frames where the optimizer's follow them (35_01's right upper
    # arm): a part the silhouette barely sees put back at the prediction before the compass.
    "anchor": [{}, {"refine_anchor": True}],
    # 3.64, 3.58 and 3.62 deg at 0.041-0.051 s per frame (the default 3.89 at 0.030-0.035, the optimizer 3.56):
    "two_starts": [{"refine_start": "both"}, {"refine_start": "both", "refine_anchor": True},
                   {"refine_start": "both", "particles": 20}],
    "compass_start": [{"refine_start": "mean"}, {"refine_start": "both", "particles": 10},
                      {"refine_start": "both", "refine_sweeps": 6, "particles": 20},
                      {"refine_start": "both", "particles": 20, "refine_coarse_sweeps": 5}, {}],
    # 3.80 (mean only), 3.69, 3.72, 3.78, 3.89 (default). Both starts through the coarse sweeps only:
    "two_coarse": [{"refine_start": "two_coarse"}, {"refine_start": "two_coarse", "particles": 20},
                   {"refine_start": "two_coarse", "refine_coarse_sweeps": 4},
                   {"refine_start": "two_coarse", "particles": 20, "refine_anchor": True}],
    # 3.65, 3.71, 3.74, 3.72: the choice against the default and the optimizer, timed in one run.
    # subject+shape: 3.89 (0.026 s), 3.65 (0.027), 3.71 (0.025), the optimizer 3.56 (0.094); subject:
    # 3.82, 3.70, 3.75, the optimizer 3.74. The default since 2026-12-25: two compass starts.
    "two_coarse_cost": [{"refine_start": "best"}, {"refine_start": "two_coarse"},
                        {"refine_start": "two_coarse", "particles": 20}, {"method": "optimizer"}],
}


def _setting(base, sweep: str, value):
    """(TrackerSettings, body model kind) of one value of a sweep."""
    if sweep == "particles":
        return replace(base, particles=value[0], layers=value[1]), "deformable"
    if isinstance(value, dict):
        return replace(base, **value), "deformable"
    if sweep == "cardboard_weights":
        return replace(base, weights=value), "cardboard"
    return replace(base, **{sweep: value}), "deformable"


def run_tuning(mocap, db_path: str | None, frames: int = 60, fps: float = 30.0,
               sweeps=("weights", "region_size", "particles", "cardboard_weights"), out=print,
               holdout: str = "trial", method: str = "apf", cases=TUNING_SEQUENCES, jobs: int = 1,
               seeds=(0,)) -> dict:
    """Run the sweeps; returns every figure (and prints a line per setting).

    ``holdout="subject"`` tracks each tuning sequence against the database without any
    trial of its subject (the protocol users' data meet); ``"trial"`` without its trial.
    ``jobs > 1`` tracks the (setting, sequence) pairs in that many worker processes, one
    numba thread each (needs ``db_path``); seconds per frame then compare within the run only.
    ``seeds``: the tracker seeds each (setting, sequence) is tracked with; a setting's figures are
    means over all its tracks, ``mean_jae_per_seed`` each seed's mean.
    """
    seeds = [int(k) for k in seeds]
    if not seeds:
        raise PftrackError("tuning needs at least one tracker seed")
    from ..mocap.load import find_trials
    from ..track.tracker import TrackerSettings, prior_floor_settings

    subjects = {t.trial: t.subject for folder in _folders(mocap) for t in find_trials(folder)}
    base = TrackerSettings(method=method, **prior_floor_settings(holdout.startswith("trial")))
    plan = [(sweep, value, *_setting(base, sweep, value)) for sweep in sweeps for value in SWEEPS[sweep]]
    n_frames = frames if frames > 0 else None
    if jobs > 1:
        if not db_path:
            raise PftrackError("tuning with --jobs needs --db (each worker loads it)")
        from ..parallel import process_pool

        n_seq = len(_sequences(mocap, 2, fps, cases, render=False))
        with process_pool(jobs, initializer=_init_worker,
                          initargs=(db_path, mocap, frames, fps, cases, holdout, subjects)) as ex:
            futures = [[ex.submit(_worker_row, i, settings, model, k) for k in seeds for i in range(n_seq)]
                       for _, _, settings, model in plan]
            rows_of = [[f.result() for f in fs] for fs in futures]
    else:
        from ..database import MotionDatabase, build_database
        from ..render.shapes import default_shapes
        from ..sources import motions_from_folders

        db = (MotionDatabase.load(db_path) if db_path else
              build_database(motions_from_folders(_folders(mocap)), default_shapes(), fps=fps, jobs=2))
        seqs = _sequences(mocap, frames, fps, cases)
        _warm_up(db, seqs[0])
        rows_of = ([_track_row(db, seq, settings, k, n_frames, model, holdout, subjects)
                    for k in seeds for seq in seqs] for _, _, settings, model in plan)
    results = {sweep: [] for sweep in sweeps}
    for (sweep, value, _, _), rows in zip(plan, rows_of):
        r = _summary(rows)
        results[sweep].append({"value": value, **r})
        per = ", ".join(f"{x['sequence']} {x['jae']:.2f}" for x in r["rows"])
        if len(seeds) > 1:
            per = "seeds " + " / ".join(f"{v:.2f}" for v in r["mean_jae_per_seed"].values()) + "; " + per
        out(f"{sweep}={value}: mean JAE {r['mean_jae']:.2f} deg (best labelling "
            f"{r['mean_jae_relabelled']:.2f}, {100 * r['mean_frames_exchanged']:.0f} % exchanged), "
            f"{r['mean_s_per_frame']:.3f} s/frame ({per})")
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.evaluation.tuning", description=__doc__.splitlines()[0])
    ap.add_argument("--mocap", required=True, nargs="+", help="mocap folder(s)")
    ap.add_argument("--holdout", choices=HOLDOUTS, default="trial",
                    help="database without the sequence's trial or without its whole subject; "
                         "+shape: also without the sequence's body shape")
    ap.add_argument("--method", choices=("apf", "optimizer"), default="apf")
    ap.add_argument("--db", help="a database at the tuning fps built from --mocap (default: build it)")
    ap.add_argument("--frames", type=int, default=60, help="frames per sequence (0: the whole trial)")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--sweeps", nargs="+", default=list(SWEEPS), choices=list(SWEEPS))
    ap.add_argument("--sequences", choices=("tuning", "extended"), default="tuning",
                    help="the four tuning sequences, or those and four more training trials")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (needs --db)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="tracker seeds of every track (default: 0)")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    cases = EXTENDED_SEQUENCES if a.sequences == "extended" else TUNING_SEQUENCES
    r = run_tuning(a.mocap, a.db, a.frames, a.fps, a.sweeps, holdout=a.holdout, method=a.method, cases=cases,
                   jobs=a.jobs, seeds=a.seeds)
    if a.json:
        from ..fileio import write_text_atomic
        write_text_atomic(a.json, json.dumps(r, indent=2, default=list) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
