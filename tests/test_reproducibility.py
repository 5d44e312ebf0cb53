"""Same inputs and seed -> byte-identical poses.csv, across runs and numba thread counts.

The likelihood kernel's own 1-vs-2-thread identity is tested in
``tests/test_likelihood.py::test_one_and_two_threads_bit_identical``; here the
whole tracker (retrieval, local models, search, likelihood) is run on a short
rendered synthetic walk, with both search methods. ``--jobs 1`` vs ``--jobs 2`` and
a Dask cluster are compared in ``tests/test_batch.py``.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from pftrack.posesio import format_poses_csv
from pftrack.track.tracker import Tracker, TrackerSettings

from conftest import synthetic_track_case

FPS = 30.0
N_FRAMES = 12


@pytest.fixture(scope="module")
def setup():
    # Training walks differ from the tracked one in speed, cadence and phase.
    return synthetic_track_case(N_FRAMES, FPS, shapes=("m_average", "f_average"), height_px=120.0)


def _track_csv(setup, method: str, seed: int = 3) -> str:
    db, seq = setup
    settings = TrackerSettings(method=method, particles=60, layers=3, region_size=20, max_evals=150)
    tracker = Tracker(db, seq.bodies["deformable"], settings, seed=seed)
    result = tracker.track(seq.masks, seq.truth[:2])
    return format_poses_csv(result.to_table(FPS))


def _threads(n: int):
    if n > numba.config.NUMBA_NUM_THREADS:
        pytest.skip(f"numba has only {numba.config.NUMBA_NUM_THREADS} thread(s) here")
    numba.set_num_threads(n)


@pytest.mark.parametrize("method", ["apf", "optimizer"])
def test_tracker_poses_csv_identical_across_runs_and_threads(setup, method):
    before = numba.get_num_threads()
    try:
        _threads(2)
        first = _track_csv(setup, method)
        again = _track_csv(setup, method)
        _threads(1)
        one_thread = _track_csv(setup, method)
    finally:
        numba.set_num_threads(before)
    assert first == again, "two runs with the same seed differ"
    assert first == one_thread, "1 and 2 numba threads give different poses.csv"
    # A real track: one row per frame, every angle known.
    lines = first.splitlines()
    assert len(lines) == N_FRAMES + 1
    header = lines[0].split(",")
    angle_cols = [header.index(c) for c in header if c.endswith("_deg") and "_std_" not in c]
    assert all(ln.split(",")[i] != "" for ln in lines[1:] for i in angle_cols)


def test_seed_changes_the_apf_track(setup):
    """The seed is used (a constant output would pass the identity test trivially)."""
    assert _track_csv(setup, "apf", seed=3) != _track_csv(setup, "apf", seed=4)


def test_tracker_does_not_read_the_global_numpy_rng(setup):
    """Reseeding or drawing from NumPy's global RNG between runs changes nothing."""
    np.random.seed(1)
    a = _track_csv(setup, "apf")
    np.random.seed(2)
    np.random.random(1000)
    b = _track_csv(setup, "apf")
    assert a == b
