"""Synthetic motions for tests and benchmarks that need no mocap data."""

from __future__ import annotations

import numpy as np

from .motion3d import RENDER_JOINT_INDEX as J, RENDER_JOINTS, Motion3D


def synthetic_walk(n_frames: int = 60, fps: float = 30.0, speed: float = 1.3,
                   cycle_s: float = 1.1, phase: float = 0.0, sway_m: float = 0.02,
                   heading_deg: float | None = None) -> Motion3D:
    """A crude analytic walk: sagittal-plane limbs, right side at +Z, walking +X.

    For tests and benchmarks that need no mocap. In the side camera's frame by
    default; with ``heading_deg`` it is placed in a world frame (Y up) walking
    along that heading, away from the origin, so that the side view has
    something to estimate.

    Parameters
    ----------
    n_frames, fps : int, float
    speed : float
        Metres per second along +X.
    cycle_s : float
        Gait cycle duration (two steps), seconds.
    phase : float
        Phase at frame 0, radians.
    sway_m : float
        Amplitude of the root's lateral sway (one period per gait cycle).
    heading_deg : float, optional
        Walking direction in a world frame, degrees about the vertical from world +X.
    """
    t = np.arange(n_frames) / fps
    ph = 2 * np.pi * t / cycle_s + phase
    p = np.zeros((n_frames, len(RENDER_JOINTS), 3))

    def put(name, v):
        p[:, J[name]] = v

    def sag(angle_deg, length, down=True):
        a = np.deg2rad(angle_deg)
        sign = -1.0 if down else 1.0
        return np.stack([length * np.sin(a), sign * length * np.cos(a), np.zeros_like(a)], -1)

    root = np.stack([speed * t, 0.97 + 0.02 * np.cos(2 * ph), sway_m * np.sin(ph)], -1)
    put("root", root)
    put("neck", root + sag(np.full_like(t, 4.0), 0.49, down=False))
    put("head_top", p[:, J["neck"]] + sag(np.full_like(t, 6.0), 0.29, down=False))
    for side, z, off in (("r", 1.0, 0.0), ("l", -1.0, np.pi)):
        q = ph + off
        thigh = 5.0 + 22.0 * np.sin(q)
        knee = 6.0 + 30.0 * np.clip(np.sin(q + 2.6), 0.0, None) ** 2
        hip = root + np.array([0.0, -0.05, 0.075 * z])
        put(f"{side}_hip", hip)
        put(f"{side}_knee", hip + sag(thigh, 0.43))
        put(f"{side}_ankle", p[:, J[f"{side}_knee"]] + sag(thigh - knee, 0.43))
        foot = 80.0 + 0.6 * (thigh - knee)  # degrees from straight down
        put(f"{side}_toe", p[:, J[f"{side}_ankle"]] + sag(foot, 0.16))
        sho = p[:, J["neck"]] + np.array([0.0, -0.03, 0.17 * z])
        arm = -18.0 * np.sin(q)
        put(f"{side}_shoulder", sho)
        put(f"{side}_elbow", sho + sag(arm, 0.32))
        put(f"{side}_wrist", p[:, J[f"{side}_elbow"]] + sag(arm + 15.0, 0.255))
        put(f"{side}_hand", p[:, J[f"{side}_wrist"]] + sag(arm + 15.0, 0.085))
    if heading_deg is not None:
        h = np.deg2rad(heading_deg)
        f = np.array([np.cos(h), 0.0, np.sin(h)])
        right = np.cross(f, [0.0, 1.0, 0.0])
        axes = np.stack([f, [0.0, 1.0, 0.0], right], axis=1)  # columns: camera axes in world
        p = p @ axes.T + np.array([2.0, 0.0, -1.0])
    return Motion3D(p, fps=fps, name="synthetic_walk", meta={"source": "synthetic_walk"})


def textured_background(height: int, width: int, rng: np.random.Generator) -> np.ndarray:
    """(H, W, 3) float BGR background with a periodic texture and noise (something for a subtractor to learn)."""
    yy, xx = np.mgrid[0:height, 0:width]
    base = 120 + 35 * np.sin(xx / 6.0) * np.cos(yy / 9.0) + rng.normal(0, 8, (height, width))
    return np.clip(np.dstack([base, base * 0.9 + 20, base * 0.8 + 30]), 0, 255)


