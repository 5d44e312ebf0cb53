"""Render one mocap trial with several body shapes and save a strip of frames as one PNG.

Usage::

    python examples/render_strip.py --motion ../shared/data/cmu/07/07_01.amc \
        --asf ../shared/data/cmu/07/07.asf --shapes m_average f_skirt m_coat --out docs/render_strip.png
"""

from __future__ import annotations

import argparse
import sys

import cv2
import numpy as np

from pftrack.errors import PftrackError
from pftrack.mocap.load import load_motion
from pftrack.motion3d import resample
from pftrack.pose import JOINTS
from pftrack.render.renderer import render_sequence
from pftrack.render.shapes import get_shape
from pftrack.sideview import to_camera

BONE_PAIRS = [("root", "neck"), ("neck", "head_top"), ("l_hip", "l_knee"), ("l_knee", "l_ankle"),
              ("r_hip", "r_knee"), ("r_knee", "r_ankle"), ("l_shoulder", "l_elbow"),
              ("l_elbow", "l_wrist"), ("r_shoulder", "r_elbow"), ("r_elbow", "r_wrist"),
              ("root", "l_hip"), ("root", "r_hip"), ("root", "l_shoulder"), ("root", "r_shoulder")]


def strip(motion_path, asf, shapes, n_frames=8, height=160, fps=30.0):
    """One row per shape: ``n_frames`` frames spread over the trial, each cropped around the person,
    silhouette in grey with the true 2D skeleton (right side red, left blue)."""
    cam = resample(to_camera(load_motion(motion_path, asf=asf)), fps)
    rows = []
    for name in shapes:
        r = render_sequence(cam, get_shape(name), height_px=height)
        picks = np.linspace(0, r.masks.shape[0] - 1, n_frames).round().astype(int)
        tiles = []
        for k in picks:
            img = cv2.cvtColor((r.masks[k] // 255 * 170).astype(np.uint8), cv2.COLOR_GRAY2BGR)
            j = r.joints2d[k]
            for a, b in BONE_PAIRS:
                ia, ib = JOINTS.index(a), JOINTS.index(b)
                col = (40, 40, 220) if b.startswith("r_") else (220, 120, 30) if b.startswith("l_") else (30, 30, 30)
                cv2.line(img, tuple(np.round(j[ia]).astype(int)), tuple(np.round(j[ib]).astype(int)), col, 2, cv2.LINE_AA)
            cx = int(round(j[0, 0]))
            half = int(height * 0.45)
            x0 = max(cx - half, 0)
            tile = img[:, x0:x0 + 2 * half]
            tile = cv2.copyMakeBorder(tile, 0, 0, 0, 2 * half - tile.shape[1], cv2.BORDER_CONSTANT, value=(0, 0, 0))
            tiles.append(cv2.copyMakeBorder(tile, 2, 2, 2, 2, cv2.BORDER_CONSTANT, value=(255, 255, 255)))
        row = np.hstack(tiles)
        label = np.full((28, row.shape[1], 3), 255, np.uint8)
        cv2.putText(label, f"{cam.name}  shape {name}  (frames {', '.join(map(str, picks))} at {fps:g} fps)",
                    (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
        rows.append(np.vstack([label, row]))
    width = max(r.shape[1] for r in rows)
    rows = [cv2.copyMakeBorder(r, 0, 0, 0, width - r.shape[1], cv2.BORDER_CONSTANT, value=(255, 255, 255)) for r in rows]
    return np.vstack(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--motion", required=True)
    p.add_argument("--asf")
    p.add_argument("--shapes", nargs="+", default=["m_average", "f_skirt", "m_coat"])
    p.add_argument("--frames", type=int, default=8)
    p.add_argument("--height", type=float, default=160)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    try:
        img = strip(a.motion, a.asf, a.shapes, a.frames, a.height)
    except PftrackError as e:
        print(f"render_strip: error: {e}", file=sys.stderr)
        return 2
    if not cv2.imwrite(a.out, img):
        print(f"render_strip: error: cannot write {a.out}", file=sys.stderr)
        return 2
    print(f"wrote {a.out} ({img.shape[1]}x{img.shape[0]})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
