"""Posing the body models straight into the likelihood's region (numba kernels).

Per particle: forward kinematics of the 16-DOF state, the bones' frames, the
model's polygons (skinned contours of the deformable model, rigid trapezoids
of the cardboard model) and the affine map ``u = scale * (x - offset)`` into
region pixels, in one pass with no temporaries. The arithmetic is that of the
NumPy references (:func:`pftrack.body.skinning.pose_deformable`,
:func:`pftrack.body.cardboard.pose_cardboard`, then ``Roi.to_roi``) operation
for operation, except that the deformable model's six-term sum per vertex is
added left to right where NumPy's matmul may order it otherwise (and numba's
``sin``/``cos`` may differ from NumPy's in the last bit): vertices agree to a
few ulps (at most 4e-14 px on the CMU walks tried, and the energies were the
same bit for bit).

The kernels are serial (``nogil``), not ``parallel=True``: a call is 1-150
states, about 1 microsecond each, and on this project's 2-core machines a
parallel launch costs more than that whenever the other core is busy
(measured 2026-12-19 with other processes running: a frame's worth of posing,
7 calls of 150 states and 14 of 1-33, took 160-250 ms with a parallel kernel
and about 3 ms serial; the energy kernel right after it is parallel anyway).
Serial also makes the result independent of the thread count trivially.

A state with a non-finite value gives a polygon set of NaNs (and ``finite[i] =
0``), so the likelihood scores it invalid whatever propagation through the
arithmetic would have given.

All helpers are in this file, so numba's own per-file cache check suffices;
the guard of :mod:`pftrack._numba_cache` is registered anyway so that a helper
moved to another file later cannot leave a stale cache behind.
"""

from __future__ import annotations

from pathlib import Path

import numba
import numpy as np

from .._numba_cache import invalidate_if_changed

invalidate_if_changed(Path(__file__).parent, ["_posing.py"])


@numba.njit(cache=True, nogil=True)
def _state_finite(state) -> bool:
    for j in range(state.shape[0]):
        if not np.isfinite(state[j]):
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _fk_one(state, lengths, bone_parent, bone_child, rest_sign, fk_order, sincos, joints):
    """Bone sines, cosines (``sincos`` (14, 2)) and joints (``joints`` (15, 2)) of one state.

    As :func:`pftrack.pose.forward_kinematics`: ``a = deg * (pi / 180)``, a
    child joint is its parent plus ``(L sin a, L cos a * sign)``, bones visited
    in ``fk_order``.
    """
    nb = lengths.shape[0]
    d2r = np.pi / 180.0
    for b in range(nb):
        a = state[b] * d2r
        sincos[b, 0] = np.sin(a)
        sincos[b, 1] = np.cos(a)
    joints[0, 0] = state[nb]
    joints[0, 1] = state[nb + 1]
    for i in range(fk_order.shape[0]):
        b = fk_order[i]
        p = bone_parent[b]
        c = bone_child[b]
        joints[c, 0] = joints[p, 0] + lengths[b] * sincos[b, 0]
        joints[c, 1] = joints[p, 1] + lengths[b] * sincos[b, 1] * rest_sign[b]


@numba.njit(cache=True, nogil=True)
def _skinning_coefficients(weights, local, coef):
    """``coef`` (5, 6, K): per part and vertex ``w_0, w_1, w_0 a_0, w_1 a_1, w_0 p_0, w_1 p_1``.

    The same products as the NumPy reference's ``coef`` (``w_0 = 1 - w``), laid
    out so the vertex loop reads each term contiguously and vectorises.
    """
    for m in range(weights.shape[0]):
        for k in range(weights.shape[1]):
            w1 = weights[m, k]
            w0 = 1.0 - w1
            coef[m, 0, k] = w0
            coef[m, 1, k] = w1
            coef[m, 2, k] = w0 * local[m, k, 0, 0]
            coef[m, 3, k] = w1 * local[m, k, 1, 0]
            coef[m, 4, k] = w0 * local[m, k, 0, 1]
            coef[m, 5, k] = w1 * local[m, k, 1, 1]


@numba.njit(cache=True, nogil=True)
def _fill_nan(o):
    for m in range(o.shape[0]):
        for k in range(o.shape[1]):
            o[m, k, 0] = np.nan
            o[m, k, 1] = np.nan


