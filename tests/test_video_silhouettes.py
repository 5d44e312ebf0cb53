"""The silhouettes stage (pftrack.video.silhouettes): masks as given, masks from frames, the person check."""

import cv2
import numpy as np
import pytest

from pftrack.errors import PftrackError
from pftrack.io.sources import open_source
from pftrack.video.normalise import DIRECTION_FRAMES
from pftrack.video.options import TrackOptions
from pftrack.video.silhouettes import BODY_SECONDS, input_silhouettes

H, W, N = 60, 80, 14


def person(t: int) -> np.ndarray:
    m = np.zeros((H, W), np.uint8)
    m[8:52, 10 + 2 * t:22 + 2 * t] = 1
    return m


def write(d, masks):
    d.mkdir(parents=True)
    for k, m in enumerate(masks):
        assert cv2.imwrite(str(d / f"{k:03d}.png"), m * 255)
    return d


def test_binary_frames_are_the_masks_read_ahead_then_streamed(tmp_path):
    truth = [person(t) for t in range(N)]
    src = open_source(write(tmp_path / "f", truth))
    s = input_silhouettes("f", src, TrackOptions())
    assert s.kind == "binary" and s.background_model is None
    assert len(s.head) == DIRECTION_FRAMES and s.shape == (H, W)
    got = list(s)
    assert len(got) == N and all(np.array_equal(g > 0, t > 0) for g, t in zip(got, truth))


def test_the_first_seconds_are_read_ahead_for_the_body_and_streamed_once(tmp_path):
    n = 40
    truth = [person(t % 20) for t in range(n)]
    fps = 12.5                                          # BODY_SECONDS at 12.5 fps: 25 frames
    s = input_silhouettes("f", open_source(write(tmp_path / "f", truth)), TrackOptions(), fps=fps)
    assert len(s.first_seconds) == round(BODY_SECONDS * fps) and len(s.head) == DIRECTION_FRAMES
    assert all(np.array_equal(a > 0, b > 0) for a, b in zip(s.first_seconds, truth))
    got = list(s)
    assert len(got) == n and all(np.array_equal(g > 0, t > 0) for g, t in zip(got, truth))


def test_given_masks_replace_the_segmentation(tmp_path):
    frames = write(tmp_path / "frames", [np.full((H, W), 128, np.uint8)] * N)      # grey: no person
    write(tmp_path / "masks", [person(t) for t in range(N)])
    s = input_silhouettes("frames", open_source(frames), TrackOptions(masks=str(tmp_path / "masks")))
    assert s.kind == "masks" and all(np.array_equal(m > 0, person(t) > 0) for t, m in enumerate(s))


def test_given_masks_per_input_in_a_batch(tmp_path):
    frames = write(tmp_path / "frames", [person(t) for t in range(N)])
    write(tmp_path / "masks" / "walk1", [person(t) for t in range(N)])
    s = input_silhouettes("walk1", open_source(frames), TrackOptions(masks=str(tmp_path / "masks")), n_inputs=2)
    assert s.kind == "masks"


def test_a_masks_folder_of_another_length_is_refused(tmp_path):
    frames = write(tmp_path / "frames", [person(t) for t in range(N)])
    write(tmp_path / "masks", [person(t) for t in range(N - 1)])
    with pytest.raises(PftrackError, match=f"{N - 1} masks but"):
        input_silhouettes("frames", open_source(frames), TrackOptions(masks=str(tmp_path / "masks")))


@pytest.mark.parametrize("t", [0, 1])
def test_no_person_in_frame_0_or_1_is_a_user_error(tmp_path, t):
    masks = [person(k) for k in range(N)]
    masks[t] = np.zeros_like(masks[t])
    with pytest.raises(PftrackError, match=f"frame {t} .*shows no silhouette"):
        input_silhouettes("f", open_source(write(tmp_path / "f", masks)), TrackOptions())


def test_a_later_frame_without_a_person_is_emptied_and_reported(tmp_path):
    masks = [person(k) for k in range(N)]
    masks[5] = np.ones_like(masks[5])                 # all foreground: no person to see
    s = input_silhouettes("f", open_source(write(tmp_path / "f", masks)), TrackOptions())
    got = list(s)
    assert not got[5].any() and got[6].any()
    assert s.person.summary() and s.person.warnings()


def _poster_walk(d, n=N):
    """Colour frames: a two-colour figure crossing a poster of its shirt's colour on grey."""
    rng = np.random.default_rng(3)
    shirt, trousers = (40, 140, 220), (140, 60, 40)
    bg = np.full((H, W, 3), 128, np.uint8)
    bg[5:30, 30:55] = shirt
    d.mkdir(parents=True)
    for t in range(n):
        img = bg.astype(float) + rng.normal(0, 2, bg.shape)
        x = 4 + 4 * t
        img[8:30, x:x + 10], img[30:52, x:x + 10] = shirt, trousers
        assert cv2.imwrite(str(d / f"{t:03d}.png"), np.clip(img, 0, 255).astype(np.uint8))
    return d


def test_unobservable_pixels_stream_in_step_with_the_masks_only_when_asked(tmp_path):
    from pftrack.io.silhouettes import observed_silhouettes

    src = open_source(_poster_walk(tmp_path / "f"))
    want = list(observed_silhouettes(src, "median")[1])
    assert any(u.any() for _, u in want)                    # the poster hides the shirt somewhere
    s = input_silhouettes("f", src, TrackOptions(), unobservable=True)
    masks = list(s)                                          # the tracker reads a mask, then its pixels
    hidden = list(s.unobservable)
    assert len(masks) == len(hidden) == N
    for u, (_, w) in zip(hidden, want):
        np.testing.assert_array_equal(u, w)
    assert input_silhouettes("f", src, TrackOptions()).unobservable is None
