"""The motion database D = {(x_i, s_i)} of the paper (Sec. 2.2), built, saved and loaded.

Each row is one frame of one *sequence* (a motion rendered with a body shape):
its 14 side-view bone angles, its root, its 150-bin silhouette feature, and
where it came from (sequence, motion, shape, frame index). Rows of a sequence
are contiguous and in frame order, so a row's temporal neighbours (needed for
the local AR(2) fit's 11-frame clips) are the rows beside it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from .angles import wrap_deg
from .errors import ParseError, PftrackError
from .features import FEATURE_SIZE, silhouette_feature
from .fileio import atomic_path
from .parallel import process_pool
from .motion3d import Motion3D, resample
from .pose import N_BONES
from .sideview import side_motion

FORMAT = "pftrack-motion-database"
FORMAT_VERSION = 1
DEFAULT_RENDER_HEIGHT = 100  # px; the feature is box-normalised, so 100 px suffices


@dataclass
class SequenceInfo:
    """Provenance of one database sequence (a motion × a body shape)."""

    name: str
    motion: str
    shape: str
    fps: float
    start: int
    n_frames: int
    source: str = ""


@dataclass
class MotionDatabase:
    """Side-view poses and silhouette features of many rendered walks.

    Attributes
    ----------
    angles : (N, 14) float32, degrees (``pftrack.pose.BONES`` order)
    root : (N, 2) float32, metres, x forward, y down, floor at 0
    features : (N, 150) float32
    seq : (N,) int32, index into ``sequences``
    frame : (N,) int32, frame index within its sequence
    lengths : (S, 14) float32, bone lengths (m) of each sequence
    sequences : list of SequenceInfo
    fps : float, frame rate of every sequence
    meta : dict, build settings
    """

    angles: np.ndarray
    root: np.ndarray
    features: np.ndarray
    seq: np.ndarray
    frame: np.ndarray
    lengths: np.ndarray
    sequences: list[SequenceInfo]
    fps: float
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.angles)

    @property
    def motions(self) -> list[str]:
        """Distinct motion (trial) names, in order of first appearance."""
        return list(dict.fromkeys(s.motion for s in self.sequences))

    def subset(self, keep_sequences: Sequence[int]) -> "MotionDatabase":
        """A database holding only the given sequences (e.g. to leave a trial out)."""
        keep = sorted(set(int(k) for k in keep_sequences))
        rows = np.concatenate([np.arange(self.sequences[k].start,
                                         self.sequences[k].start + self.sequences[k].n_frames)
                               for k in keep]) if keep else np.zeros(0, int)
        seqs, start = [], 0
        remap = np.full(len(self.sequences), -1, dtype=np.int32)
        for new, k in enumerate(keep):
            s = self.sequences[k]
            seqs.append(SequenceInfo(s.name, s.motion, s.shape, s.fps, start, s.n_frames, s.source))
            remap[k] = new
            start += s.n_frames
        return MotionDatabase(self.angles[rows], self.root[rows], self.features[rows],
                              remap[self.seq[rows]], self.frame[rows], self.lengths[keep],
                              seqs, self.fps, dict(self.meta))

    def without_motion(self, motion: str) -> "MotionDatabase":
        """The database without every sequence of ``motion`` (any body shape)."""
        return self.without_motions([motion])

    def without_motions(self, motions) -> "MotionDatabase":
        """The database without every sequence of any of ``motions`` (e.g. all trials of a subject)."""
        gone = set(motions)
        return self.subset([k for k, s in enumerate(self.sequences) if s.motion not in gone])

    def time_reversed(self) -> "MotionDatabase":
        """The database with every sequence played backward (rows reversed within each sequence).

        For a track run backward in time (``pftrack.track.rewind``): its chunked retrieval and
        its AR(2) models then see motion in the order the frames come. Poses, roots and
        features are the same rows, reordered; ``frame`` counts from each sequence's new start.
        """
        rows = np.concatenate([np.arange(s.start + s.n_frames - 1, s.start - 1, -1) for s in self.sequences]
                              ) if self.sequences else np.zeros(0, int)
        n_frames = np.array([s.n_frames for s in self.sequences], np.int64)[self.seq[rows]] if len(rows) else 0
        frame = (n_frames - 1 - self.frame[rows]).astype(self.frame.dtype)
        return MotionDatabase(self.angles[rows], self.root[rows], self.features[rows], self.seq[rows], frame,
                              self.lengths, list(self.sequences), self.fps,
                              dict(self.meta) | {"time_reversed": not self.meta.get("time_reversed", False)})

    def resampled(self, fps: float) -> "MotionDatabase":
        """The database at another frame rate (see :func:`resample_database`)."""
        return resample_database(self, fps)

    # -- persistence -------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Save as one ``.npz`` file, written atomically."""
        header = {"format": FORMAT, "version": FORMAT_VERSION, "fps": self.fps,
                  "meta": self.meta, "sequences": [vars(s) for s in self.sequences]}
        with atomic_path(path, suffix=".npz") as tmp:
            np.savez_compressed(tmp, header=np.array(json.dumps(header)),
                                angles=self.angles, root=self.root, features=self.features,
                                seq=self.seq, frame=self.frame, lengths=self.lengths)

    @classmethod
    def load(cls, path: str | Path) -> "MotionDatabase":
        """Load a database saved by :meth:`save`.

        Raises
        ------
        ParseError
            If the file is missing, not a database, of another format version, or inconsistent.
        """
        path = Path(path)
        if not path.is_file():
            raise ParseError(path, "database file not found (build one with `pftrack db build`)")
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except Exception as e:  # numpy raises several types for a corrupt zip
            raise ParseError(path, f"not a readable .npz database ({type(e).__name__}: {e})") from None
        need = ("header", "angles", "root", "features", "seq", "frame", "lengths")
        missing = [k for k in need if k not in arrays]
        if missing:
            raise ParseError(path, f"not a pftrack database: missing {', '.join(missing)}")
        try:
            header = json.loads(str(arrays["header"]))
        except (ValueError, TypeError) as e:
            raise ParseError(path, f"corrupt database header ({e})") from None
        if not isinstance(header, dict) or header.get("format") != FORMAT:
            raise ParseError(path, "not a pftrack motion database")
        if header.get("version") != FORMAT_VERSION:
            raise ParseError(path, f"database format version {header.get('version')} is not "
                             f"supported (this pftrack reads version {FORMAT_VERSION}); rebuild it")
        try:
            seqs = [SequenceInfo(**s) for s in header["sequences"]]
            fps = float(header["fps"])
        except (KeyError, TypeError, ValueError, OverflowError) as e:
            raise ParseError(path, f"corrupt sequence table ({e})") from None
        if not (np.isfinite(fps) and fps > 0):
            raise ParseError(path, f"corrupt header: frame rate {header['fps']!r} is not a positive number")
        for s in seqs:
            if not (all(isinstance(getattr(s, f), str) for f in ("name", "motion", "shape", "source"))
                    and all(isinstance(getattr(s, f), int) and not isinstance(getattr(s, f), bool)
                            for f in ("start", "n_frames"))
                    and isinstance(s.fps, (int, float)) and np.isfinite(s.fps) and s.fps > 0):
                raise ParseError(path, f"corrupt sequence table entry {vars(s)!r}"[:200])
        db = cls(arrays["angles"].astype(np.float32), arrays["root"].astype(np.float32),
                 arrays["features"].astype(np.float32), arrays["seq"].astype(np.int32),
                 arrays["frame"].astype(np.int32), arrays["lengths"].astype(np.float32),
                 seqs, fps, header.get("meta", {}))
        problem = db.check()
        if problem:
            raise ParseError(path, f"inconsistent database: {problem}")
        return db

    def check(self) -> str | None:
        """Describe the first inconsistency of the arrays, or return None."""
        n = len(self.angles)
        shapes = {"angles": (n, N_BONES), "root": (n, 2), "features": (n, FEATURE_SIZE),
                  "seq": (n,), "frame": (n,), "lengths": (len(self.sequences), N_BONES)}
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                return f"{name} has shape {getattr(self, name).shape}, expected {shape}"
        for name in ("angles", "root", "features", "lengths"):
            if not np.isfinite(getattr(self, name)).all():
                return f"{name} holds NaN or infinite values"
        start = 0
        for k, s in enumerate(self.sequences):
            if s.start != start or s.n_frames < 1:
                return f"sequence {s.name} does not start at row {start}"
            if s.start + s.n_frames > n:  # before any array of n_frames is made
                return f"sequence {s.name} runs past the last row ({n})"
            rows = slice(s.start, s.start + s.n_frames)
            if (self.seq[rows] != k).any() or (self.frame[rows] != np.arange(s.n_frames)).any():
                return f"rows of sequence {s.name} are not contiguous and in frame order"
            start += s.n_frames
        if start != n:
            return f"the sequence table covers {start} rows, the arrays hold {n}"
        return None


