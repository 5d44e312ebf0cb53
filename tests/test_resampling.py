"""Resampling, log-weight normalisation, effective sample size and the annealing temperature.

filterpy's resamplers are the independent reference: they draw their offsets
from the global NumPy RNG (``numpy.random.random`` imported into
``filterpy.monte_carlo.resampling``), so the tests hand them the offsets that
our Generator-based versions draw.
"""

import math

import filterpy.monte_carlo.resampling as fp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pftrack.errors import PftrackError
from pftrack.track.apf import solve_beta
from pftrack.track.resampling import (effective_sample_size, normalise_log_weights,
                                      stratified_resample, systematic_resample)

weights_st = st.lists(st.one_of(st.just(0.0), st.floats(1e-6, 1.0)), min_size=1, max_size=60).filter(
    lambda w: sum(w) > 0)


def _normalised(w):
    w = np.asarray(w, float)
    return w / w.sum()


def _filterpy_with_offsets(monkeypatch, func, weights, offsets):
    """Call filterpy's resampler with its global-RNG draw replaced by ``offsets``."""
    calls = []

    def fake_random(size=None):
        calls.append(size)
        return offsets if size is not None else float(offsets)

    monkeypatch.setattr(fp, "random", fake_random)
    out = func(weights)
    assert len(calls) == 1  # the reference drew exactly once, as we assumed
    return np.asarray(out)


def _positions_inside(w, positions):
    # filterpy indexes past the end when a position lies beyond cumsum's rounded last value.
    return np.max(positions) < np.cumsum(w)[-1]


@settings(max_examples=40, deadline=None)
@given(w=weights_st, seed=st.integers(0, 2**32 - 1))
def test_systematic_resample_equals_filterpy(w, seed):
    w = _normalised(w)
    u = np.random.default_rng(seed).random()       # what our resampler draws from the same seed
    n = len(w)
    if not _positions_inside(w, (u + np.arange(n)) / n):
        return
    ours = systematic_resample(w, np.random.default_rng(seed))
    with pytest.MonkeyPatch.context() as mp:
        ref = _filterpy_with_offsets(mp, fp.systematic_resample, w, u)
    np.testing.assert_array_equal(ours, ref)


@settings(max_examples=40, deadline=None)
@given(w=weights_st, seed=st.integers(0, 2**32 - 1))
def test_stratified_resample_equals_filterpy(w, seed):
    w = _normalised(w)
    n = len(w)
    u = np.random.default_rng(seed).random(n)
    if not _positions_inside(w, (u + np.arange(n)) / n):
        return
    ours = stratified_resample(w, np.random.default_rng(seed))
    with pytest.MonkeyPatch.context() as mp:
        ref = _filterpy_with_offsets(mp, fp.stratified_resample, w, u)
    np.testing.assert_array_equal(ours, ref)


def test_the_reference_comparison_can_fail(monkeypatch):
    # Guard against a vacuous comparison: another offset gives other indices.
    w = _normalised([0.1, 0.2, 0.3, 0.4])
    ours = systematic_resample(w, np.random.default_rng(0))
    u = np.random.default_rng(0).random()
    other = _filterpy_with_offsets(monkeypatch, fp.systematic_resample, w, (u + 0.5) % 1.0)
    assert not np.array_equal(ours, other)


@settings(max_examples=50, deadline=None)
@given(w=weights_st, seed=st.integers(0, 2**32 - 1))
def test_systematic_counts_are_within_one_of_n_w(w, seed):
    w = _normalised(w)
    n = len(w)
    idx = systematic_resample(w, np.random.default_rng(seed))
    assert len(idx) == n and idx.min() >= 0 and idx.max() < n
    counts = np.bincount(idx, minlength=n)
    assert np.all(np.abs(counts - n * w) < 1 + 1e-9)
    assert counts[w == 0].sum() == 0


