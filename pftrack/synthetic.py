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


def _padded_walk(n_frames: int, fps: float, seed: int, height_px: float, pad: int,
                 even: bool) -> tuple[np.ndarray, np.ndarray]:
    """A held-out gait-model walk's rendered masks (F, H, W) 0/1 with a ``pad`` margin, and its joints (F, 15, 2)."""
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
    return masks, seq.joints + pad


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

    masks, joints = _padded_walk(n_frames, fps, seed, height_px, pad, even)
    H, W = masks.shape[1:]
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
    return {"frames": frames, "masks": masks, "joints": joints, "shadows": shadows}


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


# The cluttered scene's figure: shirt and trousers (BGR). Some rectangles take these colours so that
# the figure crosses patches it cannot be told from by colour (issue 14, "Segmentation that survives clutter").
SHIRT_BGR = np.array([60.0, 150.0, 200.0])
TROUSERS_BGR = np.array([110.0, 75.0, 50.0])


def cluttered_scene(n_frames: int = 118, fps: float = 30.0, seed: int = 0, height_px: float = 150.0,
                    pad: int = 24, n_rects: int = 5, drift: float = 0.12, noise: float = 4.0,
                    rtl: bool = True, shadow: bool = False) -> dict:
    """A held-out gait-model walk as a two-tone textured figure in a cluttered, drifting scene.

    The figure (shirt above the hips, trousers below, each with a stripe texture)
    is composited on :func:`textured_background` with ``n_rects`` static coloured
    rectangles along the walker's path (at least one in the trousers' colour across
    the legs' rows, one in the shirt's colour, the others random), sensor noise and
    a slow global illumination drift (a gain from ``1 - drift/2`` to ``1 + drift/2``).

    Parameters
    ----------
    n_frames, fps : length and rate of the walk
    seed : seeds the walk (gait model) and the scene (rectangles, noise)
    height_px : rendered height of the person
    pad : background margin around the render, pixels
    n_rects : number of static rectangles
    drift : total relative change of the illumination over the sequence
    noise : sensor noise sigma, grey levels
    rtl : mirror the scene so the person walks right to left (frames, masks and joints)
    shadow : add a cast shadow on the floor behind the feet (an ellipse of half the figure's width
        and a tenth of its height, the scene darkened to 60 %, moving with the walker)

    Returns
    -------
    dict
        ``frames`` list of (H, W, 3) uint8 BGR images (height and width even, for the mp4v writer),
        ``masks`` (F, H, W) uint8 0/1 true silhouettes, ``joints`` (F, 15, 2) true joints in frame pixels
        (of the frames as returned: mirrored when ``rtl``), ``rects`` list of (x0, y0, x1, y1, bgr),
        ``shadows`` (F, H, W) uint8 0/1 shadow pixels (zeros without ``shadow``).
    """
    masks, joints = _padded_walk(n_frames, fps, seed, height_px, pad, even=True)
    H, W = masks.shape[1:]
    rng = np.random.default_rng([seed, 2])
    bg = textured_background(H, W, rng)
    hip_y = float(np.median(joints[:, 0, 1]))
    foot_y = float(np.percentile(masks.any(axis=2).nonzero()[1], 99))
    head_y = float(joints[:, 2, 1].min())
    rects = []
    for i in range(n_rects):
        # The first two cover the legs' rows in the trousers' colour and the torso's in the shirt's.
        colour = (TROUSERS_BGR if i == 0 else SHIRT_BGR if i == 1
                  else rng.choice([TROUSERS_BGR, SHIRT_BGR, rng.uniform(30, 230, 3)]))
        colour = np.asarray(colour, float) + rng.normal(0, 6, 3)
        rw = int(rng.uniform(0.06, 0.14) * W)
        x0 = int(rng.uniform(pad, W - pad - rw))
        if i == 0:
            y0, y1 = int(hip_y + 0.1 * (foot_y - hip_y)), int(foot_y - 0.2 * (foot_y - hip_y))
        elif i == 1:
            y0, y1 = int(head_y + 0.25 * (hip_y - head_y)), int(hip_y)
        else:
            y0 = int(rng.uniform(0, H * 0.7))
            y1 = min(H, y0 + int(rng.uniform(0.15, 0.35) * H))
        rects.append((x0, y0, x0 + rw, y1, tuple(float(c) for c in colour)))
        bg[y0:y1, x0:x0 + rw] = colour + rng.normal(0, 3, (y1 - y0, rw, 3))
    yy, xx = np.mgrid[0:H, 0:W]
    stripes = 12.0 * np.sin((xx + yy) / 3.0)[..., None]   # the clothes' texture, moving with nothing
    frames, shadows = [], np.zeros_like(masks)
    for k in range(n_frames):
        m = masks[k] > 0
        upper = m & (yy < joints[k, 0, 1])
        cloth = np.where(upper[..., None], SHIRT_BGR, TROUSERS_BGR) + stripes
        f = np.where(m[..., None], cloth, bg)
        if shadow:
            import cv2

            ys, xs = np.nonzero(m)
            half = int(0.25 * height_px)     # behind the walker (it walks toward +x before the mirroring)
            cv2.ellipse(shadows[k], (int(xs.mean()) - half, int(ys.max()) - 3), (half, int(0.05 * height_px)),
                        0, 0, 360, 1, -1)
            shadows[k] &= (~m).astype(np.uint8)
            f[shadows[k] > 0] *= 0.6
        gain = 1.0 + drift * (k / max(1, n_frames - 1) - 0.5)
        f = f * gain + rng.normal(0, noise, f.shape)
        frames.append(np.clip(f, 0, 255).astype(np.uint8))
    if rtl:
        frames = [np.ascontiguousarray(f[:, ::-1]) for f in frames]
        masks = np.ascontiguousarray(masks[:, :, ::-1])
        shadows = np.ascontiguousarray(shadows[:, :, ::-1])
        joints = joints.copy()
        joints[..., 0] = W - 1 - joints[..., 0]
        rects = [(W - x1, y0, W - x0, y1, c) for x0, y0, x1, y1, c in rects]
    return {"frames": frames, "masks": masks, "joints": joints, "rects": rects, "shadows": shadows}
