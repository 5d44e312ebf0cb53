"""Silhouettes of a volumetric body on a 3D skeleton, seen by a fixed side camera.

The body (:func:`body_primitives`) is built on the 19 render joints of a
:class:`~pftrack.motion3d.Motion3D` in the side camera's frame (X walking
direction, Y up, Z towards the camera): tapered capsules for neck, limbs,
hands and feet, an ellipsoid for the head, the convex hull of a chest and a
pelvis ellipsoid for the trunk, and convex hulls for a coat or a skirt. Each
is projected orthographically along Z (:mod:`pftrack.render.primitives`) and
filled with ``cv2.fillConvexPoly``.
Image pixels: x right, y down, pixel centres at integer coordinates;
``x_px = X s + ox``, ``y_px = -Y s + oy`` with ``s = px_per_m``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import cv2
import numpy as np

from ..errors import PftrackError
from ..motion3d import RENDER_JOINT_INDEX as J, Motion3D
from ..pose import PARTS
from . import primitives as prim
from .shapes import BodyShape, apply_shape

_TORSO, _L_LEG, _R_LEG, _L_ARM, _R_ARM = range(5)
_HEM_HALF_THICKNESS = 0.02  # metres; a garment hem is a flat horizontal ellipsoid
_CHUNK = 512  # frames whose polygons are built at once (bounds memory)


@dataclass
class Body:
    """The body's primitives over a motion, in metres (camera frame)."""

    cap_c1: np.ndarray      # (F, Nc, 3)
    cap_c2: np.ndarray      # (F, Nc, 3)
    cap_r: np.ndarray       # (Nc, 2) radii at c1, c2
    cap_part: np.ndarray    # (Nc,) index into PARTS
    ell_c: np.ndarray       # (F, Ne, 3); index 0 is the head
    ell_m: np.ndarray       # (F, Ne, 3, 3) shape matrices R diag(a²) Rᵀ
    ell_part: np.ndarray    # (Ne,)
    garments: list          # convex hulls (trunk, coat, skirt):
    #                         [(part, disc_c (F,K,3), disc_r (K,), ell_c (F,L,3), ell_m (F,L,3,3))]

    def slice(self, sl: slice) -> "Body":
        return Body(self.cap_c1[sl], self.cap_c2[sl], self.cap_r, self.cap_part,
                    self.ell_c[sl], self.ell_m[sl], self.ell_part,
                    [(p, dc[sl], dr, ec[sl], em[sl]) for p, dc, dr, ec, em in self.garments])


@dataclass
class RenderResult:
    """Rendered frames and the truth that goes with them.

    Attributes
    ----------
    masks : (F, H, W) uint8
        Silhouettes, 0 or 255.
    joints2d : (F, 19, 2) float
        Render joints in pixels (x right, y down), ``RENDER_JOINTS`` order;
        the first 15 are ``pftrack.pose.JOINTS``.
    px_per_m : float
        ``height_px / stature_m``.
    image_size : (W, H)
    offset : (ox, oy)
        ``x_px = X px_per_m + ox``, ``y_px = -Y px_per_m + oy``.
    stature_m : float
        Median over frames of the head's top above the floor, metres.
    floor_m : float
        Y of the lowest point of any foot or leg primitive over the trial.
    motion : Motion3D
        The motion actually rendered (retargeted to the shape when ``rescale``).
    shape : BodyShape
    part_masks : dict or None
        Part name (``pftrack.pose.PARTS``) -> (F, H, W) uint8, each part's full
        unoccluded extent; their union is ``masks``.
    """

    masks: np.ndarray
    joints2d: np.ndarray
    px_per_m: float
    image_size: tuple[int, int]
    offset: tuple[float, float]
    stature_m: float
    floor_m: float
    motion: Motion3D
    shape: BodyShape
    part_masks: dict[str, np.ndarray] | None = None


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    fb = np.broadcast_to(fallback, v.shape)
    return np.where(n > 1e-9, v / np.maximum(n, 1e-12), fb)


