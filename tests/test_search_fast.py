"""The per-frame fast paths of the particle search and its energies, bit for bit against references.

Each fast path must give the same bits as the plain NumPy it replaced (the tracks are
compared byte for byte before and after such changes), so every comparison here is
``np.array_equal``, not a tolerance: the einsum of the Gaussian energies, np.mod in the
angle wrap, np.average in the weighted circular mean, np.median in the annealing's
bracket, np.nanmedian of the running silhouette sizes, np.nonzero for the centroid, the
Huber loss's square-root test and the dynamics' prediction recomputed at every call.
"""

import numpy as np
import pytest

from pftrack.angles import circular_mean_deg, wrap_deg
from pftrack.local._quadratic import half_quadratic_form, wrapped_half_quadratic
from pftrack.local._kernels import combined_minmax
from pftrack.local.dynamics import _unwrap, fit_ar2
from pftrack.local.prior import fit_static_prior
from pftrack.local.retrieval import combined_distance
from pftrack.track.apf import _median_positive
from pftrack.track.objective import Objective, _quadratic_limit, huber_energy
from pftrack.track.tracker import _nanmedian_columns, center_of_mass

SPECIALS = np.array([180.0, -180.0, 540.0, -540.0, 360.0, -360.0, 0.0, -0.0, 1e-20, -1e-20,
                     180 - 1e-14, -180 + 1e-14, -180 + 1e-15, np.nextafter(-180.0, 0.0),
                     np.nextafter(180.0, 0.0), np.nextafter(180.0, 1e3), 359.99999999999994,
                     1e300, -1e300, np.inf, -np.inf, np.nan])


def _wrap_reference(a):
    a = np.asarray(a, dtype=float)
    w = np.mod(a + 180.0, 360.0) - 180.0
    w = np.where(w == -180.0, 180.0, w)
    return w if w.ndim else float(w)


def _same(a, b) -> bool:
    """Equal values and zero signs; a NaN is any NaN (its sign bit means nothing: the objective
    turns every non-finite energy into +inf)."""
    a, b = np.asarray(a), np.asarray(b)
    num = ~np.isnan(a)
    return (a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
            and np.array_equal(np.signbit(a[num]), np.signbit(b[num])))


def _angles(rng, shape, specials=0.0):
    a = rng.normal(rng.normal(0, 120), rng.choice([0.5, 20.0, 200.0, 1e4]), shape)
    if specials:
        hit = rng.random(shape) < specials
        a[hit] = rng.choice(SPECIALS, size=int(hit.sum()))
    return a


@pytest.mark.parametrize("seed", range(4))
def test_wrap_deg_is_the_mod_formula_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    with np.errstate(invalid="ignore"):
        for shape in [(0,), (1,), (10,), (63,), (64,), (150, 14), (33, 16), (7, 3, 5)]:
            for specials in (0.0, 0.05):
                a = _angles(rng, shape, specials)
                assert _same(wrap_deg(a), _wrap_reference(a))
                if a.ndim == 2 and a.shape[1] > 2:
                    assert _same(wrap_deg(a[:, 1:]), _wrap_reference(a[:, 1:]))   # a strided view
        for v in SPECIALS:
            assert _same(wrap_deg(v), _wrap_reference(v)) and isinstance(wrap_deg(v), float)
    a = np.array([10.0, 370.0])
    wrap_deg(a)
    assert a.tolist() == [10.0, 370.0]                          # the input is never written
    assert wrap_deg(np.float32(190.0)) == -170.0 and wrap_deg([180, -180]).tolist() == [180.0, 180.0]


@pytest.mark.parametrize("seed", range(3))
def test_weighted_circular_mean_is_np_average_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        n, m = int(rng.integers(1, 300)), int(rng.integers(1, 17))
        a = _angles(rng, (n, m + 2))[:, :m]
        w = rng.random(n)
        w /= w.sum()
        r = np.deg2rad(a)
        ref = _wrap_reference(np.rad2deg(np.arctan2(np.average(np.sin(r), axis=0, weights=w),
                                                    np.average(np.cos(r), axis=0, weights=w))))
        assert _same(circular_mean_deg(a, axis=0, weights=w), ref)
    with pytest.raises(ZeroDivisionError):
        circular_mean_deg(np.zeros((3, 2)), axis=0, weights=np.zeros(3))


