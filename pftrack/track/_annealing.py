"""numba kernels of the annealing's bookkeeping between two likelihood calls.

A layer of the partitioned search (:mod:`.partitioned`) weights its particles by
exp(-beta E) with the beta that keeps the target effective sample size, reads the
cloud's posterior mean and spread, resamples it systematically and diffuses the
stage's DOF with the resampled cloud's own covariance. In NumPy that was about sixty
array calls a layer (the Newton steps of the beta solve, the circular means, the
covariance and its Cholesky factor), a few microseconds each whatever the size of the
cloud; here each step is one pass. The NumPy functions stay as the references, and
``tests/test_annealing_kernels.py`` compares the two:

- :func:`layer_weights`: :func:`pftrack.track.apf.solve_beta` and the normalised
  weights of :func:`pftrack.track.partitioned._weights`;
- :func:`weighted_stats`: :func:`pftrack.track.apf._weighted_stats`;
- :func:`resample_diffuse`: :func:`pftrack.track.resampling.systematic_resample`, the
  gather, :func:`pftrack.track.partitioned.particle_diffusion` and the diffusion step.

They agree to rounding, not bit for bit: ``exp``, ``log`` and ``atan2`` are LLVM's here
and NumPy's own vector loops there, and sums run in a different order.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .._angle_kernels import wrap_value as _wrap

_BETA_MAX = 1e12
_FLOAT_MAX = np.finfo(np.float64).max
_TINY = np.finfo(np.float64).tiny


@numba.njit(cache=True)
def _log_ess_gap(d, u, log_target):
    # log ESS(exp(-e^u d)) - log target, and its slope in u (solve_beta's g).
    beta = math.exp(u)
    s1 = 0.0
    s2 = 0.0
    t1 = 0.0
    t2 = 0.0
    for i in range(d.shape[0]):
        w = math.exp(-beta * d[i])
        w2 = w * w
        s1 += w
        s2 += w2
        t1 += d[i] * w
        t2 += d[i] * w2
    return 2.0 * math.log(s1) - math.log(s2) - log_target, beta * 2.0 * (t2 / s2 - t1 / s1)


@numba.njit(cache=True)
def _solve_beta(d, target_ess):
    # d: the valid energies minus their minimum (>= 0, at least one 0).
    n = d.shape[0]
    pos = 0
    for i in range(n):
        if d[i] > 0.0:
            pos += 1
    if pos == 0 or n <= target_ess:
        return 0.0
    v = np.empty(pos)
    k = 0
    for i in range(n):
        if d[i] > 0.0:
            v[k] = d[i]
            k += 1
    hi = 1.0 / np.median(v)
    if not (math.isfinite(hi) and hi > 0.0):
        hi = _TINY
    log_target = math.log(target_ess)
    positive = -1.0
    while _log_ess_gap(d, math.log(hi), log_target)[0] > 0.0:
        positive = hi
        hi *= 4.0
        if hi > _BETA_MAX:
            return _BETA_MAX
    lo = hi / 4.0
    if lo != positive:
        while _log_ess_gap(d, math.log(lo), log_target)[0] <= 0.0:
            lo /= 4.0
    a = math.log(lo)
    b = math.log(hi)
    u = 0.5 * (a + b)
    for _ in range(60):
        f, slope = _log_ess_gap(d, u, log_target)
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
    return math.exp(u)


@numba.njit(cache=True)
def _layer_weights_kernel(e, target_ess, w):
    n = e.shape[0]
    n_valid = 0
    e_min = np.inf
    for i in range(n):
        if math.isfinite(e[i]):
            n_valid += 1
            e_min = min(e_min, e[i])
    if n_valid == 0:
        for i in range(n):
            w[i] = 1.0 / n
        return 0.0
    d = np.empty(n_valid)
    k = 0
    for i in range(n):
        if math.isfinite(e[i]):
            d[k] = min(e[i] - e_min, _FLOAT_MAX)
            k += 1
    beta = _solve_beta(d, target_ess) if n_valid > 1 else 0.0
    total = 0.0
    for i in range(n):
        v = 0.0
        if math.isfinite(e[i]):
            lw = -beta * (e[i] - e_min)
            if math.isfinite(lw):     # the largest log weight is 0, at the minimum
                v = math.exp(lw)
        w[i] = v
        total += v
    for i in range(n):
        w[i] /= total
    return beta


def layer_weights(e: np.ndarray, target_ess: float) -> tuple[np.ndarray, float]:
    """(normalised weights exp(-beta (E - min E)), beta) of a cloud's energies ``e``.

    beta >= 0 gives the effective sample size ``target_ess`` (0 when the energies are flat
    or too few are valid); invalid (non-finite) energies get weight 0, and with none valid
    the weights are uniform.
    """
    e = np.ascontiguousarray(e, dtype=np.float64)
    w = np.empty(len(e))
    beta = _layer_weights_kernel(e, float(target_ess), w)
    return w, float(beta)


@numba.njit(cache=True)
def _weighted_stats_kernel(x, w, n_angles, mean, std):
    n, m = x.shape
    sw = 0.0
    for i in range(n):
        sw += w[i]
    for j in range(m):
        if j < n_angles:
            s = 0.0
            c = 0.0
            for i in range(n):
                r = math.radians(x[i, j])
                s += w[i] * math.sin(r)
                c += w[i] * math.cos(r)
            mu = _wrap(math.degrees(math.atan2(s / sw, c / sw)))
        else:
            mu = 0.0
            for i in range(n):
                mu += w[i] * x[i, j]
        acc = 0.0
        for i in range(n):
            dv = x[i, j] - mu
            if j < n_angles:
                dv = _wrap(dv)
            acc += w[i] * dv * dv
        mean[j] = mu
        std[j] = math.sqrt(max(acc, 0.0))


def weighted_stats(x: np.ndarray, w: np.ndarray, n_angles: int) -> tuple[np.ndarray, np.ndarray]:
    """(mean, std) per column of the weighted particles ``x`` (P, D); the first ``n_angles``
    columns are angles in degrees (circular mean, wrapped deviations)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    mean, std = np.empty(x.shape[1]), np.empty(x.shape[1])
    _weighted_stats_kernel(x, np.ascontiguousarray(w, dtype=np.float64), int(n_angles), mean, std)
    return mean, std


