"""The silhouettes stage: the masks of an input, from ``--masks`` or by segmenting its frames.

Every mask then passes :class:`pftrack.io.frames.PersonCheck` (all-foreground and tiny
silhouettes emptied, the person's components kept). The first masks are read ahead
(:attr:`Silhouettes.head`: the walking direction and the initial poses come from
them; with :attr:`Silhouettes.ahead`, the first two seconds, the body's size); the
rest stay a lazy stream so a long video is never held in memory.
"""

from __future__ import annotations

import collections
import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import PftrackError
from ..io.frames import PersonCheck, list_frame_files
from ..io.silhouettes import binarize, observed_silhouettes, resolve_method
from ..io.sources import FolderSource
from ..progress import DISABLED, Progress
from .normalise import DIRECTION_FRAMES
from .options import INIT_FRAMES, TrackOptions

# The body's size is taken from this much of the start: clutter of the clothes' colour can cut the
# person's first dozen silhouettes to a fragment (a cluttered scene, seed 8 of pftrack.bench.clutter:
# 12 frames with 19-56 % of the body), and a body built at their size is a fifth too short. At most
# 60 masks are held (a 1080p mask is 2 MB): half a second at 120 fps.
BODY_SECONDS = 2.0
MAX_BODY_FRAMES = 60


@dataclass
class Silhouettes:
    """The masks of one input: the first ones read, the rest to come, and how they were made."""

    kind: str                       # binary, background or masks (run.json "silhouettes")
    background_model: str | None    # median, mog2 or knn when segmented against a background
    person: PersonCheck             # what was emptied and why
    head: list[np.ndarray]          # the first DIRECTION_FRAMES masks
    ahead: list[np.ndarray]         # the next ones, up to BODY_SECONDS in all (the body's size)
    rest: Iterator[np.ndarray]      # the others, lazily
    # Each mask's unobservable pixels in step with the masks (io.silhouettes.BackgroundSegmenter.observe),
    # or None (given masks, binary frames, OpenCV's subtractors).
    unobservable: Iterator[np.ndarray] | None = None

    def __iter__(self) -> Iterator[np.ndarray]:
        """All masks in order (the rest can be iterated once)."""
        return itertools.chain(self.head, self.ahead, self.rest)

    @property
    def first_seconds(self) -> list[np.ndarray]:
        """The masks read ahead: the first :data:`BODY_SECONDS` (at most :data:`MAX_BODY_FRAMES`, at
        least DIRECTION_FRAMES)."""
        return self.head + self.ahead

    @property
    def shape(self) -> tuple[int, int]:
        return self.head[0].shape[:2]


def _given_masks(name: str, source, masks_dir: str, n_inputs: int):
    mdir = Path(masks_dir)
    if n_inputs > 1:
        mdir = mdir / name
    msrc = FolderSource(mdir, list_frame_files(mdir))
    if len(msrc) != len(source):
        raise PftrackError(f"{mdir} has {len(msrc)} masks but {source.path} has {len(source)} frames")
    return (binarize(m) for m in msrc)


def input_silhouettes(name: str, source, opts: TrackOptions, n_inputs: int = 1,
                      progress: Progress | None = None, fps: float = 30.0,
                      unobservable: bool = False) -> Silhouettes:
    """The masks of one input (``--masks DIR``, else ``--silhouettes METHOD`` on its frames).

    Parameters
    ----------
    name : the input's name (``--masks DIR/<name>/`` when there are several inputs)
    source : the input's frames (:func:`pftrack.video.source.open_input`)
    opts : TrackOptions (``masks``, ``segmentation``)
    n_inputs : inputs in the batch
    progress : draws a bar while a background model is built
    fps : the input's frame rate (how many masks :data:`BODY_SECONDS` reads ahead)
    unobservable : also stream each mask's unobservable pixels (``median`` background only;
        the tracker's ``fill_unobservable``); they wait for the tracker, so only when it reads them

    Raises
    ------
    PftrackError
        The masks folder does not match the frames, or frame 0 or 1 shows no person.
    """
    progress = progress or DISABLED
    hidden = None
    if opts.masks:
        kind, bg_model, masks = "masks", None, _given_masks(name, source, opts.masks, n_inputs)
    else:
        bg_model = resolve_method(source, opts.segmentation)
        bar = progress.bar(f"{name}: {bg_model} background", len(source))
        kind, pairs = observed_silhouettes(source, bg_model, progress=bar)
        bar.close()
        bg_model = None if kind == "binary" else bg_model
        if unobservable and bg_model == "median":
            masks, hidden = _split(pairs)
        else:
            masks = (m for m, _ in pairs)
    person = PersonCheck()
    masks = map(person, masks)
    head = list(itertools.islice(masks, DIRECTION_FRAMES))
    for t in range(INIT_FRAMES):
        if not head[t].any():
            why = f" ({person.reasons[t]})" if t in person.reasons else ""
            raise PftrackError(f"frame {t} ({source.frame_name(t)}) shows no silhouette{why}: "
                               "frames 0 and 1 must show the person (tracking starts from their poses)")
    n_body = min(MAX_BODY_FRAMES, int(round(BODY_SECONDS * float(fps))))
    ahead = list(itertools.islice(masks, max(0, n_body - len(head))))
    return Silhouettes(kind, bg_model, person, head, ahead, masks, hidden)


def _split(pairs) -> tuple[Iterator[np.ndarray], Iterator[np.ndarray]]:
    """Two streams from one of (mask, unobservable): the masks, and each mask's unobservable pixels
    once its mask has been read. The masks are read ahead of the tracker (:data:`MAX_BODY_FRAMES`),
    so the unobservable pixels wait bit-packed."""
    pending: collections.deque = collections.deque()

    def masks():
        for m, u in pairs:
            pending.append((np.packbits(u != 0), u.shape))
            yield m

    def unobservable():
        while pending:
            bits, shape = pending.popleft()
            yield np.unpackbits(bits, count=int(np.prod(shape))).reshape(shape)

    return masks(), unobservable()
