"""Export ASF/AMC motion to BVH (metres, joints named after the ASF bones).

The BVH joint of ASF bone b sits at b's origin and turns with b's global
rotation G_b, so the child offsets are the rest-pose bone vectors
``direction * length`` (ASF directions are world-frame at rest, where every
G is the identity) and the per-frame local rotation is ``G_parent⁻¹ · G_b =
C_b · M_b · C_b⁻¹``, written as Euler angles. Reading the file back with
:func:`pftrack.mocap.bvh.read_bvh` gives the same 3D positions.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import PftrackError
from ..fileio import write_text_atomic
from .amc import AMCMotion
from .asf import Skeleton
from .kinematics import asf_forward, asf_local_rotations

ROTATION_ORDER = "ZXY"


def _euler_deg(R: np.ndarray, order: str) -> np.ndarray:
    """(F, 3) angles in degrees such that ``R = R_order[0] · R_order[1] · R_order[2]`` (BVH semantics)."""
    # scipy's upper-case (intrinsic) sequences compose exactly like BVH channel lists.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gimbal lock: still an exact decomposition
        return Rotation.from_matrix(R).as_euler(order.upper(), degrees=True)


def _fmt(v: float) -> str:
    s = f"{v:.9f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def write_bvh(path: str | Path, skeleton: Skeleton, channels: AMCMotion, fps: float) -> None:
    """Write an ASF skeleton and its AMC motion as a BVH file.

    Parameters
    ----------
    path : str or Path
        Output file, written atomically.
    skeleton : Skeleton
    channels : AMCMotion
        Motion of ``skeleton``.
    fps : float
        Frame rate (``Frame Time = 1/fps``).

    Notes
    -----
    Lengths are written in metres; the root has position channels, every
    joint ``Zrotation Xrotation Yrotation``; leaf bones end in an End Site.
    The result reads back with ``units_to_m=1`` (the default leg-length guess
    also picks metres for a human).

    Raises
    ------
    PftrackError
        For a non-positive ``fps`` or bones with translation dofs (BVH offsets
        of End Sites cannot move).
    """
    if not (np.isfinite(fps) and fps > 0):
        raise PftrackError(f"frame rate must be positive, got {fps}")
    moving = [n for n, b in skeleton.bones.items() if any(d in b.dof for d in ("tx", "ty", "tz", "l"))]
    if moving:
        raise PftrackError(f"cannot export bones with translation dofs to BVH: {', '.join(moving)}")
    s = skeleton.units_to_m
    seg = asf_forward(skeleton, channels)
    local = asf_local_rotations(skeleton, channels)
    F = channels.n_frames

    lines = ["HIERARCHY"]
    columns: list[np.ndarray] = []

    def vec(v) -> str:
        return " ".join(_fmt(x) for x in v)

    def joint(name: str, offset: np.ndarray, depth: int) -> None:
        pad = "  " * depth
        kids = skeleton.root_children if name == "root" else skeleton.bones[name].children
        lines.append(f"{pad}{'ROOT' if name == 'root' else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {vec(offset)}")
        rot = " ".join(f"{a}rotation" for a in ROTATION_ORDER)
        if name == "root":
            lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition {rot}")
            columns.append(seg.origin["root"])
        else:
            lines.append(f"{pad}  CHANNELS 3 {rot}")
        columns.append(_euler_deg(local[name], ROTATION_ORDER))
        bone_vec = np.zeros(3) if name == "root" else skeleton.bones[name].direction * skeleton.bones[name].length * s
        for k in kids:
            joint(k, bone_vec, depth + 1)
        if not kids and name != "root":
            lines.append(f"{pad}  End Site")
            lines.append(f"{pad}  {{")
            lines.append(f"{pad}    OFFSET {vec(bone_vec)}")
            lines.append(f"{pad}  }}")
        lines.append(f"{pad}}}")

    joint("root", np.zeros(3), 0)
    data = np.concatenate(columns, axis=1)
    lines += ["MOTION", f"Frames: {F}", f"Frame Time: {1.0 / fps:.17g}"]
    lines += [" ".join(_fmt(x) for x in row) for row in data]
    write_text_atomic(path, "\n".join(lines) + "\n")
