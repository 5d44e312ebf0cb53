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
global stage).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..angles import circular_mean_deg, wrap_deg
from ..errors import PftrackError
from ..pose import BONE_INDEX, N_BONES, N_DOF
from ._annealing import layer_weights, resample_diffuse, weighted_stats
from ._compass import compass_move, compass_probes
from .apf import APFResult, _energies, solve_beta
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
DEFAULT_REFINE_SUCCESS_SHRINK = 1.0   # an improving DOF keeps its step (the classic compass)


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


def _probe_energies(objective, probes: np.ndarray, last: np.ndarray | None) -> tuple[np.ndarray, int]:
    """(energies, states scored) of a sweep's 2k probes (the k ``+`` ones, then the ``-`` ones).

    ``last`` (k,): the sign of the probe that improved each DOF in the last sweep (0: none); a
    DOF with a sign is scored in that direction only, the other probe's energy is +inf, which
    the sweep's decision reads as no better. None: every probe is scored.
    """
    if last is None:
        return _energies(objective, probes), len(probes)
    keep = np.concatenate([last >= 0, last <= 0])
    e = np.full(len(probes), np.inf)
    e[keep] = _energies(objective, probes[keep])
    return e, int(np.count_nonzero(keep))


def _improving_signs(n_dof: int, d: np.ndarray, e: np.ndarray, energy: float) -> np.ndarray:
    """(n_dof,) the sign of each DOF's best probe where it lowered ``energy`` (``+`` on a tie, as
    the sweep's move takes it), 0 elsewhere."""
    k = len(d)
    signs = np.zeros(n_dof)
    improved = np.minimum(e[:k], e[k:]) < energy
    signs[d[improved]] = np.where(e[:k] <= e[k:], 1.0, -1.0)[improved]
    return signs


def _level_objective(objective, level: int):
    """``objective`` scored at resolution ``level`` (0: itself; 1: ``objective(x, level=1)``)."""
    return objective if level == 0 else (lambda z: objective(z, level=level))


def _with_current(objective, probes: np.ndarray, x: np.ndarray, last) -> tuple[np.ndarray, float, int]:
    """(probe energies, energy of ``x``, states scored): a sweep's probes (as
    :func:`_probe_energies` scores them) and ``x`` in one call.

    A sweep at another resolution than the last needs the current state's energy at the new
    one: it rides with the probes instead of costing a call of its own.
    """
    keep = np.ones(len(probes), bool) if last is None else np.concatenate([last >= 0, last <= 0])
    e_all = _energies(objective, np.vstack([probes[keep], x[None]]))
    e = np.full(len(probes), np.inf)
    e[keep] = e_all[:-1]
    return e, float(e_all[-1]), int(np.count_nonzero(keep)) + 1


def compass_refine(objective, x: np.ndarray, energy: float, step: np.ndarray,
                   sweeps: int = DEFAULT_REFINE_SWEEPS, shrink: float = 0.5,
                   min_step: float = 0.05, momentum: bool = False,
                   coarse_sweeps: int = 0, success_shrink: float = 1.0) -> tuple[np.ndarray, float, int]:
    """Batched compass (coordinate pattern) search from ``x``.

    Each sweep scores x +- step_d e_d for every DOF d in one call of the objective
    (2 x 16 states, one parallel likelihood call), then moves every DOF whose best
    probe lowered the energy, keeps the combined move if it is better still (else the
    single best probe), and multiplies the steps of the DOF that did not improve by
    ``shrink`` (halves them), those of the DOF that did by ``success_shrink`` (1: the
    classic compass; below 1 every step contracts, so that the last sweeps probe at a
    finer scale than the first even where each sweep improves).
    With ``momentum``, a DOF that one direction improved in the last sweep is probed
    only in that direction in the next (the other counts as no better): about half
    the DOF improve in each sweep, so six sweeps score a fifth fewer states (off by
    default: no more accurate, docs/tracking.md, "Compass momentum").
    The first ``coarse_sweeps`` sweeps score ``objective(x, level=1)`` (the likelihood on
    the half-resolution region, about twice as fast), the current state's coarse energy
    scored with the first sweep's probes; the first full-resolution sweep scores its start
    with its probes, and when the coarse sweeps ended above ``energy`` (the two resolutions'
    minima differ) the search goes on from the start instead, so it never returns a state
    worse than its start. The probes and the decision are numba passes (:mod:`._compass`); the
    same bits as :func:`compass_refine_numpy`.

    Returns
    -------
    (state, energy, evaluations)
        ``energy`` at full resolution.
    """
    x = np.array(x, dtype=np.float64)
    step = np.array(step, dtype=np.float64)
    if x.ndim != 1 or step.shape != x.shape:
        return compass_refine_numpy(objective, x, energy, step, sweeps, shrink, min_step, momentum,
                                    coarse_sweeps, success_shrink)
    n_angles = min(N_BONES, len(x))
    n_eval = 0
    last = np.zeros(len(x))
    x0, e0 = x.copy(), float(energy)
    level = 0
    for sweep in range(int(sweeps)):
        d = np.flatnonzero(step > min_step)
        if not len(d):
            break
        probes = compass_probes(x, step, d, n_angles)
        f = _level_objective(objective, 1 if sweep < coarse_sweeps else 0)
        signs = last[d] if momentum else None
        switch = (sweep < coarse_sweeps) != (level == 1)
        level = 1 - level if switch else level
        e, energy, n, x, probes = _sweep_energies(f, probes, x, energy, signs, switch, level, x0, e0,
                                                  lambda z: compass_probes(z, step, d, n_angles))
        n_eval += n
        if momentum:
            last = _improving_signs(len(x), d, e, energy)
        combined, n_better = compass_move(x, step, d, e, energy, shrink, n_angles, success_shrink)
        if not n_better:
            continue
        e_comb = float(_energies(f, combined[None])[0])
        n_eval += 1
        i = int(np.argmin(e))
        if e_comb <= e[i]:
            x, energy = combined, e_comb
        else:
            x, energy = probes[i].copy(), float(e[i])
    if level == 1:
        x, energy, n = _finish_coarse(objective, x, x0, e0)
        n_eval += n
    return x, float(energy), n_eval