def walking_scene(n_frames: int, fps: float, seed: int = 11, height_px: float = 150.0, pad: int = 24,
                  shadow: bool = False, even: bool = False) -> dict:
    """A held-out gait-model walk composited on a textured, slightly noisy background.

    The test videos of the video pipeline: the person (one noisy colour) over
    :func:`textured_background`, optionally with a darker elliptic cast shadow in
    front of the feet.

    Parameters
    ----------
    n_frames, fps : length and rate of the walk
    seed : seed of the walk (gait model) sample; the background uses a fixed seed
    height_px : rendered height of the person
    pad : background margin around the render, pixels
    shadow : add the cast shadow
    even : round the frame size up to even numbers (what the mp4v writer wants)

    Returns
    -------
    dict
        ``frames`` list of (H, W, 3) uint8 BGR images, ``masks`` (F, H, W) uint8 0/1 true silhouettes,
        ``joints`` (F, 15, 2) true joints in frame pixels, ``shadows`` (F, H, W) uint8 shadow pixels.
    """
    import cv2

    from .evaluation.sequences import render_validation_sequence
    from .gait.model import load_default_gait_model
    from .gait.sample import sample_walk
    from .render.shapes import holdout_shape

    walk = sample_walk(load_default_gait_model(), n_frames, fps, np.random.default_rng([seed, 1]))
    seq = render_validation_sequence(walk, holdout_shape(), fps, height_px=height_px, kinds=())
    h, w = seq.masks.shape[1:]
    H, W = h + 2 * pad, w + 2 * pad
    if even:
        H, W = H + H % 2, W + W % 2
    masks = np.zeros((n_frames, H, W), np.uint8)
    masks[:, pad:pad + h, pad:pad + w] = seq.masks > 0
    rng = np.random.default_rng(3)
    bg = textured_background(H, W, rng)
    person = np.array([40.0, 70.0, 190.0])
    frames, shadows = [], np.zeros_like(masks)
    for k in range(n_frames):
        f = np.where(masks[k][..., None] > 0, person + rng.normal(0, 10, (H, W, 3)), bg)
        if shadow:
            ys, xs = np.nonzero(masks[k])
            cv2.ellipse(shadows[k], (int(xs.mean()) + 30, int(ys.max()) - 3), (30, 6), 0, 0, 360, 1, -1)
            shadows[k] &= masks[k] == 0
            f[shadows[k] > 0] *= 0.6
        frames.append(np.clip(f + rng.normal(0, 3, f.shape), 0, 255).astype(np.uint8))
    return {"frames": frames, "masks": masks, "joints": seq.joints + pad, "shadows": shadows}


def write_video(path, frames, fps: float) -> None:
    """Write BGR frames as an MP4 (mp4v) with OpenCV."""
    import cv2

    h, w = frames[0].shape[:2]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    try:
        for f in frames:
            vw.write(f)
    finally:
        vw.release()


def align_silhouettes(masks, size: int) -> np.ndarray:
    """Masks as gait-recognition datasets ship them (OpenGait's pretreatment of CASIA-B, OU-MVLP, GREW).

    Each mask is cropped to its rows, resized to ``size`` pixels high (aspect kept,
    area interpolation, thresholded at half), and placed in a ``size`` x ``size`` frame
    with its column centroid on the frame's centre column: the person touches the top
    and bottom and never moves across the frame.

    Parameters
    ----------
    masks : (F, H, W) array_like
        Binary silhouettes (non-zero: person); each must show the person.
    size : int
        Output height and width, pixels (64 and 128 in the datasets).

    Returns
    -------
    (F, size, size) uint8 0/1
    """
    import cv2

    out = np.zeros((len(masks), size, size), np.uint8)
    for k, mask in enumerate(masks):
        m = np.asarray(mask) > 0
        rows = np.flatnonzero(m.any(axis=1))
        crop = m[rows[0]:rows[-1] + 1].astype(np.uint8) * 255
        width = max(1, int(round(crop.shape[1] * size / crop.shape[0])))
        r = cv2.resize(crop, (width, size), interpolation=cv2.INTER_AREA) > 127
        shift = int(round((size - 1) / 2 - np.nonzero(r)[1].mean()))
        cols = np.arange(width) + shift
        keep = (cols >= 0) & (cols < size)
        out[k][:, cols[keep]] = r[:, keep]
    return out
