"""A folder of binary silhouette masks, read one frame at a time in natural sort order,
and the check that a frame's mask can show one person.

``frame10.png`` sorts after ``frame9.png``: file names are compared as runs of
digits (by value) and of other characters (case-folded). Masks are PNG, JPEG,
BMP or TIFF images; their foreground is :func:`pftrack.io.images.foreground`
(the brighter level of a two-level mask, else above the middle of its range;
colour images use their brightest channel).

:class:`PersonCheck` turns a frame's binary mask into the tracked person's silhouette:

* more than ``MAX_FOREGROUND_FRACTION`` of the frame foreground (an all-white or
  inverted frame, a lighting change under background subtraction) cannot be a
  walking person: the frame is emptied (the tracker marks it ``no_silhouette``);
* of several connected components the person's are kept
  (:func:`pftrack.io.silhouettes.person_components`: the largest, or the one on the
  previous frame's box, and the pieces touching its box or the previous one: clutter
  can cut a foot off), with their own pixels (holes are not filled); another person
  and specks away from the person are dropped;
* a kept silhouette shorter than ``MIN_PERSON_HEIGHT`` pixels is too small to fit a
  body model to: the frame is emptied;
* a person touching or cut by the image border is kept as it is.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import ParseError, PftrackError
from .images import read_mask

MIN_PERSON_HEIGHT = 20          # pixels
MAX_FOREGROUND_FRACTION = 0.75  # a person's silhouette fills at most about half of its own box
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


@dataclass
class PersonCheck:
    """Called on each frame's binary mask in order: the person's silhouette, or an empty mask.

    Attributes
    ----------
    counts : Counter
        Number of emptied frames per reason.
    first : dict
        The first emptied frame (index) per reason.
    reasons : dict
        Frame index -> reason, for the first ``keep_reasons`` frames only (bounded memory).
    """

    min_height: int = MIN_PERSON_HEIGHT
    max_fraction: float = MAX_FOREGROUND_FRACTION
    keep_reasons: int = 10
    counts: Counter = field(default_factory=Counter)
    first: dict = field(default_factory=dict)
    reasons: dict = field(default_factory=dict)
    _t: int = 0
    _box: tuple | None = None

    def check(self, mask: np.ndarray) -> tuple[np.ndarray, str | None, str | None]:
        """(silhouette, None, None), or (empty mask, reason key, message) for a frame without a person.

        Keys: ``mostly_foreground``, ``too_small``.
        """
        from .silhouettes import mask_box, person_components

        m = np.asarray(mask) > 0
        if not m.any():
            return m.astype(np.uint8), None, None         # empty already: no_silhouette, nothing to say
        frac = float(m.mean())
        if frac > self.max_fraction:
            return (np.zeros(m.shape, np.uint8), "mostly_foreground",
                    f"{frac:.0%} of the frame is foreground (more than {self.max_fraction:.0%}: "
                    "an all-white or inverted frame?)")
        # The person's pieces, not only the largest: clutter may have cut a limb off (issue 14).
        keep = person_components(m, 0, self._box)
        self._box = mask_box(keep)
        rows = np.flatnonzero(keep.any(axis=1))
        height = int(rows[-1] - rows[0] + 1) if rows.size else 0
        if height < self.min_height:
            return (np.zeros(m.shape, np.uint8), "too_small",
                    f"the silhouette is {height} px tall (below the {self.min_height} px minimum)")
        return keep, None, None

    def __call__(self, mask: np.ndarray) -> np.ndarray:
        out, key, why = self.check(mask)
        if key is not None:
            self.counts[key] += 1
            self.first.setdefault(key, self._t)
            if self._t < self.keep_reasons:
                self.reasons[self._t] = why
        self._t += 1
        return out

    def warnings(self) -> list[str]:
        """One line per reason: how many frames were emptied and the first of them."""
        what = {"mostly_foreground": f"more than {self.max_fraction:.0%} of the frame is foreground "
                                     "(an all-white or inverted frame?)",
                "too_small": f"the silhouette is shorter than {self.min_height} px"}
        return [f"{n} frame(s) marked no_silhouette: {what[k]} (first: frame {self.first[k]})"
                for k, n in sorted(self.counts.items())]

    def summary(self) -> dict:
        """{reason key: {"frames": count, "first": index}} of the emptied frames."""
        return {k: {"frames": n, "first": self.first[k]} for k, n in sorted(self.counts.items())}
