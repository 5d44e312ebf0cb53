"""Unobservable pixels in the tracker (issue 14, item 3): E_lik sees the prediction there.

A pixel where the background has a colour the person wears cannot show the person: the
segmentation calls it background either way. ``fill_unobservable`` fills the body model's pixels
there; the reference is an independent raster of the same polygons (matplotlib's point-in-polygon
on pixel centres, not the likelihood kernel), and in the tracker a shin erased over such a patch.
"""

import numpy as np
import pytest
from conftest import gait_model_case
from matplotlib.path import Path

from pftrack.body.score import polygons
from pftrack.track.tracker import fill_unobservable

FPS = 30.0


@pytest.fixture(scope="module")
def case():
    _, seq = gait_model_case(12, FPS, [4, 2])
    body = seq.bodies["deformable"]
    state = seq.truth[6]
    return body, state, seq.masks[6].shape


def _reference_raster(body, state, shape):
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w]
    centres = np.column_stack([xx.ravel(), yy.ravel()]).astype(float)
    inside = np.zeros(h * w, bool)
    for poly in polygons(body, np.asarray(state, float)[None])[0]:
        inside |= Path(poly).contains_points(centres)
    return inside.reshape(h, w)


def _agree(a, b, model):
    # Pixel centres on a polygon's edge may go either way: allow a boundary's worth of disagreement.
    return np.count_nonzero(a != b) <= 0.02 * model.sum()


def test_fill_adds_exactly_the_models_unobservable_pixels(case):
    body, state, shape = case
    model = _reference_raster(body, state, shape)
    rng = np.random.default_rng(0)
    hidden = rng.random(shape) < 0.5
    mask = (rng.random(shape) < 0.3).astype(np.uint8)
    got = fill_unobservable(mask, hidden, body, state)
    want = (mask != 0) | (model & hidden)
    assert got.dtype == mask.dtype and got.shape == shape
    assert _agree(got != 0, want, model)
    assert np.all(got[mask != 0] == 1)                      # nothing the segmentation saw is removed
    assert np.all(got[~hidden] == mask[~hidden])            # nothing observable is changed


def test_nothing_to_fill_returns_the_mask_itself(case):
    body, state, shape = case
    mask = np.zeros(shape, np.uint8)
    assert fill_unobservable(mask, None, body, state) is mask
    assert fill_unobservable(mask, np.zeros(shape, bool), body, state) is mask
    bad = np.full_like(np.asarray(state, float), np.nan)
    assert fill_unobservable(mask, np.ones(shape, bool), body, bad) is mask


# ---- in the tracker: a shin over a patch of the trousers' colour ---------------------------------

N_FRAMES = 40
WALK_SEED = [4, 2]
HIDDEN = list(range(16, 24))


@pytest.fixture(scope="module")
def shin_case():
    """The right leg's own pixels below 72 % of the person's height erased in HIDDEN, and a patch
    around them (outside the silhouette) unobservable, as over clutter of the trousers' colour."""
    from pftrack.gait.model import load_default_gait_model
    from pftrack.gait.sample import sample_walk
    from pftrack.render.renderer import render_sequence
    from pftrack.render.shapes import holdout_shape

    db, seq = gait_model_case(N_FRAMES, FPS, WALK_SEED)
    walk = sample_walk(load_default_gait_model(), N_FRAMES, FPS, np.random.default_rng(WALK_SEED))
    r = render_sequence(walk, holdout_shape(), height_px=200, parts=True)
    others = np.zeros(r.masks.shape, bool)
    for part, pm in r.part_masks.items():
        if part != "r_leg":
            others |= pm > 0
    only_leg = (r.part_masks["r_leg"] > 0) & ~others
    masks, hidden = seq.masks.copy(), np.zeros(seq.masks.shape, bool)
    for t in HIDDEN:
        rows = np.nonzero(masks[t].any(axis=1))[0]
        knee_row = int(rows[0] + 0.72 * (rows[-1] - rows[0]))
        erased = only_leg[t].copy()
        erased[:knee_row] = False
        masks[t][erased] = 0
        cols = np.nonzero(erased.any(axis=0))[0]
        hidden[t][knee_row:, max(cols[0] - 15, 0):cols[-1] + 15] = True
        hidden[t] &= masks[t] == 0
    return db, seq, masks, hidden


def _shin_error(res, seq):
    from pftrack.pose import BONE_INDEX

    i = BONE_INDEX["r_shin"]
    d = np.abs((res.states[:, i] - seq.truth[:, i] + 180.0) % 360.0 - 180.0)
    return float(d[HIDDEN].mean())


def test_filling_the_unobservable_pixels_keeps_a_hidden_shin_on_its_course(shin_case):
    from pftrack.track.tracker import Tracker, TrackerSettings

    db, seq, masks, hidden = shin_case
    errors, filled = {}, {}
    for fill in (False, True):
        tr = Tracker(db, seq.bodies["deformable"], TrackerSettings(fill_unobservable=fill), seed=0)
        res = tr.track(iter(masks), seq.truth[:2], unobservable=iter(hidden))
        errors[fill], filled[fill] = _shin_error(res, seq), res.filled_frames
    # Counted as background, the patch pushes the shin out of it; filled, the dynamics carry it.
    assert errors[False] > 15.0
    assert errors[True] < 10.0 and errors[True] < 0.4 * errors[False]
    assert filled[True] == HIDDEN and filled[False] == []


def test_restarts_read_the_unobservable_pixels_again_on_every_pass(shin_case):
    from pftrack.track.tracker import Tracker, TrackerSettings

    db, seq, masks, hidden = shin_case
    tr = Tracker(db, seq.bodies["deformable"], TrackerSettings(fill_unobservable=True, restarts=2), seed=0)
    res = tr.track(iter(masks), seq.truth[:2], unobservable=iter(hidden))
    assert res.filled_frames == HIDDEN and _shin_error(res, seq) < 10.0
