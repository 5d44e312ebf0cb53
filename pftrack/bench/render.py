"""Renderer benchmark: ``python -m pftrack.bench.render [--frames N] [--height PX]``."""

from __future__ import annotations

import argparse
import sys
import time

from ..render.renderer import render_crops
from ..render.shapes import default_shapes
from ..synthetic import synthetic_walk


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.render",
                                 description="Time render_crops over the 15 presets.")
    ap.add_argument("--frames", type=int, default=2000, help="frames per shape")
    ap.add_argument("--height", type=float, default=100.0, help="height_px")
    a = ap.parse_args(argv)
    motion = synthetic_walk(a.frames)
    shapes = default_shapes()
    for sh in shapes[:1]:  # warm-up (imports, caches)
        for _ in render_crops(synthetic_walk(10), sh, a.height):
            pass
    t0 = time.perf_counter()
    n = 0
    for sh in shapes:
        for _ in render_crops(motion, sh, a.height):
            n += 1
    dt = time.perf_counter() - t0
    print(f"render_crops: {n} frames, {len(shapes)} shapes, height_px={a.height:g}: "
          f"{1e3 * dt / n:.3f} ms/frame, {dt:.2f} s total")
    return 0


if __name__ == "__main__":
    sys.exit(main())
