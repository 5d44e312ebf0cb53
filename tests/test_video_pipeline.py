"""The pipeline (pftrack.video.pipeline.track_input): one input through every stage into its folder."""

import json

import cv2
import numpy as np
import pytest

from pftrack.api import track_folder
from pftrack.database import build_database
from pftrack.evaluation.sequences import render_validation_sequence
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.posesio import PoseTable, read_poses_csv, write_poses_csv
from pftrack.render.shapes import default_shapes, holdout_shape
from pftrack.sources import default_motions
from pftrack.track.tracker import TrackerSettings
from pftrack.video.options import TrackOptions, is_done, job_key
from pftrack.video.pipeline import track_input

FPS, N, PAD = 15.0, 8, 12


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    d = tmp_path_factory.mktemp("pipeline")
    build_database(default_motions(3, 3.0, FPS, seed=0), default_shapes()[:2], fps=FPS,
                   height_px=100).save(d / "db.npz")
    walk = sample_walk(load_default_gait_model(), N, FPS, np.random.default_rng([22, 1]))
    seq = render_validation_sequence(walk, holdout_shape(), FPS, height_px=100, kinds=())
    for sub, flip in (("ltr", False), ("rtl", True)):
        (d / sub).mkdir()
        for k, m in enumerate(seq.masks):
            m = np.pad(m, PAD)
            assert cv2.imwrite(str(d / sub / f"{k:03d}.png"), (m[:, ::-1] if flip else m) * 255)
    write_poses_csv(d / "init.csv", PoseTable(np.arange(N), np.arange(N) / FPS, seq.truth[:, :14],
                                              seq.joints + PAD))
    return d


def opts(case, **kw):
    return TrackOptions(**({"db": str(case / "db.npz"), "init": str(case / "init.csv"), "fps": FPS,
                            "settings": {"particles": 30, "layers": 3}} | kw))


def test_every_listed_output_is_written_and_run_json_marks_the_job_done(case, tmp_path):
    o = opts(case)
    run = track_input("ltr", case / "ltr", tmp_path, o)
    assert json.loads((tmp_path / "run.json").read_text()) == json.loads(json.dumps(run))
    assert run["job_key"] == job_key(case / "ltr", o) and is_done(tmp_path, run["job_key"])
    for f in run["outputs"]:
        assert (tmp_path / f.rstrip("/")).exists(), f
    assert run["inputs"]["frames"] == N and len(read_poses_csv(tmp_path / "poses.csv")) == N
    assert run["direction"] == "ltr" and not run["mirrored"] and run["initialisation"]["kind"] == "file"
    assert sum(run["frames_per_status"].values()) == N


def test_a_right_to_left_input_is_found_and_mirrored(case, tmp_path):
    run = track_input("rtl", case / "rtl", tmp_path, opts(case, init="auto", save_masks=True))
    assert run["direction"] == "rtl" and run["mirrored"] and run["initialisation"]["kind"] != "file"
    assert len(list((tmp_path / "masks").iterdir())) == N and "masks/" in run["outputs"]
    # Root x in the input's pixels: the mirrored walk's root travels toward -x.
    t = read_poses_csv(tmp_path / "poses.csv")
    assert t.root[-1, 0] < t.root[0, 0]


def test_the_api_runs_the_same_job(case, tmp_path):
    run = track_folder(case / "ltr", db_path=case / "db.npz", out_dir=tmp_path, init_path=case / "init.csv",
                       settings=TrackerSettings(particles=30, layers=3), fps=FPS)
    ref = track_input("ltr", case / "ltr", tmp_path / "ref", opts(case))
    assert (tmp_path / "poses.csv").read_bytes() == (tmp_path / "ref" / "poses.csv").read_bytes()
    assert run["frames_per_status"] == ref["frames_per_status"]