@numba.njit(cache=True, nogil=True)
def _pose_deformable_kernel(states, lengths, weights, local, part_bones, bone_parent, bone_child, rest_sign,
                            fk_order, ox, oy, scale, out, finite):
    """Deformable model's contours at P states, in region pixels, into ``out`` (P, 5, K, 2).

    ``weights`` (5, K) and ``local`` (5, K, 2, 2) are the model's binding,
    ``part_bones`` (5, 2) its bones per part. A vertex is
    ``sum_j w_j o_j + (w_j a_j) e_j + (w_j p_j) n_j`` over the part's two bones
    (``w_0 = 1 - w``, ``w_1 = w``; ``o`` the bone's parent joint, ``e`` its
    direction ``(sin, cos * sign)``, ``n = (-e_y, e_x)``), then
    ``(v - (ox, oy)) * scale``. ``finite`` (P,) uint8 gets 1 for a finite
    state, 0 (and NaN vertices) otherwise. The few small scratch arrays are
    allocated once per call, before the particle loop.
    """
    n_parts = weights.shape[0]
    K = weights.shape[1]
    coef = np.empty((n_parts, 6, K))
    _skinning_coefficients(weights, local, coef)
    sc = np.empty((lengths.shape[0], 2))
    jt = np.empty((bone_child.max() + 1, 2))
    vx = np.empty(K)
    vy = np.empty(K)
    for i in range(states.shape[0]):
        st = states[i]
        if not _state_finite(st):
            finite[i] = 0
            _fill_nan(out[i])
            continue
        finite[i] = 1
        _fk_one(st, lengths, bone_parent, bone_child, rest_sign, fk_order, sc, jt)
        for m in range(n_parts):
            b0 = part_bones[m, 0]
            b1 = part_bones[m, 1]
            o0x = jt[bone_parent[b0], 0]
            o0y = jt[bone_parent[b0], 1]
            o1x = jt[bone_parent[b1], 0]
            o1y = jt[bone_parent[b1], 1]
            e0x = sc[b0, 0]
            e0y = sc[b0, 1] * rest_sign[b0]
            e1x = sc[b1, 0]
            e1y = sc[b1, 1] * rest_sign[b1]
            n0x = -e0y
            n0y = e0x
            n1x = -e1y
            n1y = e1x
            c0 = coef[m, 0]
            c1 = coef[m, 1]
            c2 = coef[m, 2]
            c3 = coef[m, 3]
            c4 = coef[m, 4]
            c5 = coef[m, 5]
            # x and y in separate contiguous passes, then interleaved: the fused loop over the
            # (K, 2) output does not vectorise, these do (twice as fast, same values).
            for k in range(K):
                vx[k] = (c0[k] * o0x + c1[k] * o1x + c2[k] * e0x + c3[k] * e1x + c4[k] * n0x + c5[k] * n1x
                         - ox) * scale
                vy[k] = (c0[k] * o0y + c1[k] * o1y + c2[k] * e0y + c3[k] * e1y + c4[k] * n0y + c5[k] * n1y
                         - oy) * scale
            om = out[i, m]
            for k in range(K):
                om[k, 0] = vx[k]
                om[k, 1] = vy[k]


@numba.njit(cache=True, nogil=True)
def _pose_cardboard_kernel(states, lengths, trapezoids, bone_parent, bone_child, rest_sign, fk_order, ox, oy,
                           scale, out, finite):
    """Cardboard model's trapezoids at P states, in region pixels, into ``out`` (P, B, 4, 2).

    ``trapezoids`` (B, 4, 2) holds the (along, across) corners of the first B
    bones; a corner is ``(o + a e) + p n`` with ``o`` the bone's parent joint,
    then ``(v - (ox, oy)) * scale``. ``finite`` as in :func:`_pose_deformable_kernel`.
    """
    nb = trapezoids.shape[0]
    K = trapezoids.shape[1]
    sc = np.empty((lengths.shape[0], 2))
    jt = np.empty((bone_child.max() + 1, 2))
    for i in range(states.shape[0]):
        st = states[i]
        o = out[i]
        if not _state_finite(st):
            finite[i] = 0
            _fill_nan(o)
            continue
        finite[i] = 1
        _fk_one(st, lengths, bone_parent, bone_child, rest_sign, fk_order, sc, jt)
        for b in range(nb):
            px = jt[bone_parent[b], 0]
            py = jt[bone_parent[b], 1]
            ex = sc[b, 0]
            ey = sc[b, 1] * rest_sign[b]
            for k in range(K):
                a = trapezoids[b, k, 0]
                p = trapezoids[b, k, 1]
                vx = px + a * ex + p * (-ey)
                vy = py + a * ey + p * ex
                o[b, k, 0] = (vx - ox) * scale
                o[b, k, 1] = (vy - oy) * scale
