"""Orthographic outlines of the renderer's volumetric primitives, and their rasterisation.

Three kinds of convex solids, all projected orthographically along Z onto the
image plane, each outline returned as a polygon with a fixed number of
vertices so that many primitives and frames stay one rectangular array:

* tapered capsule (sphere-swept cone between spheres (c1, r1), (c2, r2)): its
  projection is exactly the convex hull of the two projected discs, built from
  the outer tangent lines and the two arcs (:func:`capsule_polygons`);
* ellipsoid (centre, orientation R, semi-axes): its projection is the ellipse
  whose 2x2 shape matrix is the top-left block of ``R diag(a², b², c²) Rᵀ``
  (:func:`ellipsoid_shape_2d`, :func:`ellipse_polygons`);
* convex hull of several discs and ellipses (the garments), traced through its
  support function (:func:`hull_polygons`).

All polygons are inscribed in the true outline; the vertex counts are chosen
with :func:`arc_segments` so that the chord error stays below ``SAGITTA_PX``.

Rasterisation (:func:`fill_polygons`) uses ``cv2.fillConvexPoly`` with
``LINE_8`` and ``SHIFT`` fractional bits. Measured on OpenCV 5.x, ``LINE_8``
is conservative: it also sets pixels whose centre lies up to ~0.7 px outside
a curved outline and ~0.35 px outside a long diagonal edge. The renderer
therefore insets every outline by ``INSET_PX`` = 0.45 px before filling
(radii and semi-axes minus 0.45 px, floored at 0), the inset at which the
raster's area bias against the pixel-centre-inside test vanishes; the raster
then differs from that test only at pixels whose centre is within ~0.45 px of
the true outline, and a limb thinner than a pixel still leaves a connected
line of pixels instead of vanishing. ``LINE_AA`` (thresholded) is not used: it
is slower and its edge band is wider (measured up to 0.78 px outside).
"""

from __future__ import annotations

import cv2
import numpy as np

SHIFT = 8  # fractional bits of the fixed-point vertices given to fillConvexPoly
INSET_PX = 0.45  # outline inset at which LINE_8's area bias vs the centre test is ~0
SAGITTA_PX = 0.1  # largest gap allowed between an outline and its inscribed polygon
MIN_ARC_SEGMENTS = 4
# hull_polygons is exact when the winning item changes at most once between
# consecutive normals; with 48 normals (7.5 degrees apart) a third item that
# wins inside one interval protrudes < 0.1 px for body-sized garments (measured
# 2.6 px with 16 normals, 0.06 px with 32, on a leaning coat at 110 px).
MIN_HULL_DIRECTIONS = 48


def arc_segments(radius_px: float, span: float = 2 * np.pi, tol: float = SAGITTA_PX) -> int:
    """Number of chords needed on an arc so that no chord is farther than ``tol`` from it.

    Parameters
    ----------
    radius_px : float
        Largest radius of curvature to be traced, pixels.
    span : float
        Angle of the arc, radians.
    tol : float
        Allowed sagitta, pixels.
    """
    r = float(radius_px)
    if r <= tol:
        return MIN_ARC_SEGMENTS
    step = 2.0 * np.arccos(1.0 - tol / r)  # chord angle whose sagitta is tol
    return max(MIN_ARC_SEGMENTS, int(np.ceil(span / step)))


