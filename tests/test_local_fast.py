"""The per-frame fast paths of the local models against plain NumPy references.

The tracker's retrieval shares pose distances among the body shapes of one motion
frame and reads the features in a blocked layout; the AR(2) fit cross-validates
with batched solves. Each is compared here with a straightforward NumPy version
of the same arithmetic (np.cumsum for the sequential sums, np.argsort for the
region, np.linalg.lstsq for the regularised least squares).
"""

import numpy as np
import pytest

from pftrack.database import MotionDatabase, SequenceInfo
from pftrack.local._kernels import (FEATURE_BLOCK, FEATURE_LEVELS, block_features, distinct_chunk_distances,
                                    feature_distance_blocked, feature_frame_distance2, quantise_features)
from pftrack.local.dynamics import (DEFAULT_LAMBDAS, clip_matrices, constant_velocity, fit_ar2,
                                    region_clips)
from pftrack.local.retrieval import (FrameDistanceCache, RetrievalIndex, combined_distance, nearest,
                                    nearest_distinct)


def _shaped_db(rng, lengths=(40, 9, 25, 3), shapes=3):
    """Motions x body shapes as a real database has them: one motion's angles in every
    shape's sequence, each shape's own features; sequences shorter than a chunk and a clip."""
    seqs, angles, feats, seq_id, frame = [], [], [], [], []
    start = 0
    for m, n in enumerate(lengths):
        t = np.arange(n)
        a = (30 * np.sin(2 * np.pi * (t / 25.0 + m / 4))[:, None] * rng.uniform(0.5, 1.5, 14)
             + rng.normal(0, 1, (n, 14))).astype(np.float32)
        for s in range(shapes):
            seqs.append(SequenceInfo(f"m{m}/s{s}", f"m{m}", f"s{s}", 30.0, start, n))
            angles.append(a)
            feats.append(rng.random((n, 150)).astype(np.float32))
            seq_id.append(np.full(n, len(seqs) - 1))
            frame.append(t)
            start += n
    N = start
    # Fortran order, as MotionDatabase.load gives the angles.
    return MotionDatabase(np.asfortranarray(np.vstack(angles)), np.zeros((N, 2), np.float32),
                          np.vstack(feats), np.concatenate(seq_id).astype(np.int32),
                          np.concatenate(frame).astype(np.int32), np.ones((len(seqs), 14), np.float32),
                          seqs, 30.0)


def _pose_distance_reference(db, angles_deg):
    """Eq. (6) row by row from the database's own angles (no sharing between rows)."""
    a = np.deg2rad(np.asarray(angles_deg, float)[:10])
    b = np.deg2rad(db.angles[:, :10].astype(float))
    c = np.cos(b) * np.cos(a) + np.sin(b) * np.sin(a)
    return np.sqrt(np.clip(2.0 - 2.0 * c, 0.0, None)).mean(axis=1)


def _feature_distance_reference(db, feature):
    """The kernels' exact arithmetic in NumPy: the stored uint16 levels against the float32
    feature, float32 squares summed in order along each row."""
    e = (quantise_features(db.features).astype(np.float32) * np.float32(1.0 / FEATURE_LEVELS)
         - np.asarray(feature, np.float32))
    return np.cumsum(e * e, axis=1, dtype=np.float32)[:, -1].astype(np.float64)


def _chunk_reference(db, pose_rows, feat_rows):
    """Chunk distances by plain indexing: lag j pairs frame t - j with row max(i - j, start)."""
    starts = np.array([s.start for s in db.sequences])[db.seq]
    i = np.arange(len(db))
    dx = np.zeros(len(db))
    for j, row in enumerate(pose_rows[::-1]):
        dx += row[np.maximum(i - j, starts)]
    ds2 = np.zeros(len(db))
    for j, row in enumerate(feat_rows[::-1]):
        ds2 += row[np.maximum(i - j, starts)]
    return (dx / len(pose_rows) if pose_rows else dx), np.sqrt(ds2)


