"""Rendered validation sequences held in memory: silhouettes, true states and the body models."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..motion3d import Motion3D, resample
from ..pose import pack_state, angles_from_joints


@dataclass
class RenderedSequence:
    """A motion rendered with one body shape, with everything a tracker and its evaluation need.

    Attributes
    ----------
    name : str, ``motion/shape``
    motion, shape : names
    fps : float
    masks : (F, H, W) uint8 silhouettes
    truth : (F, 16) true states [x, v, p] in frame pixels
    joints : (F, 15, 2) true joints
    bodies : dict kind -> body model built from frame ``body_frame``
    body_frame : int
    """

    name: str
    motion: str
    shape: str
    fps: float
    masks: np.ndarray
    truth: np.ndarray
    joints: np.ndarray
    bodies: dict = field(default_factory=dict)
    body_frame: int = 0

    def __len__(self) -> int:
        return len(self.masks)


def render_validation_sequence(motion_cam: Motion3D, shape, fps: float, height_px: float = 200.0,
                               kinds=("deformable",), body_frame: int = 0,
                               n_frames: int | None = None) -> RenderedSequence:
    """Render a (camera-frame) motion with ``shape`` at ``fps`` and build its body models.

    The body models come from frame ``body_frame`` of the same render, as the
    paper builds its model from one silhouette of the tracked person.
    """
    from ..body.build import build_from_part_masks
    from ..render.renderer import render_sequence

    m = resample(motion_cam, fps)
    if n_frames is not None:
        m = Motion3D(m.positions[:n_frames], fps=m.fps, name=m.name, meta=m.meta)
    r = render_sequence(m, shape, height_px=height_px, parts=True)
    joints = r.joints2d[:, :15]
    angles, _, root = angles_from_joints(joints)
    k = int(body_frame)
    bodies = {kind: build_from_part_masks({p: r.part_masks[p][k] for p in r.part_masks}, joints[k],
                                          kind=kind, source={"type": "render", "motion": m.name,
                                                             "shape": shape.name, "frame": k})
              for kind in kinds}
    return RenderedSequence(name=f"{m.name}/{shape.name}", motion=m.name, shape=shape.name, fps=fps,
                            masks=r.masks, truth=pack_state(angles, root), joints=joints,
                            bodies=bodies, body_frame=k)
