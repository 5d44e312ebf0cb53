"""Local region retrieval benchmark: milliseconds per query on a database file.

``python -m pftrack.bench.retrieval DB.npz [--queries N] [--region N] [--json]``
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from ..database import MotionDatabase
from ..local.retrieval import DEFAULT_REGION_SIZE, FrameDistanceCache, RetrievalIndex, nearest


def run_retrieval_benchmark(db: MotionDatabase, queries: int = 60, region: int = DEFAULT_REGION_SIZE,
                            seed: int = 0) -> dict:
    """Time a tracker's per-frame retrieval work on ``db``: one new silhouette feature, one
    new estimate, the chunk query and the N nearest; queries walk along a database sequence."""
    t0 = time.perf_counter()
    index = RetrievalIndex.build(db)
    t_build = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    seq = db.sequences[int(rng.integers(len(db.sequences)))]
    cache = FrameDistanceCache(index)
    times = []
    for t in range(min(queries, seq.n_frames)):
        row = seq.start + t
        s = time.perf_counter()
        cache.set_feature(t, db.features[row])
        d = cache.query(t, db.angles[row])
        nearest(d, region)
        cache.set_pose(t, db.angles[row])
        times.append(time.perf_counter() - s)
    steady = times[index.k:] or times
    return {"rows": len(db), "fps": db.fps, "chunk_k": index.k, "region": region,
            "index_build_s": t_build, "queries": len(times),
            "ms_per_query_median": 1e3 * float(np.median(steady)),
            "ms_per_query_p90": 1e3 * float(np.percentile(steady, 90))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.retrieval", description=__doc__.splitlines()[0])
    ap.add_argument("db")
    ap.add_argument("--queries", type=int, default=60)
    ap.add_argument("--region", type=int, default=DEFAULT_REGION_SIZE)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    r = run_retrieval_benchmark(MotionDatabase.load(a.db), a.queries, a.region)
    if a.json:
        print(json.dumps(r, indent=2))
    else:
        print(f"retrieval: {r['rows']} rows at {r['fps']:g} fps, k={r['chunk_k']}, N={r['region']}: "
              f"{r['ms_per_query_median']:.1f} ms/query median, {r['ms_per_query_p90']:.1f} ms p90 "
              f"(index build {r['index_build_s']:.2f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
