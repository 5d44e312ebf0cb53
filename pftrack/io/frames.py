"""A folder of binary silhouette masks, read one frame at a time in natural sort order.

``frame10.png`` sorts after ``frame9.png``: file names are compared as runs of
digits (by value) and of other characters (case-folded). Masks are PNG, JPEG,
BMP or TIFF images; a pixel is foreground when it is above mid-grey (8/16-bit)
or non-zero (0/1 masks); colour images use their brightest channel.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import ParseError, PftrackError
from .images import read_mask

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
_DIGITS = re.compile(r"(\d+)")


def natural_key(name: str) -> tuple:
    """Sort key comparing digit runs by value: ``f2`` < ``f10``; ties broken by the plain name."""
    parts = _DIGITS.split(name)
    key = tuple((0, int(p), "") if k % 2 else (1, 0, p.casefold()) for k, p in enumerate(parts) if p)
    return key, name


def list_frame_files(folder: str | Path) -> list[Path]:
    """The image files directly in ``folder``, in natural sort order (hidden files skipped).

    Raises
    ------
    PftrackError
        The folder does not exist, is not a folder, or holds no image.
    """
    d = Path(folder)
    if not d.exists():
        raise PftrackError(f"frames folder not found: {d}")
    if not d.is_dir():
        raise PftrackError(f"{d} is not a folder (expected a folder of mask images)")
    files = [p for p in d.iterdir()
             if p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith(".") and p.is_file()]
    if not files:
        raise PftrackError(f"no images in {d} (expected binary masks: "
                           f"{', '.join(s.lstrip('.') for s in IMAGE_SUFFIXES)})")
    return sorted(files, key=lambda p: natural_key(p.name))


@dataclass
class FrameFolder:
    """The frames of a folder: their paths and the size every frame must have.

    Iterating yields the masks one at a time (nothing is held beyond the current frame).
    """

    folder: Path
    paths: list[Path]

    def __len__(self) -> int:
        return len(self.paths)

    def __iter__(self) -> Iterator[np.ndarray]:
        size = None
        for p in self.paths:
            m = read_mask(p)
            if size is None:
                size = m.shape
            elif m.shape != size:
                raise ParseError(p, f"frame size {m.shape[1]}x{m.shape[0]} differs from the first "
                                    f"frame's {size[1]}x{size[0]} (all frames must have one size)")
            yield m


def open_frame_folder(folder: str | Path) -> FrameFolder:
    """List a frames folder (natural order); frames are read when iterated."""
    d = Path(folder)
    return FrameFolder(d, list_frame_files(d))
