"""numba kernels of the compass search's own work between its objective calls.

Each sweep of :func:`pftrack.track.compass.compass_refine` builds its probes, wraps
them, compares their energies and builds the combined move: in NumPy some twenty small
array calls a sweep, six sweeps a frame, against a handful of arithmetic operations on
sixteen values. The kernels make exactly the reference's operations on every value
(``tests/test_objective_kernel.py`` compares them with
:func:`pftrack.track.compass.compass_refine_numpy` bit for bit):

- a probe is ``x + eye[d] * step[d]`` (and ``-``): every coordinate gets ``x + 0.0 * step``
  or ``x + 1.0 * step``, so even a -0.0 turns into +0.0 where the reference turns it;
- the angles are wrapped as :func:`pftrack.angles.wrap_deg` wraps them (``((v + 180) mod
  360) - 180``, -180 turned to +180; numba's float ``%`` is NumPy's ``np.mod``, and on
  [0, 360) both are the identity but for -0.0, which the -180 makes equal again);
- the combined move is ``x + move`` with ``move`` zero off the improved DOF.
"""

from __future__ import annotations

import numba
import numpy as np

from .._angle_kernels import wrap_value as _wrap


@numba.njit(cache=True)
def _probes_kernel(x, step, d, n_angles, probes):
    # probes: (2k, n) for the k DOF in d: x + e_d step_d, then x - e_d step_d.
    k = d.shape[0]
    n = x.shape[0]
    for j in range(k):
        dof = d[j]
        s = step[dof]
        for c in range(n):
            u = (1.0 if c == dof else 0.0) * s
            probes[j, c] = x[c] + u
            probes[k + j, c] = x[c] - u
    for r in range(2 * k):
        for c in range(n_angles):
            probes[r, c] = _wrap(probes[r, c])


@numba.njit(cache=True)
def _move_kernel(x, step, d, e, energy, shrink, success_factor, n_angles, combined):
    # The sweep's decision: combined = x + the best sign's step on every improved DOF (wrapped),
    # the steps of the other DOF of d shrunk by shrink, the improved ones' by success_factor
    # (after the move took them). Returns the number of improved DOF.
    k = d.shape[0]
    n = x.shape[0]
    for c in range(n):
        combined[c] = 0.0
    n_better = 0
    for j in range(k):
        ep, em = e[j], e[k + j]
        lo = ep if (ep <= em or ep != ep) else em       # np.minimum: NaN wins
        if energy - lo > 0:
            sign = 1.0 if ep <= em else -1.0
            combined[d[j]] = sign * step[d[j]]
            n_better += 1
    for j in range(k):
        ep, em = e[j], e[k + j]
        lo = ep if (ep <= em or ep != ep) else em
        if not energy - lo > 0:
            step[d[j]] *= shrink
        else:
            step[d[j]] *= success_factor
    for c in range(n):
        combined[c] = x[c] + combined[c]
    for c in range(n_angles):
        combined[c] = _wrap(combined[c])
    return n_better


def compass_probes(x: np.ndarray, step: np.ndarray, d: np.ndarray, n_angles: int) -> np.ndarray:
    """(2k, n) probes ``x +- step_d e_d`` for the k DOF ``d``, the first ``n_angles`` columns wrapped.

    Parameters
    ----------
    x : (n,) float64 state
    step : (n,) float64 steps
    d : (k,) int64 DOF to probe
    n_angles : leading coordinates that are angles (degrees)
    """
    probes = np.empty((2 * len(d), len(x)))
    _probes_kernel(x, step, d, int(n_angles), probes)
    return probes


def compass_move(x: np.ndarray, step: np.ndarray, d: np.ndarray, e: np.ndarray, energy: float,
                 shrink: float, n_angles: int, success_factor: float = 1.0) -> tuple[np.ndarray, int]:
    """One sweep's decision from the probes' energies ``e`` (2k,): (combined state, improved DOF).

    ``step`` is updated in place: the DOF of ``d`` whose best probe did not lower ``energy``
    are multiplied by ``shrink``, the others by ``success_factor``. The combined state moves
    every improved DOF by its better probe's step (before that update; the ``+`` one on a tie),
    its first ``n_angles`` coordinates wrapped.
    """
    combined = np.empty(len(x))
    n_better = _move_kernel(x, step, d, e, float(energy), float(shrink), float(success_factor),
                            int(n_angles), combined)
    return combined, int(n_better)
