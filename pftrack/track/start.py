"""A robust start: repair a limb of a given start pose that the silhouette and the database contradict.

Start poses come from a user's labels or from mocap, and one limb can be wrong
(a labelling slip, a capture glitch: an arm 180 degrees off). The AR(2)
prediction of frame 2 extrapolates from the two start frames, so one wrong limb
there makes both frames' motion wrong and can derail the whole track.

Each limb (two bones: thigh and shin, or upper arm and forearm) of a start pose
is checked against the poses of the database region that the frame's silhouette
retrieves. A limb is repaired when it is far from every such pose
(``min_dev_deg`` on either bone, both labellings of the region's limbs counted)
*and* a region pose's limb explains the silhouette better; the repaired limb is
then polished on the silhouette alone by a short Powell search over its two
angles. Every repair is reported, never silent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..angles import wrap_deg
from ..pose import BONE_INDEX, N_DOF
from .optimizer import optimize_map

LIMBS = {"l_leg": ("l_thigh", "l_shin"), "r_leg": ("r_thigh", "r_shin"),
         "l_arm": ("l_upper_arm", "l_forearm"), "r_arm": ("r_upper_arm", "r_forearm")}
_MIRROR = {"l_leg": "r_leg", "r_leg": "l_leg", "l_arm": "r_arm", "r_arm": "l_arm"}
# A limb of a walking person within 40 degrees of none of the region's poses (either side's
# limb) is not a pose the silhouette's neighbours make; the tracker's own errors stay far below.
DEFAULT_MIN_DEV_DEG = 40.0
POLISH_EVALS = 120
POLISH_STEP_DEG = 5.0


@dataclass
class LimbRepair:
    """One repaired limb of a start frame (written to ``run.json``)."""

    frame: int
    limb: str
    before_deg: list
    after_deg: list
    e_lik_before: float
    e_lik_after: float

    def record(self) -> dict:
        """JSON-serialisable summary."""
        return {"frame": self.frame, "limb": self.limb,
                "before_deg": [round(float(v), 2) for v in self.before_deg],
                "after_deg": [round(float(v), 2) for v in self.after_deg],
                "e_lik_before": round(float(self.e_lik_before), 5),
                "e_lik_after": round(float(self.e_lik_after), 5)}


def repair_start_pose(state: np.ndarray, likelihood, region_angles: np.ndarray, frame: int = 0,
                      min_dev_deg: float = DEFAULT_MIN_DEV_DEG) -> tuple[np.ndarray, list[LimbRepair]]:
    """Check each limb of one start state against the silhouette and the database region.

    Parameters
    ----------
    state : (16,) the given start state
    likelihood : callable
        (P, 16) states -> (P,) E_lik of the frame.
    region_angles : (N, 14) or (N, 10)
        Bone angles of the database poses the frame's silhouette retrieves.
    frame : int
        Index of the start frame (for the report).
    min_dev_deg : float
        A limb this far (on either bone) from every region pose's limb is implausible.

    Returns
    -------
    state : (16,) the state with implausible limbs repaired (a copy)
    repairs : list of :class:`LimbRepair`
    """
    x = np.array(state, float)
    region = np.asarray(region_angles, float)
    repairs = []
    for limb, bones in LIMBS.items():
        cols = [BONE_INDEX[b] for b in bones]
        mirror = [BONE_INDEX[b] for b in LIMBS[_MIRROR[limb]]]
        cand = np.unique(np.round(np.concatenate([region[:, cols], region[:, mirror]]), 1), axis=0)
        dev = np.abs(wrap_deg(cand - x[cols])).max(axis=1)
        if len(cand) == 0 or dev.min() <= min_dev_deg:
            continue
        states = np.repeat(x[None], len(cand) + 1, axis=0)
        states[1:, cols] = cand
        e = np.asarray(likelihood(states), float)
        best = 1 + int(np.argmin(e[1:]))
        if not e[best] < e[0]:
            continue
        step = np.zeros(N_DOF)
        step[cols] = POLISH_STEP_DEG
        polished = optimize_map(likelihood, states[best], step, max_evals=POLISH_EVALS)
        new = polished.state if polished.energy <= e[best] else states[best]
        repairs.append(LimbRepair(frame, limb, list(x[cols]), list(new[cols]), float(e[0]),
                                  float(min(polished.energy, e[best]))))
        x = new
    return x, repairs
