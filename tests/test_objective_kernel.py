"""The objective's and the compass search's numba passes against their NumPy references, bit for bit.

The tracks are compared byte for byte before and after such changes, so every comparison
here is ``np.array_equal`` with the signs of zeros, not a tolerance.
"""

import numpy as np
import pytest

from pftrack.angles import wrap_deg
from pftrack.local.dynamics import fit_ar2
from pftrack.local.prior import GaussianPrior, fit_static_prior
from pftrack.track._compass import compass_move, compass_probes
from pftrack.track._objective import _huber_inplace, objective_energies
from pftrack.track.objective import Objective, _quadratic_limit, huber_energy
from pftrack.track.compass import compass_refine, compass_refine_numpy

SPECIALS = np.array([180.0, -180.0, 540.0, -540.0, 360.0, -360.0, 0.0, -0.0, 1e-20, -1e-20,
                     np.nextafter(-180.0, 0.0), np.nextafter(180.0, 0.0), 1e300, -1e300,
                     np.inf, -np.inf, np.nan])


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    num = ~np.isnan(a)
    return (a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
            and np.array_equal(np.signbit(a[num]), np.signbit(b[num])))


def _models(rng, near_wrap=False):
    t = np.arange(200)
    poses = 30 * np.sin(2 * np.pi * t / 33)[:, None] * rng.uniform(0.5, 1.5, 10) + rng.normal(0, 2, (200, 10))
    prior = fit_static_prior(poses[:60] + (175.0 if near_wrap else 0.0))
    model = fit_ar2([poses[i:i + 11] for i in range(0, 180, 7)])
    return poses, prior, model


def _states(rng, n, specials=0.0, scale=20.0):
    s = rng.normal(0, scale, (n, 16))
    s[:, 14:] = rng.normal(200, 30, (n, 2))
    if specials:
        hit = rng.random(s.shape) < specials
        s[hit] = rng.choice(SPECIALS, size=int(hit.sum()))
    return s


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("seed", range(6))
def test_objective_kernel_is_the_numpy_route(seed):
    rng = np.random.default_rng(seed)
    poses, prior, model = _models(rng, near_wrap=seed % 2 == 1)
    for robust_k in (5.0, None, 0.0, 1.0, 1e-3):
        for dyn in (model, None):
            for weights in ((30.0, 1.0, 0.3), (4, 1, 0.3), (30.0, 100.0, 30.0)):
                def lik(s, level=0):
                    e = rng.gamma(2.0, 5.0, len(s))
                    e[rng.random(len(s)) < 0.05] = rng.choice([np.nan, np.inf, -np.inf, 1e308])
                    return e
                for n, specials, scale in ((50, 0.0, 20.0), (32, 0.02, 20.0), (1, 0.0, 5.0), (150, 0.0, 200.0)):
                    states = _states(rng, n, specials, scale)
                    obj = Objective(lik, prior, dyn, poses[100], poses[99], weights, robust_k=robust_k)
                    state = rng.bit_generator.state
                    got = obj(states)
                    rng.bit_generator.state = state          # the same likelihood values for the reference
                    want = obj.energy_numpy(states)
                    assert _same(got, want)
                    assert np.isposinf(got[~np.isfinite(got)]).all()


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_kernel_huber_near_its_limit_is_huber_energy():
    rng = np.random.default_rng(11)
    for k in (5.0, 0.0, 2.0 ** 0.5, 3.7, 1e150):
        lim = _quadratic_limit(k)
        near = [lim, np.nextafter(lim, np.inf), np.nextafter(lim, -np.inf), 0.5 * k * k, 0.0, -0.0]
        for i in range(60):
            e = rng.gamma(1.0, rng.choice([0.1, 10.0, 1e3]), int(rng.integers(1, 40)))
            if i % 2:
                e[: len(near)] = near[: len(e)]
            if i % 5 == 0:
                e[0] = rng.choice([np.nan, np.inf, -1.0, 0.0])
            got = e.copy()
            _huber_inplace(got, k, lim)
            assert _same(got, huber_energy(e, k))
    # Through the wrapper: energies on the limit, the wrap of the deviations as the reference's.
    m, prec = 3, np.eye(3)
    for k in (5.0, 3.7):
        lim = _quadratic_limit(k)
        x = np.zeros((5, m))
        x[:, 0] = np.sqrt(2.0 * np.array([lim, np.nextafter(lim, np.inf), 0.5 * k * k, 0.0, 1e3]))
        e_lik = rng.gamma(2.0, 1.0, len(x))
        got = objective_energies(x, e_lik, np.zeros(m), prec, None, None, (30.0, 1.0, 0.3), k, lim)
        dev = wrap_deg(x - np.zeros(m))
        e_s = 0.5 * np.einsum("...i,ij,...j->...", dev, prec, dev)
        want = 30.0 * e_lik + 1.0 * huber_energy(e_s, k) + 0.3 * huber_energy(np.zeros(len(x)), k)
        assert _same(got, want)


