"""The one ``poses.csv`` reader and writer (format in ``DESIGN.md``)."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ParseError
from .fileio import read_text, write_text_atomic
from .pose import BONES, JOINTS, N_BONES, forward_kinematics

STATUSES = ("ok", "relabel", "coast", "lost", "reinit", "no_silhouette")
BASE_COLUMNS = (["frame", "time_s"] + [f"{b}_deg" for b in BONES]
                + [f"{j}_{c}" for j in JOINTS for c in ("x", "y")])
SPREAD_COLUMNS = [f"{b}_std_deg" for b in BONES] + ["root_x_std", "root_y_std"]
TRACKER_COLUMNS = SPREAD_COLUMNS + ["energy", "status"]


@dataclass
class PoseTable:
    """Poses of a sequence as arrays; NaN marks an unknown value.

    Attributes
    ----------
    frame : (F,) int array
    time_s : (F,) float array
    angles : (F, 14) float array, degrees
    joints : (F, 15, 2) float array, pixels, y down
    spread : (F, 16) float array or None, per-DOF posterior standard deviation
    energy : (F,) float array or None
    status : list of str or None
    """

    frame: np.ndarray
    time_s: np.ndarray
    angles: np.ndarray
    joints: np.ndarray
    spread: np.ndarray | None = None
    energy: np.ndarray | None = None
    status: list[str] | None = field(default=None)

    @property
    def root(self) -> np.ndarray:
        """(F, 2) root positions."""
        return self.joints[:, 0, :]

    def __len__(self) -> int:
        return len(self.frame)

    @classmethod
    def from_angles(cls, angles, root, lengths, fps: float, frame=None, **kw) -> "PoseTable":
        """Build a table from angles, root and bone lengths (joints by forward kinematics)."""
        angles = np.asarray(angles, float)
        n = len(angles)
        frame = np.arange(n) if frame is None else np.asarray(frame, int)
        return cls(frame=frame, time_s=frame / float(fps), angles=angles,
                   joints=forward_kinematics(angles, root, lengths), **kw)


def _fmt(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.6g}" if abs(v) >= 1e-4 or v == 0 else f"{v:.6e}"


def format_poses_csv(table: PoseTable) -> str:
    """Render a :class:`PoseTable` as ``poses.csv`` text."""
    tracker = table.spread is not None or table.energy is not None or table.status is not None
    cols = BASE_COLUMNS + (TRACKER_COLUMNS if tracker else [])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    n = len(table)
    for i in range(n):
        row = [str(int(table.frame[i])), _fmt(float(table.time_s[i]))]
        row += [_fmt(float(v)) for v in table.angles[i]]
        row += [_fmt(float(v)) for v in table.joints[i].reshape(-1)]
        if tracker:
            sp = table.spread[i] if table.spread is not None else np.full(16, np.nan)
            row += [_fmt(float(v)) for v in sp]
            row.append(_fmt(float(table.energy[i])) if table.energy is not None else "")
            row.append(table.status[i] if table.status is not None else "")
        w.writerow(row)
    return buf.getvalue()


def write_poses_csv(path: str | Path, table: PoseTable) -> None:
    """Write ``poses.csv`` atomically."""
    write_text_atomic(path, format_poses_csv(table))


def read_poses_csv(path: str | Path) -> PoseTable:
    """Read a ``poses.csv`` file.

    Raises
    ------
    ParseError
        If a required column is missing, a cell is not a number, or a status is unknown;
        the message names the file and line.
    """
    path = Path(path)
    text = read_text(path)
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as e:  # e.g. an unterminated quote running past the field size limit
        raise ParseError(path, f"not a readable CSV file ({e})", line=text.count("\n") + 1) from None
    if not rows:
        raise ParseError(path, "empty file, expected a poses.csv header", line=1)
    header = [h.strip() for h in rows[0]]
    col = {h: i for i, h in enumerate(header)}
    missing = [c for c in BASE_COLUMNS if c not in col]
    if missing:
        raise ParseError(path, f"missing column(s) {', '.join(missing[:4])}"
                         f"{' ...' if len(missing) > 4 else ''}", line=1)
    has_spread = all(c in col for c in SPREAD_COLUMNS)
    data_rows = [(k + 1, r) for k, r in enumerate(rows) if k > 0 and any(c.strip() for c in r)]
    n = len(data_rows)
    num = np.full((n, len(BASE_COLUMNS)), np.nan)
    spread = np.full((n, 16), np.nan) if has_spread else None
    energy = np.full(n, np.nan) if "energy" in col else None
    status = [""] * n if "status" in col else None

    def cell(r, line, name):
        i = col[name]
        if i >= len(r):
            raise ParseError(path, f"row has {len(r)} cells, expected {len(header)}", line=line)
        s = r[i].strip()
        if s == "":
            return np.nan
        try:
            v = float(s)
        except ValueError:
            raise ParseError(path, f"column {name}: {s[:20]!r} is not a number", line=line) from None
        if not math.isfinite(v):
            raise ParseError(path, f"column {name}: {s[:20]!r} is not finite "
                             "(unknown values are empty cells)", line=line)
        return v

    for k, (line, r) in enumerate(data_rows):
        num[k] = [cell(r, line, c) for c in BASE_COLUMNS]
        if spread is not None:
            spread[k] = [cell(r, line, c) for c in SPREAD_COLUMNS]
        if energy is not None:
            energy[k] = cell(r, line, "energy")
        if status is not None:
            s = r[col["status"]].strip() if col["status"] < len(r) else ""
            if s and s not in STATUSES:
                raise ParseError(path, f"unknown status {s[:20]!r} (expected one of "
                                 f"{', '.join(STATUSES)})", line=line)
            status[k] = s
    frame = num[:, 0]
    if np.isnan(frame).any() or (frame != np.round(frame)).any():
        bad = data_rows[int(np.flatnonzero(np.isnan(frame) | (frame != np.round(frame)))[0])][0]
        raise ParseError(path, "column frame must hold an integer", line=bad)
    return PoseTable(frame=frame.astype(np.int64), time_s=num[:, 1],
                     angles=num[:, 2:2 + N_BONES],
                     joints=num[:, 2 + N_BONES:].reshape(n, len(JOINTS), 2),
                     spread=spread, energy=energy, status=status)
