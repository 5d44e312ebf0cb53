"""Constant-acceleration Kalman filter with a Rauch-Tung-Striebel smoother over one trajectory.

The state is (position, velocity, acceleration); the process noise is a piecewise white jerk
(``filterpy.common.Q_discrete_white_noise``). A frame without a measurement (NaN) is predicted
only, so its smoothed value is an interpolation with a larger variance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import PftrackError


@dataclass
class Smoothed:
    """A smoothed trajectory.

    Attributes
    ----------
    position, velocity, acceleration : (F,) float arrays
        Smoothed state per frame (units of the input per second, per second squared).
    position_std, velocity_std : (F,) float arrays
        Standard deviations from the smoothed covariance.
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    position_std: np.ndarray
    velocity_std: np.ndarray


def smooth_trajectory(y: np.ndarray, dt: float, measurement_std: np.ndarray | float,
                      jerk_std: float) -> Smoothed:
    """Smooth one 1D trajectory with a constant-acceleration Kalman filter and an RTS smoother.

    Parameters
    ----------
    y : (F,) array_like
        Measurements; NaN marks a frame without one.
    dt : float
        Seconds between frames.
    measurement_std : float or (F,) array_like
        Standard deviation of each measurement (same unit as ``y``).
    jerk_std : float
        Standard deviation of the white jerk driving the model (unit of ``y`` per s^3).

    Returns
    -------
    Smoothed

    Raises
    ------
    PftrackError
        If ``y`` holds no finite value or ``dt`` is not positive.
    """
    from filterpy.common import Q_discrete_white_noise
    from filterpy.kalman import KalmanFilter

    y = np.asarray(y, dtype=float)
    n = len(y)
    ok = np.isfinite(y)
    if not ok.any():
        raise PftrackError("cannot smooth a trajectory without a single known value")
    if not dt > 0:
        raise PftrackError(f"frame interval must be positive, got {dt}")
    r = np.broadcast_to(np.asarray(measurement_std, dtype=float), (n,))
    r = np.where(np.isfinite(r) & (r > 0), r, np.nanmedian(np.where(r > 0, r, np.nan)) if (r > 0).any() else 1e-3)
    kf = KalmanFilter(dim_x=3, dim_z=1)
    kf.F = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0, 0.0]])
    kf.Q = Q_discrete_white_noise(dim=3, dt=dt, var=float(jerk_std) ** 2)
    first = int(np.flatnonzero(ok)[0])
    spread = float(np.nanstd(y)) if ok.sum() > 1 else 1.0
    kf.x = np.array([[y[first]], [0.0], [0.0]])
    kf.P = np.diag([r[first] ** 2, (spread / dt) ** 2 + 1e-12, (spread / dt ** 2) ** 2 + 1e-12])
    means = np.zeros((n, 3, 1))
    covs = np.zeros((n, 3, 3))
    for t in range(n):
        if t > 0:
            kf.predict()
        if ok[t]:
            kf.update(np.array([[y[t]]]), R=np.array([[r[t] ** 2]]))
        means[t], covs[t] = kf.x, kf.P
    xs, ps, _, _ = kf.rts_smoother(means, covs)
    xs = xs[:, :, 0]
    return Smoothed(position=xs[:, 0], velocity=xs[:, 1], acceleration=xs[:, 2],
                    position_std=np.sqrt(np.maximum(ps[:, 0, 0], 0.0)),
                    velocity_std=np.sqrt(np.maximum(ps[:, 1, 1], 0.0)))