@dataclass
class _Built:
    angles: np.ndarray
    root: np.ndarray
    features: np.ndarray
    lengths: np.ndarray


def _build_one(motion_cam: Motion3D, shape, fps: float, height_px: float) -> _Built:
    from .render.renderer import render_crops
    from .render.shapes import apply_shape

    m = resample(motion_cam, fps)
    m = apply_shape(m, shape)
    side = side_motion(m)
    # The shape is applied above (the angles need it); do not retarget twice.
    feats = np.stack([silhouette_feature(c)
                      for c in render_crops(m, shape, height_px, rescale=False)])
    return _Built(side.angles.astype(np.float32), side.root.astype(np.float32),
                  feats.astype(np.float32), side.lengths.astype(np.float32))


def build_database(motions_cam: Sequence[Motion3D], shapes: Sequence, fps: float,
                   height_px: float = DEFAULT_RENDER_HEIGHT, jobs: int = 1,
                   progress=None) -> MotionDatabase:
    """Build the motion database from motions (side-camera frame) times body shapes.

    Parameters
    ----------
    motions_cam : sequence of Motion3D
        Motions already in the side camera's frame (:func:`pftrack.sideview.to_camera`).
    shapes : sequence of BodyShape
        Body shapes; every motion is rendered with every shape.
    fps : float
        Target frame rate; every motion is resampled to it.
    height_px : float
        Person height at which silhouettes are rendered for the features.
    jobs : int
        Worker processes (the pairs are independent).
    progress : callable, optional
        Called with the number of finished pairs after each one.
    """
    if not motions_cam or not shapes:
        raise PftrackError("a database needs at least one motion and one body shape")
    pairs = [(m, s) for m in motions_cam for s in shapes]
    if jobs > 1 and len(pairs) > 1:
        with process_pool(jobs) as ex:
            futs = [ex.submit(_build_one, m, s, fps, height_px) for m, s in pairs]
            built = []
            for k, f in enumerate(futs):
                built.append(f.result())
                if progress:
                    progress(k + 1)
    else:
        built = []
        for k, (m, s) in enumerate(pairs):
            built.append(_build_one(m, s, fps, height_px))
            if progress:
                progress(k + 1)
    seqs, start = [], 0
    for (m, s), b in zip(pairs, built):
        n = len(b.angles)
        seqs.append(SequenceInfo(name=f"{m.name}/{s.name}", motion=m.name, shape=s.name,
                                 fps=float(fps), start=start, n_frames=n,
                                 source=str(m.meta.get("source", ""))))
        start += n
    return MotionDatabase(
        angles=np.concatenate([b.angles for b in built]),
        root=np.concatenate([b.root for b in built]),
        features=np.concatenate([b.features for b in built]),
        seq=np.concatenate([np.full(len(b.angles), k, np.int32) for k, b in enumerate(built)]),
        frame=np.concatenate([np.arange(len(b.angles), dtype=np.int32) for b in built]),
        lengths=np.stack([b.lengths for b in built]),
        sequences=seqs, fps=float(fps),
        meta={"render_height_px": float(height_px), "shapes": [s.name for s in shapes],
              "motions": [m.name for m in motions_cam]})


