"""The one angle-wrap helper and circular operations on angles in degrees."""

from __future__ import annotations

import numpy as np


# Below this many values the range test costs more than the np.mod it would skip.
_RANGE_TEST_MIN = 64


def wrap_deg(a):
    """Wrap angles in degrees to the interval (-180, 180].

    Parameters
    ----------
    a : array_like
        Angles in degrees.

    Returns
    -------
    numpy.ndarray or float
        The same angles wrapped to (-180, 180].
    """
    w = np.asarray(a, dtype=float) + 180.0
    if w.ndim == 0:
        w = np.mod(w, 360.0) - 180.0
        # np.mod maps +180 to -180; the convention keeps +180 and excludes -180.
        return 180.0 if w == -180.0 else float(w)
    # The result is always ((a + 180) mod 360) - 180 with its -180 turned to +180: in one numba
    # pass over the new array (its layout kept, C or Fortran), value by value (_angle_kernels).
    flat = w.reshape(-1) if w.flags.c_contiguous else (w.T.reshape(-1) if w.flags.f_contiguous else None)
    if flat is not None and flat.base is not None:
        _wrap_kernel()(flat)
        return w
    return _wrap_numpy_shifted(w)


def _wrap_numpy_shifted(w):
    """:func:`wrap_deg` of the float array ``w = a + 180`` (modified) by NumPy alone."""
    # np.mod is the costly pass (a division per value) and is the identity on [0, 360): where
    # every value is already there it is skipped, which changes no bit.
    if w.size < _RANGE_TEST_MIN or not (w.min() >= 0.0 and w.max() < 360.0):
        np.mod(w, 360.0, out=w)
    w -= 180.0
    if w.size < _RANGE_TEST_MIN or not w.min() > -180.0:
        w[w == -180.0] = 180.0
    return w


_KERNEL = []


def _wrap_kernel():
    # Imported on the first array wrap: reading poses or evaluating a track needs no numba.
    if not _KERNEL:
        from ._angle_kernels import wrap_shifted_inplace

        _KERNEL.append(wrap_shifted_inplace)
    return _KERNEL[0]


def angle_diff_deg(a, b):
    """Wrapped difference ``a - b`` of angles in degrees, in (-180, 180]."""
    return wrap_deg(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))


def circular_mean_deg(a, axis=0, weights=None):
    """Circular mean of angles in degrees along ``axis`` (optionally weighted)."""
    r = np.deg2rad(np.asarray(a, dtype=float))
    if weights is None:
        s, c = np.sin(r).mean(axis=axis), np.cos(r).mean(axis=axis)
    else:
        w = np.asarray(weights, dtype=float)
        if axis == 0 and r.ndim == 2 and w.shape == r.shape[:1]:
            # The particle searches' case, several times a frame: np.average's own arithmetic
            # (weights as a column, products summed down the axis, over the weights' sum)
            # without its validation, so the same bits.
            col = w.reshape(-1, 1)
            scl = col.sum(axis=0)
            if np.any(scl == 0.0):
                raise ZeroDivisionError("Weights sum to zero, can't be normalized")
            s = np.multiply(np.sin(r), col).sum(axis=0) / scl
            c = np.multiply(np.cos(r), col).sum(axis=0) / scl
        else:
            s = np.average(np.sin(r), axis=axis, weights=w)
            c = np.average(np.cos(r), axis=axis, weights=w)
    return wrap_deg(np.rad2deg(np.arctan2(s, c)))


def interp_circular_deg(t_new, t, a):
    """Interpolate angle series on the circle.

    Linear interpolation of the unwrapped series, so the interpolant takes the
    short way round between neighbouring samples and never jumps across the wrap.

    Parameters
    ----------
    t_new : (M,) array_like
        Times at which to evaluate.
    t : (F,) array_like
        Increasing sample times.
    a : (F, ...) array_like
        Angles in degrees at ``t``; trailing axes are interpolated independently.

    Returns
    -------
    numpy.ndarray
        (M, ...) interpolated angles wrapped to (-180, 180].
    """
    t = np.asarray(t, dtype=float)
    t_new = np.asarray(t_new, dtype=float)
    a = np.asarray(a, dtype=float)
    un = np.rad2deg(np.unwrap(np.deg2rad(a), axis=0))
    flat = un.reshape(len(t), -1)
    out = np.empty((len(t_new), flat.shape[1]))
    for j in range(flat.shape[1]):
        out[:, j] = np.interp(t_new, t, flat[:, j])
    return wrap_deg(out.reshape((len(t_new),) + a.shape[1:]))
