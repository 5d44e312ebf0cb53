"""Numerical edge cases: the ±180 wrap, singular and tiny local regions, overflowing
annealing weights, collapsed particle sets, poses far outside the image, and the
marking of the affected frames in a track's ``status`` (``no_silhouette``, ``lost``,
``reinit``; a degenerate search is ``lost``).

No NaN or inf may reach an output: energies, weights, predictions and search
results stay finite (an invalid pose gets the finite ``invalid_energy``), and
``poses.csv`` holds finite numbers or empty cells.
"""

from __future__ import annotations

import numpy as np
import pytest

from fuzz_helpers import time_limit
from pftrack.angles import angle_diff_deg, circular_mean_deg, interp_circular_deg, wrap_deg
from pftrack.local.dynamics import fit_ar2
from pftrack.local.prior import fit_static_prior
from pftrack.track.apf import annealed_search, solve_beta
from pftrack.track.resampling import effective_sample_size, normalise_log_weights

rng0 = np.random.default_rng(0)


def _walk_angles(n=40, m=10, seed=0):
    """Smooth angle series near 0 (a walking-like oscillation per joint)."""
    r = np.random.default_rng(seed)
    t = np.arange(n)[:, None]
    return 20 * np.sin(2 * np.pi * t / 33 + r.uniform(0, 6, m)) + r.normal(0, 0.5, (n, m))


# --------------------------------------------------------------------------- ±180 wrap

def test_angle_helpers_across_the_wrap():
    assert wrap_deg(180.0) == 180.0 and wrap_deg(-180.0) == 180.0 and wrap_deg(540.0) == 180.0
    assert angle_diff_deg(179.0, -179.0) == pytest.approx(-2.0)
    assert angle_diff_deg(-179.0, 179.0) == pytest.approx(2.0)
    assert circular_mean_deg(np.array([179.0, -179.0])) == pytest.approx(180.0)
    assert circular_mean_deg(np.array([170.0, -150.0])) == pytest.approx(-170.0)
    got = interp_circular_deg([0.5], [0.0, 1.0], np.array([170.0, -170.0]))
    assert float(np.ravel(got)[0]) == pytest.approx(180.0)
    a = np.linspace(-720, 720, 1001)
    w = wrap_deg(a)
    assert ((w > -180) & (w <= 180)).all() and np.allclose(np.cos(np.deg2rad(w - a)), 1.0)


@pytest.mark.parametrize("shift", [180.0, 175.0, -178.0])
def test_static_prior_same_across_the_wrap(shift):
    """A region straddling ±180 gives the rotated mean, the same covariance and the same energies."""
    a = _walk_angles()
    near0 = fit_static_prior(a)
    wrapped = fit_static_prior(wrap_deg(a + shift))
    np.testing.assert_allclose(angle_diff_deg(wrapped.mean, wrap_deg(near0.mean + shift)), 0, atol=1e-9)
    np.testing.assert_allclose(wrapped.cov, near0.cov, rtol=1e-9, atol=1e-9)
    q = _walk_angles(5, seed=1)
    np.testing.assert_allclose(wrapped.energy(wrap_deg(q + shift)), near0.energy(q), rtol=1e-9)


@pytest.mark.parametrize("shift", [180.0, 172.0])
def test_ar2_same_across_the_wrap(shift):
    """AR(2) clips straddling ±180 give the same fit as the same clips rotated away from it."""
    a = _walk_angles(60)
    clips = [a[k:k + 11] for k in range(0, 50, 5)]
    clips_w = [wrap_deg(c + shift) for c in clips]
    m0, mw = fit_ar2(clips), fit_ar2(clips_w)
    assert mw.lam == m0.lam
    np.testing.assert_allclose(mw.noise.cov, m0.noise.cov, rtol=1e-6, atol=1e-6)
    x1, x2 = a[30], a[29]
    pred0 = m0.predict(x1, x2)
    predw = mw.predict(wrap_deg(x1 + shift), wrap_deg(x2 + shift))
    assert np.isfinite(predw).all()
    np.testing.assert_allclose(angle_diff_deg(predw, wrap_deg(pred0 + shift)), 0, atol=1e-6)
    # Energies of the true next pose under each model are equal.
    np.testing.assert_allclose(mw.energy(wrap_deg(a[31] + shift), wrap_deg(x1 + shift), wrap_deg(x2 + shift)),
                               m0.energy(a[31], x1, x2), rtol=1e-5, atol=1e-6)