def test_objective_other_models_and_shapes_take_the_numpy_route():
    rng = np.random.default_rng(12)
    poses, prior, model = _models(rng)

    class OtherPrior(GaussianPrior):
        def energy(self, x):
            return np.full(len(x), 7.0)

    other = OtherPrior(prior.mean, prior.cov, prior.precision, prior.log_det)
    obj = Objective(lambda s: np.zeros(len(s)), other, model, poses[50], poses[49], robust_k=5.0)
    states = _states(rng, 5)
    assert _same(obj(states), obj.energy_numpy(states))
    assert _same(obj(states[0]), obj.energy_numpy(states[0]))                 # a single (16,) state
    obj = Objective(lambda s: np.zeros(len(s)), prior, None, poses[50], poses[49])
    assert obj(np.empty((0, 16))).shape == (0,)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("seed", range(4))
def test_compass_kernels_are_the_numpy_arithmetic(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        n = int(rng.choice([16, 5, 14]))
        x = _states(rng, 1, 0.1 if seed % 2 else 0.0, rng.choice([1.0, 170.0, 1e4]))[0, :n]
        x[rng.random(n) < 0.1] = -0.0
        step = rng.gamma(1.0, 2.0, n)
        d = np.flatnonzero(rng.random(n) < 0.7)
        if not len(d):
            continue
        eye = np.eye(n)
        ref = np.concatenate([x + eye[d] * step[d, None], x - eye[d] * step[d, None]])
        na = min(14, n)
        ref[:, :na] = wrap_deg(ref[:, :na])
        assert _same(compass_probes(x, step, d, na), ref)
        k = len(d)
        e = rng.gamma(2.0, 5.0, 2 * k)
        e[rng.random(2 * k) < 0.1] = np.inf
        if rng.random() < 0.2:
            e[k:] = e[:k]                                         # ties: the + probe
        energy = float(rng.choice([np.median(e[np.isfinite(e)]) if np.isfinite(e).any() else 1.0, 0.0, np.inf]))
        s_ref, s_got = step.copy(), step.copy()
        e_plus, e_minus = e[:k], e[k:]
        better = (energy - np.minimum(e_plus, e_minus)) > 0
        move = np.zeros(n)
        move[d[better]] = np.where(e_plus <= e_minus, 1.0, -1.0)[better] * s_ref[d[better]]
        comb = x + move
        comb[:na] = wrap_deg(comb[:na])
        success = float(rng.choice([1.0, 0.7]))
        s_ref[d[~better]] *= 0.5
        s_ref[d[better]] *= success
        got, n_better = compass_move(x, s_got, d, e, energy, 0.5, na, success)
        assert n_better == int(better.sum()) and _same(s_got, s_ref)
        if n_better:
            assert _same(got, comb)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("seed", range(4))
def test_compass_refine_is_its_numpy_reference(seed):
    rng = np.random.default_rng(seed)
    poses, prior, model = _models(rng, near_wrap=True)
    target = _states(rng, 1, 0.0, 170.0)[0]

    coarse_target = target + rng.normal(0, 2, 16)   # the half-resolution energy's minimum is elsewhere

    def lik(s, level=0):
        dev = s - (coarse_target if level else target)
        dev[:, :14] = (dev[:, :14] + 180.0) % 360.0 - 180.0
        return 0.01 * (dev * dev).sum(axis=1)

    for _ in range(10):
        obj = Objective(lik, prior, model, poses[100], poses[99], robust_k=5.0)
        x = target + rng.normal(0, 5, 16)
        x[:14] = (x[:14] + 180.0) % 360.0 - 180.0
        e0 = float(obj(x[None])[0])
        step = rng.gamma(2.0, 1.0, 16)
        sweeps = int(rng.integers(1, 9))
        for momentum, success in ((True, 1.0), (False, 1.0), (False, 0.7)):
            for coarse in (0, 2, sweeps):
                got = compass_refine(obj, x, e0, step, sweeps=sweeps, momentum=momentum, coarse_sweeps=coarse,
                                     success_factor=success)
                want = compass_refine_numpy(obj, x, e0, step, sweeps=sweeps, momentum=momentum,
                                            coarse_sweeps=coarse, success_factor=success)
                assert _same(got[0], want[0]) and got[1] == want[1] and got[2] == want[2]


def _solve_log_beta_reference(g, hi):
    """The bracket and Newton steps of ``apf._solve_log_beta`` as they were, every g evaluated."""
    if not np.isfinite(hi) or hi <= 0.0:
        hi = np.finfo(float).tiny
    while g(np.log(hi))[0] > 0.0:
        hi *= 4.0
        if hi > 1e12:
            return 1e12
    lo = hi / 4.0
    while g(np.log(lo))[0] <= 0.0:
        lo /= 4.0
    a, b = np.log(lo), np.log(hi)
    u = 0.5 * (a + b)
    for _ in range(60):
        f, slope = g(u)
        if abs(f) < 1e-12:
            break
        if f > 0.0:
            a = u
        else:
            b = u
        step = u - f / slope if slope < 0.0 else np.nan
        u = step if a < step < b else 0.5 * (a + b)
        if b - a < 1e-13:
            break
    return float(np.exp(u))


@pytest.mark.parametrize("seed", range(3))
def test_solve_beta_skips_only_a_repeated_bracket_evaluation(seed, monkeypatch):
    from pftrack.track import apf

    rng = np.random.default_rng(seed)
    for i in range(300):
        n = int(rng.choice([50, 51, 3, 300]))
        e = rng.gamma(rng.choice([0.5, 2.0, 20.0]), rng.choice([1e-3, 1.0, 1e3]), n)
        if i % 7 == 0:
            e[rng.random(n) < 0.2] = np.inf
        if i % 11 == 0:
            e[: n // 2] = e[0]
        target = float(rng.choice([0.5, 0.1, 0.9])) * n
        got = apf.solve_beta(e, target)
        with monkeypatch.context() as m:
            m.setattr(apf, "_solve_log_beta", _solve_log_beta_reference)
            want = apf.solve_beta(e, target)
        assert got == want


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_running_level_median_is_np_median():
    from collections import deque

    from pftrack.track.tracker import _median

    rng = np.random.default_rng(13)
    for i in range(3000):
        v = deque(rng.gamma(2.0, rng.choice([1e-3, 1.0, 100.0]), int(rng.integers(1, 11))).tolist(), maxlen=10)
        if i % 13 == 0:
            v[0] = v[-1]
        if i % 17 == 0:
            v[0] = float(rng.choice([np.nan, np.inf]))
        assert _same(_median(v), np.median(np.asarray(v)))


def test_objective_repacks_when_its_models_or_settings_change():
    rng = np.random.default_rng(14)
    poses, prior, model = _models(rng)
    _, prior2, model2 = _models(rng, near_wrap=True)
    E = rng.gamma(2.0, 5.0, 20)
    obj = Objective(lambda s: E, prior, model, poses[100], poses[99], robust_k=5.0)
    states = _states(rng, 20)
    changes = [("x_prev", poses[120]), ("x_prev2", poses[110]), ("robust_k", 1.0), ("robust_k", None),
               ("weights", (4.0, 1.0, 0.3)), ("prior", prior2), ("dynamics", model2), ("dynamics", None),
               ("dynamics", model), ("robust_k", 5.0)]
    for name, value in changes:
        assert _same(obj(states), obj.energy_numpy(states))
        setattr(obj, name, value)
        assert _same(obj(states), obj.energy_numpy(states)), name
