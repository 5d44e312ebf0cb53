"""The coarse likelihood level (region down-sampled by 2) and the region set-up, against references."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from scipy import stats

from pftrack.bench.likelihood import walking_particles
from pftrack.errors import PftrackError
from pftrack.likelihood import (SilhouetteLikelihood, coarse_mask, make_roi, rasterize, roi_coverage)
from pftrack.likelihood.reference import reference_area_cover, reference_energy


def _block_half(mask):
    """Independent 2x down-sampling of a 0/1 mask: pad to even, mean of 2x2 blocks >= 1/2."""
    h, w = mask.shape
    p = np.zeros((h + h % 2, w + w % 2))
    p[:h, :w] = mask != 0
    return (p.reshape(p.shape[0] // 2, 2, p.shape[1] // 2, 2).mean(axis=(1, 3)) >= 0.5).astype(np.uint8)


def _reference_coarse_energy(coarse_obs, polys_one):
    """Eq. (13) on the half grid the slow way (SciPy EDT), times 4, with vertices u / 2 - 1/4."""
    return 4.0 * reference_energy(coarse_obs, np.asarray(polys_one) * 0.5 - 0.25, raster="pftrack")


@pytest.fixture(scope="module", params=[(120, 70), (120, 71), (121, 64)])
def scene(request):
    shape = request.param
    rng = np.random.default_rng(sum(shape))
    ref, polys = walking_particles(rng, 60, shape, spread=0.6)
    return shape, ref, polys


def test_coarse_energy_equals_scipy_reference_on_the_half_grid(scene):
    shape, ref, polys = scene
    obs = rasterize(ref, shape)
    lik = SilhouetteLikelihood(obs)
    cobs = _block_half(obs)
    assert np.array_equal(lik.coarse.observed, cobs)
    assert lik.coarse.shape == (-(-shape[0] // 2), -(-shape[1] // 2))
    got = lik.score(polys, level=1)
    want = np.array([_reference_coarse_energy(cobs, p) for p in polys])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    # Level 0 is untouched by the level machinery.
    want0 = np.array([reference_energy(obs, p, raster="pftrack") for p in polys])
    np.testing.assert_allclose(lik.score(polys), want0, rtol=1e-12, atol=1e-12)


def test_coarse_energy_is_on_the_fine_scale(scene):
    shape, ref, polys = scene
    lik = SilhouetteLikelihood(rasterize(ref, shape))
    fine, coarse = lik.score(polys), lik.score(polys, level=1)
    # Not a bound the method promises, a sanity check that the factor 4 is there:
    # without it the ratio would be about 1/4.
    assert 0.7 < np.median(coarse / fine) < 1.4


def test_coarse_and_fine_rank_poses_near_a_true_pose_alike():
    rng = np.random.default_rng(11)
    shape = (120, 70)
    ref, polys = walking_particles(rng, 400, shape, spread=0.3)
    lik = SilhouetteLikelihood(rasterize(ref, shape))
    rho = stats.spearmanr(lik.score(polys), lik.score(polys, level=1))[0]
    assert rho > 0.9


def test_coarse_observation_from_frame_coverage_is_make_roi_at_half_scale():
    # The block mean of the region coverage is the coverage of the half grid
    # itself: compare with the dense overlap matrices laid directly on the frame
    # at twice the step.
    rng = np.random.default_rng(5)
    for _ in range(6):
        frame = np.zeros((300, 260), np.uint8)
        h, w = rng.integers(60, 240), rng.integers(30, 120)
        y0, x0 = rng.integers(5, 300 - h - 5), rng.integers(5, 260 - w - 5)
        blob = rng.random((h // 6 + 1, w // 6 + 1)) < 0.6
        frame[y0:y0 + h, x0:x0 + w] = np.kron(blob, np.ones((6, 6)))[:h, :w]
        frame[y0, x0] = frame[y0 + h - 1, x0 + w - 1] = 1
        roi, cover = roi_coverage(frame)
        lik = SilhouetteLikelihood.from_frame_mask(frame)
        step = 1.0 / roi.scale
        top, left = roi.offset[1] - 0.5 * step, roi.offset[0] - 0.5 * step
        hc, wc = lik.coarse.shape
        direct = reference_area_cover(frame, top, left, 2 * step, (hc, wc))
        # Past an odd edge the half grid reaches half a cell beyond the region, where
        # the coarse mask counts nothing: the 10 % margin keeps the frame's foreground away.
        want = (direct >= 0.5 - 1e-9).astype(np.uint8)
        assert np.array_equal(coarse_mask(lik.observed, cover), lik.coarse.observed)
        assert np.array_equal(lik.coarse.observed, want)


def test_levels_share_the_invalid_energy_and_validate():
    shape = (120, 70)
    ref, polys = walking_particles(np.random.default_rng(2), 8, shape)
    lik = SilhouetteLikelihood(rasterize(ref, shape))
    bad = polys.copy()
    bad[0, 0, 0, 0] = np.nan
    bad[1] += 1e7  # beyond COORD_LIMIT in level-0 pixels
    bad[2] += 500.0  # outside the region
    for level in (0, 1):
        e = lik.score(bad, level=level)
        assert np.all(e[:3] == lik.invalid_energy)
        assert np.all(e[3:] < lik.invalid_energy)
    with pytest.raises(ValueError, match="level"):
        lik.score(polys, level=2)
    assert lik.score_one(polys[3], level=1) == lik.score(polys[3:4], level=1)[0]


def test_coarse_level_bit_identical_on_one_and_two_threads():
    shape = (120, 70)
    ref, polys = walking_particles(np.random.default_rng(4), 300, shape)
    lik = SilhouetteLikelihood(rasterize(ref, shape))
    n = numba.config.NUMBA_NUM_THREADS
    try:
        numba.set_num_threads(1)
        one = lik.score(polys, level=1)
        numba.set_num_threads(min(2, n))
        two = lik.score(polys, level=1)
    finally:
        numba.set_num_threads(n)
    assert np.array_equal(one, two)
    # Interleaving the levels leaves no state behind.
    lik.score(polys[::-1])
    assert np.array_equal(lik.score(polys, level=1), one)


def test_coarse_level_of_a_vanishing_silhouette_is_a_project_error():
    obs = np.zeros((20, 20), np.uint8)
    obs[np.arange(2, 18, 2), np.arange(2, 18, 2)] = 1  # isolated pixels: each 2x2 block a quarter covered
    lik = SilhouetteLikelihood(obs)
    with pytest.raises(PftrackError, match="half resolution"):
        lik.score(np.zeros((1, 1, 4, 2)), level=1)


# -- region set-up ------------------------------------------------------------------------------

def _frames(rng, n):
    for k in range(n):
        H, W = rng.integers(60, 500, 2)
        frame = np.zeros((H, W), np.uint8)
        h, w = rng.integers(4, H - 2), rng.integers(2, W - 2)
        y0, x0 = rng.integers(0, H - h + 1), rng.integers(0, W - w + 1)
        frame[y0:y0 + h, x0:x0 + w] = rng.random((h, w)) < rng.choice([0.3, 0.7, 0.97])
        frame[y0, x0] = 1
        yield frame


def test_roi_coverage_equals_the_dense_overlap_matrices():
    rng = np.random.default_rng(9)
    for frame in _frames(rng, 40):
        height = float(rng.choice([100, 100, 37.5, 180, 64]))
        margin = float(rng.choice([0.1, 0.0, 0.35]))
        roi, cover = roi_coverage(frame, height, margin)
        step = 1.0 / roi.scale
        top, left = roi.offset[1] - 0.5 * step, roi.offset[0] - 0.5 * step
        want = reference_area_cover(frame, top, left, step, roi.shape)
        np.testing.assert_allclose(cover, want, rtol=0, atol=1e-12)
        assert np.array_equal(make_roi(frame, height, margin)[1], (want >= 0.5 - 1e-9).astype(np.uint8))


def test_roi_accepts_any_mask_dtype_and_layout_alike():
    rng = np.random.default_rng(1)
    frame = next(_frames(rng, 1))
    roi, m = make_roi(frame)
    for variant in (frame.astype(bool), frame * 255, frame.astype(np.float32), np.asfortranarray(frame),
                    frame.astype(np.int64) * -3):
        r2, m2 = make_roi(variant)
        assert r2 == roi and np.array_equal(m2, m)
    padded = np.zeros((frame.shape[0], frame.shape[1] * 2), np.uint8)
    padded[:, ::2] = frame
    r3, m3 = make_roi(padded[:, ::2])  # a strided view
    assert r3 == roi and np.array_equal(m3, m)


def test_pose_scorer_levels_on_a_rendered_walk():
    from pftrack.body.score import PoseScorer
    from pftrack.evaluation.sequences import render_validation_sequence
    from pftrack.gait.model import load_default_gait_model
    from pftrack.gait.sample import sample_walk
    from pftrack.render.shapes import holdout_shape

    walk = sample_walk(load_default_gait_model(), 3, 30.0, np.random.default_rng(5))
    seq = render_validation_sequence(walk, holdout_shape(), 30.0, height_px=200)
    body = seq.bodies["deformable"]
    rng = np.random.default_rng(0)
    sc = PoseScorer(seq.masks[2], body)
    states = seq.truth[2] + rng.normal(0, 1, (200, 16)) * np.r_[np.full(14, 5.0), 2.0, 2.0]
    states[0, 3] = np.nan
    coarse = sc.score(states, level=1)
    assert coarse[0] == sc.invalid_energy
    polys = sc.polygons_roi(states[1:])
    np.testing.assert_array_equal(coarse[1:], sc.likelihood.score(polys, level=1))
    cobs = sc.likelihood.coarse.observed
    want = np.array([_reference_coarse_energy(cobs, p) for p in polys[:20]])
    np.testing.assert_allclose(coarse[1:21], want, rtol=1e-12, atol=1e-12)
    assert stats.spearmanr(coarse[1:], sc.score(states[1:]))[0] > 0.9


# -- the two row passes of the model DT (16-bit window-pruned brute force, envelope) -------------

@pytest.mark.parametrize("shape", [(121, 136), (200, 120), (60, 35)])
def test_both_row_passes_match_scipy(shape):
    # (121, 136) is the largest region of its height on the 16-bit path
    # ((H-1)^2 + (W-1)^2 = 32625 <= 32767): distances near the limit must not
    # overflow; (200, 120) takes the envelope; (60, 35) is a coarse region.
    from pftrack.likelihood._edt import SQ16_MAX
    from pftrack.likelihood.reference import reference_distance_transform

    h, w = shape
    small = (h - 1) ** 2 + (w - 1) ** 2 <= SQ16_MAX
    assert small == (shape != (200, 120))
    rng = np.random.default_rng(h * w)
    ref, polys = walking_particles(rng, 40, shape, spread=1.0)
    # Also models squeezed into a corner: the farthest pixels are the opposite corner.
    corner = np.array([[[0.0, 0.0], [3.0, 0.0], [3.0, 3.0], [0.0, 3.0]]])
    lik = SilhouetteLikelihood(rasterize(ref, shape))
    want = [reference_energy(lik.observed, p, raster="pftrack") for p in polys]
    np.testing.assert_allclose(lik.score(polys), want, rtol=1e-12, atol=1e-12)
    corners = np.stack([corner, corner + [w - 4.0, h - 4.0]])
    want = [reference_energy(lik.observed, p, raster="pftrack") for p in corners]
    np.testing.assert_allclose(lik.score(corners), want, rtol=1e-12, atol=1e-12)
    from pftrack.likelihood import distance_transform
    for m in (rasterize(polys[0], shape), rasterize(corner, shape), rng.random(shape) < 0.01):
        assert np.array_equal(distance_transform(m), reference_distance_transform(m))
