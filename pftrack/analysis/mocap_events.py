"""Reference gait events from 3D mocap: heel and toe height and speed against the floor.

The render skeleton (:mod:`pftrack.motion3d`) has an ankle and a toe per foot; the ankle stands
for the heel. In the side camera's frame (:func:`pftrack.sideview.to_camera`, Y up) a foot point
is *on the floor* while it is within :data:`HEIGHT_TOL_M` of its own low height over the
surrounding second (a running 10th percentile, so a sloping floor, a drifting skeleton or a marker
glitch does not matter)
and slower than :data:`SPEED_TOL_M_S`. Heel strike is the first frame of a run of heel contact,
toe off the first frame after a run of toe contact (the last before the next heel strike).
Runs at the very start or end of the trial (already on, or still on, the floor) mark no event.
"""

from __future__ import annotations

import numpy as np

from ..motion3d import Motion3D
from .angles import SIDE_PREFIX
from .events import SIDES

HEIGHT_TOL_M = 0.025
FLOOR_PERCENTILE = 10  # the floor under a point: a low percentile of its height, robust to marker glitches
SPEED_TOL_M_S = 1.0
FLOOR_WINDOW_S = 1.2
MIN_GAP_S = 0.15  # a shorter lift inside a contact is a wobble of the marker, not a step
MIN_CONTACT_S = 0.1  # a shorter contact is a graze


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.diff(np.r_[0, mask.astype(int), 0])
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def contact(point: np.ndarray, fps: float) -> np.ndarray:
    """(F,) bool: the point (F, 3), camera frame with Y up, is on the floor."""
    from scipy.ndimage import percentile_filter

    h = point[:, 1]
    floor = percentile_filter(h, FLOOR_PERCENTILE, size=max(3, int(round(FLOOR_WINDOW_S * fps))), mode="nearest")
    speed = np.linalg.norm(np.gradient(point, axis=0), axis=1) * fps
    on = (h < floor + HEIGHT_TOL_M) & (speed < SPEED_TOL_M_S)
    return _clean(on, int(round(MIN_GAP_S * fps)), int(round(MIN_CONTACT_S * fps)))


def _clean(mask: np.ndarray, gap: int, min_run: int) -> np.ndarray:
    """Fill holes of at most ``gap`` frames between contact runs, then drop runs shorter than ``min_run``."""
    m = mask.copy()
    starts, ends = _runs(m)
    for e, s in zip(ends[:-1], starts[1:]):
        if s - e <= gap:
            m[e:s] = True
    starts, ends = _runs(m)
    for s, e in zip(starts, ends):
        if e - s < min_run:
            m[s:e] = False
    return m


def mocap_events(motion_cam: Motion3D) -> list[dict]:
    """Heel strikes and toe offs of both feet, as ``{side, kind, time_s}`` sorted by time.

    Parameters
    ----------
    motion_cam : Motion3D
        A walk in the side camera's frame (Y up).
    """
    fps = motion_cam.fps
    n = motion_cam.n_frames
    out = []
    for side in SIDES:
        p = SIDE_PREFIX[side]
        on, _ = _runs(contact(motion_cam.joint(f"{p}_ankle"), fps))
        _, off = _runs(contact(motion_cam.joint(f"{p}_toe"), fps))
        on = on[on > 0]
        off = off[off < n]
        # The foot leaves the floor for its swing at the last toe off before its next heel strike.
        off = [t for k, t in enumerate(off) if not (k + 1 < len(off) and not ((on > t) & (on < off[k + 1])).any())]
        out += [{"side": side, "kind": "heel_strike", "time_s": i / fps} for i in on]
        out += [{"side": side, "kind": "toe_off", "time_s": i / fps} for i in off]
    out.sort(key=lambda e: e["time_s"])
    return out


def mocap_flexion(motion_cam: Motion3D, side: str) -> dict[str, np.ndarray]:
    """3D knee flexion and sagittal hip flexion (degrees) of one side per frame.

    Knee flexion is 180 degrees minus the 3D angle at the knee between hip and ankle. Hip flexion
    is the angle, in the sagittal plane (camera X-Y), from the trunk's downward line (neck to root)
    to the thigh, positive forward.
    """
    p = SIDE_PREFIX[side]
    hip, knee, ankle = (motion_cam.joint(f"{p}_{j}") for j in ("hip", "knee", "ankle"))
    th, sh = knee - hip, ankle - knee
    cos = np.sum(th * sh, axis=1) / (np.linalg.norm(th, axis=1) * np.linalg.norm(sh, axis=1))
    knee_flex = np.rad2deg(np.arccos(np.clip(cos, -1.0, 1.0)))
    trunk_down = motion_cam.joint("root") - motion_cam.joint("neck")
    a_thigh = np.arctan2(th[:, 0], -th[:, 1])
    a_trunk = np.arctan2(trunk_down[:, 0], -trunk_down[:, 1])
    hip_flex = np.rad2deg(np.angle(np.exp(1j * (a_thigh - a_trunk))))
    return {"knee_flexion_deg": knee_flex, "hip_flexion_deg": hip_flex}
