"""Acclaim ASF skeleton reader (the CMU motion capture database's skeleton format).

Also holds the small text helpers the AMC and BVH readers share, so that all
three report malformed input the same way: :class:`pftrack.errors.ParseError`
with the file and the 1-based line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParseError
from ..fileio import read_text

INCH_M = 0.0254
# Beyond this a number is taken as corrupt: no joint angle, offset or position
# in any unit comes near it, and it keeps products in the kinematics finite.
MAX_ABS = 1e9
ROTATION_DOFS = ("rx", "ry", "rz")
TRANSLATION_DOFS = ("tx", "ty", "tz")
BONE_DOFS = ROTATION_DOFS + TRANSLATION_DOFS + ("l",)


# --------------------------------------------------------------------------- text helpers

def read_lines(path: str | Path) -> list[str]:
    """Lines of a text file (LF or CRLF), decoded strictly as UTF-8.

    Raises
    ------
    ParseError
        If the file cannot be read or holds bytes that are not UTF-8 (the line
        of the first bad byte is reported).
    """
    # splitlines() would also split on form feeds and other exotic separators; be exact.
    return read_text(path).split("\n")


def last_line(lines: list[str]) -> int:
    """1-based number of the last non-blank line (1 for an empty file): where a truncated file ends."""
    for i in range(len(lines), 0, -1):
        if lines[i - 1].strip():
            return i
    return 1


def strip_comment(line: str) -> str:
    """The line without a ``# ...`` comment and surrounding whitespace."""
    i = line.find("#")
    return (line if i < 0 else line[:i]).strip()


def parse_float(path, token: str, lineno: int, what: str = "value", allow_inf: bool = False) -> float:
    """One finite float, or a ParseError naming the token."""
    try:
        v = float(token)
    except ValueError:
        raise ParseError(path, f"{what}: {token!r} is not a number", line=lineno) from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ParseError(path, f"{what}: {token!r} is not a finite number", line=lineno)
    if not math.isinf(v) and abs(v) > MAX_ABS:
        raise ParseError(path, f"{what}: {token!r} is implausibly large (|x| > {MAX_ABS:g})", line=lineno)
    return v


def parse_floats(path, tokens, lineno: int, what: str = "value", count: int | None = None) -> list[float]:
    """Several finite floats; with ``count``, exactly that many."""
    if count is not None and len(tokens) != count:
        raise ParseError(path, f"{what}: expected {count} numbers, found {len(tokens)}", line=lineno)
    return [parse_float(path, t, lineno, what) for t in tokens]


# --------------------------------------------------------------------------- data model

@dataclass
class Bone:
    """One ASF bone.

    ``direction`` is a unit vector in world coordinates of the rest pose,
    ``length`` is in ASF length units, ``axis`` holds the x, y, z angles of
    the bone's local frame in degrees, applied in ``axis_order`` (e.g. ``XYZ``).
    """

    name: str
    direction: np.ndarray
    length: float
    axis: np.ndarray
    axis_order: str = "XYZ"
    dof: tuple[str, ...] = ()
    limits: list[tuple[float, float]] = field(default_factory=list)
    id: int | None = None
    parent: str | None = None
    children: list[str] = field(default_factory=list)
    line: int = 0


@dataclass
class Skeleton:
    """An ASF skeleton.

    Attributes
    ----------
    path : str
    name, version, documentation : str
    length_unit : float
        The ``:units length`` value (CMU: 0.45).
    units_to_m : float
        Metres per ASF length unit, ``0.0254 / length_unit`` (one unit is
        ``1/length_unit`` inch).
    angle_unit : str
        ``deg`` or ``rad``, as declared; all angles stored here are degrees.
    root_order : tuple of str
        Root channels in AMC order, lower case (``tx ty tz rx ry rz``).
    root_axis : str
        Order of the root orientation rotations.
    root_position : (3,) ASF units
    root_orientation : (3,) degrees (x, y, z)
    bones : dict
        Name -> :class:`Bone`, file order, without the root.
    root_children : list of str
    """

    path: str
    name: str = ""
    version: str = ""
    documentation: str = ""
    mass: float = 1.0
    length_unit: float = 1.0
    units_to_m: float = INCH_M
    angle_unit: str = "deg"
    root_order: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")
    root_axis: str = "XYZ"
    root_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    root_orientation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    bones: dict[str, Bone] = field(default_factory=dict)
    root_children: list[str] = field(default_factory=list)

    def dof_count(self, name: str) -> int:
        """Number of AMC values on a line for bone ``name`` (root: its ``order``)."""
        return len(self.root_order) if name == "root" else len(self.bones[name].dof)

    def topological_order(self) -> list[str]:
        """Bone names, every parent before its children (root excluded)."""
        out: list[str] = []
        stack = list(reversed(self.root_children))
        while stack:
            n = stack.pop()
            out.append(n)
            stack.extend(reversed(self.bones[n].children))
        return out


