"""The posing kernels (pftrack.body._posing via skinning.pose_roi) against the NumPy posing, and PoseScorer's
energies against the NumPy route (model.pose -> Roi.to_roi -> SilhouetteLikelihood.score)."""

from __future__ import annotations

import numpy as np
import pytest

from pftrack.body import PoseScorer
from pftrack.body.skinning import pose_roi
from pftrack.likelihood import Roi

SHAPES = ("m_average", "holdout", "unseen")


def _sequence(shape_name: str, n: int = 6):
    from pftrack.evaluation.sequences import render_validation_sequence
    from pftrack.gait.model import load_default_gait_model
    from pftrack.gait.sample import sample_walk
    from pftrack.render.shapes import get_shape, holdout_shape, unseen_shapes

    shape = {"holdout": holdout_shape, "unseen": lambda: unseen_shapes()[0]}.get(
        shape_name, lambda: get_shape(shape_name))()
    walk = sample_walk(load_default_gait_model(), n, 30.0, np.random.default_rng([7, len(shape_name)]))
    return render_validation_sequence(walk, shape, 30.0, height_px=180, kinds=("deformable", "cardboard"))


@pytest.fixture(scope="module")
def seqs():
    return {name: _sequence(name) for name in SHAPES}


def _models(seq):
    """The sequence's two models, and a rescaled, widened deformable one (another binding's numbers)."""
    dm, cm = seq.bodies["deformable"], seq.bodies["cardboard"]
    return [dm, cm, dm.scaled(0.7).widened(1.2), cm.scaled(1.3)]


def _states(truth, n: int, rng, spread: float = 8.0) -> np.ndarray:
    s = truth[rng.integers(0, len(truth), n)].copy()
    s[:, :14] += rng.normal(0.0, spread, (n, 14))
    s[:, 14:] += rng.normal(0.0, 5.0, (n, 2))
    return s


def _reference(model, states, roi: Roi) -> np.ndarray:
    with np.errstate(invalid="ignore", over="ignore"):
        return roi.to_roi(model.pose(states))


def _close(a, b, rel=1e-12):
    # Vertices are O(100) px: agreement to a few ulps of the coordinates' size.
    tol = rel * max(1.0, float(np.nanmax(np.abs(b)))) if b.size else 0.0
    np.testing.assert_allclose(a, b, rtol=0, atol=tol)


@pytest.mark.parametrize("shape_name", SHAPES)
@pytest.mark.parametrize("n", [1, 2, 17, 150])
def test_kernel_matches_numpy_posing_and_roi_map(seqs, shape_name, n):
    seq = seqs[shape_name]
    rng = np.random.default_rng([n, len(shape_name)])
    for model in _models(seq):
        s = _states(seq.truth, n, rng)
        roi = Roi(offset=tuple(rng.uniform(-50, 300, 2)), scale=float(rng.uniform(0.3, 2.0)), shape=(120, 80))
        got, finite = pose_roi(model, s, roi.offset, roi.scale)
        ref = _reference(model, s, roi)
        assert got.shape == ref.shape and got.dtype == np.float64 and finite.dtype == bool and finite.all()
        _close(got, ref)
        # Identity map: the model's own pixels, as model.pose gives them.
        _close(pose_roi(model, s)[0], model.pose(s))


def test_unwrapped_and_extreme_angles(seqs):
    seq = seqs["holdout"]
    rng = np.random.default_rng(3)
    roi = Roi(offset=(10.0, -20.0), scale=0.55, shape=(120, 80))
    for model in _models(seq):
        s = _states(seq.truth, 40, rng)
        turns = rng.integers(-3, 4, (40, 14)) * 360.0
        unwrapped = s.copy()
        unwrapped[:, :14] += turns
        wild = s.copy()
        wild[:, :14] = rng.uniform(-1e4, 1e4, (40, 14))
        for st in (unwrapped, wild):
            _close(pose_roi(model, st, roi.offset, roi.scale)[0], _reference(model, st, roi))
        # Whole turns move no vertex beyond the rounding of sin/cos of larger arguments.
        np.testing.assert_allclose(pose_roi(model, unwrapped, roi.offset, roi.scale)[0],
                                   pose_roi(model, s, roi.offset, roi.scale)[0], rtol=0, atol=1e-9)


