"""Local models: chunked retrieval (Eq. 5-7), static prior (Eq. 3), AR(2) dynamics (Eq. 8-12)."""

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from pftrack.database import MotionDatabase, SequenceInfo
from pftrack.errors import PftrackError
from pftrack.local.dynamics import fit_ar2, fit_global_ar2, region_clips
from pftrack.local.prior import fit_static_prior
from pftrack.pose import N_JOINT_ANGLES
from pftrack.local.retrieval import (FrameDistanceCache, RetrievalIndex, chunk_length,
                                     combined_distance, nearest)


def _toy_db(rng, n_seq=4, n=40):
    seqs, angles, feats = [], [], []
    for s in range(n_seq):
        t = np.arange(n)
        a = 30 * np.sin(2 * np.pi * (t / 25.0 + s / n_seq))[:, None] * rng.uniform(0.5, 1.5, 14)
        angles.append(a + rng.normal(0, 1, a.shape))
        feats.append(rng.random((n, 150)))
        seqs.append(SequenceInfo(f"m{s}/x", f"m{s}", "x", 30.0, s * n, n))
    N = n_seq * n
    return MotionDatabase(np.vstack(angles).astype(np.float32), np.zeros((N, 2), np.float32),
                          np.vstack(feats).astype(np.float32), np.repeat(np.arange(n_seq), n).astype(np.int32),
                          np.tile(np.arange(n), n_seq).astype(np.int32), np.ones((n_seq, 14), np.float32),
                          seqs, 30.0)


def _brute_force(db, q_pose, q_feat, k, alpha):
    """Eq. 5-7 straight from the paper, one row at a time."""
    N = len(db)
    dx, ds = np.zeros(N), np.zeros(N)
    for i in range(N):
        s = db.sequences[db.seq[i]]
        rows = [max(i - j, s.start) for j in range(k)][::-1]  # oldest first
        per = []
        for qa, r in zip(q_pose, rows):
            a, b = np.deg2rad(qa[:10]), np.deg2rad(db.angles[r, :10].astype(float))
            per.append(np.mean(np.sqrt((np.sin(a) - np.sin(b)) ** 2 + (np.cos(a) - np.cos(b)) ** 2)))
        dx[i] = np.mean(per)
        ds[i] = np.linalg.norm(np.concatenate([q_feat[j] - db.features[r] for j, r in enumerate(rows)]))
    nx = (dx - dx.min()) / (dx.max() - dx.min())
    ns = (ds - ds.min()) / (ds.max() - ds.min())
    return alpha * nx + (1 - alpha) * ns


def test_chunk_length_is_fps_over_5():
    assert chunk_length(120) == 24 and chunk_length(30) == 6 and chunk_length(25) == 5
    assert chunk_length(2) == 1


def test_retrieval_equals_the_paper_equations_brute_force():
    rng = np.random.default_rng(0)
    db = _toy_db(rng)
    k = 6
    index = RetrievalIndex.build(db, k)
    q_pose = rng.uniform(-40, 40, (k, 14))
    q_feat = rng.random((k, 150))
    cache = FrameDistanceCache(index)
    for t in range(k):
        cache.set_feature(100 + t, q_feat[t])
        if t < k - 1:
            cache.set_pose(100 + t, q_pose[t])
    d = cache.query(100 + k - 1, q_pose[-1], alpha=0.8)
    ref = _brute_force(db, q_pose, q_feat, k, 0.8)
    assert np.allclose(d, ref, atol=1e-6)


def test_a_database_chunk_retrieves_itself_first():
    rng = np.random.default_rng(1)
    db = _toy_db(rng)
    index = RetrievalIndex.build(db, 5)
    i = 57  # sequence 1, frame 17
    cache = FrameDistanceCache(index)
    for t in range(i - 4, i + 1):
        cache.set_feature(t, db.features[t])
        cache.set_pose(t, db.angles[t])
    d = cache.query(i, db.angles[i])
    assert nearest(d, 3)[0] == i
    # Silhouette-only query (re-initialisation) also finds it.
    assert nearest(cache.query(i, None), 1)[0] == i
    assert d.min() == 0.0 and d.max() <= 1.0 + 1e-12