# --------------------------------------------------------------------------- reader

def _axis_order(path, token: str, lineno: int) -> str:
    s = token.upper()
    if len(s) != 3 or sorted(s) != ["X", "Y", "Z"]:
        raise ParseError(path, f"axis order {token!r} must be a permutation of XYZ", line=lineno)
    return s


def _sections(path, lines: list[str]):
    """Split into (keyword, line number, [(lineno, content), ...]) per ``:section``."""
    sections = []
    for i, raw in enumerate(lines, start=1):
        s = strip_comment(raw)
        if not s:
            continue
        if s.startswith(":"):
            parts = s.split(None, 1)
            sections.append((parts[0][1:].lower(), i, [(i, parts[1])] if len(parts) > 1 else []))
        elif not sections:
            raise ParseError(path, f"expected a ':keyword' line, found {s!r}", line=i)
        else:
            sections[-1][2].append((i, s))
    return sections


def read_asf(path: str | Path) -> Skeleton:
    """Read an Acclaim ASF skeleton file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Skeleton
        Angles in degrees, lengths in ASF units (``units_to_m`` converts).

    Raises
    ------
    ParseError
        On any malformed content, with the 1-based line.
    """
    lines = read_lines(path)
    skel = Skeleton(path=str(path))
    seen: dict[str, int] = {}
    body = []
    for key, lineno, content in _sections(path, lines):
        if key in seen and key != "documentation":
            raise ParseError(path, f"section :{key} appears twice (first on line {seen[key]})", line=lineno)
        seen[key] = lineno
        body.append((key, lineno, content))
    for required in ("root",):
        if required not in seen:
            raise ParseError(path, f"missing section :{required}"
                             + (" (empty file)" if not body else ""), line=last_line(lines))
    # :units first: it decides how angles in :root and :bonedata are read.
    for key, lineno, content in body:
        if key == "units":
            _read_units(path, skel, content)
    for key, lineno, content in body:
        if key == "version":
            skel.version = " ".join(c for _, c in content)
        elif key == "name":
            skel.name = " ".join(c for _, c in content)
        elif key == "documentation":
            skel.documentation = "\n".join(c for _, c in content)
        elif key == "root":
            _read_root(path, skel, content)
        elif key == "bonedata":
            _read_bonedata(path, skel, lineno, content)
        elif key == "hierarchy":
            _read_hierarchy(path, skel, lineno, content)
        elif key == "units":
            pass
        else:
            raise ParseError(path, f"unknown section :{key}", line=lineno)
    if skel.bones and "hierarchy" not in seen:
        raise ParseError(path, "missing section :hierarchy", line=last_line(lines))
    _check_tree(path, skel)
    return skel


def _read_units(path, skel: Skeleton, content) -> None:
    for lineno, s in content:
        toks = s.split()
        key = toks[0].lower()
        if len(toks) != 2:
            raise ParseError(path, f":units {key}: expected one value", line=lineno)
        if key == "mass":
            skel.mass = parse_float(path, toks[1], lineno, "mass")
        elif key == "length":
            v = parse_float(path, toks[1], lineno, "length unit")
            if not v > 0:
                raise ParseError(path, f"length unit must be positive, got {toks[1]}", line=lineno)
            skel.length_unit = v
            skel.units_to_m = INCH_M / v
        elif key == "angle":
            unit = toks[1].lower()
            if unit not in ("deg", "rad"):
                raise ParseError(path, f"angle unit must be deg or rad, got {toks[1]!r}", line=lineno)
            skel.angle_unit = unit
        # Other unit keys carry no geometry; ignore them.


