"""Contour geometry for building body models: extraction, arc-length resampling, chords."""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import PftrackError

#: Masks are upsampled this much (nearest) before tracing, so the traced
#: outline lies 1/8 px inside the pixel squares' boundary instead of on the
#: boundary pixels' centres (half a pixel inside), which would thin a 5 px arm by 20 %.
UPSAMPLE = 4


def largest_contour(mask, what: str = "mask") -> np.ndarray:
    """The largest external contour of a binary mask, (N, 2) (x, y) frame pixels.

    Traced by ``cv2.findContours`` on the mask upsampled ``UPSAMPLE`` times
    (see above), mapped back to frame pixels (pixel centres at integers).

    Raises
    ------
    PftrackError
        The mask has no foreground pixel.
    """
    m = np.asarray(mask) != 0
    rows = np.flatnonzero(m.any(1))
    if rows.size == 0:
        raise PftrackError(f"{what} is empty: no foreground pixel to take a contour from")
    cols = np.flatnonzero(m.any(0))
    r0, c0 = rows[0] - 1, cols[0] - 1  # one pixel of padding keeps the outline off the crop edge
    crop = np.zeros((rows[-1] - r0 + 2, cols[-1] - c0 + 2), np.uint8)
    sub = m[max(r0, 0):rows[-1] + 1, max(c0, 0):cols[-1] + 1]
    crop[max(r0, 0) - r0:max(r0, 0) - r0 + sub.shape[0], max(c0, 0) - c0:max(c0, 0) - c0 + sub.shape[1]] = sub
    up = np.repeat(np.repeat(crop, UPSAMPLE, 0), UPSAMPLE, 1)
    found, _ = cv2.findContours(up, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    c = max(found, key=cv2.contourArea).reshape(-1, 2).astype(float)
    # Original pixel j spans upsampled pixels U j .. U j + U - 1, so upsampled centre u sits at (u + 0.5) / U - 0.5.
    return (c + 0.5) / UPSAMPLE - 0.5 + np.array([c0, r0], float)


def signed_area(poly) -> float:
    """Shoelace area of a closed polygon (positive for counter-clockwise in x-right, y-up axes)."""
    p = np.asarray(poly, float)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def resample_closed(contour, k: int, start: int = 0) -> np.ndarray:
    """K points uniformly spaced by arc length along a closed contour, the first at vertex ``start``."""
    c = np.roll(np.asarray(contour, float), -int(start), axis=0)
    seg = np.linalg.norm(np.diff(np.vstack([c, c[:1]]), axis=0), axis=1)
    keep = np.concatenate([[True], seg[:-1] > 1e-9])  # drop repeated points (zero-length segments)
    c = c[keep]
    closed = np.vstack([c, c[:1]])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    if s[-1] <= 0:
        raise PftrackError("a part contour has zero length")
    t = np.arange(k) * (s[-1] / k)
    return np.stack([np.interp(t, s, closed[:, 0]), np.interp(t, s, closed[:, 1])], axis=-1)


def canonical_contour(contour, first, last, k: int) -> np.ndarray:
    """Resample a part contour to K points with a canonical start and orientation.

    The start is the contour point "behind" the chain's first joint: the
    minimum of ``along + |across|`` relative to the axis first -> last joint
    (the top of a thigh or an upper arm, the bottom of the pelvis), so two
    builds of the same part start at corresponding points. The orientation is
    the one with positive :func:`signed_area`.
    """
    c = np.asarray(contour, float)
    if signed_area(c) < 0:
        c = c[::-1]
    axis = np.asarray(last, float) - np.asarray(first, float)
    nrm = np.linalg.norm(axis)
    axis = axis / nrm if nrm > 1e-9 else np.array([0.0, 1.0])
    r = c - np.asarray(first, float)
    along = r @ axis
    across = r @ np.array([-axis[1], axis[0]])
    return resample_closed(c, k, int(np.argmin(along + np.abs(across))))


def chord_extent(contour, point, direction) -> tuple[float, float] | None:
    """Extent of a closed polygon along the line ``point + t * direction`` (unit direction).

    Returns ``(lo, hi)``, the crossings bounding the inside interval that holds
    ``t = 0`` (or the interval nearest to it when ``point`` lies outside), or
    ``None`` if the line misses the polygon.
    """
    c = np.asarray(contour, float)
    p0, p1 = c, np.roll(c, -1, axis=0)
    d = np.asarray(direction, float)
    q = np.asarray(point, float)
    seg = p1 - p0
    # Solve q + t d = p0 + u seg for (t, u), u in [0, 1).
    den = d[0] * (-seg[:, 1]) - d[1] * (-seg[:, 0])
    ok = np.abs(den) > 1e-12
    rx, ry = (p0 - q)[:, 0], (p0 - q)[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rx * (-seg[:, 1]) - ry * (-seg[:, 0])) / den
        u = (d[0] * ry - d[1] * rx) / den
    ts = np.sort(t[ok & (u >= 0) & (u < 1)])
    if ts.size < 2:
        return None
    pairs = ts[: ts.size // 2 * 2].reshape(-1, 2)
    inside = (pairs[:, 0] <= 0) & (pairs[:, 1] >= 0)
    if inside.any():
        lo, hi = pairs[np.flatnonzero(inside)[0]]
    else:
        lo, hi = pairs[np.argmin(np.minimum(np.abs(pairs[:, 0]), np.abs(pairs[:, 1])))]
    return float(lo), float(hi)
