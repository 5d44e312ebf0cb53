"""Local region retrieval (paper Eq. 5-7): the N database examples nearest to a chunked query.

The query at frame t is a chunk of k consecutive frames, k = frame rate / 5:
its pose chunk is the previous estimates x_{t-k+1..t-1} plus the prediction
y_t, its silhouette chunk the observed features s_{t-k+1..t}. A database row
i is compared through the chunk of rows ending at i in its own sequence
(clamped at the sequence's first frame). The pose distance is Eq. (6), the
mean chord distance on the unit circle over the 10 joint angles, averaged
over the chunk; the silhouette distance is the Euclidean distance between the
concatenated chunk features. Each is min-max normalised over the database
(Eq. 7) and they are mixed with weight alpha (Eq. 5).

Per-frame distance vectors (one query frame against every database row) are
the expensive part, and consecutive queries share all but one frame of each
chunk; :class:`FrameDistanceCache` keeps them so that a tracker computes each
observed frame's and each estimate's vector once. The body shapes of one motion
frame share its angles (a database of 15 shapes has 15 copies of every pose),
so pose distances are computed once per *distinct* pose and chunk pose
distances once per distinct chunk of poses, then gathered to the rows: the
same numbers, a fifteenth of the work.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..database import MotionDatabase
from ..errors import PftrackError
from ..pose import N_JOINT_ANGLES
from ._kernels import (best_of_groups, block_features, chunk_distances, combined_minmax, dequantise_features,
                       distinct_chunk_distances, distinct_pose_distance, feature_distance_blocked,
                       feature_frame_distance2, quantise_features)

DEFAULT_ALPHA = 0.8
DEFAULT_REGION_SIZE = 60


def chunk_length(fps: float) -> int:
    """The paper's chunk length k = frame rate / 5 (at least 1)."""
    return max(1, int(round(fps / 5.0)))


