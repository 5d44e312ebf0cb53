"""The local static prior p_s(x_t) = N(r_t, R_t) over the joint angles (paper Eq. 3).

The mean is the circular mean of the local region's joint angles; the
covariance is that of the wrapped deviations from it. A local region of 60
similar poses can have a nearly singular covariance (a joint that barely moves
in that phase of the cycle), so it is shrunk toward its diagonal and floored
at ``min_std`` degrees: the energy stays finite and its curvature bounded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..angles import circular_mean_deg, wrap_deg
from ..errors import PftrackError
from ._quadratic import wrapped_half_quadratic

DEFAULT_MIN_STD = 1.0  # degrees
DEFAULT_SHRINKAGE = 0.1


@dataclass
class GaussianPrior:
    """A Gaussian over angles in degrees, with its precomputed inverse.

    Attributes
    ----------
    mean : (m,) degrees
    cov : (m, m) degrees^2, regularised
    precision : (m, m) inverse of ``cov``
    log_det : float, log determinant of ``cov``
    """

    mean: np.ndarray
    cov: np.ndarray
    precision: np.ndarray
    log_det: float

    @classmethod
    def from_cov(cls, mean, cov) -> "GaussianPrior":
        cov = np.asarray(cov, float)
        chol = np.linalg.cholesky(cov)
        inv_chol = np.linalg.inv(chol)
        return cls(np.asarray(mean, float), cov, inv_chol.T @ inv_chol,
                   float(2.0 * np.log(np.diag(chol)).sum()))

    def energy(self, x) -> np.ndarray:
        """Half the squared Mahalanobis distance of (..., m) angles, differences wrapped.

        This is the negative log density up to a constant (Eq. 18).
        """
        return wrapped_half_quadratic(x, self.mean, self.precision)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, m) draws, wrapped to (-180, 180]."""
        return wrap_deg(rng.multivariate_normal(self.mean, self.cov, size=n, method="cholesky"))


def regularise_cov(cov: np.ndarray, min_std: float | np.ndarray = DEFAULT_MIN_STD,
                   shrinkage: float = DEFAULT_SHRINKAGE) -> np.ndarray:
    """Shrink a covariance toward its diagonal and floor its eigen-spread.

    ``(1 - s) C + s diag(C) + diag(min_std^2)`` is positive definite for any
    positive semi-definite C and positive floors, so it always has a Cholesky factor.
    ``min_std`` is one floor for every angle or one per angle.
    """
    cov = np.asarray(cov, float)
    cov = 0.5 * (cov + cov.T)
    diag = np.diag(np.clip(np.diag(cov), 0.0, None))
    if np.ndim(min_std) == 0:
        floor = (min_std ** 2) * np.eye(len(cov))
    else:
        floor = np.diag(np.asarray(min_std, float) ** 2)
    return (1.0 - shrinkage) * cov + shrinkage * diag + floor


def fit_static_prior(angles_deg: np.ndarray, min_std: float | np.ndarray = DEFAULT_MIN_STD,
                     shrinkage: float = DEFAULT_SHRINKAGE) -> GaussianPrior:
    """Fit N(r_t, R_t) to the poses of a local region.

    Parameters
    ----------
    angles_deg : (n, m) array
        Joint angles of the region's examples (m = 10 for the paper's x).
    min_std : float or (m,) array
        Degrees added in quadrature to every angle's variance (or to each its own).
    shrinkage : float
        Weight of the covariance's diagonal against the full covariance.
    """
    a = np.asarray(angles_deg, float)
    if a.ndim != 2 or len(a) < 1:
        raise PftrackError(f"a static prior needs an (n, m) array of angles, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise PftrackError("a static prior cannot be fitted to NaN or infinite angles")
    mean = circular_mean_deg(a, axis=0)
    d = wrap_deg(a - mean)
    cov = d.T @ d / max(len(a) - 1, 1)
    return GaussianPrior.from_cov(mean, regularise_cov(cov, min_std, shrinkage))
