"""``pftrack demo``: a held-out walk from the embedded gait model, rendered, and the default database.

Until the trackers land this demo produces their inputs: frames of a walk
sampled from the shipped gait model, rendered with a body shape that is not
among the database's shapes (an honest held-out case), the true poses, and
the embedded motion database the walk will be tracked against.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .fileio import write_text_atomic


def run_demo(out_dir: str | Path, n_frames: int = 90, seed: int = 0, fps: float = 30.0,
             height_px: float = 200.0) -> dict:
    """Run the demo and return its report (also written to ``out_dir/report.json``)."""
    from .database import build_database
    from .gait.model import load_default_gait_model
    from .gait.sample import sample_walk
    from .outputs import write_render
    from .render.renderer import render_sequence
    from .render.shapes import default_shapes, holdout_shape
    from .sources import default_motions

    out = Path(out_dir)
    t0 = time.perf_counter()
    # The demo walk and the database walks come from different seeds: no shared sample.
    rng = np.random.default_rng([seed, 1])
    walk = sample_walk(load_default_gait_model(), n_frames, fps, rng)
    walk.name = "demo_walk"
    shape = holdout_shape()
    result = render_sequence(walk, shape, height_px=height_px)
    write_render(out, result, source=f"embedded gait model, seed {seed}")
    t1 = time.perf_counter()
    db = build_database(default_motions(20, 4.0, fps, seed=seed), default_shapes(), fps=fps, jobs=2)
    db.meta.update(source="embedded gait model", seed=seed)
    db.save(out / "database.npz")
    t2 = time.perf_counter()
    report = {"frames": int(n_frames), "fps": fps, "shape": shape.name,
              "database_frames": len(db), "database_sequences": len(db.sequences),
              "seconds_render": round(t1 - t0, 3), "seconds_database": round(t2 - t1, 3),
              "tracking": "not yet available in this version: frames/ and truth.csv are its input",
              "outputs": ["frames/", "truth.csv", "meta.json", "database.npz"]}
    write_text_atomic(out / "report.json", json.dumps(report, indent=2) + "\n")
    return report