def _deg(skel: Skeleton, values) -> np.ndarray:
    v = np.asarray(values, float)
    return np.rad2deg(v) if skel.angle_unit == "rad" else v


def _read_root(path, skel: Skeleton, content) -> None:
    for lineno, s in content:
        toks = s.split()
        key = toks[0].lower()
        if key == "order":
            order = tuple(t.lower() for t in toks[1:])
            bad = [t for t in order if t not in ROTATION_DOFS + TRANSLATION_DOFS]
            if bad or len(set(order)) != len(order):
                raise ParseError(path, f"root order {' '.join(toks[1:])!r}: channels must be distinct "
                                 "TX TY TZ RX RY RZ", line=lineno)
            skel.root_order = order
        elif key == "axis":
            if len(toks) != 2:
                raise ParseError(path, "root axis: expected one order string such as XYZ", line=lineno)
            skel.root_axis = _axis_order(path, toks[1], lineno)
        elif key == "position":
            skel.root_position = np.array(parse_floats(path, toks[1:], lineno, "root position", 3))
        elif key == "orientation":
            skel.root_orientation = _deg(skel, parse_floats(path, toks[1:], lineno, "root orientation", 3))
        else:
            raise ParseError(path, f"unknown :root keyword {toks[0]!r}", line=lineno)


def _read_bonedata(path, skel: Skeleton, section_line: int, content) -> None:
    bone: dict | None = None
    i = 0
    while i < len(content):
        lineno, s = content[i]
        toks = s.split()
        key = toks[0].lower()
        if key == "begin":
            if bone is not None:
                raise ParseError(path, "'begin' inside a bone block (missing 'end')", line=lineno)
            bone = {"line": lineno}
        elif key == "end":
            if bone is None:
                raise ParseError(path, "'end' without 'begin'", line=lineno)
            _finish_bone(path, skel, bone, lineno)
            bone = None
        elif bone is None:
            raise ParseError(path, f"{toks[0]!r} outside a begin/end bone block", line=lineno)
        elif key == "limits":
            # Limits may continue over the next lines, one "(lo hi)" pair per line.
            text = s.split(None, 1)[1] if len(toks) > 1 else ""
            while i + 1 < len(content) and content[i + 1][1].startswith("("):
                i += 1
                text += " " + content[i][1]
            bone["limits"] = (lineno, _parse_limits(path, text, lineno))
        elif key in bone:
            raise ParseError(path, f"bone keyword {key!r} given twice", line=lineno)
        else:
            bone[key] = (lineno, toks[1:])
        i += 1
    if bone is not None:
        raise ParseError(path, "bone block not closed with 'end'", line=content[-1][0] if content else section_line)


def _parse_limits(path, text: str, lineno: int) -> list[tuple[float, float]]:
    toks = text.replace("(", " ( ").replace(")", " ) ").split()
    out = []
    k = 0
    while k < len(toks):
        if toks[k] != "(" or k + 3 >= len(toks) or toks[k + 3] != ")":
            raise ParseError(path, f"limits: expected '(low high)' pairs, found {text.strip()!r}", line=lineno)
        lo = parse_float(path, toks[k + 1], lineno, "limit", allow_inf=True)
        hi = parse_float(path, toks[k + 2], lineno, "limit", allow_inf=True)
        out.append((lo, hi))
        k += 4
    return out