def capsule_polygons(c1, c2, r1, r2, n_arc: int) -> np.ndarray:
    """Outline of the projection of tapered capsules: the convex hull of two discs.

    The outer tangent lines have unit normals ``n`` with
    ``n·(c2-c1)/d = (r1-r2)/d`` (``d = |c2-c1|``); with ``r1 >= r2`` (the discs
    are swapped where needed) the larger disc carries the arc of normals within
    ``pi - beta`` of ``-e`` and the smaller one the arc within ``beta`` of ``e``,
    ``e = (c2-c1)/d``, ``cos beta = (r1-r2)/d``. Consecutive arc end points with
    the same normal are joined by the tangent segments. A disc inside the other
    (``d <= r1-r2``) leaves the larger disc alone.

    Parameters
    ----------
    c1, c2 : (..., 2) array_like
        Disc centres.
    r1, r2 : (...) array_like
        Radii (>= 0).
    n_arc : int
        Chords on the larger disc's arc (which spans between pi and 2 pi); the
        smaller disc's arc (at most pi) gets half as many.

    Returns
    -------
    numpy.ndarray
        (..., n_arc + ceil(n_arc/2) + 2, 2) convex polygon vertices in order.
    """
    c1 = np.asarray(c1, float)
    c2 = np.asarray(c2, float)
    r1 = np.asarray(r1, float)
    r2 = np.asarray(r2, float)
    shape = np.broadcast_shapes(c1.shape[:-1], c2.shape[:-1], r1.shape, r2.shape)
    c1 = np.broadcast_to(c1, shape + (2,))
    c2 = np.broadcast_to(c2, shape + (2,))
    r1 = np.broadcast_to(r1, shape)
    r2 = np.broadcast_to(r2, shape)
    swap = r2 > r1
    ca = np.where(swap[..., None], c2, c1)  # larger disc
    cb = np.where(swap[..., None], c1, c2)
    ra = np.maximum(r1, r2)
    rb = np.minimum(r1, r2)
    v = cb - ca
    d = np.hypot(v[..., 0], v[..., 1])
    inside = d <= ra - rb
    # A contained small disc adds nothing: replace it by the large one (d = 0,
    # equal radii gives two half circles of the large disc).
    cb = np.where(inside[..., None], ca, cb)
    rb = np.where(inside, ra, rb)
    d = np.where(inside, 0.0, d)
    theta_e = np.arctan2(v[..., 1], v[..., 0])
    theta_e = np.where(d > 0, theta_e, 0.0)
    cos_beta = np.divide(ra - rb, d, out=np.zeros_like(d), where=d > 0)
    beta = np.arccos(np.clip(cos_beta, -1.0, 1.0))
    n_small = (n_arc + 1) // 2
    tb = np.linspace(-1.0, 1.0, n_small + 1)
    ta = np.linspace(0.0, 1.0, n_arc + 1)
    ang_b = theta_e[..., None] + beta[..., None] * tb
    ang_a = theta_e[..., None] + beta[..., None] + (2 * np.pi - 2 * beta[..., None]) * ta
    pb = cb[..., None, :] + rb[..., None, None] * np.stack([np.cos(ang_b), np.sin(ang_b)], -1)
    pa = ca[..., None, :] + ra[..., None, None] * np.stack([np.cos(ang_a), np.sin(ang_a)], -1)
    return np.concatenate([pb, pa], axis=-2)


def ellipsoid_shape_2d(rotation, semi_axes) -> np.ndarray:
    """2x2 shape matrix of the orthographic projection (along Z) of ellipsoids.

    The ellipsoid ``{c + R u : |diag(1/a) u| <= 1}`` has shape matrix
    ``M = R diag(a²) Rᵀ`` (points ``x`` with ``(x-c)ᵀ M⁻¹ (x-c) <= 1``); its
    shadow along Z is the ellipse with the top-left 2x2 block of ``M``.

    Parameters
    ----------
    rotation : (..., 3, 3) array_like
        Columns are the ellipsoid's axes.
    semi_axes : (..., 3) array_like
        Semi-axis lengths along those columns.

    Returns
    -------
    numpy.ndarray
        (..., 2, 2) symmetric positive semi-definite matrices.
    """
    r = np.asarray(rotation, float)
    a2 = np.asarray(semi_axes, float) ** 2
    m = np.einsum("...ik,...k,...jk->...ij", r[..., :2, :], a2, r[..., :2, :])
    return m