def test_quadratic_kernels_are_the_einsum_bit_for_bit():
    rng = np.random.default_rng(5)
    with np.errstate(invalid="ignore"):
        for t in range(600):
            m, n = int(rng.integers(1, 17)), int(rng.integers(0, 400))
            A = rng.normal(size=(m, m))
            M = A @ A.T
            x = _angles(rng, (n, m + 3), 0.03 if t % 2 else 0.0)[:, :m]      # strided, as states[:, :10]
            c = rng.normal(0, 90, m)
            d = _wrap_reference(x - c)
            ref = 0.5 * np.einsum("...i,ij,...j->...", d, M, d)
            assert _same(half_quadratic_form(d, M), ref)
            assert _same(wrapped_half_quadratic(x, c, M), ref)
    d = rng.normal(size=(4, 2, 3))
    M = np.eye(3) * 2.0
    assert _same(half_quadratic_form(d, M), 0.5 * np.einsum("...i,ij,...j->...", d, M, d))
    w = _wrap_reference(d[0, 0])                                # one row: the two-step reference itself
    assert _same(wrapped_half_quadratic(d[0, 0], np.zeros(3), M), 0.5 * np.einsum("...i,ij,...j->...", w, M, w))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_prior_and_dynamics_energies_are_the_einsum_of_the_wrapped_deviations():
    rng = np.random.default_rng(2)
    t = np.arange(200)
    poses = 30 * np.sin(2 * np.pi * t / 33)[:, None] * rng.uniform(0.5, 1.5, 10) + rng.normal(0, 2, (200, 10))
    prior = fit_static_prior(poses[:60] + 175.0)                # a mean near the wrap
    model = fit_ar2([poses[i:i + 11] for i in range(0, 180, 7)])
    x = _angles(rng, (150, 16), 0.02)[:, :10]
    x1, x2 = poses[100], poses[99]
    d = _wrap_reference(x - prior.mean)
    with np.errstate(invalid="ignore"):
        assert _same(prior.energy(x), 0.5 * np.einsum("...i,ij,...j->...", d, prior.precision, d))
        y = model.predict(x1, x2)
        d = _wrap_reference(x - y)
        assert _same(model.energy(x, x1, x2), 0.5 * np.einsum("...i,ij,...j->...", d, model.noise.precision, d))


def test_objective_keeps_the_prediction_of_its_own_model_and_estimates():
    rng = np.random.default_rng(3)
    t = np.arange(120)
    poses = 25 * np.sin(2 * np.pi * t / 30)[:, None] * rng.uniform(0.5, 1.5, 10) + rng.normal(0, 1, (120, 10))
    model = fit_ar2([poses[i:i + 11] for i in range(0, 100, 5)])
    prior = fit_static_prior(poses[:60])
    obj = Objective(lambda s: np.zeros(len(s)), prior, model, poses[50], poses[49], robust_k=5.0)
    states = np.zeros((5, 16))
    states[:, :10] = poses[51] + rng.normal(0, 3, (5, 10))
    for x1, x2 in ((poses[50], poses[49]), (poses[70], poses[69])):
        obj.x_prev, obj.x_prev2 = x1, x2                           # a new estimate: a new prediction
        e = obj.terms(states)[2]
        assert _same(e, model.energy(states[:, :10], x1, x2))
        assert _same(obj.terms(states)[2], e)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_huber_fast_test_is_the_square_root_test():
    rng = np.random.default_rng(4)
    for k in (5.0, 0.0, 1.0, 3.7, 1e-3, 2.0 ** 0.5, 1e150, 1e200):
        lim = _quadratic_limit(k)
        assert np.sqrt(2.0 * lim) <= k < np.sqrt(2.0 * np.nextafter(lim, np.inf))
        near = [lim, np.nextafter(lim, np.inf), np.nextafter(lim, -np.inf), 0.5 * k * k]
        for i in range(100):
            e = rng.gamma(1.0, rng.choice([0.1, 10.0, 1e3]), int(rng.integers(1, 50)))
            if i % 2:
                e[: len(near)] = near[: len(e)]
            if i % 5 == 0:
                e[0] = rng.choice([np.nan, np.inf, -1.0, 0.0])
            with np.errstate(invalid="ignore", over="ignore"):
                d = np.sqrt(2.0 * np.maximum(e, 0.0))
                assert _same(huber_energy(e, k), np.where(d <= k, e, k * d - 0.5 * k * k))
    assert _quadratic_limit(-1.0) == -np.inf and _quadratic_limit(np.nan) == -np.inf
    assert huber_energy([], 5.0).shape == (0,) and float(huber_energy(3.0, 5.0)) == 3.0