# --------------------------------------------------------------------------- singular / tiny regions

def test_singular_region_gives_finite_energies():
    """60 identical poses: zero covariance, regularised to a finite, invertible prior."""
    pose = _walk_angles(1)[0]
    prior = fit_static_prior(np.tile(pose, (60, 1)))
    assert np.isfinite(prior.cov).all() and np.isfinite(prior.precision).all()
    assert np.isfinite(prior.log_det)
    e = prior.energy(np.vstack([pose, pose + 5, pose + 179.9, -pose]))
    assert np.isfinite(e).all() and e[0] == pytest.approx(0.0, abs=1e-12)
    # One joint frozen, the others moving: still finite.
    a = _walk_angles(60)
    a[:, 3] = 12.0
    assert np.isfinite(fit_static_prior(a).energy(a)).all()


def test_single_pose_region():
    prior = fit_static_prior(_walk_angles(1))
    assert np.isfinite(prior.energy(_walk_angles(3))).all()


@pytest.mark.parametrize("clips", [
    "one clip of 11", "one clip of 3", "clips of 3", "identical poses", "mixed lengths"])
def test_tiny_regions_for_the_ar_fit(clips):
    a = _walk_angles(30)
    c = {"one clip of 11": [a[:11]],
         "one clip of 3": [a[:3]],
         "clips of 3": [a[k:k + 3] for k in range(0, 12, 3)],
         "identical poses": [np.tile(a[0], (11, 1)) for _ in range(4)],
         "mixed lengths": [a[:2], a[5:8], a[10:21]]}[clips]
    model = fit_ar2(c)
    for M in (model.A, model.B, model.noise.cov, model.noise.precision):
        assert np.isfinite(M).all()
    y = model.predict(a[20], a[19])
    assert np.isfinite(y).all()
    assert np.isfinite(model.energy(a[21], a[20], a[19]))


def test_ar_fit_with_no_usable_clip_is_a_clear_error():
    from pftrack.errors import PftrackError

    with pytest.raises(PftrackError):
        fit_ar2([_walk_angles(2)])


# --------------------------------------------------------------------------- annealing weights

NASTY_ENERGIES = [
    np.array([1e300, 1.0, 2.0, np.inf, -np.inf, np.nan]),
    np.array([1e300, 1e300, 1e300]),
    np.array([np.inf, np.inf, np.inf]),
    np.array([np.nan, np.nan]),
    np.array([-np.inf, 1.0, 2.0]),
    np.array([1e308, -1e308, 0.0]),
    np.array([5.0, 5.0, 5.0, 5.0]),
    np.array([0.0, 1e-300, 1e300]),
]


@pytest.mark.parametrize("e", NASTY_ENERGIES, ids=lambda e: ",".join(map(str, e)))
def test_normalise_log_weights_is_finite(e):
    with np.errstate(all="ignore"):
        cases = (-e, e, -1e300 * e)
    for log_w in cases:
        with np.errstate(all="ignore"):
            w = normalise_log_weights(log_w)
        assert np.isfinite(w).all() and (w >= 0).all()
        assert w.sum() == pytest.approx(1.0)
        assert 1.0 <= effective_sample_size(w) <= len(w) + 1e-9


@pytest.mark.parametrize("e", NASTY_ENERGIES, ids=lambda e: ",".join(map(str, e)))
def test_solve_beta_is_finite(e):
    with np.errstate(all="ignore"), time_limit(5.0):
        beta = solve_beta(e, 0.5 * len(e))
    assert np.isfinite(beta) and beta >= 0.0


def test_solve_beta_reaches_the_target_ess():
    e = np.random.default_rng(1).exponential(3.0, 200)
    beta = solve_beta(e, 100)
    ess = effective_sample_size(normalise_log_weights(-beta * (e - e.min())))
    assert ess == pytest.approx(100, rel=1e-3)


# --------------------------------------------------------------------------- collapsed particle sets

def _search(objective, seed=0, **kw):
    mean = np.zeros(16)
    mean[14:] = [100.0, 80.0]
    cov = np.diag(np.r_[np.full(14, 4.0), 1.0, 1.0])
    return annealed_search(objective, mean, cov, np.random.default_rng(seed), n_particles=40, n_layers=4, **kw)


def _check_finite(r):
    for v in (r.state, r.mean, r.std, np.asarray(r.betas, float)):
        assert np.isfinite(v).all()
    assert np.isfinite(r.energy)