def ellipse_axes(shape2d) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orientation and semi-axes of ellipses given by 2x2 shape matrices.

    Returns
    -------
    phi : (...) angle of the first axis, radians
    a, b : (...) semi-axes along ``phi`` and ``phi + pi/2``
    """
    s = np.asarray(shape2d, float)
    p, q, r = s[..., 0, 0], s[..., 0, 1], s[..., 1, 1]
    phi = 0.5 * np.arctan2(2 * q, p - r)
    mean = 0.5 * (p + r)
    half = np.hypot(0.5 * (p - r), q)
    a = np.sqrt(np.maximum(mean + half, 0.0))
    b = np.sqrt(np.maximum(mean - half, 0.0))
    return phi, a, b


def ellipse_polygons(center, phi, a, b, n: int) -> np.ndarray:
    """Inscribed n-gons of ellipses, vertices uniform in the ellipse parameter.

    Parameters
    ----------
    center : (..., 2) array_like
    phi, a, b : (...) array_like
        Orientation (radians) and semi-axes, as from :func:`ellipse_axes`.
    n : int
        Vertex count; the chord error is at most ``max(a, b) (1 - cos(pi/n))``.

    Returns
    -------
    numpy.ndarray
        (..., n, 2) vertices.
    """
    c = np.asarray(center, float)
    phi = np.asarray(phi, float)[..., None]
    a = np.asarray(a, float)[..., None]
    b = np.asarray(b, float)[..., None]
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    u, w = a * np.cos(t), b * np.sin(t)
    cp, sp = np.cos(phi), np.sin(phi)
    x = c[..., None, 0] + cp * u - sp * w
    y = c[..., None, 1] + sp * u + cp * w
    return np.stack([x, y], -1)


def _items(disc_c, disc_r, ell_c, ell_s):
    """Discs and ellipses as one family, h(u) = c·u + sqrt(uᵀSu) + r: centres
    (..., K, 2), S entries (s00, s01, s11) (..., K, 3), offsets r (..., K)."""
    cs, ss, rs = [], [], []
    if disc_c is not None and disc_c.shape[-2] > 0:
        cs.append(disc_c)
        ss.append(np.zeros(disc_c.shape[:-1] + (3,)))
        rs.append(np.broadcast_to(disc_r, disc_c.shape[:-1]))
    if ell_c is not None and ell_c.shape[-2] > 0:
        cs.append(ell_c)
        ss.append(np.stack([ell_s[..., 0, 0], ell_s[..., 0, 1], ell_s[..., 1, 1]], -1))
        rs.append(np.zeros(ell_c.shape[:-1]))
    if not cs:
        raise ValueError("hull_polygons needs at least one disc or ellipse")
    return np.concatenate(cs, -2), np.concatenate(ss, -2), np.concatenate(rs, -1)


def _support(ux, uy, c, s, r):
    """Support value and point of items for normals (ux, uy); all arrays broadcast."""
    sx = s[..., 0] * ux + s[..., 1] * uy
    sy = s[..., 1] * ux + s[..., 2] * uy
    q = np.sqrt(np.maximum(ux * sx + uy * sy, 0.0))
    inv = np.divide(1.0, q, out=np.zeros_like(q), where=q > 1e-300)
    h = c[..., 0] * ux + c[..., 1] * uy + q + r
    px = c[..., 0] + sx * inv + r * ux
    py = c[..., 1] + sy * inv + r * uy
    return h, px, py


def _gather(a, idx):
    """a (..., K) or (..., K, n) at item idx (..., M) -> (..., M) or (..., M, n)."""
    if a.ndim == idx.ndim:
        return np.take_along_axis(a, idx, axis=-1)
    return np.take_along_axis(a, idx[..., None], axis=-2)


def hull_polygons(n_dir: int, disc_c=None, disc_r=None, ell_c=None, ell_s=None,
                  n_bisect: int = 10) -> np.ndarray:
    """Outline of the convex hull of several discs and ellipses (per leading index).

    The hull's support function is the maximum of the items' support
    functions; its boundary point with outward normal ``u`` is the winning
    item's support point. For each of ``n_dir`` uniform normals the support
    point is taken; within each interval between consecutive normals either
    the winning item changes (the boundary has a bitangent segment there; its
    normal is found by bisection and both tangent points are inserted, so
    straight edges are exact) or not (the support point at the mid normal is
    inserted twice). All vertices lie on the hull boundary in angular order,
    so the polygon is convex and inscribed. It is exact up to arc chords when
    the winner changes at most once per interval; a third item winning inside
    one interval is cut off, hence ``MIN_HULL_DIRECTIONS``.

    Parameters
    ----------
    n_dir : int
        Uniform normal directions; the polygon has ``3 n_dir`` vertices.
    disc_c, disc_r : (..., K, 2), (..., K) array_like, optional
        Discs.
    ell_c, ell_s : (..., L, 2), (..., L, 2, 2) array_like, optional
        Ellipses as centre and shape matrix.
    n_bisect : int
        Bisection steps for each bitangent normal.

    Returns
    -------
    numpy.ndarray
        (..., 3 n_dir, 2) vertices.
    """
    conv = (lambda a: None if a is None else np.asarray(a, float))
    c, s, r = _items(conv(disc_c), conv(disc_r), conv(ell_c), conv(ell_s))
    step = 2 * np.pi / n_dir
    th = np.arange(n_dir) * step
    # all items at all normals: (..., M, K)
    h, px, py = _support(np.cos(th)[:, None], np.sin(th)[:, None],
                         c[..., None, :, :], s[..., None, :, :], r[..., None, :])
    win = np.argmax(h, axis=-1)  # (..., M)
    win_next = np.roll(win, -1, axis=-1)
    ca, sa, ra = _gather(c, win), _gather(s, win), _gather(r, win)
    cb, sb, rb = _gather(c, win_next), _gather(s, win_next), _gather(r, win_next)
    lo = np.broadcast_to(th, win.shape).copy()
    hi = lo + step
    for _ in range(n_bisect):
        mid = 0.5 * (lo + hi)
        ux, uy = np.cos(mid), np.sin(mid)
        a_wins = _support(ux, uy, ca, sa, ra)[0] >= _support(ux, uy, cb, sb, rb)[0]
        lo = np.where(a_wins, mid, lo)
        hi = np.where(a_wins, hi, mid)
    switch = win != win_next
    mid = np.where(switch, 0.5 * (lo + hi), th + 0.5 * step)
    ux, uy = np.cos(mid), np.sin(mid)
    _, ax, ay = _support(ux, uy, ca, sa, ra)
    _, bx, by = _support(ux, uy, cb, sb, rb)
    bx, by = np.where(switch, bx, ax), np.where(switch, by, ay)
    base_x = np.take_along_axis(px, win[..., None], -1)[..., 0]
    base_y = np.take_along_axis(py, win[..., None], -1)[..., 0]
    out = np.stack([np.stack([base_x, ax, bx], -1), np.stack([base_y, ay, by], -1)], -1)
    return out.reshape(win.shape[:-1] + (3 * n_dir, 2))


def to_fixed(points) -> np.ndarray:
    """Pixel coordinates (x right, y down, pixel centres at integers) to the
    int32 fixed-point vertices ``cv2.fillConvexPoly(..., shift=SHIFT)`` expects."""
    return np.round(np.asarray(points, float) * (1 << SHIFT)).astype(np.int32)


def fill_polygons(mask: np.ndarray, polygons_fixed: np.ndarray, value: int = 255) -> np.ndarray:
    """Fill convex polygons into a uint8 mask in place (union).

    Parameters
    ----------
    mask : (H, W) uint8 C-contiguous array
    polygons_fixed : (P, V, 2) int32
        From :func:`to_fixed`.
    value : int
        Fill value.

    Returns
    -------
    numpy.ndarray
        ``mask``.
    """
    for poly in polygons_fixed:
        cv2.fillConvexPoly(mask, poly, value, cv2.LINE_8, SHIFT)
    return mask
