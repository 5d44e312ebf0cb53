"""Partitioned annealed particle search over the body's hierarchy (Deutscher & Reid 2005).

The flat search (:mod:`.apf`) diffuses all 16 DOF at once, so each layer's few
hundred particles sample a 16-dimensional shell around the survivors. The body
is a hierarchy of nearly independent parts; here the search anneals one part
at a time, every layer still weighted by the *full* objective:

1. ``trunk``: root position, torso, head and the four virtual angles (where the
   limbs hang from);
2. ``legs``: both thighs and shins together, so that their crossing is searched
   jointly (a left/right exchange is one move, not two);
3. ``arms``: both upper arms and forearms.

Within a stage the diffusion comes from the particles (:func:`particle_diffusion`,
the NumPy reference of the numba pass :func:`~pftrack.track._annealing.resample_diffuse`
the search calls): the covariance of the resampled cloud over that stage's DOF (full,
so correlated moves such as thigh and shin together are proposed as such), shrunk
layer by layer and floored. The first layer's particles are drawn from the
Gaussian proposal (the AR(2) prediction and its noise, as for the flat search).
The first layers may be scored on the half-resolution region (``coarse_layers``).
A short batched compass search (:func:`compass_refine`)
then takes the best particle to the floor of its basin, every probe of a sweep
scored in one parallel likelihood call (Gall et al.'s local optimisation after the
global stage). By default its coarse sweeps also start from the proposal's mean, the
prediction, in the same calls (``refine_start="two_coarse"``, :func:`_refine`), and the
full-resolution sweeps go on from the lower of the two.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..angles import circular_mean_deg, wrap_deg
from ..errors import PftrackError
from ..pose import BONE_INDEX, N_BONES, N_DOF
from ._annealing import layer_weights, resample_diffuse, weighted_stats
from .apf import APFResult, _energies, solve_beta
from .compass import compass_refine, compass_refine_many
from .resampling import normalise_log_weights


def _bones(*names: str) -> tuple[int, ...]:
    return tuple(BONE_INDEX[n] for n in names)


#: The stages of the search: name -> DOF indices into the 16-DOF state.
PARTITIONS: dict[str, tuple[int, ...]] = {
    "trunk": _bones("torso", "head", "v_l_hip", "v_r_hip", "v_l_shoulder", "v_r_shoulder") + (N_BONES, N_BONES + 1),
    "legs": _bones("l_thigh", "l_shin", "r_thigh", "r_shin"),
    "arms": _bones("l_upper_arm", "l_forearm", "r_upper_arm", "r_forearm"),
}
DEFAULT_STAGES: tuple[str, ...] = ("trunk", "legs", "arms")
# Chosen on eight training sequences, leave-subject-out, whole trials (docs/tracking.md, "The particle
# budget"): with the compass search at the end, more particles or layers bought no accuracy; and
# (2026-12-25, "Coarse compass sweeps") the compass's first sweeps at half resolution pay for two more
# sweeps and fewer particles: as accurate over three seeds, a frame 0.87 of the time.
PARTITIONED_PARTICLES = 30
DEFAULT_STAGE_LAYERS = 1
DEFAULT_REFINE_SWEEPS = 8
DEFAULT_COARSE_LAYERS = 2     # the proposal and the trunk's layer on the half-resolution region
DEFAULT_REFINE_COARSE_SWEEPS = 3   # the compass's first sweeps on the half-resolution region
DEFAULT_REFINE_STEP = 0.5          # the compass's first steps: half the proposal's std
DEFAULT_REFINE_SUCCESS_FACTOR = 1.0  # an improving DOF keeps its step (the classic compass)
#: Where the compass starts: the best particle, the proposal's mean (the prediction), both (two
#: whole searches, the lower kept), or both through the coarse sweeps and the lower one on.
REFINE_STARTS = ("best", "mean", "both", "two_coarse")
# Chosen on the eight training sequences with their body shapes out of the database too (2026-12-25,
# docs/tracking.md "Two compass starts"): where the silhouette barely sees a part, the best particle's
# value of it is one draw among nearly equal energies, and the descent from the prediction ends lower.
DEFAULT_REFINE_START = "two_coarse"


@dataclass
class LayerRecord:
    """One layer of the search, for the layer figure and diagnostics."""

    stage: str
    beta: float
    best_energy: float
    best_state: np.ndarray   # (16,) best state found so far
    spread: np.ndarray       # diffusion std of the stage's DOF used to make this layer
    evaluations: int         # particles scored so far


def _is_angle(dofs) -> np.ndarray:
    return np.asarray(dofs) < N_BONES


def particle_diffusion(x: np.ndarray, dofs, shrink: float, floor: np.ndarray) -> np.ndarray:
    """Cholesky factor of the diffusion covariance of a stage from its (equally weighted) particles.

    ``shrink**2 x cov(particles[:, dofs]) + diag(floor**2)``: the particles' own spread
    and correlations, shrunk, with a floor so that a collapsed cloud still moves.
    Angle deviations are wrapped around the circular mean.

    Parameters
    ----------
    x : (P, 16) particles (after resampling: equal weights)
    dofs : indices of the stage's DOF
    shrink : factor on the standard deviations (< 1 narrows the cloud layer by layer)
    floor : (len(dofs),) minimum standard deviation per DOF

    Returns
    -------
    (D, D) lower-triangular factor L with L L^T the diffusion covariance.
    """
    sub = x[:, dofs]
    ang = _is_angle(dofs)
    if ang.all():
        # The limbs' stages: every DOF an angle, so the linear mean would be overwritten and the
        # column selections are the whole array (the same values, without the copies).
        dev = sub - circular_mean_deg(sub, axis=0)
        dev = wrap_deg(dev)
    else:
        mean = sub.mean(axis=0)
        if ang.any():
            mean[ang] = circular_mean_deg(sub[:, ang], axis=0)
        dev = sub - mean
        dev[:, ang] = wrap_deg(dev[:, ang])
    cov = dev.T @ dev / len(sub)
    cov = shrink * shrink * cov + np.diag(np.asarray(floor, float) ** 2)
    return np.linalg.cholesky(cov)


def partitioned_search(objective, mean: np.ndarray, cov: np.ndarray, rng: np.random.Generator,
                       n_particles: int, stage_layers: int = DEFAULT_STAGE_LAYERS,
                       stages=DEFAULT_STAGES, ess_fraction: float = 0.5, shrink: float = 0.6,
                       min_std: np.ndarray | float = 0.05, extra: np.ndarray | None = None,
                       refine_sweeps: int = DEFAULT_REFINE_SWEEPS,
                       partitions: dict | None = None, record: list | None = None,
                       coarse_layers: int = 0, refine_momentum: bool = False,
                       refine_coarse_sweeps: int = 0, refine_step: float = DEFAULT_REFINE_STEP,
                       refine_success_factor: float = DEFAULT_REFINE_SUCCESS_FACTOR,
                       refine_anchor: bool = False, refine_start: str = DEFAULT_REFINE_START) -> APFResult:
    """Partitioned annealed search from the Gaussian proposal N(mean, cov) over the 16 DOF.

    Parameters
    ----------
    objective : callable
        (P, 16) -> (P,) energies (+inf for invalid states).
    mean : (16,) proposal mean (the initial point)
    cov : (16, 16) proposal covariance
    rng : numpy.random.Generator
    n_particles : particles per layer
    stage_layers : annealing layers per stage
    stages : names of :data:`PARTITIONS` (or of ``partitions``), searched in this order
    ess_fraction : effective sample size kept by each layer's weights, fraction of P
    shrink : diffusion spread factor on the particles' covariance
    min_std : floor of the diffusion standard deviation (per DOF of the 16, or a scalar)
    extra : (E, 16), optional particles put into the first layer (e.g. the initial point)
    refine_sweeps : sweeps of :func:`compass_refine` on the best particle (0: none)
    refine_momentum : the compass sweeps' ``momentum``
    refine_coarse_sweeps : the compass sweeps scored at half resolution (``coarse_sweeps``)
    refine_step : the compass's first steps, a fraction of the proposal's standard deviations
    refine_success_factor : the compass's ``success_factor``
    refine_anchor : before the compass, try the best state with one stage's DOF put back at the
        proposal's mean or at the stage's posterior mean (:func:`anchored_start`)
    refine_start : where the compass starts (:data:`REFINE_STARTS`): ``"best"`` the best particle;
        ``"mean"`` the proposal's mean (the best particle kept if lower); ``"both"`` two whole
        searches, the lower kept; ``"two_coarse"`` both starts through the coarse sweeps in lockstep,
        then the lower one alone (without coarse sweeps: ``"best"``)
    partitions : optional name -> DOF indices replacing :data:`PARTITIONS`
    record : list, optional; receives one :class:`LayerRecord` per layer
    coarse_layers : int
        The first this many layers (the proposal's counts as the first) are weighted by
        ``objective(x, level=1)``, the likelihood on the half-resolution region; the
        later ones, the best state and the refinement use the full resolution. At
        least the last layer is always at full resolution.

    Returns
    -------
    APFResult
        ``state``/``energy`` the best state found (after refinement); ``mean``/``std`` per DOF
        of the weighted cloud at the end of the stage that searched it (the posterior spread);
        ``betas`` per layer after the proposal's.
    """
    if n_particles < 2 or stage_layers < 1:
        raise PftrackError("the partitioned search needs at least 2 particles and 1 layer per stage")
    if not 0.0 < ess_fraction < 1.0:
        raise PftrackError(f"ess_fraction must be in (0, 1), got {ess_fraction}")
    parts = partitions or PARTITIONS
    unknown = [s for s in stages if s not in parts]
    if unknown:
        raise PftrackError(f"unknown search stage(s) {unknown}; choose from {sorted(parts)}")
    mean = np.asarray(mean, float)
    cov = np.asarray(cov, float)
    floor = np.broadcast_to(np.asarray(min_std, float), (N_DOF,))
    x = mean + rng.standard_normal((n_particles, len(mean))) @ np.linalg.cholesky(cov).T
    if extra is not None:
        x[: len(extra)] = extra
    x[:, :N_BONES] = wrap_deg(x[:, :N_BONES])
    n_layers = 1 + stage_layers * len(stages)
    coarse_layers = min(int(coarse_layers), n_layers - 1)
    layer = 0

    def score(states):
        # Energies of one layer at its resolution; only full-resolution ones can be the best.
        coarse = layer < coarse_layers
        e_l = _energies(lambda z: objective(z, level=1), states) if coarse else _energies(objective, states)
        return e_l, (np.full(len(e_l), np.inf) if coarse else e_l)

    e, e_fine = score(x)
    n_eval = len(x)
    best_i = int(np.argmin(e_fine))
    best_x, best_e = x[best_i].copy(), float(e_fine[best_i])
    betas, degenerate = [], False
    # The weights of a cloud are needed twice, for its posterior and for the next layer's resampling.
    # The bookkeeping between two likelihood calls is numba passes (._annealing); the NumPy
    # functions of this module and of .apf are their references.
    target = ess_fraction * n_particles
    cached = layer_weights(e, target)
    post_mean, post_std = weighted_stats(x, cached[0], N_BONES)
    for stage in stages:
        dofs = np.asarray(parts[stage], np.int64)
        for _ in range(stage_layers):
            if not np.isfinite(e).any():
                degenerate = True
                break
            w, beta = cached if cached is not None else layer_weights(e, target)
            cached = None
            betas.append(beta)
            if beta == 0.0:
                # All energies equal (or too few valid): the likelihood says nothing here.
                degenerate = True
            # The draws in systematic_resample's order: its offset, then the diffusion's normals.
            u = rng.random()
            z = rng.standard_normal((len(x), len(dofs)))
            x, e, chol = resample_diffuse(x, e, w, u, z, dofs, N_BONES, shrink, floor[dofs])
            layer += 1
            e, e_fine = score(x)
            n_eval += len(x)
            i = int(np.argmin(e_fine))
            if e_fine[i] < best_e:
                best_x, best_e = x[i].copy(), float(e_fine[i])
            if record is not None:
                record.append(LayerRecord(stage, beta, best_e, best_x.copy(),
                                          np.sqrt(np.diag(chol @ chol.T)), n_eval))
        # A stage's DOF stop moving once it ends, and the later stages' resampling collapses them:
        # their posterior is read off the cloud at the end of their own stage.
        cached = layer_weights(e, target)
        m, sd = weighted_stats(x, cached[0], N_BONES)
        post_mean[dofs], post_std[dofs] = m[dofs], sd[dofs]
    if not np.isfinite(e).any():
        degenerate = True
    if refine_start not in REFINE_STARTS:
        raise PftrackError(f"unknown compass start {refine_start!r}; choose from {', '.join(REFINE_STARTS)}")
    if refine_anchor and np.isfinite(best_e):
        best_x, best_e, k = anchored_start(objective, best_x, best_e, (mean, post_mean),
                                           [parts[st] for st in stages])
        n_eval += k
    if refine_sweeps > 0 and np.isfinite(best_e):
        step = np.maximum(np.sqrt(np.diag(cov)) * refine_step, floor)
        best_x, best_e, k = _refine(objective, best_x, best_e, mean, step, refine_start, int(refine_sweeps),
                                    min(int(refine_coarse_sweeps), int(refine_sweeps)), refine_momentum,
                                    refine_success_factor)
        n_eval += k
    return APFResult(best_x, best_e, post_mean, post_std, betas, n_eval, degenerate)


def _refine(objective, best_x, best_e, mean, step, start: str, sweeps: int, coarse: int, momentum: bool,
            success: float) -> tuple[np.ndarray, float, int]:
    """(state, energy, evaluations) of the compass search after the particles, from ``start``
    (:data:`REFINE_STARTS`); several starts run in lockstep, their probes in the same calls."""
    kw = dict(momentum=momentum, success_factor=success)
    if start == "best" or (start == "two_coarse" and coarse == 0):
        return compass_refine(objective, best_x, best_e, step, sweeps=sweeps, coarse_sweeps=coarse, **kw)
    mean = np.asarray(mean, dtype=np.float64)
    e_mean = float(_energies(objective, mean[None])[0])
    if start == "mean":
        x, e, k = compass_refine(objective, mean, e_mean, step, sweeps=sweeps, coarse_sweeps=coarse, **kw)
        return (x, e, k + 1) if e < best_e else (np.array(best_x, dtype=np.float64), float(best_e), k + 1)
    first = coarse if start == "two_coarse" else sweeps
    steps = [np.empty(len(step)), np.empty(len(step))]
    ends, _ = compass_refine_many(objective, [best_x, mean], [best_e, e_mean], step, sweeps=first,
                                  coarse_sweeps=coarse, steps_out=steps, **kw)
    n_eval = 1 + sum(n for _, _, n in ends)
    i = int(np.argmin([e for _, e, _ in ends]))   # the particle's on a tie
    x, e = ends[i][0], ends[i][1]
    if start == "both":
        return x, e, n_eval
    # "two_coarse": the full-resolution sweeps from the lower start, with its steps.
    x, e, k = compass_refine(objective, x, e, steps[i], sweeps=sweeps - coarse, **kw)
    return x, e, n_eval + k


def anchored_start(objective, x: np.ndarray, energy: float, anchors, groups) -> tuple[np.ndarray, float, int]:
    """(state, energy, states scored): ``x``, or the lowest of its variants with one group of DOF
    taken from one anchor, when that is lower.

    Where the silhouette barely sees a part (an arm over the trunk), the best particle's values
    of it are one random draw among nearly equal energies; the proposal's mean (the dynamics'
    prediction) or the cloud's weighted mean is the smoother guess, and the search keeps it when
    the objective agrees. One call of ``len(anchors) x len(groups)`` states.
    """
    cand = []
    for a in anchors:
        for dofs in groups:
            c = np.array(x, dtype=np.float64)
            c[list(dofs)] = np.asarray(a, float)[list(dofs)]
            cand.append(c)
    e = _energies(objective, np.array(cand))
    i = int(np.argmin(e))
    if e[i] < energy:
        return cand[i], float(e[i]), len(cand)
    return np.array(x, dtype=np.float64), float(energy), len(cand)


def _weights(e: np.ndarray, target_ess: float) -> tuple[np.ndarray, float]:
    """(normalised weights exp(-beta E), beta) of a cloud, beta giving ``target_ess``; invalid -> 0.

    The NumPy reference of :func:`~pftrack.track._annealing.layer_weights`, which the search calls.
    """
    beta = solve_beta(e, target_ess)
    finite = np.isfinite(e)
    if not finite.any():
        return np.full(len(e), 1.0 / len(e)), beta
    with np.errstate(invalid="ignore", over="ignore"):
        return normalise_log_weights(np.where(finite, -beta * (e - e[finite].min()), -np.inf)), beta