@numba.njit(cache=True)
def _resample_diffuse_kernel(x, e, w, u, z, dofs, n_angles, shrink, floor, x_out, e_out, chol):
    n, m = x.shape
    nd = dofs.shape[0]
    # Systematic resampling: positions (u + i) / n against the weights' running sum, its
    # last value taken as 1 so that rounding cannot leave a position past the end.
    j = 0
    cum = w[0]
    for i in range(n):
        pos = (u + i) / n
        while j < n - 1 and cum <= pos:
            j += 1
            cum += w[j]
        for c in range(m):
            x_out[i, c] = x[j, c]
        e_out[i] = e[j]
    # The resampled cloud's covariance over the stage's DOF (angles about their circular mean).
    dev = np.empty((n, nd))
    for a in range(nd):
        col = dofs[a]
        if col < n_angles:
            s = 0.0
            c = 0.0
            for i in range(n):
                r = math.radians(x_out[i, col])
                s += math.sin(r)
                c += math.cos(r)
            mu = _wrap(math.degrees(math.atan2(s / n, c / n)))
            for i in range(n):
                dev[i, a] = _wrap(x_out[i, col] - mu)
        else:
            mu = 0.0
            for i in range(n):
                mu += x_out[i, col]
            mu /= n
            for i in range(n):
                dev[i, a] = x_out[i, col] - mu
    cov = np.empty((nd, nd))
    for a in range(nd):
        for b in range(a + 1):
            acc = 0.0
            for i in range(n):
                acc += dev[i, a] * dev[i, b]
            v = shrink * shrink * (acc / n)
            if a == b:
                v += floor[a] * floor[a]
            cov[a, b] = v
            cov[b, a] = v
    # Cholesky factor (lower), D <= 8 values: by hand.
    for a in range(nd):
        for b in range(nd):
            chol[a, b] = 0.0
    for a in range(nd):
        for b in range(a + 1):
            acc = cov[a, b]
            for k in range(b):
                acc -= chol[a, k] * chol[b, k]
            if a == b:
                if not acc > 0.0:
                    return False
                chol[a, a] = math.sqrt(acc)
            else:
                chol[a, b] = acc / chol[b, b]
    # The diffusion of the stage's DOF: z L^T, angles wrapped.
    for i in range(n):
        for a in range(nd):
            step = 0.0
            for b in range(a + 1):
                step += z[i, b] * chol[a, b]
            col = dofs[a]
            v = x_out[i, col] + step
            x_out[i, col] = _wrap(v) if col < n_angles else v
    return True


def resample_diffuse(x: np.ndarray, e: np.ndarray, w: np.ndarray, u: float, z: np.ndarray,
                     dofs: np.ndarray, n_angles: int, shrink: float,
                     floor: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One layer's move: resample the cloud systematically, then diffuse the stage's DOF.

    Parameters
    ----------
    x : (P, D) particles; e : (P,) their energies; w : (P,) normalised weights
    u : the systematic resampling's uniform offset in [0, 1)
    z : (P, len(dofs)) standard normal draws of the diffusion
    dofs : (K,) int64 columns the stage moves
    n_angles : the first ``n_angles`` columns are angles in degrees
    shrink : factor on the resampled cloud's standard deviations
    floor : (K,) minimum standard deviation per DOF

    Returns
    -------
    x_new : (P, D) the diffused particles (angles wrapped)
    e_res : (P,) the energies of the resampled particles before the diffusion
    chol : (K, K) lower Cholesky factor of shrink^2 cov + diag(floor^2)
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    dofs = np.ascontiguousarray(dofs, dtype=np.int64)
    x_out, e_out = np.empty_like(x), np.empty(len(x))
    chol = np.empty((len(dofs), len(dofs)))
    ok = _resample_diffuse_kernel(x, np.ascontiguousarray(e, dtype=np.float64),
                                  np.ascontiguousarray(w, dtype=np.float64), float(u),
                                  np.ascontiguousarray(z, dtype=np.float64), dofs, int(n_angles),
                                  float(shrink), np.ascontiguousarray(floor, dtype=np.float64),
                                  x_out, e_out, chol)
    if not ok:
        raise np.linalg.LinAlgError("the diffusion covariance is not positive definite (floor <= 0?)")
    return x_out, e_out, chol