def test_median_of_the_positive_spreads_is_np_median():
    rng = np.random.default_rng(6)
    for _ in range(500):
        d = rng.gamma(1.0, 10.0, int(rng.integers(1, 300)))
        d[rng.random(len(d)) < 0.3] = 0.0
        if (d > 0).any():
            assert _median_positive(d) == float(np.median(d[d > 0]))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_centroid_and_size_median_equal_the_numpy_reference():
    rng = np.random.default_rng(7)
    for _ in range(200):
        h, w = rng.integers(1, 300, 2)
        m = (rng.random((h, w)) < rng.choice([0.0, 0.002, 0.3, 0.9])).astype(rng.choice([np.uint8, bool, float]))
        ys, xs = np.nonzero(m)
        got = center_of_mass(m)
        assert (got is None) if len(xs) == 0 else _same(got, np.array([xs.mean(), ys.mean()]))
    for i in range(500):
        rows = [(float(rng.gamma(5, 0.2)), float(rng.choice([1.0, rng.gamma(5, 0.2)])))
                for _ in range(int(rng.integers(1, 11)))]
        if i % 9 == 0:
            rows[0] = (np.nan, rows[0][1])
        with np.errstate(invalid="ignore"):
            assert _same(np.array(_nanmedian_columns(rows)), np.nanmedian(np.asarray(rows), axis=0))


def test_one_pass_combined_distance_is_the_reference_bit_for_bit():
    rng = np.random.default_rng(8)
    for i in range(300):
        n = int(rng.integers(1, 3000))
        d_x, d_s = rng.gamma(2.0, 0.3, n), np.sqrt(rng.gamma(2.0, 50.0, n))
        if i % 5 == 0:
            d_x[:] = d_x[0]                                     # a term that does not vary
        if i % 7 == 0:
            d_s[int(rng.integers(n))] = np.nan
        alpha = float(rng.choice([0.8, 0.0, 1.0, rng.random()]))
        assert _same(combined_minmax(d_x, d_s, alpha), combined_distance(d_x, d_s, alpha))
    assert _same(combined_minmax(d_x, d_s, np.float32(0.3)), combined_distance(d_x, d_s, np.float32(0.3)))


def test_unwrap_of_smooth_clips_is_np_unwrap_bit_for_bit():
    rng = np.random.default_rng(9)
    for i in range(300):
        shape = (int(rng.integers(1, 70)), int(rng.integers(2, 13)), int(rng.integers(1, 11)))
        p = np.deg2rad(_angles(rng, shape) if i % 3 == 0 else rng.normal(0, 40, shape))
        if i % 4 == 0:
            p[rng.random(shape) < 0.05] = -0.0
        if i % 11 == 0:
            p.flat[0] = np.nan
        for axis in (0, 1):
            assert _same(_unwrap(p, axis), np.unwrap(p, axis=axis))


def test_the_kernels_scalar_wrap_is_the_mod_formula_bit_for_bit():
    from pftrack._angle_kernels import wrap_value

    rng = np.random.default_rng(11)
    with np.errstate(invalid="ignore"):
        for v in np.r_[SPECIALS, _angles(rng, (200,), 0.05)]:
            assert _same(np.array(wrap_value(float(v))), np.array(_wrap_reference(v)))
