"""Second-order Gaussian autoregressive dynamics (paper Eq. 1-2, 8-12), local and global.

x_t = A x_{t-1} + B x_{t-2} + v_t, v_t ~ N(0, Q). With C = (A B) and
x~_t = (x_{t-1}, x_{t-2}), the clips around the local region's examples give
U = C V (Eq. 9-12), solved by regularised least squares:

    C = argmin ||U - C V||^2 + lambda ||C - C0||^2 = (U V^T + lambda C0)(V V^T + lambda I)^-1

The ridge pulls toward the constant-velocity model C0 = (2I, -I) rather than
toward zero: with angles in degrees a ridge toward C = 0 would shrink every
prediction toward 0 degrees, while constant velocity is the natural default
for a smooth motion and is what the fit falls back on when a clip set is too
small. lambda is chosen by K-fold cross-validation over the clips, Q is the
(regularised) covariance of the residuals.

The model is fitted on deviations from a centre c, the circular mean of the
clips' poses, with an intercept d: x_t - c = A (x_{t-1} - c) + B (x_{t-2} - c)
+ d + v_t, every difference wrapped. The centre keeps the regression away
from the ±180 wrap; the intercept makes the fit equivariant under a rotation
of the angles (without it an AR(2) is only equivariant when A + B = I, so the
same motion near the wrap or away from it, or with another mean angle, would
get different models). The ridge pulls d toward 0, so at large lambda the
model is constant velocity about the centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..angles import circular_mean_deg, wrap_deg
from ..errors import PftrackError
from .prior import GaussianPrior, regularise_cov

DEFAULT_LAMBDAS = tuple(10.0 ** np.arange(-2.0, 5.0))
DEFAULT_FOLDS = 5
DEFAULT_HALF_CLIP = 5  # l: clips of 2l + 1 = 11 poses
DEFAULT_NOISE_MIN_STD = 0.5  # degrees


@dataclass
class ARModel:
    """A fitted AR(2) model over m angles.

    Attributes
    ----------
    A, B : (m, m)
    center : (m,) the angles the model is centred on (degrees)
    intercept : (m,) the intercept d (degrees)
    noise : GaussianPrior with zero mean and covariance Q
    lam : the regulariser chosen by cross-validation
    cv_error : mean held-out squared error per angle at ``lam`` (degrees^2)
    """

    A: np.ndarray
    B: np.ndarray
    center: np.ndarray
    intercept: np.ndarray
    noise: GaussianPrior
    lam: float
    cv_error: float

    def predict(self, x_prev, x_prev2) -> np.ndarray:
        """y_t = c + A (x_{t-1} - c) + B (x_{t-2} - c) + d, differences wrapped."""
        d1 = wrap_deg(np.asarray(x_prev, float) - self.center)
        d2 = wrap_deg(np.asarray(x_prev2, float) - self.center)
        return wrap_deg(self.center + d1 @ self.A.T + d2 @ self.B.T + self.intercept)

    def energy(self, x, x_prev, x_prev2) -> np.ndarray:
        """E_dyn (Eq. 19): half the squared Mahalanobis distance of x from the prediction under Q."""
        y = self.predict(x_prev, x_prev2)
        d = wrap_deg(np.asarray(x, float) - y)
        return 0.5 * np.einsum("...i,ij,...j->...", d, self.noise.precision, d)


def clip_matrices(clips: list[np.ndarray], center: np.ndarray | float = 0.0
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stack clips into U (targets), V (lagged inputs) and a clip id per column (Eq. 9-11).

    Parameters
    ----------
    clips : list of (L, m) arrays, L >= 3, angles in degrees
    center : (m,) angles subtracted (wrapped) before stacking

    Returns
    -------
    U : (m, n), V : (2m + 1, n) (the last row is ones, for the intercept), group : (n,)
    """
    us, vs, gs = [], [], []
    for g, c in enumerate(clips):
        c = np.asarray(c, float)
        if c.ndim != 2 or len(c) < 3:
            continue
        # Deviations from the centre, continuous along the clip (unwrapped).
        c = np.rad2deg(np.unwrap(np.deg2rad(wrap_deg(c - center)), axis=0))
        us.append(c[2:].T)
        vs.append(np.vstack([c[1:-1].T, c[:-2].T, np.ones((1, len(c) - 2))]))
        gs.append(np.full(len(c) - 2, g))
    if not us:
        raise PftrackError("an AR(2) fit needs at least one clip of three or more poses")
    return np.hstack(us), np.hstack(vs), np.concatenate(gs)


