"""Cluttered-scene benchmark (issue 14): composited videos, then the track's losses and error.

``python -m pftrack.bench.clutter write DIR --seeds 0 1 2`` writes ``DIR/s<seed>/video.mp4``
(:func:`pftrack.synthetic.cluttered_scene`, 118 frames at 30 fps, walking right to left)
and its truth ``truth.npz``; after ``pftrack track DIR/s<seed>/video.mp4 --fps 30 --out OUT``,
``python -m pftrack.bench.clutter score DIR/s<seed> OUT`` prints the fraction of frames
``lost`` or ``reinit`` (and the frames coasted, ``coast``) and the joint angle error with the better
left/right labelling.

For the figures of ``docs/video_tracking.md``: ``aligned DIR`` writes a folder of aligned gait
silhouettes (:func:`pftrack.synthetic.align_silhouettes` of a held-out render), and after
``pftrack track ... --overlay png --save-masks --out OUT``, ``figure OUT --frames 20 50 80 --out
PNG`` puts those frames of ``OUT/overlay/`` above the masks tracked (``OUT/masks/``), cropped
around the walker.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

FPS = 30.0
N_FRAMES = 118


def write_case(d: Path, seed: int, shadow: bool = False) -> None:
    """One composited video and its truth (masks, joints in the video's pixels, shadow pixels)."""
    from ..synthetic import cluttered_scene, write_video

    d.mkdir(parents=True, exist_ok=True)
    sc = cluttered_scene(N_FRAMES, FPS, seed=seed, shadow=shadow)
    write_video(d / "video.mp4", sc["frames"], FPS)
    np.savez_compressed(d / "truth.npz", masks=sc["masks"], joints=sc["joints"], shadows=sc["shadows"])


def score(case_dir: Path, out: Path) -> dict:
    """Fraction of frames lost or reinit, and the error as labelled, with the better labelling and the frames exchanged.

    The truth joints are in the video's own (right-to-left) pixels, as the track's poses are,
    so their angles compare directly (no mirroring here).
    """
    from ..evaluation.metrics import label_errors
    from ..pose import angles_from_joints
    from ..posesio import read_poses_csv

    truth = np.load(case_dir / "truth.npz")
    t = read_poses_csv(out / "poses.csv")
    status = np.array(t.status)
    bad = np.isin(status, ["lost", "reinit"])
    le = label_errors(t.angles[2:], angles_from_joints(truth["joints"])[0][2:])
    return {"frames": int(len(status)), "coast": int((status == "coast").sum()), "lost": int((status == "lost").sum()),
            "reinit": int((status == "reinit").sum()), "lost_or_reinit": float(bad.mean()),
            "jae_deg": le.jae_deg, "best_labelling_deg": le.jae_relabelled_deg,
            "frames_exchanged": le.frames_exchanged}


def segmentation(case_dir: Path, method: str = "median", shadows: bool = True) -> dict:
    """The masks of a case's video against its rendered masks: IoU per frame (min, mean) and the
    fraction of the cast shadow's pixels called foreground (when the case has a shadow)."""
    from ..io import silhouettes as sil
    from ..io.sources import open_source

    truth = np.load(case_dir / "truth.npz")
    src = open_source(case_dir / "video.mp4")
    masks = [m > 0 for m in sil.silhouettes(src, method, shadows=shadows)[1]]
    tm = truth["masks"] > 0
    iou = [float((m & t).sum() / max(1, (m | t).sum())) for m, t in zip(masks, tm)]
    out = {"frames": len(iou), "iou_min": min(iou), "iou_mean": float(np.mean(iou))}
    if "shadows" in truth.files and truth["shadows"].any():
        sh = truth["shadows"] > 0
        out["shadow_foreground"] = float(np.mean([m[s].mean() for m, s in zip(masks, sh) if s.any()]))
    return out


def write_aligned(d: Path, seed: int = 41, shape: str = "f_slim", size: int = 128, n_frames: int = 40,
                  fps: float = 25.0) -> None:
    """A gait-model walk (held-out seed) rendered with ``shape``, aligned as gait datasets ship it:
    ``d/NNNN.png`` masks of ``size`` x ``size``."""
    import cv2

    from ..errors import PftrackError
    from ..gait.model import load_default_gait_model
    from ..gait.sample import sample_walk
    from ..render.renderer import render_sequence
    from ..render.shapes import get_shape, holdout_shape
    from ..synthetic import align_silhouettes

    walk = sample_walk(load_default_gait_model(), n_frames, fps, np.random.default_rng([seed, 1]))
    r = render_sequence(walk, holdout_shape() if shape == "holdout" else get_shape(shape), height_px=200)
    d.mkdir(parents=True, exist_ok=True)
    for k, m in enumerate(align_silhouettes(r.masks, size)):
        if not cv2.imwrite(str(d / f"{k:04d}.png"), m * 255):
            raise PftrackError(f"cannot write {d / f'{k:04d}.png'}")


def figure(out: Path, frames: list[int], path: Path, height: int = 200, skeleton_on_mask: bool = False) -> None:
    """Frames of a track's overlay above the masks it tracked, cropped around the walker, as one PNG.

    ``out`` is the ``--out`` of ``pftrack track --overlay png --save-masks``; the crop is the box of
    the frame's tracked joints with a margin of half the body height, and each tile is scaled to
    ``height`` pixels. With ``skeleton_on_mask`` the top row is the tracked skeleton drawn on the
    mask dimmed (for binary inputs, where the overlay's white outline is drawn on a white silhouette).
    """
    import cv2

    from ..errors import PftrackError
    from ..posesio import read_poses_csv
    from ..fileio import atomic_path
    from ..video.overlay import draw_skeleton

    t = read_poses_csv(out / "poses.csv")
    tiles = []
    for k in frames:
        over = cv2.imread(str(out / "overlay" / f"{k:06d}.png"), cv2.IMREAD_COLOR)
        masks = sorted((out / "masks").glob(f"*{k:06d}*.png")) or sorted((out / "masks").glob("*.png"))[k:k + 1]
        if over is None or not masks:
            raise PftrackError(f"frame {k}: no {out / 'overlay' / f'{k:06d}.png'} or mask in {out / 'masks'} "
                               f"(track with --overlay png --save-masks)")
        mask = cv2.imread(str(masks[0]), cv2.IMREAD_GRAYSCALE)
        j = t.joints[k]
        if skeleton_on_mask and np.isfinite(j).all():
            over = draw_skeleton(cv2.cvtColor((mask > 0).astype(np.uint8) * 110, cv2.COLOR_GRAY2BGR), j)
        H, W = over.shape[:2]
        if np.isfinite(j).all():
            h = float(np.ptp(j[:, 1])) or H
            x0, x1 = int(max(0, j[:, 0].min() - 0.5 * h)), int(min(W, j[:, 0].max() + 0.5 * h))
            y0, y1 = int(max(0, j[:, 1].min() - 0.25 * h)), int(min(H, j[:, 1].max() + 0.25 * h))
        else:
            x0, x1, y0, y1 = 0, W, 0, H
        pair = [over[y0:y1, x0:x1], cv2.cvtColor(mask[y0:y1, x0:x1], cv2.COLOR_GRAY2BGR)]
        scale = height / float(y1 - y0)
        pair = [cv2.resize(p, (max(1, int(round(p.shape[1] * scale))), height),
                           interpolation=cv2.INTER_NEAREST if scale >= 1 else cv2.INTER_AREA) for p in pair]
        tiles.append(np.vstack(pair))
        tiles.append(np.full((2 * height, 4, 3), 255, np.uint8))
    ok, buf = cv2.imencode(".png", np.hstack(tiles[:-1]), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise PftrackError(f"cannot encode {path}")
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.tobytes())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.clutter", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    w = sub.add_parser("write", help="write the composited videos")
    w.add_argument("dir", type=Path)
    w.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    w.add_argument("--shadow", action="store_true", help="add a cast shadow behind the feet")
    al = sub.add_parser("aligned", help="write a folder of aligned gait silhouettes (for the figure)")
    al.add_argument("dir", type=Path)
    al.add_argument("--seed", type=int, default=41)
    al.add_argument("--shape", default="f_slim")
    al.add_argument("--size", type=int, default=128)
    g = sub.add_parser("masks", help="segment a case's video and compare with its rendered masks")
    g.add_argument("case", type=Path, help="DIR/s<seed>")
    g.add_argument("--method", default="median", choices=["median", "mog2", "knn"])
    g.add_argument("--no-shadows", action="store_true", help="median: without the shadow cue")
    f = sub.add_parser("figure", help="overlay frames above their masks, one PNG")
    f.add_argument("out", type=Path, help="the --out of pftrack track --overlay png --save-masks")
    f.add_argument("--frames", type=int, nargs="+", required=True)
    f.add_argument("--png", type=Path, required=True)
    f.add_argument("--height", type=int, default=200)
    f.add_argument("--skeleton-on-mask", action="store_true",
                   help="top row: the skeleton on the dimmed mask (binary inputs)")
    s = sub.add_parser("score", help="score one track against its video's truth")
    s.add_argument("case", type=Path, help="DIR/s<seed>")
    s.add_argument("out", type=Path, help="the --out of pftrack track")
    s.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    from ..errors import PftrackError

    try:
        return _run(a)
    except PftrackError as e:
        print(f"pftrack.bench.clutter: {e}", file=sys.stderr)
        return 2


def _run(a) -> int:
    if a.cmd == "write":
        for seed in a.seeds:
            write_case(a.dir / f"s{seed}", seed, a.shadow)
            print(a.dir / f"s{seed}" / "video.mp4")
        return 0
    if a.cmd == "aligned":
        write_aligned(a.dir, a.seed, a.shape, a.size)
        print(a.dir)
        return 0
    if a.cmd == "masks":
        r = segmentation(a.case, a.method, not a.no_shadows)
        print(f"{a.case.name} {a.method}: IoU min {r['iou_min']:.3f} mean {r['iou_mean']:.3f}"
              + (f", shadow called foreground {r['shadow_foreground']:.2f}" if "shadow_foreground" in r else ""))
        return 0
    if a.cmd == "figure":
        figure(a.out, a.frames, a.png, a.height, a.skeleton_on_mask)
        print(a.png)
        return 0
    r = score(a.case, a.out)
    print(json.dumps(r) if a.json else
          f"{a.case.name}: {r['lost']} lost, {r['reinit']} reinit of {r['frames']} frames "
          f"({100 * r['lost_or_reinit']:.1f} %), {r['coast']} coast; "
          f"joint angle error {r['jae_deg']:.2f} deg as labelled, "
          f"{r['best_labelling_deg']:.2f} deg with the better labelling, "
          f"{100 * r['frames_exchanged']:.0f} % of frames exchanged")
    return 0


if __name__ == "__main__":
    sys.exit(main())
