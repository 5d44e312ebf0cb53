"""The validation protocol of the paper's Sec. 3, run for both search methods.

Sequences are mocap trials × body shapes, from one or more mocap folders
(trial names unique across them). A seeded choice of validation sequences
(18 in the paper) is tracked, each against a database with part of the data
held out (``holdout``):

- ``"subject"`` (the default, the protocol we report): every trial of the
  sequence's subject (any shape) is removed, so the tracker has never seen the
  walker; the sequences are chosen stratified over subjects (as equal a count
  per subject as ``n`` allows);
- ``"trial"``: only the sequence's own trial (any shape) is removed, so other
  walks of the same person stay in the database (the paper's protocol).

The tracker starts from the true first two frames. Every sequence is
tracked under 8 conditions: dynamics LD (local AR(2)) / GD (global AR(2)) ×
body model DM (deformable) / CM (cardboard) × search method ``apf`` /
``optimizer``. A smaller speed–accuracy sweep tracks the first few sequences
(LD + DM) at several particle budgets and optimizer evaluation budgets.

Two settings: ``fps=120`` (the paper's rate; only the trials recorded at
120 fps, database at 120 fps) and ``fps=30`` (video rate; every trial,
resampled, database at 30 fps).

Trials used to choose the tracker's defaults (``pftrack.evaluation.tuning``)
are never validation sequences (they stay in the database, but for the
sequences of their own subject under ``holdout="subject"``).

The output, ``results.json`` (written atomically), holds the configuration,
the per-sequence and per-condition metrics (with the per-frame errors and the
estimated joint angles, so figures and statistics can be recomputed from it),
the speed–accuracy points and the statistics of :mod:`pftrack.evaluation.stats`.
Every track is scored as labelled, with its best whole-track left/right
labelling and by its frames exchanged (:func:`pftrack.evaluation.metrics.label_errors`);
:func:`load_results` fills these in for files written before they existed.
"""

from __future__ import annotations

import json
import tempfile
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from ..environment import machine, versions
from ..errors import PftrackError
from ..fileio import read_json, write_text_atomic
from ..parallel import process_pool

FORMAT = "pftrack-experiment"
FORMAT_VERSION = 1
PAPER_N_SEQUENCES = 18

DYNAMICS = (("LD", "local"), ("GD", "global"))
MODELS = (("DM", "deformable"), ("CM", "cardboard"))
METHODS = ("apf", "optimizer")
HOLDOUTS = ("subject", "trial")
VALIDATION_SHAPES = ("database", "unseen")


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

    mocap: list[str] | str             # mocap folder(s); a single string is read as one folder
    fps: float = 30.0
    n_sequences: int = PAPER_N_SEQUENCES
    frames: int | None = None          # cap on each sequence's length (None: the whole trial)
    n_shapes: int = 15                 # first N default shapes: the database's (and validation's, by default)
    seed: int = 0
    particles: int | None = None       # None: the tracker's defaults
    layers: int | None = None
    max_evals: int | None = None
    # apf: particles x layers (per stage for the partitioned search, in all for the flat one)
    apf_budgets: list = field(default_factory=lambda: [[50, 1], [100, 2], [150, 2], [300, 2]])
    optimizer_budgets: list = field(default_factory=lambda: [100, 200, 600, 1200])
    speed_sequences: int = 3           # sequences of the speed–accuracy sweep (LD + DM)
    exclude_tuning: bool = True
    db: str | None = None              # prebuilt database (must match fps and shapes)
    jobs: int = 1
    quick: bool = False
    height_px: float = 200.0
    holdout: str = "subject"           # "subject": no trial of the sequence's subject; "trial": its trial only
    conditions: list | None = None     # names of the conditions to run (None: all 8)
    # "database": validation sequences rendered with the database's shapes (the paper's protocol);
    # "unseen": with the bodies outside the presets (render.shapes.unseen_shapes), so neither the
    # walker nor the body is in the database
    validation_shapes: str = "database"

    def __post_init__(self):
        self.mocap = mocap_folders(self.mocap)
        names = [c["name"] for c in conditions()]
        unknown = sorted(set(self.conditions or ()) - set(names))
        if unknown:
            raise PftrackError(f"unknown condition(s) {', '.join(unknown)}; choose from {', '.join(names)}")
        if self.holdout not in HOLDOUTS:
            raise PftrackError(f"holdout {self.holdout!r}: use one of {', '.join(HOLDOUTS)}")
        if self.validation_shapes not in VALIDATION_SHAPES:
            raise PftrackError(f"validation shapes {self.validation_shapes!r}: use one of "
                               f"{', '.join(VALIDATION_SHAPES)}")

    @classmethod
    def quick_config(cls, mocap, **over) -> "ExperimentConfig":
        """A run of about a minute: 3 short sequences, small budgets, 3 shapes, 30 fps."""
        base = dict(mocap=mocap, fps=30.0, n_sequences=3, frames=16, n_shapes=3, particles=80,
                    layers=3, max_evals=150, apf_budgets=[[30, 2], [80, 3]],
                    optimizer_budgets=[50, 150], speed_sequences=1, quick=True)
        base.update({k: v for k, v in over.items() if v is not None})
        return cls(**base)


