"""Where motions come from: mocap folders or the embedded gait model, as side-camera Motion3D."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from .errors import PftrackError
from .motion3d import Motion3D
from .sideview import to_camera


def motions_from_folders(folders: Sequence[str | Path], exclude: Sequence[str] = ()) -> list[Motion3D]:
    """Read every trial of the given mocap folders and put it in the side camera's frame.

    A folder with a ``trials.csv`` lists its trials (and their frame rates);
    otherwise every AMC (at 120 fps, CMU's rate, with the ASF beside it) and
    every BVH (with its own frame time) under the folder is read. Trials named
    in ``exclude`` are left out (e.g. the trial a test will track).
    """
    from .mocap.load import find_trials, load_motion

    motions = []
    for folder in folders:
        folder = Path(folder)
        if not folder.is_dir():
            raise PftrackError(f"mocap folder not found: {folder}")
        trials = find_trials(folder)
        if not trials:
            raise PftrackError(f"no .amc or .bvh trials found under {folder}")
        for t in trials:
            if t.trial in exclude:
                continue
            m = load_motion(t.amc, asf=t.asf, fps=t.fps)
            m.name = t.trial
            m.meta["motion_kind"] = t.motion
            motions.append(to_camera(m))
    unknown = sorted(set(exclude) - {m.name for m in motions} - _names(folders))
    if unknown:
        raise PftrackError(f"--exclude names no trial of these folders: {', '.join(unknown)}")
    if not motions:
        raise PftrackError("every trial was excluded: the database would be empty")
    return motions


def _names(folders) -> set[str]:
    from .mocap.load import find_trials

    return {t.trial for f in folders for t in find_trials(Path(f))}


def default_motions(n_walks: int, seconds: float, fps: float, seed: int = 0) -> list[Motion3D]:
    """Walks sampled from the embedded gait model (side-camera frame), named ``gait_000`` ...

    Parameters
    ----------
    n_walks : int
        Number of independent walks (each its own speed and style).
    seconds : float
        Duration of each walk.
    fps : float
        Frame rate of the samples.
    seed : int
        Seed of the ``numpy.random.Generator`` that draws them.
    """
    from .gait.model import load_default_gait_model
    from .gait.sample import sample_walk

    if n_walks < 1 or seconds <= 0:
        raise PftrackError("the default database needs at least one walk of positive duration")
    model = load_default_gait_model()
    rng = np.random.default_rng(seed)
    n_frames = max(int(round(seconds * fps)), 3)
    out = []
    for k in range(n_walks):
        m = sample_walk(model, n_frames, fps, rng)
        m.name = f"gait_{k:03d}"
        m.meta["source"] = f"embedded gait model, seed {seed}, walk {k}"
        out.append(m)
    return out