def test_non_finite_rows_are_nan_and_flagged_and_others_untouched(seqs):
    seq = seqs["m_average"]
    rng = np.random.default_rng(5)
    roi = Roi(offset=(3.0, 4.0), scale=0.8, shape=(120, 80))
    for model in _models(seq):
        s = _states(seq.truth, 12, rng)
        s[1, 3] = np.nan
        s[4, 14] = np.inf
        s[7, 15] = -np.inf
        s[9, 11] = np.nan  # a virtual bone
        s[10, :] = np.nan
        got, finite = pose_roi(model, s, roi.offset, roi.scale)
        bad = np.zeros(12, bool)
        bad[[1, 4, 7, 9, 10]] = True
        np.testing.assert_array_equal(finite, ~bad)
        assert np.isnan(got[bad]).all()
        assert np.isfinite(got[~bad]).all()
        _close(got[~bad], _reference(model, s[~bad], roi))


def test_single_state_empty_batch_and_out_buffer(seqs):
    seq = seqs["unseen"]
    model = seq.bodies["deformable"]
    s = seq.truth[2]
    got, finite = pose_roi(model, s.tolist(), (1.0, 2.0), 0.5)  # (16,) list -> (1, 5, K, 2)
    assert got.shape == (1, 5, model.K, 2) and finite.tolist() == [True]
    _close(got, _reference(model, s[None], Roi((1.0, 2.0), 0.5, (1, 1))))
    assert np.allclose(pose_roi(model, s.astype(np.float32))[0], model.pose(s.astype(np.float32)), atol=1e-9)
    empty, fin = pose_roi(model, np.zeros((0, 16)))
    assert empty.shape == (0, 5, model.K, 2) and fin.shape == (0,)
    buf = np.full((3, 5, model.K, 2), -1.0)
    out, _ = pose_roi(model, seq.truth[:3], out=buf)
    assert out is buf
    _close(buf, model.pose(seq.truth[:3]))
    for bad in (np.empty((3, 5, model.K, 2), np.float32), np.empty((2, 5, model.K, 2)),
                np.empty((3, 5, model.K, 4))[..., ::2]):
        with pytest.raises(ValueError):
            pose_roi(model, seq.truth[:3], out=bad)
    with pytest.raises(ValueError):
        pose_roi(model, np.zeros((3, 15)))


def _numpy_route(sc: PoseScorer, states, level: int) -> np.ndarray:
    """PoseScorer.score as it was before the kernel: NumPy posing, Roi.to_roi, the likelihood's public score."""
    s = np.atleast_2d(np.asarray(states, float))
    out = np.full(len(s), sc.invalid_energy)
    ok = np.isfinite(s).all(axis=1)
    if ok.any():
        out[ok] = sc.likelihood.score(_reference(sc.model, s[ok], sc.roi), level)
    return out


@pytest.mark.parametrize("shape_name", SHAPES)
def test_scorer_energies_equal_the_numpy_route(seqs, shape_name):
    seq = seqs[shape_name]
    rng = np.random.default_rng([11, len(shape_name)])
    worst = 0.0
    for model in _models(seq)[:2]:
        for t in (1, 4):
            sc = PoseScorer(seq.masks[t], model)
            for n in (1, 5, 33, 150):
                s = _states(seq.truth[t:t + 1], n, rng, spread=4.0)
                if n >= 5:
                    s[1, 2] = np.nan
                    s[2, 14] += 1e4         # wholly outside the region
                    s[3, 15] = 1e12         # beyond the likelihood's coordinate limit
                    s[4, :14] = 1e300       # absurd but finite angles
                for level in (0, 1):
                    got = sc.score(s, level)
                    ref = _numpy_route(sc, s, level)
                    assert got.shape == (n,)
                    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=0)
                    np.testing.assert_array_equal(got == sc.invalid_energy, ref == sc.invalid_energy)
                    worst = max(worst, float(np.max(np.abs(got - ref) / ref)))
                if n >= 5:
                    assert got[1] == sc.invalid_energy and got[2] == sc.invalid_energy
                    assert got[3] == sc.invalid_energy
    assert worst <= 1e-9


def test_scorer_with_only_invalid_states_scores_nothing(seqs):
    seq = seqs["holdout"]
    sc = PoseScorer(seq.masks[0], seq.bodies["deformable"])
    s = np.full((4, 16), np.nan)
    np.testing.assert_array_equal(sc.score(s, level=1), sc.invalid_energy)
    assert sc.likelihood._coarse is None  # the half grid is not built for nothing
    assert sc.score(np.zeros((0, 16))).shape == (0,)
    # The kept buffer grows for a larger batch and is reused (views) for smaller ones.
    e150 = sc.score(_states(seq.truth[:1], 150, np.random.default_rng(0)))
    e3 = sc.score(seq.truth[:3])
    assert e150.shape == (150,) and e3.shape == (3,)
    np.testing.assert_allclose(e3, _numpy_route(sc, seq.truth[:3], 0), rtol=1e-9, atol=0)
