"""Silhouette renderer: primitives against brute-force references, scale, parts, shapes."""

from __future__ import annotations

import itertools
import json

import cv2
import numpy as np
import pytest

from pftrack.errors import ParseError, PftrackError
from pftrack.motion3d import RENDER_JOINT_INDEX as J, RENDER_JOINTS, SEGMENTS, Motion3D, segment_lengths
from pftrack.pose import PARTS
from pftrack.render import primitives as prim
from pftrack.render.renderer import (body_primitives, render_crops, render_sequence,
                                     stature_and_floor)
from pftrack.synthetic import synthetic_walk
from pftrack.render.shapes import (BodyShape, apply_shape, default_shapes, get_shape,
                                   holdout_shape, shape_from_json, shape_to_dict)

# A raster may differ from the pixel-centre-inside test only at pixels whose
# centre lies within BAND_PX of the true outline: LINE_8's scan conversion after
# the INSET_PX inset errs by at most ~0.45 px (measured), the inscribed polygon
# by at most SAGITTA_PX = 0.1 px, fixed point by 1/256 px.
BAND_PX = 0.6


def _raster(polys: np.ndarray, size: int) -> np.ndarray:
    m = np.zeros((size, size), np.uint8)
    prim.fill_polygons(m, prim.to_fixed(polys))
    return m > 0


def _grid(size):
    yy, xx = np.mgrid[0:size, 0:size]
    return xx.astype(float), yy.astype(float)


def _capsule_sdf(xx, yy, c1, c2, r1, r2):
    """Signed distance to the hull of two discs: the union over t of the discs
    (c1 + t(c2-c1), r1 + t(r2-r1)); exact for the tapered capsule."""
    t = np.linspace(0.0, 1.0, 2001)[:, None, None]
    cx = c1[0] + (c2[0] - c1[0]) * t
    cy = c1[1] + (c2[1] - c1[1]) * t
    return (np.hypot(xx - cx, yy - cy) - (r1 + (r2 - r1) * t)).min(0)


CAPSULE_CASES = [
    ((20.3, 30.7), (45.2, 38.1), 8.4, 3.1),    # tapered, oblique
    ((30.0, 12.5), (31.0, 50.2), 2.2, 6.9),    # small end first, near vertical
    ((32.4, 31.6), (35.1, 33.0), 12.0, 4.0),   # small disc inside the large one
    ((25.5, 25.5), (25.5, 25.5), 5.0, 5.0),    # zero length
    ((12.0, 40.0), (50.0, 22.0), 0.8, 0.8),    # thinner than two pixels
    ((18.2, 18.9), (44.7, 44.3), 6.0, 6.0),    # even capsule at 45 degrees
]


@pytest.mark.parametrize("c1,c2,r1,r2", CAPSULE_CASES)
def test_capsule_raster_matches_bruteforce(c1, c2, r1, r2):
    size = 64
    c1, c2 = np.array(c1), np.array(c2)
    n = prim.arc_segments(max(r1, r2))
    ins = prim.INSET_PX
    poly = prim.capsule_polygons(c1, c2, max(r1 - ins, 0), max(r2 - ins, 0), n)
    got = _raster(poly[None], size)
    xx, yy = _grid(size)
    g = _capsule_sdf(xx, yy, c1, c2, r1, r2)
    ref = g <= 0
    diff = got != ref
    assert np.all(np.abs(g[diff]) <= BAND_PX), np.abs(g[diff]).max()
    assert got.any()
    assert abs(int(got.sum()) - int(ref.sum())) <= max(3, 0.06 * ref.sum())


@pytest.mark.parametrize("c1,c2,r1,r2", CAPSULE_CASES)
def test_capsule_polygon_lies_on_the_hull_boundary(c1, c2, r1, r2):
    c1, c2 = np.array(c1), np.array(c2)
    poly = prim.capsule_polygons(c1, c2, r1, r2, 16)
    # vertices and edge midpoints: vertices on the boundary, the two tangent
    # edges too (exact), arc chords inside by at most their sagitta
    g_v = _capsule_sdf(poly[:, 0], poly[:, 1], c1, c2, r1, r2)
    assert np.all(np.abs(g_v) < 1e-6)
    mid = 0.5 * (poly + np.roll(poly, -1, axis=0))
    g_m = _capsule_sdf(mid[:, 0], mid[:, 1], c1, c2, r1, r2)
    assert np.all(g_m <= 1e-6)
    assert np.all(g_m >= -max(r1, r2) * (1 - np.cos(np.pi / 16)) - 1e-6)
    if np.hypot(*(c2 - c1)) > abs(r1 - r2) + 1:  # proper capsule: two exact tangent edges
        assert np.sum(np.abs(g_m) < 1e-6) >= 2
    # convex, consistently oriented
    e = np.roll(poly, -1, axis=0) - poly
    cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    assert np.all(cross >= -1e-9) or np.all(cross <= 1e-9)