def _sweep_energies(f, probes, x, energy, signs, switch: bool, level: int, x0, e0, probes_at):
    """(probe energies, energy, states scored, state, probes) of one compass sweep.

    At a change of resolution (``switch``) the current state is scored again with the probes;
    arriving at full resolution (``level`` 0) above the start's energy ``e0`` (the two
    resolutions' minima differ), the sweep goes on from the start ``x0``, probed by ``probes_at``.
    """
    if not switch:
        e, n = _probe_energies(f, probes, signs)
        return e, energy, n, x, probes
    e, energy, n = _with_current(f, probes, x, signs)
    if level == 0 and energy > e0:
        x, energy = x0.copy(), e0
        probes = probes_at(x)
        e, n_start = _probe_energies(f, probes, signs)
        n += n_start
    return e, energy, n, x, probes


def _finish_coarse(objective, x, x0, e0) -> tuple[np.ndarray, float, int]:
    """(state, full-resolution energy, states scored) when the sweeps end at half resolution:
    ``x`` scored at full resolution, or the start when that is lower."""
    e = float(_energies(objective, x[None])[0])
    return (x, e, 1) if e <= e0 else (np.array(x0, dtype=np.float64), float(e0), 1)


def compass_refine_numpy(objective, x: np.ndarray, energy: float, step: np.ndarray,
                         sweeps: int = DEFAULT_REFINE_SWEEPS, shrink: float = 0.5,
                         min_step: float = 0.05, momentum: bool = False,
                         coarse_sweeps: int = 0, success_shrink: float = 1.0) -> tuple[np.ndarray, float, int]:
    """:func:`compass_refine` by NumPy alone: its reference, the same bits and returns."""
    x = np.asarray(x, float).copy()
    step = np.asarray(step, float).copy()
    n_dof = len(x)
    n_eval = 0
    eye = np.eye(n_dof)
    last = np.zeros(n_dof)
    x0, e0 = x.copy(), float(energy)
    level = 0

    def probes_of(x, d):
        p = np.concatenate([x + eye[d] * step[d, None], x - eye[d] * step[d, None]])
        p[:, :N_BONES] = wrap_deg(p[:, :N_BONES])
        return p

    for sweep in range(int(sweeps)):
        active = step > min_step
        if not active.any():
            break
        d = np.flatnonzero(active)
        probes = probes_of(x, d)
        f = _level_objective(objective, 1 if sweep < coarse_sweeps else 0)
        signs = last[d] if momentum else None
        switch = (sweep < coarse_sweeps) != (level == 1)
        level = 1 - level if switch else level
        e, energy, n, x, probes = _sweep_energies(f, probes, x, energy, signs, switch, level, x0, e0,
                                                  lambda z: probes_of(z, d))
        n_eval += n
        if momentum:
            last = _improving_signs(n_dof, d, e, energy)
        k = len(d)
        e_plus, e_minus = e[:k], e[k:]
        gain = energy - np.minimum(e_plus, e_minus)
        better = gain > 0
        if not better.any():
            step[d] *= shrink
            continue
        move = np.zeros(n_dof)
        sign = np.where(e_plus <= e_minus, 1.0, -1.0)
        move[d[better]] = sign[better] * step[d[better]]
        combined = x + move
        combined[:N_BONES] = wrap_deg(combined[:N_BONES])
        e_comb = float(_energies(f, combined[None])[0])
        n_eval += 1
        i = int(np.argmin(e))
        if e_comb <= e[i]:
            x, energy = combined, e_comb
        else:
            x, energy = probes[i].copy(), float(e[i])
        step[d[~better]] *= shrink
        step[d[better]] *= success_shrink
    if level == 1:
        x, energy, n = _finish_coarse(objective, x, x0, e0)
        n_eval += n
    return x, float(energy), n_eval


def partitioned_search(objective, mean: np.ndarray, cov: np.ndarray, rng: np.random.Generator,
                       n_particles: int, stage_layers: int = DEFAULT_STAGE_LAYERS,
                       stages=DEFAULT_STAGES, ess_fraction: float = 0.5, shrink: float = 0.6,
                       min_std: np.ndarray | float = 0.05, extra: np.ndarray | None = None,
                       refine_sweeps: int = DEFAULT_REFINE_SWEEPS,
                       partitions: dict | None = None, record: list | None = None,
                       coarse_layers: int = 0, refine_momentum: bool = False,
                       refine_coarse_sweeps: int = 0, refine_step: float = DEFAULT_REFINE_STEP,
                       refine_success_shrink: float = DEFAULT_REFINE_SUCCESS_SHRINK) -> APFResult:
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
    refine_success_shrink : the compass's ``success_shrink``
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
    if refine_sweeps > 0 and np.isfinite(best_e):
        step = np.maximum(np.sqrt(np.diag(cov)) * refine_step, floor)
        best_x, best_e, k = compass_refine(objective, best_x, best_e, step, sweeps=refine_sweeps,
                                           momentum=refine_momentum, coarse_sweeps=refine_coarse_sweeps,
                                           success_shrink=refine_success_shrink)
        n_eval += k
    return APFResult(best_x, best_e, post_mean, post_std, betas, n_eval, degenerate)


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
