"""numba kernels of the local region retrieval: per-frame distances to every row, chunk sums.

References (NumPy, compared with these in ``tests/test_local_models.py``):
:meth:`pftrack.local.retrieval.RetrievalIndex.chunk_distances_numpy`,
``pose_frame_distance_numpy`` and ``feature_frame_distance2_numpy``.

The tracker's per-frame kernels (:func:`feature_distance_blocked`,
:func:`distinct_chunk_distances`) run on one thread: each is a single pass over a
few megabytes, memory-bound at ~2 ms, and on this shared 2-core machine a
``prange`` barrier waits for whichever thread another job has descheduled
(measured 2-3x slower than one thread under load; docs/performance.md).
"""

from __future__ import annotations

import numba
import numpy as np


_BLOCK = 2048  # rows per task: the lag loop then streams each ring row through cache


@numba.njit(parallel=True, cache=True)
def _chunk_kernel(pose_ring, pose_slots, feat_ring, feat_slots, seq_start, out_dx, out_ds):
    # Slots are ring-buffer rows, oldest frame first; lag j pairs the chunk's
    # frame (last - j) with database row max(i - j, seq_start[i]). Looping lags
    # outside rows within a block keeps every access sequential.
    m = feat_slots.shape[0]
    mp = pose_slots.shape[0]
    n = seq_start.shape[0]
    n_blocks = (n + _BLOCK - 1) // _BLOCK
    for b in numba.prange(n_blocks):
        lo = b * _BLOCK
        hi = min(lo + _BLOCK, n)
        for i in range(lo, hi):
            out_ds[i] = 0.0
            out_dx[i] = 0.0
        for j in range(m):
            row = feat_ring[feat_slots[m - 1 - j]]
            for i in range(lo, hi):
                out_ds[i] += row[max(i - j, seq_start[i])]
        for j in range(mp):
            row = pose_ring[pose_slots[mp - 1 - j]]
            for i in range(lo, hi):
                out_dx[i] += row[max(i - j, seq_start[i])]
        for i in range(lo, hi):
            out_ds[i] = np.sqrt(out_ds[i])
            if mp > 0:
                out_dx[i] /= mp


