"""How far the particle search's figures move with its seed: an experiment's sequences tracked again.

``python -m pftrack.bench.seeds RESULTS.json [--seeds 0 1 2 3] [--condition LD+DM/apf]
[--jobs 2] [--set NAME=VALUE ...] [--json OUT]``

``RESULTS.json`` is the ``results.json`` of a ``pftrack experiment`` run made with ``--db`` (its
database is loaded again from there). Every validation sequence of the run is tracked again
under the condition with each tracker seed, against the same database without the same held-out
trials, from the same true first two frames; only the seed changes (in the experiment it is the
run's ``--seed``, which also draws the sequences). Printed per sequence: the run's own figure,
the mean, spread and range over the seeds, and the run's other method (the optimizer, whose track
does not depend on the seed) where it has one; then the mean over sequences of each seed and of
the seeds' mean, the same with the better left/right labelling and the frames exchanged (DESIGN.md's
three figures), and the paired statistics of the seeds' mean against the other method.

Why: a single track can move by several degrees with the seed (docs/tracking.md, "Compass
momentum"), so one draw of 18 tracks ranks two settings only to about 0.3°; the seeds' mean
per sequence is the figure to compare. ``--set`` overrides ``TrackerSettings`` fields.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ..errors import PftrackError

DEFAULT_SEEDS = (0, 1, 2, 3)

_DB = None


def seed_tasks(results: dict, condition: str, seeds, overrides: dict | None = None) -> list[dict]:
    """The ``run_task`` tasks that track every sequence of ``results`` under ``condition`` per seed."""
    c = results["config"]
    conds = [x for x in results["conditions"] if x["name"] == condition]
    if not conds:
        raise PftrackError(f"condition {condition!r} is not in this run; it has "
                           f"{', '.join(x['name'] for x in results['conditions'])}")
    if not c.get("trial_subjects"):
        raise PftrackError("this results.json does not record the trials' subjects (written before "
                           "leave-subject-out); run the experiment again")
    subj = c["trial_subjects"]
    holdout = c.get("holdout", "trial")
    settings = dict(c["tracker_settings"]) | dict(overrides or {})
    tasks = []
    for s in results["sequences"]:
        trial = s["trial"]
        held = [t for t in c["trials"] if subj[t] == subj[trial]] if holdout == "subject" else [trial]
        for seed in seeds:
            tasks.append(dict(mocap=c["mocap"], fps=c["fps"], frames=c["frames"], height_px=c["height_px"],
                              settings=settings, seed=int(seed), kind="main", index=s["index"],
                              shape=s["shape"], conditions=conds, trial=trial, subject=subj[trial],
                              held_out_trials=held))
    return tasks


def summarise_seeds(results: dict, condition: str, seeds, errors: np.ndarray, other: str | None,
                    relabelled: np.ndarray | None = None, exchanged: np.ndarray | None = None) -> dict:
    """Per sequence and overall figures of ``errors`` (sequences × seeds, joint angle error as
    labelled), beside the run's own figure and the ``other`` condition's; with ``relabelled`` and
    ``exchanged`` (the same shape: the error with the better labelling, the fraction of frames
    exchanged) their means too, so that no figure hides a swap (DESIGN.md)."""
    from ..evaluation import stats

    seqs = results["sequences"]
    own = np.array([s["results"][condition]["jae_deg"] for s in seqs])
    mean = errors.mean(axis=1)
    rows = [{"sequence": s["name"], "run": float(own[i]), "mean": float(mean[i]),
             "sd": float(errors[i].std(ddof=1)) if errors.shape[1] > 1 else 0.0,
             "min": float(errors[i].min()), "max": float(errors[i].max()),
             "per_seed": [float(v) for v in errors[i]],
             "other": float(seqs[i]["results"][other]["jae_deg"]) if other else None}
            for i, s in enumerate(seqs)]
    out = {"condition": condition, "seeds": [int(x) for x in seeds], "sequences": rows,
           "run_mean": float(own.mean()), "per_seed_mean": [float(v) for v in errors.mean(axis=0)],
           "seeds_mean": float(mean.mean()), "other": other}
    if relabelled is not None and exchanged is not None:
        for i, r in enumerate(rows):
            r["mean_relabelled"] = float(relabelled[i].mean())
            r["mean_exchanged"] = float(exchanged[i].mean())
        out["seeds_mean_relabelled"] = float(relabelled.mean())
        out["frames_exchanged_mean"] = float(exchanged.mean())
        out["frames_exchanged_max"] = float(exchanged.max())
    if other:
        b = np.array([r["other"] for r in rows])
        out["other_mean"] = float(b.mean())
        out["comparison"] = stats.paired_comparison(mean, b, np.random.default_rng(0), f"{condition} (seeds' mean)",
                                                    other, "jae_deg")
    return out


def _init(db_path: str, config: dict, worker: bool = True) -> None:
    global _DB
    from ..database import MotionDatabase

    if worker:   # one thread per worker process, as the experiment's workers
        import numba
        numba.set_num_threads(1)
    from ..evaluation.protocol import run_database

    # The run's own reduction of the database: a --db may hold more trials (the 120 fps run's holds
    # the 30 fps trials too), which would give other tracks.
    db = MotionDatabase.load(db_path)
    _DB = run_database(db, config.get("trials") or db.motions, config.get("shapes") or
                       {s.shape for s in db.sequences})


def _run(task: dict) -> tuple[float, float, float]:
    from ..evaluation.protocol import run_task

    out = next(iter(run_task(task, _DB)["results"].values()))
    return float(out["jae_deg"]), float(out["jae_relabelled_deg"]), float(out["frames_exchanged"])


def run_seeds(results_path: str | Path, seeds=DEFAULT_SEEDS, condition: str = "LD+DM/apf", jobs: int = 1,
              overrides: dict | None = None) -> dict:
    """Track ``results_path``'s sequences again under ``condition`` with each seed; see the module doc."""
    from ..evaluation.protocol import load_results
    from ..parallel import process_pool

    results = load_results(results_path)
    seeds = list(seeds)
    if not seeds:
        raise PftrackError("--seeds needs at least one seed")
    tasks = seed_tasks(results, condition, seeds, overrides)
    db = results["config"].get("db")
    if not db or not Path(db).is_file():
        raise PftrackError(f"the run's database {db!r} is not there: this needs a results.json of a run "
                           "made with --db, and that file")
    if jobs > 1:
        with process_pool(jobs, initializer=_init, initargs=(db, results["config"])) as ex:
            errs = list(ex.map(_run, tasks, chunksize=len(seeds)))  # a worker renders each sequence once
    else:
        _init(db, results["config"], worker=False)
        errs = [_run(t) for t in tasks]
    figs = np.array(errs, float).reshape(len(results["sequences"]), len(seeds), 3)
    others = [x["name"] for x in results["conditions"] if x["name"] != condition
              and x["name"].split("/")[0] == condition.split("/")[0]]
    return summarise_seeds(results, condition, seeds, figs[..., 0], others[0] if others else None,
                           relabelled=figs[..., 1], exchanged=figs[..., 2])


