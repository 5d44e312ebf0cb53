"""The source stage (pftrack.video.source): inputs too short to track; the frame rate's precedence."""

from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from pftrack.errors import PftrackError
from pftrack.video.options import DEFAULT_FPS, TrackOptions, is_done, job_key
from pftrack.video.source import frame_rate, open_input


def frames_folder(d, n):
    d.mkdir()
    for k in range(n):
        m = np.zeros((40, 30), np.uint8)
        m[5:35, 10:20] = 255
        assert cv2.imwrite(str(d / f"{k:03d}.png"), m)
    return d


def test_open_input_counts_the_frames(tmp_path):
    src = open_input(frames_folder(tmp_path / "f", 4))
    assert len(src) == 4 and src.kind == "frames"


@pytest.mark.parametrize("n", [1, 2])
def test_an_input_of_fewer_than_three_frames_is_refused(tmp_path, n):
    with pytest.raises(PftrackError, match="at least 3"):
        open_input(frames_folder(tmp_path / "f", n))


def test_a_missing_input_is_a_user_error(tmp_path):
    with pytest.raises(PftrackError, match="not found"):
        open_input(tmp_path / "nowhere")


def test_frame_rate_precedence():
    video, folder = SimpleNamespace(fps=30.0), SimpleNamespace(fps=None)
    assert frame_rate(TrackOptions(fps=12.0), video, 50.0) == 12.0          # --fps first
    assert frame_rate(TrackOptions(), video, 50.0) == 30.0                  # then the video's
    assert frame_rate(TrackOptions(), folder, 50.0) == 50.0                 # then the database's
    assert frame_rate(TrackOptions(), folder) == DEFAULT_FPS                # then 25


def test_job_key_ignores_force_and_argv_but_not_settings(tmp_path):
    a = job_key(tmp_path, TrackOptions())
    assert a == job_key(tmp_path, TrackOptions(force=True, argv=["x"]))
    assert a != job_key(tmp_path, TrackOptions(seed=1))
    assert a != job_key(tmp_path / "other", TrackOptions())
    (tmp_path / "run.json").write_text('{"job_key": "%s"}' % a)
    assert is_done(tmp_path, a) and not is_done(tmp_path, "0" * 16)
    (tmp_path / "run.json").write_text("[1, 2")
    assert not is_done(tmp_path, a)
