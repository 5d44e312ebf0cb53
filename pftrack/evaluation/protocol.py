"""The validation protocol of the paper's Sec. 3, run for both search methods.

Sequences are mocap trials × body shapes. A seeded choice of validation
sequences (18 in the paper) is tracked; for each, every database sequence of
the same trial (any shape) is removed, so no validation motion is ever in the
database. The tracker starts from the true first two frames. Every sequence is
tracked under 8 conditions: dynamics LD (local AR(2)) / GD (global AR(2)) ×
body model DM (deformable) / CM (cardboard) × search method ``apf`` /
``optimizer``. A smaller speed–accuracy sweep tracks the first few sequences
(LD + DM) at several particle budgets and optimizer evaluation budgets.

Two settings: ``fps=120`` (the paper's rate; only the trials recorded at
120 fps, database at 120 fps) and ``fps=30`` (video rate; every trial,
resampled, database at 30 fps).

Trials used to choose the tracker's defaults (``pftrack.evaluation.tuning``)
are never validation sequences (they stay in the database).

The output, ``results.json`` (written atomically), holds the configuration,
the per-sequence and per-condition metrics (with the per-frame errors and the
estimated joint angles, so figures and statistics can be recomputed from it),
the speed–accuracy points and the statistics of :mod:`pftrack.evaluation.stats`.
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import PftrackError
from ..fileio import read_json, write_text_atomic
from ..parallel import process_pool

FORMAT = "pftrack-experiment"
FORMAT_VERSION = 1
PAPER_N_SEQUENCES = 18

DYNAMICS = (("LD", "local"), ("GD", "global"))
MODELS = (("DM", "deformable"), ("CM", "cardboard"))
METHODS = ("apf", "optimizer")


def condition_name(dyn: str, model: str, method: str) -> str:
    """``LD+DM/apf`` style name of a condition (short codes or long names accepted)."""
    d = dict((b, a) for a, b in DYNAMICS).get(dyn, dyn)
    m = dict((b, a) for a, b in MODELS).get(model, model)
    return f"{d}+{m}/{method}"


def conditions() -> list[dict]:
    """The 8 conditions, in a fixed order."""
    return [{"name": condition_name(d, m, meth), "dynamics": dl, "model": ml, "method": meth,
             "dyn": d, "body": m}
            for d, dl in DYNAMICS for m, ml in MODELS for meth in METHODS]


@dataclass
class ExperimentConfig:
    """Everything that defines a run (stored in ``results.json``)."""

    mocap: str
    fps: float = 30.0
    n_sequences: int = PAPER_N_SEQUENCES
    frames: int | None = None          # cap on each sequence's length (None: the whole trial)
    n_shapes: int = 15                 # first N default shapes (database and validation)
    seed: int = 0
    particles: int | None = None       # None: the tracker's defaults
    layers: int | None = None
    max_evals: int | None = None
    apf_budgets: list = field(default_factory=lambda: [[50, 3], [100, 5], [300, 5], [600, 5]])
    optimizer_budgets: list = field(default_factory=lambda: [100, 200, 600, 1200])
    speed_sequences: int = 3           # sequences of the speed–accuracy sweep (LD + DM)
    exclude_tuning: bool = True
    db: str | None = None              # prebuilt database (must match fps and shapes)
    jobs: int = 1
    quick: bool = False
    height_px: float = 200.0

    @classmethod
    def quick_config(cls, mocap: str, **over) -> "ExperimentConfig":
        """A run of about a minute: 3 short sequences, small budgets, 3 shapes, 30 fps."""
        base = dict(mocap=mocap, fps=30.0, n_sequences=3, frames=16, n_shapes=3, particles=80,
                    layers=3, max_evals=150, apf_budgets=[[30, 2], [80, 3]],
                    optimizer_budgets=[50, 150], speed_sequences=1, quick=True)
        base.update({k: v for k, v in over.items() if v is not None})
        return cls(**base)


# -- sequences ------------------------------------------------------------------------------

def eligible_trials(mocap: str, fps: float) -> list:
    """Trials of the setting: at 120 fps those recorded at 120 fps, otherwise all."""
    from ..mocap.load import find_trials

    trials = find_trials(mocap)
    if not trials:
        raise PftrackError(f"no mocap trials found under {mocap}")
    if fps == 120:
        trials = [t for t in trials if (t.fps or 120.0) == 120.0]
    elif fps != 30:
        raise PftrackError(f"the protocol's settings are 120 and 30 fps, not {fps:g}")
    if not trials:
        raise PftrackError(f"no trials recorded at {fps:g} fps under {mocap}")
    return trials


def choose_sequences(trial_names, shape_names, n: int, seed: int, exclude_trials=()) -> list[tuple[str, str]]:
    """A seeded choice of ``n`` distinct (trial, shape) validation sequences."""
    cand = [(t, s) for t in sorted(trial_names) if t not in set(exclude_trials) for s in shape_names]
    if not cand:
        raise PftrackError("no candidate validation sequences (every trial excluded)")
    if n > len(cand):
        raise PftrackError(f"{n} validation sequences asked, only {len(cand)} trial x shape pairs exist")
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(cand), size=n, replace=False)
    return [cand[i] for i in idx]


# -- the worker --------------------------------------------------------------------------------

_DB = None
_SEQ_CACHE: dict = {}


def _init_worker(db_path: str, threads: int | None) -> None:
    global _DB
    if threads:
        try:
            import numba
            numba.set_num_threads(int(threads))
        except Exception:  # noqa: BLE001 - numba without threading layer: nothing to limit
            pass
    from ..database import MotionDatabase
    _DB = MotionDatabase.load(db_path)


def _sequence(task: dict):
    from ..mocap.load import find_trials
    from ..render.shapes import get_shape
    from ..sideview import to_camera
    from .sequences import render_validation_sequence

    key = (task["trial"], task["shape"])
    if key not in _SEQ_CACHE:
        trials = {t.trial: t for t in find_trials(task["mocap"])}
        seq = render_validation_sequence(to_camera(trials[task["trial"]].load()), get_shape(task["shape"]),
                                         task["fps"], height_px=task["height_px"],
                                         kinds=("deformable", "cardboard"), n_frames=task["frames"])
        _SEQ_CACHE.clear()   # one sequence at a time per worker
        _SEQ_CACHE[key] = seq
    return _SEQ_CACHE[key]


def _track_one(db, seq, settings, seed: int, model_kind: str, global_model=None) -> dict:
    from ..track.tracker import Tracker
    from .metrics import (frames_until_failure, per_frame_joint_error, per_frame_virtual_error,
                          spread_calibration)

    tr = Tracker(db, seq.bodies[model_kind], settings, seed=seed, global_model=global_model)
    res = tr.track(seq.masks, seq.truth[:2])
    pj = per_frame_joint_error(res.states, seq.truth)
    pv = per_frame_virtual_error(res.states, seq.truth)
    after = slice(2, None)
    out = {
        "jae_deg": float(np.nanmean(pj[after])),
        "vae_deg": float(np.nanmean(pv[after])),
        "frames_until_failure": int(frames_until_failure(pj)),
        "s_per_frame": float(np.mean(res.seconds[after])),
        "per_frame_joint_error": _round(pj, 3),
        "per_frame_virtual_error": _round(pv, 3),
        "joint_angles": _round(res.states[:, :10], 2),
        "status_counts": {s: res.status.count(s) for s in sorted(set(res.status))},
        "calibration": None,
    }
    if settings.method == "apf":
        out["calibration"] = spread_calibration(res.states[after], res.spread[after], seq.truth[after])
    return out


def _round(a, nd: int):
    a = np.asarray(a, float)
    return [[None if not np.isfinite(v) else round(float(v), nd) for v in row] for row in a] \
        if a.ndim == 2 else [None if not np.isfinite(v) else round(float(v), nd) for v in a]


def run_task(task: dict, db=None) -> dict:
    """Track one validation sequence under every condition (``kind='main'``) or one budget."""
    from ..local.dynamics import fit_global_ar2
    from ..track.tracker import TrackerSettings

    db_all = db if db is not None else _DB
    seq = _sequence(task)
    db_seq = db_all.without_motion(task["trial"])
    base = TrackerSettings(**task["settings"])
    t0 = time.perf_counter()
    if task["kind"] == "main":
        gm = fit_global_ar2(db_seq, noise_min_std=base.dynamics_min_std)
        results = {}
        for c in task["conditions"]:
            s = replace(base, method=c["method"], dynamics=c["dynamics"])
            results[c["name"]] = _track_one(db_seq, seq, s, task["seed"], c["model"],
                                            gm if c["dynamics"] == "global" else None)
        return {"kind": "main", "index": task["index"], "name": seq.name, "trial": task["trial"],
                "shape": task["shape"], "frames": len(seq), "db_rows": len(db_seq),
                "truth_joint_angles": _round(seq.truth[:, :10], 2),
                "truth_virtual_angles": _round(seq.truth[:, 10:14], 2),
                "results": results, "seconds": time.perf_counter() - t0}
    s = replace(base, method=task["method"], dynamics="local", **task["budget"])
    r = _track_one(db_seq, seq, s, task["seed"], "deformable")
    return {"kind": "budget", "index": task["index"], "name": seq.name, "method": task["method"],
            "budget": task["budget"], "jae_deg": r["jae_deg"], "s_per_frame": r["s_per_frame"],
            "frames_until_failure": r["frames_until_failure"]}


# -- the run ---------------------------------------------------------------------------------

def run_experiment(cfg: ExperimentConfig, out_dir: str | Path, log=print) -> dict:
    """Run the protocol; write ``results.json`` into ``out_dir`` and return its content."""
    from ..database import MotionDatabase, build_database
    from ..render.shapes import default_shapes
    from ..sources import motions_from_folders
    from ..track.tracker import TrackerSettings
    from . import stats
    from .tuning import TUNING_SEQUENCES

    t_start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if cfg.jobs < 1:
        raise PftrackError("--jobs must be at least 1")
    shapes = default_shapes()[:cfg.n_shapes]
    trials = eligible_trials(cfg.mocap, cfg.fps)
    names = [t.trial for t in trials]
    excluded = sorted({t for t, _ in TUNING_SEQUENCES} & set(names)) if cfg.exclude_tuning else []
    chosen = choose_sequences(names, [s.name for s in shapes], cfg.n_sequences, cfg.seed, excluded)
    log(f"experiment at {cfg.fps:g} fps: {len(names)} trials x {len(shapes)} shapes, "
        f"{len(chosen)} validation sequences (seed {cfg.seed})")

    tmpdir = None
    if cfg.db:
        db = MotionDatabase.load(cfg.db)
        if abs(db.fps - cfg.fps) > 1e-6:
            raise PftrackError(f"--db {cfg.db} is at {db.fps:g} fps, the run at {cfg.fps:g} fps")
        missing = sorted(set(names) - set(db.motions))
        if missing:
            raise PftrackError(f"--db {cfg.db} lacks trials {', '.join(missing[:5])}; rebuild it")
        db = db.subset([k for k, s in enumerate(db.sequences)
                        if s.motion in set(names) and s.shape in {x.name for x in shapes}])
        db_path, db_source = cfg.db, cfg.db
    else:
        t0 = time.perf_counter()
        motions = [m for m in motions_from_folders([cfg.mocap]) if m.name in set(names)]
        db = build_database(motions, shapes, fps=cfg.fps, jobs=min(cfg.jobs, 2) if cfg.jobs > 1 else 1)
        log(f"built the database: {len(db)} frames, {len(db.sequences)} sequences, "
            f"{time.perf_counter() - t0:.1f} s")
        db_source = "built by the run"
        db_path = None
    if cfg.jobs > 1:
        tmpdir = tempfile.TemporaryDirectory(prefix="pftrack-exp-")
        db_path = str(Path(tmpdir.name) / "db.npz")
        db.save(db_path)

    over = {k: v for k, v in (("particles", cfg.particles), ("layers", cfg.layers),
                              ("max_evals", cfg.max_evals)) if v is not None}
    base = asdict(TrackerSettings(**over))
    conds = conditions()
    common = dict(mocap=str(cfg.mocap), fps=cfg.fps, frames=cfg.frames, height_px=cfg.height_px,
                  settings=base, seed=cfg.seed)
    tasks = [dict(common, kind="main", index=i, trial=t, shape=s, conditions=conds)
             for i, (t, s) in enumerate(chosen)]
    for i, (t, s) in enumerate(chosen[:cfg.speed_sequences]):
        for p, l in cfg.apf_budgets:
            tasks.append(dict(common, kind="budget", index=i, trial=t, shape=s, method="apf",
                              budget={"particles": int(p), "layers": int(l)}))
        for e in cfg.optimizer_budgets:
            tasks.append(dict(common, kind="budget", index=i, trial=t, shape=s, method="optimizer",
                              budget={"max_evals": int(e)}))

    done = []
    try:
        if cfg.jobs == 1:
            for k, task in enumerate(tasks):
                done.append(run_task(task, db))
                _log_task(log, done[-1], k + 1, len(tasks))
        else:
            with process_pool(cfg.jobs, initializer=_init_worker, initargs=(db_path, 1)) as ex:
                futs = [ex.submit(run_task, task) for task in tasks]
                for k, f in enumerate(futs):
                    done.append(f.result())
                    _log_task(log, done[-1], k + 1, len(tasks))
    finally:
        if tmpdir is not None:
            tmpdir.cleanup()

    seqs = sorted((d for d in done if d["kind"] == "main"), key=lambda d: d["index"])
    budgets = [d for d in done if d["kind"] == "budget"]
    config = asdict(cfg) | {"shapes": [s.name for s in shapes], "trials": names,
                            "excluded_tuning_trials": excluded, "db_source": db_source,
                            "db_rows": len(db), "db_sequences": len(db.sequences),
                            "tracker_settings": base,
                            "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                                        "python": platform.python_version()}}
    results = {"format": FORMAT, "version": FORMAT_VERSION,
               "created": time.strftime("%Y-%m-%d %H:%M:%S"),
               "config": config, "conditions": conds, "sequences": seqs,
               "speed_accuracy": summarise_budgets(budgets, seqs, base),
               "seconds_total": None}
    results["statistics"] = stats.all_comparisons(results, seed=cfg.seed)
    results["summary"] = summarise(results)
    results["seconds_total"] = time.perf_counter() - t_start
    write_results(results, out / "results.json")
    return results


def _log_task(log, d, k, n):
    if d["kind"] == "main":
        r = d["results"]
        log(f"[{k}/{n}] {d['name']}: " + ", ".join(f"{c} {v['jae_deg']:.2f}" for c, v in r.items())
            + f" deg ({d['seconds']:.0f} s)")
    else:
        log(f"[{k}/{n}] {d['name']} {d['method']} {d['budget']}: {d['jae_deg']:.2f} deg, "
            f"{d['s_per_frame']:.3f} s/frame")


def summarise_budgets(budgets: list[dict], seqs: list[dict], base: dict) -> list[dict]:
    """Mean error and time per (method, budget) over the sweep's sequences."""
    groups: dict = {}
    for b in budgets:
        key = (b["method"], tuple(sorted(b["budget"].items())))
        groups.setdefault(key, []).append(b)
    out = []
    for (method, budget), rows in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1])):
        budget = dict(budget)
        label = (f"{budget['particles']}x{budget['layers']}" if method == "apf"
                 else f"{budget['max_evals']} evals")
        rows = sorted(rows, key=lambda r: r["index"])
        out.append({"method": method, "budget": budget, "label": label, "n": len(rows),
                    "sequences": [r["name"] for r in rows],
                    "jae_deg": float(np.mean([r["jae_deg"] for r in rows])),
                    "s_per_frame": float(np.mean([r["s_per_frame"] for r in rows])),
                    "per_sequence_jae_deg": [r["jae_deg"] for r in rows],
                    "per_sequence_s_per_frame": [r["s_per_frame"] for r in rows]})
    return out


