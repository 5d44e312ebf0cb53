"""The batched compass search that takes a state to the floor of its basin, from one start or several.

Each sweep scores x +- step_d e_d for every DOF d in one call of the objective (one parallel
likelihood call), moves the DOF that improved, and shrinks the steps of those that did not
(:func:`compass_refine`). The first sweeps may be scored on the half-resolution region.

The search is written once, as a generator (:func:`_compass`) that yields the states it
wants scored, with their resolution, and receives their energies. :func:`compass_refine`
answers it with the objective; :func:`compass_refine_many` runs several starts in lockstep
and answers all their requests of one resolution in one call, so that a second start costs
its states, not a second series of likelihood calls (each call has a fixed cost: the scorer's
set-up, the thread pool's start, the priors' pass). Energies do not depend on the batch a
state is scored in, so each start's result is the one it would get alone.
"""

from __future__ import annotations

import numpy as np

from ..angles import wrap_deg
from ..pose import N_BONES
from ._compass import compass_move, compass_probes
from .apf import _energies

DEFAULT_SWEEPS = 8   # of the functions here; the tracker's choice is partitioned.DEFAULT_REFINE_SWEEPS


def _scored(states: np.ndarray, level: int):
    """A request of the search: ``states`` scored at ``level``; the energies come back."""
    e = yield (level, states)
    return e


def _probe_energies(level: int, probes: np.ndarray, last: np.ndarray | None):
    """(energies, states scored) of a sweep's 2k probes (the k ``+`` ones, then the ``-`` ones).

    ``last`` (k,): the sign of the probe that improved each DOF in the last sweep (0: none); a
    DOF with a sign is scored in that direction only, the other probe's energy is +inf, which
    the sweep's decision reads as no better. None: every probe is scored.
    """
    if last is None:
        e = yield from _scored(probes, level)
        return e, len(probes)
    keep = np.concatenate([last >= 0, last <= 0])
    e = np.full(len(probes), np.inf)
    e[keep] = yield from _scored(probes[keep], level)
    return e, int(np.count_nonzero(keep))


def _improving_signs(n_dof: int, d: np.ndarray, e: np.ndarray, energy: float) -> np.ndarray:
    """(n_dof,) the sign of each DOF's best probe where it lowered ``energy`` (``+`` on a tie, as
    the sweep's move takes it), 0 elsewhere."""
    k = len(d)
    signs = np.zeros(n_dof)
    improved = np.minimum(e[:k], e[k:]) < energy
    signs[d[improved]] = np.where(e[:k] <= e[k:], 1.0, -1.0)[improved]
    return signs


def _with_current(level: int, probes: np.ndarray, x: np.ndarray, last):
    """(probe energies, energy of ``x``, states scored): a sweep's probes (as
    :func:`_probe_energies` scores them) and ``x`` in one request.

    A sweep at another resolution than the last needs the current state's energy at the new
    one: it rides with the probes instead of costing a call of its own.
    """
    keep = np.ones(len(probes), bool) if last is None else np.concatenate([last >= 0, last <= 0])
    e_all = yield from _scored(np.vstack([probes[keep], x[None]]), level)
    e = np.full(len(probes), np.inf)
    e[keep] = e_all[:-1]
    return e, float(e_all[-1]), int(np.count_nonzero(keep)) + 1


def _sweep_energies(probes, x, energy, signs, switch: bool, level: int, x0, e0, probes_at):
    """(probe energies, energy, states scored, state, probes) of one compass sweep at ``level``.

    At a change of resolution (``switch``) the current state is scored again with the probes;
    arriving at full resolution (``level`` 0) above the start's energy ``e0`` (the two
    resolutions' minima differ), the sweep goes on from the start ``x0``, probed by ``probes_at``.
    """
    if not switch:
        e, n = yield from _probe_energies(level, probes, signs)
        return e, energy, n, x, probes
    e, energy, n = yield from _with_current(level, probes, x, signs)
    if level == 0 and energy > e0:
        x, energy = x0.copy(), e0
        probes = probes_at(x)
        e, n_start = yield from _probe_energies(level, probes, signs)
        n += n_start
    return e, energy, n, x, probes