def chunk_distances(pose_ring: np.ndarray, pose_slots: np.ndarray, feat_ring: np.ndarray,
                    feat_slots: np.ndarray, seq_start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(d_x, d_s) of every database row from ring buffers of per-frame distances.

    Parameters
    ----------
    pose_ring : (R, N) float64, per-frame pose distances (Eq. 6)
    pose_slots : (mp,) int64, rows of ``pose_ring`` for the chunk's last mp frames, oldest first
    feat_ring : (R, N) float64, per-frame squared feature distances
    feat_slots : (m,) int64, rows of ``feat_ring`` for the chunk's m frames, oldest first
    seq_start : (N,) int64, first row of each row's sequence
    """
    n = len(seq_start)
    for name, ring in (("pose_ring", pose_ring), ("feat_ring", feat_ring)):
        if ring.dtype != np.float64 or ring.ndim != 2 or ring.shape[1] != n or not ring.flags.c_contiguous:
            raise ValueError(f"{name} must be a C-contiguous float64 array of shape (R, {n})")
    dx, ds = np.empty(n), np.empty(n)
    _chunk_kernel(pose_ring, np.asarray(pose_slots, np.int64), feat_ring,
                  np.asarray(feat_slots, np.int64), np.ascontiguousarray(seq_start, np.int64), dx, ds)
    return dx, ds


#: Levels of the stored features: each value in [0, 1] is kept as round(v * FEATURE_LEVELS) in a
#: uint16, a step of 1.5e-5. The per-frame distance to every row reads the whole table, so its size
#: is its cost: 16 bits are half the memory traffic of float32 (docs/performance.md, "The per-frame
#: bookkeeping in fewer passes"), and the squared distances move by at most ~1e-4 of their value.
FEATURE_LEVELS = 65535


def quantise_features(features: np.ndarray) -> np.ndarray:
    """(N, d) features in [0, 1] as uint16 levels (see :data:`FEATURE_LEVELS`)."""
    f = np.asarray(features)
    out = np.empty(f.shape, np.uint16)
    # By blocks of rows, in float64 with round-half-even: the block's temporaries stay in cache
    # (the whole table's float64 copies cost ten times as long).
    step = 4096
    for lo in range(0, len(f), step):
        v = np.clip(np.asarray(f[lo:lo + step], dtype=np.float64), 0.0, 1.0)
        v *= FEATURE_LEVELS
        out[lo:lo + step] = np.round(v, out=v)
    return out


def dequantise_features(levels: np.ndarray) -> np.ndarray:
    """The float64 feature values the uint16 ``levels`` stand for."""
    return np.asarray(levels, dtype=np.float64) / FEATURE_LEVELS


def _query_f32(feature: np.ndarray, d: int) -> np.ndarray:
    f = np.ascontiguousarray(feature, dtype=np.float32)
    if f.shape != (d,):
        raise ValueError(f"feature must have {d} values, got shape {f.shape}")
    return f


@numba.njit(parallel=True, cache=True)
def _feature_distance_kernel(levels, scale, f, out):
    # The difference form in float32 (no cancellation, unlike |a|^2 - 2ab + |b|^2): each row's
    # terms summed in order, as the blocked kernel sums them.
    n, d = levels.shape
    for i in numba.prange(n):
        acc = np.float32(0.0)
        for a in range(d):
            e = np.float32(levels[i, a]) * scale - f[a]
            acc += e * e
        out[i] = acc


def feature_frame_distance2(levels: np.ndarray, feature: np.ndarray) -> np.ndarray:
    """Squared Euclidean distance of one feature to every row of uint16 ``levels``: (N,) float64.

    Row by row, in parallel over the rows: the bitwise reference of :func:`feature_distance_blocked`.
    """
    out = np.empty(levels.shape[0])
    _feature_distance_kernel(np.ascontiguousarray(levels), np.float32(1.0 / FEATURE_LEVELS),
                             _query_f32(feature, levels.shape[1]), out)
    return out


FEATURE_BLOCK = 64  # rows per block of the transposed feature layout (one SIMD-friendly inner loop)


def block_features(features: np.ndarray, block: int = FEATURE_BLOCK) -> np.ndarray:
    """(N, d) features as (ceil(N / block), d, block) blocks, rows last, zero-padded.

    With the rows innermost, the distance kernel's inner loop runs over ``block``
    independent sums with unit stride (it vectorises) while each row's own sum
    keeps the order of a row-by-row sum, so the result is bit-identical.
    """
    n, d = features.shape
    nb = (n + block - 1) // block
    padded = np.zeros((nb * block, d), dtype=features.dtype)
    padded[:n] = features
    return np.ascontiguousarray(padded.reshape(nb, block, d).transpose(0, 2, 1))


@numba.njit(cache=True)
def _feature_distance_blocked_kernel(blocks, scale, f, out):
    nb, d, bs = blocks.shape
    n = out.shape[0]
    acc = np.empty(bs, np.float32)
    for b in range(nb):
        acc[:] = 0.0
        blk = blocks[b]
        for a in range(d):
            fa = f[a]
            row = blk[a]
            for r in range(bs):
                e = np.float32(row[r]) * scale - fa
                acc[r] += e * e
        lo = b * bs
        for r in range(min(bs, n - lo)):
            out[lo + r] = acc[r]


def feature_distance_blocked(blocks: np.ndarray, n: int, feature: np.ndarray) -> np.ndarray:
    """Squared Euclidean distance of one feature to each of the first ``n`` rows: (n,) float64.

    ``blocks`` are uint16 levels (:func:`quantise_features`) in :func:`block_features` layout.
    Bit-identical to :func:`feature_frame_distance2` on the unblocked levels.
    """
    if blocks.ndim != 3 or not blocks.flags.c_contiguous or blocks.dtype != np.uint16:
        raise ValueError("blocks must be a C-contiguous uint16 (n_blocks, d, block) array from block_features")
    if blocks.shape[0] * blocks.shape[2] < n:
        raise ValueError(f"blocks hold {blocks.shape[0] * blocks.shape[2]} rows, not {n}")
    out = np.empty(int(n))
    _feature_distance_blocked_kernel(blocks, np.float32(1.0 / FEATURE_LEVELS),
                                     _query_f32(feature, blocks.shape[1]), out)
    return out


@numba.njit(cache=True)
def _pose_distance_serial_kernel(cos_db, sin_db, cq, sq, out):
    # One thread: a few thousand distinct poses (see the module docstring).
    n, m = cos_db.shape
    for i in range(n):
        acc = 0.0
        for a in range(m):
            c = cos_db[i, a] * cq[a] + sin_db[i, a] * sq[a]
            acc += np.sqrt(max(2.0 - 2.0 * c, 0.0))
        out[i] = acc / m


def distinct_pose_distance(cos_u: np.ndarray, sin_u: np.ndarray, angles_rad: np.ndarray) -> np.ndarray:
    """Eq. (6) between one pose and each distinct database pose (rows of ``cos_u``, ``sin_u``): (U,)."""
    out = np.empty(cos_u.shape[0])
    _pose_distance_serial_kernel(cos_u, sin_u, np.cos(angles_rad), np.sin(angles_rad), out)
    return out


@numba.njit(cache=True)
def _distinct_chunk_kernel(pose_ring, pose_slots, chunk_poses, chunk_of_row, feat_ring, feat_slots,
                           seq_start, dx_chunk, out_dx, out_ds):
    # Pose part over the distinct chunks (rows whose chunk has the same distinct
    # poses lag by lag share d_x), then gathered; feature part over every row.
    # Per row, both sums add the same values in the same order as _chunk_kernel.
    m = feat_slots.shape[0]
    mp = pose_slots.shape[0]
    n = seq_start.shape[0]
    for c in range(chunk_poses.shape[0]):
        acc = 0.0
        for j in range(mp):
            acc += pose_ring[pose_slots[mp - 1 - j], chunk_poses[c, j]]
        dx_chunk[c] = acc / mp if mp > 0 else acc
    for i in range(n):
        out_dx[i] = dx_chunk[chunk_of_row[i]]
        out_ds[i] = 0.0
    for j in range(m):
        row = feat_ring[feat_slots[m - 1 - j]]
        for i in range(n):
            out_ds[i] += row[max(i - j, seq_start[i])]
    for i in range(n):
        out_ds[i] = np.sqrt(out_ds[i])


def distinct_chunk_distances(pose_ring: np.ndarray, pose_slots: np.ndarray, chunk_poses: np.ndarray,
                             chunk_of_row: np.ndarray, feat_ring: np.ndarray, feat_slots: np.ndarray,
                             seq_start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(d_x, d_s) of every row, the pose distances given per distinct pose.

    Parameters
    ----------
    pose_ring : (R, U) float64, per-frame pose distances (Eq. 6) to the U distinct poses
    pose_slots : (mp,) int64, rows of ``pose_ring`` for the chunk's last mp frames, oldest first
    chunk_poses : (C, k) int64, distinct pose at lag j (0 = the row itself) of each distinct chunk
    chunk_of_row : (N,) int64, distinct chunk of each row
    feat_ring : (R, N) float64, per-frame squared feature distances to every row
    feat_slots : (m,) int64, rows of ``feat_ring`` for the chunk's m frames, oldest first
    seq_start : (N,) int64, first row of each row's sequence

    Returns
    -------
    d_x, d_s : (N,) arrays, equal to :func:`chunk_distances` on the per-row pose rows.
    """
    n = len(seq_start)
    pose_slots = np.asarray(pose_slots, np.int64)
    if len(pose_slots) > chunk_poses.shape[1]:
        raise ValueError(f"{len(pose_slots)} pose frames for chunks of {chunk_poses.shape[1]}")
    for name, ring, width in (("pose_ring", pose_ring, int(chunk_poses.max(initial=-1)) + 1),
                              ("feat_ring", feat_ring, n)):
        if (ring.dtype != np.float64 or ring.ndim != 2 or ring.shape[1] < width
                or not ring.flags.c_contiguous):
            raise ValueError(f"{name} must be a C-contiguous float64 array of at least {width} columns")
    dx, ds = np.empty(n), np.empty(n)
    _distinct_chunk_kernel(pose_ring, pose_slots, np.ascontiguousarray(chunk_poses, np.int64),
                           np.ascontiguousarray(chunk_of_row, np.int64), feat_ring,
                           np.asarray(feat_slots, np.int64), np.ascontiguousarray(seq_start, np.int64),
                           np.empty(chunk_poses.shape[0]), dx, ds)
    return dx, ds


@numba.njit(cache=True)
def _combine_kernel(d_x, lo_x, span_x, use_x, d_s, lo_s, span_s, use_s, alpha, beta, out):
    # alpha * ((d_x - lo_x) / span_x) + beta * ((d_s - lo_s) / span_s), a term that does not vary
    # being 0: the reference's operations on each value, in its order, in one pass.
    for i in range(out.shape[0]):
        a = (d_x[i] - lo_x) / span_x if use_x else 0.0
        b = (d_s[i] - lo_s) / span_s if use_s else 0.0
        out[i] = alpha * a + beta * b


def combined_minmax(d_x: np.ndarray, d_s: np.ndarray, alpha: float) -> np.ndarray:
    """:func:`pftrack.local.retrieval.combined_distance` (Eq. 5 and 7) in one pass, bit for bit.

    The extremes come from NumPy's own min and max (as the reference's, NaN included);
    the normalisation and the mix, five passes and four temporaries over every database
    row in NumPy, are one loop here.
    """
    d_x = np.ascontiguousarray(d_x, dtype=np.float64)
    d_s = np.ascontiguousarray(d_s, dtype=np.float64)
    if d_x.ndim != 1 or d_x.shape != d_s.shape:
        raise ValueError(f"d_x and d_s must be vectors of one length, got {d_x.shape} and {d_s.shape}")
    out = np.empty(len(d_x))
    if len(out) == 0:
        return out
    lo_x, hi_x, lo_s, hi_s = d_x.min(), d_x.max(), d_s.min(), d_s.max()
    beta = float(1.0 - alpha)          # as the reference forms it, before alpha becomes a float
    _combine_kernel(d_x, float(lo_x), float(hi_x - lo_x), bool(hi_x > lo_x),
                    d_s, float(lo_s), float(hi_s - lo_s), bool(hi_s > lo_s), float(alpha), beta, out)
    return out


@numba.njit(cache=True)
def _best_of_groups_kernel(d, group, best):
    # best[g]: the row of group g with the smallest d, the lowest index among ties; a row whose
    # d is not finite never stands for its group (-1 when none of its rows is finite).
    for g in range(best.shape[0]):
        best[g] = -1
    for i in range(d.shape[0]):
        v = d[i]
        if not np.isfinite(v):
            continue
        g = group[i]
        b = best[g]
        if b < 0 or v < d[b]:
            best[g] = i


def best_of_groups(d: np.ndarray, group: np.ndarray, n_groups: int) -> np.ndarray:
    """(n_groups,) int64: each group's row of smallest finite ``d`` (lowest index on ties; -1: none)."""
    d = np.ascontiguousarray(d, dtype=np.float64)
    group = np.ascontiguousarray(group, dtype=np.int64)
    if group.shape != d.shape:
        raise ValueError(f"group {group.shape} and d {d.shape} differ")
    best = np.empty(int(n_groups), np.int64)
    _best_of_groups_kernel(d, group, best)
    return best
