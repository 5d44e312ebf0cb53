"""Shared test fixtures: where the read-only CMU walking data lives."""

from __future__ import annotations

from pathlib import Path

import pytest

# Read-only input beside the project (never copied into it); see ../shared/data/cmu/README.md.
CMU_DIR = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "cmu"


def require_cmu() -> Path:
    """The CMU data folder, or skip the calling test with the reason."""
    if not (CMU_DIR / "trials.csv").is_file():
        pytest.skip(f"CMU mocap data not found at {CMU_DIR.resolve()} (read-only input, not shipped with pftrack)")
    return CMU_DIR


@pytest.fixture(scope="session")
def cmu_dir() -> Path:
    """Path of the CMU ASF/AMC data; skips when absent."""
    return require_cmu()


def synthetic_track_case(n_frames: int, fps: float, shapes=("m_average",), height_px: float = 100.0):
    """(database, sequence): three synthetic training walks and a held-out one (other speed, cadence, phase)."""
    from pftrack.database import build_database
    from pftrack.evaluation.sequences import render_validation_sequence
    from pftrack.render.shapes import get_shape
    from pftrack.sideview import to_camera
    from pftrack.synthetic import synthetic_walk

    train = [to_camera(synthetic_walk(n_frames=60, fps=fps, speed=s, cycle_s=c, phase=p))
             for s, c, p in ((1.1, 1.2, 0.0), (1.4, 1.0, 1.0), (1.25, 1.1, 2.0))]
    for k, m in enumerate(train):
        m.name = f"train{k}"
    db = build_database(train, [get_shape(s) for s in shapes], fps=fps, height_px=80)
    seq = render_validation_sequence(to_camera(synthetic_walk(n_frames=n_frames, fps=fps, speed=1.3, phase=0.5)),
                                     get_shape("m_average"), fps, height_px=height_px)
    return db, seq


def gait_model_case(n_frames: int, fps: float, walk_seed):
    """(database, sequence): 6 embedded-model walks x 3 shapes, and a walk of its own seed with the held-out shape."""
    import numpy as np

    from pftrack.database import build_database
    from pftrack.evaluation.sequences import render_validation_sequence
    from pftrack.gait.model import load_default_gait_model
    from pftrack.gait.sample import sample_walk
    from pftrack.render.shapes import default_shapes, holdout_shape
    from pftrack.sources import default_motions

    db = build_database(default_motions(6, 4.0, fps, seed=0), default_shapes()[:3], fps=fps)
    walk = sample_walk(load_default_gait_model(), n_frames, fps, np.random.default_rng(walk_seed))
    walk.name = "held_out_walk"
    seq = render_validation_sequence(walk, holdout_shape(), fps, height_px=200)
    assert seq.shape not in {s.shape for s in db.sequences} and seq.motion not in db.motions
    return db, seq
