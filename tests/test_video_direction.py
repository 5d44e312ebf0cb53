"""Walking direction without translation (pftrack.video.direction) and aligned silhouettes end to end.

Aligned silhouettes are built from renders the database does not hold (gait-model walks of other seeds,
the held-out shape and two of the database's shapes): cropped to their rows, resized to 64 or 128 px,
centred on the column centroid in a square frame (pftrack.synthetic.align_silhouettes), and mirrored for
the right-to-left cases.

``python tests/test_video_direction.py`` prints the measurement quoted in docs/video_tracking.md.
"""

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from pftrack.evaluation.metrics import label_errors
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.pose import angles_from_joints
from pftrack.posesio import read_poses_csv
from pftrack.render.renderer import render_sequence
from pftrack.render.shapes import get_shape, holdout_shape
from pftrack.synthetic import align_silhouettes

FPS = 25.0
CASES = [(40, "holdout"), (41, "f_slim"), (42, "m_heavy")]
# Measured (see the module doc): mean energy of the right side's start 0.9-1.6, the wrong side's 9.5-10.5.
MIN_ENERGY_RATIO = 2.0
# Measured end to end on the 64 px case below: 3.39 deg with the better labelling (all 12 cases of measure():
# 2.98-3.57 deg, docs/video_tracking.md); the bound leaves a margin for other machines and seeds.
MAX_ALIGNED_ERR_DEG = 6.0


def aligned_case(seed: int, shape: str, size: int, rtl: bool, n_frames: int = 40):
    """(masks, true angles in the input's convention) of one aligned walk."""
    walk = sample_walk(load_default_gait_model(), n_frames, FPS, np.random.default_rng([seed, 1]))
    r = render_sequence(walk, holdout_shape() if shape == "holdout" else get_shape(shape), height_px=200)
    truth = angles_from_joints(r.joints2d[:, :15])[0]
    masks = align_silhouettes(r.masks, size)
    # Mirroring negates every angle (DESIGN.md's image convention) and keeps the subject's labels.
    return (masks[:, :, ::-1], -truth) if rtl else (masks, truth)


@pytest.fixture(scope="module")
def default_db(tmp_path_factory):
    from pftrack.video.motiondb import default_database

    return default_database(FPS, tmp_path_factory.mktemp("db"))[0]


@pytest.mark.parametrize("seed, shape", CASES[:2])
@pytest.mark.parametrize("size", [64, 128])
@pytest.mark.parametrize("rtl", [False, True])
def test_direction_of_aligned_silhouettes_from_their_shape(default_db, seed, shape, size, rtl):
    from pftrack.video.body import default_body
    from pftrack.video.direction import energy_direction
    from pftrack.video.normalise import walking_direction

    masks, _ = aligned_case(seed, shape, size, rtl, n_frames=10)
    assert walking_direction(masks) == "ltr"                 # no travel: the centroid cannot tell
    d = energy_direction(list(masks), default_db, default_body(size, fps=FPS), None, seed=0)
    right, wrong = ("rtl", "ltr") if rtl else ("ltr", "rtl")
    assert d.frame.direction == right
    assert d.energies[wrong] > MIN_ENERGY_RATIO * d.energies[right], d.energies
    assert d.record()["method"] == "energy"


def test_a_given_direction_and_start_need_no_search():
    from pftrack.pose import N_BONES
    from pftrack.video.direction import orient_and_start
    from pftrack.video.kind import InputKind
    from pftrack.video.normalise import mirror_states

    masks = [np.zeros((64, 64), np.uint8)] * 3
    init = np.tile(np.r_[np.linspace(-20, 20, N_BONES), 30.0, 20.0], (2, 1))
    for kind in (InputKind("video", "option", {}), InputKind("aligned", "option", {})):
        # db and body are not needed: nothing is searched.
        frame, record, start = orient_and_start(masks, kind, "rtl", init, Path("l.json"), None, None, None, 0)
        assert frame.direction == "rtl" and record == {"method": "option"}
        assert np.allclose(start.states, mirror_states(init, 64)) and start.record["kind"] == "file"


def run_case(d: Path, name: str, masks, *extra) -> subprocess.CompletedProcess:
    (d / name).mkdir(parents=True)
    for k, m in enumerate(masks):
        assert cv2.imwrite(str(d / name / f"{k:04d}.png"), m * 255)
    return subprocess.run([sys.executable, "-m", "pftrack", "track", d / name, "--out", d / f"out_{name}",
                           *map(str, extra)], capture_output=True, text=True)


def test_aligned_silhouettes_end_to_end(tmp_path):
    masks, truth = aligned_case(40, "holdout", 64, rtl=True)
    r = run_case(tmp_path, "al64", masks, "--fps", FPS)
    assert r.returncode == 0, r.stderr
    run = json.loads((tmp_path / "out_al64" / "run.json").read_text())
    assert run["input_kind"]["kind"] == "aligned" and run["input_kind"]["chosen"] == "detected"
    assert run["direction"] == "rtl" and run["direction_method"]["method"] == "energy"
    assert run["fps_source"] == "option"
    err = label_errors(read_poses_csv(tmp_path / "out_al64" / "poses.csv").angles, truth).jae_relabelled_deg
    assert err <= MAX_ALIGNED_ERR_DEG, err


def test_an_unknown_rate_of_aligned_silhouettes_is_said(tmp_path):
    masks, _ = aligned_case(41, "f_slim", 64, rtl=False, n_frames=6)
    r = run_case(tmp_path, "al", masks, "--particles", "20", "--layers", "2", "--input-kind", "aligned")
    assert r.returncode == 0, r.stderr
    assert "frame rate of these aligned silhouettes is unknown" in r.stderr and "--fps" in r.stderr
    run = json.loads((tmp_path / "out_al" / "run.json").read_text())
    assert run["fps_source"] == "default" and run["input_kind"]["chosen"] == "option"


def measure(sizes=(64, 128), n_frames: int = 40, extra=()) -> None:
    """Every case both ways through ``pftrack track --fps 25`` (default path, and ``extra`` arguments, e.g.
    ``--set NAME=VALUE``); print a table row each."""
    import tempfile

    print("case | direction | error as labelled | better labelling (deg) | frames exchanged")
    with tempfile.TemporaryDirectory() as d:
        for seed, shape in CASES:
            for size in sizes:
                for rtl in (False, True):
                    name = f"s{seed}_{shape}_{size}_{'rtl' if rtl else 'ltr'}"
                    masks, truth = aligned_case(seed, shape, size, rtl, n_frames)
                    r = run_case(Path(d), name, masks, "--fps", FPS, "--quiet", *extra)
                    run = json.loads((Path(d) / f"out_{name}" / "run.json").read_text())
                    le = label_errors(read_poses_csv(Path(d) / f"out_{name}" / "poses.csv").angles, truth)
                    ok = run["direction"] == ("rtl" if rtl else "ltr")
                    print(f"{name} | {run['direction']} ({'right' if ok else 'WRONG'}) | {le.jae_deg:.2f} | "
                          f"{le.jae_relabelled_deg:.2f} | {le.frames_exchanged:.2f}", flush=True)
                    assert r.returncode == 0


if __name__ == "__main__":
    measure(extra=sys.argv[1:])    # python tests/test_video_direction.py [--set NAME=VALUE ...]
