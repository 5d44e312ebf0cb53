"""Map mocap segments (ASF bones, BVH joints) to the 19 render joints of :mod:`pftrack.motion3d`.

A *spec* names a point of a segment: ``"origin:Hips"`` or ``"end:lfemur"``.
Each naming scheme gives, per render joint, candidate specs (first match
wins); the first scheme that finds all 19 joints is used. Names are compared
case-insensitively, ignoring ``_ - . space`` and any ``namespace:`` prefix
(``mixamorig:LeftUpLeg`` matches ``LeftUpLeg``). Left and right are the
subject's own (CMU ``l*`` bones are the subject's left).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParseError
from ..motion3d import RENDER_JOINTS
from .kinematics import Segments


def _side(spec: dict[str, list[str]], side: str) -> dict[str, list[str]]:
    """Instantiate ``{s}``/``{S}``/``{Side}`` placeholders for one side."""
    S = side.upper()
    Side = {"l": "Left", "r": "Right"}[side]
    return {k.format(s=side): [c.format(s=side, S=S, Side=Side) for c in v] for k, v in spec.items()}


_ASF_LIMB = {
    "{s}_hip": ["end:{s}hipjoint"],
    "{s}_knee": ["end:{s}femur"],
    "{s}_ankle": ["end:{s}tibia"],
    "{s}_toe": ["end:{s}toes", "end:{s}foot"],
    "{s}_shoulder": ["end:{s}clavicle"],
    "{s}_elbow": ["end:{s}humerus"],
    "{s}_wrist": ["end:{s}radius"],
    "{s}_hand": ["end:{s}hand", "end:{s}wrist"],
}
_BVH_LIMB = {
    "{s}_hip": ["origin:{Side}UpLeg", "origin:{S}UpLeg", "origin:{Side}Hip", "origin:{S}Hip",
                "origin:{Side}Thigh", "end:{S}HipJoint"],
    "{s}_knee": ["origin:{Side}Leg", "origin:{S}Leg", "origin:{Side}Knee", "origin:{S}Knee",
                 "origin:{Side}Shin", "origin:{Side}LowLeg"],
    "{s}_ankle": ["origin:{Side}Foot", "origin:{S}Foot", "origin:{Side}Ankle", "origin:{S}Ankle"],
    "{s}_toe": ["end:{Side}ToeBase", "end:{S}ToeBase", "end:{Side}Toe", "end:{S}Toe",
                "end:{Side}Foot", "end:{S}Foot", "end:{Side}Ankle", "end:{S}Ankle"],
    "{s}_shoulder": ["origin:{Side}Arm", "origin:{S}Arm", "origin:{Side}UpArm", "origin:{S}UpArm",
                     "origin:{Side}UpperArm"],
    "{s}_elbow": ["origin:{Side}ForeArm", "origin:{S}ForeArm", "origin:{Side}LowArm", "origin:{S}LowArm",
                  "origin:{Side}Elbow", "origin:{S}Elbow"],
    "{s}_wrist": ["origin:{Side}Hand", "origin:{S}Hand", "origin:{Side}Wrist", "origin:{S}Wrist"],
    "{s}_hand": ["end:{Side}Hand", "end:{Side}FingerBase", "end:{S}Hand", "end:{S}FingerBase",
                 "end:{Side}Wrist", "end:{S}Wrist"],
}

SCHEMES: dict[str, dict[str, list[str]]] = {
    # CMU ASF bone names; also a BVH written by pftrack.mocap.bvh_export keeps them.
    "cmu-asf": {
        "root": ["origin:root"],
        "neck": ["end:thorax"],
        "head_top": ["end:head"],
        **_side(_ASF_LIMB, "l"), **_side(_ASF_LIMB, "r"),
    },
    # CMU BVH conversions (cgspeed) and similar Left*/Right* or L*/R* rigs.
    "bvh": {
        "root": ["origin:Hips", "origin:Hip", "origin:Pelvis", "origin:root"],
        "neck": ["origin:Neck", "end:Spine1", "origin:Neck1", "end:Chest"],
        "head_top": ["end:Head"],
        **_side(_BVH_LIMB, "l"), **_side(_BVH_LIMB, "r"),
    },
}


def _norm(name: str) -> str:
    name = name.rsplit(":", 1)[-1]
    return "".join(ch for ch in name.lower() if ch not in "_-. ")


def find_render_joints(segments: Segments, path: str = "") -> dict[str, np.ndarray]:
    """Positions of the 19 render joints.

    Parameters
    ----------
    segments : Segments
    path : str
        Source file, for the error message.

    Returns
    -------
    dict
        Render joint name -> (F, 3) array (views into ``segments``).

    Raises
    ------
    ParseError
        If no naming scheme finds every render joint; the message lists the
        joints missing under the closest scheme and the segment names seen.
    """
    lookup = {}
    for n in segments.names:
        lookup.setdefault(_norm(n), n)
    best = None
    for scheme, table in SCHEMES.items():
        found, missing = {}, []
        for joint in RENDER_JOINTS:
            for spec in table[joint]:
                where, name = spec.split(":", 1)
                real = lookup.get(_norm(name))
                if real is not None:
                    found[joint] = (segments.origin if where == "origin" else segments.end)[real]
                    break
            else:
                missing.append(joint)
        if not missing:
            return found
        if best is None or len(missing) < len(best[1]):
            best = (scheme, missing)
    scheme, missing = best
    seen = ", ".join(segments.names[:60]) + (" ..." if len(segments.names) > 60 else "")
    raise ParseError(path, f"cannot find render joints {', '.join(missing)} (closest naming scheme "
                     f"{scheme!r}; segments seen: {seen})")


def render_positions(segments: Segments, path: str = "") -> np.ndarray:
    """(F, 19, 3) render joint positions in ``RENDER_JOINTS`` order."""
    pts = find_render_joints(segments, path)
    return np.stack([pts[j] for j in RENDER_JOINTS], axis=1)

