"""A 3D walking skeleton: the common currency of mocap readers, side view, gait model and renderer.

Every source of motion (ASF/AMC, BVH, the embedded gait model) is turned into
a :class:`Motion3D`: positions of the 19 *render joints* per frame, in metres.
In world coordinates Y is up. After :func:`pftrack.sideview.to_camera`, the
coordinates are the side camera's: X along the walking direction, Y up, Z
towards the camera (the subject's right side is the near side, Z > 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .errors import PftrackError
from .pose import JOINTS

RENDER_JOINTS: tuple[str, ...] = JOINTS + ("l_toe", "r_toe", "l_hand", "r_hand")
RENDER_JOINT_INDEX = {n: i for i, n in enumerate(RENDER_JOINTS)}
_PARENT_NAMES = {
    "root": None, "neck": "root", "head_top": "neck",
    "l_hip": "root", "l_knee": "l_hip", "l_ankle": "l_knee", "l_toe": "l_ankle",
    "r_hip": "root", "r_knee": "r_hip", "r_ankle": "r_knee", "r_toe": "r_ankle",
    "l_shoulder": "neck", "l_elbow": "l_shoulder", "l_wrist": "l_elbow", "l_hand": "l_wrist",
    "r_shoulder": "neck", "r_elbow": "r_shoulder", "r_wrist": "r_elbow", "r_hand": "r_wrist",
}
RENDER_PARENTS = np.array([-1 if _PARENT_NAMES[n] is None else RENDER_JOINT_INDEX[_PARENT_NAMES[n]]
                           for n in RENDER_JOINTS], dtype=np.int64)


def _topological_order() -> np.ndarray:
    order: list[int] = []
    pending = list(range(len(RENDER_JOINTS)))
    while pending:
        for i in list(pending):
            p = RENDER_PARENTS[i]
            if p < 0 or p in order:
                order.append(i)
                pending.remove(i)
    return np.array(order, dtype=np.int64)


RENDER_TOPO_ORDER = _topological_order()
# Segment k joins RENDER_PARENTS[SEGMENT_CHILD[k]] to SEGMENT_CHILD[k].
SEGMENT_CHILD = np.array([i for i in range(len(RENDER_JOINTS)) if RENDER_PARENTS[i] >= 0],
                         dtype=np.int64)
SEGMENTS: tuple[str, ...] = tuple(RENDER_JOINTS[i] for i in SEGMENT_CHILD)  # named by child joint


@dataclass
class Motion3D:
    """Positions of the 19 render joints over time.

    Attributes
    ----------
    positions : (F, 19, 3) float array
        Metres; world frame (Y up) or the side camera's frame.
    fps : float
        Frame rate.
    name : str
        Trial or sample name (e.g. ``07_01``).
    meta : dict
        Free-form provenance (source files, units, walking direction).
    """

    positions: np.ndarray
    fps: float
    name: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.positions = np.asarray(self.positions, dtype=float)
        if self.positions.ndim != 3 or self.positions.shape[1:] != (len(RENDER_JOINTS), 3):
            raise PftrackError(f"Motion3D positions must have shape (F, {len(RENDER_JOINTS)}, 3), "
                               f"got {self.positions.shape}")
        if not self.fps > 0:
            raise PftrackError(f"frame rate must be positive, got {self.fps}")

    @property
    def n_frames(self) -> int:
        return len(self.positions)

    def joint(self, name: str) -> np.ndarray:
        """(F, 3) trajectory of one render joint."""
        return self.positions[:, RENDER_JOINT_INDEX[name]]


def segment_vectors(positions: np.ndarray) -> np.ndarray:
    """(F, 18, 3) vectors parent -> child of every segment."""
    return positions[:, SEGMENT_CHILD] - positions[:, RENDER_PARENTS[SEGMENT_CHILD]]


def segment_lengths(motion: Motion3D) -> np.ndarray:
    """(F, 18) segment lengths per frame."""
    return np.linalg.norm(segment_vectors(motion.positions), axis=-1)


def rebuild(root: np.ndarray, directions: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Positions from root trajectory, unit segment directions and segment lengths.

    Parameters
    ----------
    root : (F, 3)
    directions : (F, 18, 3) unit vectors, ``SEGMENTS`` order
    lengths : (18,) or (F, 18)

    Returns
    -------
    (F, 19, 3) positions.
    """
    F = len(root)
    lengths = np.broadcast_to(np.asarray(lengths, float), (F, len(SEGMENTS)))
    pos = np.empty((F, len(RENDER_JOINTS), 3))
    seg_of_child = {int(c): k for k, c in enumerate(SEGMENT_CHILD)}
    for j in RENDER_TOPO_ORDER:
        p = RENDER_PARENTS[j]
        if p < 0:
            pos[:, j] = root
        else:
            k = seg_of_child[int(j)]
            pos[:, j] = pos[:, p] + directions[:, k] * lengths[:, k, None]
    return pos


