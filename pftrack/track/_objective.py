"""numba kernel of the objective's own work around the likelihood: O from E_lik in one pass.

:meth:`pftrack.track.objective.Objective.__call__` is called about seventeen times a frame
(four layers of the partitioned search, two calls per compass sweep). Around its likelihood
the NumPy route (:meth:`~pftrack.track.objective.Objective.energy_numpy`, the reference,
compared bit for bit in ``tests/test_objective_kernel.py``) made some twenty array calls:
the two wrapped Gaussian energies, Huber's loss of each, the weighted sum and the finite
test, a few microseconds each on this machine whatever the size of the layer. The kernel
makes the same operations on every value, in the same order:

- E_static and E_dyn by :func:`pftrack.local._quadratic._wrapped_half_quadratic_kernel`
  (the einsum's own order, see that module), E_dyn zero without dynamics;
- Huber's loss as :func:`pftrack.track.objective.huber_energy` takes it: all values within
  the quadratic limit (``max <= limit``, which a NaN fails) keep themselves, else each value
  goes through the square-root test ``sqrt(2 max(E, 0)) <= k`` with ``np.maximum``'s NaN rule;
- ``a E_lik + b E_static + c E_dyn`` left to right, and +inf where that is not finite.
"""

from __future__ import annotations

import numba
import numpy as np

from ..local._quadratic import _wrapped_half_quadratic_kernel


@numba.njit(cache=True)
def _huber_inplace(e, k, limit):
    n = e.shape[0]
    quadratic = n > 0
    for r in range(n):
        if not e[r] <= limit:       # a NaN fails too, as it fails the reference's e.max() <= limit
            quadratic = False
            break
    if quadratic:
        return
    half_kk = 0.5 * k * k
    for r in range(n):
        v = e[r]
        m = v if (v >= 0.0 or v != v) else 0.0      # np.maximum(v, 0.0): NaN wins
        d = np.sqrt(2.0 * m)
        if not d <= k:
            e[r] = k * d - half_kk


@numba.njit(cache=True)
def _objective_kernel(x, e_lik, prior_mean, prior_prec, dyn_pred, dyn_prec, has_dyn, robust, k, limit,
                      a, b, c, dT, e_static, e_dyn, out):
    # x: (n, m) joint angles (a strided view of the states is fine); dT: (m, n) scratch.
    n = x.shape[0]
    _wrapped_half_quadratic_kernel(x, prior_mean, prior_prec, dT, e_static)
    if has_dyn:
        _wrapped_half_quadratic_kernel(x, dyn_pred, dyn_prec, dT, e_dyn)
    else:
        for r in range(n):
            e_dyn[r] = 0.0
    if robust:
        _huber_inplace(e_static, k, limit)
        _huber_inplace(e_dyn, k, limit)
    for r in range(n):
        o = a * e_lik[r] + b * e_static[r] + c * e_dyn[r]
        out[r] = o if np.isfinite(o) else np.inf


def objective_energies(x, e_lik, prior_mean, prior_prec, dyn_pred, dyn_prec, weights,
                       robust_k: float | None, limit: float) -> np.ndarray:
    """O = a E_lik + b E_static + c E_dyn of each row, +inf where not finite.

    Parameters
    ----------
    x : (n, m) float64
        Joint angles of the states (degrees; a strided view is read in place).
    e_lik : (n,) float64
        The likelihood's energies of the same states.
    prior_mean, prior_prec : (m,), (m, m) float64
        The static prior's mean and precision.
    dyn_pred, dyn_prec : (m,), (m, m) float64, or None
        The dynamics' prediction and noise precision; None: no E_dyn (zero).
    weights : (a, b, c)
    robust_k : float or None
        Huber's threshold (Mahalanobis); None: Gaussian energies.
    limit : float
        ``pftrack.track.objective._quadratic_limit(robust_k)`` (ignored without ``robust_k``).

    Returns
    -------
    (n,) numpy.ndarray
    """
    x = np.asarray(x, dtype=np.float64)
    n, m = x.shape
    e_lik = np.asarray(e_lik, dtype=np.float64)
    pm = np.ascontiguousarray(prior_mean, dtype=np.float64)
    pp = np.ascontiguousarray(prior_prec, dtype=np.float64)
    if e_lik.shape != (n,) or pm.shape != (m,) or pp.shape != (m, m):
        raise ValueError(f"objective_energies: states {x.shape}, energies {e_lik.shape}, prior "
                         f"{pm.shape} / {pp.shape} do not match")
    has_dyn = dyn_pred is not None
    if has_dyn:
        dp = np.ascontiguousarray(dyn_pred, dtype=np.float64)
        dq = np.ascontiguousarray(dyn_prec, dtype=np.float64)
        if dp.shape != (m,) or dq.shape != (m, m):
            raise ValueError(f"objective_energies: dynamics {dp.shape} / {dq.shape} for {m} angles")
    else:
        dp, dq = pm, pp
    a, b, c = (float(w) for w in weights)
    robust = robust_k is not None
    out = np.empty(n)
    if n:
        _objective_kernel(x, e_lik, pm, pp, dp, dq, has_dyn, robust, float(robust_k) if robust else 0.0,
                          float(limit) if robust else 0.0, a, b, c, np.empty((m, n)), np.empty(n),
                          np.empty(n), out)
    return out
