"""Local region retrieval benchmark: milliseconds per query on a database file.

``python -m pftrack.bench.retrieval DB.npz [--queries N] [--region N] [--stages] [--json]``

With ``--stages``, each per-frame local-model call is also timed on its own, in a loop over the
same sequence (median of ``--repeats`` rounds): the blocked feature-distance kernel and, for
comparison on the same arrays, the row-by-row kernel on 1 and 2 threads; the chunk query; the
distinct-pose distances; the region; the static prior and the AR(2) fit on that region.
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


def run_stage_benchmark(db: MotionDatabase, repeats: int = 20, region: int = DEFAULT_REGION_SIZE,
                        seed: int = 0) -> dict:
    """Median ms of each per-frame local-model call, each timed alone in a loop (``repeats`` rounds).

    The calls are the tracker's (``Tracker._nearest``'s distinct-pose region, its prior and AR(2)
    settings) on one database sequence's frame ``k``; ``features_rows_1t`` / ``_2t`` time the
    row-by-row feature kernel that the blocked one replaced, on 1 and 2 numba threads.
    """
    import numba

    from ..local.dynamics import fit_ar2, region_clips
    from ..local.prior import fit_static_prior

    index = RetrievalIndex.build(db)
    rng = np.random.default_rng(seed)
    seq = db.sequences[int(rng.integers(len(db.sequences)))]
    k = index.k
    cache = FrameDistanceCache(index)
    for t in range(k):
        cache.set_feature(t, db.features[seq.start + t])
        cache.set_pose(t, db.angles[seq.start + t])
    cache.set_feature(k, db.features[seq.start + k])
    row = seq.start + k
    feature, pose = db.features[row].astype(np.float64), db.angles[row].astype(np.float64)
    starts = np.array([s.start for s in db.sequences], np.int64)[db.seq]
    lens = np.array([s.n_frames for s in db.sequences], np.int64)[db.seq]
    angles = db.angles.astype(np.float64)
    d = cache.query(k, pose)
    rows = nearest(d, region)
    threads = numba.get_num_threads()

    def rows_kernel(n):
        def run():
            numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
            try:
                index.feature_frame_distance2_rows(feature)
            finally:
                numba.set_num_threads(threads)
        return run

    calls = {
        "features_blocked": lambda: index.feature_frame_distance2(feature),
        "features_rows_1t": rows_kernel(1),
        "features_rows_2t": rows_kernel(2),
        "query": lambda: cache.query(k, pose),
        "pose_distances": lambda: index.distinct_pose_distance(pose),
        "nearest_900": lambda: nearest(d, 15 * region),
        "prior": lambda: fit_static_prior(angles[rows, :10], min_std=3.0),
        "ar2_fit": lambda: fit_ar2(region_clips(angles, starts, lens, rows), noise_min_std=2.0),
    }
    times = {name: [] for name in calls}
    for fn in calls.values():
        fn()  # compile / warm up
    for _ in range(repeats):
        for name, fn in calls.items():  # interleaved, so every call sees the same minutes
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {"rows": len(db), "distinct_poses": len(index.cos), "chunk_k": k, "repeats": repeats,
            "ms_median": {n: 1e3 * float(np.median(v)) for n, v in times.items()}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.retrieval", description=__doc__.splitlines()[0])
    ap.add_argument("db")
    ap.add_argument("--queries", type=int, default=60)
    ap.add_argument("--region", type=int, default=DEFAULT_REGION_SIZE)
    ap.add_argument("--stages", action="store_true", help="also time each local-model call alone, in a loop")
    ap.add_argument("--repeats", type=int, default=20, help="rounds of --stages")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    db = MotionDatabase.load(a.db)
    r = run_retrieval_benchmark(db, a.queries, a.region)
    if a.stages:
        r["stages"] = run_stage_benchmark(db, a.repeats, a.region)
    if a.json:
        print(json.dumps(r, indent=2))
        return 0
    print(f"retrieval: {r['rows']} rows at {r['fps']:g} fps, k={r['chunk_k']}, N={r['region']}: "
          f"{r['ms_per_query_median']:.1f} ms/query median, {r['ms_per_query_p90']:.1f} ms p90 "
          f"(index build {r['index_build_s']:.2f} s)")
    if a.stages:
        st = r["stages"]
        print(f"each call alone, median of {st['repeats']} interleaved rounds ({st['distinct_poses']} distinct "
              f"poses), ms:")
        for name, v in st["ms_median"].items():
            print(f"  {name:18s} {v:8.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