def _finish_bone(path, skel: Skeleton, raw: dict, end_line: int) -> None:
    start = raw.pop("line")
    for key in ("name", "direction", "length"):
        if key not in raw:
            raise ParseError(path, f"bone block lacks '{key}'", line=start)
    lineno, toks = raw["name"]
    if len(toks) != 1:
        raise ParseError(path, "bone name must be one word", line=lineno)
    name = toks[0]
    if name == "root":
        raise ParseError(path, "a bone may not be called 'root'", line=lineno)
    if name in skel.bones:
        raise ParseError(path, f"duplicate bone {name!r} (first on line {skel.bones[name].line})", line=lineno)
    lineno, toks = raw["direction"]
    direction = np.array(parse_floats(path, toks, lineno, "direction", 3))
    lineno, toks = raw["length"]
    length = parse_floats(path, toks, lineno, "length", 1)[0]
    if length < 0:
        raise ParseError(path, f"negative bone length {length}", line=lineno)
    if length > 0 and not np.linalg.norm(direction) > 1e-12:
        raise ParseError(path, "bone direction is the zero vector", line=raw["direction"][0])
    axis, order = np.zeros(3), "XYZ"
    if "axis" in raw:
        lineno, toks = raw["axis"]
        if len(toks) != 4:
            raise ParseError(path, "axis: expected three angles and an order string (e.g. 0 0 20 XYZ)",
                             line=lineno)
        axis = _deg(skel, parse_floats(path, toks[:3], lineno, "axis"))
        order = _axis_order(path, toks[3], lineno)
    dof: tuple[str, ...] = ()
    if "dof" in raw:
        lineno, toks = raw["dof"]
        dof = tuple(t.lower() for t in toks)
        bad = [t for t in dof if t not in BONE_DOFS]
        if bad:
            raise ParseError(path, f"unknown dof {bad[0]!r} (expected rx ry rz tx ty tz l)", line=lineno)
        if len(set(dof)) != len(dof):
            raise ParseError(path, "a dof is listed twice", line=lineno)
    limits: list[tuple[float, float]] = []
    if "limits" in raw:
        lineno, limits = raw["limits"]
        if len(limits) != len(dof):
            raise ParseError(path, f"{len(limits)} limits for {len(dof)} dofs", line=lineno)
    bone_id = None
    if "id" in raw:
        lineno, toks = raw["id"]
        try:
            bone_id = int(toks[0]) if len(toks) == 1 else None
        except ValueError:
            bone_id = None
        if bone_id is None:
            raise ParseError(path, f"bone id must be one integer, found {' '.join(toks)!r}", line=lineno)
    # Other keywords (bodymass, cofmass) carry nothing the kinematics needs.
    skel.bones[name] = Bone(name=name, direction=direction, length=length, axis=axis, axis_order=order,
                            dof=dof, limits=limits, id=bone_id, line=start)


def _read_hierarchy(path, skel: Skeleton, section_line: int, content) -> None:
    state = "before"
    for lineno, s in content:
        toks = s.split()
        if state == "before":
            if toks != ["begin"]:
                raise ParseError(path, f":hierarchy must start with 'begin', found {s!r}", line=lineno)
            state = "in"
            continue
        if state == "after":
            raise ParseError(path, f"text after the hierarchy's 'end': {s!r}", line=lineno)
        if toks == ["end"]:
            state = "after"
            continue
        parent, children = toks[0], toks[1:]
        if parent != "root" and parent not in skel.bones:
            raise ParseError(path, f"hierarchy names unknown bone {parent!r}", line=lineno)
        for c in children:
            if c not in skel.bones:
                raise ParseError(path, f"hierarchy names unknown bone {c!r}", line=lineno)
            b = skel.bones[c]
            if b.parent is not None:
                raise ParseError(path, f"bone {c!r} is given a second parent ({b.parent!r} and {parent!r})",
                                 line=lineno)
            if c == parent:
                raise ParseError(path, f"bone {c!r} is its own parent", line=lineno)
            b.parent = parent
            (skel.root_children if parent == "root" else skel.bones[parent].children).append(c)
    if state != "after":
        last = content[-1][0] if content else section_line
        raise ParseError(path, "hierarchy not closed with 'end'" if state == "in"
                         else "empty :hierarchy (expected begin ... end)", line=last)


def _check_tree(path, skel: Skeleton) -> None:
    reached = set(skel.topological_order())
    missing = [n for n in skel.bones if n not in reached]
    if not missing:
        return
    # Every bone has at most one parent, so an unreachable bone either hangs in a cycle or has none.
    n = missing[0]
    b = skel.bones[n]
    if b.parent is None:
        raise ParseError(path, f"bone {n!r} is not in the hierarchy", line=b.line)
    chain, cur = [n], b.parent
    while cur not in chain and cur != "root":
        chain.append(cur)
        cur = skel.bones[cur].parent
        if cur is None:
            raise ParseError(path, f"bone {chain[-1]!r} is not in the hierarchy", line=skel.bones[chain[-1]].line)
    raise ParseError(path, f"hierarchy has a cycle: {' -> '.join(chain + [cur])}", line=b.line)
