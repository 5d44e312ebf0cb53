"""Sampling walks from the gait model as camera-frame 3D skeletons.

A sample draws a speed, a style (one fitted trial's principal-component
scores and cadence offset, blurred by a kernel), a start phase, evaluates every channel's Fourier series along the phase, adds smooth
per-frame noise, runs the 2D forward kinematics and lifts the side-view pose
to 3D: the sagittal coordinates come from the 2D joints, the lateral one is
the model's hip or shoulder half-width (right side Z > 0, towards the camera).
"""

from __future__ import annotations

import numpy as np

from ..errors import PftrackError
from ..motion3d import RENDER_JOINTS, RENDER_PARENTS, SEGMENT_CHILD, Motion3D, rebuild
from ..pose import JOINT_INDEX, forward_kinematics
from .model import CHANNELS, GaitModel

_C = {c: i for i, c in enumerate(CHANNELS)}
_EXTRA = (("l_toe", "l_ankle", "l_foot"), ("r_toe", "r_ankle", "r_foot"),
          ("l_hand", "l_wrist", "l_hand"), ("r_hand", "r_wrist", "r_hand"))
# Speeds further than this outside the fitted range would extrapolate the
# linear speed dependence too far to trust.
_SPEED_MARGIN = 0.3


def _lateral_offsets(model: GaitModel) -> np.ndarray:
    """(19,) Z of every render joint relative to the root."""
    z = np.zeros(len(RENDER_JOINTS))
    for i, name in enumerate(RENDER_JOINTS):
        side = 1.0 if name.startswith("r_") else -1.0 if name.startswith("l_") else 0.0
        arm = any(p in name for p in ("shoulder", "elbow", "wrist", "hand"))
        z[i] = side * (model.shoulder_half_width if arm else model.hip_half_width)
    return z


def _ar1_noise(rng: np.random.Generator, n_frames: int, std: np.ndarray, rho: float) -> np.ndarray:
    """(F, C) stationary AR(1) noise with per-channel std ``std``."""
    e = rng.standard_normal((n_frames, len(std)))
    out = np.empty_like(e)
    out[0] = e[0]
    g = np.sqrt(1.0 - rho * rho)
    for t in range(1, n_frames):
        out[t] = rho * out[t - 1] + g * e[t]
    return out * std


def lift_to_3d(model: GaitModel, channels: np.ndarray, root_xy: np.ndarray) -> np.ndarray:
    """Camera-frame 3D positions from channel values.

    Parameters
    ----------
    model : GaitModel
        Supplies segment lengths, 2D bone lengths and half-widths.
    channels : (F, C) array
        Channel values (``CHANNELS``); only the 18 angles are used here.
    root_xy : (F, 2) array
        Root X (forward) and Y (up) in metres.

    Returns
    -------
    (F, 19, 3) positions. Every segment has exactly its model length: the
    in-plane direction is the 2D bone's, the lateral step between joints is
    fixed, and the in-plane part takes the rest of the length.
    """
    F = len(channels)
    j2 = forward_kinematics(channels[:, :14], np.zeros((F, 2)), model.bone_lengths_2d)
    pts = np.empty((F, len(RENDER_JOINTS), 2))
    pts[:, :len(j2[0])] = j2
    for child, parent, ch in _EXTRA:
        a = np.deg2rad(channels[:, _C[ch]])
        pts[:, RENDER_JOINTS.index(child)] = (pts[:, JOINT_INDEX[parent]]
                                             + np.stack([np.sin(a), np.cos(a)], axis=1))
    pts[..., 1] *= -1.0  # image y down -> camera Y up
    z = _lateral_offsets(model)
    parents = RENDER_PARENTS[SEGMENT_CHILD]
    d2 = pts[:, SEGMENT_CHILD] - pts[:, parents]
    n2 = np.linalg.norm(d2, axis=-1, keepdims=True)
    # A vanishing in-plane step (a joint straight behind another) has no
    # direction; any will do since its in-plane length is then ~0 too.
    u = np.where(n2 > 1e-9, d2 / np.maximum(n2, 1e-12), np.array([0.0, -1.0]))
    dz = np.broadcast_to(z[SEGMENT_CHILD] - z[parents], (F, len(SEGMENT_CHILD)))
    L = model.segment_lengths
    m = np.sqrt(np.maximum(L ** 2 - dz ** 2, 0.0))
    vec = np.concatenate([u * m[..., None], dz[..., None]], axis=-1)
    dirs = vec / np.linalg.norm(vec, axis=-1, keepdims=True)
    root = np.concatenate([root_xy, np.zeros((F, 1))], axis=1)
    return rebuild(root, dirs, L)