def test_flat_objective_is_flagged_degenerate():
    r = _search(lambda x: np.full(len(x), 7.0))
    _check_finite(r)
    assert r.degenerate
    assert r.energy == 7.0


def test_all_invalid_but_one():
    """inf everywhere except one extra particle: the search keeps that one, finitely."""
    target = np.zeros(16)
    target[14:] = [100.0, 80.0]

    def objective(x):
        e = np.full(len(x), np.inf)
        e[np.all(x == target, axis=1)] = 3.0
        return e

    r = _search(objective, extra=target[None])
    _check_finite(r)
    np.testing.assert_array_equal(r.state, target)
    assert r.energy == 3.0


def test_all_invalid_is_flagged_and_keeps_a_finite_state():
    """Every particle invalid: the search says so (degenerate, energy +inf) with finite states;
    the tracker then marks the frame lost and writes no energy (an empty cell)."""
    r = _search(lambda x: np.full(len(x), np.inf))
    assert r.degenerate and r.energy == np.inf
    for v in (r.state, r.mean, r.std):
        assert np.isfinite(v).all()


def test_nan_energies_do_not_poison_the_search():
    def objective(x):
        e = np.sum(x[:, :10] ** 2, axis=1)
        e[::3] = np.nan
        e[1::7] = 1e300
        return e

    with np.errstate(all="ignore"):
        r = _search(objective)
    _check_finite(r)
    assert r.energy < 1e300


# --------------------------------------------------------------------------- poses far outside the image

@pytest.fixture(scope="module")
def scorer():
    from pftrack.body.score import PoseScorer
    from pftrack.evaluation.sequences import render_validation_sequence
    from pftrack.render.shapes import get_shape
    from pftrack.synthetic import synthetic_walk

    seq = render_validation_sequence(synthetic_walk(n_frames=2, fps=30.0), get_shape("m_average"), 30.0,
                                     height_px=100.0)
    return PoseScorer(seq.masks[0], seq.bodies["deformable"]), seq.truth[0]


@pytest.mark.parametrize("edit", ["root +1e9", "root -1e9", "root nan", "root inf", "angle nan",
                                  "angle 1e300", "root 1e300", "all nan"])
def test_far_outside_poses_get_the_invalid_energy(scorer, edit):
    sc, truth = scorer
    s = truth.copy()
    what, val = edit.split()
    v = {"+1e9": 1e9, "-1e9": -1e9, "nan": np.nan, "inf": np.inf, "1e300": 1e300}[val]
    if what == "root":
        s[14:] = v
    elif what == "angle":
        s[2] = v
    else:
        s[:] = v
    e = sc.score(np.vstack([truth, s]))
    assert np.isfinite(e).all()
    assert e[0] < sc.invalid_energy
    if what != "angle" or val == "nan":
        assert e[1] == sc.invalid_energy
    else:
        assert e[1] <= sc.invalid_energy


# --------------------------------------------------------------------------- the affected frame is marked

TRACK_FPS = 30.0
TRACK_FRAMES = 12


@pytest.fixture(scope="module")
def walk_case():
    """A short rendered walk and a small database of three other walks."""
    from conftest import synthetic_track_case

    return synthetic_track_case(TRACK_FRAMES, TRACK_FPS)


def _track(walk_case, masks, method="apf", scorer_factory=None):
    from pftrack.track.tracker import Tracker, TrackerSettings

    db, seq = walk_case
    settings = TrackerSettings(method=method, particles=100, layers=4, region_size=20, max_evals=120)
    tracker = Tracker(db, seq.bodies["deformable"], settings, seed=1, scorer_factory=scorer_factory)
    return tracker.track(iter(masks), seq.truth[:2])


def _joint_error(result, truth):
    return np.abs(angle_diff_deg(result.states[:, :10], truth[:, :10])).mean(axis=1)


def _csv_rows(result):
    """poses.csv text of a track, parsed back into cells by the csv module (not by pftrack)."""
    import csv
    import io

    from pftrack.posesio import format_poses_csv

    rows = list(csv.reader(io.StringIO(format_poses_csv(result.to_table(TRACK_FPS)))))
    return rows[0], rows[1:]


