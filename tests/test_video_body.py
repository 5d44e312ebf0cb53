"""The body stage (pftrack.video.body): the given model checked, the default one at the person's height."""

import numpy as np
import pytest

from pftrack.body import save_model
from pftrack.errors import PftrackError
from pftrack.video.body import default_body, input_body, load_body, reference_height
from pftrack.video.normalise import silhouette_height
from pftrack.video.options import TrackOptions


@pytest.fixture(scope="module")
def body80():
    return default_body(80.0)


def mask_of_height(h: int) -> np.ndarray:
    m = np.zeros((h + 20, 60), np.uint8)
    m[10:10 + h, 25:35] = 1
    return m


def test_default_body_has_the_silhouette_height(body80):
    assert silhouette_height(mask_of_height(80)) == 80
    assert body80.kind == "deformable"
    assert body80.height_px == pytest.approx(80.0, rel=0.05)


def test_no_body_file_means_the_default_at_the_first_silhouette(body80):
    assert load_body(TrackOptions()) is None
    b = input_body(None, mask_of_height(120), TrackOptions(model_kind="cardboard"), 25.0)
    assert b.kind == "cardboard" and b.height_px == pytest.approx(120.0, rel=0.05)


def test_a_body_file_is_loaded_and_its_kind_checked(tmp_path, body80):
    save_model(body80, tmp_path / "b.json")
    assert load_body(TrackOptions(body=str(tmp_path / "b.json"))).kind == "deformable"
    with pytest.raises(PftrackError, match="--model deformable"):
        load_body(TrackOptions(body=str(tmp_path / "b.json"), model_kind="cardboard"))
    with pytest.raises(PftrackError, match="unknown body model kind"):
        load_body(TrackOptions(model_kind="stick"))


def test_a_body_of_another_scale_is_warned_about(body80):
    said = []
    assert input_body(body80, mask_of_height(200), TrackOptions(), 25.0, said.append) is body80
    assert len(said) == 1 and "200 px tall" in said[0]
    said.clear()
    input_body(body80, mask_of_height(84), TrackOptions(), 25.0, said.append)
    assert said == []


def test_one_short_silhouette_does_not_set_the_body_height():
    # Clutter that hides the legs in frame 0 leaves a silhouette half as tall: the height of the
    # first frames is their median, so one such frame (or an empty one) does not halve the body.
    head = [mask_of_height(60), mask_of_height(120), np.zeros((240, 80), np.uint8), mask_of_height(118), mask_of_height(121),
            mask_of_height(122)]
    assert reference_height(head) == 120.0
    assert reference_height(mask_of_height(90)) == 90.0
    assert reference_height([np.zeros((10, 10), np.uint8)]) == 0.0
