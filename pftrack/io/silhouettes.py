"""Silhouettes from frames: binary masks used as they are, otherwise background subtraction.

* **Binary frames** (gait datasets ship silhouettes): an input is taken as masks when
  each of its first frames is grey (channels equal to within the JPEG noise) and at
  least 98 % of its pixels lie within 20 % of the grey range of the frame's darkest or
  brightest value (so JPEG ringing is tolerated). Such a frame's foreground is
  what is above mid-grey (or non-zero in a 0/1 mask), as :func:`pftrack.io.read_mask`.
* **Other frames**: a median background over up to ``n_background`` frames spread
  evenly over the whole input (a walker crosses the image, so every pixel shows the
  background in most of them); a pixel is foreground when its largest channel
  difference to the background exceeds ``max(min_threshold, k * noise)``
  (``noise``: robust spread of the differences); then a morphological opening and
  closing (kernels scaled to the image), the largest connected component, its holes
  filled. A component smaller than ``min_area`` of the image gives an empty mask
  (the frame is marked ``no_silhouette`` by the tracker).
"""

from __future__ import annotations

from typing import Iterable, Iterator

import cv2
import numpy as np

BINARY_FRACTION = 0.98
BINARY_BAND = 0.2
PROBE_FRAMES = 3


def _grey(img: np.ndarray) -> np.ndarray:
    return img if img.ndim == 2 else img.max(axis=2)


def is_binary_frame(img: np.ndarray) -> bool:
    """Is this frame a (possibly JPEG-compressed) binary mask?"""
    img = np.asarray(img)
    if img.ndim == 3:
        spread = img.max(axis=2).astype(np.int16) - img.min(axis=2)
        if np.mean(spread > 24) > 1 - BINARY_FRACTION:
            return False
    g = _grey(img).astype(np.int16)
    lo, hi = int(g.min()), int(g.max())
    if hi - lo <= 1:
        return True                                   # constant, or a 0/1 mask
    band = BINARY_BAND * (hi - lo)
    near = (g <= lo + band) | (g >= hi - band)
    return bool(near.mean() >= BINARY_FRACTION)


def binarize(img: np.ndarray) -> np.ndarray:
    """A binary frame's foreground as 0/1 uint8 (above mid-grey, or non-zero in a 0/1 mask)."""
    g = _grey(np.asarray(img))
    return (g > (0 if g.max() <= 1 else 127)).astype(np.uint8)


def is_binary_input(frames: Iterable[np.ndarray], probe: int = PROBE_FRAMES) -> bool:
    n = 0
    for img in frames:
        if not is_binary_frame(img):
            return False
        n += 1
        if n >= probe:
            break
    return n > 0


def median_background(source, n_frames: int, n_background: int = 25) -> np.ndarray:
    """Median of up to ``n_background`` frames spread evenly over the ``n_frames`` of ``source``."""
    want = set(np.linspace(0, n_frames - 1, min(n_background, n_frames)).round().astype(int).tolist())
    picked = [img for t, img in enumerate(source) if t in want]
    return np.median(np.stack(picked), axis=0).astype(np.uint8)


def largest_component(mask: np.ndarray, min_area: int) -> np.ndarray:
    """The largest external contour of ``mask``, filled (holes closed); empty if below min_area."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = np.zeros(mask.shape, np.uint8)
    if not contours:
        return out
    c = max(contours, key=cv2.contourArea)
    if cv2.contourArea(c) < min_area:
        return out
    cv2.drawContours(out, [c], -1, 1, thickness=cv2.FILLED)
    return out


class BackgroundSegmenter:
    """Foreground masks of frames against a fixed background image."""

    def __init__(self, background: np.ndarray, min_threshold: float = 25.0, k: float = 4.0,
                 min_area: float = 0.002):
        self.background = background.astype(np.int16)
        self.min_threshold = min_threshold
        self.k = k
        h, w = background.shape[:2]
        self.min_area = max(30, int(min_area * h * w))
        r = max(1, round(min(h, w) / 200))
        self.open_k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        self.close_k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (4 * r + 1, 4 * r + 1))

    def __call__(self, img: np.ndarray) -> np.ndarray:
        d = np.abs(img.astype(np.int16) - self.background)
        d = d if d.ndim == 2 else d.max(axis=2)
        noise = 1.4826 * float(np.median(d)) + 1.0
        m = (d > max(self.min_threshold, self.k * noise)).astype(np.uint8)
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, self.open_k)
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, self.close_k)
        return largest_component(m, self.min_area)


def silhouettes(source, method: str = "auto", n_background: int = 25) -> tuple[str, Iterator[np.ndarray]]:
    """The kind of segmentation used (``binary`` or ``background``) and the masks of ``source``.

    ``source`` is re-iterable (:mod:`pftrack.io.sources`); ``method`` is ``auto``,
    ``binary`` or ``background``.
    """
    if method == "auto":
        method = "binary" if is_binary_input(source) else "background"
    if method == "binary":
        return "binary", (binarize(img) for img in source)
    bg = median_background(source, len(source), n_background)
    seg = BackgroundSegmenter(bg)
    return "background", (seg(img) for img in source)
