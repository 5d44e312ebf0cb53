"""3D forward kinematics of ASF/AMC and BVH motion, vectorised over frames.

Both formats end up as :class:`Segments`: for every segment (ASF bone or BVH
joint) its origin and end point per frame, in metres, in the file's world
frame. Rotation matrices act on column vectors.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .amc import AMCMotion
from .asf import Skeleton

if TYPE_CHECKING:  # bvh imports this module for its rest pose
    from .bvh import BVHMotion


@dataclass
class Segments:
    """Origin and end of every segment per frame.

    Attributes
    ----------
    names : list of str
        Parents before children; ``root`` first for ASF.
    parent : dict
        Name -> parent name (None for the root).
    origin, end : dict
        Name -> (F, 3) metres. ASF: origin is the parent bone's end (root: the
        root position), end = origin + rotated direction * length (root: its
        origin). BVH: origin is the joint position, end is its first child's
        origin, else its End Site, else its origin.
    rotation : dict
        Name -> (F, 3, 3) global rotation.
    source : str
        ``asf`` or ``bvh``.
    """

    names: list[str]
    parent: dict[str, str | None]
    origin: dict[str, np.ndarray]
    end: dict[str, np.ndarray]
    rotation: dict[str, np.ndarray] = field(default_factory=dict)
    source: str = ""

    @property
    def n_frames(self) -> int:
        return len(next(iter(self.origin.values())))


# --------------------------------------------------------------------------- rotations

def axis_rotation(axis: str, angle_rad) -> np.ndarray:
    """(F, 3, 3) rotations by ``angle_rad`` (F,) about the x, y or z axis."""
    a = np.atleast_1d(np.asarray(angle_rad, float))
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i = "xyz".index(axis.lower())
    j, k = (i + 1) % 3, (i + 2) % 3
    R[..., i, i] = 1.0
    R[..., j, j] = c
    R[..., k, k] = c
    R[..., k, j] = s
    R[..., j, k] = -s
    return R


def rotations_applied_in_order(axes, angles_rad, n: int) -> np.ndarray:
    """Rotation that applies axis rotations one after another, first listed first.

    Acclaim semantics: ``dof rx ry rz`` means ``Rz @ Ry @ Rx``.

    Parameters
    ----------
    axes : sequence of ``'x' | 'y' | 'z'``
    angles_rad : sequence of (F,) arrays or scalars, one per axis
    n : int
        Number of frames F (the result for no axes is the identity).
    """
    R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    for ax, ang in zip(axes, angles_rad):
        R = axis_rotation(ax, np.broadcast_to(ang, (n,))) @ R
    return R


def rotations_composed_in_order(axes, angles_rad, n: int) -> np.ndarray:
    """Product of axis rotations in the listed order (BVH semantics: ``Z X Y`` means ``Rz @ Rx @ Ry``)."""
    R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    for ax, ang in zip(axes, angles_rad):
        R = R @ axis_rotation(ax, np.broadcast_to(ang, (n,)))
    return R


def axis_matrix(angles_deg, order: str) -> np.ndarray:
    """(3, 3) ASF ``axis`` matrix C: x, y, z angles in degrees applied in ``order`` (e.g. ``XYZ``)."""
    angles = np.deg2rad(np.asarray(angles_deg, float))
    axes = [o.lower() for o in order]
    return rotations_applied_in_order(axes, [angles["xyz".index(a)] for a in axes], 1)[0]


# --------------------------------------------------------------------------- ASF / AMC

def asf_local_rotations(skeleton: Skeleton, motion: AMCMotion) -> dict[str, np.ndarray]:
    """Per bone (and root) the local rotation L = C · M · C⁻¹, (F, 3, 3).

    M applies the bone's rotation dofs in the order listed (root: rotation
    channels in the root ``order``); C is the bone's ``axis`` matrix (root:
    ``orientation`` in the root ``axis`` order). A bone's global rotation is
    its parent's global rotation times L.
    """
    F = motion.n_frames
    out = {}
    items = [("root", skeleton.root_order, axis_matrix(skeleton.root_orientation, skeleton.root_axis))]
    items += [(n, b.dof, axis_matrix(b.axis, b.axis_order)) for n, b in skeleton.bones.items()]
    for name, dof, C in items:
        ch = motion.channels.get(name)
        axes, angles = [], []
        for k, d in enumerate(dof):
            if d in ("rx", "ry", "rz"):
                axes.append(d[1])
                angles.append(np.deg2rad(ch[:, k]) if ch is not None else np.zeros(F))
        M = rotations_applied_in_order(axes, angles, F)
        out[name] = C @ M @ C.T
    return out


def _channel(skeleton: Skeleton, motion: AMCMotion, name: str, dof_name: str, F: int) -> np.ndarray:
    dof = skeleton.root_order if name == "root" else skeleton.bones[name].dof
    ch = motion.channels.get(name)
    if ch is None or dof_name not in dof:
        return np.zeros(F)
    return ch[:, dof.index(dof_name)]


def asf_forward(skeleton: Skeleton, motion: AMCMotion) -> Segments:
    """Forward kinematics of an ASF skeleton driven by AMC channels (Acclaim semantics).

    Parameters
    ----------
    skeleton : Skeleton
    motion : AMCMotion

    Returns
    -------
    Segments
        In metres (``skeleton.units_to_m``), the ASF world frame (CMU: Y up).

    Notes
    -----
    Root position = ``:root position`` + (TX, TY, TZ). Bone b with parent p:
    ``G_b = G_p · C_b · M_b · C_b⁻¹`` and ``end_b = end_p + G_b · direction_b ·
    (length_b + l)``. Translation dofs of non-root bones (rare; CMU has none)
    are taken in the bone's axis frame: they add ``G_p · C_b · M_b · t``.
    """
    F = motion.n_frames
    s = skeleton.units_to_m
    local = asf_local_rotations(skeleton, motion)
    t = np.stack([_channel(skeleton, motion, "root", d, F) for d in ("tx", "ty", "tz")], axis=1)
    root_pos = (skeleton.root_position[None, :] + t) * s
    origin = {"root": root_pos}
    end = {"root": root_pos}
    rot = {"root": local["root"]}
    parent: dict[str, str | None] = {"root": None}
    for name in skeleton.topological_order():
        b = skeleton.bones[name]
        p = b.parent
        G = rot[p] @ local[name]
        vec = b.direction[None, :] * (b.length + _channel(skeleton, motion, name, "l", F))[:, None]
        vec = np.einsum("fij,fj->fi", G, vec)
        if any(d in b.dof for d in ("tx", "ty", "tz")):
            tt = np.stack([_channel(skeleton, motion, name, d, F) for d in ("tx", "ty", "tz")], axis=1)
            C = axis_matrix(b.axis, b.axis_order)
            vec = vec + np.einsum("fij,fj->fi", G @ C, tt)
        origin[name] = end[p]
        end[name] = end[p] + vec * s
        rot[name] = G
        parent[name] = p
    names = ["root"] + skeleton.topological_order()
    return Segments(names=names, parent=parent, origin=origin, end=end, rotation=rot, source="asf")


# --------------------------------------------------------------------------- BVH

def bvh_forward(bvh: "BVHMotion", frames: np.ndarray | None = None, units_to_m: float | None = None) -> Segments:
    """Forward kinematics of a BVH motion (standard semantics).

    Parameters
    ----------
    bvh : BVHMotion
    frames : (F, n_channels) array, optional
        Channel values to use instead of ``bvh.frames`` (e.g. zeros for the rest pose).
    units_to_m : float, optional
        Metres per file unit; default ``bvh.units_to_m``.

    Returns
    -------
    Segments

    Notes
    -----
    A joint's local rotation is the product of its rotation channels in the
    listed order (``Zrotation Xrotation Yrotation`` = Rz · Rx · Ry); its
    position is parent position + parent global rotation · (OFFSET +
    position channels). Angles are degrees.
    """
    data = bvh.frames if frames is None else np.asarray(frames, float)
    s = bvh.units_to_m if units_to_m is None else units_to_m
    F = len(data)
    origin, end, rot, parent = {}, {}, {}, {}
    for j in bvh.joints:
        axes, angles = [], []
        t = np.zeros((F, 3))
        for k, ch in enumerate(j.channels):
            col = data[:, j.first_channel + k]
            if ch.endswith("rotation"):
                axes.append(ch[0].lower())
                angles.append(np.deg2rad(col))
            else:
                t[:, "xyz".index(ch[0].lower())] = col
        L = rotations_composed_in_order(axes, angles, F)
        local = (j.offset[None, :] + t) * s
        if j.parent is None:
            origin[j.name] = local
            rot[j.name] = L
        else:
            Gp = rot[j.parent]
            origin[j.name] = origin[j.parent] + np.einsum("fij,fj->fi", Gp, local)
            rot[j.name] = Gp @ L
        parent[j.name] = j.parent
    for j in bvh.joints:
        if j.children:
            end[j.name] = origin[j.children[0]]
        elif j.end_site is not None:
            end[j.name] = origin[j.name] + np.einsum("fij,j->fi", rot[j.name], j.end_site * s)
        else:
            end[j.name] = origin[j.name]
    return Segments(names=[j.name for j in bvh.joints], parent=parent, origin=origin, end=end,
                    rotation=rot, source="bvh")
