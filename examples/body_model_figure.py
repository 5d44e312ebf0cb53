"""Draw the deformable (DM) and cardboard (CM) body models posed at a few walking frames, and print their IoU.

Both models are built from one rendered frame (part masks + true joints) and
posed at the true poses of other frames of the same render; each tile shows
the rendered silhouette (grey), the posed model's outlines (one colour per
part / bone; right side warm, left side cool) and its skeleton (black).
Top row DM, bottom row CM.

Usage::

    python examples/body_model_figure.py --out docs/body_models.png
    python examples/body_model_figure.py --motion ../shared/data/cmu/07/07_01.amc \
        --asf ../shared/data/cmu/07/07.asf --out /tmp/body_cmu.png
"""

from __future__ import annotations

import argparse
import sys
import tempfile

import cv2
import numpy as np

from pftrack.body import build_from_render, polygons
from pftrack.body.build import read_mask_png
from pftrack.errors import PftrackError
from pftrack.likelihood import rasterize
from pftrack.outputs import write_render
from pftrack.pose import BONE_CHILD, BONE_PARENT, pack_state
from pftrack.posesio import read_poses_csv
from pftrack.render.renderer import render_sequence
from pftrack.render.shapes import get_shape

# BGR, one per part (torso, l_leg, r_leg, l_arm, r_arm): right warm, left cool, torso green.
PART_COLOURS = [(60, 160, 40), (200, 120, 20), (30, 30, 210), (200, 60, 160), (0, 150, 240)]
BONE_PART = [0, 0, 1, 1, 2, 2, 3, 3, 4, 4]  # the ten real bones' parts


def render_folder(out_dir, motion=None, asf=None, frames=40, height=200.0):
    """Render a walk with part masks into ``out_dir`` (the synthetic walk unless a mocap file is given)."""
    if motion:
        from pftrack.mocap.load import load_motion
        from pftrack.motion3d import resample
        from pftrack.sideview import to_camera

        cam = resample(to_camera(load_motion(motion, asf=asf)), 30.0)
        cam = cam.slice(slice(0, frames)) if hasattr(cam, "slice") else cam
    else:
        from pftrack.synthetic import synthetic_walk

        cam = synthetic_walk(frames)
    write_render(out_dir, render_sequence(cam, get_shape("m_average"), height_px=height, parts=True))


def iou(a, b) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def tile(mask, polys, joints, colours, scale=2):
    """One picture: silhouette, model outlines, skeleton, cropped around the person and upscaled."""
    ys, xs = np.nonzero(mask)
    x0, x1 = max(xs.min() - 12, 0), min(xs.max() + 12, mask.shape[1] - 1)
    y0, y1 = max(ys.min() - 8, 0), min(ys.max() + 8, mask.shape[0] - 1)
    img = np.full(mask.shape + (3,), 255, np.uint8)
    img[mask] = (200, 200, 200)
    img = cv2.resize(img[y0:y1 + 1, x0:x1 + 1], None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    off = np.array([x0, y0], float)
    to_px = lambda p: np.round(((np.asarray(p) - off) + 0.5) * scale * 16 - 8).astype(np.int32)  # noqa: E731
    for poly, col in zip(polys, colours):
        cv2.polylines(img, [to_px(poly)], True, col, 2, cv2.LINE_AA, 4)
    for b in range(14):
        style = 1 if b >= 10 else 2  # virtual bones thinner
        cv2.line(img, tuple(to_px(joints[BONE_PARENT[b]])), tuple(to_px(joints[BONE_CHILD[b]])),
                 (0, 0, 0), style, cv2.LINE_AA, 4)
    for p in joints:
        cv2.circle(img, tuple(to_px(p)), 3 * 16, (0, 0, 0), -1, cv2.LINE_AA, 4)
    return img


def figure(render_dir, source_frame=0, frames=(0, 7, 14, 21)):
    """The figure (DM row over CM row) and the IoU table {kind: [(frame, iou), ...]}."""
    table = read_poses_csv(f"{render_dir}/truth.csv")
    rows, ious = [], {}
    for kind in ("deformable", "cardboard"):
        model = build_from_render(render_dir, source_frame, kind)
        colours = PART_COLOURS if kind == "deformable" else [PART_COLOURS[p] for p in BONE_PART]
        tiles, ious[kind] = [], []
        for f in frames:
            mask = read_mask_png(f"{render_dir}/frames/{f:06d}.png")
            state = pack_state(table.angles[f], table.joints[f, 0])
            polys = polygons(model, state[None])[0]
            ious[kind].append((f, iou(rasterize(polys, mask.shape) > 0, mask)))
            tiles.append(tile(mask, polys, model.joints(state[None])[0], colours))
        h = max(t.shape[0] for t in tiles)
        tiles = [cv2.copyMakeBorder(t, 0, h - t.shape[0], 4, 4, cv2.BORDER_CONSTANT, value=(255, 255, 255))
                 for t in tiles]
        rows.append(np.hstack(tiles))
    w = max(r.shape[1] for r in rows)
    rows = [cv2.copyMakeBorder(r, 4, 4, 0, w - r.shape[1], cv2.BORDER_CONSTANT, value=(255, 255, 255))
            for r in rows]
    return np.vstack(rows), ious


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--render", metavar="DIR", help="an existing render folder (pftrack render --parts)")
    p.add_argument("--motion", help="mocap file to render (default: the synthetic walk)")
    p.add_argument("--asf")
    p.add_argument("--source-frame", type=int, default=0, help="frame the models are built from")
    p.add_argument("--frames", type=int, nargs="+", default=[0, 7, 14, 21], help="frames to draw")
    p.add_argument("--out", required=True, help="output PNG")
    a = p.parse_args(argv)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            d = a.render
            if d is None:
                d = tmp
                render_folder(d, a.motion, a.asf, frames=max(max(a.frames), a.source_frame) + 1)
            img, ious = figure(d, a.source_frame, a.frames)
    except PftrackError as e:
        print(f"body_model_figure: error: {e}", file=sys.stderr)
        return 2
    if not cv2.imwrite(a.out, img):
        print(f"body_model_figure: error: cannot write {a.out}", file=sys.stderr)
        return 2
    print(f"wrote {a.out} ({img.shape[1]}x{img.shape[0]}); models built from frame {a.source_frame}")
    for kind, v in ious.items():
        print(f"  IoU {kind:10s}: " + ", ".join(f"frame {f} {x:.3f}" for f, x in v)
              + f"  (mean {np.mean([x for _, x in v]):.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