def test_nearest_is_sorted_and_respects_exclusions():
    d = np.array([5.0, 1.0, 3.0, 1.0, 0.5])
    assert list(nearest(d, 3)) == [4, 1, 3]
    assert list(nearest(d, 2, exclude=np.array([0, 0, 0, 0, 1], bool))) == [1, 3]
    with pytest.raises(PftrackError):
        nearest(d, 2, exclude=np.ones(5, bool))


def test_combined_distance_normalises_each_term():
    d = combined_distance(np.array([1.0, 2.0, 3.0]), np.array([10.0, 30.0, 20.0]), alpha=0.8)
    assert np.allclose(d, [0.0, 0.8 * 0.5 + 0.2, 0.8 + 0.2 * 0.5])


def test_static_prior_matches_scipy_and_handles_the_wrap():
    rng = np.random.default_rng(2)
    cov = np.array([[25.0, 10.0], [10.0, 16.0]])
    x = rng.multivariate_normal([10.0, -20.0], cov, size=20000)
    p = fit_static_prior(x, min_std=0.0, shrinkage=0.0)
    assert np.allclose(p.mean, [10, -20], atol=0.15) and np.allclose(p.cov, cov, rtol=0.05)
    # Energy = negative log density up to a constant: differences match SciPy's logpdf.
    q = rng.normal(0, 10, (5, 2))
    ref = -multivariate_normal(p.mean, p.cov).logpdf(q)
    assert np.allclose(p.energy(q) - p.energy(q[0]), ref - ref[0])
    # Around the wrap the mean is 180 and the energy of -179 is small.
    w = fit_static_prior(np.array([[179.0], [-179.0], [178.0], [-178.0]]))
    assert abs(abs(w.mean[0]) - 180.0) < 1e-6 and w.energy(np.array([-179.5])) < 1.0


def test_singular_region_gives_finite_energy():
    same = np.tile(np.linspace(-30, 30, 10), (60, 1))
    p = fit_static_prior(same)
    assert np.isfinite(p.log_det) and np.isfinite(p.energy(same[0] + 5)).all()
    assert p.energy(same[0] + 5) == pytest.approx(0.5 * 10 * 25 / 1.0, rel=1e-6)


def test_per_angle_floor_adds_each_angles_own_variance():
    rng = np.random.default_rng(3)
    x = rng.multivariate_normal([0.0, 5.0, -5.0], [[9.0, 3.0, 0.0], [3.0, 4.0, 1.0], [0.0, 1.0, 1.0]], size=200)
    raw = fit_static_prior(x, min_std=0.0, shrinkage=0.0).cov
    floor = np.array([1.0, 2.0, 30.0])
    p = fit_static_prior(x, min_std=floor, shrinkage=0.0)
    # Only the diagonal moves, each by its own floor squared.
    assert np.allclose(p.cov, raw + np.diag(floor ** 2))
    # A vector of one value is the scalar floor.
    assert np.allclose(fit_static_prior(x, min_std=np.full(3, 2.0)).cov, fit_static_prior(x, min_std=2.0).cov)
    # A loose angle's deviation barely costs: 20 degrees off in the third angle against the first.
    d3, d1 = p.mean.copy(), p.mean.copy()
    d3[2] += 20.0
    d1[0] += 20.0
    assert p.energy(d3) < 0.1 * p.energy(d1)