def _check_csv_finite(result):
    """No NaN or inf text anywhere; a frame with a finite state has every angle and joint cell a finite number."""
    header, rows = _csv_rows(result)
    assert len(rows) == len(result.states)
    value_cols = [i for i, c in enumerate(header) if c.endswith("_deg") and "_std_" not in c
                  or c.endswith("_x") or c.endswith("_y")]
    for t, row in enumerate(rows):
        assert not any(c.strip().lower() in ("nan", "inf", "-inf", "infinity") for c in row), row
        if np.isfinite(result.states[t]).all():
            assert all(row[i] != "" and np.isfinite(float(row[i])) for i in value_cols), t
            energy = row[header.index("energy")]
            assert energy == "" or np.isfinite(float(energy))
        else:
            assert row[header.index("status")] == "no_silhouette"


def test_clean_track_is_all_ok(walk_case):
    """The reference for the tests below: the unmodified walk tracks with no frame left lost.

    With the Huber priors (robust_k = 5) this seed's search misses frame 11 (E_lik 7.3 against 0.31 at the
    true pose); the loss is detected and the re-initialisation recovers it (error 2.57 deg over the
    track, against 3.98 deg with Gaussian priors and every frame ok), so a recovered frame is allowed.
    """
    _, seq = walk_case
    r = _track(walk_case, seq.masks)
    assert "lost" not in r.status and r.status.count("ok") >= TRACK_FRAMES - 1
    assert _joint_error(r, seq.truth)[2:].mean() < 6.0
    _check_csv_finite(r)


def test_empty_mask_mid_sequence_is_no_silhouette_and_tracking_resumes(walk_case):
    _, seq = walk_case
    masks = seq.masks.copy()
    masks[5] = 0
    r = _track(walk_case, masks)
    assert r.status[5] == "no_silhouette"
    assert np.isnan(r.states[5]).all() and np.isnan(r.joints[5]).all() and np.isnan(r.energy[5])
    assert r.status[:5] == ["ok"] * 5 and all(s in ("ok", "relabel", "coast", "lost", "reinit") for s in r.status[6:])
    # Tracking resumes from frames 3 and 4: the next frame is found (measured 3.3 deg, the clean
    # track 5.2 deg there; frames 8-9 of this track are re-initialised with the legs swapped).
    assert r.status[6] == "ok" and np.isfinite(r.states[6:]).all()
    assert _joint_error(r, seq.truth)[6] < 8.0
    _check_csv_finite(r)


def test_a_different_silhouette_is_lost_or_reinit(walk_case):
    """Frame 7 replaced by a filled rectangle (no pose explains it): marked, and the track goes on."""
    _, seq = walk_case
    masks = seq.masks.copy()
    h, w = masks.shape[1:]
    masks[7] = 0
    masks[7, h // 8: h - h // 8, : w // 2] = 1
    r = _track(walk_case, masks)
    assert r.status[7] in ("coast", "lost", "reinit"), r.status   # coasted first (docs/tracking.md, "Loss")
    assert r.status[:7] == ["ok"] * 7
    assert np.isfinite(r.states).all()
    _check_csv_finite(r)


@pytest.mark.parametrize("method,bad,frame", [("apf", np.inf, 2), ("apf", np.inf, 8), ("apf", np.nan, 8),
                                              ("optimizer", np.inf, 2)])
def test_degenerate_search_is_marked_lost(walk_case, method, bad, frame):
    """Every candidate of one frame invalid (the likelihood +inf or NaN everywhere): the search is
    degenerate, re-initialisation cannot help (it sees the same likelihood), the frame is `lost`
    with a finite state and an empty energy cell. Frame 2 is before the running energy level exists
    (3 good frames), so only the degenerate flag can mark it."""
    from pftrack.body.score import PoseScorer

    _, seq = walk_case
    calls = iter(range(10 ** 6))

    def factory(mask, body):
        score = PoseScorer(mask, body).score
        if next(calls) == frame:     # one call per frame, in order
            return lambda s: np.full(len(np.atleast_2d(s)), bad)
        return score

    with np.errstate(invalid="ignore"):
        r = _track(walk_case, seq.masks, method=method, scorer_factory=factory)
    assert r.status[frame] == "lost", r.status
    assert np.isfinite(r.states[frame]).all() and not np.isfinite(r.energy[frame])
    assert all(s in ("ok", "relabel", "coast", "lost", "reinit") for s in r.status) and np.isfinite(r.states).all()
    _check_csv_finite(r)
    header, rows = _csv_rows(r)
    assert rows[frame][header.index("energy")] == "" and rows[frame][header.index("status")] == "lost"
