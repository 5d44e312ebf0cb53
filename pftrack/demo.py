"""``pftrack demo``: track a held-out walk from the embedded gait model, with nothing but the package.

A walk is sampled from the shipped gait model (with a seed of its own, so it
is none of the database's walks), rendered with a body shape that is not among
the database's 15 (an honest held-out case), written to ``frames/`` with its
truth, and tracked with the default annealed particle search against a
database sampled from the same gait model, through the same job as
``pftrack track`` (:func:`pftrack.api.track_folder` on the written frames,
database and body model) and scored as ``pftrack evaluate`` does. Until
automatic initialisation lands, the track starts, as in the paper, from the
true poses of the first two frames (``truth.csv``).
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
    from .api import evaluate_files, track_folder
    from .body.build import build_from_part_masks
    from .body.model import save_model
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
    result = render_sequence(walk, shape, height_px=height_px, parts=True)
    write_render(out, result, source=f"embedded gait model, seed {seed}")
    body = build_from_part_masks({p: m[0] for p, m in result.part_masks.items()},
                                 result.joints2d[0, :15],
                                 source={"type": "render", "path": str(out), "frame": 0})
    save_model(body, out / "body.json")
    t1 = time.perf_counter()
    db = build_database(default_motions(20, 4.0, fps, seed=seed), default_shapes(), fps=fps, jobs=2)
    db.meta.update(source="embedded gait model", seed=seed)
    db.save(out / "database.npz")
    t2 = time.perf_counter()
    run = track_folder(out / "frames", out / "database.npz", out / "body.json", out,
                       init_path=out / "truth.csv", seed=seed, fps=fps, argv=["pftrack", "demo"])
    t3 = time.perf_counter()
    ev = evaluate_files(out / "poses.csv", out / "truth.csv")
    jae = ev["joint_angle_error_after_init_deg"]
    vae = ev["virtual_angle_error_after_init_deg"]
    report = {"frames": int(n_frames), "fps": fps, "shape": shape.name,
              "joint_angle_error_deg": round(jae, 3), "virtual_angle_error_deg": round(vae, 3),
              "frames_tracked_per_second": round(n_frames / run["seconds"]["tracking"], 2),
              "status": run["frames_per_status"],
              "database_frames": len(db), "database_sequences": len(db.sequences),
              "seconds": {"render": round(t1 - t0, 2), "database": round(t2 - t1, 2),
                          "tracking": round(t3 - t2, 2)},
              "initialisation": "true poses of frames 0 and 1",
              "outputs": ["frames/", "truth.csv", "meta.json", "body.json", "database.npz",
                          "poses.csv", "run.json", "report.json"]}
    write_text_atomic(out / "report.json", json.dumps(report, indent=2) + "\n")
    return report