def test_distinct_poses_are_shared_by_the_shapes_only():
    db = _shaped_db(np.random.default_rng(0))
    index = RetrievalIndex.build(db, 6)
    assert len(index.cos) == 40 + 9 + 25 + 3          # one per motion frame, not per shape
    a = np.deg2rad(db.angles[:, :10].astype(float))
    assert np.array_equal(index.cos[index.pose_of_row], np.cos(a))
    assert np.array_equal(index.sin[index.pose_of_row], np.sin(a))
    # Rows of one distinct chunk have the same distinct pose at every lag.
    starts = np.array([s.start for s in db.sequences])[db.seq]
    i = np.arange(len(db))
    for j in range(6):
        assert np.array_equal(index.chunk_poses[index.chunk_of_row, j],
                              index.pose_of_row[np.maximum(i - j, starts)])


@pytest.mark.parametrize("n_rows", [1, FEATURE_BLOCK - 1, FEATURE_BLOCK, 3 * FEATURE_BLOCK + 5])
def test_blocked_feature_distance_is_bitwise_the_row_kernel_and_the_numpy_sum(n_rows):
    rng = np.random.default_rng(n_rows)
    levels = quantise_features(rng.random((n_rows, 150)))
    f = rng.random(150)
    fast = feature_distance_blocked(block_features(levels), n_rows, f)
    assert np.array_equal(fast, feature_frame_distance2(levels, f))
    # The same float32 arithmetic in NumPy, summed in order along each row.
    e = levels.astype(np.float32) * np.float32(1.0 / FEATURE_LEVELS) - f.astype(np.float32)
    assert np.array_equal(fast, np.cumsum(e * e, axis=1, dtype=np.float32)[:, -1].astype(np.float64))


def test_stored_feature_distance_is_within_its_quantisation_bound_of_the_exact_one():
    # |sum (e - q)^2 - sum e^2| <= 2 q_max sum |e| + d q_max^2 for per-value errors |q| <= q_max,
    # plus float32's rounding of the sum; near rows (small e) are where a loose bound would show.
    rng = np.random.default_rng(3)
    feats = rng.random((500, 150)).astype(np.float32)
    f = feats[7] + rng.normal(0, 1e-3, 150)                      # one row very near the query
    exact = ((feats.astype(np.float64) - f.astype(np.float32)) ** 2).sum(axis=1)
    got = feature_distance_blocked(block_features(quantise_features(feats)), len(feats), f)
    q_max = 0.5 / FEATURE_LEVELS + 1e-7                           # half a level, float32's own step
    e_abs = np.abs(feats.astype(np.float64) - f.astype(np.float32)).sum(axis=1)
    bound = 2 * q_max * e_abs + 150 * q_max ** 2 + 2e-5 * exact
    assert np.all(np.abs(got - exact) <= bound)
    assert np.argmin(got) == 7 and np.all(got >= 0)


def test_distinct_chunk_kernel_equals_per_row_chunks():
    rng = np.random.default_rng(1)
    db = _shaped_db(rng)
    k = 6
    index = RetrievalIndex.build(db, k)
    U, N = len(index.cos), len(db)
    pose_ring, feat_ring = rng.random((k, U)), rng.random((k, N))
    for m, mp in ((1, 0), (1, 1), (4, 2), (6, 6), (6, 0)):
        fs, ps = rng.permutation(k)[:m], rng.permutation(k)[:mp]
        dx, ds = distinct_chunk_distances(pose_ring, ps, index.chunk_poses, index.chunk_of_row,
                                          feat_ring, fs, index.seq_start)
        rx, rs = _chunk_reference(db, [pose_ring[s][index.pose_of_row] for s in ps], [feat_ring[s] for s in fs])
        assert np.array_equal(dx, rx) and np.array_equal(ds, rs)


