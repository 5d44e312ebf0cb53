"""``pftrack demo``: track a held-out walk from the embedded gait model, with nothing but the package.

A walk is sampled from the shipped gait model (with a seed of its own, so it is
none of the database's walks) and rendered with a body shape that is not among
the database's 15 (an honest held-out case) into ``DIR/frames/``, its true poses
into ``DIR/truth.csv``. The frames are then tracked by exactly the job of
``pftrack track DIR/frames --subject-in-database --out DIR``
(:func:`pftrack.video.batch.track_inputs` with its defaults: automatic
initialisation, the default body model fitted to the silhouette, the embedded
default database cached in ``DIR/.cache``), which writes the outputs of
``pftrack track``; the track is scored against ``truth.csv`` as ``pftrack
evaluate`` does, into ``DIR/report.json``. ``--subject-in-database`` because the
walk comes from the gait model the embedded database's walks are sampled from:
the database holds walks of the same "person", and the static prior's floors are
chosen for that case (docs/tracking.md, "The static prior's floors"); a user's
video is of someone the database has never seen, and ``pftrack track`` defaults
to the wider floors for that.

Automatic initialisation cannot tell the subject's left from its right in a
binary side-view silhouette (the swapped pose draws the same silhouette), so the
report also gives the error against the truth with left and right swapped; the
smaller of the two is the error up to that labelling.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .fileio import read_json, write_text_atomic


def run_demo(out_dir: str | Path, n_frames: int = 90, seed: int = 0, fps: float = 30.0,
             height_px: float = 200.0, warn=None) -> dict:
    """Render a held-out walk, track it as ``pftrack track`` does and score it against the truth.

    Parameters
    ----------
    out_dir : output folder (``frames/``, ``truth.csv``, the outputs of ``pftrack track``,
        ``report.json``)
    n_frames : frames to render
    seed : seed of the rendered walk and of the tracker
    fps : frame rate of the walk (the default database is built at this rate)
    height_px : standing height of the rendered person in pixels
    warn : called with warnings of the track (e.g. the database being built)

    Returns
    -------
    dict
        The report, also written to ``out_dir/report.json``.

    Raises
    ------
    pftrack.errors.PftrackError
        The track failed (its reason as ``pftrack track`` gives it).
    """
    from .api import evaluate_files
    from .errors import PftrackError
    from .gait.model import load_default_gait_model
    from .gait.sample import sample_walk
    from .outputs import write_render
    from .render.renderer import render_sequence
    from .render.shapes import holdout_shape
    from .track.tracker import prior_floor_settings
    from .video import TrackOptions, track_inputs

    out = Path(out_dir)
    t0 = time.perf_counter()
    # The demo walk and the database walks come from different seeds: no shared sample.
    walk = sample_walk(load_default_gait_model(), n_frames, fps, np.random.default_rng([seed, 1]))
    walk.name = "demo_walk"
    shape = holdout_shape()
    write_render(out, render_sequence(walk, shape, height_px=height_px),
                 source=f"embedded gait model, seed {seed}")
    t1 = time.perf_counter()
    # The walk is drawn from the embedded database's own gait model: the prior of a database
    # that holds the person (module docstring).
    opts = TrackOptions(fps=fps, seed=seed, force=True, settings=prior_floor_settings(True),
                        argv=["demo", "--out", str(out), "--frames", str(n_frames), "--seed", str(seed)])
    summary = track_inputs([out / "frames"], out, opts, warn=warn)
    entry = summary["inputs"][0]
    if entry["status"] != "done":
        raise PftrackError(entry.get("reason", "the demo track failed"))
    t2 = time.perf_counter()
    run = read_json(out / "run.json")
    ev = evaluate_files(out / "poses.csv", out / "truth.csv")
    # The exchanged-truth error per frame is part of the evaluation (DESIGN.md "Left/right labels").
    swapped = float(np.nanmean([f["joint_exchanged_deg"] for f in ev["per_frame"]
                                if f["joint_exchanged_deg"] is not None]))
    jae = ev["joint_angle_error_deg"]
    report = {"frames": int(n_frames), "fps": fps, "shape": shape.name, "seed": int(seed),
              "joint_angle_error_deg": round(jae, 3),
              "joint_angle_error_after_init_deg": round(ev["joint_angle_error_after_init_deg"], 3),
              "joint_angle_error_left_right_swapped_deg": round(swapped, 3),
              "joint_angle_error_up_to_left_right_deg": round(ev["joint_angle_error_relabelled_deg"], 3),
              "frames_exchanged": round(ev["frames_exchanged"], 3),
              "left_right": "as the truth" if jae <= swapped else "swapped",
              "virtual_angle_error_deg": round(ev["virtual_angle_error_deg"], 3),
              "frames_until_failure": ev["frames_until_failure"],
              "frames_tracked_per_second": round(n_frames / run["seconds"]["tracking"], 2),
              "prior_floors": "subject in database (the walk is sampled from the embedded database's gait model)",
              "status": run["frames_per_status"],
              "initialisation": run["initialisation"],
              "database": run["database"],
              "seconds": {"render": round(t1 - t0, 2), "track": round(t2 - t1, 2),
                          "track_setup": run["seconds"]["setup"], "tracking": run["seconds"]["tracking"],
                          "total": round(time.perf_counter() - t0, 2)},
              "outputs": ["frames/", "truth.csv", "meta.json"] + run["outputs"] + ["summary.json",
                                                                                  "report.json"]}
    write_text_atomic(out / "report.json", json.dumps(report, indent=2) + "\n")
    return report
