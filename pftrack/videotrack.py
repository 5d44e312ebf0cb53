"""Compatibility names: the video job is now the package :mod:`pftrack.video`, one module per stage.

Kept so that ``from pftrack.videotrack import ...`` goes on working; new code imports
from the stage modules (``docs/video_tracking.md`` has the module map).
"""

from .video.batch import Interrupted, is_atomic_temp, remove_stale_temps, track_inputs
from .video.body import BODY_WALK_SEED, default_body
from .video.labels import MAX_LABEL_COORD, load_init, read_labels_json
from .video.motiondb import DEFAULT_DB, default_database
from .video.normalise import DIRECTION_FRAMES, mirror_joints, mirror_states, silhouette_height, walking_direction
from .video.options import DEFAULT_FPS, INIT_FRAMES, MODEL_KINDS, TrackOptions, is_done, job_key
from .video.outputs import plot_angles, write_poses_json
from .video.overlay import draw_skeleton, model_contours
from .video.pipeline import track_input
from .video.record import run_log

__all__ = ["BODY_WALK_SEED", "DEFAULT_DB", "DEFAULT_FPS", "DIRECTION_FRAMES", "INIT_FRAMES", "Interrupted",
           "MAX_LABEL_COORD", "MODEL_KINDS", "TrackOptions", "default_body", "default_database", "draw_skeleton",
           "is_atomic_temp", "is_done", "job_key", "load_init", "mirror_joints", "mirror_states", "model_contours",
           "plot_angles", "read_labels_json", "remove_stale_temps", "run_log", "silhouette_height",
           "track_input", "track_inputs", "walking_direction", "write_poses_json"]
