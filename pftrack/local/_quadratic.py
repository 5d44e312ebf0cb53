"""numba kernel of the local models' Gaussian energies: half of d^T M d for each of many rows.

The static prior and the AR(2) dynamics score every candidate state of the particle
search by ``0.5 * np.einsum("...i,ij,...j->...", d, M, d)`` (its reference, compared
bit for bit in ``tests/test_local_fast.py``). That einsum adds, per row, the products
``d_i M_ij d_j`` one by one in (i, j) row-major order, one dependent addition after
another; for the 150 x 10 deviations of a layer it took ~60 us, twice per objective
call. The kernel makes exactly the same additions in the same order for each row, but
runs the rows innermost, so that the rows' independent sums proceed side by side (in
SIMD lanes) instead of waiting on one another: the same bits, a fraction of the time.

:func:`wrapped_half_quadratic` also forms the deviations, ``wrap_deg(x - center)``, in the
same pass (the energies' other half of the work; reference: :func:`pftrack.angles.wrap_deg`
then the einsum). Its wrap is ``((v + 180) mod 360) - 180`` with -180 turned to +180, as
``wrap_deg``'s: the float ``%`` of numba has NumPy's (and Python's) semantics, an exact fmod
moved into [0, 360), so every value is the same to the bit.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _half_quadratic_kernel(dT, M, out):
    # dT: (m, n) deviations with the rows last; out[r] = 0.5 * sum_ij dT[i, r] M[i, j] dT[j, r],
    # each row's sum in the einsum's order (i outer, j inner, from zero).
    m, n = dT.shape
    for r in range(n):
        out[r] = 0.0
    for i in range(m):
        di = dT[i]
        for j in range(m):
            mij = M[i, j]
            dj = dT[j]
            for r in range(n):
                out[r] += di[r] * mij * dj[r]
    for r in range(n):
        out[r] *= 0.5


@numba.njit(cache=True)
def _wrapped_half_quadratic_kernel(x, center, M, dT, out):
    # dT: (m, n) scratch for the wrapped deviations, rows last as in _half_quadratic_kernel.
    n, m = x.shape
    for r in range(n):
        for i in range(m):
            w = (x[r, i] - center[i]) + 180.0
            if not (0.0 <= w < 360.0):
                w = w % 360.0      # an fmod is slow, and on [0, 360) the identity
            w -= 180.0
            dT[i, r] = 180.0 if w == -180.0 else w
    _half_quadratic_kernel(dT, M, out)


def wrapped_half_quadratic(x, center, M) -> np.ndarray:
    """``half_quadratic_form(wrap_deg(x - center), M)``, bit for bit, in one pass.

    The Gaussian energy of angles (degrees) about ``center`` with precision ``M``, each
    difference wrapped to (-180, 180].

    Parameters
    ----------
    x : (n, m) array_like
        Angles (a strided view, such as the joint-angle columns of states, is read in place).
    center : (m,) array_like
    M : (m, m) array_like

    Returns
    -------
    (n,) numpy.ndarray
        Other shapes of ``x`` are handed to the two-step reference.
    """
    x = np.asarray(x, dtype=np.float64)
    center = np.ascontiguousarray(center, dtype=np.float64)
    M = np.ascontiguousarray(M, dtype=np.float64)
    m = M.shape[0] if M.ndim == 2 else -1
    if x.ndim != 2 or x.shape[1] != m or M.shape != (m, m) or center.shape != (m,):
        from ..angles import wrap_deg

        return half_quadratic_form(wrap_deg(x - center), M)
    n = x.shape[0]
    out = np.empty(n)
    if n:
        _wrapped_half_quadratic_kernel(x, center, M, np.empty((m, n)), out)
    return out


def half_quadratic_form(d, M) -> np.ndarray:
    """``0.5 * np.einsum("...i,ij,...j->...", d, M, d)``, bit for bit: half of d^T M d per row.

    Parameters
    ----------
    d : (..., m) array_like
        Deviations (e.g. wrapped angle differences).
    M : (m, m) array_like
        The quadratic form's matrix (a precision).

    Returns
    -------
    numpy.ndarray
        ``d.shape[:-1]`` values; a single row (1-D ``d``) is left to the einsum itself.
    """
    d = np.asarray(d, dtype=np.float64)
    M = np.ascontiguousarray(M, dtype=np.float64)
    if d.ndim < 2 or M.ndim != 2 or M.shape != (d.shape[-1], d.shape[-1]):
        return 0.5 * np.einsum("...i,ij,...j->...", d, M, d)
    m = d.shape[-1]
    out = np.empty(d.shape[:-1])
    if out.size:
        _half_quadratic_kernel(np.ascontiguousarray(d.reshape(-1, m).T), M, out.reshape(-1))
    return out
