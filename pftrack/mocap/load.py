"""Load ASF/AMC or BVH motion as a :class:`pftrack.motion3d.Motion3D`, and list trials of a folder."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import ParseError, PftrackError
from ..motion3d import Motion3D
from .amc import read_amc
from .asf import read_asf, read_lines
from .bvh import read_bvh
from .kinematics import asf_forward, bvh_forward
from .points import render_positions

AMC_FPS = 120.0  # CMU's capture rate; AMC files carry none


def _check_fps(fps) -> float:
    try:
        v = float(fps)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise PftrackError(f"frame rate must be a positive number, got {fps!r}")
    return v


def find_asf_for(amc: str | Path) -> Path:
    """The single ``.asf`` in the AMC's folder, else in its parent folder.

    Raises
    ------
    PftrackError
        If neither folder holds exactly one ``.asf``.
    """
    amc = Path(amc)
    for folder in (amc.parent, amc.parent.parent):
        found = sorted(folder.glob("*.asf")) + sorted(folder.glob("*.ASF"))
        found = sorted(set(found))
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            raise PftrackError(f"{amc}: several .asf files in {folder}; say which skeleton to use")
    raise PftrackError(f"{amc}: no .asf skeleton beside it or in its parent folder; pass asf=")


def load_motion(path: str | Path, asf: str | Path | None = None, fps: float | None = None,
                units_to_m: float | None = None) -> Motion3D:
    """Read a mocap file into the 19 render joints.

    Parameters
    ----------
    path : str or Path
        ``.amc`` (with ``asf``) or ``.bvh``.
    asf : str or Path, optional
        Skeleton of an AMC file; by default the single ``.asf`` beside it or
        in its parent folder.
    fps : float, optional
        Frame rate; default 120 for AMC (CMU's rate), ``1 / Frame Time`` for BVH.
    units_to_m : float, optional
        Metres per file length unit; default from the ASF ``:units`` (CMU:
        0.0254 / 0.45) or, for BVH, estimated from the leg length.

    Returns
    -------
    Motion3D
        World frame of the file (Y up), metres. ``name`` is the file stem;
        ``meta`` records sources, format, units and where the frame rate came from.

    Raises
    ------
    ParseError
        Malformed file or unrecognised skeleton.
    PftrackError
        Unknown extension, missing skeleton, bad argument.
    """
    path = Path(path)
    ext = path.suffix.lower()
    if units_to_m is not None and not (math.isfinite(units_to_m) and units_to_m > 0):
        raise PftrackError(f"units_to_m must be a positive number, got {units_to_m!r}")
    if ext == ".amc":
        asf_path = Path(asf) if asf is not None else find_asf_for(path)
        skel = read_asf(asf_path)
        if units_to_m is not None:
            skel.units_to_m = float(units_to_m)
        amc = read_amc(path, skel)
        seg = asf_forward(skel, amc)
        meta = {"format": "asf/amc", "source": str(path), "asf": str(asf_path),
                "units_to_m": skel.units_to_m,
                "units_source": "given" if units_to_m is not None
                else f":units length {skel.length_unit:g} (1 unit = 1/{skel.length_unit:g} inch)",
                "first_frame": amc.first_frame}
        rate = AMC_FPS if fps is None else _check_fps(fps)
        meta["fps_source"] = "CMU default 120 fps" if fps is None else "given"
    elif ext == ".bvh":
        bvh = read_bvh(path, units_to_m=units_to_m)
        seg = bvh_forward(bvh)
        meta = {"format": "bvh", "source": str(path), "units_to_m": bvh.units_to_m,
                "units_source": bvh.units_source, "frame_time": bvh.frame_time}
        rate = 1.0 / bvh.frame_time if fps is None else _check_fps(fps)
        meta["fps_source"] = "BVH Frame Time" if fps is None else "given"
    else:
        raise PftrackError(f"{path}: unknown motion file type {path.suffix!r} (expected .amc or .bvh)")
    positions = render_positions(seg, str(path))
    return Motion3D(positions=positions, fps=rate, name=path.stem, meta=meta)


@dataclass
class Trial:
    """One trial of a motion folder.

    ``amc`` is the motion file (``.amc`` or ``.bvh``); ``asf`` its skeleton
    (None for BVH); ``fps`` None means "the format's default"; ``frames``
    None means unknown; ``motion`` is the kind of motion (``walk``).
    """

    amc: Path
    asf: Path | None
    trial: str
    subject: str
    fps: float | None
    frames: int | None
    motion: str
    source: str = ""
    line: int | None = None

    def load(self, units_to_m: float | None = None) -> Motion3D:
        """Read the trial; check the frame count the listing announced."""
        m = load_motion(self.amc, asf=self.asf, fps=self.fps, units_to_m=units_to_m)
        if self.frames is not None and m.n_frames != self.frames:
            raise ParseError(self.source or self.amc, f"trial {self.trial}: listed with {self.frames} frames, "
                             f"{self.amc.name} has {m.n_frames}", line=self.line)
        m.name = self.trial or m.name
        m.meta.update(trial=self.trial, subject=self.subject, motion=self.motion)
        return m


def _is_file(p: Path) -> bool:
    try:
        return p.is_file()
    except (OSError, ValueError):  # a name too long for the file system, a NUL in it
        return False


_TRIAL_COLUMNS = ("amc", "asf", "trial", "subject", "fps", "frames", "motion")


def read_trials_csv(folder: str | Path) -> list[Trial]:
    """Read ``trials.csv`` of a motion folder.

    Columns ``amc,asf,trial,subject,fps,frames,motion``; paths relative to the
    folder; ``fps``, ``frames``, ``asf`` (for BVH), ``subject`` and ``motion``
    may be empty.

    Raises
    ------
    ParseError
        Missing column, bad number, missing file, duplicate trial.
    """
    folder = Path(folder)
    path = folder / "trials.csv"
    lines = read_lines(path)
    rows = list(csv.reader(io.StringIO("\n".join(lines))))
    if not rows or not any(c.strip() for c in rows[0]):
        raise ParseError(path, "empty file (expected a header: " + ",".join(_TRIAL_COLUMNS) + ")", line=1)
    header = [c.strip().lower() for c in rows[0]]
    missing = [c for c in ("amc", "asf", "trial", "fps") if c not in header]
    if missing:
        raise ParseError(path, f"header lacks column(s) {', '.join(missing)}", line=1)
    col = {c: header.index(c) for c in _TRIAL_COLUMNS if c in header}
    trials: list[Trial] = []
    seen: dict[str, int] = {}
    for lineno, row in enumerate(rows[1:], start=2):
        if not any(c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise ParseError(path, f"expected {len(header)} fields, found {len(row)}", line=lineno)
        get = {c: row[i].strip() for c, i in col.items()}
        amc = folder / get["amc"]
        if not get["amc"] or not _is_file(amc):
            raise ParseError(path, f"motion file {get['amc']!r} not found in {folder}", line=lineno)
        asf = None
        if get["asf"]:
            asf = folder / get["asf"]
            if not _is_file(asf):
                raise ParseError(path, f"skeleton {get['asf']!r} not found in {folder}", line=lineno)
        elif amc.suffix.lower() == ".amc":
            raise ParseError(path, f"{get['amc']}: an AMC trial needs an asf", line=lineno)
        fps = None
        if get["fps"]:
            try:
                fps = float(get["fps"])
            except ValueError:
                fps = -1.0
            if not (math.isfinite(fps) and fps > 0):
                raise ParseError(path, f"fps {get['fps']!r} is not a positive number", line=lineno)
        frames = None
        if get.get("frames"):
            if not get["frames"].isdecimal() or int(get["frames"]) == 0:
                raise ParseError(path, f"frames {get['frames']!r} is not a positive integer", line=lineno)
            frames = int(get["frames"])
        trial = get["trial"] or amc.stem
        if trial in seen:
            raise ParseError(path, f"trial {trial!r} listed twice (first on line {seen[trial]})", line=lineno)
        seen[trial] = lineno
        trials.append(Trial(amc=amc, asf=asf, trial=trial, subject=get.get("subject", ""), fps=fps,
                            frames=frames, motion=get.get("motion", ""), source=str(path), line=lineno))
    return trials


def find_trials(folder: str | Path) -> list[Trial]:
    """Trials of a folder: ``trials.csv`` if present, else every ``.amc`` and ``.bvh`` below it.

    Without a listing, an AMC is paired with the single ``.asf`` in its folder
    or the parent folder and read at 120 fps; a BVH uses its Frame Time.
    Sorted by path.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise PftrackError(f"{folder}: not a folder")
    if (folder / "trials.csv").is_file():
        return read_trials_csv(folder)
    out = []
    for p in sorted(q for q in folder.rglob("*") if q.is_file() and q.suffix.lower() in (".amc", ".bvh")):
        if p.suffix.lower() == ".amc":
            out.append(Trial(amc=p, asf=find_asf_for(p), trial=p.stem, subject=p.stem.split("_")[0],
                             fps=AMC_FPS, frames=None, motion=""))
        else:
            out.append(Trial(amc=p, asf=None, trial=p.stem, subject=p.stem.split("_")[0], fps=None,
                             frames=None, motion=""))
    return out
