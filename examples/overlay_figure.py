"""The README's overlay figure: `pftrack track` on a synthetic video, frames with the tracked model drawn.

A walk sampled from the embedded gait model is rendered with the held-out body
shape, its parts painted in clothes colours and composited on a textured, noisy
scene (JPEG frames); it is tracked like any video (MOG2 silhouettes, the default
body model, a small database of other gait-model walks, the true poses of frames
0 and 1 as ``--init``) and a few of the overlay frames (model outline and
skeleton) are cropped around the walker into one strip.

Usage::

    python examples/overlay_figure.py --out docs/overlay.png
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

from pftrack.api import evaluate_files
from pftrack.database import build_database
from pftrack.errors import PftrackError
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.pose import JOINTS
from pftrack.render.renderer import render_sequence
from pftrack.render.shapes import default_shapes, holdout_shape
from pftrack.sources import default_motions
from pftrack.video import TrackOptions, track_inputs

FPS = 25.0
N_FRAMES = 30
HEIGHT = 170
PAD = 40
# BGR clothes: trousers, shirt, skin.
COLOURS = {"legs": (75, 65, 55), "torso": (125, 80, 115), "skin": (120, 160, 215)}


def scene(h: int, w: int, rng) -> np.ndarray:
    """A wall of bricks above a floor, with noise: a background with texture for the subtractors."""
    yy, xx = np.mgrid[0:h, 0:w]
    floor_y = int(h * 0.86)
    row = yy // 14
    brick = ((xx + 14 * (row % 2)) % 36 < 33) & (yy % 14 < 12)
    wall = np.where(brick[..., None], (95, 120, 170), (150, 155, 160)).astype(float)
    wall += rng.normal(0, 5, (h, w, 1))
    floor = np.dstack([110 + 0.3 * (yy - floor_y)] * 3) * np.array([0.9, 1.0, 1.05])
    img = np.where((yy < floor_y)[..., None], wall, floor)
    return np.clip(img + rng.normal(0, 3, img.shape), 0, 255)


def paint(part_masks: dict, k: int, shape, neck_y: float) -> np.ndarray:
    """The person of frame ``k``, (H, W, 3), from the renderer's part masks; NaN outside."""
    out = np.full(shape + (3,), np.nan)
    for part in ("l_arm", "l_leg", "torso", "r_leg", "r_arm"):       # far limbs first, then the near ones
        m = part_masks[part][k] > 0
        out[m] = COLOURS["legs"] if "leg" in part else COLOURS["torso"]
        if part == "torso":
            out[:int(neck_y)][m[:int(neck_y)]] = COLOURS["skin"]    # the torso part holds the head
    return out


def make_video(d: Path, rng) -> tuple[Path, Path, np.ndarray]:
    walk = sample_walk(load_default_gait_model(), N_FRAMES, FPS, np.random.default_rng([3, 1]))
    r = render_sequence(walk, holdout_shape(), height_px=HEIGHT, parts=True)
    n, h, w = r.masks.shape
    H, W = h + 2 * PAD, w + 2 * PAD
    bg = scene(H, W, rng)
    frames = d / "frames"
    frames.mkdir()
    for k in range(n):
        person = np.full((H, W, 3), np.nan)
        person[PAD:PAD + h, PAD:PAD + w] = paint(r.part_masks, k, (h, w), r.joints2d[k, JOINTS.index("neck"), 1])
        shade = person + rng.normal(0, 8, person.shape)
        img = np.where(np.isnan(person), bg + rng.normal(0, 2, bg.shape), shade)
        cv2.imwrite(str(frames / f"frame{k:03d}.jpg"), np.clip(img, 0, 255).astype(np.uint8),
                    [cv2.IMWRITE_JPEG_QUALITY, 90])
    joints = r.joints2d[:, :15] + PAD
    labels = d / "labels.json"
    labels.write_text(json.dumps({"frames": [{"joints": {j: [float(x), float(y)] for j, (x, y) in
                                                         zip(JOINTS, joints[k])}} for k in range(2)]}))
    return frames, labels, joints


def write_truth(path: Path, joints: np.ndarray) -> None:
    from pftrack.pose import angles_from_joints
    from pftrack.posesio import PoseTable, write_poses_csv

    angles, _, _ = angles_from_joints(joints)
    write_poses_csv(path, PoseTable(np.arange(len(joints)), np.arange(len(joints)) / FPS, angles, joints))


def strip(overlay_dir: Path, joints: np.ndarray, picks, margin: int = 18) -> np.ndarray:
    tiles = []
    for k in picks:
        img = cv2.imread(str(overlay_dir / f"{k:06d}.png"))
        x0, y0 = (joints[k].min(axis=0) - margin).astype(int)
        x1, y1 = (joints[k].max(axis=0) + margin).astype(int)
        cx = (x0 + x1) // 2
        half = 70
        y0, y1 = max(0, y0 - 10), min(img.shape[0], y1 + 6)
        tiles.append(img[y0:y1, max(0, cx - half):cx + half])
    hmin = min(t.shape[0] for t in tiles)
    return np.hstack([t[:hmin] for t in tiles])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="docs/overlay.png", help="output PNG (default docs/overlay.png)")
    ap.add_argument("--frames", type=int, nargs="+", default=[6, 14, 22, 29], help="overlay frames shown")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(5)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            d = Path(tmp)
            frames, labels, joints = make_video(d, rng)
            db = build_database(default_motions(8, 3.0, FPS, seed=1), default_shapes()[:3], fps=FPS)
            db.save(d / "db.npz")
            out = d / "out"
            opts = TrackOptions(db=str(d / "db.npz"), init=str(labels), overlay="png", segmentation="mog2",
                                settings={"particles": 200, "layers": 6})
            s = track_inputs([frames], out, opts)
            if s["inputs"][0]["status"] != "done":
                raise PftrackError(s["inputs"][0].get("reason", "tracking failed"))
            write_truth(d / "truth.csv", joints)
            err = evaluate_files(out / "poses.csv", d / "truth.csv")
            img = strip(out / "overlay", joints, args.frames)
            # 32 levels per channel: the sensor noise would make the PNG three times larger.
            ok, buf = cv2.imencode(".png", (img // 8) * 8 + 4, [cv2.IMWRITE_PNG_COMPRESSION, 9])
            Path(args.out).write_bytes(buf.tobytes())
    except PftrackError as e:
        print(f"overlay_figure: error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.out} ({img.shape[1]}x{img.shape[0]} px, {len(buf) / 1024:.0f} KB): frames "
          f"{', '.join(map(str, args.frames))}; joint angle error {err['joint_angle_error_after_init_deg']:.2f} deg "
          f"after the 2 given frames ({N_FRAMES} frames, MOG2 silhouettes, default body model)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