def _rot(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q


def test_ellipsoid_projection_is_the_shadow():
    rng = np.random.default_rng(3)
    for _ in range(5):
        r, axes = _rot(rng), rng.uniform(0.5, 3.0, 3)
        s2 = prim.ellipsoid_shape_2d(r, axes)
        u = rng.normal(size=(20000, 3))
        pts = (u / np.linalg.norm(u, axis=1, keepdims=True) * axes) @ r.T  # surface
        for th in np.linspace(0, np.pi, 7):
            d = np.array([np.cos(th), np.sin(th)])
            support = pts[:, :2] @ d
            assert support.max() == pytest.approx(np.sqrt(d @ s2 @ d), rel=2e-3)


@pytest.mark.parametrize("seed", range(5))
def test_ellipse_raster_matches_bruteforce(seed):
    size = 64
    rng = np.random.default_rng(seed)
    r, axes = _rot(rng), rng.uniform(1.0, 20.0, 3)
    c = rng.uniform(28, 36, 2)
    s2 = prim.ellipsoid_shape_2d(r, axes)
    phi, a, b = prim.ellipse_axes(s2)
    poly = prim.ellipse_polygons(c, phi, max(a - prim.INSET_PX, 0), max(b - prim.INSET_PX, 0),
                                 prim.arc_segments(max(a, b)))
    got = _raster(poly[None], size)
    xx, yy = _grid(size)
    p = np.stack([xx - c[0], yy - c[1]], -1)
    q = np.einsum("...i,ij,...j->...", p, np.linalg.inv(s2), p)
    ref = q <= 1.0
    diff = np.argwhere(got != ref)
    t = np.linspace(0, 2 * np.pi, 20000, endpoint=False)
    # the true boundary, densely, from the quadratic form's eigen-decomposition
    w, v = np.linalg.eigh(s2)
    bnd = c + (np.stack([np.cos(t), np.sin(t)], -1) * np.sqrt(w)) @ v.T
    for i, j in diff:
        dist = np.hypot(bnd[:, 0] - j, bnd[:, 1] - i).min()
        assert dist <= BAND_PX, (i, j, dist)
    assert got.any()


def test_hull_polygon_is_the_convex_hull_of_its_items():
    rng = np.random.default_rng(7)
    dc = np.array([[20.0, 15.0], [40.0, 18.0]])
    dr = np.array([4.0, 6.0])
    ec = np.array([[30.0, 35.0], [22.0, 48.0]])
    es = np.stack([prim.ellipsoid_shape_2d(_rot(rng), rng.uniform(3, 9, 3)) for _ in range(2)])
    poly = prim.hull_polygons(32, dc, dr, ec, es)
    # support function of the polygon equals the hull's in every direction
    th = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    u = np.stack([np.cos(th), np.sin(th)], -1)
    h_true = np.maximum((dc @ u.T + dr[:, None]).max(0),
                        (ec @ u.T + np.sqrt(np.einsum("mi,kij,mj->km", u, es, u))).max(0))
    h_poly = (poly @ u.T).max(0)
    r_max = max(dr.max(), np.sqrt(np.linalg.eigvalsh(es).max()))
    assert np.all(h_poly <= h_true + 1e-6)
    assert np.all(h_poly >= h_true - r_max * (1 - np.cos(np.pi / 32)) - 1e-6)


# --- bodies ------------------------------------------------------------------------------

def standing_pose(n_frames: int = 1) -> Motion3D:
    """A standing pose built joint by joint (camera frame, metres): upright, feet
    flat, arms slightly forward and away from the body (a mild T)."""
    p = {
        "root": (0.0, 0.97, 0.0), "neck": (0.0, 1.46, 0.0), "head_top": (0.0, 1.75, 0.0),
        "l_hip": (0.0, 0.92, -0.075), "r_hip": (0.0, 0.92, 0.075),
        "l_knee": (0.0, 0.49, -0.08), "r_knee": (0.0, 0.49, 0.08),
        "l_ankle": (0.0, 0.065, -0.08), "r_ankle": (0.0, 0.065, 0.08),
        "l_toe": (0.155, 0.03, -0.08), "r_toe": (0.155, 0.03, 0.08),
        "l_shoulder": (0.0, 1.43, -0.17), "r_shoulder": (0.0, 1.43, 0.17),
        "l_elbow": (0.08, 1.13, -0.25), "r_elbow": (0.08, 1.13, 0.25),
        "l_wrist": (0.2, 0.92, -0.3), "r_wrist": (0.2, 0.92, 0.3),
        "l_hand": (0.24, 0.84, -0.31), "r_hand": (0.24, 0.84, 0.31),
    }
    pos = np.array([p[n] for n in RENDER_JOINTS], float)
    return Motion3D(np.repeat(pos[None], n_frames, 0), fps=30.0, name="standing")


def test_standing_bbox_height_equals_height_px():
    for shape in (get_shape("m_average"), get_shape("f_coat"), holdout_shape()):
        for rescale in (False, True):
            res = render_sequence(standing_pose(), shape, height_px=200.0, rescale=rescale)
            _, _, _, h = cv2.boundingRect(res.masks[0])
            assert abs(h - 200) <= 2, (shape.name, rescale, h)


def test_joints2d_are_the_hand_projection():
    shape = get_shape("m_average")
    motion = standing_pose()
    res = render_sequence(motion, shape, height_px=180.0, rescale=False)
    pos = motion.positions[0]
    # by hand: upright head, so its top is centre + vertical semi-axis; the floor
    # is the lowest of the heel, toe and ankle discs
    head_c = pos[J["neck"], 1] + shape.head_center * (pos[J["head_top"], 1] - pos[J["neck"], 1])
    ankle, toe = pos[J["r_ankle"]], pos[J["r_toe"]]
    foot_dir = (toe - ankle) / np.linalg.norm(toe - ankle)
    heel = ankle - shape.heel_back * foot_dir + shape.heel_down * np.array([0.0, -1.0, 0.0])
    floor = min(heel[1] - shape.foot_r[0], toe[1] - shape.foot_r[1], ankle[1] - shape.shin_r[1])
    stature = head_c + shape.head_axes[2] - floor
    assert res.stature_m == pytest.approx(stature, abs=1e-9)
    assert res.floor_m == pytest.approx(floor, abs=1e-9)
    s = 180.0 / stature
    assert res.px_per_m == pytest.approx(s)
    ox, oy = res.offset
    assert ox == int(ox) and oy == int(oy)
    want = np.stack([pos[:, 0] * s + ox, -pos[:, 1] * s + oy], -1)
    np.testing.assert_allclose(res.joints2d[0], want, atol=1e-9)
    # the image frames the body: root inside the silhouette, feet on the floor line
    x, y = np.round(res.joints2d[0, J["root"]]).astype(int)
    assert res.masks[0, y, x] == 255
    rows = np.flatnonzero(res.masks[0].any(1))
    assert abs(rows[-1] - (-floor * s + oy)) <= 1.0
    assert res.masks.shape == (1, res.image_size[1], res.image_size[0])


def test_part_masks_union_is_the_full_mask():
    motion = synthetic_walk(12)
    for name in ("m_average", "f_skirt", "m_coat"):
        res = render_sequence(motion, get_shape(name), height_px=120, parts=True)
        assert set(res.part_masks) == set(PARTS)
        union = np.zeros_like(res.masks)
        for part in PARTS:
            m = res.part_masks[part]
            assert m.shape == res.masks.shape and m.any(axis=(1, 2)).all(), part
            union |= m
        np.testing.assert_array_equal(union, res.masks)
        assert set(np.unique(res.masks)) <= {0, 255}
        plain = render_sequence(motion, get_shape(name), height_px=120, parts=False)
        np.testing.assert_array_equal(plain.masks, res.masks)


def test_near_side_is_the_right_side_and_walk_goes_right():
    res = render_sequence(synthetic_walk(30), get_shape("m_average"), height_px=100)
    assert res.joints2d[-1, J["root"], 0] > res.joints2d[0, J["root"], 0] + 20
    assert np.all(res.motion.joint("r_hip")[:, 2] > res.motion.joint("l_hip")[:, 2])


def test_every_default_shape_is_one_connected_blob():
    walk = synthetic_walk(33)
    for shape in default_shapes():
        for motion in (standing_pose(), walk):
            for i, crop in enumerate(render_crops(motion, shape, height_px=100)):
                if i % 4:
                    continue
                n, _ = cv2.connectedComponents(crop, connectivity=8)
                assert n == 2, (shape.name, motion.name, i, n - 1)


def _aligned(res, frame, anchor="root", size=(260, 300)):
    """The mask of one frame placed on a common canvas with the anchor joint at its centre."""
    canvas = np.zeros(size[::-1], bool)
    ax, ay = np.round(res.joints2d[frame, J[anchor]]).astype(int)
    m = res.masks[frame] > 0
    ys, xs = np.nonzero(m)
    canvas[ys - ay + size[1] // 2, xs - ax + size[0] // 2] = True
    return canvas


def test_presets_differ_pairwise():
    walk = synthetic_walk(20)
    masks = {}
    for shape in default_shapes():
        res = render_sequence(walk, shape, height_px=200)
        masks[shape.name] = [_aligned(res, f) for f in (0, 9)]
    for a, b in itertools.combinations(masks, 2):
        for ma, mb in zip(masks[a], masks[b]):
            iou = (ma & mb).sum() / (ma | mb).sum()
            assert iou < 0.98, (a, b, iou)


def test_crops_are_tight_and_match_the_sequence():
    motion = synthetic_walk(15)
    shape = get_shape("f_coat")
    seq = render_sequence(motion, shape, height_px=90)
    crops = list(render_crops(motion, shape, height_px=90))
    assert len(crops) == motion.n_frames
    for full, crop in zip(seq.masks, crops):
        assert crop.dtype == np.uint8 and set(np.unique(crop)) <= {0, 255}
        assert crop[0].any() and crop[-1].any() and crop[:, 0].any() and crop[:, -1].any()
        x, y, w, h = cv2.boundingRect(full)
        np.testing.assert_array_equal(full[y:y + h, x:x + w], crop)


def test_fixed_image_size_centres_and_refuses_too_small():
    motion = synthetic_walk(10)
    res = render_sequence(motion, get_shape("m_average"), height_px=80, image_size=(400, 150))
    assert res.masks.shape == (10, 150, 400)
    with pytest.raises(PftrackError, match="at least"):
        render_sequence(motion, get_shape("m_average"), height_px=80, image_size=(40, 150))


def test_bad_motions_are_refused():
    shape = get_shape("m_average")
    bad = standing_pose()
    bad.positions[0, 3, 1] = np.nan
    with pytest.raises(PftrackError, match="non-finite"):
        render_sequence(bad, shape)
    with pytest.raises(PftrackError, match="no frames"):
        render_sequence(Motion3D(np.zeros((0, 19, 3)), fps=30), shape)
    with pytest.raises(PftrackError, match="height_px"):
        list(render_crops(standing_pose(), shape, height_px=0))


# --- shapes ------------------------------------------------------------------------------

def test_preset_counts_and_clothing():
    shapes = default_shapes()
    assert len(shapes) == 15
    assert sum(s.sex == "male" for s in shapes) == 7
    assert sum(s.sex == "female" for s in shapes) == 8
    assert len({s.name for s in shapes}) == 15
    assert sum(s.coat or s.skirt for s in shapes) >= 2
    assert any(s.coat for s in shapes) and any(s.skirt for s in shapes)
    for s in shapes:
        assert get_shape(s.name) is s


def test_holdout_is_not_a_preset():
    h = holdout_shape()
    assert h.name not in {s.name for s in default_shapes()}
    for s in default_shapes():
        assert shape_to_dict(s) | {"name": h.name} != shape_to_dict(h)
    assert get_shape(h.name) == h


def test_apply_shape_sets_segment_lengths_and_is_idempotent():
    walk = synthetic_walk(25)
    for shape in (get_shape("m_tall_thin"), get_shape("f_petite")):
        out = apply_shape(walk, shape)
        np.testing.assert_allclose(segment_lengths(out), np.broadcast_to(
            shape.segment_lengths(), (25, len(SEGMENTS))), rtol=1e-9)
        again = apply_shape(out, shape)
        np.testing.assert_allclose(again.positions, out.positions, atol=1e-9)
        assert out.positions[..., 1].min() == pytest.approx(walk.positions[..., 1].min())
        assert out.meta["body_shape"] == shape.name


def test_stature_follows_the_shape():
    tall = render_sequence(standing_pose(), get_shape("m_tall_thin"), height_px=100)
    short = render_sequence(standing_pose(), get_shape("f_petite"), height_px=100)
    assert tall.stature_m == pytest.approx(1.75 * 1.07, rel=0.03)
    assert short.stature_m == pytest.approx(1.75 * 0.88, rel=0.03)
    body = body_primitives(tall.motion.positions, tall.shape)
    assert stature_and_floor(body) == pytest.approx((tall.stature_m, tall.floor_m))


def test_json_round_trip(tmp_path):
    for s in default_shapes() + [holdout_shape()]:
        assert shape_from_json(shape_to_dict(s)) == s
        path = tmp_path / f"{s.name}.json"
        path.write_text(json.dumps(shape_to_dict(s)))
        assert shape_from_json(path) == s
    custom = shape_from_json({"base": "f_slim", "name": "me", "stature": 0.97, "skirt": True,
                              "thigh_r": [0.09, 0.05]})
    assert custom.sex == "female" and custom.skirt and custom.thigh_r == (0.09, 0.05)
    assert custom.chest_axes == get_shape("f_slim").chest_axes
    assert shape_from_json({"sex": "female"}).name == "f_average_custom"


@pytest.mark.parametrize("spec,needle", [
    ({"base": "m_average", "thigh_radius": 0.1}, "'thigh_radius'"),
    ({"thigh_r": [0.1]}, "'thigh_r'"),
    ({"thigh_r": [0.1, -0.02]}, "'thigh_r'"),
    ({"stature": "tall"}, "'stature'"),
    ({"stature": True}, "'stature'"),
    ({"stature": 12}, "'stature'"),
    ({"coat": 1}, "'coat'"),
    ({"sex": "other"}, "'sex'"),
    ({"base": "nobody"}, "'base'"),
    ({"head_center": 1.5}, "'head_center'"),
])
def test_bad_specs_name_file_and_key(tmp_path, spec, needle):
    path = tmp_path / "body.json"
    path.write_text(json.dumps(spec))
    with pytest.raises(PftrackError) as e:
        shape_from_json(path)
    assert str(path) in str(e.value) and needle in str(e.value)
    with pytest.raises(PftrackError, match="<dict>"):
        shape_from_json(spec)


def test_bad_json_files(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{\n "stature": 1.0,\n oops\n}')
    with pytest.raises(ParseError) as e:
        shape_from_json(path)
    assert e.value.line == 3 and str(path) in str(e.value)
    path.write_text("[1, 2]")
    with pytest.raises(PftrackError, match="JSON object"):
        shape_from_json(path)
    with pytest.raises(PftrackError, match="file not found"):
        shape_from_json(tmp_path / "missing.json")
    with pytest.raises(PftrackError, match="unknown body shape"):
        get_shape("nobody")


def test_bodyshape_validates_directly():
    with pytest.raises(PftrackError, match="'neck_r'"):
        BodyShape(name="x", sex="male", neck_r=-1.0)


def leaning_pose() -> Motion3D:
    """The standing pose with the upper body pitched 20 degrees forward about the
    root and the head a further 15 degrees, so every ellipse is tilted in the image."""
    m = standing_pose()
    p = m.positions[0].copy()
    root = p[J["root"]]

    def pitch(pts, centre, deg):
        a = np.deg2rad(deg)  # forward lean: up (+Y) turns towards +X
        rot = np.array([[np.cos(a), np.sin(a), 0], [-np.sin(a), np.cos(a), 0], [0, 0, 1]])
        return (pts - centre) @ rot.T + centre

    upper = [J[n] for n in ("neck", "head_top", "l_shoulder", "r_shoulder", "l_elbow", "r_elbow",
                            "l_wrist", "r_wrist", "l_hand", "r_hand")]
    p[upper] = pitch(p[upper], root, 20.0)
    p[J["head_top"]] = pitch(p[J["head_top"]], p[J["neck"]], 15.0)
    return Motion3D(p[None], fps=30.0, name="leaning")


def _bruteforce(body, s, off, size, frame=0):
    """Per-pixel union of the body's primitives, projected by hand: signed distance
    (capsules), quadratic form (ellipses), support function (hulls)."""
    W, H = size
    yy, xx = np.mgrid[0:H, 0:W].astype(float)

    def px(c):
        return np.array([c[0] * s + off[0], -c[1] * s + off[1]])

    inside = np.zeros((H, W), bool)
    for k in range(body.cap_c1.shape[1]):
        a, b = px(body.cap_c1[frame, k]), px(body.cap_c2[frame, k])
        r1, r2 = s * body.cap_r[k]
        t = np.linspace(0, 1, 201)[:, None, None]
        d = np.hypot(xx - (a[0] + (b[0] - a[0]) * t), yy - (a[1] + (b[1] - a[1]) * t))
        inside |= (d - (r1 + (r2 - r1) * t)).min(0) <= 0

    def ell2d(c, m):
        flip = np.diag([1.0, -1.0])
        return px(c), (s * s) * flip @ m[:2, :2] @ flip

    for k in range(body.ell_c.shape[1]):
        c, m2 = ell2d(body.ell_c[frame, k], body.ell_m[frame, k])
        q = np.stack([xx - c[0], yy - c[1]], -1)
        inside |= np.einsum("...i,ij,...j->...", q, np.linalg.inv(m2), q) <= 1
    th = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    u = np.stack([np.cos(th), np.sin(th)], -1)
    for _, dc, dr, ec, em in body.garments:
        h = np.full(len(th), -np.inf)
        for c, r in zip(dc[frame], dr):
            h = np.maximum(h, u @ px(c) + s * r)
        for c, m in zip(ec[frame], em[frame]):
            c2, m2 = ell2d(c, m)
            h = np.maximum(h, u @ c2 + np.sqrt(np.einsum("mi,ij,mj->m", u, m2, u)))
        proj = np.einsum("hwi,mi->hwm", np.stack([xx, yy], -1), u)
        inside |= (proj <= h).all(-1)
    return inside


@pytest.mark.parametrize("name", ["m_average", "m_coat", "f_skirt", "m_heavy"])
def test_body_raster_matches_bruteforce_projection(name):
    shape = get_shape(name)
    for motion in (leaning_pose(), synthetic_walk(8, phase=1.0)):
        res = render_sequence(motion, shape, height_px=110, rescale=False)
        body = body_primitives(res.motion.positions, shape)
        frame = motion.n_frames - 1
        ref = _bruteforce(body, res.px_per_m, res.offset, res.image_size, frame)
        got = res.masks[frame] > 0
        diff = got != ref
        # every differing pixel must touch the reference outline (boundary pixel)
        near = cv2.dilate(ref.astype(np.uint8), np.ones((3, 3), np.uint8)) != \
            cv2.erode(ref.astype(np.uint8), np.ones((3, 3), np.uint8))
        assert np.all(near[diff]), (name, motion.name, int((diff & ~near).sum()))
        assert diff.sum() <= 0.06 * ref.sum()


def test_part_masks_hold_their_own_limbs():
    res = render_sequence(standing_pose(), get_shape("m_average"), height_px=150, parts=True)
    j = np.round(res.joints2d[0]).astype(int)

    def at(part, joint):
        x, y = j[J[joint]]
        return res.part_masks[part][0, y, x] == 255

    for side in ("l", "r"):
        for joint in ("hip", "knee", "ankle", "toe"):
            assert at(f"{side}_leg", f"{side}_{joint}")
        for joint in ("elbow", "wrist", "hand"):
            assert at(f"{side}_arm", f"{side}_{joint}")
    assert at("torso", "neck") and at("torso", "root")
    # unclothed: the torso part (head, neck, trunk) ends above the knees
    rows = np.flatnonzero(res.part_masks["torso"][0].any(1))
    assert rows[-1] < j[J["r_knee"], 1]
    assert not at("torso", "r_ankle")