def _trial_name(model: GaitModel, i: int) -> str:
    names = model.meta.get("trials", [])
    return str(names[i]) if i < len(names) else str(i)


def sample_walk(model: GaitModel, n_frames: int, fps: float, rng: np.random.Generator,
                speed: float | None = None) -> Motion3D:
    """Sample a walk from the gait model.

    Parameters
    ----------
    model : GaitModel
        E.g. :func:`pftrack.gait.model.load_default_gait_model`.
    n_frames : int
        Number of frames (>= 1).
    fps : float
        Frame rate.
    rng : numpy.random.Generator
        The only source of randomness: the same seed gives the same walk.
    speed : float, optional
        Walking speed in m/s; drawn from the model's speed distribution when
        omitted. Must lie within 0.3 m/s of the fitted speed range.

    Returns
    -------
    Motion3D
        Camera frame (X forward, Y up, Z towards the camera = subject's
        right), root starting at X = 0 and walking toward +x, lowest foot point
        of the walk at Y = 0. ``meta`` holds the drawn speed, cadence, start
        phase, PC scores and the trial whose style was drawn.
    """
    if int(n_frames) < 1:
        raise PftrackError(f"n_frames must be at least 1, got {n_frames}")
    if not fps > 0:
        raise PftrackError(f"fps must be positive, got {fps}")
    if not isinstance(rng, np.random.Generator):
        raise PftrackError("rng must be a numpy.random.Generator (numpy.random.default_rng(seed))")
    n_frames = int(n_frames)
    lo, hi = model.speed_range
    if speed is None:
        speed = float(np.clip(rng.normal(model.speed_mean, model.speed_std), lo, hi))
    else:
        speed = float(speed)
        if not (lo - _SPEED_MARGIN <= speed <= hi + _SPEED_MARGIN):
            raise PftrackError(f"speed {speed:.2f} m/s is outside what the gait model was fitted "
                               f"to ({lo:.2f}-{hi:.2f} m/s, +-{_SPEED_MARGIN} allowed)")
    # Style: a fitted trial's PC scores and cadence offset, blurred by the kernel.
    i = int(rng.integers(len(model.trial_scores)))
    z = model.trial_scores[i] + model.bandwidth * rng.standard_normal(model.n_components)
    cadence = (model.cadence(speed) + model.cadence_residuals[i]
               + model.bandwidth * model.cadence_std * float(rng.standard_normal()))
    cadence = float(np.clip(cadence, *model.cadence_range))
    phase0 = float(rng.random())

    t = np.arange(n_frames) / fps
    phase = phase0 + cadence * t
    values = model.evaluate(phase, speed, z)
    rho = float(np.exp(-1.0 / (fps * model.noise_tau_s))) if model.noise_tau_s > 0 else 0.0
    values = values + _ar1_noise(rng, n_frames, model.noise_std, rho)

    root_x = speed * t + values[:, _C["root_surge_cm"]] / 100.0
    root_x -= root_x[0]
    root_y = values[:, _C["root_height_cm"]] / 100.0
    pos = lift_to_3d(model, values, np.stack([root_x, root_y], axis=1))
    feet = [RENDER_JOINTS.index(n) for n in ("l_ankle", "r_ankle", "l_toe", "r_toe")]
    pos[..., 1] -= pos[:, feet, 1].min()
    meta = {"source": "gait_model", "frame": "side_camera", "speed_mps": speed,
            "cadence_hz": cadence, "phase0": phase0, "pc_scores": [float(v) for v in z],
            "style_of": _trial_name(model, i)}
    return Motion3D(positions=pos, fps=float(fps), name="gait_sample", meta=meta)
