"""The annealing's numba bookkeeping against its NumPy references and against properties.

References: :func:`pftrack.track.apf.solve_beta` and the ESS it must reach (Kish's formula),
``pftrack.track.apf._weighted_stats``, filterpy-tested :func:`systematic_resample`, and
``np.cov`` through :func:`particle_diffusion`. The kernels use LLVM's exp, log and atan2, so
the comparisons are to rounding, not bit for bit.
"""

import numpy as np
import pytest

from pftrack.angles import wrap_deg
from pftrack.pose import N_BONES, N_DOF
from pftrack.track._annealing import layer_weights, resample_diffuse, weighted_stats
from pftrack.track.apf import _weighted_stats
from pftrack.track.partitioned import PARTITIONS, _weights, particle_diffusion
from pftrack.track.resampling import effective_sample_size, systematic_resample


def _energies(seed, n=300, invalid=0.1):
    rng = np.random.default_rng(seed)
    e = rng.gamma(2.0, 50.0, n) + 1000.0
    e[rng.random(n) < invalid] = np.inf
    return e


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9])
def test_layer_weights_reach_the_target_ess_and_match_the_numpy_weights(seed, fraction):
    e = _energies(seed)
    target = fraction * len(e)
    w, beta = layer_weights(e, target)
    w_ref, beta_ref = _weights(e, target)
    assert beta == pytest.approx(beta_ref, rel=1e-9)
    np.testing.assert_allclose(w, w_ref, rtol=1e-8, atol=1e-15)
    assert w.sum() == pytest.approx(1.0, abs=1e-12) and np.all(w[~np.isfinite(e)] == 0.0)
    if target < np.isfinite(e).sum():
        assert effective_sample_size(w) == pytest.approx(target, rel=1e-6)


@pytest.mark.parametrize("e, target", [
    (np.full(50, 3.0), 25.0),                              # flat: no preference, beta 0
    (np.r_[np.full(49, np.inf), 2.0], 25.0),               # one valid particle
    (np.full(20, np.inf), 10.0),                           # none valid: uniform
    (np.r_[np.arange(10.0), np.full(40, np.inf)], 25.0),   # fewer valid than the target
    (np.r_[1e308, -1e308, 0.0, 5.0], 1.5),                 # a spread beyond the float range
    (np.r_[0.0, 0.0, 0.0, 1.0, 2.0], 2.0),                 # ties at the minimum
])
def test_layer_weights_degenerate_cases_equal_the_reference(e, target):
    w, beta = layer_weights(e, target)
    w_ref, beta_ref = _weights(e, target)
    assert beta == pytest.approx(beta_ref, rel=1e-9)
    np.testing.assert_allclose(w, w_ref, rtol=1e-8, atol=1e-15)


@pytest.mark.parametrize("seed", range(3))
def test_weighted_stats_match_the_numpy_circular_statistics(seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(0, 15, (200, N_DOF))
    x[:, 3] += 178.0                                       # a cloud across the +-180 wrap
    x[:, :N_BONES] = wrap_deg(x[:, :N_BONES])
    w = rng.random(200)
    w /= w.sum()
    m, s = weighted_stats(x, w, N_BONES)
    m_ref, s_ref = _weighted_stats(x, w)
    np.testing.assert_allclose(wrap_deg(m - m_ref), 0.0, atol=1e-9)
    np.testing.assert_allclose(s, s_ref, rtol=1e-9)
    assert abs(wrap_deg(m[3] - 178.0)) < 5.0 and 10.0 < s[3] < 20.0


@pytest.mark.parametrize("stage", sorted(PARTITIONS))
@pytest.mark.parametrize("seed", range(3))
def test_resample_diffuse_is_the_systematic_resample_and_the_particle_diffusion(stage, seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(0, 10, (120, N_DOF))
    x[:, 2] += 175.0
    x[:, :N_BONES] = wrap_deg(x[:, :N_BONES])
    e = _energies(seed, 120)
    w, _ = _weights(e, 60.0)
    dofs = np.asarray(PARTITIONS[stage], np.int64)
    floor = rng.uniform(0.05, 1.0, len(dofs))
    u = np.random.default_rng(seed + 10).random()
    z = rng.standard_normal((len(x), len(dofs)))
    x_new, e_res, chol = resample_diffuse(x, e, w, u, z, dofs, N_BONES, 0.6, floor)

    idx = systematic_resample(w, np.random.default_rng(seed + 10))      # the same offset u
    np.testing.assert_array_equal(e_res, e[idx])
    chol_ref = particle_diffusion(x[idx], dofs, 0.6, floor)
    np.testing.assert_allclose(chol, chol_ref, rtol=1e-9, atol=1e-9)
    ref = x[idx].copy()
    ref[:, dofs] += z @ chol_ref.T
    ref[:, :N_BONES] = wrap_deg(ref[:, :N_BONES])
    np.testing.assert_allclose(wrap_deg(x_new[:, :N_BONES] - ref[:, :N_BONES]), 0.0, atol=1e-9)
    np.testing.assert_allclose(x_new[:, N_BONES:], ref[:, N_BONES:], rtol=1e-12, atol=1e-9)
    others = np.setdiff1d(np.arange(N_DOF), dofs)
    np.testing.assert_array_equal(x_new[:, others], x[idx][:, others])   # other DOF untouched


def test_resample_diffuse_with_a_zero_floor_on_a_collapsed_cloud_raises():
    x = np.zeros((10, N_DOF))
    dofs = np.asarray(PARTITIONS["legs"], np.int64)
    with pytest.raises(np.linalg.LinAlgError):
        resample_diffuse(x, np.zeros(10), np.full(10, 0.1), 0.5, np.zeros((10, 4)), dofs, N_BONES, 0.6,
                         np.zeros(4))
