"""Rasteriser, distance transform and E_lik kernels against their references."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from scipy import ndimage

from pftrack.bench.likelihood import chain_contour, walking_particles
from pftrack.errors import PftrackError
from pftrack.likelihood import (SilhouetteLikelihood, canonical_scale, distance_transform, invalid_energy,
                                make_roi, rasterize)
from pftrack.likelihood.reference import (reference_distance_transform, reference_energy,
                                          reference_rasterize)

SHAPE = (120, 70)


def star_polygon(rng, centre, r_min, r_max, k):
    """A random simple polygon: star-shaped about ``centre`` (non-convex when radii vary)."""
    a = np.sort(rng.uniform(0, 2 * np.pi, k))
    r = rng.uniform(r_min, r_max, k)
    return np.stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)], axis=-1)


def convex_polygon(rng, centre, r, k):
    a = np.sort(rng.uniform(0, 2 * np.pi, k))
    return np.stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)], axis=-1)


def dist_to_boundary(points, poly):
    """Distance of each (x, y) point to the closed polyline ``poly``."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    ap = points[:, None, :] - a[None]
    t = np.clip((ap * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0, 1)
    d = ap - t[..., None] * ab
    return np.sqrt((d * d).sum(-1)).min(axis=1)


def inside_even_odd(points, poly):
    """Point-in-polygon by ray casting (independent of the kernel's code)."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = poly[None, :, 0], poly[None, :, 1]
    x1, y1 = np.roll(poly, -1, 0)[None, :, 0], np.roll(poly, -1, 0)[None, :, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = ((y0 <= y) != (y1 <= y)) & (x < x0 + (y - y0) * (x1 - x0) / (y1 - y0))
    return cross.sum(1) % 2 == 1


# -- rasteriser ---------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["convex", "star"])
def test_raster_matches_point_in_polygon_exactly(kind):
    # For simple polygons nonzero = even-odd, and away from ties the pixel-centre
    # rule is plain point-in-polygon, so these must agree on every pixel.
    rng = np.random.default_rng(1)
    h, w = 60, 50
    yy, xx = np.mgrid[0:h, 0:w]
    pts = np.stack([xx.ravel(), yy.ravel()], -1).astype(float)
    for _ in range(20):
        c = rng.uniform(10, 40, 2)
        poly = convex_polygon(rng, c, 15, 40) if kind == "convex" else star_polygon(rng, c, 4, 22, 60)
        got = rasterize(poly, (h, w)).ravel().astype(bool)
        want = inside_even_odd(pts, poly)
        far = dist_to_boundary(pts, poly) > 1e-9  # exact ties are decided by the half-open rule
        assert np.array_equal(got[far], want[far])


@pytest.mark.parametrize("kind", ["convex", "star"])
def test_raster_agrees_with_opencv_except_near_boundary(kind):
    # OpenCV also draws the outline (8-connected line pixels), so it sets
    # pixels whose centre is outside but near the boundary: measured up to
    # 1.28 px at the sharp spikes of star polygons, hence 1.5 px. It rounds
    # each span's ends to whole pixels, so it may also miss a centre less than
    # half a pixel (horizontally) inside: measured up to 0.26 px, bound 0.5 px.
    # Every other pixel must agree.
    rng = np.random.default_rng(2)
    h, w = 60, 50
    yy, xx = np.mgrid[0:h, 0:w]
    pts = np.stack([xx.ravel(), yy.ravel()], -1).astype(float)
    for _ in range(20):
        c = rng.uniform(10, 40, 2)
        poly = convex_polygon(rng, c, 15, 40) if kind == "convex" else star_polygon(rng, c, 4, 22, 60)
        ours = rasterize(poly, (h, w)).ravel()
        cv = reference_rasterize(poly, (h, w)).ravel()
        diff = ours != cv
        near = dist_to_boundary(pts, poly)
        assert np.all(near[diff] <= 1.5)
        assert np.all(near[(ours == 1) & (cv == 0)] <= 0.5)
        assert diff.sum() <= 0.5 * ours.sum()  # informative: a bug that flips the interior fails


def test_raster_half_open_rule_and_union():
    sq = np.array([[2.0, 2.0], [10.0, 2.0], [10.0, 8.0], [2.0, 8.0]])
    m = rasterize(sq, (12, 12))
    want = np.zeros((12, 12), np.uint8)
    want[2:8, 2:10] = 1  # centres on the left/top edges in, right/bottom out
    assert np.array_equal(m, want)
    # Two polygons sharing an edge tile it without gap or overlap; union is OR.
    left = np.array([[2.0, 2.0], [6.0, 2.0], [6.0, 8.0], [2.0, 8.0]])
    right = np.array([[6.0, 2.0], [10.0, 2.0], [10.0, 8.0], [6.0, 8.0]])
    assert np.array_equal(rasterize(np.stack([left, right]), (12, 12)), want)
    assert rasterize(left, (12, 12)).sum() + rasterize(right, (12, 12)).sum() == want.sum()
    # Orientation does not matter (nonzero rule); overlapping parts are OR'ed, not holes.
    assert np.array_equal(rasterize(sq[::-1], (12, 12)), want)
    assert np.array_equal(rasterize(np.stack([sq, sq[::-1]]), (12, 12)), want)


def test_raster_nonzero_fills_double_wound_region():
    # A contour going twice round a square: winding 2, inside under nonzero.
    sq = np.array([[2.0, 2.0], [10.0, 2.0], [10.0, 8.0], [2.0, 8.0]])
    twice = np.concatenate([sq, sq])
    assert np.array_equal(rasterize(twice, (12, 12)), rasterize(sq, (12, 12)))


def test_raster_clips_and_survives_huge_coordinates():
    big = np.array([[-1e5, -1e5], [1e5, -1e5], [1e5, 1e5], [-1e5, 1e5]])
    assert rasterize(big, (5, 7)).all()
    off = np.array([[100.0, 100.0], [120.0, 100.0], [110.0, 120.0]])
    assert not rasterize(off, (5, 7)).any()


def test_raster_input_validation():
    with pytest.raises(ValueError):
        rasterize(np.zeros((3, 3)), (5, 5))
    with pytest.raises(ValueError):
        rasterize(np.zeros((1, 2, 2)), (5, 5))
    with pytest.raises(ValueError):
        rasterize(np.full((4, 2), np.nan), (5, 5))
    with pytest.raises(TypeError):
        rasterize(np.zeros((4, 2), dtype=complex), (5, 5))


# -- distance transform -------------------------------------------------------------------------

def _random_masks(rng, n):
    for _ in range(n):
        h, w = rng.integers(1, 45, 2)
        p = rng.choice([0.002, 0.02, 0.1, 0.5, 0.95])
        m = rng.random((h, w)) < p
        if not m.any():
            m[rng.integers(h), rng.integers(w)] = True
        yield m


def test_dt_equals_scipy_on_random_masks():
    rng = np.random.default_rng(3)
    for m in _random_masks(rng, 400):
        got = distance_transform(m)
        want = ndimage.distance_transform_edt(~m)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)
        assert np.array_equal(got, want)  # both are correctly rounded sqrt of exact integers


@pytest.mark.parametrize("shape", [(1, 1), (1, 9), (9, 1), (7, 5), (40, 33)])
def test_dt_single_pixel_full_mask_and_borders(shape):
    h, w = shape
    rng = np.random.default_rng(4)
    for _ in range(5):
        m = np.zeros(shape, bool)
        m[rng.integers(h), rng.integers(w)] = True
        assert np.array_equal(distance_transform(m), ndimage.distance_transform_edt(~m))
    assert np.array_equal(distance_transform(np.ones(shape)), np.zeros(shape))
    corner = np.zeros(shape, bool)
    corner[-1, -1] = True
    yy, xx = np.mgrid[0:h, 0:w]
    assert np.array_equal(distance_transform(corner), np.sqrt((yy - h + 1) ** 2 + (xx - w + 1) ** 2))
    edges = np.zeros(shape, bool)
    edges[0, :] = True
    edges[:, 0] = True
    assert np.array_equal(distance_transform(edges), ndimage.distance_transform_edt(~edges))


def test_dt_of_body_silhouettes_equals_scipy():
    rng = np.random.default_rng(5)
    _, polys = walking_particles(rng, 20, SHAPE)
    for p in polys:
        m = rasterize(p, SHAPE)
        assert np.array_equal(distance_transform(m), ndimage.distance_transform_edt(m == 0))


def test_dt_empty_mask_is_inf():
    assert np.isinf(distance_transform(np.zeros((4, 5)))).all()
    assert np.isinf(reference_distance_transform(np.zeros((4, 5)))).all()


# -- energy -------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(6)
    ref, polys = walking_particles(rng, 64, SHAPE)
    obs = rasterize(ref, SHAPE)
    return obs, ref, polys, SilhouetteLikelihood(obs)


def test_energy_equals_reference_with_same_raster(scene):
    # Same raster, SciPy EDT and a NumPy mean: only summation order differs.
    obs, _, polys, lik = scene
    got = lik.score(polys)
    want = np.array([reference_energy(obs, p, raster="pftrack") for p in polys])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_energy_close_to_opencv_reference(scene):
    # OpenCV's raster covers about one extra boundary pixel per row of each
    # part, which changes the model DT by <= ~1 px near the model: a few
    # percent of the energy (measured: median 3 %). 20 % per particle, 8 % median.
    obs, _, polys, lik = scene
    got = lik.score(polys)
    want = np.array([reference_energy(obs, p) for p in polys])
    rel = np.abs(got - want) / want
    assert np.median(rel) < 0.08
    assert rel.max() < 0.2
    # The ordering of particles, which is what a particle search uses, barely changes.
    assert np.corrcoef(np.argsort(np.argsort(got)), np.argsort(np.argsort(want)))[0, 1] > 0.95


def test_energy_zero_for_the_observation_itself(scene):
    obs, ref, _, lik = scene
    assert lik.score(ref[None])[0] == 0.0
    assert lik.score_one(ref) == 0.0


def test_one_and_two_threads_bit_identical(scene):
    _, _, polys, lik = scene
    n = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = lik.score(polys)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = lik.score(polys)
    finally:
        numba.set_num_threads(n)
    assert np.array_equal(one, two)
    assert np.array_equal(lik.score(polys[::-1])[::-1], one)  # particles are independent


def _box(x0, y0, x1, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def test_energy_exact_for_models_at_the_borders_and_in_pieces(scene):
    # The kernel sweeps pass 1 over the model's bounding box only and extends
    # it above and below by closed forms; columns outside the box are never
    # written. Models clipped at each border, split into parts with empty rows
    # and columns between them, single pixels and thin slivers exercise the
    # edges of that box; each must match SciPy's EDT and a NumPy mean.
    obs, _, _, lik = scene
    h, w = SHAPE
    rng = np.random.default_rng(8)
    models = [
        [_box(-9.5, -9.5, 5.5, 20.5)],                       # top-left corner, clipped
        [_box(w - 4.5, h - 30.5, w + 9.5, h + 9.5)],         # bottom-right corner, clipped
        [_box(-3.5, 50.5, w + 3.5, 52.5)],                   # a full-width band
        [_box(30.5, -5.5, 31.5, h + 5.5)],                   # a one-column full-height line
        [_box(10.5, 10.5, 11.5, 11.5), _box(60.5, 100.5, 61.5, 101.5)],  # two single pixels
        [_box(5.5, 20.5, 12.5, 40.5), _box(40.5, 70.5, 50.5, 90.5)],     # gap rows and columns
        [_box(20.5, 20.5, 21.5, 21.5)],                      # one pixel
    ]
    for _ in range(10):
        c = rng.uniform([-10, -10], [w + 10, h + 10], (3, 2))
        models.append([_box(x - 6, y - 9, x + 6, y + 9) for x, y in c])
    for parts in models:
        polys = np.stack(parts)[None]
        got = lik.score(polys)[0]
        want = reference_energy(obs, polys[0], raster="pftrack")
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12), parts


def test_scratch_left_clean_between_calls(scene):
    # The per-thread scratch carries invariants from row to row and call to
    # call (a marker row and a pruned-column row restored after each use):
    # scoring after other work must give bit-identical results.
    obs, _, polys, lik = scene
    fresh = SilhouetteLikelihood(obs).score(polys[:16])
    lik.score(polys[::-1])
    lik.score(np.stack([polys[0] + 300.0, polys[1]]))  # an invalid pose in between
    assert np.array_equal(lik.score(polys[:16]), fresh)


def test_invalid_poses_get_the_large_finite_energy(scene):
    _, ref, polys, lik = scene
    big = invalid_energy(SHAPE)
    assert lik.invalid_energy == big == 120 ** 2 + 70 ** 2
    bad = np.repeat(ref[None], 5, axis=0)
    bad[0, 2, 7, 0] = np.nan
    bad[1, 0, 0, 1] = np.inf
    bad[2] += 1000.0  # every part far outside the region
    bad[3] = bad[3].mean(axis=1, keepdims=True)  # zero-area: all vertices on one point
    bad[4, :, :, 1] = 50.0  # zero-area: flat
    e = lik.score(bad)
    assert np.all(e == big) and np.all(np.isfinite(e))
    valid = lik.score(polys)
    # Valid energies are bounded by (H-1)^2 + (W-1)^2 < H^2 + W^2.
    assert np.all(valid < big)
    half_bad = np.repeat(ref[None], 1, axis=0)
    half_bad[0, 1] = np.nan
    assert lik.score(half_bad)[0] == big  # one bad part poisons the pose: no silent partial model
    assert lik.score(ref[None] + 1e7)[0] == big  # beyond COORD_LIMIT
    assert reference_energy(lik.observed, bad[0]) == big
    assert reference_energy(lik.observed, bad[2]) == big


def test_model_covering_the_region_is_scored_not_invalid(scene):
    obs, _, _, lik = scene
    cover = np.array([[[-5.0, -5.0], [80.0, -5.0], [80.0, 130.0], [-5.0, 130.0]]])
    e = lik.score(cover[None])[0]
    assert e == pytest.approx(np.mean(lik.observed_dt ** 2))
    assert e < lik.invalid_energy


def test_energy_grows_as_a_matching_part_moves_away():
    h, w = 80, 80
    poly = chain_contour(np.array([[30.0, 20.0], [36.0, 40.0], [30.0, 60.0]]), (6.0, 5.0, 4.0), 48)
    lik = SilhouetteLikelihood(rasterize(poly, (h, w)))
    shifts = np.arange(0, 21, 2.0)
    moved = np.stack([poly + [s, 0.3 * s] for s in shifts])[:, None]
    e = lik.score(moved)
    assert e[0] == 0.0
    assert np.all(np.diff(e) > 0)


def test_score_validates_and_converts():
    lik = SilhouetteLikelihood(np.pad(np.ones((5, 5)), 5))
    with pytest.raises(ValueError):
        lik.score(np.zeros((3, 4, 2)))
    with pytest.raises(ValueError):
        lik.score(np.zeros((2, 1, 4, 3)))
    with pytest.raises(TypeError):
        lik.score(np.array([[[["a", "b"]] * 4]]))
    assert lik.score(np.zeros((0, 5, 40, 2))).shape == (0,)
    sq = np.array([[[[5.0, 5.0], [10.0, 5.0], [10.0, 10.0], [5.0, 10.0]]]])
    a = lik.score(sq)
    b = lik.score(np.asfortranarray(sq.astype(np.float32)))
    c = lik.score(sq.astype(np.int64))
    assert a[0] == 0.0 and np.array_equal(a, b) and np.array_equal(a, c)
    # A larger K than seen before re-sizes the scratch buffers.
    k80 = np.repeat(sq, 20, axis=2)
    assert lik.score(k80)[0] == 0.0


def test_empty_observation_is_a_project_error():
    with pytest.raises(PftrackError, match="empty"):
        SilhouetteLikelihood(np.zeros((10, 10)))
    with pytest.raises(ValueError):
        SilhouetteLikelihood(np.zeros(10))


# -- region of interest -------------------------------------------------------------------------

def test_roi_scales_to_canonical_height_and_maps_points():
    frame = np.zeros((480, 640), np.uint8)
    frame[100:300, 200:260] = 1  # 200 px tall, 60 px wide
    assert canonical_scale(frame, 100) == 0.5
    roi, m = make_roi(frame, canonical_height=100, margin=0.1)
    assert roi.scale == 0.5
    assert m.shape == roi.shape == (120, 30 + 20)
    rows = np.flatnonzero(m.any(1))
    cols = np.flatnonzero(m.any(0))
    assert (rows[0], rows[-1]) == (10, 109)
    assert cols[-1] - cols[0] + 1 == 30
    # Frame pixel edges map to region pixel edges: the box's top-left corner
    # (199.5, 99.5) lands on the top-left corner of region pixel (10, 10).
    np.testing.assert_allclose(roi.to_roi([199.5, 99.5]), [cols[0] - 0.5, 9.5])
    np.testing.assert_allclose(roi.to_frame(roi.to_roi([[1.0, 2.0], [300.0, 7.0]])), [[1.0, 2.0], [300.0, 7.0]])
    mat = roi.matrix
    p = np.array([250.0, 180.0])
    np.testing.assert_allclose(mat[:, :2] @ p + mat[:, 2], roi.to_roi(p))


def test_roi_resampling_agrees_with_opencv_area_and_rasterised_models():
    # A polygon drawn in the frame and resampled by make_roi equals (up to the
    # boundary pixels) the same polygon mapped with roi.to_roi and rasterised.
    rng = np.random.default_rng(7)
    poly = star_polygon(rng, (300.0, 240.0), 60, 150, 60)
    frame = rasterize(poly, (480, 640))
    roi, m = make_roi(frame, 100, 0.1)
    direct = rasterize(roi.to_roi(poly), roi.shape)
    assert (m != direct).sum() <= 0.05 * direct.sum()
    # An integer factor lets cv2.resize(INTER_AREA) do the same resampling.
    frame2 = np.zeros((400, 400), np.uint8)
    frame2[100:300, 150:230] = rasterize(star_polygon(rng, (40.0, 100.0), 20, 40, 30), (200, 80))[:, :]
    frame2[100, 150] = frame2[299, 229] = 1
    roi2, m2 = make_roi(frame2, 100, 0.0)
    import cv2
    ref = cv2.resize(frame2[100:300, 150:230].astype(np.float32), (40, 100), interpolation=cv2.INTER_AREA)
    assert np.array_equal(m2, (ref >= 0.5).astype(np.uint8))


def test_roi_rejects_empty_mask():
    with pytest.raises(PftrackError, match="empty"):
        make_roi(np.zeros((50, 50)))
    with pytest.raises(PftrackError, match="empty"):
        canonical_scale(np.zeros((50, 50)))
    with pytest.raises(PftrackError):
        SilhouetteLikelihood.from_frame_mask(np.zeros((50, 50)))


def test_from_frame_mask_keeps_the_roi():
    frame = np.zeros((300, 300), np.uint8)
    frame[50:250, 100:150] = 1
    lik = SilhouetteLikelihood.from_frame_mask(frame)
    assert lik.roi is not None and lik.shape == lik.roi.shape
    box = np.array([[100 - 0.5, 50 - 0.5], [150 - 0.5, 50 - 0.5], [150 - 0.5, 250 - 0.5], [100 - 0.5, 250 - 0.5]])
    assert lik.score(lik.roi.to_roi(box)[None, None])[0] == 0.0