def _solve(U, V, lam, C0):
    m2 = V.shape[0]
    G = V @ V.T + lam * np.eye(m2)
    R = U @ V.T + lam * C0
    return np.linalg.solve(G, R.T).T  # G is symmetric: C = R G^-1


def constant_velocity(m: int) -> np.ndarray:
    """C0 = (2I, -I, 0): x_t = 2 x_{t-1} - x_{t-2}, no intercept."""
    return np.hstack([2.0 * np.eye(m), -np.eye(m), np.zeros((m, 1))])


def fit_ar2(clips: list[np.ndarray], lambdas=DEFAULT_LAMBDAS, folds: int = DEFAULT_FOLDS,
            noise_min_std: float = DEFAULT_NOISE_MIN_STD) -> ARModel:
    """Fit an AR(2) model to motion clips, the regulariser chosen by K-fold cross-validation.

    Folds hold out whole clips (neighbouring columns of one clip are not
    independent). With fewer clips than folds, leave-one-clip-out; with one
    clip, the largest lambda of the grid (the model stays near constant velocity).
    """
    usable = [np.asarray(c, float) for c in clips if np.ndim(c) == 2 and len(c) >= 3]
    center = circular_mean_deg(np.vstack(usable), axis=0) if usable else 0.0
    U, V, group = clip_matrices(clips, center)
    m = U.shape[0]
    C0 = constant_velocity(m)
    ids = np.unique(group)
    lambdas = [float(x) for x in lambdas]
    if len(ids) >= 2:
        n_folds = min(folds, len(ids))
        fold_of = {g: i % n_folds for i, g in enumerate(ids)}
        fold = np.array([fold_of[g] for g in group])
        errs = []
        for lam in lambdas:
            sq = 0.0
            for f in range(n_folds):
                tr, te = fold != f, fold == f
                C = _solve(U[:, tr], V[:, tr], lam, C0)
                sq += float(((U[:, te] - C @ V[:, te]) ** 2).sum())
            errs.append(sq / U.size)
        best = int(np.argmin(errs))
        lam, cv_error = lambdas[best], errs[best]
    else:
        lam, cv_error = max(lambdas), float("nan")
    C = _solve(U, V, lam, C0)
    res = U - C @ V
    Q = res @ res.T / max(res.shape[1] - 1, 1)
    noise = GaussianPrior.from_cov(np.zeros(m), regularise_cov(Q, min_std=noise_min_std))
    return ARModel(A=C[:, :m], B=C[:, m:2 * m], center=np.asarray(center, float),
                   intercept=C[:, 2 * m].copy(), noise=noise, lam=lam, cv_error=cv_error)


def region_clips(db_angles: np.ndarray, seq_start: np.ndarray, seq_len: np.ndarray,
                 rows: np.ndarray, half: int = DEFAULT_HALF_CLIP, n_angles: int = 10) -> list[np.ndarray]:
    """The 2l+1-pose clip T_k around each region row, inside its own sequence.

    A clip that would run past either end of its sequence is shifted to fit
    (so every clip has 2l+1 poses when the sequence is that long).
    """
    clips = []
    L = 2 * half + 1
    for r in np.asarray(rows, int):
        s, n = int(seq_start[r]), int(seq_len[r])
        lo = min(max(r - half, s), max(s + n - L, s))
        hi = min(lo + L, s + n)
        clips.append(db_angles[lo:hi, :n_angles])
    return clips


def fit_global_ar2(db, lambdas=DEFAULT_LAMBDAS, folds: int = DEFAULT_FOLDS,
                   noise_min_std: float = DEFAULT_NOISE_MIN_STD) -> ARModel:
    """The global AR(2) baseline (GD): one model from every sequence of the training database."""
    clips = [db.angles[s.start:s.start + s.n_frames, :10] for s in db.sequences if s.n_frames >= 3]
    return fit_ar2(clips, lambdas=lambdas, folds=folds, noise_min_std=noise_min_std)
