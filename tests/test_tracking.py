"""The trackers on a held-out rendered walk: accuracy, local vs global dynamics, seeds, the optimizer.

The sequence is a walk sampled from the embedded gait model with its own seed
(not one of the database's walks) rendered with the held-out body shape (not
one of the database's shapes), tracked from its true first two frames.

Measured with the defaults of 2026-12-19 (weights 30, 1, 0.3; partitioned search, 150 particles, 2 layers
per stage), 30 frames at 30 fps, database 6 walks x 3 shapes, mean joint angle error over all 30 frames, walks
[1, 1] / [2, 2] / [3, 3]: apf local seed 0: 2.08 / 1.65 / 2.72 deg, seed 1: 1.58 / 1.53 / 2.60; apf global:
1.40 / 1.59 / 2.62; the flat search (300 particles x 5 layers): 2.28 / 2.40 / 2.31 (script of the session,
the same calls as below). Earlier (2026-12-14, flat search): optimizer (6 frames, 150 evaluations) 0.9 deg.
The bounds below are about twice those figures.

Seeds 0-4, walk [1, 1] (the case below), 2026-12-22: the default of 50 particles x 1 layer per stage gives
1.45 / 3.33 / 1.45 / 1.61 / 1.53 deg, the earlier 150 x 2 gives 2.08 / 1.58 / 1.70 / 1.54 / 3.36: at either
budget one seed in five drifts to about 3.3 deg on this six-walk database, so two seeds can differ by 1.9 deg
(walks [2, 2] and [3, 3]: ranges 0.07-0.16 and 0.80-0.85 deg at both budgets; script of the session, the
calls of ``track`` below). SEED_SPREAD_DEG was 1.5, met by seeds 0 and 1 of the earlier budget by chance.
"""

import numpy as np
import pytest
from conftest import gait_model_case

from pftrack.evaluation.metrics import per_frame_joint_error
from pftrack.track.tracker import Tracker, TrackerSettings

FPS = 30.0
N_FRAMES = 30
APF_BOUND_DEG = 5.0          # measured 1.4-2.7
LOCAL_VS_GLOBAL_MARGIN = 1.0  # measured local - global: +0.68, +0.06, +0.10 deg on three walks
SEED_SPREAD_DEG = 2.5         # measured over seeds 0-4: ranges 1.88 / 1.82 deg (see above)
OPTIMIZER_FRAMES = 6
OPTIMIZER_BOUND_DEG = 3.0     # measured 0.9


@pytest.fixture(scope="module")
def case():
    return gait_model_case(N_FRAMES, FPS, [1, 1])


def track(case, n_frames=N_FRAMES, seed=0, **settings):
    db, seq = case
    tracker = Tracker(db, seq.bodies["deformable"], TrackerSettings(**settings), seed=seed)
    result = tracker.track(iter(seq.masks[:n_frames]), seq.truth[:2])
    return result, per_frame_joint_error(result.states, seq.truth[:n_frames])


@pytest.fixture(scope="module")
def apf_local(case):
    return track(case, seed=0)


@pytest.fixture(scope="module")
def apf_global(case):
    return track(case, seed=0, dynamics="global")


def test_apf_default_settings_track_the_held_out_walk(case, apf_local):
    r, err = apf_local
    assert r.states.shape == (N_FRAMES, 16) and np.isfinite(r.states).all()
    # Never lost: every frame searched and kept. A "relabel" run is allowed: with two compass starts
    # (2026-12-25) seed 0 exchanged the legs at frame 17 and the track-level decision undid it, which
    # the error bounds below check (as labelled, against the truth).
    assert set(r.status) <= {"ok", "relabel"} and r.status[:2] == ["ok", "ok"], r.status
    np.testing.assert_array_equal(r.states[:2], case[1].truth[:2])      # the given frames
    assert np.isfinite(r.energy[2:]).all() and np.isfinite(r.spread).all()
    assert (r.spread[2:, :10] > 0).all()
    assert len(r.seconds) == N_FRAMES and (r.seconds > 0).all()
    assert err.mean() < APF_BOUND_DEG, err.round(2)
    assert err[2:].mean() < APF_BOUND_DEG
    assert err.max() < 3 * APF_BOUND_DEG                                # no lost stretch


def test_local_dynamics_not_worse_than_global(apf_local, apf_global):
    _, e_local = apf_local
    r_global, e_global = apf_global
    assert r_global.settings["dynamics"] == "global"
    assert e_global.mean() < APF_BOUND_DEG
    assert e_local.mean() <= e_global.mean() + LOCAL_VS_GLOBAL_MARGIN


def test_same_seed_gives_identical_states(case, apf_local):
    # Frame t depends only on frames <= t and the Generator's stream: a shorter run with the same
    # seed must reproduce the longer run's first frames exactly.
    r, _ = apf_local
    again, _ = track(case, n_frames=12, seed=0)
    np.testing.assert_array_equal(again.states, r.states[:12])
    np.testing.assert_array_equal(again.spread, r.spread[:12])
    np.testing.assert_array_equal(again.energy, r.energy[:12])


def test_different_seed_different_but_equally_good(case, apf_local):
    r0, e0 = apf_local
    r1, e1 = track(case, seed=1)
    assert not np.array_equal(r0.states[2:], r1.states[2:])
    assert e1.mean() < APF_BOUND_DEG
    assert abs(e1.mean() - e0.mean()) < SEED_SPREAD_DEG


def test_optimizer_gives_a_finite_accurate_track(case):
    r, err = track(case, n_frames=OPTIMIZER_FRAMES, method="optimizer", max_evals=150)
    assert r.states.shape == (OPTIMIZER_FRAMES, 16) and np.isfinite(r.states).all()
    assert np.isfinite(r.energy[2:]).all() and np.isnan(r.spread[2:]).all()
    assert r.settings["method"] == "optimizer"
    assert err.mean() < OPTIMIZER_BOUND_DEG, err.round(2)


def test_apf_polish_never_raises_the_frame_energy():
    """refine_evals polishes the best particle with Powell from it: with the same draws, never worse."""
    from conftest import synthetic_track_case

    db, seq = synthetic_track_case(12, 30.0)
    body = seq.bodies["deformable"]
    runs = {e: Tracker(db, body, TrackerSettings(particles=60, layers=3, refine_evals=e), seed=4)
            .track(seq.masks[:3], seq.truth[:2]) for e in (0, 80)}
    assert runs[80].energy[2] <= runs[0].energy[2] + 1e-9
    assert runs[80].energy[2] < runs[0].energy[2] - 1e-6   # and on this frame it does improve