def _frame(up: np.ndarray, lateral: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations with columns (forward, lateral, up); forward = up x lateral,
    which is +X for an upright body whose right side (lateral = left -> right) is +Z."""
    u = _unit(up, np.array([0.0, 1.0, 0.0]))
    lat = lateral - np.sum(lateral * u, -1, keepdims=True) * u
    lat = _unit(lat, np.array([0.0, 0.0, 1.0]))
    fwd = np.cross(u, lat)
    return np.stack([fwd, lat, u], axis=-1)


def _shape_matrix(rot: np.ndarray, axes) -> np.ndarray:
    a2 = np.asarray(axes, float) ** 2
    return np.einsum("fik,k,fjk->fij", rot, a2, rot)


def _leg_point(p: np.ndarray, side: str, u: float) -> np.ndarray:
    """Point at ``u`` leg units down a leg: 0 hip, 1 knee, 2 ankle."""
    hip, knee, ankle = (p[:, J[f"{side}_{n}"]] for n in ("hip", "knee", "ankle"))
    if u <= 1.0:
        return hip + u * (knee - hip)
    return knee + (u - 1.0) * (ankle - knee)


def body_primitives(positions: np.ndarray, shape: BodyShape) -> Body:
    """The volumetric body of ``shape`` on skeleton poses.

    Parameters
    ----------
    positions : (F, 19, 3) array_like
        Render joints in the camera frame, metres.
    shape : BodyShape

    Returns
    -------
    Body
    """
    p = np.asarray(positions, float)
    F = len(p)
    c1, c2, radii, part = [], [], [], []

    def cap(a, b, r, k):
        c1.append(a)
        c2.append(b)
        radii.append(tuple(r))
        part.append(k)

    neck, head_top, root = p[:, J["neck"]], p[:, J["head_top"]], p[:, J["root"]]
    head_c = neck + shape.head_center * (head_top - neck)
    cap(neck, head_c, (shape.neck_r, shape.neck_r), _TORSO)
    for side, leg, arm in (("l", _L_LEG, _L_ARM), ("r", _R_LEG, _R_ARM)):
        hip, knee, ankle, toe = (p[:, J[f"{side}_{n}"]] for n in ("hip", "knee", "ankle", "toe"))
        cap(hip, knee, shape.thigh_r, leg)
        cap(knee, ankle, shape.shin_r, leg)
        shin_dir = _unit(ankle - knee, np.array([0.0, -1.0, 0.0]))
        foot_dir = _unit(toe - ankle, np.array([1.0, 0.0, 0.0]))
        heel = ankle - shape.heel_back * foot_dir + shape.heel_down * shin_dir
        cap(heel, toe, shape.foot_r, leg)
        cap(ankle, toe, (shape.shin_r[1], shape.foot_r[1]), leg)  # instep
        sho, elb, wri, hand = (p[:, J[f"{side}_{n}"]]
                               for n in ("shoulder", "elbow", "wrist", "hand"))
        cap(sho, elb, shape.upper_arm_r, arm)
        cap(elb, wri, shape.forearm_r, arm)
        hand_dir = _unit(hand - wri, _unit(wri - elb, np.array([0.0, -1.0, 0.0])))
        cap(wri, wri + shape.hand_length * hand_dir, shape.hand_r, arm)

    shoulders = p[:, J["r_shoulder"]] - p[:, J["l_shoulder"]]
    hips = p[:, J["r_hip"]] - p[:, J["l_hip"]]
    rot_head = _frame(head_top - neck, shoulders)
    rot_trunk = _frame(neck - root, shoulders)
    rot_pelvis = _frame(neck - root, hips)
    chest_c = root + shape.chest_center * (neck - root)
    pelvis_c = root + shape.pelvis_center * (neck - root)
    chest_m = _shape_matrix(rot_trunk, shape.chest_axes)
    pelvis_m = _shape_matrix(rot_pelvis, shape.pelvis_axes)
    ell_c = head_c[:, None]
    ell_m = _shape_matrix(rot_head, shape.head_axes)[:, None]

    # The trunk is the convex hull of the chest and pelvis ellipsoids: a real
    # trunk seen from the side has no notch where two separate blobs would meet.
    garments = [(_TORSO, np.zeros((F, 0, 3)), np.zeros(0),
                 np.stack([chest_c, pelvis_c], 1), np.stack([chest_m, pelvis_m], 1))]

    def hem(u, r):
        c = np.stack([_leg_point(p, "l", u), _leg_point(p, "r", u)], axis=1)
        m = np.diag([r * r, _HEM_HALF_THICKNESS ** 2, r * r])
        return c, np.broadcast_to(m, (F, 2, 3, 3))

    if shape.coat:
        sl = shape.coat_slack
        hc, hm = hem(shape.coat_length, shape.coat_hem_r)
        dc = np.stack([p[:, J["l_shoulder"]], p[:, J["r_shoulder"]]], axis=1)
        dr = np.full(2, shape.upper_arm_r[0] + sl)
        ec = np.concatenate([np.stack([chest_c, pelvis_c], 1), hc], axis=1)
        em = np.concatenate([
            _shape_matrix(rot_trunk, np.add(shape.chest_axes, sl))[:, None],
            _shape_matrix(rot_pelvis, np.add(shape.pelvis_axes, sl))[:, None], hm], axis=1)
        garments.append((_TORSO, dc, dr, ec, em))
    if shape.skirt:
        sl = shape.skirt_slack
        hc, hm = hem(shape.skirt_length, shape.skirt_hem_r)
        ec = np.concatenate([pelvis_c[:, None], hc], axis=1)
        em = np.concatenate([
            _shape_matrix(rot_pelvis, np.add(shape.pelvis_axes, sl))[:, None], hm], axis=1)
        garments.append((_TORSO, np.zeros((F, 0, 3)), np.zeros(0), ec, em))

    return Body(np.stack(c1, 1), np.stack(c2, 1), np.array(radii), np.array(part),
                ell_c, ell_m, np.array([_TORSO]), garments)


def stature_and_floor(body: Body) -> tuple[float, float]:
    """Standing height (m) and floor height (Y, m) of a rendered trial.

    The floor is the lowest point of any leg primitive (thighs, shins, feet)
    over the whole trial; the stature is the median over frames of the head
    ellipsoid's top (its centre's Y plus its vertical extent ``sqrt(M_yy)``)
    above that floor.
    """
    legs = np.isin(body.cap_part, (_L_LEG, _R_LEG))
    low = np.minimum(body.cap_c1[:, legs, 1] - body.cap_r[legs, 0],
                     body.cap_c2[:, legs, 1] - body.cap_r[legs, 1])
    floor = float(low.min())
    top = body.ell_c[:, 0, 1] + np.sqrt(body.ell_m[:, 0, 1, 1])
    return float(np.median(top)) - floor, floor


def _bbox_px(body: Body, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame (F, 2) min and max of the body's outline, pixels before offset."""
    def xy(c):  # metres (x, y up) -> pixels (x, y down), no offset
        return np.stack([c[..., 0] * s, -c[..., 1] * s], -1)
    lo = [xy(body.cap_c1) - s * body.cap_r[:, 0, None], xy(body.cap_c2) - s * body.cap_r[:, 1, None]]
    hi = [xy(body.cap_c1) + s * body.cap_r[:, 0, None], xy(body.cap_c2) + s * body.cap_r[:, 1, None]]
    ext = s * np.sqrt(np.stack([body.ell_m[..., 0, 0], body.ell_m[..., 1, 1]], -1))
    lo.append(xy(body.ell_c) - ext)
    hi.append(xy(body.ell_c) + ext)
    for _, dc, dr, ec, em in body.garments:
        if dc.shape[1]:
            lo.append(xy(dc) - s * dr[:, None])
            hi.append(xy(dc) + s * dr[:, None])
        e = s * np.sqrt(np.stack([em[..., 0, 0], em[..., 1, 1]], -1))
        lo.append(xy(ec) - e)
        hi.append(xy(ec) + e)
    return (np.concatenate(lo, 1).min(1), np.concatenate(hi, 1).max(1))


