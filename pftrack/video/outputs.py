"""The outputs stage: ``poses.csv``, ``poses.json``, ``angles.png``, the gait report, overlays, masks.

``run.json`` is written last, by :func:`pftrack.video.pipeline.track_input`: an input
whose ``run.json`` exists is complete.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable, Iterable, Iterator

import numpy as np

from ..fileio import atomic_path
from ..pose import BONES, JOINTS
from ..posesio import PoseTable, write_poses_csv
from ..progress import DISABLED, Progress
from .overlay import write_overlays, write_png

# Fields of run.json that poses.json repeats under "meta".
POSES_JSON_META = ("inputs", "silhouettes", "direction", "mirrored", "mirror_convention", "fps", "seed",
                   "settings", "body")


def plot_angles(path: Path, table: PoseTable) -> None:
    """``angles.png``: the ten joint angles over time (torso, head and arms above, legs below)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for b in range(10):
        axes[0 if b < 2 or b >= 6 else 1].plot(table.time_s, table.angles[:, b], label=BONES[b])
    axes[0].set_title("torso, head and arms")
    axes[1].set_title("legs")
    for ax in axes:
        ax.set_ylabel("angle (deg)")
        ax.legend(fontsize=7, ncol=4)
        ax.grid(alpha=0.3)
    axes[1].set_xlabel("time (s)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=80)
    plt.close(fig)


def _poses_json_frames(table):
    """The ``frames`` entries of ``poses.json``, one at a time."""
    def num(v):
        return None if not np.isfinite(v) else round(float(v), 4)

    for k in range(len(table)):
        yield {
            "frame": int(table.frame[k]), "time_s": num(table.time_s[k]),
            "status": table.status[k] if table.status else None,
            "energy": num(table.energy[k]) if table.energy is not None else None,
            "angles_deg": {b: num(table.angles[k, i]) for i, b in enumerate(BONES)},
            "joints": {j: [num(table.joints[k, i, 0]), num(table.joints[k, i, 1])] for i, j in enumerate(JOINTS)},
            "spread": ([num(v) for v in table.spread[k]] if table.spread is not None else None),
        }


def write_poses_json(path: Path, table: PoseTable, meta: dict) -> None:
    """Write ``poses.json`` ({"pftrack_poses": 1, "meta": ..., "frames": [...]}) atomically, a frame per line.

    Streamed frame by frame: building the whole document first cost about 14 kB of memory per frame.
    """
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write('{"pftrack_poses": 1,\n "meta": ' + json.dumps(meta) + ',\n "frames": [')
        for k, fr in enumerate(_poses_json_frames(table)):
            f.write(("\n  " if k == 0 else ",\n  ") + json.dumps(fr))
        f.write("\n ]}\n")


def saving_masks(masks: Iterable[np.ndarray], folder: Path) -> Iterator[np.ndarray]:
    """The masks unchanged, each written to ``folder/NNNNNN.png`` (0/255) as it passes."""
    for t, m in enumerate(masks):
        write_png(Path(folder) / f"{t:06d}.png", m * 255)
        yield m


def write_outputs(out_dir: Path, name: str, table: PoseTable, run: dict, source, opts,
                  contours: Callable[[int], np.ndarray] | None = None, progress: Progress | None = None,
                  warn: Callable | None = None) -> None:
    """Write every output of a tracked input but ``run.json``; list them in ``run["outputs"]``.

    Parameters
    ----------
    out_dir : the input's output folder
    name : the input's name (in warnings and bars)
    table : the track in input pixels
    run : the ``run.json`` content so far (``fps``, ``outputs`` and the :data:`POSES_JSON_META` fields)
    source : the input's frames (drawn under the overlays)
    opts : TrackOptions (``overlay``, ``save_masks``)
    contours : frame index -> the posed model's outlines in input pixels, for the overlays
    progress, warn : bars; warnings (a failed gait analysis is one, the poses are kept)
    """
    progress = progress or DISABLED
    outputs = run["outputs"]
    fps = run["fps"]
    write_poses_csv(out_dir / "poses.csv", table)
    write_poses_json(out_dir / "poses.json", table, {k: run[k] for k in POSES_JSON_META})
    plot_angles(out_dir / "angles.png", table)
    try:  # the gait report beside the poses; its failure must not lose them
        from ..analysis.files import analyse_and_write
        from ..analysis.report import GAIT_FILES

        analyse_and_write(table, fps, run, out_dir / "poses.csv", out_dir)
        outputs[3:3] = GAIT_FILES
    except Exception as e:  # noqa: BLE001 - any failure of the analysis is only a warning here
        if warn:
            warn(f"warning: {name}: no gait analysis written ({e})")
    if opts.overlay != "none":
        write_overlays(out_dir, source, table.joints, opts.overlay, fps, contours,
                       progress.bar(f"{name}: overlay", len(table)))
        outputs.insert(3, "overlay/" if opts.overlay == "png" else "overlay.mp4")
    if opts.save_masks:
        outputs.insert(3, "masks/")
