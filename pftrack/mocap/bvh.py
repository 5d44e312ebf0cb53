"""BVH (Biovision hierarchy) reader.

BVH does not say its length unit. Unless the caller gives ``units_to_m``,
:func:`estimate_units_to_m` guesses it from the rest-pose leg length (hip to
ankle), and the choice is recorded in :attr:`BVHMotion.units_source`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParseError, PftrackError
from .asf import INCH_M, last_line, parse_float, read_lines

CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CHANNEL_LOOKUP = {c.lower(): c for c in CHANNEL_NAMES}
# Candidate length units (metres per file unit), and the adult leg length the guess aims at.
UNIT_CANDIDATES = {"m": 1.0, "asf (1/0.45 inch)": INCH_M / 0.45, "inch": INCH_M, "cm": 0.01, "mm": 0.001}
TYPICAL_LEG_M = 0.85


@dataclass
class BVHJoint:
    """One BVH joint. ``offset`` and ``end_site`` are in file units."""

    name: str
    parent: str | None
    offset: np.ndarray
    channels: tuple[str, ...] = ()
    first_channel: int = 0
    children: list[str] = field(default_factory=list)
    end_site: np.ndarray | None = None
    line: int = 0


@dataclass
class BVHMotion:
    """A BVH file.

    Attributes
    ----------
    path : str
    joints : list of BVHJoint
        Depth-first file order (parents first).
    frames : (F, n_channels) float array
        Raw channel values (file units, degrees).
    frame_time : float
        Seconds per frame.
    units_to_m : float
        Metres per file unit, given or estimated.
    units_source : str
        How ``units_to_m`` was chosen.
    """

    path: str
    joints: list[BVHJoint]
    frames: np.ndarray
    frame_time: float
    units_to_m: float = 1.0
    units_source: str = ""

    @property
    def n_channels(self) -> int:
        return sum(len(j.channels) for j in self.joints)

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    def joint(self, name: str) -> BVHJoint:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)


class _Tokens:
    """Whitespace tokens of the HIERARCHY part, each with its line number."""

    def __init__(self, path, lines: list[str], start: int, stop: int):
        self.path = path
        self.items = [(tok, i + 1) for i in range(start, stop) for tok in lines[i].split()]
        self.k = 0
        self.last_line = last_line(lines[:stop])

    def next(self, what: str) -> tuple[str, int]:
        if self.k >= len(self.items):
            raise ParseError(self.path, f"file ends inside HIERARCHY (expected {what})", line=self.last_line)
        self.k += 1
        return self.items[self.k - 1]

    def expect(self, word: str) -> int:
        tok, line = self.next(repr(word))
        if tok.lower() != word.lower():
            raise ParseError(self.path, f"expected {word!r}, found {tok!r}", line=line)
        return line

    def floats(self, n: int, what: str) -> np.ndarray:
        vals = []
        for _ in range(n):
            tok, line = self.next(what)
            vals.append(parse_float(self.path, tok, line, what))
        return np.array(vals)


def read_bvh(path: str | Path, units_to_m: float | None = None) -> BVHMotion:
    """Read a BVH file.

    Parameters
    ----------
    path : str or Path
    units_to_m : float, optional
        Metres per file unit. Default: estimated from the leg length, see
        :func:`estimate_units_to_m`.

    Returns
    -------
    BVHMotion

    Raises
    ------
    ParseError
        On malformed content (1-based line given), a missing section, a row
        with the wrong number of values, a frame count that does not match the
        rows, or zero frames.
    """
    lines = read_lines(path)
    starts = [i for i, s in enumerate(lines) if s.strip()]
    if not starts:
        raise ParseError(path, "empty file (expected HIERARCHY)", line=1)
    if lines[starts[0]].strip().upper() != "HIERARCHY":
        raise ParseError(path, f"expected HIERARCHY, found {lines[starts[0]].strip()[:40]!r}", line=starts[0] + 1)
    motion_at = next((i for i in starts if lines[i].strip().upper() == "MOTION"), None)
    if motion_at is None:
        raise ParseError(path, "missing MOTION section (truncated file?)", line=last_line(lines))
    tokens = _Tokens(path, lines, starts[0] + 1, motion_at)
    joints: list[BVHJoint] = []
    tok, line = tokens.next("ROOT")
    if tok.upper() != "ROOT":
        raise ParseError(path, f"expected ROOT, found {tok!r}", line=line)
    _read_joint(tokens, joints, None, line)
    if tokens.k < len(tokens.items):
        tok, line = tokens.items[tokens.k]
        raise ParseError(path, f"unexpected {tok!r} after the root joint (only one ROOT is supported)", line=line)
    n_channels = sum(len(j.channels) for j in joints)
    frames, frame_time = _read_motion(path, lines, motion_at, n_channels)
    bvh = BVHMotion(path=str(path), joints=joints, frames=frames, frame_time=frame_time)
    if units_to_m is None:
        bvh.units_to_m, bvh.units_source = estimate_units_to_m(bvh)
    else:
        if not (units_to_m > 0 and math.isfinite(units_to_m)):
            raise PftrackError(f"units_to_m must be a positive number, got {units_to_m}")
        bvh.units_to_m, bvh.units_source = float(units_to_m), "given"
    return bvh


def _read_joint(tokens: _Tokens, joints: list[BVHJoint], parent: str | None, line: int) -> None:
    path = tokens.path
    name, nline = tokens.next("joint name")
    if name == "{":
        raise ParseError(path, "joint without a name", line=nline)
    if any(j.name == name for j in joints):
        raise ParseError(path, f"duplicate joint name {name!r}", line=nline)
    tokens.expect("{")
    tokens.expect("OFFSET")
    offset = tokens.floats(3, f"OFFSET of {name}")
    joint = BVHJoint(name=name, parent=parent, offset=offset, line=line,
                     first_channel=sum(len(j.channels) for j in joints))
    joints.append(joint)
    if parent is not None:
        next(j for j in joints if j.name == parent).children.append(name)
    while True:
        tok, tline = tokens.next(f"'}}' closing {name}")
        key = tok.upper()
        if key == "CHANNELS":
            if joint.channels:
                raise ParseError(path, f"joint {name!r} has two CHANNELS lines", line=tline)
            ntok, cline = tokens.next("channel count")
            if not ntok.isdecimal() or int(ntok) > 6:
                raise ParseError(path, f"channel count must be 0..6, found {ntok!r}", line=cline)
            chans = []
            for _ in range(int(ntok)):
                c, cl = tokens.next("channel name")
                if c.lower() not in _CHANNEL_LOOKUP:
                    raise ParseError(path, f"unknown channel {c!r} (expected e.g. Xposition, Zrotation)", line=cl)
                chans.append(_CHANNEL_LOOKUP[c.lower()])
            if len(set(chans)) != len(chans):
                raise ParseError(path, f"joint {name!r} lists a channel twice", line=cline)
            joint.channels = tuple(chans)
        elif key == "JOINT":
            _read_joint(tokens, joints, name, tline)
        elif key == "END":
            tokens.expect("Site")
            if joint.end_site is not None:
                raise ParseError(path, f"joint {name!r} has two End Sites", line=tline)
            tokens.expect("{")
            tokens.expect("OFFSET")
            joint.end_site = tokens.floats(3, f"End Site OFFSET of {name}")
            tokens.expect("}")
        elif key == "}":
            return
        else:
            raise ParseError(path, f"unexpected {tok!r} in joint {name!r}", line=tline)


def _read_motion(path, lines: list[str], motion_at: int, n_channels: int) -> tuple[np.ndarray, float]:
    i = motion_at + 1
    header = {}
    for key in ("frames:", "frame time:"):
        while i < len(lines) and not lines[i].strip():
            i += 1
        if i >= len(lines):
            raise ParseError(path, f"file ends before '{key}'", line=last_line(lines))
        s = lines[i].strip()
        if not s.lower().startswith(key):
            raise ParseError(path, f"expected '{key.capitalize()}', found {s[:40]!r}", line=i + 1)
        header[key] = (s[len(key):].strip(), i + 1)
        i += 1
    tok, fline = header["frames:"]
    if not tok.isdecimal():
        raise ParseError(path, f"frame count must be a non-negative integer, found {tok!r}", line=fline)
    n = int(tok)
    if n == 0:
        raise ParseError(path, "no frames (empty motion)", line=fline)
    tok, tline = header["frame time:"]
    frame_time = parse_float(path, tok, tline, "frame time")
    if not frame_time > 0:
        raise ParseError(path, f"frame time must be positive, found {tok!r}", line=tline)
    rows = []
    for k in range(i, len(lines)):
        toks = lines[k].split()
        if not toks:
            continue
        if len(rows) == n:
            raise ParseError(path, f"more motion rows than 'Frames: {n}'", line=k + 1)
        if len(toks) != n_channels:
            raise ParseError(path, f"frame {len(rows)}: expected {n_channels} values, found {len(toks)}",
                             line=k + 1)
        try:
            row = np.array(toks, dtype=float)
        except ValueError:
            row = None
        if row is None or not np.all(np.abs(row) <= 1e9):
            # Slow path only to name the culprit.
            row = np.array([parse_float(path, t, k + 1, f"frame {len(rows)}") for t in toks])
        rows.append(row)
    if len(rows) < n:
        raise ParseError(path, f"only {len(rows)} motion rows, 'Frames: {n}' announced (truncated file?)",
                         line=last_line(lines))
    return np.array(rows, dtype=float).reshape(n, n_channels), frame_time


def rest_leg_length(bvh: BVHMotion) -> float | None:
    """Hip-to-ankle distance of the rest pose in file units, or None if no leg is recognised."""
    from .kinematics import bvh_forward
    from .points import find_render_joints

    seg = bvh_forward(bvh, frames=np.zeros((1, bvh.n_channels)), units_to_m=1.0)
    try:
        pts = find_render_joints(seg, path=bvh.path)
    except PftrackError:
        return None
    legs = [np.linalg.norm(pts[f"{s}_hip"][0] - pts[f"{s}_ankle"][0]) for s in ("l", "r")]
    return float(np.mean(legs))


def estimate_units_to_m(bvh: BVHMotion) -> tuple[float, str]:
    """Guess metres per file unit from the rest-pose leg length.

    Of metres, CMU ASF units (1/0.45 inch, used by BVH conversions of CMU
    data), inches, centimetres and millimetres, the unit whose leg length is
    closest (in ratio) to an adult's 0.85 m wins. In file units that means a
    hip-to-ankle length below ~3.6 -> metres, 3.6-22 -> ASF units, 22-53 ->
    inches, 53-270 -> centimetres, above -> millimetres. Without a
    recognisable leg, half the rest-pose height stands in for it.

    Returns
    -------
    (units_to_m, description)
    """
    leg = rest_leg_length(bvh)
    what = "hip-ankle length"
    if leg is None or not leg > 0:
        from .kinematics import bvh_forward

        seg = bvh_forward(bvh, frames=np.zeros((1, bvh.n_channels)), units_to_m=1.0)
        ys = np.concatenate([np.r_[seg.origin[n][0, 1], seg.end[n][0, 1]] for n in seg.names])
        leg = float(ys.max() - ys.min()) / 2
        what = "half the rest height"
    if not leg > 0:
        return INCH_M, "inch (default: the skeleton has no extent)"
    name, factor = min(UNIT_CANDIDATES.items(), key=lambda kv: abs(math.log(leg * kv[1] / TYPICAL_LEG_M)))
    return factor, f"{name}, estimated from the rest {what} {leg:.4g} file units"
