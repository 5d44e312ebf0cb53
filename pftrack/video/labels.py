"""Given initial poses: a labels JSON (the 15 joints of frames 0 and 1) or a ``poses.csv``.

Labels file (``--init labels.json``)
------------------------------------
``{"frames": [{"joints": {"root": [x, y], ..., "r_wrist": [x, y]}}, {"joints": {...}}]}``:
the 15 joints (``pftrack.pose.JOINTS``) of frames 0 and 1 in input pixels, y down
(a joint list of 15 ``[x, y]`` in ``JOINTS`` order is accepted too). A ``poses.csv``
whose frames 0 and 1 are complete is accepted as well.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ParseError
from ..fileio import read_json
from ..pose import JOINTS, N_DOF, angles_from_joints, pack_state
from ..posesio import PoseTable, read_poses_csv
from .options import INIT_FRAMES

MAX_LABEL_COORD = 1e6        # pixels: no frame is that large; a larger coordinate is a corrupt label


def _coordinate(c) -> bool:
    if isinstance(c, bool) or not isinstance(c, (int, float)):
        return False
    try:
        return abs(float(c)) <= MAX_LABEL_COORD     # False for NaN and inf too
    except OverflowError:                           # an integer beyond the float range
        return False


def _joints_entry(path, k, j) -> np.ndarray:
    where = f"frame {k}"
    if isinstance(j, dict) and "joints" in j:
        j = j["joints"]
    if isinstance(j, dict):
        unknown = sorted(set(j) - set(JOINTS))
        if unknown:
            raise ParseError(path, f"{where}: unknown joint name(s) {', '.join(map(repr, unknown[:3]))}")
        missing = [n for n in JOINTS if n not in j]
        if missing:
            raise ParseError(path, f"{where}: missing joint(s) {', '.join(missing[:4])}"
                                   f"{' ...' if len(missing) > 4 else ''} (all 15 of {', '.join(JOINTS)})")
        items = [(n, j[n]) for n in JOINTS]
    elif isinstance(j, list) and len(j) == len(JOINTS):
        items = list(zip(JOINTS, j))
    else:
        raise ParseError(path, f"{where}: expected 'joints': an object joint name -> [x, y] "
                               f"or a list of 15 [x, y]")
    out = np.empty((len(JOINTS), 2))
    for i, (n, v) in enumerate(items):
        if not (isinstance(v, (list, tuple)) and len(v) == 2 and all(_coordinate(c) for c in v)):
            raise ParseError(path, f"{where}: joint {n}: expected [x, y], two finite numbers within "
                                   f"+-{MAX_LABEL_COORD:g} px, got {v!r}"[:200])
        out[i] = v
    return out


def read_labels_json(path: str | Path) -> np.ndarray:
    """The joints of frames 0 and 1 of a labels file (format in the module doc).

    Returns
    -------
    (2, 15, 2) ndarray
        Input pixels, ``JOINTS`` order.

    Raises
    ------
    ParseError
        A field is missing, a joint unknown or missing, a coordinate not a finite number.
    """
    path = Path(path)
    d = read_json(path)
    frames = d.get("frames") if isinstance(d, dict) else None
    if not isinstance(frames, list):
        raise ParseError(path, "missing field 'frames' (a list of the first two frames, each "
                               "{\"joints\": {\"root\": [x, y], ...}})")
    if len(frames) < INIT_FRAMES:
        raise ParseError(path, f"'frames' has {len(frames)} entr{'y' if len(frames) == 1 else 'ies'}; "
                               "the joints of frames 0 and 1 are needed")
    return np.stack([_joints_entry(path, k, frames[k]) for k in range(INIT_FRAMES)])


def init_states_from_table(table: PoseTable, path: str | Path = "<init>") -> np.ndarray:
    """The (2, 16) states [angles, root] of frames 0 and 1 of a ``poses.csv`` table.

    Raises
    ------
    ParseError
        A frame is missing or one of its 14 angles or its root is unknown.
    """
    out = np.empty((INIT_FRAMES, N_DOF))
    for t in range(INIT_FRAMES):
        rows = np.flatnonzero(table.frame == t)
        if rows.size == 0:
            raise ParseError(path, f"no row for frame {t}: the initial poses are those of frames 0 and 1")
        s = pack_state(table.angles[rows[0]], table.root[rows[0]])
        if not np.isfinite(s).all():
            raise ParseError(path, f"frame {t} has an unknown angle or root position "
                                   "(the initial poses need all 14 angles and root_x, root_y)")
        out[t] = s
    return out


def load_init(path: str | Path) -> np.ndarray:
    """The (2, 16) initial states in input pixels from a labels JSON or a ``poses.csv``."""
    p = Path(path)
    if p.suffix.lower() == ".json":
        angles, _, root = angles_from_joints(read_labels_json(p))
        return pack_state(angles, root)
    return init_states_from_table(read_poses_csv(p), p)
