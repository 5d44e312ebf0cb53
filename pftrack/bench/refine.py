"""apf with a local polish of its best particle, against plain apf and the optimizer, on an experiment's sequences.

``python -m pftrack.bench.refine --results exp30/results.json --db DB30.npz [--sequences 6]
[--refine-evals 100] [--models deformable cardboard]``

Re-tracks the first N validation sequences of a ``pftrack experiment`` run
(the same renders, database without the trial, seed and settings) with
``TrackerSettings(method="apf", refine_evals=E)`` under local dynamics, and
pairs the result with the run's stored ``apf`` and ``optimizer`` numbers for
the same sequences (Wilcoxon signed-rank, bootstrap CI, as ``pftrack compare``).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

import numpy as np


def run_refine_benchmark(results_path: str, db_path: str, n_sequences: int = 6, refine_evals: int = 100,
                         models=("deformable", "cardboard")) -> dict:
    from ..database import MotionDatabase
    from ..evaluation import protocol, stats
    from ..track.tracker import TrackerSettings

    res = protocol.load_results(results_path)
    cfg = res["config"]
    db = MotionDatabase.load(db_path)
    base = TrackerSettings(**cfg["tracker_settings"])
    out: dict = {"results": results_path, "refine_evals": refine_evals, "models": {}}
    for model in models:
        code = dict((b, a) for a, b in protocol.MODELS)[model]
        rows = []
        for seq in res["sequences"][:n_sequences]:
            task = dict(mocap=cfg["mocap"], fps=cfg["fps"], frames=cfg["frames"], height_px=cfg["height_px"],
                        trial=seq["trial"], shape=seq["shape"])
            rendered = protocol._sequence(task)
            r = protocol._track_one(db.without_motion(seq["trial"]), rendered,
                                    replace(base, method="apf", refine_evals=refine_evals), cfg["seed"], model)
            rows.append({"sequence": seq["name"], "apf+refine": r["jae_deg"], "s_per_frame": r["s_per_frame"],
                         "apf": seq["results"][f"LD+{code}/apf"]["jae_deg"],
                         "optimizer": seq["results"][f"LD+{code}/optimizer"]["jae_deg"]})
        a = np.array([x["apf+refine"] for x in rows])
        rng = np.random.default_rng(cfg["seed"])
        cmp = {other: stats.paired_comparison(a, np.array([x[other] for x in rows]), rng, "apf+refine", other,
                                              "jae_deg")
               for other in ("apf", "optimizer")}
        out["models"][model] = {"rows": rows, "mean": {k: float(np.mean([x[k] for x in rows]))
                                                        for k in ("apf+refine", "apf", "optimizer")},
                                "s_per_frame_mean": float(np.mean([x["s_per_frame"] for x in rows])),
                                "comparisons": cmp}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.refine", description=__doc__.splitlines()[0])
    ap.add_argument("--results", required=True, help="results.json of `pftrack experiment`")
    ap.add_argument("--db", required=True, help="the run's database (same fps and shapes)")
    ap.add_argument("--sequences", type=int, default=6)
    ap.add_argument("--refine-evals", type=int, default=100)
    ap.add_argument("--models", nargs="+", default=["deformable", "cardboard"], choices=["deformable", "cardboard"])
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    r = run_refine_benchmark(a.results, a.db, a.sequences, a.refine_evals, tuple(a.models))
    if a.json:
        print(json.dumps(r, indent=2, default=float))
        return 0
    for model, m in r["models"].items():
        print(f"{model} (LD), {len(m['rows'])} sequences, apf + {a.refine_evals} Powell evaluations: "
              + ", ".join(f"{k} {v:.2f} deg" for k, v in m["mean"].items())
              + f"; apf+refine {m['s_per_frame_mean']:.3f} s/frame")
        for other, c in m["comparisons"].items():
            w, lo, hi = c["wilcoxon"], *c["ci95"]
            print(f"  apf+refine - {other}: mean {c['mean_diff']:+.2f} deg, 95% CI [{lo:+.2f}, {hi:+.2f}], "
                  f"{w['test']} p = {w['p']:.3g} (n={w['n']}), wins {c['wins']['a']}/{c['wins']['b']}/"
                  f"{c['wins']['ties']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