def resample_database(db: MotionDatabase, fps: float) -> MotionDatabase:
    """Every sequence of ``db`` resampled in time to ``fps`` (the video's rate).

    A sequence of n frames spans (n - 1) / db.fps seconds; the new one has a
    frame every 1 / fps seconds from 0 over that span. Angles are interpolated
    linearly along the short way round the circle (so a bone crossing ±180°
    does not spin), the root and the silhouette feature linearly. Frames that
    fall on an old frame are copied exactly, so halving the rate keeps every
    other row. The local AR(2) models are then learnt at the video's rate, as
    the paper does by resampling its database by hand.

    Parameters
    ----------
    db : MotionDatabase
    fps : float, > 0

    Returns
    -------
    MotionDatabase
        At ``fps``; ``meta["resampled_from_fps"]`` holds the original rate.
    """
    fps = float(fps)
    if not np.isfinite(fps) or fps <= 0:
        raise PftrackError(f"cannot resample a database to {fps} fps")
    if abs(fps - db.fps) <= 1e-9 * db.fps:
        return db
    angles, root, feats, seq, frame, infos, start = [], [], [], [], [], [], 0
    for k, s in enumerate(db.sequences):
        rows = slice(s.start, s.start + s.n_frames)
        span = (s.n_frames - 1) / db.fps
        m = int(np.floor(span * fps + 1e-9)) + 1
        u = np.arange(m) * (db.fps / fps)          # fractional index into the old frames
        old = np.arange(s.n_frames)
        a = np.unwrap(db.angles[rows].astype(np.float64), period=360.0, axis=0)
        a = np.stack([np.interp(u, old, a[:, j]) for j in range(a.shape[1])], axis=1)
        angles.append(wrap_deg(a))
        root.append(np.stack([np.interp(u, old, db.root[rows, j]) for j in range(2)], axis=1))
        feats.append(np.stack([np.interp(u, old, db.features[rows, j])
                               for j in range(db.features.shape[1])], axis=1))
        seq.append(np.full(m, k, np.int32))
        frame.append(np.arange(m, dtype=np.int32))
        infos.append(SequenceInfo(s.name, s.motion, s.shape, fps, start, m, s.source))
        start += m
    meta = dict(db.meta, resampled_from_fps=db.meta.get("resampled_from_fps", db.fps))
    return MotionDatabase(np.concatenate(angles).astype(np.float32), np.concatenate(root).astype(np.float32),
                          np.concatenate(feats).astype(np.float32), np.concatenate(seq),
                          np.concatenate(frame), db.lengths.copy(), infos, fps, meta)
