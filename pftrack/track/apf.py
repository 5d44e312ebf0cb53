"""Annealed particle search (Deutscher, Blake and Reid 2000) for the per-frame MAP pose.

Layer by layer the particles are weighted by exp(-beta_l O), beta_l chosen so
that the effective sample size is ``ess_fraction`` x P (solved with
``scipy.optimize.brentq`` on the log weights), resampled systematically and
diffused with a spread that shrinks from layer to layer. All particles of a
layer are scored in one call of the objective (one parallel numba likelihood
call). The estimate is the best particle seen (the MAP particle); the last
layer's weighted particles give the posterior mean and per-DOF spread.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..angles import circular_mean_deg, wrap_deg
from ..errors import PftrackError
from ..pose import N_BONES
from .resampling import normalise_log_weights, systematic_resample

DEFAULT_PARTICLES = 300
DEFAULT_LAYERS = 5
DEFAULT_ESS_FRACTION = 0.5
DEFAULT_SHRINK = 0.6  # diffusion spread factor applied once per layer
_BETA_MAX = 1e12
_FLOAT_MAX = np.finfo(float).max


@dataclass
class APFResult:
    """Outcome of one frame's annealed search.

    Attributes
    ----------
    state : (16,) the MAP particle
    energy : its objective value
    mean : (16,) weighted mean of the last layer (angles circular)
    std : (16,) weighted per-DOF standard deviation of the last layer
    betas : inverse temperatures of the layers
    evaluations : number of particles scored
    degenerate : True if some layer's energies were all equal or all invalid
    """

    state: np.ndarray
    energy: float
    mean: np.ndarray
    std: np.ndarray
    betas: list[float]
    evaluations: int
    degenerate: bool


def solve_beta(energies: np.ndarray, target_ess: float) -> float:
    """Inverse temperature beta >= 0 with ESS(exp(-beta E)) = target_ess.

    ESS decreases from P at beta = 0 towards the number of minimum-energy
    particles; if that number is at least the target (flat energies) the
    largest bracket value is returned.
    """
    e = np.asarray(energies, float)
    finite = np.isfinite(e)
    if np.count_nonzero(finite) <= 1:
        return 0.0
    ef = e[finite]
    with np.errstate(over="ignore"):
        d = ef - ef.min()
    # A spread beyond the float range (energies near +-1e308) must not become inf.
    d = np.minimum(d, _FLOAT_MAX)
    if d.max() <= 0.0:
        return 0.0
    if len(d) <= target_ess:               # the ESS at beta = 0 is the number of valid particles
        return 0.0
    # g is evaluated about eight times a layer: its passes write into two buffers, and the
    # underflow of the far particles' weights is silenced once for the whole solve (an
    # errstate per pass cost as much as the arithmetic).
    w, w2 = np.empty_like(d), np.empty_like(d)
    log_target = np.log(target_ess)

    def g(u):
        # log ESS(e^u) - log target and its slope in u = log beta (closed form: no extra pass).
        beta = np.exp(u)
        np.multiply(d, -beta, out=w)
        np.exp(w, out=w)                   # d.min() == 0: the largest weight is 1, no overflow
        np.multiply(w, w, out=w2)
        s1, s2 = w.sum(), w2.sum()
        m1, m2 = (d @ w) / s1, (d @ w2) / s2
        return 2.0 * np.log(s1) - np.log(s2) - log_target, beta * 2.0 * (m2 - m1)

    with np.errstate(under="ignore"):
        return _solve_log_beta(g, 1.0 / _median_positive(d))


def _median_positive(d: np.ndarray) -> float:
    """``float(np.median(d[d > 0]))`` for finite ``d``, by one partition (np.median's own
    selection and mean of the middle pair, without its NaN handling: the same value)."""
    v = d[d > 0]
    n = len(v)
    if n == 0:
        return float("nan")
    h = n // 2
    if n % 2:
        return float(np.partition(v, h)[h])
    p = np.partition(v, (h - 1, h))
    return float((p[h - 1] + p[h]) / 2.0)


def _solve_log_beta(g, hi: float) -> float:
    """The root in log beta of ``g`` (:func:`solve_beta`'s), bracketed upward from ``hi``."""
    if not np.isfinite(hi) or hi <= 0.0:
        hi = np.finfo(float).tiny
    positive = None                        # the last hi where g > 0
    while g(np.log(hi))[0] > 0.0:
        positive = hi
        hi *= 4.0
        if hi > _BETA_MAX:
            return _BETA_MAX
    # g(log hi) <= 0 is known from the loop above: the lower end starts one step down
    # instead of evaluating g at hi a second time (the same value, so the same bracket).
    lo = hi / 4.0
    # When the loop above went up (at the tracker's energies, always once), lo is exactly its
    # last hi (a factor of 4 is exact), where g > 0 is known: the loop below would stop at once.
    if positive is None or lo != positive:
        while g(np.log(lo))[0] <= 0.0:
            lo /= 4.0
    # Safeguarded Newton in log beta (log ESS is smooth and decreasing in it): a few O(P) steps,
    # where a bracketing root finder on ESS itself takes tens of passes.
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


def _energies(objective, x) -> np.ndarray:
    # NaN would win np.argmin and never lose a comparison: it counts as invalid (+inf).
    e = np.asarray(objective(x), float)
    return np.where(np.isnan(e), np.inf, e)


def _weighted_stats(states, w):
    mean = np.empty(states.shape[1])
    mean[:N_BONES] = circular_mean_deg(states[:, :N_BONES], axis=0, weights=w)
    mean[N_BONES:] = w @ states[:, N_BONES:]
    dev = states - mean
    dev[:, :N_BONES] = wrap_deg(dev[:, :N_BONES])
    std = np.sqrt(np.clip(w @ (dev * dev), 0.0, None))
    return mean, std


def annealed_search(objective, mean: np.ndarray, cov: np.ndarray, rng: np.random.Generator,
                    n_particles: int = DEFAULT_PARTICLES, n_layers: int = DEFAULT_LAYERS,
                    ess_fraction: float = DEFAULT_ESS_FRACTION, shrink: float = DEFAULT_SHRINK,
                    min_std: np.ndarray | float = 0.05, extra: np.ndarray | None = None) -> APFResult:
    """Annealed particle search from the Gaussian proposal N(mean, cov) over the 16 DOF.

    Parameters
    ----------
    objective : callable
        (P, 16) -> (P,) energies (+inf for invalid states).
    mean : (16,) proposal mean (the initial point: AR(2) prediction, previous v, COM-moved p)
    cov : (16, 16) proposal covariance
    rng : numpy.random.Generator
    n_particles, n_layers : particle count P and number of annealing layers L
    ess_fraction : the effective sample size kept by each layer's weights, as a fraction of P
    shrink : diffusion spread factor per layer
    min_std : floor of the diffusion standard deviation per DOF
    extra : (E, 16), optional
        Additional particles put into the first layer (e.g. the initial point itself).
    """
    if n_particles < 2 or n_layers < 1:
        raise PftrackError("the annealed search needs at least 2 particles and 1 layer")
    if not 0.0 < ess_fraction < 1.0:
        raise PftrackError(f"ess_fraction must be in (0, 1), got {ess_fraction}")
    mean = np.asarray(mean, float)
    chol = np.linalg.cholesky(np.asarray(cov, float))
    x = mean + rng.standard_normal((n_particles, len(mean))) @ chol.T
    if extra is not None:
        x[: len(extra)] = extra
    x[:, :N_BONES] = wrap_deg(x[:, :N_BONES])
    e = _energies(objective, x)
    n_eval = len(x)
    best_i = int(np.argmin(e))
    best_x, best_e = x[best_i].copy(), float(e[best_i])
    floor = np.broadcast_to(np.asarray(min_std, float), mean.shape)
    betas, degenerate = [], False
    spread = np.sqrt(np.diag(cov))
    for layer in range(n_layers):
        beta = solve_beta(e, ess_fraction * n_particles)
        betas.append(beta)
        finite = np.isfinite(e)
        if not finite.any() or beta == 0.0:
            degenerate = True
        with np.errstate(invalid="ignore", over="ignore"):  # the inf entries are masked out
            log_w = np.where(finite, -beta * (e - (e[finite].min() if finite.any() else 0.0)), -np.inf)
        w = normalise_log_weights(log_w)
        if layer == n_layers - 1:
            break
        idx = systematic_resample(w, rng)
        x, e = x[idx], e[idx]
        _, layer_std = _weighted_stats(x, np.full(len(x), 1.0 / len(x)))
        spread = np.maximum(np.minimum(layer_std, spread) * shrink, floor)
        x = x + rng.standard_normal(x.shape) * spread
        x[:, :N_BONES] = wrap_deg(x[:, :N_BONES])
        e = _energies(objective, x)
        n_eval += len(x)
        i = int(np.argmin(e))
        if e[i] < best_e:
            best_x, best_e = x[i].copy(), float(e[i])
    m, s = _weighted_stats(x, w)
    return APFResult(best_x, best_e, m, s, betas, n_eval, degenerate)