def _px_ellipse(c: np.ndarray, m: np.ndarray, s: float):
    """Projected ellipses in pixels: centres (…, 2) and 2x2 shape matrices (y flipped)."""
    cen = np.stack([c[..., 0] * s, -c[..., 1] * s], -1)
    m2 = (s * s) * m[..., :2, :2].copy()
    m2[..., 0, 1] *= -1.0
    m2[..., 1, 0] *= -1.0
    return cen, m2


def _inset_shape(m2: np.ndarray, d: float) -> np.ndarray:
    phi, a, b = prim.ellipse_axes(m2)
    a, b = np.maximum(a - d, 0.0), np.maximum(b - d, 0.0)
    c, sn = np.cos(phi), np.sin(phi)
    out = np.empty_like(m2)
    out[..., 0, 0] = a * a * c * c + b * b * sn * sn
    out[..., 1, 1] = a * a * sn * sn + b * b * c * c
    out[..., 0, 1] = out[..., 1, 0] = (a * a - b * b) * c * sn
    return out


@dataclass
class _Resolution:
    n_arc: int
    n_ell: int
    n_dir: int


def _resolution(body: Body, s: float) -> _Resolution:
    r_cap = s * float(body.cap_r.max())
    r_ell = s * float(np.sqrt(np.linalg.eigvalsh(body.ell_m).max()))
    r_g = 0.0
    for _, _, dr, _, em in body.garments:
        r_g = max(r_g, s * float(dr.max(initial=0.0)), s * float(np.sqrt(np.linalg.eigvalsh(em).max())))
    return _Resolution(prim.arc_segments(r_cap), prim.arc_segments(r_ell),
                       max(prim.MIN_HULL_DIRECTIONS, (prim.arc_segments(r_g) + 1) // 2))


def _polygons(body: Body, s: float, res: _Resolution) -> list[tuple[np.ndarray, np.ndarray]]:
    """Fixed-point outlines per primitive group: [(parts (P,), (F, P, V, 2) int32)], pixels
    before offset, each outline already inset by ``INSET_PX`` for LINE_8."""
    ins = prim.INSET_PX
    xy1 = np.stack([body.cap_c1[..., 0] * s, -body.cap_c1[..., 1] * s], -1)
    xy2 = np.stack([body.cap_c2[..., 0] * s, -body.cap_c2[..., 1] * s], -1)
    r = np.maximum(s * body.cap_r - ins, 0.0)
    caps = prim.capsule_polygons(xy1, xy2, r[:, 0], r[:, 1], res.n_arc)
    cen, m2 = _px_ellipse(body.ell_c, body.ell_m, s)
    phi, a, b = prim.ellipse_axes(m2)
    ells = prim.ellipse_polygons(cen, phi, np.maximum(a - ins, 0), np.maximum(b - ins, 0), res.n_ell)
    out = [(body.cap_part, prim.to_fixed(caps)), (body.ell_part, prim.to_fixed(ells))]
    for part, dc, dr, ec, em in body.garments:
        dxy = np.stack([dc[..., 0] * s, -dc[..., 1] * s], -1)
        dr_px = np.broadcast_to(np.maximum(s * dr - ins, 0.0), dxy.shape[:-1])
        gc, gm = _px_ellipse(ec, em, s)
        poly = prim.hull_polygons(res.n_dir, dxy, dr_px, gc, _inset_shape(gm, ins))
        out.append((np.array([part]), prim.to_fixed(poly[:, None])))
    return out


def _prepare(motion_cam: Motion3D, shape: BodyShape, height_px: float, rescale: bool):
    if not isinstance(motion_cam, Motion3D):
        raise PftrackError(f"expected a Motion3D, got {type(motion_cam).__name__}")
    if motion_cam.n_frames == 0:
        raise PftrackError(f"motion {motion_cam.name!r} has no frames; nothing to render")
    if not np.all(np.isfinite(motion_cam.positions)):
        raise PftrackError(f"motion {motion_cam.name!r} has missing (non-finite) joint positions; "
                           "fill or drop those frames before rendering")
    if not (np.isfinite(height_px) and height_px > 0):
        raise PftrackError(f"height_px must be a positive number, got {height_px}")
    motion = apply_shape(motion_cam, shape) if rescale else motion_cam
    body = body_primitives(motion.positions, shape)
    stature, floor = stature_and_floor(body)
    if not stature > 0:
        raise PftrackError(f"motion {motion_cam.name!r}: the head is not above the feet "
                           f"(stature {stature:.3f} m); is it in the camera frame, Y up?")
    s = float(height_px) / stature
    return motion, body, stature, floor, s


def render_sequence(motion_cam: Motion3D, shape: BodyShape, height_px: float = 200.0,
                    parts: bool = False, margin_px: float = 10.0,
                    image_size: tuple[int, int] | None = None,
                    rescale: bool = True) -> RenderResult:
    """Render a trial as a fixed camera films it.

    The image covers the body's outline over the whole trial plus
    ``margin_px`` on every side (or, with ``image_size``, the trial is centred
    in an image of that size); the person walks across it towards +x.

    Parameters
    ----------
    motion_cam : Motion3D
        Camera frame (X walking direction, Y up, Z towards the camera), metres.
    shape : BodyShape
    height_px : float
        Standing height in pixels: ``px_per_m = height_px / stature_m`` (see
        :func:`stature_and_floor`).
    parts : bool
        Also render the five part masks.
    margin_px : float
    image_size : (W, H), optional
    rescale : bool
        Retarget the motion to the shape's segment lengths first
        (:func:`~pftrack.render.shapes.apply_shape`).

    Returns
    -------
    RenderResult
    """
    if not (np.isfinite(margin_px) and margin_px >= 0):
        raise PftrackError(f"margin_px must be a non-negative number, got {margin_px}")
    if image_size is not None and (len(image_size) != 2 or min(image_size) < 1):
        raise PftrackError(f"image_size must be (width, height) in pixels, got {image_size}")
    motion, body, stature, floor, s = _prepare(motion_cam, shape, height_px, rescale)
    lo, hi = _bbox_px(body, s)
    lo, hi = lo.min(0), hi.max(0)
    # Whole-pixel offsets: an integer shift leaves LINE_8's fixed-point raster
    # unchanged, so a frame here equals render_crops' frame up to its crop.
    if image_size is None:
        off = np.round(margin_px - lo)
        W, H = (int(v) for v in np.ceil(hi + off + margin_px) + 1)
    else:
        W, H = int(image_size[0]), int(image_size[1])
        need = hi - lo
        if need[0] > W - 1 or need[1] > H - 1:
            raise PftrackError(f"the walk needs an image of at least {int(np.ceil(need[0])) + 1}x"
                               f"{int(np.ceil(need[1])) + 1} px at height_px={height_px}; "
                               f"got {W}x{H}")
        off = np.round((np.array([W, H]) - 1 - need) / 2.0 - lo)
    F = motion.n_frames
    n_layers = len(PARTS) if parts else 1
    layers = np.zeros((n_layers, F, H, W), np.uint8)
    off_fixed = np.round(off * (1 << prim.SHIFT)).astype(np.int32)
    res = _resolution(body, s)
    for start in range(0, F, _CHUNK):
        groups = [(idx, polys + off_fixed) for idx, polys in
                  _polygons(body.slice(slice(start, start + _CHUNK)), s, res)]
        for f in range(groups[0][1].shape[0]):
            for part_idx, polys in groups:
                for k, poly in zip(part_idx, polys[f]):
                    cv2.fillConvexPoly(layers[k if parts else 0, start + f], poly,
                                       255, cv2.LINE_8, prim.SHIFT)
    if parts:
        masks = np.bitwise_or.reduce(layers, axis=0)
        part_masks = {name: layers[i] for i, name in enumerate(PARTS)}
    else:
        masks, part_masks = layers[0], None
    joints = np.stack([motion.positions[..., 0] * s + off[0],
                       -motion.positions[..., 1] * s + off[1]], -1)
    return RenderResult(masks=masks, joints2d=joints, px_per_m=s, image_size=(W, H),
                        offset=(float(off[0]), float(off[1])), stature_m=stature,
                        floor_m=floor, motion=motion, shape=shape, part_masks=part_masks)


def render_crops(motion_cam: Motion3D, shape: BodyShape, height_px: float = 100.0,
                 rescale: bool = True) -> Iterator[np.ndarray]:
    """Silhouettes cropped tightly to their bounding box, one per frame (for the database).

    Same body and scale as :func:`render_sequence`; only the silhouette's
    shape is kept, not its place in an image.

    Parameters
    ----------
    motion_cam : Motion3D
    shape : BodyShape
    height_px : float
    rescale : bool

    Yields
    ------
    numpy.ndarray
        (h, w) uint8 mask, 0 or 255, whose first and last rows and columns
        each hold at least one set pixel (a fresh array per frame).
    """
    motion, body, _, _, s = _prepare(motion_cam, shape, height_px, rescale)
    res = _resolution(body, s)
    F = motion.n_frames
    one = 1 << prim.SHIFT
    for start in range(0, F, _CHUNK):
        groups = _polygons(body.slice(slice(start, start + _CHUNK)), s, res)
        polys = [g[1] for g in groups]
        n = polys[0].shape[0]
        lo = np.min([p.reshape(n, -1, 2).min(1) for p in polys], axis=0) // one - 1
        hi = np.max([p.reshape(n, -1, 2).max(1) for p in polys], axis=0) // one + 2
        size = hi - lo + 1
        shifted = [p - (lo * one)[:, None, None, :].astype(np.int32) for p in polys]
        for f in range(n):
            buf = np.zeros((int(size[f, 1]), int(size[f, 0])), np.uint8)
            for group in shifted:
                for poly in group[f]:
                    cv2.fillConvexPoly(buf, poly, 255, cv2.LINE_8, prim.SHIFT)
            x, y, w, h = cv2.boundingRect(buf)
            yield buf[y:y + h, x:x + w]
