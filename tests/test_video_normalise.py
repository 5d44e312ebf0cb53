"""The normalisation stage (pftrack.video.normalise): walking direction, mirroring, silhouette height."""

import numpy as np
import pytest

from pftrack.errors import PftrackError
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.pose import N_BONES, forward_kinematics
from pftrack.render.shapes import holdout_shape
from pftrack.video.normalise import (Orientation, mirror_joints, mirror_states, orientation, silhouette_height,
                                     walking_direction)

W, H = 120, 80


def blob(x0: int, top: int = 10, bottom: int = 70, width: int = 12) -> np.ndarray:
    m = np.zeros((H, W), np.uint8)
    m[top:bottom, x0:x0 + width] = 1
    return m


def walk_states(n=6, seed=3):
    rng = np.random.default_rng(seed)
    s = rng.uniform(-60, 60, (n, N_BONES + 2))
    s[:, N_BONES:] = rng.uniform(20, 100, (n, 2))
    return s


def test_mirroring_states_is_an_involution_and_commutes_with_the_skeleton():
    s = walk_states()
    assert np.allclose(mirror_states(mirror_states(s, W), W), s)
    lengths = np.linspace(10, 30, N_BONES)
    j = forward_kinematics(s[:, :N_BONES], s[:, N_BONES:], lengths)
    jm = forward_kinematics(mirror_states(s, W)[:, :N_BONES], mirror_states(s, W)[:, N_BONES:], lengths)
    # The mirrored pose's joints are the pose's joints mirrored: x' = W - 1 - x, y unchanged.
    assert np.allclose(jm, mirror_joints(j, W))
    assert np.allclose(mirror_joints(mirror_joints(j, W), W), j)


@pytest.mark.parametrize("step, expected", [(3, "ltr"), (-3, "rtl"), (0, "ltr")])
def test_walking_direction_follows_the_centroid(step, expected):
    masks = [blob(50 + step * t) for t in range(10)]
    assert walking_direction(masks, min_shift=2.0) == expected
    assert orientation(masks).direction == expected


def test_walking_direction_of_a_rendered_walk_both_ways():
    from pftrack.render.renderer import render_sequence

    walk = sample_walk(load_default_gait_model(), 10, 25.0, np.random.default_rng([5, 1]))
    masks = render_sequence(walk, holdout_shape(), height_px=100).masks
    assert walking_direction(masks) == "ltr"
    assert walking_direction([m[:, ::-1] for m in masks]) == "rtl"


def test_a_short_wobble_is_not_a_direction():
    # Under 0.5 % of the width (and 2 px) of travel toward -x: ltr, the database's direction.
    masks = [blob(50), blob(49), blob(50), blob(49)]
    assert orientation(masks).direction == "ltr"


def test_empty_masks_are_ignored():
    masks = [np.zeros((H, W), np.uint8)] + [blob(60 - 4 * t) for t in range(5)] + [np.zeros((H, W), np.uint8)]
    assert walking_direction(masks) == "rtl"


def test_given_direction_wins_and_a_bad_one_is_refused():
    masks = [blob(50 + 3 * t) for t in range(10)]
    assert orientation(masks, "rtl").direction == "rtl"
    with pytest.raises(PftrackError, match="auto, ltr, rtl"):
        orientation(masks, "sideways")


def test_orientation_maps_masks_states_and_joints_consistently():
    m = blob(10)
    o = Orientation("rtl", W)
    assert o.mirrored and o.mask(m)[40, W - 1 - 10] and not o.mask(m)[:, 10].any()
    s = walk_states(2)
    assert np.allclose(o.states(o.states(s)), s)
    assert np.allclose(o.states(s)[:, N_BONES], W - 1 - s[:, N_BONES])
    same = Orientation("ltr", W)
    assert not same.mirrored and same.mask(m) is m and np.array_equal(same.states(s), s)
    assert o.record() == {"direction": "rtl", "mirrored": True, "mirror_convention": o.record()["mirror_convention"]}


def test_silhouette_height_counts_rows_from_top_to_bottom():
    assert silhouette_height(blob(30, top=5, bottom=65)) == 60
    assert silhouette_height(np.zeros((H, W), np.uint8)) == 0