def format_seeds(s: dict) -> str:
    """The printed table of :func:`run_seeds`."""
    other = s["other"]
    lines = [f"{s['condition']}, seeds {' '.join(map(str, s['seeds']))}: joint angle error as labelled, degrees",
             f"{'sequence':28s} {'run':>6s} {'mean':>6s} {'sd':>5s} {'min':>6s} {'max':>6s}"
             + (f" {other:>18s}" if other else "")]
    for r in s["sequences"]:
        lines.append(f"{r['sequence']:28s} {r['run']:6.2f} {r['mean']:6.2f} {r['sd']:5.2f} {r['min']:6.2f} "
                     f"{r['max']:6.2f}" + (f" {r['other']:18.2f}" if other else ""))
    lines.append(f"mean over sequences: the run {s['run_mean']:.2f}, each seed "
                 + " ".join(f"{v:.2f}" for v in s["per_seed_mean"]) + f", the seeds' mean {s['seeds_mean']:.2f}"
                 + (f"; {other} {s['other_mean']:.2f}" if other else ""))
    if "seeds_mean_relabelled" in s:
        lines.append(f"with the better labelling: the seeds' mean {s['seeds_mean_relabelled']:.2f}; frames exchanged "
                     f"{100 * s['frames_exchanged_mean']:.1f} % on average, {100 * s['frames_exchanged_max']:.0f} % "
                     f"on the worst track")
    if other:
        c = s["comparison"]
        w = c["wins"]
        lines.append(f"seeds' mean - {other}: {c['mean_diff']:+.2f} deg, 95 % CI [{c['ci95'][0]:+.2f}, "
                     f"{c['ci95'][1]:+.2f}], Wilcoxon p = {c['wilcoxon']['p']:.3g} (n = {c['wilcoxon']['n']}), "
                     f"lower in {w['a']} / {w['b']} / ties {w['ties']}")
    return "\n".join(lines)


def main(argv=None) -> int:
    from ..track.overrides import parse_overrides

    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.seeds", description=__doc__.split("\n\n")[0])
    ap.add_argument("results", help="results.json of a pftrack experiment run made with --db")
    ap.add_argument("--seeds", nargs="+", type=int, default=list(DEFAULT_SEEDS))
    ap.add_argument("--condition", default="LD+DM/apf")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE", help="TrackerSettings overrides")
    ap.add_argument("--json", help="write the figures here")
    a = ap.parse_args(argv)
    try:
        s = run_seeds(a.results, a.seeds, a.condition, a.jobs, parse_overrides(a.set))
    except PftrackError as e:
        print(f"pftrack.bench.seeds: error: {e}", file=sys.stderr)
        return 2
    print(format_seeds(s))
    if a.json:
        Path(a.json).write_text(json.dumps(s, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
