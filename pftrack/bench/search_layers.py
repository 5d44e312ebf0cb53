"""The annealed search layer by layer: flat against partitioned, on the frames of a real track.

``python -m pftrack.bench.search_layers --mocap ../shared/data/cmu ../shared/data/cmu-more --db DB30.npz
[--case 35_01:f_average] [--frames 40] [--out docs/search_layers.png] [--json OUT]``

The case is tracked leave-subject-out with the default (partitioned) search. At each
frame the tracker's own objective and initial point are handed to both searches again
(the same proposal, a separate random stream) and each call of the objective, one layer,
is recorded: evaluations so far, the best energy so far and the joint angle error of the
best state so far against the truth. The figure shows the medians over frames of the
energy and the error against the evaluations spent, and the inverse temperature β of
each layer; the partitioned curve is coloured by stage.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from ..errors import PftrackError


FLAT_PARTICLES, FLAT_LAYERS = 300, 5     # the flat search's budget before the partitioned one


class _Recorder:
    """Wraps an objective: one row (evaluations, best energy, best state) per call."""

    def __init__(self, objective):
        self.objective = objective
        self.rows: list[tuple[int, float, np.ndarray]] = []
        self.n = 0
        self.best = (np.inf, None)

    def __call__(self, states, level: int = 0):
        s = np.atleast_2d(states)
        e = np.asarray(self.objective(s, level), float)
        self.n += len(s)
        # A coarse layer's energies are not compared with the full-resolution ones (as in the search).
        fine = np.where(np.isfinite(e), e, np.inf) if level == 0 else np.full(len(e), np.inf)
        i = int(np.argmin(fine))
        if fine[i] < self.best[0]:
            self.best = (float(fine[i]), s[i].copy())
        self.rows.append((self.n, self.best[0], None if self.best[1] is None else self.best[1].copy()))
        return e


def run_search_layers(mocap, db_path: str, case: str = "35_01:f_average", frames: int = 40,
                      seed: int = 7) -> dict:
    """Per frame and per layer: evaluations, best energy and best-state error of both searches."""
    from ..angles import wrap_deg
    from ..database import MotionDatabase
    from ..evaluation.sequences import render_validation_sequence
    from ..mocap.load import find_trials
    from ..pose import N_JOINT_ANGLES
    from ..render.shapes import get_shape
    from ..sideview import to_camera
    from ..track.apf import annealed_search
    from ..track.tracker import Tracker, TrackerSettings

    db = MotionDatabase.load(db_path)
    trials = {t.trial: t for folder in mocap for t in find_trials(folder)}
    trial, _, shape = case.partition(":")
    if trial not in trials:
        raise PftrackError(f"trial {trial} is not in {', '.join(map(str, mocap))}")
    seq = render_validation_sequence(to_camera(trials[trial].load()), get_shape(shape), db.fps, n_frames=frames)
    subject = {n: t.subject for n, t in trials.items()}
    held_out = db.without_motions(m for m in db.motions if subject.get(m) == subject[trial])
    settings = TrackerSettings()
    tracker = Tracker(held_out, seq.bodies["deformable"], settings)
    rng = np.random.default_rng(seed)
    out = {"flat": [], "partitioned": [], "stages": None}

    def error(state, t):
        if state is None:                  # nothing at full resolution scored yet
            return float("nan")
        return float(np.mean(np.abs(wrap_deg(state[:N_JOINT_ANGLES] - seq.truth[t, :N_JOINT_ANGLES]))))

    def inspect(t, obj, x0, _estimate):
        cov = tracker._proposal_cov(obj.dynamics)
        for name in ("flat", "partitioned"):
            rec = _Recorder(obj)
            if name == "flat":
                r = annealed_search(rec, x0, cov, rng, n_particles=FLAT_PARTICLES, n_layers=FLAT_LAYERS,
                                    extra=x0[None])
                stages = ["flat"] * len(rec.rows)
            else:
                layers: list = []
                r = tracker.partitioned(rec, x0, cov, rng, record=layers)
                stages = (["proposal"] + [lr.stage for lr in layers]
                          + ["refine"] * (len(rec.rows) - 1 - len(layers)))
                out["stages"] = stages
            out[name].append({"frame": t, "evaluations": [n for n, _, _ in rec.rows],
                              "energy": [e for _, e, _ in rec.rows],
                              "error_deg": [error(s, t) for _, _, s in rec.rows],
                              "betas": [float(b) for b in r.betas], "stages": stages})

    tracker.track(seq.masks, seq.truth[:2], inspect=inspect)
    return out


def _medians(rows, key):
    n = min(len(r[key]) for r in rows)
    a = np.array([r[key][:n] for r in rows], float)
    a[~np.isfinite(a)] = np.nan                # layers before the first full-resolution one
    with np.errstate(all="ignore"):
        return np.nanmedian(a, axis=0) if np.isfinite(a).any() else np.full(n, np.nan)


def plot_search_layers(res: dict, path: str) -> None:
    """Median best energy, best-state error and β per layer of both searches (one PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    colours = {"proposal": "0.5", "trunk": "tab:blue", "legs": "tab:green", "arms": "tab:orange",
               "refine": "tab:red"}
    for name, style in (("flat", "k--"), ("partitioned", "-")):
        rows = res[name]
        ev, en, er = (_medians(rows, k) for k in ("evaluations", "energy", "error_deg"))
        rel = en
        if name == "flat":
            axes[0].plot(ev, rel, style, marker="o", label="flat (16 DOF at once)")
            axes[1].plot(ev, er, style, marker="o", label="flat")
            axes[2].plot(np.arange(1, len(rows[0]["betas"]) + 1), np.median([r["betas"] for r in rows], 0),
                         style, marker="o", label="flat")
        else:
            stages = rows[0]["stages"][:len(ev)]
            axes[0].plot(ev, rel, "0.3", lw=1)
            axes[1].plot(ev, er, "0.3", lw=1)
            for st in dict.fromkeys(stages):
                m = np.array([s == st for s in stages])
                axes[0].plot(ev[m], rel[m], "o", color=colours.get(st, "k"), label=f"partitioned: {st}")
                axes[1].plot(ev[m], er[m], "o", color=colours.get(st, "k"), label=st)
            nb = min(len(r["betas"]) for r in rows)
            axes[2].plot(np.arange(1, nb + 1), np.median([r["betas"][:nb] for r in rows], 0), "o-",
                         color="tab:green", label="partitioned")
    axes[0].set(xlabel="particles scored", ylabel="best full-resolution energy so far (median)", yscale="log")
    axes[1].set(xlabel="particles scored", ylabel="joint angle error of best state (°, median)")
    axes[2].set(xlabel="layer", ylabel="β (median)", yscale="log")
    axes[0].legend(fontsize=7)
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.search_layers", description=__doc__.splitlines()[0])
    ap.add_argument("--mocap", nargs="+", required=True)
    ap.add_argument("--db", required=True, help="database built from --mocap at the case's rate")
    ap.add_argument("--case", default="35_01:f_average", metavar="TRIAL:SHAPE")
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--out", help="PNG of the layers")
    ap.add_argument("--json", help="the per-frame, per-layer figures")
    a = ap.parse_args(argv)
    try:
        res = run_search_layers(a.mocap, a.db, a.case, a.frames)
    except PftrackError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for name in ("flat", "partitioned"):
        rows = res[name]
        print(f"{name:12s} evaluations {int(_medians(rows, 'evaluations')[-1])}, "
              f"error of the best state {np.median([r['error_deg'][-1] for r in rows]):.2f}° (median over frames), "
              f"final energy {np.median([r['energy'][-1] for r in rows]):.1f}")
    if a.out:
        plot_search_layers(res, a.out)
    if a.json:
        from ..fileio import write_text_atomic
        write_text_atomic(a.json, json.dumps(res, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