def rescale_segments(motion: Motion3D, scales) -> Motion3D:
    """Scale each segment's length, keeping its direction and the root trajectory.

    Parameters
    ----------
    motion : Motion3D
    scales : (18,) array_like
        Length factor per segment in ``SEGMENTS`` order.

    Returns
    -------
    Motion3D
        A new motion whose root height is moved so that the lowest point of the
        motion's first frames keeps its height above the floor (the feet stay on
        the ground when the legs get longer or shorter).
    """
    vec = segment_vectors(motion.positions)
    lengths = np.linalg.norm(vec, axis=-1)
    dirs = vec / np.maximum(lengths[..., None], 1e-12)
    new = rebuild(motion.positions[:, 0], dirs, lengths * np.asarray(scales, float))
    floor_old = motion.positions[..., 1].min()
    floor_new = new[..., 1].min()
    new[..., 1] += floor_old - floor_new
    return replace(motion, positions=new, meta=dict(motion.meta))


def _slerp(u0: np.ndarray, u1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Spherical interpolation of unit vectors (…,3) with weight w (…,1)."""
    dot = np.clip(np.sum(u0 * u1, axis=-1, keepdims=True), -1.0, 1.0)
    om = np.arccos(dot)
    so = np.sin(om)
    small = so < 1e-8
    a = np.where(small, 1.0 - w, np.sin((1.0 - w) * om) / np.where(small, 1.0, so))
    b = np.where(small, w, np.sin(w * om) / np.where(small, 1.0, so))
    out = a * u0 + b * u1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def resample(motion: Motion3D, fps: float) -> Motion3D:
    """Resample a motion to another frame rate.

    The root is interpolated linearly; each segment direction on the sphere
    (slerp), the 3D counterpart of interpolating angles on the circle; segment
    lengths are held at their median, so no bone shrinks between samples.

    Parameters
    ----------
    motion : Motion3D
    fps : float
        Target frame rate; the new frames cover the same time span
        ``[0, (F-1)/motion.fps]``.
    """
    if not fps > 0:
        raise PftrackError(f"target frame rate must be positive, got {fps}")
    if abs(fps - motion.fps) < 1e-9:
        return replace(motion, positions=motion.positions.copy(), meta=dict(motion.meta))
    F = motion.n_frames
    duration = (F - 1) / motion.fps
    n_new = int(np.floor(duration * fps + 1e-9)) + 1
    t_new = np.arange(n_new) / fps
    s = t_new * motion.fps
    i0 = np.clip(np.floor(s).astype(int), 0, F - 1)
    i1 = np.minimum(i0 + 1, F - 1)
    w = (s - i0)[:, None]
    vec = segment_vectors(motion.positions)
    lengths = np.median(np.linalg.norm(vec, axis=-1), axis=0)
    dirs = vec / np.maximum(np.linalg.norm(vec, axis=-1, keepdims=True), 1e-12)
    root = motion.positions[i0, 0] * (1 - w) + motion.positions[i1, 0] * w
    d = _slerp(dirs[i0], dirs[i1], w[:, :, None])
    meta = dict(motion.meta, resampled_from_fps=motion.fps)
    return Motion3D(rebuild(root, d, lengths), fps=float(fps), name=motion.name, meta=meta)
