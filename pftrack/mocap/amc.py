"""Acclaim AMC motion reader: per-bone channel arrays for an ASF skeleton."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParseError
from .asf import Skeleton, last_line, parse_float, read_lines, strip_comment


@dataclass
class AMCMotion:
    """Channels of an AMC file.

    Attributes
    ----------
    path : str
    channels : dict
        Bone name -> (F, ndof) float array in the bone's dof order (root: the
        ASF root ``order``). Rotations in **degrees** whatever the file used,
        translations and ``l`` in ASF length units. Bones the file never lists
        are absent (their dofs are taken as zero).
    first_frame : int
        Number of the first frame in the file (CMU: 1).
    file_angle_unit : str
        ``deg`` or ``rad``: what the file's values were in.
    """

    path: str
    channels: dict[str, np.ndarray] = field(default_factory=dict)
    first_frame: int = 1
    file_angle_unit: str = "deg"

    @property
    def n_frames(self) -> int:
        return len(next(iter(self.channels.values()))) if self.channels else 0


def _frame_number(s: str) -> int | None:
    toks = s.split()
    if len(toks) == 1 and toks[0].lstrip("+-").isdecimal():
        return int(toks[0])
    return None


def read_amc(path: str | Path, skeleton: Skeleton) -> AMCMotion:
    """Read an AMC motion file for ``skeleton``.

    Parameters
    ----------
    path : str or Path
    skeleton : Skeleton
        From :func:`pftrack.mocap.asf.read_asf`; gives the bones and their dof counts.

    Returns
    -------
    AMCMotion

    Raises
    ------
    ParseError
        On a malformed line (wrong value count, non-numeric or non-finite
        value, unknown or repeated bone), frames that are not consecutive or do
        not all list the same bones, or a file without frames.
    """
    lines = read_lines(path)
    unit = skeleton.angle_unit
    frames: list[dict[str, list[float]]] = []
    frame_lines: list[int] = []
    first = None
    for i, raw in enumerate(lines, start=1):
        s = strip_comment(raw)
        if not s:
            continue
        if s.startswith(":"):
            key = s.split()[0].upper()
            if frames:
                raise ParseError(path, f"keyword {key} after the first frame", line=i)
            if key == ":DEGREES":
                unit = "deg"
            elif key == ":RADIANS":
                unit = "rad"
            elif key != ":FULLY-SPECIFIED":
                raise ParseError(path, f"unknown keyword {s.split()[0]!r}", line=i)
            continue
        n = _frame_number(s)
        if n is not None:
            if first is None:
                first = n
            elif n != first + len(frames):
                raise ParseError(path, f"frame {n} follows frame {first + len(frames) - 1}; "
                                 "frames must be consecutive", line=i)
            frames.append({})
            frame_lines.append([i, i])
            continue
        if not frames:
            raise ParseError(path, f"expected a frame number before {s.split()[0]!r}", line=i)
        toks = s.split()
        name = toks[0]
        if name != "root" and name not in skeleton.bones:
            raise ParseError(path, f"unknown bone {name!r} (not in {Path(skeleton.path).name})", line=i)
        if name in frames[-1]:
            raise ParseError(path, f"bone {name!r} listed twice in frame {first + len(frames) - 1}", line=i)
        want = skeleton.dof_count(name)
        if len(toks) - 1 != want:
            raise ParseError(path, f"bone {name!r} needs {want} values, found {len(toks) - 1}", line=i)
        frames[-1][name] = [parse_float(path, t, i, f"bone {name!r}") for t in toks[1:]]
        frame_lines[-1][1] = i
    if not frames:
        raise ParseError(path, "no frames (empty motion)", line=last_line(lines))
    if not frames[0]:
        raise ParseError(path, f"frame {first} lists no bones", line=frame_lines[0][0])
    _check_same_bones(path, frames, frame_lines, first)
    channels = {}
    for name in frames[0]:
        dof = skeleton.root_order if name == "root" else skeleton.bones[name].dof
        arr = np.array([f[name] for f in frames], dtype=float).reshape(len(frames), len(dof))
        cols = [k for k, d in enumerate(dof) if d in ("rx", "ry", "rz")]
        if unit == "rad" and cols:
            arr[:, cols] = np.rad2deg(arr[:, cols])
        channels[name] = arr
    return AMCMotion(path=str(path), channels=channels, first_frame=first, file_angle_unit=unit)


def _check_same_bones(path, frames, frame_lines, first) -> None:
    ref = set(frames[0])
    for k, f in enumerate(frames):
        if set(f) != ref:
            missing = sorted(ref - set(f))
            extra = sorted(set(f) - ref)
            what = []
            if missing:
                what.append("lacks " + ", ".join(missing))
            if extra:
                what.append("adds " + ", ".join(extra))
            # A frame that lacks bones is reported at its last line: where a truncated file stops.
            raise ParseError(path, f"frame {first + k} {' and '.join(what)} compared with frame {first} "
                             "(truncated file?)", line=frame_lines[k][0] if extra else frame_lines[k][1])
