"""Build a motion database from a mocap folder with the Python API, save it, and describe what it holds.

What it shows: ``pftrack.sources.motions_from_folders`` reads every trial of a folder (a ``trials.csv``
listing, or the AMC+ASF and BVH files under it) in the side camera's frame.
``pftrack.database.build_database`` renders every motion with every body shape at the target frame rate. The
result is the paper's D = {(x_i, s_i)}: 14 side-view angles and a 150-bin silhouette feature per row. It is
saved as one ``.npz`` (docs/formats.md) and read back with ``MotionDatabase.load``. ``--default`` samples the
walks from the embedded gait model instead, for a machine without mocap. The command line does the same with
``pftrack db build``.

Run::

    python examples/build_database.py --mocap ../shared/data/cmu/07 --fps 30 --shapes 2 --out db07.npz
    python examples/build_database.py --mocap ../shared/data/cmu --fps 30 --exclude 35_10 --out cmu30.npz
    python examples/build_database.py --default --walks 4 --fps 30 --shapes 2 --out default30.npz
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from pftrack.database import MotionDatabase, build_database
from pftrack.errors import PftrackError
from pftrack.render.shapes import default_shapes
from pftrack.sources import default_motions, motions_from_folders


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--mocap", metavar="DIR", help="mocap folder (trials.csv, or AMC+ASF / BVH files)")
    src.add_argument("--default", action="store_true", help="walks sampled from the embedded gait model")
    p.add_argument("--fps", type=float, default=30.0, help="target frame rate (default 30)")
    p.add_argument("--shapes", type=int, default=15, help="the first N of the 15 default body shapes (default 15)")
    p.add_argument("--exclude", nargs="+", default=[], metavar="TRIAL", help="trials to leave out")
    p.add_argument("--walks", type=int, default=4, help="--default: number of walks (default 4)")
    p.add_argument("--seconds", type=float, default=3.0, help="--default: seconds per walk (default 3)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--out", required=True, metavar="DB.npz", help="output database file")
    a = p.parse_args(argv)
    if not 1 <= a.shapes <= 15:
        p.error("--shapes must be between 1 and 15")
    try:
        t0 = time.perf_counter()
        motions = (default_motions(a.walks, a.seconds, a.fps, seed=0) if a.default
                   else motions_from_folders([a.mocap], exclude=a.exclude))
        shapes = default_shapes()[:a.shapes]
        db = build_database(motions, shapes, fps=a.fps, jobs=a.jobs)
        db.meta.update(source="embedded gait model" if a.default else str(a.mocap))
        db.save(a.out)
        seconds = time.perf_counter() - t0
        db = MotionDatabase.load(a.out)           # what a tracker will read
    except PftrackError as e:
        print(f"build_database: error: {e}", file=sys.stderr)
        return 2
    size_mb = Path(a.out).stat().st_size / 1e6
    print(f"wrote {a.out} ({size_mb:.1f} MB) in {seconds:.1f} s: {len(db)} rows, {len(db.sequences)} sequences "
          f"= {len(db.motions)} motions x {len(shapes)} shapes, at {db.fps:g} fps")
    print(f"{'motion':<16}{'frames':>7}  source")
    for name in db.motions:
        s = next(q for q in db.sequences if q.motion == name)
        print(f"{name:<16}{s.n_frames:>7}  {s.source}")
    thigh = db.angles[:, 4]                      # r_thigh, the near leg
    print(f"r_thigh range {np.percentile(thigh, 2):.1f} .. {np.percentile(thigh, 98):.1f} deg (2nd-98th pct); "
          f"features in [{db.features.min():.2f}, {db.features.max():.2f}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