def _finish_coarse(x, x0, e0):
    """(state, full-resolution energy, states scored) when the sweeps end at half resolution:
    ``x`` scored at full resolution, or the start when that is lower."""
    e = float((yield from _scored(x[None], 0))[0])
    return (x, e, 1) if e <= e0 else (np.array(x0, dtype=np.float64), float(e0), 1)


def _compass(x, energy, step, sweeps, shrink, min_step, momentum, coarse_sweeps, success_factor,
             steps_out=None, numpy_moves: bool = False):
    """The compass search as a generator of scoring requests; returns (state, energy, evaluations).

    ``numpy_moves``: the probes and the decision by NumPy (the reference of the numba passes
    of :mod:`._compass`, the same bits) instead of the kernels.
    """
    x = np.array(x, dtype=np.float64)
    step = np.array(step, dtype=np.float64)
    n_dof = len(x)
    n_angles = min(N_BONES, n_dof)
    eye = np.eye(n_dof) if numpy_moves else None
    n_eval = 0
    last = np.zeros(n_dof)
    x0, e0 = x.copy(), float(energy)
    level = 0

    def probes_of(z, d):
        if not numpy_moves:
            return compass_probes(z, step, d, n_angles)
        p = np.concatenate([z + eye[d] * step[d, None], z - eye[d] * step[d, None]])
        p[:, :N_BONES] = wrap_deg(p[:, :N_BONES])
        return p

    for sweep in range(int(sweeps)):
        d = np.flatnonzero(step > min_step)
        if not len(d):
            break
        probes = probes_of(x, d)
        signs = last[d] if momentum else None
        switch = (sweep < coarse_sweeps) != (level == 1)
        level = 1 - level if switch else level
        e, energy, n, x, probes = yield from _sweep_energies(probes, x, energy, signs, switch, level, x0, e0,
                                                             lambda z: probes_of(z, d))
        n_eval += n
        if momentum:
            last = _improving_signs(n_dof, d, e, energy)
        if numpy_moves:
            combined, n_better = _move_numpy(x, step, d, e, energy, shrink, success_factor)
        else:
            combined, n_better = compass_move(x, step, d, e, energy, shrink, n_angles, success_factor)
        if not n_better:
            continue
        e_comb = float((yield from _scored(combined[None], level))[0])
        n_eval += 1
        i = int(np.argmin(e))
        if e_comb <= e[i]:
            x, energy = combined, e_comb
        else:
            x, energy = probes[i].copy(), float(e[i])
    if level == 1:
        x, energy, n = yield from _finish_coarse(x, x0, e0)
        n_eval += n
    if steps_out is not None:
        steps_out[...] = step
    return x, float(energy), n_eval


def _move_numpy(x, step, d, e, energy, shrink, success_factor):
    """:func:`._compass.compass_move` by NumPy (``step`` updated in place)."""
    k = len(d)
    e_plus, e_minus = e[:k], e[k:]
    better = (energy - np.minimum(e_plus, e_minus)) > 0
    if not better.any():
        step[d] *= shrink
        return None, 0
    move = np.zeros(len(x))
    sign = np.where(e_plus <= e_minus, 1.0, -1.0)
    move[d[better]] = sign[better] * step[d[better]]
    combined = x + move
    combined[:N_BONES] = wrap_deg(combined[:N_BONES])
    step[d[~better]] *= shrink
    step[d[better]] *= success_factor
    return combined, int(better.sum())


def _answer(objective, level: int, states: np.ndarray) -> np.ndarray:
    return _energies(objective if level == 0 else (lambda z: objective(z, level=level)), states)


def _run(objective, search):
    """Drive one search generator with ``objective``; its return value."""
    try:
        request = next(search)
        while True:
            request = search.send(_answer(objective, *request))
    except StopIteration as stop:
        return stop.value


