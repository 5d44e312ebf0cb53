"""Input sources of ``pftrack track``: a folder of frames or a video file, streamed one frame at a time.

A frames folder holds PNG/JPEG/BMP/TIFF images read in natural sort order
(``frame10`` after ``frame9``); a video is anything ``cv2.VideoCapture`` opens.
Frames come out as uint8 images, (H, W) grey or (H, W, 3) BGR; 16-bit images
are reduced to their high byte (:mod:`pftrack.io.images`). Every frame must have
the first frame's size. A video that is empty (0 bytes) or that OpenCV cannot open
(a truncated MP4 usually lost its index) is a ``ParseError`` naming it; one that
opens is counted by decoding it (header frame counts lie), so a video cut short in
its frame data gives the frames that decode.
A collection folder (no images directly in it, but videos or frames folders)
holds several inputs: :func:`expand_inputs` lists them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from ..errors import ParseError, PftrackError
from .frames import IMAGE_SUFFIXES, list_frame_files
from .images import quiet_stderr, read_image

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".mpg", ".mpeg", ".wmv", ".webm", ".ogv")


def _check_size(size, img, where):
    if size is not None and img.shape[:2] != size:
        raise ParseError(where, f"frame size {img.shape[1]}x{img.shape[0]} differs from the first "
                                f"frame's {size[1]}x{size[0]} (all frames must have one size)")
    return img.shape[:2]


@dataclass
class FolderSource:
    """A folder of frame images."""

    path: Path
    paths: list[Path]
    kind: str = "frames"
    fps: float | None = None

    def __len__(self) -> int:
        return len(self.paths)

    def frame_name(self, t: int) -> str:
        return self.paths[t].name

    def __iter__(self) -> Iterator[np.ndarray]:
        size = None
        for p in self.paths:
            img = read_image(p)
            size = _check_size(size, img, p)
            yield img


@dataclass
class VideoSource:
    """A video file, decoded by OpenCV."""

    path: Path
    n_frames: int
    fps: float | None
    kind: str = "video"

    def __len__(self) -> int:
        return self.n_frames

    def frame_name(self, t: int) -> str:
        return f"{self.path.name}#{t}"

    def __iter__(self) -> Iterator[np.ndarray]:
        with quiet_stderr():
            cap = cv2.VideoCapture(str(self.path))
        try:
            size, n = None, 0
            while True:
                with quiet_stderr():         # FFmpeg reports corrupt packets on stderr
                    ok, img = cap.read()
                if not ok or img is None:
                    break
                size = _check_size(size, img, f"{self.path} frame {n}")
                n += 1
                yield img
        finally:
            cap.release()
        self.n_frames = n


def open_video(path: str | Path) -> VideoSource:
    """Open a video file (counting its frames by decoding it once: frame counts in headers lie)."""
    p = Path(path)
    if not p.exists():
        raise PftrackError(f"input not found: {p}")
    if p.is_file() and p.stat().st_size == 0:
        raise ParseError(p, "empty file (0 bytes): not a video")
    with quiet_stderr():
        cap = cv2.VideoCapture(str(p))
    try:
        if not cap.isOpened():
            raise ParseError(p, "OpenCV cannot open this video (unknown format or corrupt file)")
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        n = 0
        with quiet_stderr():
            while cap.grab():
                n += 1
    finally:
        cap.release()
    if n == 0:
        raise ParseError(p, "OpenCV cannot decode any frame of this video (unknown codec or corrupt file)")
    return VideoSource(p, n, fps if 0 < fps < 1000 else None)


def open_source(path: str | Path) -> FolderSource | VideoSource:
    """A frames folder or a video file."""
    p = Path(path)
    if not p.exists():
        raise PftrackError(f"frames folder not found: {p}" if not p.suffix else f"input not found: {p}")
    if p.is_dir():
        return FolderSource(p, list_frame_files(p))
    if p.suffix.lower() in IMAGE_SUFFIXES:
        raise PftrackError(f"{p} is one image: pass the folder of frames it belongs to")
    return open_video(p)


def _has_images(d: Path) -> bool:
    return any(q.suffix.lower() in IMAGE_SUFFIXES and q.is_file() and not q.name.startswith(".")
               for q in d.iterdir())


def expand_inputs(paths) -> list[tuple[str, Path]]:
    """(name, path) of every input: frames folders and videos, collection folders expanded one level.

    A path that does not exist or a collection with nothing to track is kept as is (its
    error is reported when it is opened). Names are unique (a suffix ``_2`` ... is added).
    """
    out: list[tuple[str, Path]] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir() and not _has_images(p):
            kids = sorted((q for q in p.iterdir() if not q.name.startswith(".")
                           and ((q.is_dir() and _has_images(q))
                                or (q.is_file() and q.suffix.lower() in VIDEO_SUFFIXES))),
                          key=lambda q: q.name)
            if kids:
                out.extend((q.stem if q.is_file() else q.name, q) for q in kids)
                continue
        out.append((p.stem if p.is_file() else (p.name or "input"), p))
    seen: dict[str, int] = {}
    named = []
    for name, p in out:
        k = seen.get(name, 0) + 1
        seen[name] = k
        named.append((name if k == 1 else f"{name}_{k}", p))
    return named
