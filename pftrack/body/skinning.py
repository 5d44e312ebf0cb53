"""Skeleton subspace deformation (linear blend skinning) of the deformable model's contours.

A contour vertex ``v`` of a part with bones 1 and 2 (middle joint ``j1``) is
bound at the source pose by its coordinates in both bones' frames,
``l_b = ((v - o_b)·e_b, (v - o_b)·n_b)`` (``o_b`` the bone's parent joint,
``e_b`` its unit direction, ``n_b`` = ``e_b`` turned by +90 degrees), and a
weight ``w`` of bone 2. Posed, ``v' = (1 - w) (o'_1 + L e'_1 + ...) + w (o'_2 + ...)``.

The weight blends smoothly across the middle joint::

    d = (v - j1) · a,       a = unit(e_1 + e_2)   (the joint's bisector axis)
    w = smoothstep((d + h) / (2 h)),  smoothstep(t) = 3 t^2 - 2 t^3 on [0, 1]

with ``h`` half the band, the band being ``band_factor`` times the part's
width across the middle joint: vertices farther than ``h`` from the joint's
bisector line follow one bone rigidly, those inside are blended, so the limb
bends without a gap at the joint.
"""

from __future__ import annotations

import numpy as np

from ..pose import BONE_CHILD, BONE_PARENT, BONE_REST_SIGN, FK_ORDER, N_DOF, forward_kinematics, unpack_state

#: Default band of the blend, in widths of the part across its middle joint.
DEFAULT_BAND = 1.5


def as_states(states) -> np.ndarray:
    """Validate (P, 16) states (a single (16,) state becomes (1, 16))."""
    s = np.asarray(states, dtype=float)
    if s.ndim == 1:
        s = s[None]
    if s.ndim != 2 or s.shape[1] != N_DOF:
        raise ValueError(f"states must be an array (P, {N_DOF}) (14 angles in degrees, root x, y), "
                         f"got shape {np.shape(states)}")
    return s


