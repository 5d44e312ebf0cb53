"""Writers at the edge: rendered frames, truth and metadata on disk (no algorithms here)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from .errors import PftrackError
from .fileio import atomic_path, write_text_atomic
from .pose import N_BONES, angles_from_joints
from .posesio import PoseTable, write_poses_csv


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write one image as PNG, atomically."""
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), image):
            raise PftrackError(f"cannot write image {path}")


def truth_table(joints2d: np.ndarray, fps: float) -> PoseTable:
    """True poses of rendered frames from their 2D joints (pixels): angles read off the joints."""
    joints = np.asarray(joints2d, float)[:, :15]
    angles, _, _ = angles_from_joints(joints)
    n = len(joints)
    return PoseTable(frame=np.arange(n), time_s=np.arange(n) / float(fps),
                     angles=angles.reshape(n, N_BONES), joints=joints)


def write_render(out_dir: str | Path, result, source: str = "") -> dict:
    """Write a rendered sequence: ``frames/``, ``truth.csv``, ``meta.json`` and ``parts/`` if rendered.

    ``result`` is a :class:`pftrack.render.renderer.RenderResult`; its ``motion``
    (the skeleton actually rendered, retargeted to its ``shape``) gives the frame rate.

    Returns the metadata written to ``meta.json``.
    """
    from .render.shapes import shape_to_dict

    motion_cam, shape = result.motion, result.shape
    out = Path(out_dir)
    for k, mask in enumerate(result.masks):
        write_png(out / "frames" / f"{k:06d}.png", mask)
    if result.part_masks:
        for part, masks in result.part_masks.items():
            for k, mask in enumerate(masks):
                write_png(out / "parts" / part / f"{k:06d}.png", mask)
    write_poses_csv(out / "truth.csv", truth_table(result.joints2d, motion_cam.fps))
    h, w = result.masks.shape[1:3]
    meta = {"source": source, "motion": motion_cam.name, "fps": motion_cam.fps,
            "frames": int(result.masks.shape[0]), "image_size": [int(w), int(h)],
            "px_per_m": float(result.px_per_m), "shape": shape_to_dict(shape),
            "parts": sorted(result.part_masks) if result.part_masks else [],
            "joints_render": "truth.csv holds the 15 pose joints; toes and hands are not in poses.csv",
            "motion_meta": _jsonable(motion_cam.meta)}
    write_text_atomic(out / "meta.json", json.dumps(meta, indent=2) + "\n")
    return meta


def _jsonable(d):
    try:
        json.dumps(d)
        return d
    except TypeError:
        return {k: str(v) for k, v in d.items()}