def test_resampling_is_reproducible_and_rejects_bad_weights():
    w = _normalised(np.arange(1, 51))
    a = systematic_resample(w, np.random.default_rng(3))
    b = systematic_resample(w, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(stratified_resample(w, np.random.default_rng(3)),
                              stratified_resample(w, np.random.default_rng(4)))
    for bad in ([], [0.0, 0.0], [0.5, np.nan], [1.0, -0.1]):
        with pytest.raises(PftrackError):
            systematic_resample(np.asarray(bad, float), np.random.default_rng(0))


def test_global_numpy_rng_is_not_used():
    w = _normalised(np.arange(1, 21))
    np.random.seed(123)
    before = np.random.get_state()
    systematic_resample(w, np.random.default_rng(0))
    stratified_resample(w, np.random.default_rng(0))
    after = np.random.get_state()
    np.testing.assert_array_equal(after[1], before[1])
    assert after[2:] == before[2:]


def test_normalise_log_weights_handles_minus_inf_and_huge_values():
    np.testing.assert_array_equal(normalise_log_weights([-np.inf, 0.0, -np.inf]), [0.0, 1.0, 0.0])
    with np.errstate(over="raise", invalid="raise"):
        w = normalise_log_weights([1e6, 1e6 - math.log(3.0), -np.inf])
        np.testing.assert_allclose(w, [0.75, 0.25, 0.0], rtol=1e-9)  # 1e6 - log 3 keeps ~10 digits
        w = normalise_log_weights([-1e6, -1e6 - math.log(3.0)])
        np.testing.assert_allclose(w, [0.75, 0.25], rtol=1e-9)
        w = normalise_log_weights([1e300, 1e300 - 1e288, -1e300])
        np.testing.assert_array_equal(w, [1.0, 0.0, 0.0])
    # A spread beyond the float range overflows in the subtraction (a RuntimeWarning, not
    # silenced by the implementation) but still gives the right weights.
    with np.errstate(over="ignore"):
        np.testing.assert_array_equal(normalise_log_weights([1e308, -1e308]), [1.0, 0.0])
    np.testing.assert_array_equal(normalise_log_weights([-np.inf] * 4), [0.25] * 4)
    np.testing.assert_array_equal(normalise_log_weights([np.nan, 2.0]), [0.0, 1.0])
    w = normalise_log_weights(np.random.default_rng(0).normal(0, 50, 200))
    assert np.isfinite(w).all() and (w >= 0).all() and math.isclose(w.sum(), 1.0, rel_tol=1e-12)


def test_effective_sample_size_hand_cases():
    assert effective_sample_size(np.full(10, 0.1)) == pytest.approx(10.0)
    assert effective_sample_size([1.0, 0.0, 0.0]) == pytest.approx(1.0)
    assert effective_sample_size([0.5, 0.5, 0.0, 0.0]) == pytest.approx(2.0)
    # 1 / (0.75^2 + 0.25^2) = 1.6
    assert effective_sample_size([0.75, 0.25]) == pytest.approx(1.6)


def _ess_at(beta, e):
    finite = np.isfinite(e)
    d = np.where(finite, e - e[finite].min(), np.inf)
    return effective_sample_size(normalise_log_weights(np.where(finite, -beta * d, -np.inf)))


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9])
def test_solve_beta_gives_the_target_ess(seed, fraction):
    rng = np.random.default_rng(seed)
    e = rng.gamma(2.0, 50.0, 300) + 1000.0
    e[rng.random(300) < 0.1] = np.inf            # invalid particles
    target = fraction * np.isfinite(e).sum()
    beta = solve_beta(e, target)
    assert beta > 0
    assert _ess_at(beta, e) == pytest.approx(target, rel=1e-6)


def test_solve_beta_scales_inversely_with_the_energies():
    e = np.random.default_rng(1).gamma(2.0, 1.0, 200)
    b1 = solve_beta(e, 100.0)
    b10 = solve_beta(10.0 * e, 100.0)
    assert b10 == pytest.approx(b1 / 10.0, rel=1e-6)


def test_solve_beta_handles_flat_and_degenerate_energies():
    assert solve_beta(np.full(50, 3.0), 25.0) == 0.0                    # flat: no preference
    assert solve_beta(np.array([1.0] + [np.inf] * 49), 25.0) == 0.0     # one valid particle
    assert solve_beta(np.full(50, np.inf), 25.0) == 0.0                 # none valid
    # 30 tied minima: ESS never falls below 30 > target 25; a finite, large beta comes back.
    e = np.r_[np.zeros(30), np.ones(20)]
    beta = solve_beta(e, 25.0)
    assert math.isfinite(beta) and beta > 0
    assert _ess_at(beta, e) == pytest.approx(30.0, rel=1e-6)