def bone_frames(angles_deg) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions ``e`` and normals ``n`` (..., 14, 2) of the bones at the given angles.

    Taken from the angles, not from joint differences, so that a zero-length
    (virtual) bone still has a frame.
    """
    a = np.deg2rad(np.asarray(angles_deg, dtype=float))
    e = np.stack([np.sin(a), np.cos(a) * BONE_REST_SIGN], axis=-1)
    n = np.stack([-e[..., 1], e[..., 0]], axis=-1)
    return e, n


def pose_joints(lengths, states) -> np.ndarray:
    """(P, 15, 2) joints of a model with bone ``lengths`` at (P, 16) ``states``."""
    angles, root = unpack_state(as_states(states))
    return forward_kinematics(angles, root, lengths)


def smoothstep(t) -> np.ndarray:
    """``3 t^2 - 2 t^3`` on t clipped to [0, 1]: C1 blend from 0 to 1."""
    t = np.clip(np.asarray(t, dtype=float), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def joint_axis(e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """The bisector axis ``unit(e1 + e2)`` of a middle joint (``e1`` if the chain folds back)."""
    s = e1 + e2
    n = np.linalg.norm(s)
    return s / n if n > 1e-6 else e1


def binding_weights(vertices, joint, axis, band: float) -> np.ndarray:
    """Weights (K,) of the second bone: smoothstep of the signed distance along ``axis``
    from ``joint`` over a band of width ``band`` centred on the joint."""
    d = (np.asarray(vertices, float) - joint) @ axis
    h = max(float(band) / 2.0, 1e-6)
    return smoothstep((d + h) / (2.0 * h))


def local_coords(vertices, origin, e, n) -> np.ndarray:
    """(K, 2) (along, perpendicular) coordinates of vertices in the frame (origin, e, n)."""
    r = np.asarray(vertices, float) - origin
    return np.stack([r @ e, r @ n], axis=-1)


def pose_deformable(model, states) -> np.ndarray:
    """Part contours of a deformable model at many poses, vectorised.

    Parameters
    ----------
    model : pftrack.body.model.DeformableModel
    states : (P, 16) array_like
        14 angles (degrees) and root (x, y), model pixels.

    Returns
    -------
    numpy.ndarray
        (P, 5, K, 2) closed contours (x, y), ``PARTS`` order.
    """
    from .model import PART_BONE_INDEX

    s = as_states(states)
    angles, root = unpack_state(s)
    joints = forward_kinematics(angles, root, model.lengths)  # (P, 15, 2)
    e, n = bone_frames(angles)                                 # (P, 14, 2)
    b = PART_BONE_INDEX                                        # (5, 2)
    o = joints[:, BONE_PARENT[b]]                              # (P, 5, 2, 2): part, bone, xy
    E, N = e[:, b], n[:, b]
    w = np.stack([1.0 - model.weights, model.weights], axis=-1)  # (5, K, 2)
    # v = sum_j w_j (o_j + a_j e_j + p_j n_j) over the part's two bones j: one batched
    # matmul of the per-vertex coefficients (5, K, 6) with the per-pose frames (P, 5, 6, 2).
    coef = np.concatenate([w, w * model.local[..., 0], w * model.local[..., 1]], axis=-1)
    frames = np.concatenate([o, E, N], axis=-2)
    return coef[None] @ frames


def pose_roi(model, states, offset=(0.0, 0.0), scale: float = 1.0,
             out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Posed polygons of either body model mapped to ``scale * (x - offset)``, on the numba kernels.

    The fast path of :class:`pftrack.body.score.PoseScorer`: the same vertices
    as ``Roi(offset, scale, ...).to_roi(model.pose(states))`` to a few ulps
    (:mod:`pftrack.body._posing`), with no temporaries.

    Parameters
    ----------
    model : DeformableModel or CardboardModel
    states : (P, 16) or (16,) array_like
        14 angles (degrees) and root (x, y), model pixels.
    offset : (float, float)
        Model point that maps to (0, 0).
    scale : float
        Output pixels per model pixel.
    out : numpy.ndarray, optional
        C-contiguous float64 array of shape (P, M, K, 2) to write into
        (M, K = 5, model.K for the deformable model, 10, 4 for the cardboard one).

    Returns
    -------
    polys : numpy.ndarray
        (P, M, K, 2) polygons (``out`` when given).
    finite : numpy.ndarray
        (P,) bool, False for a state with a non-finite value (its vertices are all NaN).
    """
    from . import _posing
    from .model import PART_BONE_INDEX, DeformableModel

    s = np.ascontiguousarray(as_states(states))
    deformable = isinstance(model, DeformableModel)
    if deformable:
        m, k = model.weights.shape
    else:
        m, k = model.trapezoids.shape[:2]
    shape = (len(s), m, k, 2)
    if out is None:
        out = np.empty(shape, np.float64)
    elif (out.shape != shape or out.dtype != np.float64 or not out.flags.c_contiguous
          or not out.flags.writeable):
        raise ValueError(f"out must be a writeable C-contiguous float64 array of shape {shape}, "
                         f"got {out.dtype} {out.shape}")
    finite = np.empty(len(s), np.uint8)
    if len(s) == 0:
        return out, finite.astype(bool)
    ox, oy = (float(v) for v in offset)
    lengths = np.ascontiguousarray(model.lengths, np.float64)
    if deformable:
        _posing._pose_deformable_kernel(
            s, lengths, np.ascontiguousarray(model.weights, np.float64),
            np.ascontiguousarray(model.local, np.float64), PART_BONE_INDEX, BONE_PARENT, BONE_CHILD,
            BONE_REST_SIGN, FK_ORDER, ox, oy, float(scale), out, finite)
    else:
        _posing._pose_cardboard_kernel(
            s, lengths, np.ascontiguousarray(model.trapezoids, np.float64), BONE_PARENT, BONE_CHILD,
            BONE_REST_SIGN, FK_ORDER, ox, oy, float(scale), out, finite)
    return out, finite.view(bool)
