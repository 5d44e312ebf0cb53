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
from ._quadratic import wrapped_half_quadratic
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
        return self.energy_from_prediction(x, self.predict(x_prev, x_prev2))

    def energy_from_prediction(self, x, prediction) -> np.ndarray:
        """:meth:`energy` given the prediction ``predict(x_prev, x_prev2)`` (a frame's objective
        computes it once for all its calls)."""
        return wrapped_half_quadratic(x, prediction, self.noise.precision)


def clip_matrices(clips: list[np.ndarray], center: np.ndarray | float = 0.0
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stack clips into U (targets), V (lagged inputs) and a clip id per column (Eq. 9-11).

    Parameters
    ----------
    clips : list of (L, m) arrays, L >= 3, angles in degrees (clips shorter than 3 are skipped)
    center : (m,) angles subtracted (wrapped) before stacking

    Returns
    -------
    U : (m, n), V : (2m + 1, n) (the last row is ones, for the intercept), group : (n,)
    """
    stacked = _equal_clips(clips)
    if stacked is not None:
        return _stacked_clip_matrices(stacked, np.arange(len(clips)), center)
    us, vs, gs = [], [], []
    for g, c in enumerate(clips):
        c = np.asarray(c, float)
        if c.ndim != 2 or len(c) < 3:
            continue
        # Deviations from the centre, continuous along the clip (unwrapped).
        c = np.rad2deg(_unwrap(np.deg2rad(wrap_deg(c - center)), axis=0))
        us.append(c[2:].T)
        vs.append(np.vstack([c[1:-1].T, c[:-2].T, np.ones((1, len(c) - 2))]))
        gs.append(np.full(len(c) - 2, g))
    if not us:
        raise PftrackError("an AR(2) fit needs at least one clip of three or more poses")
    return np.hstack(us), np.hstack(vs), np.concatenate(gs)


def _equal_clips(clips) -> np.ndarray | None:
    """The clips as one (n, L, m) float array when all are 2-D, usable (L >= 3) and of one shape.

    A local region's clips are (all but at the shortest sequences) 2l + 1 poses
    each, so the fit can treat them as one array instead of looping over them.
    """
    if isinstance(clips, np.ndarray) and clips.ndim == 3 and clips.shape[1] >= 3:
        return np.asarray(clips, float)
    if len(clips) == 0:
        return None
    shape = np.shape(clips[0])
    if len(shape) != 2 or shape[0] < 3 or any(np.shape(c) != shape for c in clips):
        return None
    return np.asarray(np.stack([np.asarray(c) for c in clips]), float)


def _stacked_clip_matrices(X: np.ndarray, ids: np.ndarray, center) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`clip_matrices` of the (n, L, m) clips ``X`` (ids: each clip's group), without a loop.

    The same element-wise operations per clip as the loop, in the same column
    order (clip by clip, time within a clip), so the matrices are bit-identical.
    """
    n, L, m = X.shape
    c = np.rad2deg(_unwrap(np.deg2rad(wrap_deg(X - center)), axis=1))
    U = c[:, 2:].reshape(-1, m).T
    V = np.empty((2 * m + 1, n * (L - 2)))
    V[:m] = c[:, 1:-1].reshape(-1, m).T
    V[m:2 * m] = c[:, :-2].reshape(-1, m).T
    V[2 * m] = 1.0
    return U, V, np.repeat(ids, L - 2)


def _unwrap(p: np.ndarray, axis: int) -> np.ndarray:
    """``np.unwrap(p, axis=axis)`` of float radians, bit for bit.

    A clip's deviations from its centre never jump by pi between frames, and then
    np.unwrap's corrections are all zero and it returns ``p`` with zero added to every
    value but the first (so a -0.0 there becomes +0.0): that, without its modulo pass.
    """
    p = np.asarray(p, dtype=float)
    if not (np.abs(np.diff(p, axis=axis)) < np.pi).all():
        return np.unwrap(p, axis=axis)
    up = p.copy()
    rest = [slice(None)] * p.ndim
    rest[axis] = slice(1, None)
    rest = tuple(rest)
    up[rest] = p[rest] + 0.0
    return up


def _solve_gram(G, P, lam, C0):
    """C = (P + lam C0)(G + lam I)^-1 from the Grams G = V V^T and P = U V^T."""
    return np.linalg.solve(G + lam * np.eye(len(G)), (P + lam * C0).T).T  # G is symmetric


def constant_velocity(m: int) -> np.ndarray:
    """C0 = (2I, -I, 0): x_t = 2 x_{t-1} - x_{t-2}, no intercept."""
    return np.hstack([2.0 * np.eye(m), -np.eye(m), np.zeros((m, 1))])


_C0_CACHE: dict[int, np.ndarray] = {}


def _constant_velocity_cached(m: int) -> np.ndarray:
    """:func:`constant_velocity` kept per m, read-only (the fit only reads it)."""
    c0 = _C0_CACHE.get(m)
    if c0 is None:
        c0 = _C0_CACHE[m] = constant_velocity(m)
        c0.flags.writeable = False
    return c0


def fit_ar2(clips: list[np.ndarray], lambdas=DEFAULT_LAMBDAS, folds: int = DEFAULT_FOLDS,
            noise_min_std: float | np.ndarray = DEFAULT_NOISE_MIN_STD) -> ARModel:
    """Fit an AR(2) model to motion clips, the regulariser chosen by K-fold cross-validation.

    Folds hold out whole clips (neighbouring columns of one clip are not
    independent). With fewer clips than folds, leave-one-clip-out; with one
    clip, the largest lambda of the grid (the model stays near constant velocity).

    Parameters
    ----------
    clips : list of (L, m) arrays (or one (n, L, m) array), angles in degrees
    lambdas : the regularisers to choose from
    folds : K of the cross-validation
    noise_min_std : degrees added in quadrature to the residual covariance Q (one, or one per angle)

    Returns
    -------
    ARModel
    """
    stacked = _equal_clips(clips)
    if stacked is not None:
        # The centre from the clips as given: the mean's summation order follows the memory
        # order of the stacked poses (a database loaded from .npz is Fortran-ordered), and
        # np.vstack keeps it, as the loop below does, so both paths give the same bits.
        flat = stacked.reshape(-1, stacked.shape[2]) if isinstance(clips, np.ndarray) else np.vstack(clips)
        center = circular_mean_deg(np.asarray(flat, float), axis=0)
        U, V, group = _stacked_clip_matrices(stacked, np.arange(len(stacked)), center)
    else:
        usable = [np.asarray(c, float) for c in clips if np.ndim(c) == 2 and len(c) >= 3]
        center = circular_mean_deg(np.vstack(usable), axis=0) if usable else 0.0
        U, V, group = clip_matrices(clips, center)
    m = U.shape[0]
    C0 = _constant_velocity_cached(m)
    # The stacked clips' ids are 0..n-1 each repeated: np.unique and the rank search would
    # give them back unchanged.
    ids = np.arange(len(stacked)) if stacked is not None else np.unique(group)
    lambdas = [float(x) for x in lambdas]
    if len(ids) >= 2:
        n_folds = min(folds, len(ids))
        # Fold of each usable clip by its rank among them, then of each column.
        fold = (group if stacked is not None else np.searchsorted(ids, group)) % n_folds
        errs, G, P = _cv_errors(U, V, fold, n_folds, np.array(lambdas), C0)
        best = int(np.argmin(errs))
        lam, cv_error = lambdas[best], errs[best]
    else:
        lam, cv_error = max(lambdas), float("nan")
        G, P = V @ V.T, U @ V.T
    C = _solve_gram(G, P, lam, C0)
    res = U - C @ V
    Q = res @ res.T / max(res.shape[1] - 1, 1)
    noise = GaussianPrior.from_cov(np.zeros(m), regularise_cov(Q, min_std=noise_min_std))
    return ARModel(A=C[:, :m], B=C[:, m:2 * m], center=np.asarray(center, float),
                   intercept=C[:, 2 * m].copy(), noise=noise, lam=lam, cv_error=cv_error)


def _cv_errors(U, V, fold, n_folds, lambdas, C0) -> tuple[list[float], np.ndarray, np.ndarray]:
    """Mean held-out squared error per angle of each lambda by K-fold cross-validation, and the
    whole data's Grams (V V^T, U V^T) for the final fit.

    Each fold's test Grams are formed once; a fold's training Grams are the whole data's minus
    its own, and all (fold, lambda) systems are solved in one batched call. When the folds hold
    equally many columns (the tracker's regions: 60 clips of one length in 5 folds), the folds'
    products and held-out residuals are batched too, so the fit makes a dozen array calls
    instead of some sixty (docs/performance.md, "The per-frame bookkeeping in fewer passes").
    """
    m, m2 = U.shape[0], V.shape[0]
    order = np.argsort(fold, kind="stable")
    counts = np.bincount(fold, minlength=n_folds)
    Us, Vs = U[:, order], V[:, order]
    if np.all(counts == counts[0]):
        Uf = Us.reshape(m, n_folds, -1).transpose(1, 0, 2)        # (F, m, c): fold f's columns
        Vf = Vs.reshape(m2, n_folds, -1).transpose(1, 0, 2)
        VfT = Vf.transpose(0, 2, 1)
        G_te, P_te = Vf @ VfT, Uf @ VfT
    else:
        ends = np.cumsum(counts)
        Uf = [Us[:, e - c:e] for c, e in zip(counts, ends)]
        Vf = [Vs[:, e - c:e] for c, e in zip(counts, ends)]
        G_te = np.stack([v @ v.T for v in Vf])
        P_te = np.stack([u @ v.T for u, v in zip(Uf, Vf)])
    G, P = G_te.sum(axis=0), P_te.sum(axis=0)
    Gtr = (G - G_te)[:, None] + lambdas[:, None, None] * np.eye(m2)     # (F, lam, m2, m2)
    Rtr = (P - P_te)[:, None] + lambdas[:, None, None] * C0              # (F, lam, m, m2)
    C = np.linalg.solve(Gtr, Rtr.transpose(0, 1, 3, 2)).transpose(0, 1, 3, 2)
    if isinstance(Vf, np.ndarray):
        res = Uf[:, None] - C @ Vf[:, None]                            # (F, lam, m, c)
        sq = np.einsum("flij,flij->l", res, res)
    else:
        sq = np.zeros(len(lambdas))
        for f in range(n_folds):
            res = Uf[f][None] - C[f] @ Vf[f]
            sq += (res * res).reshape(len(lambdas), -1).sum(axis=1)
    return [float(x) / U.size for x in sq], G, P


def region_clips(db_angles: np.ndarray, seq_start: np.ndarray, seq_len: np.ndarray,
                 rows: np.ndarray, half: int = DEFAULT_HALF_CLIP, n_angles: int = 10) -> list[np.ndarray]:
    """The 2l+1-pose clip T_k around each region row, inside its own sequence.

    A clip that would run past either end of its sequence is shifted to fit
    (so every clip has 2l+1 poses when the sequence is that long).
    """
    rows = np.asarray(rows, int)
    L = 2 * half + 1
    s, n = np.asarray(seq_start)[rows].astype(int), np.asarray(seq_len)[rows].astype(int)
    lo = np.minimum(np.maximum(rows - half, s), np.maximum(s + n - L, s))
    hi = np.minimum(lo + L, s + n)
    # Views (not one gathered copy): they keep db_angles' memory order, which fixes the
    # summation order of the fit's circular mean (see fit_ar2).
    return [db_angles[a:b, :n_angles] for a, b in zip(lo.tolist(), hi.tolist())]


def region_clip_array(db_angles: np.ndarray, seq_start: np.ndarray, seq_len: np.ndarray,
                      rows: np.ndarray, half: int = DEFAULT_HALF_CLIP, n_angles: int = 10) -> np.ndarray | None:
    """:func:`region_clips` as one (n, 2l+1, n_angles) C-ordered array, or None.

    None when some clip is shorter than 2l + 1 poses (a short sequence), or when
    ``db_angles`` is not C-ordered: :func:`fit_ar2` takes its centre from the clips in
    their memory order (np.vstack of the views keeps a Fortran order), so only the
    C-ordered array gives the same bits as the list of views.
    """
    rows = np.asarray(rows, int)
    L = 2 * half + 1
    if not db_angles.flags.c_contiguous or db_angles.ndim != 2 or not len(rows):
        return None
    s, n = np.asarray(seq_start)[rows].astype(int), np.asarray(seq_len)[rows].astype(int)
    if n.min() < L:
        return None
    lo = np.minimum(np.maximum(rows - half, s), s + n - L)
    return np.ascontiguousarray(np.asarray(db_angles[lo[:, None] + np.arange(L), :n_angles], float))


def fit_global_ar2(db, lambdas=DEFAULT_LAMBDAS, folds: int = DEFAULT_FOLDS,
                   noise_min_std: float | np.ndarray = DEFAULT_NOISE_MIN_STD) -> ARModel:
    """The global AR(2) baseline (GD): one model from every sequence of the training database."""
    clips = [db.angles[s.start:s.start + s.n_frames, :10] for s in db.sequences if s.n_frames >= 3]
    return fit_ar2(clips, lambdas=lambdas, folds=folds, noise_min_std=noise_min_std)