@dataclass
class RetrievalIndex:
    """Database arrays prepared for fast chunked distances.

    Attributes
    ----------
    cos, sin : (U, 10) float64, of the joint angles of the U distinct database poses
    pose_of_row : (N,) int64, distinct pose of each row (rows with bit-identical angles share one)
    features : (N, 150) float32, the database's features (in [0, 1])
    feature_levels : (N, 150) uint16, the features as the distances read them
        (:func:`~pftrack.local._kernels.quantise_features`: a quarter of float64's memory traffic)
    seq_start : (N,) int64, first row of each row's sequence; the row j frames
        before i in its sequence is max(i - j, seq_start[i]) (clamped at the start)
    k : chunk length
    feature_blocks : ``feature_levels`` in :func:`~pftrack.local._kernels.block_features` layout
        (rows innermost), for the per-frame distance kernel
    chunk_poses : (C, k) int64, distinct pose at lag j (0 = the row) of each distinct chunk
    chunk_of_row : (N,) int64, distinct chunk of each row
    """

    cos: np.ndarray
    sin: np.ndarray
    pose_of_row: np.ndarray
    features: np.ndarray
    feature_levels: np.ndarray
    seq_start: np.ndarray
    k: int
    feature_blocks: np.ndarray
    chunk_poses: np.ndarray
    chunk_of_row: np.ndarray

    @classmethod
    def build(cls, db: MotionDatabase, k: int | None = None) -> "RetrievalIndex":
        """Prepare ``db`` for queries with chunks of ``k`` frames (default: fps / 5)."""
        if len(db) == 0:
            raise PftrackError("the motion database is empty")
        k = chunk_length(db.fps) if k is None else int(k)
        if k < 1:
            raise PftrackError(f"chunk length must be at least 1, got {k}")
        joint = np.ascontiguousarray(db.angles[:, :N_JOINT_ANGLES])
        # Distinct poses by their bits: rows with identical angles get identical distances.
        _, first, pose_of_row = np.unique(joint.view(np.dtype((np.void, joint.dtype.itemsize * joint.shape[1])))
                                          .ravel(), return_index=True, return_inverse=True)
        a = np.deg2rad(joint[first].astype(np.float64))
        feats = np.ascontiguousarray(db.features, dtype=np.float32)
        starts = np.array([s.start for s in db.sequences], dtype=np.int64)[db.seq]
        levels = quantise_features(feats)
        pose_of_row = pose_of_row.astype(np.int64).ravel()
        chunk_of_row, chunk_poses = _distinct_chunks(pose_of_row, starts, k)
        return cls(np.cos(a), np.sin(a), pose_of_row, feats, levels, starts, k,
                   block_features(levels), chunk_poses, chunk_of_row)

    def distinct_pose_distance(self, angles_deg: np.ndarray) -> np.ndarray:
        """Eq. (6) between one pose (10 joint angles, degrees) and every distinct database pose: (U,)."""
        a = np.deg2rad(np.asarray(angles_deg, dtype=np.float64)[:N_JOINT_ANGLES])
        return distinct_pose_distance(self.cos, self.sin, a)

    def pose_frame_distance(self, angles_deg: np.ndarray) -> np.ndarray:
        """Eq. (6) between one pose (10 joint angles, degrees) and every database row: (N,)."""
        return self.distinct_pose_distance(angles_deg)[self.pose_of_row]

    def pose_frame_distance_numpy(self, angles_deg: np.ndarray) -> np.ndarray:
        """NumPy reference of :meth:`pose_frame_distance`, row by row (no distinct-pose sharing)."""
        a = np.deg2rad(np.asarray(angles_deg, dtype=np.float64)[:N_JOINT_ANGLES])
        cos, sin = self.cos[self.pose_of_row], self.sin[self.pose_of_row]
        # |e^{ia} - e^{ib}|^2 = 2 - 2 cos(a - b); clip guards rounding just below zero.
        c = cos * np.cos(a) + sin * np.sin(a)
        return np.sqrt(np.clip(2.0 - 2.0 * c, 0.0, None)).mean(axis=1)

    def feature_frame_distance2(self, feature: np.ndarray) -> np.ndarray:
        """Squared Euclidean distance between one 150-bin feature and every row's: (N,).

        The rows' features as stored (uint16 levels) and the sums in float32: within ~1e-4 of
        the float64 distance to ``features`` (tests/test_local_fast.py bounds it).
        """
        return feature_distance_blocked(self.feature_blocks, len(self.seq_start), feature)

    def feature_frame_distance2_rows(self, feature: np.ndarray) -> np.ndarray:
        """:meth:`feature_frame_distance2` by the row-by-row kernel (the blocked one's bitwise reference)."""
        return feature_frame_distance2(self.feature_levels, feature)

    def feature_frame_distance2_numpy(self, feature: np.ndarray) -> np.ndarray:
        """NumPy reference of :meth:`feature_frame_distance2`, in float64 on the stored levels."""
        f = np.asarray(feature, dtype=np.float32).astype(np.float64)
        return ((dequantise_features(self.feature_levels) - f) ** 2).sum(axis=1)

    def chunk_distances(self, pose_frames: list[np.ndarray],
                        feature_frames: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Chunk distances from per-frame distance vectors, oldest first.

        Parameters
        ----------
        pose_frames : list of (N,) arrays
            Per-frame pose distances of the chunk's last mp frames (mp <= m).
        feature_frames : list of (N,) arrays
            Per-frame squared feature distances of the chunk's m frames t-m+1 .. t.

        Returns
        -------
        d_x, d_s : (N,) arrays
            Mean pose distance over the chunk and Euclidean chunk feature distance.
        """
        self._check_chunk(pose_frames, feature_frames)
        P = np.ascontiguousarray(np.array(pose_frames, dtype=np.float64).reshape(-1, len(self.seq_start)))
        S = np.ascontiguousarray(np.array(feature_frames, dtype=np.float64))
        return chunk_distances(P, np.arange(len(P)), S, np.arange(len(S)), self.seq_start)

    def chunk_distances_numpy(self, pose_frames, feature_frames):
        """NumPy reference of :meth:`chunk_distances` (the kernel's test compares the two)."""
        self._check_chunk(pose_frames, feature_frames)
        rows = np.arange(len(self.seq_start))
        dx = np.zeros(len(rows))
        ds2 = np.zeros(len(rows))
        for frames, acc in ((pose_frames, dx), (feature_frames, ds2)):
            m = len(frames)
            for j in range(m):  # j = lag: frame t - j is compared with row i - j
                acc += frames[m - 1 - j][np.maximum(rows - j, self.seq_start)]
        return dx / max(len(pose_frames), 1), np.sqrt(ds2)

    def _check_chunk(self, pose_frames, feature_frames) -> None:
        m = len(feature_frames)
        if m == 0 or m > self.k or len(pose_frames) > m:
            raise PftrackError(f"a query chunk needs 1..{self.k} silhouette frames and at most as "
                               f"many poses, got {len(feature_frames)} and {len(pose_frames)}")


def _distinct_chunks(pose_of_row: np.ndarray, seq_start: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(chunk_of_row, chunk_poses): rows whose k-frame chunks hold the same distinct poses, lag by lag.

    Refined one lag at a time (the pair (chunk so far, pose at the next lag) numbered by a
    1-D np.unique), which is far quicker than np.unique over (N, k) rows at 120 fps (k = 24).
    """
    rows = np.arange(len(pose_of_row))
    ids = pose_of_row
    width = int(pose_of_row.max()) + 1
    for j in range(1, k):
        lag = pose_of_row[np.maximum(rows - j, seq_start)]
        # ids < N and lag < width <= N, so the pair's number fits an int64 for any database.
        _, ids = np.unique(ids * width + lag, return_inverse=True)
        ids = ids.ravel()
    _, first, chunk_of_row = np.unique(ids, return_index=True, return_inverse=True)
    chunk_poses = np.stack([pose_of_row[np.maximum(first - j, seq_start[first])] for j in range(k)], axis=1)
    return chunk_of_row.astype(np.int64).ravel(), np.ascontiguousarray(chunk_poses, np.int64)


def _minmax(d: np.ndarray) -> np.ndarray:
    lo, hi = d.min(), d.max()
    return (d - lo) / (hi - lo) if hi > lo else np.zeros_like(d)


def combined_distance(d_x: np.ndarray, d_s: np.ndarray, alpha: float = DEFAULT_ALPHA) -> np.ndarray:
    """Eq. (5) with both distances min-max normalised over the database (Eq. 7)."""
    return alpha * _minmax(d_x) + (1.0 - alpha) * _minmax(d_s)


def nearest(d: np.ndarray, n: int, exclude: np.ndarray | None = None) -> np.ndarray:
    """Indices of the ``n`` smallest values of ``d`` in increasing order (ties by index)."""
    if exclude is not None:
        d = np.where(exclude, np.inf, d)
    n = min(int(n), int(np.isfinite(d).sum()))
    if n <= 0:
        raise PftrackError("no database rows left to form a local region")
    # argpartition leaves the rows tied with the n-th value in no set order: those of lowest index
    # are taken, so that the region does not depend on the partition's pivots.
    v = d[np.argpartition(d, n - 1)[n - 1]]
    below = np.flatnonzero(d < v)
    part = np.concatenate([below, np.flatnonzero(d == v)[: n - len(below)]])
    return part[np.lexsort((part, d[part]))]


def nearest_distinct(d: np.ndarray, group: np.ndarray, n: int, n_groups: int) -> np.ndarray:
    """The ``n`` rows of smallest ``d`` with no two of one group, in increasing order (ties by index).

    Each group stands by its best row (``group``: (N,) ids in 0..n_groups-1, e.g. one motion frame
    rendered with several body shapes). The same rows, in the same order, as taking the
    ``n x (rows per group)`` nearest by :func:`nearest` and keeping each group's first, without
    partitioning every row: one pass finds each group's best, and only the groups are ranked.
    """
    # In row order, so that nearest's ties by position are ties by row index.
    best = np.sort(best_of_groups(d, group, n_groups))
    best = best[best >= 0]
    if not len(best):
        raise PftrackError("no database rows left to form a local region")
    return best[nearest(np.asarray(d, np.float64)[best], min(int(n), len(best)))]


class FrameDistanceCache:
    """Per-frame distance vectors of a track, each computed once and kept for k frames.

    The vectors live in two ring buffers of k rows (one per frame of a chunk),
    so a query reads them in place instead of stacking copies.
    """

    def __init__(self, index: RetrievalIndex):
        self.index = index
        n = len(index.seq_start)
        self._pose_ring = np.zeros((index.k, len(index.cos)))  # per distinct pose
        self._feat_ring = np.zeros((index.k, n))
        self._has_pose: set[int] = set()
        self._has_feat: set[int] = set()

    def _slot(self, t: int) -> int:
        return t % self.index.k

    def set_feature(self, t: int, feature: np.ndarray) -> None:
        """Record the observed silhouette feature of frame t (forgets frames t-k and older)."""
        self._feat_ring[self._slot(t)] = self.index.feature_frame_distance2(feature)
        self._has_feat = {f for f in self._has_feat if f > t - self.index.k} | {t}
        self._has_pose = {f for f in self._has_pose if f > t - self.index.k and f != t}

    def set_pose(self, t: int, angles_deg: np.ndarray) -> None:
        """Record the pose (the estimate) of frame t for the queries of later frames."""
        if t not in self._has_feat:
            raise PftrackError(f"record frame {t}'s silhouette feature before its pose")
        self._pose_ring[self._slot(t)] = self.index.distinct_pose_distance(angles_deg)
        self._has_pose.add(t)

    def query(self, t: int, prediction_deg: np.ndarray | None, alpha: float = DEFAULT_ALPHA) -> np.ndarray:
        """Combined distance (Eq. 5) of every database row to the chunk ending at frame t.

        The silhouette chunk is the recorded features of frames t-k+1..t; the
        pose chunk the recorded poses of the latest contiguous frames before t
        plus ``prediction_deg`` for frame t (the chunks are shorter at the start
        of a track). With ``prediction_deg=None`` only the silhouette chunk
        counts (re-initialisation after a loss).
        """
        k = self.index.k
        if t not in self._has_feat:
            raise PftrackError(f"no silhouette feature recorded for frame {t}")
        frames = []
        for f in range(t, t - k, -1):
            if f not in self._has_feat:
                break
            frames.append(f)
        frames.reverse()
        feat_slots = np.array([self._slot(f) for f in frames])
        ix = self.index
        if prediction_deg is None:
            _, d_s = distinct_chunk_distances(self._pose_ring, feat_slots[:0], ix.chunk_poses,
                                              ix.chunk_of_row, self._feat_ring, feat_slots, ix.seq_start)
            return _minmax(d_s)
        pose_frames = [t]
        for f in range(t - 1, frames[0] - 1, -1):
            if f not in self._has_pose:
                break
            pose_frames.append(f)
        pose_frames.reverse()
        # The prediction takes frame t's slot until set_pose(t, estimate) replaces it.
        self._pose_ring[self._slot(t)] = ix.distinct_pose_distance(prediction_deg)
        self._has_pose.discard(t)
        pose_slots = np.array([self._slot(f) for f in pose_frames])
        d_x, d_s = distinct_chunk_distances(self._pose_ring, pose_slots, ix.chunk_poses, ix.chunk_of_row,
                                            self._feat_ring, feat_slots, ix.seq_start)
        return combined_minmax(d_x, d_s, alpha)      # combined_distance, in one pass
