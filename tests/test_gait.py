"""The embedded generative gait model: phase detection, fitting, JSON, sampling, plausibility."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pftrack.errors import PftrackError
from pftrack.gait.fit import fit_fourier, fit_gait_model, trial_channels, walk_statistics
from pftrack.gait.model import (CHANNELS, GaitModel, default_model_path, fourier_basis,
                                load_default_gait_model)
from pftrack.gait.phase import detect_cycles, phase_from_starts, upward_crossings
from pftrack.gait.sample import sample_walk
from pftrack.motion3d import RENDER_JOINT_INDEX as J, Motion3D, segment_lengths
from pftrack.pose import forward_kinematics

CMU = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"
C = {c: i for i, c in enumerate(CHANNELS)}
K_TRUE = 3
N_COEF = 2 * K_TRUE + 1

# ---------------------------------------------------------------- synthetic walks from known curves

_A0 = {"torso": 4.0, "head": 2.0, "l_thigh": 5.0, "l_shin": -12.0, "l_upper_arm": 1.0,
       "l_forearm": 15.0, "v_l_hip": 8.0, "v_l_shoulder": -6.0, "l_foot": 95.0, "l_hand": 12.0,
       "root_height_cm": 93.0, "root_surge_cm": 0.0}
_PAIRS = (("l_thigh", "r_thigh"), ("l_shin", "r_shin"), ("l_upper_arm", "r_upper_arm"),
          ("l_forearm", "r_forearm"), ("v_l_hip", "v_r_hip"), ("v_l_shoulder", "v_r_shoulder"),
          ("l_foot", "r_foot"), ("l_hand", "r_hand"))


def _true_coefficients(speed: float, seed: int = 3) -> np.ndarray:
    """(C, 2K+1) known coefficients; right limbs are the left half a cycle later.

    The left thigh's only odd harmonic is sin(2 pi phi), so l_thigh - r_thigh is a
    pure sine crossing zero upwards at phi = 0: the fit's phase origin.
    """
    g = np.random.default_rng(seed)
    th = np.zeros((len(CHANNELS), N_COEF))
    for name, a0 in _A0.items():
        th[C[name], 0] = a0
        th[C[name], 1:] = g.normal(0.0, 3.0, N_COEF - 1) / np.repeat(np.arange(1, K_TRUE + 1), 2)
    th[C["l_thigh"], 1:] = [0.0, 20.0, 2.0, -1.5, 0.0, 0.0]
    th[C["root_surge_cm"], 1:] *= 0.3
    th[C["torso"], 1:] *= 0.3
    # Speed dependence: bigger thigh swing and knee flexion when faster.
    th[C["l_thigh"], 2] += 10.0 * (speed - 1.3)
    th[C["l_shin"], 1] += 8.0 * (speed - 1.3)
    sign = np.ones(N_COEF)
    sign[1:] = np.repeat((-1.0) ** np.arange(1, K_TRUE + 1), 2)  # shift by half a cycle
    for left, right in _PAIRS:
        th[C[right]] = th[C[left]] * sign
    return th


def _synthetic_motion(speed: float, cadence: float, fps: float, n: int, phase0: float,
                      name: str) -> Motion3D:
    """Camera-frame Motion3D whose channels follow ``_true_coefficients`` exactly.

    Built with the 2D forward kinematics and fixed lateral offsets only, so it
    does not share code with the sampler it checks the fitter against.
    """
    t = np.arange(n) / fps
    vals = fourier_basis(phase0 + cadence * t, K_TRUE) @ _true_coefficients(speed).T
    lengths = np.array([0.5, 0.25, 0.42, 0.42, 0.42, 0.42, 0.3, 0.27, 0.3, 0.27,
                        0.08, 0.08, 0.05, 0.05])
    root = np.stack([speed * t + vals[:, C["root_surge_cm"]] / 100, np.zeros(n)], 1)
    j2 = forward_kinematics(vals[:, :14], root, lengths)
    P = np.zeros((n, 19, 3))
    P[:, :15, 0] = j2[..., 0]
    P[:, :15, 1] = -j2[..., 1] + vals[:, C["root_height_cm"], None] / 100
    for child, parent, ch, L in (("l_toe", "l_ankle", "l_foot", 0.15),
                                 ("r_toe", "r_ankle", "r_foot", 0.15),
                                 ("l_hand", "l_wrist", "l_hand", 0.08),
                                 ("r_hand", "r_wrist", "r_hand", 0.08)):
        a = np.deg2rad(vals[:, C[ch]])
        P[:, J[child], 0] = P[:, J[parent], 0] + L * np.sin(a)
        P[:, J[child], 1] = P[:, J[parent], 1] - L * np.cos(a)
    for name_j, i in J.items():
        if name_j[:2] in ("l_", "r_"):
            arm = any(p in name_j for p in ("shoulder", "elbow", "wrist", "hand"))
            P[:, i, 2] = (1 if name_j[0] == "r" else -1) * (0.17 if arm else 0.09)
    return Motion3D(P, fps=fps, name=name)


@pytest.fixture(scope="module")
def synthetic_trials():
    speeds = [1.0, 1.15, 1.3, 1.45, 1.6, 1.25]
    fpss = [30.0, 120.0, 30.0, 60.0, 30.0, 120.0]
    out = []
    for i, (s, f) in enumerate(zip(speeds, fpss)):
        cad = 0.55 + 0.3 * s  # known linear cadence law
        out.append(_synthetic_motion(s, cad, f, int(3.2 * f), 0.1 + 0.13 * i, f"syn{i}"))
    return out


# ---------------------------------------------------------------- phase detection

def test_upward_crossings_of_a_sinusoid_are_the_known_cycle_starts():
    fps, f, off = 30.0, 0.93, 0.21  # cycles/s, start phase in cycles
    t = np.arange(200) / fps
    s = np.sin(2 * np.pi * (f * t + off)) + 0.02 * np.sin(2 * np.pi * 11 * t)
    got = upward_crossings(s, fps)
    want = (np.arange(1, 10) - off) / f
    want = want[want < t[-1]]
    assert len(got) == len(want)
    np.testing.assert_allclose(got, want, atol=0.1 / fps)


def test_hysteresis_ignores_jitter_around_zero():
    fps = 100.0
    t = np.arange(400) / fps
    s = np.sin(2 * np.pi * t)
    s[np.abs(s) < 0.05] += 0.04 * np.sign(np.sin(2 * np.pi * 40 * t[np.abs(s) < 0.05]))
    assert len(upward_crossings(s, fps)) == 3  # t = 1, 2, 3 s only


def test_phase_is_linear_within_cycles_and_extrapolated_outside():
    starts = np.array([0.5, 1.5, 2.7])
    ph = phase_from_starts([0.0, 0.5, 1.0, 1.5, 2.1, 2.7, 3.3], starts)
    np.testing.assert_allclose(ph, [-0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5])


def test_detect_cycles_rejects_less_than_a_cycle():
    t = np.arange(20) / 30.0
    with pytest.raises(PftrackError, match="full cycle"):
        detect_cycles(20 * np.sin(2 * np.pi * t), -20 * np.sin(2 * np.pi * t), 30.0)


def test_cycles_of_a_synthetic_walk(synthetic_trials):
    m = synthetic_trials[0]
    tc = trial_channels(m)
    cad = 0.55 + 0.3 * 1.0
    assert tc.cycles.cadence == pytest.approx(cad, rel=1e-3)
    # phase0 = 0.1: the first upward crossing of l_thigh - r_thigh is at (1 - 0.1)/cadence.
    assert tc.cycles.starts[0] == pytest.approx(0.9 / cad, abs=0.05 / m.fps)
    assert tc.speed == pytest.approx(1.0, rel=1e-3)


# ---------------------------------------------------------------- fitting

def test_fourier_fit_recovers_coefficients():
    g = np.random.default_rng(0)
    coef = g.normal(size=(3, 9))
    ph = g.random(300)
    y = fourier_basis(ph, 4) @ coef.T
    np.testing.assert_allclose(fit_fourier(ph, y, 4), coef, atol=1e-9)


def test_fit_recovers_known_coefficients_speed_law_and_cadence(synthetic_trials):
    model = fit_gait_model(synthetic_trials, n_harmonics=K_TRUE, n_components=2)
    s_ref = model.speed_ref
    assert s_ref == pytest.approx(np.mean([1.0, 1.15, 1.3, 1.45, 1.6, 1.25]))
    want_mean = _true_coefficients(s_ref)
    want_slope = _true_coefficients(s_ref + 1.0) - want_mean
    np.testing.assert_allclose(model.mean, want_mean, atol=0.05)
    np.testing.assert_allclose(model.speed_slope, want_slope, atol=0.2)
    assert model.cadence_slope == pytest.approx(0.3, abs=1e-3)
    assert model.cadence_intercept == pytest.approx(0.55, abs=1e-3)
    # Nothing varies beyond the speed law: the components carry (almost) nothing.
    assert np.abs(model.components).max() < 0.05
    np.testing.assert_allclose(model.hip_half_width, 0.09)
    np.testing.assert_allclose(model.shoulder_half_width, 0.17)


def test_fit_chooses_few_harmonics_for_a_low_order_truth(synthetic_trials):
    model = fit_gait_model(synthetic_trials, n_components=1)
    assert model.n_harmonics == K_TRUE


def test_fit_needs_three_trials(synthetic_trials):
    with pytest.raises(PftrackError, match="at least 3"):
        fit_gait_model(synthetic_trials[:2])


def test_sampling_then_fitting_round_trip(synthetic_trials):
    """A noise-free model's samples refit to the same mean curves (sampler and
    fitter agree on phase, units, signs and the lateral lift)."""
    model = fit_gait_model(synthetic_trials, n_harmonics=K_TRUE, n_components=1)
    model.noise_std[:] = 0.0
    model.components[:] = 0.0
    model.cadence_std = 0.0
    model.cadence_residuals[:] = 0.0
    g = np.random.default_rng(5)
    walks = [sample_walk(model, 200, 50.0, g, speed=s) for s in (1.1, 1.3, 1.5)]
    refit = fit_gait_model(walks, n_harmonics=K_TRUE, n_components=1)
    # The lift keeps limb angles exactly; the shoulders (neck->shoulder kept at
    # its 3D length) move slightly, so the virtual angles get a looser bound.
    loose = [C[c] for c in ("v_l_shoulder", "v_r_shoulder", "root_height_cm")]
    tight = [i for i in range(len(CHANNELS)) if i not in loose]
    want = model.coefficients(refit.speed_ref)
    np.testing.assert_allclose(refit.mean[tight], want[tight], atol=0.05)
    np.testing.assert_allclose(refit.mean[loose, 1:], want[loose, 1:], atol=1.5)
    assert refit.cadence(1.3) == pytest.approx(model.cadence(1.3), rel=1e-3)


# ---------------------------------------------------------------- JSON

def test_json_round_trip_and_version_check(synthetic_trials, tmp_path):
    model = fit_gait_model(synthetic_trials, n_harmonics=K_TRUE, n_components=2)
    p = tmp_path / "m.json"
    model.save(p)
    back = GaitModel.load(p)
    np.testing.assert_allclose(back.mean, model.mean, atol=0.005)
    np.testing.assert_allclose(back.segment_lengths, model.segment_lengths, atol=5e-5)
    d = json.loads(p.read_text())
    d["version"] = 999
    p.write_text(json.dumps(d))
    with pytest.raises(PftrackError, match="version"):
        GaitModel.load(p)
    p.write_text("{not json")
    with pytest.raises(PftrackError, match="JSON"):
        GaitModel.load(p)


def test_shipped_model_loads_and_is_small():
    res = default_model_path()
    assert res.is_file(), "pftrack/data/gait_model.json is missing"
    size = len(res.read_bytes())
    assert size < 20_000, f"shipped gait model is {size} bytes"
    model = load_default_gait_model()
    assert model.channels == CHANNELS
    assert 3 <= model.n_harmonics <= 8
    assert model.n_components >= 1
    assert 0.9 <= model.speed_mean <= 1.7


# ---------------------------------------------------------------- sampling

@pytest.fixture(scope="module")
def shipped():
    return load_default_gait_model()


def test_same_seed_same_walk_different_seed_different(shipped):
    a = sample_walk(shipped, 90, 30.0, np.random.default_rng(11))
    b = sample_walk(shipped, 90, 30.0, np.random.default_rng(11))
    c = sample_walk(shipped, 90, 30.0, np.random.default_rng(12))
    np.testing.assert_array_equal(a.positions, b.positions)
    assert np.abs(a.positions - c.positions).max() > 1e-3


def test_sampling_does_not_touch_the_global_rng(shipped):
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    sample_walk(shipped, 30, 30.0, np.random.default_rng(1))
    np.testing.assert_array_equal(np.random.get_state()[1], before)


def test_sample_geometry(shipped):
    m = sample_walk(shipped, 240, 60.0, np.random.default_rng(2), speed=1.3)
    assert m.positions.shape == (240, 19, 3)
    L = segment_lengths(m)
    np.testing.assert_allclose(L, np.broadcast_to(shipped.segment_lengths, L.shape), rtol=1e-9)
    # Camera frame: right side towards the camera, floor at Y = 0, walking toward +x.
    assert np.all(m.joint("r_hip")[:, 2] > 0) and np.all(m.joint("l_hip")[:, 2] < 0)
    assert np.all(m.joint("r_shoulder")[:, 2] > 0) and np.all(m.joint("l_shoulder")[:, 2] < 0)
    feet = m.positions[:, [J["l_ankle"], J["r_ankle"], J["l_toe"], J["r_toe"]], 1]
    assert feet.min() == pytest.approx(0.0, abs=1e-12)
    root = m.joint("root")
    assert root[0, 0] == 0.0
    speed = (root[-1, 0] - root[0, 0]) / (239 / 60.0)
    assert speed == pytest.approx(1.3, abs=0.1)
    assert m.meta["frame"] == "side_camera"


def test_sample_rejects_bad_arguments(shipped):
    g = np.random.default_rng(0)
    with pytest.raises(PftrackError):
        sample_walk(shipped, 0, 30.0, g)
    with pytest.raises(PftrackError):
        sample_walk(shipped, 10, 30.0, g, speed=5.0)
    with pytest.raises(PftrackError):
        sample_walk(shipped, 10, 30.0, np.random.RandomState(0))


# ---------------------------------------------------------------- plausibility

@pytest.fixture(scope="module")
def real_stats():
    if not CMU.is_dir():
        pytest.skip(f"CMU walking trials not found at {CMU}")
    try:
        from pftrack.gait.fit import load_camera_trials
        motions = load_camera_trials(CMU)
    except ImportError as e:
        pytest.skip(f"mocap loader not available: {e}")
    return [walk_statistics(m) for m in motions]


@pytest.fixture(scope="module")
def sample_stats(shipped):
    g = np.random.default_rng(2024)
    return [walk_statistics(sample_walk(shipped, 150, 30.0, g)) for _ in range(30)]


def test_samples_are_plausible_against_real_trials(real_stats, sample_stats):
    real = {k: np.array([s[k] for s in real_stats]) for k in real_stats[0]}
    samp = {k: np.array([s[k] for s in sample_stats]) for k in sample_stats[0]}
    lo, hi = real["cadence"].min(), real["cadence"].max()
    assert np.all((samp["cadence"] > lo - 0.08) & (samp["cadence"] < hi + 0.08)), samp["cadence"]
    assert np.all((samp["speed"] > 0.9) & (samp["speed"] < 1.7)), samp["speed"]
    assert np.all((samp["knee_peak"] > 55) & (samp["knee_peak"] < 80)), samp["knee_peak"]
    # Hip (thigh) swing comparable to the trials': means within 15 %.
    assert samp["thigh_range"].mean() == pytest.approx(real["thigh_range"].mean(), rel=0.15)
    assert np.all(samp["thigh_range"] > 0.75 * real["thigh_range"].min())
    assert np.all(samp["thigh_corr"] < -0.5), samp["thigh_corr"]
    assert np.all(np.abs(samp["foot_alternations_per_cycle"] - 1.0) < 0.3)


def test_real_trials_pass_the_same_checks(real_stats):
    """The plausibility checks are about walking, not about the model: real walks pass them."""
    real = {k: np.array([s[k] for s in real_stats]) for k in real_stats[0]}
    assert np.all((real["speed"] > 0.9) & (real["speed"] < 1.7))
    assert np.all((real["knee_peak"] > 55) & (real["knee_peak"] < 80)), real["knee_peak"]
    assert np.all(real["thigh_corr"] < -0.5)
    assert np.all(np.abs(real["foot_alternations_per_cycle"] - 1.0) < 0.5)
