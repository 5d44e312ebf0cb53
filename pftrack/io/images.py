"""The one image reader: decoding, conversion to uint8, and the foreground of binary masks.

Defined outcomes (docs/reliability.md):

* a missing, empty (0 bytes), truncated or corrupt file is a :class:`~pftrack.errors.ParseError`
  naming it (the decoder's own messages on stderr are silenced: the error is one line);
* 16-bit images are reduced to 8 bits by their high byte (0/65535 -> 0/255); a 16-bit
  file whose values are all <= 255 (a 0/1 or 0/255 mask saved as 16-bit) keeps them;
  float images in [0, 1] are scaled to [0, 255];
* colour images keep three channels (BGR, alpha dropped); a mask's foreground uses the
  brightest channel, so a white or coloured person on black is foreground;
* a mask's foreground (:func:`foreground`): in a two-level image (every pixel one of two
  values: 0/1, 0/128, 0/255, ...) the brighter level; otherwise (anti-aliased edges,
  JPEG ringing) what is above the middle of the darkest and brightest value, or above
  mid-grey (127) when these are closer than ``MIN_CONTRAST`` (an all-black frame is
  empty, an all-white frame all foreground).
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

import cv2
import numpy as np

from ..errors import ParseError

# Grey levels: below this darkest-to-brightest range a frame is "constant" (noise at most).
MIN_CONTRAST = 64


@contextlib.contextmanager
def quiet_stderr():
    """Silence the C-level stderr (libpng's and FFmpeg's log lines) while OpenCV decodes."""
    try:
        sys.stderr.flush()
        fd = os.dup(2)
    except (OSError, ValueError):
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(fd, 2)
        os.close(fd)


def decode_image(path: str | Path) -> np.ndarray:
    """An image file decoded as stored (any depth, grey, colour or with alpha).

    Raises
    ------
    ParseError
        The file is missing, unreadable or empty, or not a complete image (e.g. truncated).
    """
    path = Path(path)
    if not path.is_file():
        raise ParseError(path, "file not found")
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as e:
        raise ParseError(path, f"cannot read: {e.strerror or e}") from None
    if not data.size:
        raise ParseError(path, "empty file (0 bytes): not an image")
    # imdecode refuses truncated PNG and JPEG data (imread may return half an image).
    with quiet_stderr():
        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ParseError(path, "not a readable image (truncated or corrupt?)")
    return img


def to_uint8(img: np.ndarray) -> np.ndarray:
    """A decoded image as uint8, (H, W) grey or (H, W, 3) BGR (see the module doc for the scaling)."""
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8) if img.max() > 255 else img.astype(np.uint8)
    elif img.dtype != np.uint8:
        f = img.astype(float)
        img = np.clip(np.nan_to_num(f * 255 if f.max() <= 1.0 else f), 0, 255).astype(np.uint8)
    if img.ndim == 3:
        img = img[..., :3] if img.shape[2] >= 3 else img[..., 0]
    return np.ascontiguousarray(img)


def read_image(path: str | Path) -> np.ndarray:
    """One image as uint8, (H, W) or (H, W, 3) BGR; refuses unreadable or truncated files."""
    return to_uint8(decode_image(path))


def foreground(img: np.ndarray) -> np.ndarray:
    """The foreground of a binary mask image (uint8, grey or colour) as 0/1 uint8.

    The rule of the module doc: the brighter level of a two-level image, else above
    the middle of the darkest and brightest value (above 127 for a near-constant frame).
    """
    g = np.asarray(img)
    if g.ndim == 3:
        g = g.max(axis=2)
    lo, hi = int(g.min()), int(g.max())
    if lo < hi and ((g == lo) | (g == hi)).all():
        return (g == hi).astype(np.uint8)
    thr = (lo + hi) / 2 if hi - lo >= MIN_CONTRAST else 127
    return (g > thr).astype(np.uint8)


def read_mask(path: str | Path) -> np.ndarray:
    """One binary mask (H, W) of dtype uint8 with values 0 and 1 (:func:`foreground` of the image).

    Raises
    ------
    ParseError
        The file cannot be read or is not a complete image (e.g. truncated).
    """
    return foreground(read_image(path))
