"""Cluttered-scene benchmark (issue 14): composited videos, then the track's losses and error.

``python -m pftrack.bench.clutter write DIR --seeds 0 1 2`` writes ``DIR/s<seed>/video.mp4``
(:func:`pftrack.synthetic.cluttered_scene`, 118 frames at 30 fps, walking right to left)
and its truth ``truth.npz``; after ``pftrack track DIR/s<seed>/video.mp4 --fps 30 --out OUT``,
``python -m pftrack.bench.clutter score DIR/s<seed> OUT`` prints the fraction of frames
``lost`` or ``reinit`` and the joint angle error with the better left/right labelling.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

FPS = 30.0
N_FRAMES = 118


def write_case(d: Path, seed: int) -> None:
    """One composited video and its truth (masks, joints in the video's pixels)."""
    from ..synthetic import cluttered_scene, write_video

    d.mkdir(parents=True, exist_ok=True)
    sc = cluttered_scene(N_FRAMES, FPS, seed=seed)
    write_video(d / "video.mp4", sc["frames"], FPS)
    np.savez_compressed(d / "truth.npz", masks=sc["masks"], joints=sc["joints"])


def score(case_dir: Path, out: Path) -> dict:
    """Fraction of frames lost or reinit, and the error as labelled and with the better labelling.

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
    return {"frames": int(len(status)), "lost": int((status == "lost").sum()),
            "reinit": int((status == "reinit").sum()), "lost_or_reinit": float(bad.mean()),
            "jae_deg": le.jae_deg, "best_labelling_deg": le.jae_relabelled_deg}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.clutter", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    w = sub.add_parser("write", help="write the composited videos")
    w.add_argument("dir", type=Path)
    w.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    s = sub.add_parser("score", help="score one track against its video's truth")
    s.add_argument("case", type=Path, help="DIR/s<seed>")
    s.add_argument("out", type=Path, help="the --out of pftrack track")
    s.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.cmd == "write":
        for seed in a.seeds:
            write_case(a.dir / f"s{seed}", seed)
            print(a.dir / f"s{seed}" / "video.mp4")
        return 0
    r = score(a.case, a.out)
    print(json.dumps(r) if a.json else
          f"{a.case.name}: {r['lost']} lost, {r['reinit']} reinit of {r['frames']} frames "
          f"({100 * r['lost_or_reinit']:.1f} %); joint angle error {r['jae_deg']:.2f} deg as labelled, "
          f"{r['best_labelling_deg']:.2f} deg with the better labelling")
    return 0


if __name__ == "__main__":
    sys.exit(main())