# -- sequences ------------------------------------------------------------------------------

def mocap_folders(mocap) -> list[str]:
    """The mocap folders of a config: a list, or one folder as a string (results.json before 2 folders)."""
    return [str(mocap)] if isinstance(mocap, (str, Path)) else [str(m) for m in mocap]


def find_all_trials(mocap) -> dict:
    """Trial name -> trial over every mocap folder, in folder order.

    Raises
    ------
    PftrackError
        A folder holds no trial, or two folders hold trials of the same name.
    """
    from ..mocap.load import find_trials

    out, where = {}, {}
    for folder in mocap_folders(mocap):
        trials = find_trials(folder)
        if not trials:
            raise PftrackError(f"no mocap trials found under {folder}")
        for t in trials:
            if t.trial in out:
                raise PftrackError(f"trial {t.trial} is in both {where[t.trial]} and {folder}: "
                                   "trial names must be unique across the --mocap folders")
            out[t.trial], where[t.trial] = t, folder
    return out


def eligible_trials(mocap, fps: float) -> list:
    """Trials of the setting over every folder: at 120 fps those recorded at 120 fps, otherwise all."""
    trials = list(find_all_trials(mocap).values())
    if fps == 120:
        trials = [t for t in trials if (t.fps or 120.0) == 120.0]
    elif fps != 30:
        raise PftrackError(f"the protocol's settings are 120 and 30 fps, not {fps:g}")
    if not trials:
        raise PftrackError(f"no trials recorded at {fps:g} fps under {', '.join(mocap_folders(mocap))}")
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


def choose_sequences_by_subject(trial_subjects: dict, shape_names, n: int, seed: int,
                                exclude_trials=()) -> list[tuple[str, str]]:
    """A seeded choice of ``n`` distinct (trial, shape) sequences, stratified over subjects.

    Each subject gets ``n // S`` sequences and a seeded choice of subjects one more, so the counts
    differ by at most one; a subject with fewer candidates than its share gives the rest to the
    others. The result is shuffled, so the first few (the speed sweep's) mix subjects too.

    Parameters
    ----------
    trial_subjects : dict
        Trial name -> subject.
    shape_names : list of str
    n : int
        Sequences to choose.
    seed : int
    exclude_trials : trials never chosen (the tuning trials)

    Raises
    ------
    PftrackError
        Fewer than two subjects, or fewer candidates than ``n``.
    """
    subjects = sorted(set(trial_subjects.values()))
    if len(subjects) < 2:
        raise PftrackError(f"subject holdout needs trials of at least two subjects, found "
                           f"{', '.join(subjects) or 'none'}: add a --mocap folder or use --holdout trial")
    excl = set(exclude_trials)
    cand = {sub: [(t, s) for t in sorted(trial_subjects) if trial_subjects[t] == sub and t not in excl
                  for s in shape_names] for sub in subjects}
    total = sum(len(c) for c in cand.values())
    if n > total:
        raise PftrackError(f"{n} validation sequences asked, only {total} trial x shape pairs exist")
    rng = np.random.default_rng(seed)
    count = dict.fromkeys(subjects, 0)
    left = n
    while left:
        # Water-filling: an equal share to every subject that still has candidates, the remainder
        # to a seeded choice of them.
        open_ = [sub for sub in subjects if count[sub] < len(cand[sub])]
        share = left // len(open_)
        for sub in open_:
            take = min(share, len(cand[sub]) - count[sub])
            count[sub] += take
            left -= take
        if share == 0:
            for sub in rng.permutation(open_)[:left]:
                count[str(sub)] += 1
            left = 0
    out = []
    for sub in subjects:
        idx = rng.choice(len(cand[sub]), size=count[sub], replace=False)
        out += [cand[sub][i] for i in idx]
    return [out[i] for i in rng.permutation(len(out))]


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
    from ..render.shapes import get_shape
    from ..sideview import to_camera
    from .sequences import render_validation_sequence

    key = (task["trial"], task["shape"])
    if key not in _SEQ_CACHE:
        trial = find_all_trials(task["mocap"])[task["trial"]]
        seq = render_validation_sequence(to_camera(trial.load()), get_shape(task["shape"]),
                                         task["fps"], height_px=task["height_px"],
                                         kinds=("deformable", "cardboard"), n_frames=task["frames"])
        _SEQ_CACHE.clear()   # one sequence at a time per worker
        _SEQ_CACHE[key] = seq
    return _SEQ_CACHE[key]


