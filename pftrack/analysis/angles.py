"""Clinical sagittal angles and the per-leg event signals, from the 2D pose (``DESIGN.md`` conventions).

Bone angles are positive when the child joint lies ahead (+x) of the parent. With the walking
direction ``d`` (+1 toward +x, -1 toward -x) every angle is first multiplied by ``d`` so that
"ahead" means ahead along the walk.

* Knee flexion = thigh - shin: a straight leg gives 0; in swing the shank trails the thigh
  (the ankle falls behind the knee), so the shin angle drops below the thigh's and flexion is positive.
* Hip flexion = thigh + torso: the trunk's downward direction has the down-rest angle -torso
  (the torso rests up), so the thigh's angle from the trunk's line is thigh - (-torso); a thigh
  swung forward, or a trunk leaning forward over a vertical thigh, is hip flexion (positive).
"""

from __future__ import annotations

import numpy as np

from ..angles import wrap_deg
from ..pose import BONE_INDEX, BONE_TABLE, JOINT_INDEX

SIDE_PREFIX = {"left": "l", "right": "r"}
_LEG_BONES = ("v_{p}_hip", "{p}_thigh", "{p}_shin")


def knee_flexion_deg(angles: np.ndarray, side: str, direction: float = 1.0) -> np.ndarray:
    """(F,) knee flexion in degrees of one side from (F, 14) bone angles."""
    p = SIDE_PREFIX[side]
    a = np.asarray(angles, float) * direction
    return wrap_deg(a[:, BONE_INDEX[f"{p}_thigh"]] - a[:, BONE_INDEX[f"{p}_shin"]])


def hip_flexion_deg(angles: np.ndarray, side: str, direction: float = 1.0) -> np.ndarray:
    """(F,) hip flexion in degrees of one side (thigh against the trunk) from (F, 14) bone angles."""
    p = SIDE_PREFIX[side]
    a = np.asarray(angles, float) * direction
    return wrap_deg(a[:, BONE_INDEX[f"{p}_thigh"]] + a[:, BONE_INDEX["torso"]])


def bone_lengths(joints: np.ndarray) -> np.ndarray:
    """(14,) median length of each bone over the frames where both its joints are known."""
    j = np.asarray(joints, float)
    d = np.stack([j[:, JOINT_INDEX[b.child]] - j[:, JOINT_INDEX[b.parent]] for b in BONE_TABLE], axis=1)
    return np.nanmedian(np.hypot(d[..., 0], d[..., 1]), axis=0)


def leg_length(joints: np.ndarray) -> float:
    """Median thigh + shin length over both legs (the unit of step length), in the joints' unit."""
    L = bone_lengths(joints)
    return float(np.nanmean([L[BONE_INDEX[f"{p}_thigh"]] + L[BONE_INDEX[f"{p}_shin"]] for p in "lr"]))


def ankle_offset(joints: np.ndarray, side: str, direction: float, unit: float) -> np.ndarray:
    """(F,) forward offset of the ankle from the root along the walk, in ``unit`` (a leg length)."""
    j = np.asarray(joints, float)
    a = j[:, JOINT_INDEX[f"{SIDE_PREFIX[side]}_ankle"], 0]
    return direction * (a - j[:, JOINT_INDEX["root"], 0]) / unit


def ankle_offset_std(angles: np.ndarray, spread: np.ndarray | None, lengths: np.ndarray, side: str,
                     unit: float) -> np.ndarray | None:
    """(F,) standard deviation of :func:`ankle_offset` from the angles' posterior spread (first order).

    The offset is the sum of ``L sin(angle)`` over the virtual hip, thigh and shin, so its variance is
    the sum of ``(L cos(angle) sd(angle))^2`` (the root's own spread cancels). None without a spread.
    """
    if spread is None:
        return None
    p = SIDE_PREFIX[side]
    var = np.zeros(len(angles))
    for name in _LEG_BONES:
        b = BONE_INDEX[name.format(p=p)]
        var = var + (lengths[b] * np.cos(np.deg2rad(angles[:, b])) * np.deg2rad(spread[:, b])) ** 2
    return np.sqrt(var) / unit