def compass_refine(objective, x: np.ndarray, energy: float, step: np.ndarray,
                   sweeps: int = DEFAULT_SWEEPS, shrink: float = 0.5,
                   min_step: float = 0.05, momentum: bool = False,
                   coarse_sweeps: int = 0, success_factor: float = 1.0,
                   steps_out: np.ndarray | None = None) -> tuple[np.ndarray, float, int]:
    """Batched compass (coordinate pattern) search from ``x``.

    Each sweep scores x +- step_d e_d for every DOF d in one call of the objective
    (2 x 16 states, one parallel likelihood call), then moves every DOF whose best
    probe lowered the energy, keeps the combined move if it is better still (else the
    single best probe), and multiplies the steps of the DOF that did not improve by
    ``shrink`` (halves them), those of the DOF that did by ``success_factor`` (1: the
    classic compass; below 1 every step contracts, so that the last sweeps probe at a
    finer scale than the first even where each sweep improves; above 1 a DOF that keeps
    improving travels further, as in Hooke and Jeeves' pattern moves).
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
    ``steps_out`` (same shape as ``step``), when given, receives the final steps, so that a
    later call can go on where this one stopped.

    Returns
    -------
    (state, energy, evaluations)
        ``energy`` at full resolution.
    """
    x = np.array(x, dtype=np.float64)
    step = np.array(step, dtype=np.float64)
    numpy_moves = x.ndim != 1 or step.shape != x.shape
    return _run(objective, _compass(x, energy, step, sweeps, shrink, min_step, momentum, coarse_sweeps,
                                    success_factor, steps_out, numpy_moves))


def compass_refine_numpy(objective, x: np.ndarray, energy: float, step: np.ndarray,
                         sweeps: int = DEFAULT_SWEEPS, shrink: float = 0.5,
                         min_step: float = 0.05, momentum: bool = False,
                         coarse_sweeps: int = 0, success_factor: float = 1.0) -> tuple[np.ndarray, float, int]:
    """:func:`compass_refine` by NumPy alone: its reference, the same bits and returns."""
    return _run(objective, _compass(np.asarray(x, float), energy, np.asarray(step, float), sweeps, shrink,
                                    min_step, momentum, coarse_sweeps, success_factor, numpy_moves=True))


def compass_refine_many(objective, starts, energies, step, sweeps: int = DEFAULT_SWEEPS, shrink: float = 0.5,
                        min_step: float = 0.05, momentum: bool = False, coarse_sweeps: int = 0,
                        success_factor: float = 1.0, steps_out=None) -> tuple[list, int]:
    """:func:`compass_refine` from several starts in lockstep: one objective call per resolution
    for all the starts' requests of a round.

    Parameters
    ----------
    starts : (S, n) start states; energies : (S,) their full-resolution energies
    step : (n,) first steps, shared; steps_out : optional list of S arrays for the final steps
    other parameters : as :func:`compass_refine`

    Returns
    -------
    (results, calls)
        ``results`` one (state, energy, evaluations) per start, each what :func:`compass_refine`
        returns from it alone; ``calls`` the objective calls made.
    """
    searches = [_compass(np.array(s, dtype=np.float64), float(e), np.array(step, dtype=np.float64), sweeps,
                         shrink, min_step, momentum, coarse_sweeps, success_factor,
                         None if steps_out is None else steps_out[i])
                for i, (s, e) in enumerate(zip(starts, energies))]
    results: list = [None] * len(searches)
    pending = {}
    for i, g in enumerate(searches):
        try:
            pending[i] = next(g)
        except StopIteration as stop:
            results[i] = stop.value
    calls = 0
    while pending:
        for level in sorted({lv for lv, _ in pending.values()}):
            ids = [i for i, (lv, _) in pending.items() if lv == level]
            blocks = [pending[i][1] for i in ids]
            e = _answer(objective, level, np.vstack(blocks))
            calls += 1
            for i, part in zip(ids, np.split(e, np.cumsum([len(b) for b in blocks])[:-1])):
                try:
                    pending[i] = searches[i].send(part)
                except StopIteration as stop:
                    results[i] = stop.value
                    del pending[i]
    return results, calls
