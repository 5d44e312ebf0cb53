"""The job of ``pftrack track INPUT... --out OUT_DIR``: frames folders and videos to poses, as stages.

Module map (each stage a module; :func:`pipeline.track_input` strings them together
for one input, :func:`batch.track_inputs` runs a batch)::

    options      TrackOptions, job_key, is_done            the run's settings; "already done?"
    source       open_input, frame_rate                    frames folder or video; its rate
    silhouettes  input_silhouettes -> Silhouettes          --masks, or segmentation; person check
    kind         input_kind -> InputKind                   a video, or aligned gait silhouettes
    normalise    orientation -> Orientation                walking direction from the centroid, mirroring
    body         load_body, input_body, default_body       --body, or a generic model fitted
    motiondb     load_database, database_at                --db at the input's rate, or the default
    labels       read_labels_json, load_init               --init FILE (labels JSON, poses.csv)
    initialise   init_path_for, given_start, automatic_start  the poses of frames 0 and 1
    direction    orient_and_start, energy_direction        the direction (by energy when aligned), the start
    track        run_tracker, poses_table                  the tracker; poses back in input pixels
    record       track_record, inputs_record, run_log      the fields of run.json
    outputs      write_outputs, write_poses_json, ...      poses files, angles.png, gait report
    overlay      draw_skeleton, model_contours, ...        overlay/ PNGs or overlay.mp4
    pipeline     track_input                               one input through the stages
    batch        track_inputs, Interrupted                 every input; summary.json

Stages import only earlier ones and the rest of pftrack (never :mod:`pftrack.api`,
which imports this package).
"""

from .batch import Interrupted, track_inputs
from .options import TrackOptions
from .pipeline import track_input

__all__ = ["Interrupted", "TrackOptions", "track_input", "track_inputs"]
