"""The frame rate from the gait period: a known period, the true poses of a walk at known rates, no period."""

import numpy as np
import pytest

from pftrack.pose import BONE_INDEX, N_BONES
from pftrack.video.rate import STRIDE_S, rate_from_gait, stride_frames


def thighs(period_frames, n, noise=0.0, seed=0):
    t = np.arange(n)
    a = np.zeros((n, N_BONES))
    phase = 2 * np.pi * t / period_frames
    a[:, BONE_INDEX["l_thigh"]] = 25 * np.sin(phase) + 5 * np.sin(2 * phase)
    a[:, BONE_INDEX["r_thigh"]] = 25 * np.sin(phase + np.pi) + 5 * np.sin(2 * phase + 2 * np.pi)
    a += np.random.default_rng(seed).normal(0, noise, a.shape)
    return a


@pytest.mark.parametrize("period", [17.3, 33.9, 68.0, 135.6])
def test_a_known_stride_period_is_found_to_a_fraction_of_a_frame(period):
    n = int(3.2 * period)
    assert stride_frames(thighs(period, n)) == pytest.approx(period, rel=0.02)
    assert stride_frames(thighs(period, n, noise=3.0)) == pytest.approx(period, rel=0.04)


def test_the_rate_is_the_period_over_the_assumed_stride_time_with_its_range():
    r = rate_from_gait(thighs(60.0, 200))
    assert r["fps"] == pytest.approx(60.0 / STRIDE_S, rel=0.02)
    lo, hi = r["fps_range"]
    assert lo < r["fps"] < hi


def test_no_period_gives_none():
    assert stride_frames(np.zeros((100, N_BONES))) is None
    assert stride_frames(thighs(80.0, 90)) is None          # not 1.5 strides long
    a = thighs(30.0, 100)
    a[:] = np.nan
    assert rate_from_gait(a) is None


def test_gaps_are_bridged():
    a = thighs(30.0, 120)
    a[40:44] = np.nan                                     # lost frames, no estimate there
    assert stride_frames(a) == pytest.approx(30.0, rel=0.03)


def test_the_true_poses_of_a_cmu_walk_give_its_rate(cmu_dir):
    # 35_10 is one of the trials the stride time came from: this checks the mechanics at several rates;
    # the held-out subject's error is measured by the module's command (docs/video_tracking.md).
    from pftrack.mocap.load import find_trials
    from pftrack.sideview import resample_side, side_motion, to_camera

    trial = {t.trial: t for t in find_trials(cmu_dir)}["35_10"]
    side = side_motion(to_camera(trial.load()))
    for fps in (25.0, 30.0, 60.0):
        r = rate_from_gait(resample_side(side, fps).angles)
        lo, hi = r["fps_range"]
        assert lo <= fps <= hi, (fps, r)


def test_aligned_silhouettes_of_unknown_rate_get_the_gait_rate_hint(tmp_path):
    """End to end: the tracked stride in frames is the walk's own (its generator's cadence), said and recorded."""
    import json
    import subprocess
    import sys

    import cv2

    from pftrack.gait.model import load_default_gait_model
    from pftrack.gait.sample import sample_walk
    from pftrack.render.renderer import render_sequence
    from pftrack.render.shapes import holdout_shape
    from pftrack.synthetic import align_silhouettes

    fps = 30.0
    walk = sample_walk(load_default_gait_model(), 60, fps, np.random.default_rng([7, 1]))
    masks = align_silhouettes(render_sequence(walk, holdout_shape(), height_px=200).masks, 64)
    (tmp_path / "al").mkdir()
    for k, m in enumerate(masks):
        assert cv2.imwrite(str(tmp_path / "al" / f"{k:04d}.png"), m * 255)
    r = subprocess.run([sys.executable, "-m", "pftrack", "track", tmp_path / "al", "--out", tmp_path / "out",
                        "--particles", "40", "--layers", "1", "--input-kind", "aligned"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    run = json.loads((tmp_path / "out" / "run.json").read_text())
    hint = run["fps_from_gait"]
    true_stride = fps / walk.meta["cadence_hz"]
    assert hint["stride_frames"] == pytest.approx(true_stride, rel=0.06), (hint, true_stride)
    assert "track again with --fps" in r.stderr