def test_tracker_queries_and_regions_equal_the_numpy_reference():
    """The cache's queries (the tracker's path) against distances recomputed from the database,
    and the region against np.argsort, along a track with gaps in its estimates."""
    rng = np.random.default_rng(2)
    db = _shaped_db(rng)
    k = 6
    index = RetrievalIndex.build(db, k)
    cache = FrameDistanceCache(index)
    seq = db.sequences[0]
    feats, poses = {}, {}
    for t in range(20):
        r = seq.start + t
        feats[t] = db.features[r].astype(float) + rng.normal(0, 0.05, 150)
        cache.set_feature(t, feats[t])
        pred = db.angles[r].astype(float) + rng.normal(0, 3, 14)
        frames = [f for f in range(t - k + 1, t + 1) if f in feats]
        S = [_feature_distance_reference(db, feats[f]) for f in frames]
        _, ds = _chunk_reference(db, [], S)
        got = cache.query(t, None)
        assert np.allclose(got, (ds - ds.min()) / (ds.max() - ds.min()), rtol=0, atol=1e-12)
        # The pose chunk: the latest contiguous estimates before t, then the prediction.
        pf = []
        for f in range(t - 1, frames[0] - 1, -1):
            if f not in poses:
                break
            pf.append(f)
        P = [_pose_distance_reference(db, poses[f]) for f in pf[::-1]] + [_pose_distance_reference(db, pred)]
        dx, ds = _chunk_reference(db, P, S)
        ref = combined_distance(dx, ds, 0.8)
        got = cache.query(t, pred, alpha=0.8)
        assert np.allclose(got, ref, rtol=0, atol=1e-12)
        n = 30
        assert np.array_equal(nearest(got, n), np.argsort(ref, kind="stable")[:n])
        if t % 7 != 3:  # some frames keep no estimate: the next pose chunk restarts after them
            poses[t] = pred + rng.normal(0, 1, 14)
            cache.set_pose(t, poses[t])


def _fit_reference(clips, lambdas=DEFAULT_LAMBDAS, folds=5):
    """(C, lam, cv_error) by np.linalg.lstsq of the augmented system, clip by clip, fold by fold.

    min ||U - C V||^2 + lam ||C - C0||^2 is the least squares of [U, sqrt(lam) C0] against
    C [V, sqrt(lam) I]; folds take every usable clip in turn.
    """
    from pftrack.angles import circular_mean_deg

    usable = [np.asarray(c, float) for c in clips if len(c) >= 3]
    center = circular_mean_deg(np.vstack(usable), axis=0)
    U, V, group = clip_matrices(clips, center)
    m, m2 = U.shape[0], V.shape[0]
    C0 = constant_velocity(m)

    def solve(Ut, Vt, lam):
        X = np.hstack([Vt, np.sqrt(lam) * np.eye(m2)])
        Y = np.hstack([Ut, np.sqrt(lam) * C0])
        return np.linalg.lstsq(X.T, Y.T, rcond=None)[0].T

    ids = list(dict.fromkeys(group))
    nf = min(folds, len(ids))
    fold = np.array([ids.index(g) % nf for g in group])
    errs = [sum(((U[:, fold == f] - solve(U[:, fold != f], V[:, fold != f], lam) @ V[:, fold == f]) ** 2).sum()
                for f in range(nf)) / U.size for lam in lambdas]
    lam = lambdas[int(np.argmin(errs))]
    return solve(U, V, lam), lam, min(errs), center


def test_ar2_fit_equals_least_squares_reference():
    rng = np.random.default_rng(3)
    db = _shaped_db(rng, lengths=(60, 45, 30), shapes=2)
    starts = np.array([s.start for s in db.sequences], np.int64)[db.seq]
    lens = np.array([s.n_frames for s in db.sequences], np.int64)[db.seq]
    A = db.angles.astype(np.float64)
    for n in (3, 7, 60):
        rows = rng.choice(len(db), n, replace=False)
        clips = region_clips(A, starts, lens, rows)
        model = fit_ar2(clips)
        C, lam, cv, center = _fit_reference(clips)
        assert model.lam == lam
        assert np.allclose(model.center, center, rtol=0, atol=1e-12)
        assert np.allclose(np.hstack([model.A, model.B, model.intercept[:, None]]), C, rtol=0, atol=1e-7)
        assert model.cv_error == pytest.approx(cv, rel=1e-9)


