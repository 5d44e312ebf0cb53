"""The paper's optimizer-based MAP estimate: scipy.optimize.minimize over the 16 DOF.

Method: Powell's derivative-free direction-set method. The likelihood rasterises
the model, so O is piecewise constant in the pose at the pixel scale: gradient
methods (BFGS, L-BFGS-B) see zero or meaningless finite differences, and
Nelder-Mead's simplex collapses in 16 dimensions. Powell's line searches along
scaled coordinate directions (degrees for angles, pixels for the root) step over
the pixel plateaus and converge in a few hundred evaluations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from ..angles import wrap_deg
from ..pose import N_BONES

DEFAULT_MAX_EVALS = 600


@dataclass
class OptimizerResult:
    state: np.ndarray
    energy: float
    evaluations: int
    message: str


def optimize_map(objective, x0: np.ndarray, step: np.ndarray, max_evals: int = DEFAULT_MAX_EVALS) -> OptimizerResult:
    """Minimise ``objective`` from ``x0`` with Powell's method.

    Parameters
    ----------
    objective : callable, (P, 16) -> (P,)
    x0 : (16,) initial point (Sec. 2.4 Step 4)
    step : (16,) initial direction lengths (degrees and pixels)
    max_evals : budget of objective evaluations
    """
    x0 = np.asarray(x0, float)
    step = np.asarray(step, float)

    def f(z):
        e = float(objective((x0 + z * step)[None])[0])
        return e if np.isfinite(e) else 1e300

    res = minimize(f, np.zeros_like(x0), method="Powell",
                   options={"maxfev": int(max_evals), "xtol": 0.05, "ftol": 1e-6})
    x = x0 + res.x * step
    x[:N_BONES] = wrap_deg(x[:N_BONES])
    e = float(objective(x[None])[0])
    e0 = float(objective(x0[None])[0])
    if not e <= e0:  # never return something worse than the start
        x, e = x0.copy(), e0
    return OptimizerResult(x, e, int(res.nfev) + 2, str(res.message))
