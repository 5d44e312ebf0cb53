"""The input kind (pftrack.video.kind): aligned gait silhouettes told from a walker crossing the frame."""

import numpy as np
import pytest

from pftrack.errors import PftrackError
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.render.renderer import render_sequence
from pftrack.render.shapes import holdout_shape
from pftrack.synthetic import align_silhouettes
from pftrack.video.kind import detect_kind, input_kind
from pftrack.video.options import TrackOptions, job_key


@pytest.fixture(scope="module")
def render():
    walk = sample_walk(load_default_gait_model(), 10, 25.0, np.random.default_rng([44, 1]))
    return render_sequence(walk, holdout_shape(), height_px=150).masks


@pytest.mark.parametrize("size", [64, 128])
def test_aligned_silhouettes_are_square_full_height_and_centred(render, size):
    al = align_silhouettes(render, size)
    assert al.shape == (len(render), size, size)
    for m in al:
        rows = np.flatnonzero(m.any(axis=1))
        assert rows[0] == 0 and rows[-1] == size - 1
        assert abs(np.nonzero(m)[1].mean() - (size - 1) / 2) <= 0.5 + 1e-9


@pytest.mark.parametrize("size", [64, 128])
def test_aligned_silhouettes_are_detected_either_way(render, size):
    al = align_silhouettes(render, size)
    assert detect_kind(list(al)) == "aligned"
    assert detect_kind([m[:, ::-1] for m in al]) == "aligned"
    k = input_kind(list(al))
    assert k.aligned and k.chosen == "detected" and k.record()["touch_top_bottom"] == 1.0


def test_a_walker_crossing_the_frame_is_a_video(render):
    assert detect_kind(list(render)) == "video"                           # travels, with margins
    padded = [np.pad(m, ((0, 0), (40, 40))) for m in align_silhouettes(render, 64)]
    moving = [np.roll(m, 3 * t, axis=1) for t, m in enumerate(padded)]     # full height, but crossing
    assert detect_kind(moving) == "video"
    short = [np.pad(m, ((10, 10), (0, 0))) for m in align_silhouettes(render, 64)]   # does not touch
    assert detect_kind(short) == "video"
    assert detect_kind([np.zeros((64, 64), np.uint8)] * 5) == "video"


def test_the_kind_can_be_chosen_and_a_bad_one_is_refused(render):
    assert input_kind(list(render), "aligned").record()["chosen"] == "option"
    assert input_kind(list(align_silhouettes(render, 64)), "video").kind == "video"
    with pytest.raises(PftrackError, match="auto, video, aligned"):
        input_kind(list(render), "dataset")


def test_the_default_kind_keeps_the_job_keys_of_earlier_runs(tmp_path):
    # An option added later is left out of the key at its default: earlier outputs are not redone.
    assert job_key(tmp_path, TrackOptions()) == job_key(tmp_path, TrackOptions(input_kind="auto"))
    assert job_key(tmp_path, TrackOptions()) != job_key(tmp_path, TrackOptions(input_kind="aligned"))


def test_an_unknown_rate_is_said_for_aligned_inputs_only(render):
    from pftrack.video.kind import unknown_rate_warning

    aligned, video = input_kind(list(align_silhouettes(render, 64))), input_kind(list(render))
    assert "unknown" in unknown_rate_warning("a", aligned, 25.0, "default")
    assert "database rate" in unknown_rate_warning("a", aligned, 30.0, "database")
    assert unknown_rate_warning("a", aligned, 25.0, "option") is None
    assert unknown_rate_warning("a", video, 25.0, "default") is None
