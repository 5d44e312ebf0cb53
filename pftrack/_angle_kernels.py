"""numba kernel of the angle wrap (:func:`pftrack.angles.wrap_deg`), one pass in place.

The tracker wraps a few dozen small arrays a frame (the particles' angles after each
diffusion, the deviations of every circular mean and covariance, the predictions); in
NumPy each wrap was five or six array calls (a range test, ``np.mod``, the subtraction,
the test for -180 and its fix), a few microseconds each whatever the size. The kernel
makes the reference's operations on every value: ``((a + 180) mod 360) - 180`` with -180
turned to +180. numba's float ``%`` is NumPy's ``np.mod`` (an exact fmod moved to the sign
of the divisor, NaN for infinities), and it is skipped on [0, 360), where it is the identity
but for -0.0, which the subtraction of 180 makes the same -180 again.
``tests/test_search_fast.py`` compares it with the plain formula, specials included.
"""

from __future__ import annotations

import numba


@numba.njit(cache=True)
def wrap_shifted_inplace(w):
    """Wrap the flat float64 array ``w = a + 180`` (degrees) into ``wrap_deg(a)``, in place."""
    for i in range(w.shape[0]):
        v = w[i]
        if not (0.0 <= v < 360.0):
            v = v % 360.0
        v -= 180.0
        w[i] = 180.0 if v == -180.0 else v


@numba.njit(cache=True)
def wrap_value(v):
    """``wrap_deg`` of one float (degrees), for other kernels: the same operations as
    :func:`wrap_shifted_inplace` on ``v + 180``."""
    w = v + 180.0
    if not (0.0 <= w < 360.0):
        w = w % 360.0
    w -= 180.0
    return 180.0 if w == -180.0 else w
