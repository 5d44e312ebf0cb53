"""The source stage: open an input (frames folder or video) and decide its frame rate."""

from __future__ import annotations

from pathlib import Path

from ..errors import PftrackError
from ..io.sources import FolderSource, VideoSource, open_source
from .options import DEFAULT_FPS, INIT_FRAMES, TrackOptions


def open_input(path: str | Path) -> FolderSource | VideoSource:
    """The frames of one input, refused when too short to track.

    Raises
    ------
    PftrackError
        Not found, unreadable, or fewer than three frames (two initial poses and one to track).
    """
    path = Path(path)
    source = open_source(path)
    if len(source) < INIT_FRAMES + 1:
        raise PftrackError(f"{path} has {len(source)} frame(s); tracking needs at least "
                           f"{INIT_FRAMES + 1} (two given initial frames and one to track)")
    return source


def frame_rate(opts: TrackOptions, source, db_fps: float | None = None) -> float:
    """The rate the input is tracked at: ``--fps``, else the video's, else the database's, else 25."""
    return float(opts.fps or source.fps or db_fps or DEFAULT_FPS)


def frame_rate_source(opts: TrackOptions, source, db_fps: float | None = None) -> str:
    """Where :func:`frame_rate` took the rate from: ``option``, ``video``, ``database`` or ``default``
    (a guess: nothing said the input's rate)."""
    return "option" if opts.fps else "video" if source.fps else "database" if db_fps else "default"
