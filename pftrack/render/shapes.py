"""Body shapes of the silhouette renderer: 15 presets, one held-out body, a JSON spec.

A :class:`BodyShape` fixes a body's skeleton (segment lengths, absolute, in
metres: a reference 1.75 m skeleton times the stature factor times one factor
per segment group) and its flesh and clothing (radii and semi-axes in metres).
:func:`apply_shape` retargets any :class:`~pftrack.motion3d.Motion3D` to those
segment lengths, so one preset is one body whatever mocap subject performed
the motion (like the paper's 15 scanned bodies).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import numpy as np

from ..errors import PftrackError
from ..fileio import read_json
from ..motion3d import SEGMENTS, Motion3D, RENDER_JOINT_INDEX, rescale_segments, segment_lengths

REFERENCE_STATURE_M = 1.75
# Segment lengths (metres) of the reference body, from standard anthropometric
# fractions of stature (Drillis & Contini, as tabulated by Winter).
REFERENCE_LENGTHS: dict[str, float] = {
    "torso": 0.49,           # pelvis centre -> base of neck
    "head": 0.29,            # base of neck -> head top joint
    "hip_width": 0.09,       # pelvis centre -> hip joint
    "upper_leg": 0.43,
    "lower_leg": 0.43,
    "foot": 0.16,            # ankle -> toe joint
    "shoulder_width": 0.175,  # base of neck -> shoulder joint
    "upper_arm": 0.32,
    "lower_arm": 0.255,
    "hand": 0.085,           # wrist -> hand joint
}
SEGMENT_GROUP: dict[str, str] = {
    "neck": "torso", "head_top": "head",
    "l_hip": "hip_width", "r_hip": "hip_width",
    "l_knee": "upper_leg", "r_knee": "upper_leg",
    "l_ankle": "lower_leg", "r_ankle": "lower_leg",
    "l_toe": "foot", "r_toe": "foot",
    "l_shoulder": "shoulder_width", "r_shoulder": "shoulder_width",
    "l_elbow": "upper_arm", "r_elbow": "upper_arm",
    "l_wrist": "lower_arm", "r_wrist": "lower_arm",
    "l_hand": "hand", "r_hand": "hand",
}
LENGTH_GROUPS: tuple[str, ...] = tuple(REFERENCE_LENGTHS)


@dataclass(frozen=True)
class BodyShape:
    """One rendered body: skeleton proportions, flesh and clothing.

    Lengths are factors (``stature`` on the reference 1.75 m skeleton, the
    group factors on top of it); every radius or semi-axis is in metres.
    Pairs are (proximal, distal); ellipsoid semi-axes are (sagittal, i.e.
    along the walking direction; lateral, i.e. towards the camera; vertical,
    along the segment). Garment lengths are in *leg units*: 0 at the hip joint,
    1 at the knee, 2 at the ankle (linear in between, along the limb).
    """

    name: str
    sex: str
    stature: float = 1.0
    torso: float = 1.0
    head: float = 1.0
    hip_width: float = 1.0
    upper_leg: float = 1.0
    lower_leg: float = 1.0
    foot: float = 1.0
    shoulder_width: float = 1.0
    upper_arm: float = 1.0
    lower_arm: float = 1.0
    hand: float = 1.0
    thigh_r: tuple[float, float] = (0.085, 0.056)
    shin_r: tuple[float, float] = (0.053, 0.036)
    upper_arm_r: tuple[float, float] = (0.047, 0.039)
    forearm_r: tuple[float, float] = (0.039, 0.028)
    hand_r: tuple[float, float] = (0.034, 0.028)
    hand_length: float = 0.17     # wrist -> fingertip centre, along wrist -> hand joint
    foot_r: tuple[float, float] = (0.035, 0.024)  # heel, toe
    heel_back: float = 0.05       # heel centre behind the ankle, along the foot
    heel_down: float = 0.03       # heel centre below the ankle, along the shin
    neck_r: float = 0.056
    head_axes: tuple[float, float, float] = (0.100, 0.078, 0.120)
    head_center: float = 0.6      # fraction of neck -> head_top
    chest_axes: tuple[float, float, float] = (0.115, 0.165, 0.205)
    chest_center: float = 0.62    # fraction of root -> neck
    pelvis_axes: tuple[float, float, float] = (0.105, 0.17, 0.14)
    pelvis_center: float = 0.06
    coat: bool = False
    coat_length: float = 0.85
    coat_slack: float = 0.03
    coat_hem_r: float = 0.15
    skirt: bool = False
    skirt_length: float = 1.0
    skirt_slack: float = 0.02
    skirt_hem_r: float = 0.2

    def __post_init__(self):
        for f in fields(self):
            try:
                object.__setattr__(self, f.name, _check_value(f.name, getattr(self, f.name)))
            except ValueError as e:
                raise PftrackError(f"body shape {self.name!r}: {e}") from None

    def segment_lengths(self) -> np.ndarray:
        """(18,) target segment lengths in metres, ``SEGMENTS`` order."""
        return np.array([REFERENCE_LENGTHS[SEGMENT_GROUP[s]] * self.stature
                         * getattr(self, SEGMENT_GROUP[s]) for s in SEGMENTS])


_KINDS: dict[str, str] = {
    "name": "name", "sex": "sex",
    **{g: "factor" for g in ("stature",) + LENGTH_GROUPS},
    "thigh_r": "pair", "shin_r": "pair", "upper_arm_r": "pair", "forearm_r": "pair",
    "hand_r": "pair", "foot_r": "pair",
    "hand_length": "length", "heel_back": "offset", "heel_down": "offset", "neck_r": "length",
    "head_axes": "triple", "chest_axes": "triple", "pelvis_axes": "triple",
    "head_center": "fraction", "chest_center": "fraction", "pelvis_center": "fraction",
    "coat": "bool", "coat_length": "leg", "coat_slack": "offset", "coat_hem_r": "length",
    "skirt": "bool", "skirt_length": "leg", "skirt_slack": "offset", "skirt_hem_r": "length",
}
_MAX_M = 2.0  # no radius or offset of a human body part exceeds this


def _number(v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise TypeError
    try:
        v = float(v)
    except OverflowError:  # a JSON integer too large for a float
        raise TypeError from None
    if not math.isfinite(v):
        raise TypeError
    return v


def _check_value(key: str, v):
    """Validated, normalised value of field ``key``; ValueError says what is wrong."""
    kind = _KINDS[key]
    try:
        if kind == "name":
            if not isinstance(v, str) or not v.strip():
                raise TypeError
            return v
        if kind == "sex":
            if v not in ("male", "female"):
                raise TypeError
            return v
        if kind == "bool":
            if not isinstance(v, (bool, np.bool_)):
                raise TypeError
            return bool(v)
        if kind in ("pair", "triple"):
            n = 2 if kind == "pair" else 3
            if isinstance(v, (str, bytes)) or len(v) != n:
                raise TypeError
            out = tuple(_number(x) for x in v)
            lo = 0.0 if kind == "pair" else 1e-3
            if not all(lo <= x <= _MAX_M for x in out):
                raise TypeError
            return out
        x = _number(v)
        ok = {"factor": 0.3 <= x <= 3.0, "length": 1e-3 <= x <= _MAX_M,
              "offset": 0.0 <= x <= _MAX_M, "fraction": 0.0 <= x <= 1.0,
              "leg": 0.05 <= x <= 2.0}[kind]
        if not ok:
            raise TypeError
        return x
    except TypeError:
        pass
    expect = {
        "name": "a non-empty string", "sex": "'male' or 'female'", "bool": "true or false",
        "pair": f"2 numbers in [0, {_MAX_M}] m", "triple": f"3 numbers in [0.001, {_MAX_M}] m",
        "factor": "a number in [0.3, 3]", "length": f"a number in [0.001, {_MAX_M}] m",
        "offset": f"a number in [0, {_MAX_M}] m", "fraction": "a number in [0, 1]",
        "leg": "a number in [0.05, 2] leg units (0 hip, 1 knee, 2 ankle)",
    }[kind]
    raise ValueError(f"bad value for {key!r}: expected {expect}, got {v!r}")


def _vary(base: BodyShape, name: str, *, girth: float = 1.0, depth: float = 1.0,
          belly: float = 1.0, legs: float = 1.0, arms: float = 1.0, **kw) -> BodyShape:
    """A preset derived from ``base``: limb radii x girth, torso depth x depth (pelvis
    also x belly), leg and arm segment factors x legs / arms, then explicit fields."""
    def g(p):
        return tuple(round(x * girth, 4) for x in p)
    ch, pe = base.chest_axes, base.pelvis_axes
    new = replace(
        base, name=name,
        thigh_r=g(base.thigh_r), shin_r=g(base.shin_r), upper_arm_r=g(base.upper_arm_r),
        forearm_r=g(base.forearm_r), hand_r=g(base.hand_r),
        neck_r=round(base.neck_r * girth, 4),
        chest_axes=(round(ch[0] * depth, 4), round(ch[1] * girth, 4), ch[2]),
        pelvis_axes=(round(pe[0] * depth * belly, 4), round(pe[1] * girth, 4), pe[2]),
        upper_leg=base.upper_leg * legs, lower_leg=base.lower_leg * legs,
        upper_arm=base.upper_arm * arms, lower_arm=base.lower_arm * arms)
    return replace(new, **kw)


_MALE = BodyShape(name="m_average", sex="male")
_FEMALE = BodyShape(
    name="f_average", sex="female", stature=0.93, shoulder_width=0.9, hip_width=1.05,
    upper_leg=1.01, thigh_r=(0.086, 0.054), shin_r=(0.051, 0.033),
    upper_arm_r=(0.042, 0.034), forearm_r=(0.034, 0.024), hand_r=(0.030, 0.025),
    hand_length=0.155, foot_r=(0.031, 0.021), heel_back=0.045, heel_down=0.027,
    neck_r=0.047, head_axes=(0.095, 0.074, 0.112), chest_axes=(0.118, 0.145, 0.19),
    pelvis_axes=(0.112, 0.175, 0.14))


def _presets() -> list[BodyShape]:
    m, f = _MALE, _FEMALE
    return [
        m,
        _vary(m, "m_tall_thin", girth=0.85, depth=0.85, legs=1.03, stature=1.07),
        _vary(m, "m_short_stocky", girth=1.12, depth=1.12, legs=0.96, stature=0.94, torso=1.03),
        _vary(m, "m_heavy", girth=1.22, depth=1.3, belly=1.35),
        _vary(m, "m_athletic", girth=1.08, depth=1.12, belly=0.88, stature=1.03, shoulder_width=1.08),
        _vary(m, "m_long_legs", girth=0.95, legs=1.06, stature=1.02, torso=0.94),
        _vary(m, "m_coat", girth=1.05, depth=1.05, coat=True, coat_length=0.85),
        f,
        _vary(f, "f_petite", girth=0.9, depth=0.95, stature=0.88),
        _vary(f, "f_tall", girth=0.95, legs=1.03, stature=0.99),
        _vary(f, "f_slim", girth=0.82, depth=0.85, stature=0.94),
        _vary(f, "f_curvy", girth=1.1, depth=1.12, belly=1.1),
        _vary(f, "f_heavy", girth=1.25, depth=1.3, belly=1.3, stature=0.92),
        _vary(f, "f_skirt", skirt=True, skirt_length=1.0, skirt_hem_r=0.2),
        _vary(f, "f_coat", girth=1.02, stature=0.95, coat=True, coat_length=1.05,
              coat_hem_r=0.17),
    ]


_DEFAULTS: tuple[BodyShape, ...] = tuple(_presets())
_BY_NAME = {s.name: s for s in _DEFAULTS}
_HOLDOUT = _vary(_MALE, "holdout_m_broad", girth=1.08, depth=1.15, belly=1.1, legs=0.98,
                 arms=1.02, stature=1.04, torso=1.04, shoulder_width=1.05, head=0.97)


# Two more bodies outside the presets and never used for tuning: a thin, long-legged man and a
# broad woman, the extremes the presets' range does not reach (leave-subject-out checks, docs/tracking.md).
_UNSEEN = (_vary(_MALE, "unseen_m_thin_long", girth=0.8, depth=0.82, legs=1.08, stature=1.06, torso=0.95),
           _vary(_FEMALE, "unseen_f_broad", girth=1.15, depth=1.2, belly=1.2, legs=0.97))


def unseen_shapes() -> list[BodyShape]:
    """Bodies outside :func:`default_shapes`: the held-out shape and two extremes, for honest checks."""
    return [_HOLDOUT, *_UNSEEN]


def default_shapes() -> list[BodyShape]:
    """The 15 presets: 7 male, 8 female, thin to heavy; m_coat, f_skirt and f_coat clothed."""
    return list(_DEFAULTS)


def holdout_shape() -> BodyShape:
    """A 16th body, not among :func:`default_shapes`, for honest held-out tests."""
    return _HOLDOUT


def get_shape(name: str) -> BodyShape:
    """A preset (or the held-out shape) by name."""
    for extra in (_HOLDOUT, *_UNSEEN):
        if name == extra.name:
            return extra
    try:
        return _BY_NAME[name]
    except KeyError:
        raise PftrackError(f"unknown body shape {name!r}; presets are: "
                           f"{', '.join(_BY_NAME)} (and {', '.join(x.name for x in unseen_shapes())})") from None


def shape_to_dict(shape: BodyShape) -> dict:
    """All fields of ``shape`` as a JSON-ready dict (tuples become lists)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(shape).items()}


