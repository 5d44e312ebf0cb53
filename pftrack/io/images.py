"""The one image reader: decoding, conversion to uint8, and binary masks."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..errors import ParseError


def decode_image(path: str | Path) -> np.ndarray:
    """An image file decoded as stored (any depth, grey, colour or with alpha).

    Raises
    ------
    ParseError
        The file is missing or unreadable, or not a complete image (e.g. truncated).
    """
    path = Path(path)
    if not path.is_file():
        raise ParseError(path, "file not found")
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as e:
        raise ParseError(path, f"cannot read: {e.strerror or e}") from None
    # imdecode refuses truncated PNG and JPEG data (imread may return half an image).
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise ParseError(path, "not a readable image (truncated or corrupt?)")
    return img


def read_image(path: str | Path) -> np.ndarray:
    """One image as uint8, (H, W) or (H, W, 3) BGR; refuses unreadable or truncated files."""
    img = decode_image(path)
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8) if img.max() > 255 else img.astype(np.uint8)
    elif img.dtype != np.uint8:
        f = img.astype(float)
        img = np.clip(f * 255 if f.max() <= 1.0 else f, 0, 255).astype(np.uint8)
    if img.ndim == 3:
        img = img[..., :3] if img.shape[2] >= 3 else img[..., 0]
    return np.ascontiguousarray(img)


def read_mask(path: str | Path) -> np.ndarray:
    """One binary mask (H, W) of dtype uint8 with values 0 and 1.

    Any channel counts (colour masks); 0/1 masks use non-zero, deeper masks
    mid-scale, so anti-aliased grey edges are cut at mid-grey.

    Raises
    ------
    ParseError
        The file cannot be read or is not a complete image (e.g. truncated).
    """
    img = decode_image(path)
    if img.ndim == 3:
        img = img[..., :3].max(axis=2) if img.shape[2] >= 3 else img[..., 0]
    if img.dtype.kind == "u" and img.max() > 1:
        thr = np.iinfo(img.dtype).max // 2
    elif img.dtype.kind == "f":
        thr = 0.5
    else:
        thr = 0
    return (img > thr).astype(np.uint8)
