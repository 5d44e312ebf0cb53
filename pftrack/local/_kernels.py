"""numba kernel: chunk distances from per-frame distance rows.

Reference: :meth:`pftrack.local.retrieval.RetrievalIndex.chunk_distances_numpy`.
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


@numba.njit(parallel=True, cache=True)
def _pose_distance_kernel(cos_db, sin_db, cq, sq, out):
    n, m = cos_db.shape
    for i in numba.prange(n):
        acc = 0.0
        for a in range(m):
            c = cos_db[i, a] * cq[a] + sin_db[i, a] * sq[a]
            acc += np.sqrt(max(2.0 - 2.0 * c, 0.0))
        out[i] = acc / m


def pose_frame_distance(cos_db: np.ndarray, sin_db: np.ndarray, angles_rad: np.ndarray) -> np.ndarray:
    """Eq. (6) between one pose and every database row, given the rows' cos and sin: (N,)."""
    out = np.empty(cos_db.shape[0])
    _pose_distance_kernel(cos_db, sin_db, np.cos(angles_rad), np.sin(angles_rad), out)
    return out


@numba.njit(parallel=True, cache=True)
def _feature_distance_kernel(features, feat_sq, f, f_sq, out):
    # Squared distance by the expanded dot product, like the NumPy reference;
    # in numba (not BLAS) so the retrieval's kernels share one thread pool
    # instead of two pools spinning against each other on two cores.
    n, d = features.shape
    for i in numba.prange(n):
        dot = 0.0
        for a in range(d):
            dot += features[i, a] * f[a]
        out[i] = max(feat_sq[i] - 2.0 * dot + f_sq, 0.0)


def feature_frame_distance2(features: np.ndarray, feat_sq: np.ndarray, feature: np.ndarray) -> np.ndarray:
    """Squared Euclidean distance of one feature to every row of ``features``: (N,)."""
    f = np.ascontiguousarray(feature, dtype=np.float64)
    out = np.empty(features.shape[0])
    _feature_distance_kernel(features, feat_sq, f.astype(features.dtype), float(f @ f), out)
    return out
