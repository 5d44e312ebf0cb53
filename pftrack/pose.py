"""The 2D pose model of the paper (Fig. 3E) and its vectorised forward kinematics.

Conventions (``DESIGN.md``): image coordinates, x right, y down, pixels (or
metres, for side-view motion before it is scaled to an image). 14 bones in a
fixed order; the first ten are the joint angles ``x``, the last four the
virtual angles ``v``; with the root position ``p`` they are the 16 degrees of
freedom. A bone angle is the signed angle in degrees from the bone's rest
direction (down or up) to the vector child - parent, positive when the child
lies ahead (+x) of the parent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .angles import wrap_deg

JOINTS: tuple[str, ...] = (
    "root", "neck", "head_top",
    "l_hip", "l_knee", "l_ankle",
    "r_hip", "r_knee", "r_ankle",
    "l_shoulder", "l_elbow", "l_wrist",
    "r_shoulder", "r_elbow", "r_wrist",
)
JOINT_INDEX = {name: i for i, name in enumerate(JOINTS)}


@dataclass(frozen=True)
class Bone:
    """One bone of the 2D model: name, parent and child joint, part, rest direction."""

    name: str
    parent: str
    child: str
    part: str
    rest: str  # "down" or "up"


BONE_TABLE: tuple[Bone, ...] = (
    Bone("torso", "root", "neck", "torso", "up"),
    Bone("head", "neck", "head_top", "torso", "up"),
    Bone("l_thigh", "l_hip", "l_knee", "l_leg", "down"),
    Bone("l_shin", "l_knee", "l_ankle", "l_leg", "down"),
    Bone("r_thigh", "r_hip", "r_knee", "r_leg", "down"),
    Bone("r_shin", "r_knee", "r_ankle", "r_leg", "down"),
    Bone("l_upper_arm", "l_shoulder", "l_elbow", "l_arm", "down"),
    Bone("l_forearm", "l_elbow", "l_wrist", "l_arm", "down"),
    Bone("r_upper_arm", "r_shoulder", "r_elbow", "r_arm", "down"),
    Bone("r_forearm", "r_elbow", "r_wrist", "r_arm", "down"),
    Bone("v_l_hip", "root", "l_hip", "virtual", "down"),
    Bone("v_r_hip", "root", "r_hip", "virtual", "down"),
    Bone("v_l_shoulder", "root", "l_shoulder", "virtual", "up"),
    Bone("v_r_shoulder", "root", "r_shoulder", "virtual", "up"),
)
BONES: tuple[str, ...] = tuple(b.name for b in BONE_TABLE)
BONE_INDEX = {name: i for i, name in enumerate(BONES)}
N_BONES = 14
N_JOINT_ANGLES = 10  # the first ten bones: the local models' x
N_DOF = 16  # 14 angles + root (x, y)
PARTS: tuple[str, ...] = ("torso", "l_leg", "r_leg", "l_arm", "r_arm")

BONE_PARENT = np.array([JOINT_INDEX[b.parent] for b in BONE_TABLE], dtype=np.int64)
BONE_CHILD = np.array([JOINT_INDEX[b.child] for b in BONE_TABLE], dtype=np.int64)
# +1 for bones resting down (dy = L cos), -1 for bones resting up (dy = -L cos).
BONE_REST_SIGN = np.array([1.0 if b.rest == "down" else -1.0 for b in BONE_TABLE])

# Order in which forward kinematics visits the bones: a bone's parent joint is
# placed before the bone (virtual bones first, they carry the limbs' roots).
FK_ORDER = np.array([BONE_INDEX[n] for n in (
    "v_l_hip", "v_r_hip", "v_l_shoulder", "v_r_shoulder", "torso", "head",
    "l_thigh", "l_shin", "r_thigh", "r_shin",
    "l_upper_arm", "l_forearm", "r_upper_arm", "r_forearm")], dtype=np.int64)


def forward_kinematics(angles_deg, root, lengths) -> np.ndarray:
    """Joint positions of many poses at once.

    Parameters
    ----------
    angles_deg : (..., 14) array_like
        Bone angles in degrees, in ``BONES`` order.
    root : (..., 2) array_like
        Root position (x, y), y down.
    lengths : (14,) or (..., 14) array_like
        Bone lengths, same unit as ``root``.

    Returns
    -------
    numpy.ndarray
        (..., 15, 2) joint positions in ``JOINTS`` order.
    """
    a = np.deg2rad(np.asarray(angles_deg, dtype=float))
    root = np.asarray(root, dtype=float)
    lengths = np.broadcast_to(np.asarray(lengths, dtype=float), a.shape)
    dx = lengths * np.sin(a)
    dy = lengths * np.cos(a) * BONE_REST_SIGN
    out = np.empty(a.shape[:-1] + (len(JOINTS), 2))
    out[..., 0, :] = root
    for b in FK_ORDER:
        out[..., BONE_CHILD[b], 0] = out[..., BONE_PARENT[b], 0] + dx[..., b]
        out[..., BONE_CHILD[b], 1] = out[..., BONE_PARENT[b], 1] + dy[..., b]
    return out


def angles_from_joints(joints) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bone angles, bone lengths and root from joint positions (inverse of FK).

    Parameters
    ----------
    joints : (..., 15, 2) array_like
        Joint positions in ``JOINTS`` order, y down.

    Returns
    -------
    angles : (..., 14) numpy.ndarray
        Bone angles in degrees, wrapped to (-180, 180].
    lengths : (..., 14) numpy.ndarray
        Bone lengths.
    root : (..., 2) numpy.ndarray
        Root position.
    """
    j = np.asarray(joints, dtype=float)
    d = j[..., BONE_CHILD, :] - j[..., BONE_PARENT, :]
    dx, dy = d[..., 0], d[..., 1] * BONE_REST_SIGN
    angles = wrap_deg(np.rad2deg(np.arctan2(dx, dy)))
    lengths = np.hypot(d[..., 0], d[..., 1])
    return np.asarray(angles), lengths, j[..., 0, :].copy()


def pack_state(angles_deg, root) -> np.ndarray:
    """Pack (…,14) angles and (…,2) root into the (…,16) state vector [x, v, p]."""
    return np.concatenate([np.asarray(angles_deg, float), np.asarray(root, float)], axis=-1)


def unpack_state(state) -> tuple[np.ndarray, np.ndarray]:
    """Split a (…,16) state vector into (…,14) angles and (…,2) root."""
    s = np.asarray(state, dtype=float)
    return s[..., :N_BONES], s[..., N_BONES:N_DOF]


def joint_angle_error(pred_deg, true_deg) -> float:
    """The paper's joint angle error (``DESIGN.md``): mean over frames of the mean
    over the 10 joint-angle bones of the wrapped absolute difference, in degrees."""
    p = np.asarray(pred_deg, float)[..., :N_JOINT_ANGLES]
    t = np.asarray(true_deg, float)[..., :N_JOINT_ANGLES]
    return float(np.nanmean(np.abs(wrap_deg(p - t))))


def virtual_angle_error(pred_deg, true_deg) -> float:
    """Mean wrapped absolute error of the four virtual angles, in degrees."""
    p = np.asarray(pred_deg, float)[..., N_JOINT_ANGLES:N_BONES]
    t = np.asarray(true_deg, float)[..., N_JOINT_ANGLES:N_BONES]
    return float(np.nanmean(np.abs(wrap_deg(p - t))))
