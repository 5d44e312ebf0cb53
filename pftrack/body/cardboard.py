"""The cardboard model (Ju, Black and Yacoob 1996): a rigid trapezoid per real bone.

Each of the ten real bones carries one quadrilateral whose two parallel sides
are perpendicular to the bone. Its extent along the bone is the part's
extent (so the shin's patch reaches the sole and the torso's the bottom of the
pelvis) plus an overlap of half the joint width into the middle joint (so a
bent knee shows no notch between the patches); its extent across the bone at
each end is the part's chord perpendicular to the bone at 15 % and 85 % of the
bone's length (measured on the same part contours as the deformable model).
"""

from __future__ import annotations

import numpy as np

from ..pose import (BONE_INDEX, BONE_PARENT, JOINTS, N_JOINT_ANGLES, PARTS, angles_from_joints,
                    forward_kinematics, unpack_state)
from .contours import chord_extent
from .model import PART_BONES, PART_CHAINS, CardboardModel, REAL_BONES
from .skinning import as_states, bone_frames, joint_axis, local_coords

#: Where along a bone its two widths are measured (fractions of its length).
WIDTH_AT = (0.15, 0.85)


def part_trapezoids(contour, joints, part: str, joint_width: float) -> np.ndarray:
    """(2, 4, 2) trapezoids (bone-local (along, across) corners) of one part's two bones.

    Parameters
    ----------
    contour : (N, 2) array_like
        The part's outline at the source pose, frame pixels.
    joints : (15, 2) array_like
        Joints at the source pose, ``JOINTS`` order, frame pixels.
    part : str
    joint_width : float
        The part's width across its middle joint.
    """
    j = np.asarray(joints, float)
    j0, j1, _ = (j[JOINTS.index(n)] for n in PART_CHAINS[part])
    c = np.asarray(contour, float)
    angles, lengths, _ = angles_from_joints(j)
    e, n = bone_frames(angles)
    b1, b2 = (BONE_INDEX[b] for b in PART_BONES[part])
    axis = joint_axis(e[b1], e[b2])
    on_second = (c - j1) @ axis >= 0
    overlap = [min(joint_width / 2.0, lengths[b] / 2.0) for b in (b1, b2)]
    out = np.empty((2, 4, 2))
    for i, (b, origin, pts) in enumerate(((b1, j0, c[~on_second]), (b2, j1, c[on_second]))):
        L = lengths[b]
        along = local_coords(pts, origin, e[b], n[b])[:, 0] if len(pts) else np.array([0.0, L])
        if i == 0:
            s0, s1 = min(float(along.min()), 0.0), L + overlap[0]
        else:
            s0, s1 = -overlap[1], max(float(along.max()), L)
        ext = []
        for f in WIDTH_AT:
            ch = chord_extent(c, origin + f * L * e[b], n[b])
            ext.append(ch if ch is not None else (-joint_width / 2.0, joint_width / 2.0))
        (lo0, hi0), (lo1, hi1) = ext
        out[i] = [[s0, lo0], [s1, lo1], [s1, hi1], [s0, hi0]]
    return out


def build_cardboard(contours: dict, joints, height_px: float, joint_widths: dict,
                    source: dict, replicate: dict | None = None) -> CardboardModel:
    """A cardboard model from the five part contours at a source pose.

    Parameters
    ----------
    contours : dict
        Part -> (N, 2) outline in frame pixels (parts in ``replicate`` may be absent).
    joints : (15, 2) array_like
        Source joints, frame pixels.
    height_px : float
    joint_widths : dict
        Part -> width across its middle joint.
    source : dict
    replicate : dict, optional
        Hidden part -> visible part whose trapezoids it copies (same bone-local shape).
    """
    j = np.asarray(joints, float)
    _, lengths, _ = angles_from_joints(j)
    traps = {}
    replicate = replicate or {}
    for part in PARTS:
        if part not in replicate:
            traps[part] = part_trapezoids(contours[part], j, part, joint_widths[part])
    for hidden, visible in replicate.items():
        traps[hidden] = traps[visible].copy()
    quads = np.empty((N_JOINT_ANGLES, 4, 2))
    for part in PARTS:
        for i, b in enumerate(PART_BONES[part]):
            quads[REAL_BONES.index(b)] = traps[part][i]
    return CardboardModel(np.asarray(lengths, float), float(height_px), quads, source)


def pose_cardboard(model: CardboardModel, states) -> np.ndarray:
    """Trapezoids of a cardboard model at many poses, vectorised.

    Parameters
    ----------
    model : CardboardModel
    states : (P, 16) array_like

    Returns
    -------
    numpy.ndarray
        (P, 10, 4, 2) quadrilaterals (x, y), one per real bone in ``BONES[:10]`` order.
    """
    s = as_states(states)
    angles, root = unpack_state(s)
    joints = forward_kinematics(angles, root, model.lengths)
    e, n = (f[:, :N_JOINT_ANGLES] for f in bone_frames(angles))
    o = joints[:, BONE_PARENT[:N_JOINT_ANGLES]]           # (P, 10, 2)
    q = model.trapezoids                                    # (10, 4, 2)
    return (o[:, :, None, :] + q[None, :, :, 0, None] * e[:, :, None, :]
            + q[None, :, :, 1, None] * n[:, :, None, :])