def test_ar2_fit_of_equal_clips_equals_the_general_path():
    """Equal-length clips take the stacked path; one clip of another length forces the loop
    (clip_matrices); both must give the same model for the same columns."""
    rng = np.random.default_rng(4)
    clips = [np.cumsum(rng.normal(0, 2, (11, 10)), axis=0) + 170 for _ in range(12)]  # near the wrap
    fast = fit_ar2(clips)
    slow = fit_ar2(clips + [np.zeros((2, 10))])   # a 2-pose clip is unusable: same columns, loop path
    assert fast.lam == slow.lam and fast.cv_error == slow.cv_error
    for f in ("A", "B", "center", "intercept"):
        assert np.array_equal(getattr(fast, f), getattr(slow, f)), f
    assert np.array_equal(fast.noise.cov, slow.noise.cov)
    as_array = fit_ar2(np.stack(clips))
    assert np.allclose(as_array.A, fast.A, rtol=0, atol=1e-12)


def test_region_clips_equal_a_loop_over_rows():
    rng = np.random.default_rng(5)
    db = _shaped_db(rng)
    starts = np.array([s.start for s in db.sequences], np.int64)[db.seq]
    lens = np.array([s.n_frames for s in db.sequences], np.int64)[db.seq]
    A = db.angles.astype(np.float64)
    rows = np.concatenate([rng.choice(len(db), 40, replace=False), starts[[0, 5, -1]], starts[[2]] + lens[[2]] - 1])
    got = region_clips(A, starts, lens, rows, half=5)
    for r, c in zip(rows, got):
        s, n = starts[r], lens[r]
        lo = r - 5
        lo = max(s, min(lo, s + n - 11))          # shifted to fit inside its sequence
        assert np.array_equal(c, A[lo:min(lo + 11, s + n), :10])


def _nearest_distinct_reference(d, group, n):
    """Every row sorted by (d, index), each group's first kept, the first n: np.lexsort alone."""
    order = np.lexsort((np.arange(len(d)), d))
    order = order[np.isfinite(d[order])]
    _, first = np.unique(group[order], return_index=True)
    return order[np.sort(first)][:n]


@pytest.mark.parametrize("seed", range(6))
def test_nearest_distinct_is_the_best_row_of_each_group_in_order(seed):
    rng = np.random.default_rng(seed)
    n_rows = int(rng.integers(50, 3000))
    group = rng.integers(0, max(2, n_rows // int(rng.integers(1, 16))), n_rows)
    group = np.unique(group, return_inverse=True)[1].ravel()
    d = np.round(rng.random(n_rows), int(rng.integers(1, 4)))      # many ties
    d[rng.random(n_rows) < 0.02] = np.inf
    d[rng.random(n_rows) < 0.01] = np.nan
    for n in (1, 7, 60, n_rows):
        got = nearest_distinct(d, group, n, int(group.max()) + 1)
        assert np.array_equal(got, _nearest_distinct_reference(d, group, n))
    assert len(set(group[got].tolist())) == len(got)


def test_nearest_distinct_equals_the_candidates_rule_on_a_shaped_database():
    """The tracker's former rule: the n x (shapes) nearest rows, each motion frame's first."""
    rng = np.random.default_rng(9)
    db = _shaped_db(rng, shapes=4)
    key = db.seq // 4 * 1000 + db.frame        # _shaped_db: shapes of one motion are consecutive sequences
    group = np.unique(key, return_inverse=True)[1].ravel()
    for _ in range(5):
        d = rng.random(len(db))
        cand = nearest(d, 10 * 4)
        _, first = np.unique(key[cand], return_index=True)
        assert np.array_equal(nearest_distinct(d, group, 10, int(group.max()) + 1), cand[np.sort(first)][:10])