def per_sequence(results: dict, condition: str, metric: str) -> np.ndarray:
    """(n,) one metric of one condition over the validation sequences, in their order."""
    return np.array([s["results"][condition][metric] for s in results["sequences"]], float)


def summarise(results: dict) -> dict:
    """Per-condition means over sequences (the table of results.md)."""
    out = {}
    for c in results["conditions"]:
        name = c["name"]
        rows = [s["results"][name] for s in results["sequences"]]
        if not rows:
            continue
        jae = np.array([r["jae_deg"] for r in rows])
        d = {"n": len(rows), "jae_deg_mean": float(jae.mean()), "jae_deg_sd": float(jae.std(ddof=1)) if len(rows) > 1 else None,
             "jae_deg_median": float(np.median(jae)),
             "vae_deg_mean": float(np.mean([r["vae_deg"] for r in rows])),
             "frames_until_failure_mean": float(np.mean([r["frames_until_failure"] for r in rows])),
             "frames_mean": float(np.mean([len(r["per_frame_joint_error"]) for r in rows])),
             "tracked_whole_sequence": int(sum(r["frames_until_failure"] == len(r["per_frame_joint_error"])
                                               for r in rows)),
             "s_per_frame_mean": float(np.mean([r["s_per_frame"] for r in rows]))}
        cal = [r["calibration"] for r in rows if r["calibration"]]
        if cal:
            d["within_1sigma"] = float(np.nanmean([x["within_1sigma"] for x in cal]))
            d["within_2sigma"] = float(np.nanmean([x["within_2sigma"] for x in cal]))
        out[name] = d
    return out


def write_results(results: dict, path: str | Path) -> None:
    """Write results.json atomically (NaN written as null)."""
    write_text_atomic(path, json.dumps(_nan_to_none(results), indent=1, allow_nan=False) + "\n")


def _nan_to_none(x):
    if isinstance(x, dict):
        return {k: _nan_to_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_nan_to_none(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    return x


def load_results(path: str | Path) -> dict:
    """Read a results.json written by :func:`run_experiment`."""
    from ..errors import ParseError

    path = Path(path)
    if not path.is_file():
        raise ParseError(path, "results file not found (run `pftrack experiment` first)")
    r = read_json(path)
    if not isinstance(r, dict) or r.get("format") != FORMAT:
        raise ParseError(path, "not a pftrack experiment results file")
    if r.get("version") != FORMAT_VERSION:
        raise ParseError(path, f"results format version {r.get('version')} is not supported")
    return r