def shape_from_json(spec: str | Path | dict) -> BodyShape:
    """A body shape from a JSON spec: a named base preset with any fields overridden.

    The spec is an object with an optional ``"base"`` (a preset name; default
    ``m_average``, or ``f_average`` when ``"sex": "female"``), an optional
    ``"name"`` (default ``<base>_custom``) and any :class:`BodyShape` fields,
    e.g. ``{"base": "f_slim", "name": "me", "stature": 0.97, "skirt": true}``.

    Parameters
    ----------
    spec : str, pathlib.Path or dict
        A JSON file or an already parsed object.

    Raises
    ------
    PftrackError
        Naming the file (or ``<dict>``) and the bad key or value.
    """
    if isinstance(spec, dict):
        where, data = "<dict>", spec
    else:
        where = str(spec)
        data = read_json(spec)
    if not isinstance(data, dict):
        raise PftrackError(f"{where}: a body shape spec must be a JSON object, "
                           f"got {type(data).__name__}")
    data = dict(data)
    known = set(_KINDS)
    for key in data:
        if key != "base" and key not in known:
            raise PftrackError(f"{where}: unknown body shape key {key!r}; known keys: base, "
                               f"{', '.join(_KINDS)}")
    base_name = data.pop("base", "f_average" if data.get("sex") == "female" else "m_average")
    if not isinstance(base_name, str) or base_name not in _BY_NAME:
        raise PftrackError(f"{where}: bad value for 'base': expected one of "
                           f"{', '.join(_BY_NAME)}, got {base_name!r}")
    data.setdefault("name", f"{base_name}_custom")
    values = {}
    for key, v in data.items():
        try:
            values[key] = _check_value(key, v)
        except ValueError as e:
            raise PftrackError(f"{where}: {e}") from None
    return replace(_BY_NAME[base_name], **values)


