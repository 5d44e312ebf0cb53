"""A small hand-made walking-like Motion3D in world coordinates, for tests that need no mocap."""

import numpy as np

from pftrack.motion3d import RENDER_JOINT_INDEX as J, Motion3D


def synthetic_walk(n=120, fps=60.0, heading_deg=0.0, speed=1.3, cadence=0.9):
    """A crude planar walker: legs and arms swing sinusoidally, root advances at ``speed``.

    ``heading_deg`` rotates the walking direction about the vertical (world Y up);
    cadence is in gait cycles per second.
    """
    t = np.arange(n) / fps
    ph = 2 * np.pi * cadence * t
    P = np.zeros((n, 19, 3))
    # Local frame: x forward, y up, z = subject's right.
    root = np.stack([speed * t, 0.95 + 0.02 * np.cos(2 * ph), 0.02 * np.sin(ph)], 1)
    P[:, J["root"]] = root
    P[:, J["neck"]] = root + [0.03, 0.5, 0]
    P[:, J["head_top"]] = P[:, J["neck"]] + [0.02, 0.25, 0]
    for side, s, off in (("l", -1, 0.0), ("r", 1, np.pi)):
        hip = root + [0, -0.05, 0.1 * s]
        th = 0.45 * np.sin(ph + off)
        kn = 0.5 * np.clip(np.sin(ph + off + 1.2), 0, None)
        knee = hip + 0.45 * np.stack([np.sin(th), -np.cos(th), 0 * th], 1)
        sh = th - kn
        ankle = knee + 0.43 * np.stack([np.sin(sh), -np.cos(sh), 0 * sh], 1)
        P[:, J[f"{side}_hip"]] = hip
        P[:, J[f"{side}_knee"]] = knee
        P[:, J[f"{side}_ankle"]] = ankle
        P[:, J[f"{side}_toe"]] = ankle + [0.18, -0.05, 0]
        shoulder = P[:, J["neck"]] + [0, -0.05, 0.18 * s]
        arm = -0.3 * np.sin(ph + off)
        elbow = shoulder + 0.3 * np.stack([np.sin(arm), -np.cos(arm), 0 * arm], 1)
        fa = arm + 0.3
        wrist = elbow + 0.27 * np.stack([np.sin(fa), -np.cos(fa), 0 * fa], 1)
        P[:, J[f"{side}_shoulder"]] = shoulder
        P[:, J[f"{side}_elbow"]] = elbow
        P[:, J[f"{side}_wrist"]] = wrist
        P[:, J[f"{side}_hand"]] = wrist + 0.08 * np.stack([np.sin(fa), -np.cos(fa), 0 * fa], 1)
    # Local -> world: forward f, up Y, right = f x up.
    h = np.deg2rad(heading_deg)
    f = np.array([np.cos(h), 0.0, np.sin(h)])
    right = np.cross(f, [0.0, 1.0, 0.0])
    R = np.stack([f, [0.0, 1.0, 0.0], right], axis=1)  # columns: local axes in world
    world = P @ R.T + np.array([2.0, 0.0, -1.0])
    return Motion3D(world, fps=fps, name="synthetic")
