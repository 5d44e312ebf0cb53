"""Peak memory of ``pftrack track`` on long inputs: frames are streamed, not all held.

``python -m pftrack.bench.memory [--frames 1000 10000] [--input folder|video] [--overlay none|png|mp4]
[--save-masks] [--particles 40] [--layers 2] [--workdir DIR] [--json]``

A rendered walk (gait-model walk, held-out body shape, ``--height`` px tall), cropped to a
window that follows the walker (so it walks in place and can be looped), is written once
as N binary mask frames: a frames folder of PNGs or an MP4 video. Each N is tracked by
``python -m pftrack track`` in a child process (the command's own code path, with a small
database of 3 sampled walks x 2 shapes and the first two true poses as ``--init``), and the
child's peak resident set size is read from ``os.wait4`` (``ru_maxrss``). Memory bounded by
the frame count would show as a per-frame growth near the size of a mask (``width x height``
bytes) or more; the per-frame results themselves (16-value states, joints, ``poses.json``)
grow by a few kB per frame.

The search settings only change the per-frame work, not what is held: cheap ones
(``--particles 40 --layers 2``) and one numba thread (``--threads``) keep the run short
and light on a shared machine. The loop restarts the walk every
``--loop`` frames; the pose jump there may be marked ``lost``/``reinit`` (irrelevant here).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from ..errors import PftrackError

FPS = 15.0


def make_loop(n_frames: int = 60, height_px: float = 100.0, fps: float = FPS, seed: int = 5):
    """(masks (L, H, W) uint8 0/1, joints (L, 15, 2)) of a walk rendered in place (window on the root)."""
    from ..evaluation.sequences import render_validation_sequence
    from ..gait.model import load_default_gait_model
    from ..gait.sample import sample_walk
    from ..render.shapes import holdout_shape

    walk = sample_walk(load_default_gait_model(), n_frames, fps, np.random.default_rng([seed, 3]))
    seq = render_validation_sequence(walk, holdout_shape(), fps, height_px=height_px, kinds=())
    masks = (seq.masks > 0).astype(np.uint8)
    root_x = np.round(seq.joints[:, 0, 0]).astype(int)
    lo = hi = 0
    for m, rx in zip(masks, root_x):
        cols = np.flatnonzero(m.any(axis=0))
        lo, hi = min(lo, cols[0] - rx), max(hi, cols[-1] - rx)
    pad = 6
    width = hi - lo + 1 + 2 * pad
    width += width % 2                                     # even sizes for the MP4 encoder
    height = masks.shape[1] + (masks.shape[1] % 2)
    out = np.zeros((len(masks), height, width), np.uint8)
    joints = seq.joints[:, :15].copy()
    for k, (m, rx) in enumerate(zip(masks, root_x)):
        x0 = rx + lo - pad                                 # window start in the render
        src = m[:, max(0, x0):x0 + width]
        dst0 = max(0, -x0)
        out[k, :m.shape[0], dst0:dst0 + src.shape[1]] = src[:, :width - dst0]
        joints[k, :, 0] -= x0
    return out, joints


def write_input(path: Path, loop: np.ndarray, n: int, kind: str) -> Path:
    """N frames of the looped walk as a frames folder (PNG) or an MP4 video, written once."""
    if kind == "folder":
        path.mkdir(parents=True)
        encoded = [cv2.imencode(".png", m * 255)[1].tobytes() for m in loop]
        for t in range(n):
            (path / f"{t:06d}.png").write_bytes(encoded[t % len(loop)])
        return path
    h, w = loop.shape[1:]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), FPS, (w, h))
    frames = [cv2.cvtColor(m * 255, cv2.COLOR_GRAY2BGR) for m in loop]
    for t in range(n):
        vw.write(frames[t % len(loop)])
    vw.release()
    return path


def parent_floor() -> int:
    """This process's own peak RSS in bytes: a child's ``ru_maxrss`` is never below it.

    Linux carries the peak of the address space a process replaces at ``exec`` into its
    ``ru_maxrss``; a child started by ``vfork`` + ``exec`` (Python's ``subprocess``) replaces
    the parent's, so a measured peak at or below this floor is the parent's, not the child's.
    """
    scale = 1 if sys.platform == "darwin" else 1024
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * scale


def peak_rss_of(cmd: list[str], log: Path, env: dict | None = None) -> tuple[int, float, int]:
    """(peak RSS in bytes, wall seconds, exit code) of a child process (``os.wait4``'s ``ru_maxrss``)."""
    t0 = time.perf_counter()
    with open(log, "wb") as f:
        proc = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, env=env)
        _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    # ru_maxrss is in kilobytes on Linux (bytes on macOS).
    scale = 1 if sys.platform == "darwin" else 1024
    return int(usage.ru_maxrss) * scale, time.perf_counter() - t0, proc.returncode


def run_memory_benchmark(frames=(1000, 10000), kind: str = "folder", overlay: str = "none",
                         save_masks: bool = False, particles: int = 40, layers: int = 2,
                         loop: int = 60, height_px: float = 100.0, workdir: str | None = None,
                         threads: int = 1, say=print) -> dict:
    """Track each of ``frames`` frames of the looped walk in a child ``pftrack track``; peak RSS per run."""
    from ..database import build_database
    from ..pose import JOINTS
    from ..render.shapes import default_shapes
    from ..sources import default_motions

    if kind not in ("folder", "video"):
        raise PftrackError(f"--input {kind}: choose folder or video")
    work = Path(workdir) if workdir else Path(tempfile.mkdtemp(prefix="pftrack_mem_"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        masks, joints = make_loop(loop, height_px)
        db_path = work / "db.npz"
        build_database(default_motions(3, 3.0, FPS, seed=0), default_shapes()[:2], fps=FPS).save(db_path)
        labels = work / "labels.json"
        labels.write_text(json.dumps({"frames": [{"joints": {n: [float(x), float(y)] for n, (x, y)
                                                              in zip(JOINTS, joints[k])}} for k in range(2)]}))
        runs = []
        for n in frames:
            inp = write_input(work / (f"frames_{n}" if kind == "folder" else f"walk_{n}.mp4"), masks, n, kind)
            out = work / f"out_{n}"
            cmd = [sys.executable, "-m", "pftrack", "--quiet", "track", str(inp), "--out", str(out),
                   "--db", str(db_path), "--init", str(labels), "--fps", str(FPS),
                   "--particles", str(particles), "--layers", str(layers), "--overlay", overlay]
            if save_masks:
                cmd.append("--save-masks")
            env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
            floor = parent_floor()
            rss, secs, code = peak_rss_of(cmd, work / f"log_{n}.txt", env)
            if code != 0:
                raise PftrackError(f"pftrack track failed on {n} frames (exit {code}): "
                                   f"{(work / f'log_{n}.txt').read_text()[-400:]}")
            run = json.loads((out / "run.json").read_text())
            if rss <= floor:
                say(f"warning: the peak RSS of {n} frames is this process's own ({floor / 2 ** 20:.1f} MiB): "
                    "the child's peak is at most that")
            runs.append({"frames": n, "peak_rss_mib": round(rss / 2 ** 20, 1),
                         "parent_floor_mib": round(floor / 2 ** 20, 1), "seconds": round(secs, 1),
                         "s_per_frame": round(secs / n, 4), "frames_per_status": run.get("frames_per_status")})
            say(f"{n} frames: peak RSS {rss / 2 ** 20:.1f} MiB, {secs:.0f} s ({secs / n:.3f} s per frame), "
                f"status {run.get('frames_per_status')}")
            if kind == "folder":
                shutil.rmtree(inp)
            else:
                inp.unlink()
            for sub in ("masks", "overlay"):
                shutil.rmtree(out / sub, ignore_errors=True)
        h, w = masks.shape[1:]
        result = {"input": kind, "frame_size": [int(w), int(h)], "mask_bytes": int(w * h),
                  "overlay": overlay, "save_masks": save_masks, "particles": particles, "layers": layers,
                  "numba_threads": threads,
                  "loop_frames": loop, "runs": runs}
        if len(runs) >= 2:
            a, b = runs[0], runs[-1]
            per = (b["peak_rss_mib"] - a["peak_rss_mib"]) * 2 ** 20 / max(1, b["frames"] - a["frames"])
            result["growth_bytes_per_frame"] = round(per, 1)
            say(f"growth {per:.0f} bytes per frame between {a['frames']} and {b['frames']} frames "
                f"(one {w}x{h} mask is {w * h} bytes)")
        return result
    finally:
        if not workdir:
            shutil.rmtree(work, ignore_errors=True)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.memory", description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, nargs="+", default=[1000, 10000], metavar="N",
                    help="frame counts to track (default 1000 10000)")
    ap.add_argument("--input", choices=("folder", "video"), default="folder",
                    help="a frames folder of PNG masks (default) or an MP4 video")
    ap.add_argument("--overlay", choices=("none", "png", "mp4"), default="none", help="pftrack track --overlay")
    ap.add_argument("--save-masks", action="store_true", help="pftrack track --save-masks")
    ap.add_argument("--particles", type=int, default=40)
    ap.add_argument("--layers", type=int, default=2)
    ap.add_argument("--loop", type=int, default=60, help="frames of the rendered walk that is looped")
    ap.add_argument("--height", type=float, default=100.0, help="walker height in pixels (default 100)")
    ap.add_argument("--threads", type=int, default=1,
                    help="NUMBA_NUM_THREADS of the child (default 1: memory does not depend on it)")
    ap.add_argument("--workdir", help="keep the inputs and outputs here (default: a temporary folder)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    a = ap.parse_args(argv)
    say = (lambda m: print(m, file=sys.stderr)) if a.json else print
    r = run_memory_benchmark(a.frames, a.input, a.overlay, a.save_masks, a.particles, a.layers, a.loop,
                             a.height, a.workdir, a.threads, say=say)
    if a.json:
        print(json.dumps(r, indent=2))
    return r


if __name__ == "__main__":
    try:
        main()
    except PftrackError as e:
        print(f"pftrack.bench.memory: error: {e}", file=sys.stderr)
        sys.exit(2)