def apply_shape(motion: Motion3D, shape: BodyShape, keep_stride: bool = True) -> Motion3D:
    """Retarget a motion to the body's segment lengths.

    Each segment keeps its direction per frame and gets the body's length
    (factor = target / the motion's median length; a zero-length segment stays
    zero) through :func:`pftrack.motion3d.rescale_segments`, which also keeps
    the feet on the floor. With ``keep_stride`` the horizontal root path
    (X and Z, relative to frame 0) is scaled by the ratio of new to old leg
    length, so the stride follows the legs and the feet do not slide more
    than in the source.

    Parameters
    ----------
    motion : Motion3D
        World or camera frame (Y up in both).
    shape : BodyShape
    keep_stride : bool

    Returns
    -------
    Motion3D
        Applying it twice gives the same motion as once.
    """
    old = np.median(segment_lengths(motion), axis=0)
    target = shape.segment_lengths()
    scales = np.divide(target, old, out=np.ones_like(target), where=old > 1e-9)
    out = rescale_segments(motion, scales)
    if keep_stride:
        legs = [SEGMENTS.index(s) for s in ("l_knee", "l_ankle", "r_knee", "r_ankle")]
        old_leg = old[legs].sum()
        k = (old[legs] * scales[legs]).sum() / old_leg if old_leg > 1e-9 else 1.0
        root = out.positions[:, RENDER_JOINT_INDEX["root"]]
        shift = (k - 1.0) * (root - root[:1])
        shift[:, 1] = 0.0
        out.positions += shift[:, None, :]
    out.meta["body_shape"] = shape.name
    return out
