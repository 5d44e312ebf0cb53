"""Side view: an orthographic camera perpendicular to each trial's walking direction.

CMU trials do not walk along a world axis, so the walking direction is
estimated per trial from the root's trajectory on the floor. The camera looks
at the subject's right side with its image x axis along the walking direction
and y down. Placing the camera on the right of the estimated direction is a
rotation about the vertical, so a trial walking "the other way" in the world
simply gets the camera on its other side: every database motion walks toward
+x and shows its right side, with no left/right relabelling.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .angles import interp_circular_deg
from .errors import PftrackError
from .motion3d import RENDER_JOINT_INDEX, Motion3D
from .pose import JOINTS, N_BONES, angles_from_joints, forward_kinematics

_UP = np.array([0.0, 1.0, 0.0])
_STRIDE_S = 1.1  # typical walking stride period (two steps), seconds
_POSE_JOINTS = np.array([RENDER_JOINT_INDEX[j] for j in JOINTS])
_FOOT_JOINTS = np.array([RENDER_JOINT_INDEX[j] for j in ("l_ankle", "r_ankle", "l_toe", "r_toe")])


def walking_direction(motion: Motion3D) -> np.ndarray:
    """Unit horizontal walking direction of a world-frame motion (Y up).

    The principal axis (total least squares) of the root's floor trajectory,
    signed by the net displacement. The trajectory is first averaged over a
    sliding window of one stride (about 1.1 s) so that the lateral sway of the
    steps, cut off mid-cycle at the ends of a trial, does not tilt the axis.

    Raises
    ------
    PftrackError
        If the root moves less than 0.2 m over the trial: no direction to see.
    """
    xz = motion.joint("root")[:, [0, 2]]
    disp = xz[-1] - xz[0]
    if np.linalg.norm(disp) < 0.2:
        raise PftrackError(f"{motion.name or 'motion'}: the root moves only "
                           f"{np.linalg.norm(disp):.2f} m; cannot estimate a walking direction")
    win = int(round(_STRIDE_S * motion.fps))
    if len(xz) >= 2 * win > 2:
        kernel = np.ones(win) / win
        xz = np.stack([np.convolve(xz[:, k], kernel, mode="valid") for k in range(2)], axis=1)
    c = xz - xz.mean(axis=0)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    d = vt[0]
    if d @ disp < 0:
        d = -d
    return np.array([d[0], 0.0, d[1]]) / np.linalg.norm(d)


def to_camera(motion: Motion3D, direction: np.ndarray | None = None) -> Motion3D:
    """Express a world-frame motion in the side camera's frame.

    Camera axes: X along the walking direction, Y up, Z = X × Y towards the
    camera, which is the subject's right (the near side). The first frame's
    root is at X = Z = 0 and the floor (lowest foot point of the trial) at Y = 0.

    Parameters
    ----------
    motion : Motion3D
        World frame, Y up, metres.
    direction : (3,) array, optional
        Walking direction; estimated with :func:`walking_direction` if omitted.
    """
    d = walking_direction(motion) if direction is None else np.asarray(direction, float)
    right = np.cross(d, _UP)  # forward x up = the subject's right
    R = np.stack([d, _UP, right])  # rows: camera axes in world coordinates
    p = motion.positions @ R.T
    p[..., 0] -= p[0, 0, 0]
    p[..., 2] -= p[0, 0, 2]
    p[..., 1] -= p[:, _FOOT_JOINTS, 1].min()
    meta = dict(motion.meta, walking_direction_world=[float(v) for v in d], frame="side_camera")
    return replace(motion, positions=p, meta=meta)


@dataclass
class SideMotion:
    """A side-view 2D motion: the 14 bone angles and the root per frame.

    Attributes
    ----------
    angles : (F, 14) float array
        Bone angles in degrees (``pftrack.pose.BONES`` order).
    root : (F, 2) float array
        Root position, metres, x forward, y DOWN (image-like), floor at y = 0.
    lengths : (14,) float array
        Bone lengths in metres (median over frames).
    fps : float
    name : str
    meta : dict
    """

    angles: np.ndarray
    root: np.ndarray
    lengths: np.ndarray
    fps: float
    name: str = ""
    meta: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return len(self.angles)

    def joints(self) -> np.ndarray:
        """(F, 15, 2) joint positions in metres (y down) by 2D forward kinematics."""
        return forward_kinematics(self.angles, self.root, self.lengths)


def side_motion(motion_cam: Motion3D) -> SideMotion:
    """Project a camera-frame motion to the 2D pose model (orthographic, drop Z)."""
    j = motion_cam.positions[:, _POSE_JOINTS][..., :2] * np.array([1.0, -1.0])
    angles, lengths, root = angles_from_joints(j)
    return SideMotion(angles=angles, root=root, lengths=np.median(lengths, axis=0),
                      fps=motion_cam.fps, name=motion_cam.name, meta=dict(motion_cam.meta))


def resample_side(motion: SideMotion, fps: float) -> SideMotion:
    """Resample a side-view motion to ``fps``; angles are interpolated on the circle.

    The new frames cover the same time span ``[0, (F-1)/fps_old]``.
    """
    if not fps > 0:
        raise PftrackError(f"target frame rate must be positive, got {fps}")
    t = np.arange(motion.n_frames) / motion.fps
    n_new = int(np.floor(t[-1] * fps + 1e-9)) + 1
    t_new = np.arange(n_new) / fps
    angles = interp_circular_deg(t_new, t, motion.angles)
    root = np.stack([np.interp(t_new, t, motion.root[:, k]) for k in range(2)], axis=1)
    return SideMotion(angles=angles, root=root, lengths=motion.lengths.copy(), fps=float(fps),
                      name=motion.name, meta=dict(motion.meta, resampled_from_fps=motion.fps))


def walking_speed(motion: SideMotion) -> float:
    """Mean forward root speed in metres per second."""
    if motion.n_frames < 2:
        return float("nan")
    return float((motion.root[-1, 0] - motion.root[0, 0]) * motion.fps / (motion.n_frames - 1))


__all__ = ["walking_direction", "to_camera", "SideMotion", "side_motion", "resample_side",
           "walking_speed", "N_BONES"]
