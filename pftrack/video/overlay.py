"""Overlays: every frame with its pose drawn, the body model's outlines under the bones."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from ..errors import PftrackError
from ..fileio import atomic_path
from ..pose import BONES


def write_png(path: Path, img: np.ndarray) -> None:
    """Encode ``img`` as PNG and write it atomically."""
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise PftrackError(f"cannot encode {path}")
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.tobytes())


_SKELETON_COLOURS = {"torso": (0, 255, 255), "head": (0, 255, 255), "l_": (0, 0, 255), "r_": (255, 128, 0),
                     "v_": (0, 200, 0)}


_CONTOUR_COLOUR = (255, 255, 255)


def model_contours(body, states: np.ndarray, mirror_width: int | None = None) -> np.ndarray:
    """The posed body model's outlines of every frame, (T, M, K, 2) in input pixels.

    Deformable model: M = 5 part contours; cardboard: M = 10 trapezoids. ``states``
    are the tracker's (in the mirrored image when ``mirror_width`` is given: the
    outlines are mirrored back, ``x' = W - 1 - x``). Frames without a pose are NaN.
    """
    from ..body import polygons

    states = np.asarray(states, float)
    good = np.isfinite(states).all(axis=1)
    out = None
    if good.any():
        p = polygons(body, states[good])
        out = np.full((len(states),) + p.shape[1:], np.nan)
        out[good] = p
    else:
        out = np.full((len(states), 1, 1, 2), np.nan)
    if mirror_width is not None:
        out[..., 0] = mirror_width - 1 - out[..., 0]
    return out


def draw_skeleton(img: np.ndarray, joints: np.ndarray, contours: np.ndarray | None = None) -> np.ndarray:
    """The frame (BGR) with a pose drawn: the body model's outlines and the 14 bones.

    Parameters
    ----------
    img : (H, W) or (H, W, 3) uint8
    joints : (15, 2)
        Joints in ``JOINTS`` order; nothing is drawn when one is not finite.
    contours : (M, K, 2), optional
        The posed model's closed outlines (:func:`model_contours`), drawn thin in white
        under the bones (left red, right blue, virtual green).
    """
    from ..pose import BONE_CHILD, BONE_PARENT

    out = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img.copy()
    if not np.isfinite(joints).all():
        return out
    th = max(1, round(out.shape[0] / 150))
    if contours is not None and np.isfinite(contours).all():
        # Sub-pixel vertices (4 fractional bits) keep thin outlines smooth.
        pts = [np.round(c * 16).astype(np.int32) for c in contours]
        cv2.polylines(out, pts, True, _CONTOUR_COLOUR, max(1, th // 2), cv2.LINE_AA, shift=4)
    for b, name in enumerate(BONES):
        col = next(v for k, v in _SKELETON_COLOURS.items() if name.startswith(k))
        a, c = joints[BONE_PARENT[b]], joints[BONE_CHILD[b]]
        cv2.line(out, tuple(int(round(v)) for v in a), tuple(int(round(v)) for v in c), col, th, cv2.LINE_AA)
    for p in joints:
        cv2.circle(out, tuple(int(round(v)) for v in p), th + 1, (255, 255, 255), -1, cv2.LINE_AA)
    return out


def write_overlays(out_dir: Path, source, joints: np.ndarray, kind: str, fps: float,
                   contours: Callable | None = None, bar: Callable | None = None) -> None:
    """``overlay/NNNNNN.png`` or ``overlay.mp4``: every frame with its pose (:func:`draw_skeleton`);
    ``contours(t)`` gives frame t's model outlines."""
    def frames():
        for t, img in enumerate(source):
            yield t, draw_skeleton(img, joints[t], None if contours is None else contours(t))
            if bar:
                bar(t + 1)

    if kind == "png":
        for t, frame in frames():
            write_png(out_dir / "overlay" / f"{t:06d}.png", frame)
        return
    writer = None
    with atomic_path(out_dir / "overlay.mp4") as tmp:
        try:
            for _, frame in frames():
                if writer is None:
                    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps,
                                             (frame.shape[1], frame.shape[0]))
                writer.write(frame)
        finally:
            if writer is not None:
                writer.release()
