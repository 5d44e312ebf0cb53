"""The objective O(x, v, p) = a E_lik + b E_static + c E_dyn of the paper (Eq. 17-19)."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from ..errors import PftrackError
from ..local.dynamics import ARModel
from ..local.prior import GaussianPrior
from ..pose import N_JOINT_ANGLES
from ._objective import objective_energies

# Weights chosen on training data only (see docs/tracking.md for the procedure and figures).
DEFAULT_WEIGHTS = (30.0, 1.0, 0.3)
# The cardboard model's E_lik at the true pose is about ten times the deformable one's (rigid
# trapezoids cannot follow the silhouette), so the same a would drown the priors: its a is
# chosen on the same training sequences by the ``cardboard_weights`` sweep of the tuning command.
CARDBOARD_WEIGHTS = (4.0, 1.0, 0.3)


def default_weights(kind: str) -> tuple[float, float, float]:
    """The default (a, b, c) for a body model kind (``deformable`` or ``cardboard``)."""
    return CARDBOARD_WEIGHTS if kind == "cardboard" else DEFAULT_WEIGHTS


def huber_energy(energy, k: float) -> np.ndarray:
    """Huber's loss of a Gaussian energy ``E = d^2 / 2`` (d the Mahalanobis distance).

    Equal to ``E`` for ``d <= k`` and ``k d - k^2 / 2`` beyond, so a pose that the
    silhouette supports but the local models (learned from other people) find
    unlikely pays a linear, not a quadratic, price.

    Parameters
    ----------
    energy : array_like
        Gaussian energies (non-negative).
    k : float
        Mahalanobis distance where the loss turns linear.

    Returns
    -------
    numpy.ndarray
    """
    e = np.asarray(energy, float)
    limit = _quadratic_limit(k)
    if e.size and e.max() <= limit:
        # Most of a search's states lie within k of the local models: one comparison says so,
        # and there is no linear branch to form.
        return e.copy()
    d = np.sqrt(2.0 * np.maximum(e, 0.0))
    return np.where(d <= k, e, k * d - 0.5 * k * k)


@functools.lru_cache(maxsize=16)
def _quadratic_limit(k: float) -> float:
    """The largest energy E whose distance ``sqrt(2 max(E, 0))`` is at most ``k`` (rounded as
    :func:`huber_energy` rounds it); -inf when ``k`` is not a finite non-negative number.

    A correctly rounded square root is monotone and doubling is exact, so ``E <= limit``
    holds exactly where ``huber_energy``'s test ``d <= k`` does.
    """
    k = float(k)
    if not (np.isfinite(k) and k >= 0.0):
        return -np.inf
    with np.errstate(over="ignore"):
        y = np.float64(k) * k          # within an ulp or two of the limit: short walks either way
        while y > 0.0 and np.sqrt(y) > k:
            y = np.nextafter(y, -np.inf)
        while np.sqrt(np.nextafter(y, np.inf)) <= k:
            y = np.nextafter(y, np.inf)
    return float(y) / 2.0


def _takes_level(f) -> bool:
    """Whether a likelihood callable accepts ``level=`` (``PoseScorer.score`` does)."""
    import inspect

    try:
        params = inspect.signature(f).parameters.values()
    except (TypeError, ValueError):
        return False
    return any(p.name == "level" or p.kind is p.VAR_KEYWORD for p in params)


@dataclass
class Objective:
    """The energy of one frame, vectorised over candidate states.

    Attributes
    ----------
    likelihood : callable
        (P, 16) states -> (P,) E_lik (e.g. ``pftrack.body.score.PoseScorer.score``).
    prior : GaussianPrior
        The local static prior N(r_t, R_t) over the 10 joint angles.
    dynamics : ARModel or None
        The AR(2) model for this frame; None drops E_dyn (the first frames).
    x_prev, x_prev2 : (10,) arrays
        The previous two estimates' joint angles.
    weights : (a, b, c)
    robust_k : float or None
        Mahalanobis distance beyond which E_static and E_dyn grow linearly instead of
        quadratically (Huber); None keeps the paper's Gaussian energies.
    """

    likelihood: object
    prior: GaussianPrior
    dynamics: ARModel | None
    x_prev: np.ndarray
    x_prev2: np.ndarray
    weights: tuple[float, float, float] = DEFAULT_WEIGHTS
    robust_k: float | None = None
    _coarse: bool | None = field(default=None, init=False, repr=False)   # None: not asked yet
    # The dynamics' prediction from x_prev, x_prev2, the same at every call of a frame: computed at
    # the first and kept with the objects it came from (a replaced model or estimate recomputes it).
    _prediction: tuple | None = field(default=None, init=False, repr=False, compare=False)

    def terms(self, states, level: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(E_lik, E_static, E_dyn), each (P,); ``level`` 1 scores E_lik on the half-resolution region."""
        s = np.atleast_2d(np.asarray(states, float))
        e_lik = np.asarray(self._likelihood(s, level), float)
        return (e_lik,) + self._local_terms(s)

    def _dynamics_prediction(self) -> np.ndarray:
        key = (self.dynamics, self.x_prev, self.x_prev2)
        p = self._prediction
        if p is None or any(a is not b for a, b in zip(p[0], key)):
            p = self._prediction = (key, self.dynamics.predict(self.x_prev, self.x_prev2))
        return p[1]

    def _likelihood(self, s, level):
        if level and self._coarse is None:
            # Asked once per frame: a likelihood with one resolution only (a test's or a user's) is
            # scored at full resolution in the coarse layers.
            self._coarse = _takes_level(self.likelihood)
        if level and self._coarse:
            try:
                return self.likelihood(s, level=level)
            except PftrackError:
                # A silhouette too thin to survive down-sampling (noise specks, a distant
                # person): this frame is scored at full resolution throughout.
                self._coarse = False
        return self.likelihood(s)

    def __call__(self, states, level: int = 0) -> np.ndarray:
        """O for each of the (P, 16) states: (P,); non-finite states get +inf.

        ``level=1`` takes E_lik from the region down-sampled by 2 (the likelihood must
        accept ``level``, as ``PoseScorer.score`` does): cheaper, on the same scale.
        The local models' energies, Huber's loss and the sum are one numba pass
        (:mod:`._objective`), the same bits as :meth:`energy_numpy`.
        """
        s = np.atleast_2d(np.asarray(states, float))
        prior, dyn = self.prior, self.dynamics
        # Only the project's own models: another prior or dynamics object (a test's) has its own energy.
        if (s.ndim != 2 or s.shape[1] < N_JOINT_ANGLES or type(prior) is not GaussianPrior
                or np.shape(prior.mean) != (N_JOINT_ANGLES,) or (dyn is not None and type(dyn) is not ARModel)):
            return self.energy_numpy(s, level)
        e_lik = np.asarray(self._likelihood(s, level), float)
        if e_lik.shape != (len(s),):
            return self._combine(e_lik, *self._local_terms(s))
        k = self.robust_k
        return objective_energies(s[:, :N_JOINT_ANGLES], e_lik, prior.mean, prior.precision,
                                  None if dyn is None else self._dynamics_prediction(),
                                  None if dyn is None else dyn.noise.precision, self.weights, k,
                                  _quadratic_limit(k) if k is not None else 0.0)

    def energy_numpy(self, states, level: int = 0) -> np.ndarray:
        """:meth:`__call__` by NumPy alone (its reference)."""
        e_lik, e_static, e_dyn = self.terms(states, level)
        return self._combine(e_lik, e_static, e_dyn)

    def _local_terms(self, s):
        x = s[:, :N_JOINT_ANGLES]
        e_static = self.prior.energy(x)
        e_dyn = (self.dynamics.energy_from_prediction(x, self._dynamics_prediction())
                 if self.dynamics is not None else np.zeros(len(s)))
        return e_static, e_dyn

    def _combine(self, e_lik, e_static, e_dyn):
        a, b, c = self.weights
        if self.robust_k is not None:
            e_static, e_dyn = huber_energy(e_static, self.robust_k), huber_energy(e_dyn, self.robust_k)
        o = a * e_lik + b * e_static + c * e_dyn
        finite = np.isfinite(o)
        return o if finite.all() else np.where(finite, o, np.inf)