def _track_one(db, seq, settings, seed: int, model_kind: str, global_model=None) -> dict:
    from ..track.tracker import Tracker
    from .metrics import (frames_until_failure, label_errors, per_frame_joint_error, per_frame_virtual_error,
                          spread_calibration)

    tr = Tracker(db, seq.bodies[model_kind], settings, seed=seed, global_model=global_model)
    res = tr.track(seq.masks, seq.truth[:2])
    after = slice(2, None)
    pj = per_frame_joint_error(res.states, seq.truth)
    pv = per_frame_virtual_error(res.states, seq.truth)
    out = {
        # After the two given frames, as every error of the protocol.
        **label_errors(res.states[after], seq.truth[after]).figures(),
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


def run_database(db, trials, shapes):
    """``db`` reduced to a run's trials and body shapes (a ``--db`` may hold more; the seeds bench
    reduces it the same way)."""
    trials, shapes = set(trials), set(shapes)
    return db.subset([k for k, s in enumerate(db.sequences) if s.motion in trials and s.shape in shapes])


def run_task(task: dict, db=None) -> dict:
    """Track one validation sequence under every condition (``kind='main'``) or one budget."""
    from ..local.dynamics import fit_global_ar2
    from ..track.tracker import TrackerSettings, dynamics_floor

    db_all = db if db is not None else _DB
    seq = _sequence(task)
    # The held-out trials: the sequence's own (holdout "trial") or every trial of its subject.
    db_seq = db_all.without_motions(task["held_out_trials"])
    base = TrackerSettings(**task["settings"])
    t0 = time.perf_counter()
    if task["kind"] == "main":
        gm = fit_global_ar2(db_seq, noise_min_std=dynamics_floor(base))
        results = {}
        for c in task["conditions"]:
            s = replace(base, method=c["method"], dynamics=c["dynamics"])
            results[c["name"]] = _track_one(db_seq, seq, s, task["seed"], c["model"],
                                            gm if c["dynamics"] == "global" else None)
        return {"kind": "main", "index": task["index"], "name": seq.name, "trial": task["trial"],
                "shape": task["shape"], "subject": task["subject"], "frames": len(seq),
                "db_rows": len(db_seq), "db_motions": len(db_seq.motions),
                "truth_joint_angles": _round(seq.truth[:, :10], 2),
                "truth_virtual_angles": _round(seq.truth[:, 10:14], 2),
                "results": results, "seconds": time.perf_counter() - t0}
    s = replace(base, method=task["method"], dynamics="local", **_search_budget(base, task["budget"]))
    r = _track_one(db_seq, seq, s, task["seed"], "deformable")
    return {"kind": "budget", "index": task["index"], "name": seq.name, "method": task["method"],
            "budget": task["budget"], "jae_deg": r["jae_deg"], "s_per_frame": r["s_per_frame"],
            "frames_until_failure": r["frames_until_failure"]}


def _search_budget(base, budget: dict) -> dict:
    """A budget's settings: for the partitioned search ``layers`` counts the layers of each stage."""
    budget = dict(budget)
    if base.search == "partitioned" and "layers" in budget:
        budget["stage_layers"] = budget.pop("layers")
    return budget


# -- the run ---------------------------------------------------------------------------------

def run_experiment(cfg: ExperimentConfig, out_dir: str | Path, log=print) -> dict:
    """Run the protocol; write ``results.json`` into ``out_dir`` and return its content."""
    from ..database import MotionDatabase, build_database
    from ..render.shapes import default_shapes, unseen_shapes
    from ..sources import motions_from_folders
    from ..track.tracker import TrackerSettings, prior_floor_settings
    from . import stats
    from .tuning import TUNING_SEQUENCES

    t_start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if cfg.jobs < 1:
        raise PftrackError("--jobs must be at least 1")
    shapes = default_shapes()[:cfg.n_shapes]
    tracked = [s.name for s in (shapes if cfg.validation_shapes == "database" else unseen_shapes())]
    trials = eligible_trials(cfg.mocap, cfg.fps)
    names = [t.trial for t in trials]
    subject_of = {t.trial: str(getattr(t, "subject", "") or "") for t in trials}
    excluded = sorted({t for t, _ in TUNING_SEQUENCES} & set(names)) if cfg.exclude_tuning else []
    if cfg.holdout == "subject":
        unknown = sorted(t for t, sub in subject_of.items() if not sub)
        if unknown:
            raise PftrackError(f"trials {', '.join(unknown[:5])} have no subject (trials.csv column "
                               "`subject`): give one or use --holdout trial")
        chosen = choose_sequences_by_subject(subject_of, tracked, cfg.n_sequences, cfg.seed, excluded)
    else:
        chosen = choose_sequences(names, tracked, cfg.n_sequences, cfg.seed, excluded)
    log(f"experiment at {cfg.fps:g} fps: {len(names)} trials of {len(set(subject_of.values()))} subject(s) "
        f"x {len(tracked)} {cfg.validation_shapes} shapes, {len(chosen)} validation sequences "
        f"(seed {cfg.seed}), {cfg.holdout} held out")

    tmpdir = None
    if cfg.db:
        db = MotionDatabase.load(cfg.db)
        if abs(db.fps - cfg.fps) > 1e-6:
            raise PftrackError(f"--db {cfg.db} is at {db.fps:g} fps, the run at {cfg.fps:g} fps")
        missing = sorted(set(names) - set(db.motions))
        if missing:
            raise PftrackError(f"--db {cfg.db} lacks trials {', '.join(missing[:5])}; rebuild it")
        db = run_database(db, names, [x.name for x in shapes])
        db_path, db_source = cfg.db, cfg.db
    else:
        t0 = time.perf_counter()
        motions = [m for m in motions_from_folders(cfg.mocap) if m.name in set(names)]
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
    # Leave-trial-out keeps the subject's other trials in the database: the prior floors for that.
    base = asdict(TrackerSettings(**_search_budget(TrackerSettings(), over),
                                  **prior_floor_settings(cfg.holdout == "trial")))
    conds = conditions()
    if cfg.conditions:
        conds = [c for c in conds if c["name"] in set(cfg.conditions)]
    common = dict(mocap=list(cfg.mocap), fps=cfg.fps, frames=cfg.frames, height_px=cfg.height_px,
                  settings=base, seed=cfg.seed)

    def held_out(trial: str) -> dict:
        gone = ([x for x in names if subject_of[x] == subject_of[trial]] if cfg.holdout == "subject"
                else [trial])
        return {"trial": trial, "subject": subject_of[trial], "held_out_trials": gone}

    tasks = [dict(common, kind="main", index=i, shape=s, conditions=conds, **held_out(t))
             for i, (t, s) in enumerate(chosen)]
    for i, (t, s) in enumerate(chosen[:cfg.speed_sequences]):
        for p, l in cfg.apf_budgets:
            tasks.append(dict(common, kind="budget", index=i, shape=s, method="apf",
                              budget={"particles": int(p), "layers": int(l)}, **held_out(t)))
        for e in cfg.optimizer_budgets:
            tasks.append(dict(common, kind="budget", index=i, shape=s, method="optimizer",
                              budget={"max_evals": int(e)}, **held_out(t)))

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
    config = asdict(cfg) | {"shapes": [s.name for s in shapes], "tracked_shapes": tracked, "trials": names,
                            "trial_subjects": subject_of,
                            "excluded_tuning_trials": excluded, "db_source": db_source,
                            "db_rows": len(db), "db_sequences": len(db.sequences),
                            "tracker_settings": base,
                            "machine": machine(), "versions": versions()}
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
    """(n,) one metric of one condition over the validation sequences, in their order (NaN: unknown)."""
    if metric in LABEL_KEYS:
        add_label_figures(results)
    return np.array([np.nan if s["results"][condition][metric] is None else s["results"][condition][metric]
                     for s in results["sequences"]], float)


def summarise(results: dict) -> dict:
    """Per-condition means over sequences (the table of results.md).

    Besides the means of every metric: ``sequences_exchanged``, the sequences with more than
    10 % of their frames exchanged, and ``status_counts``, the tracker's frames per status summed
    over sequences (whatever statuses it reported).
    """
    add_label_figures(results)
    out = {}
    for c in results["conditions"]:
        name = c["name"]
        rows = [s["results"][name] for s in results["sequences"]]
        if not rows:
            continue
        statuses: dict = {}
        for r in rows:
            for k, v in (r.get("status_counts") or {}).items():
                statuses[k] = statuses.get(k, 0) + int(v)
        d = {"n": len(rows)} | label_summary(rows)
        d |= {"status_counts": dict(sorted(statuses.items())),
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


LABEL_KEYS = ("jae_relabelled_deg", "frames_exchanged")


def label_summary(rows: list[dict]) -> dict:
    """The left/right figures of one condition's tracks summed up over sequences.

    Parameters
    ----------
    rows : the per-track dicts (``jae_deg``, ``jae_relabelled_deg``, ``frames_exchanged``)

    Returns
    -------
    dict
        ``jae_deg_mean``, ``_sd``, ``_median``, the same of ``jae_relabelled_deg``,
        ``frames_exchanged_mean`` and ``sequences_exchanged`` (more than 10 % of frames exchanged);
        None where no sequence has the number.
    """
    from .metrics import EXCHANGED_SEQUENCE_FRACTION

    out = {}
    for key in ("jae_deg", "jae_relabelled_deg", "frames_exchanged"):
        x = np.array([np.nan if r[key] is None else r[key] for r in rows], float)
        ok = np.isfinite(x)
        out[f"{key}_mean"] = float(x[ok].mean()) if ok.any() else None
        if key != "frames_exchanged":
            out[f"{key}_sd"] = float(x[ok].std(ddof=1)) if ok.sum() > 1 else None
            out[f"{key}_median"] = float(np.median(x[ok])) if ok.any() else None
    out["sequences_exchanged"] = int(sum(r["frames_exchanged"] is not None and
                                         r["frames_exchanged"] > EXCHANGED_SEQUENCE_FRACTION for r in rows))
    return out


def add_label_figures(results: dict) -> bool:
    """Fill in the left/right figures of tracks written before they existed (in place).

    A track lacking ``jae_relabelled_deg`` or ``frames_exchanged`` gets them from its stored
    ``joint_angles`` and the sequence's ``truth_joint_angles``, after the two given frames as in
    the run. The stored ``jae_deg`` is kept; since the stored angles are rounded, the relabelled
    error is capped at it (the labelling as tracked is one of the two choices).

    Returns
    -------
    bool
        Whether anything was filled in.
    """
    from .metrics import label_errors

    changed = False
    for s in results.get("sequences", []):
        truth = None
        for r in s["results"].values():
            if all(k in r for k in LABEL_KEYS):
                continue
            if truth is None:
                truth = _array(s["truth_joint_angles"])
            lab = label_errors(_array(r["joint_angles"])[2:], truth[2:])
            r.setdefault("jae_deg", lab.jae_deg)
            jae = lab.jae_deg if r["jae_deg"] is None else r["jae_deg"]
            r["jae_relabelled_deg"] = float(np.fmin(jae, lab.jae_relabelled_deg))
            r["frames_exchanged"] = lab.frames_exchanged
            changed = True
    return changed


def _array(rows) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in row] for row in rows], float)


def upgrade_results(results: dict, seed: int | None = None) -> dict:
    """An older ``results.json`` brought up to the current keys, in place; returns it.

    The left/right figures are computed from the stored angles (:func:`add_label_figures`); then
    the summary is recomputed from the sequences and the statistics of metrics the file lacks
    are added (those it has are kept as written).
    """
    from . import stats

    if add_label_figures(results) or any("jae_relabelled_deg_mean" not in d
                                          for d in results.get("summary", {}).values()):
        results["summary"] = summarise(results)
    have = {c["metric"] for c in results.get("statistics", [])}
    missing = [m for m, _ in stats.METRICS if m not in have]
    if missing and results.get("sequences"):
        seed = results.get("config", {}).get("seed", 0) if seed is None else seed
        results["statistics"] = list(results.get("statistics", [])) + stats.all_comparisons(
            results, seed=seed, metrics=missing)
    return results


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
    return upgrade_results(r)