def test_tracker_prior_floors_loosen_the_arms_only():
    from pftrack.pose import BONES
    from pftrack.track.tracker import TrackerSettings, _prior_floor, prior_floor_settings

    assert _prior_floor(TrackerSettings(**prior_floor_settings(True))) == 3.0      # one floor, as before
    floor = _prior_floor(TrackerSettings(prior_min_std=4.0, prior_min_std_arms=25.0))
    arms = [i for i, b in enumerate(BONES[:N_JOINT_ANGLES]) if "arm" in b]
    assert len(arms) == 4 and np.allclose(floor[arms], 25.0)
    assert np.allclose(np.delete(floor, arms), 4.0)
    # The shins' own floor, with or without the arms'.
    shins = [BONES.index("l_shin"), BONES.index("r_shin")]
    floor = _prior_floor(TrackerSettings(prior_min_std=4.0, prior_min_std_arms=None, prior_min_std_shins=9.0))
    assert np.allclose(floor[shins], 9.0) and np.allclose(np.delete(floor, shins), 4.0)
    floor = _prior_floor(TrackerSettings(prior_min_std=4.0, prior_min_std_arms=25.0, prior_min_std_shins=9.0))
    assert np.allclose(floor[shins], 9.0) and np.allclose(floor[arms], 25.0)
    assert np.allclose(np.delete(floor, arms + shins), 4.0)
    for bad in ({"prior_min_std": 0.0}, {"prior_min_std_arms": -1.0}, {"prior_min_std": float("nan")},
                {"prior_min_std_shins": 0.0}):
        with pytest.raises(PftrackError, match="floors"):
            TrackerSettings(**bad)


def _simulate_ar2(rng, A, B, n_clips, L, noise=0.3, mu=None):
    """Clips of x_t - mu = A (x_{t-1} - mu) + B (x_{t-2} - mu) + v_t (mu: the process mean)."""
    clips = []
    m = len(A)
    mu = np.zeros(m) if mu is None else np.asarray(mu, float)
    for _ in range(n_clips):
        x = np.zeros((L, m))
        x[0], x[1] = rng.normal(0, 10, m), rng.normal(0, 10, m)
        for t in range(2, L):
            x[t] = A @ x[t - 1] + B @ x[t - 2] + rng.normal(0, noise, m)
        clips.append(x + mu)
    return clips


def test_ar2_fit_recovers_a_known_model():
    rng = np.random.default_rng(3)
    th = 0.3  # a damped rotation: every angle oscillates
    A = np.array([[2 * np.cos(th) * 0.98, 0.05], [0.0, 2 * np.cos(th) * 0.98]])
    B = -0.98 ** 2 * np.eye(2)
    mu = np.array([25.0, -40.0])  # walking angles have means: a raw-angle AR(2) could not fit this
    clips = _simulate_ar2(rng, A, B, 200, 11, mu=mu)
    m = fit_ar2(clips)
    assert np.allclose(m.A, A, atol=0.03) and np.allclose(m.B, B, atol=0.03)
    assert np.allclose(m.noise.cov, 0.09 * np.eye(2) + 0.25 * np.eye(2), atol=0.05)  # Q + floor 0.5^2
    assert m.lam <= 1.0  # plenty of data: little regularisation
    x1, x2 = np.array([3.0, -2.0]), np.array([1.0, 0.5])
    c = m.center
    assert np.allclose(m.predict(x1, x2), c + m.A @ (x1 - c) + m.B @ (x2 - c) + m.intercept)
    # The fitted intercept is the one the true model implies about the fitted centre.
    assert np.allclose(c + m.intercept / (1 - np.diag(m.A + m.B)).mean(), mu, atol=1.5)
    assert m.energy(m.predict(x1, x2), x1, x2) == pytest.approx(0.0, abs=1e-12)


def test_ar2_noise_floor_per_angle():
    """One floor per angle is added in quadrature to that angle's noise only (the tracker's shins' own floor)."""
    from pftrack.track.tracker import TrackerSettings, dynamics_floor

    rng = np.random.default_rng(5)
    A, B = 1.9 * np.eye(2), -0.95 * np.eye(2)
    clips = _simulate_ar2(rng, A, B, 200, 11)
    one, per = fit_ar2(clips, noise_min_std=0.5), fit_ar2(clips, noise_min_std=np.array([0.5, 3.0]))
    assert np.allclose(per.A, one.A) and np.allclose(per.B, one.B)   # the floor is on the noise alone
    assert per.noise.cov[0, 0] == pytest.approx(one.noise.cov[0, 0])
    assert per.noise.cov[1, 1] == pytest.approx(one.noise.cov[1, 1] - 0.25 + 9.0)
    from pftrack.pose import BONES
    shins = [BONES.index("l_shin"), BONES.index("r_shin")]
    assert dynamics_floor(TrackerSettings()) == TrackerSettings().dynamics_min_std      # one floor by default
    f = dynamics_floor(TrackerSettings(dynamics_min_std=2.0, dynamics_min_std_shins=4.0))
    assert f.shape == (N_JOINT_ANGLES,) and np.allclose(f[shins], 4.0) and np.allclose(np.delete(f, shins), 2.0)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(PftrackError, match="floors"):
            TrackerSettings(dynamics_min_std_shins=bad)


def test_ar2_cross_validation_regularises_scarce_noisy_data():
    rng = np.random.default_rng(4)
    A, B = 2 * np.eye(3), -np.eye(3)
    plenty = fit_ar2(_simulate_ar2(rng, A * 0.99, B * 0.99, 300, 11, noise=0.1))
    scarce = fit_ar2(_simulate_ar2(rng, A * 0.99, B * 0.99, 3, 5, noise=3.0))
    assert scarce.lam > plenty.lam
    single = fit_ar2(_simulate_ar2(rng, A, B, 1, 11))
    assert np.allclose(np.hstack([single.A, single.B]), np.hstack([A, B]), atol=0.05)
    assert np.allclose(single.intercept, 0.0, atol=0.05)


def test_region_clips_stay_inside_their_sequence():
    starts = np.array([0] * 20 + [20] * 8)
    lens = np.array([20] * 20 + [8] * 8)
    ang = np.arange(28 * 10, dtype=float).reshape(28, 10)
    clips = region_clips(ang, starts, lens, np.array([0, 10, 19, 21, 27]), half=5)
    assert [len(c) for c in clips] == [11, 11, 11, 8, 8]
    assert clips[0][0, 0] == 0 and clips[2][-1, 0] == 190 and clips[3][0, 0] == 200


def test_global_ar2_on_a_database():
    rng = np.random.default_rng(5)
    db = _toy_db(rng, n_seq=6, n=60)
    g = fit_global_ar2(db)
    a = db.angles[:, :10].astype(float)
    pred = g.predict(a[1:59], a[0:58])
    rmse = np.sqrt(((pred - a[2:60]) ** 2).mean())
    assert rmse < 3.0  # noise std 1 per frame: a good AR(2) predicts to a few degrees


def test_chunk_kernel_equals_numpy_reference():
    rng = np.random.default_rng(6)
    db = _toy_db(rng, n_seq=5, n=30)
    index = RetrievalIndex.build(db, 7)
    for m in (1, 4, 7):
        P = [rng.random(len(db)) for _ in range(m)]
        S = [rng.random(len(db)) for _ in range(m)]
        a = index.chunk_distances(P, S)
        b = index.chunk_distances_numpy(P, S)
        assert np.allclose(a[0], b[0], rtol=1e-12) and np.allclose(a[1], b[1], rtol=1e-12)


def test_pose_distance_kernel_equals_numpy_reference():
    rng = np.random.default_rng(7)
    index = RetrievalIndex.build(_toy_db(rng), 3)
    q = rng.uniform(-180, 180, 14)
    assert np.allclose(index.pose_frame_distance(q), index.pose_frame_distance_numpy(q), rtol=1e-12)


def test_feature_distance_kernel_equals_numpy_reference():
    rng = np.random.default_rng(8)
    db = _toy_db(rng)
    index = RetrievalIndex.build(db, 3)
    f = rng.random(150)
    ref = ((db.features.astype(float) - f) ** 2).sum(axis=1)
    assert np.allclose(index.feature_frame_distance2(f), ref, rtol=1e-5)
    assert np.allclose(index.feature_frame_distance2_numpy(f), ref, rtol=1e-5)
