"""The initialisation stage (pftrack.video.initialise, pftrack.video.labels): which init file, poses as tracked."""

import json

import numpy as np
import pytest

from pftrack.errors import ParseError, PftrackError
from pftrack.pose import JOINTS, N_BONES, angles_from_joints, pack_state
from pftrack.posesio import PoseTable, write_poses_csv
from pftrack.video.initialise import given_start, init_path_for
from pftrack.video.labels import init_states_from_table, load_init, read_labels_json
from pftrack.video.normalise import Orientation, mirror_states


def joints(seed=0):
    rng = np.random.default_rng(seed)
    base = np.stack([np.array([50.0, 40.0]) + rng.normal(0, 15, (15, 2)) for _ in range(2)])
    return base


def test_init_path_for_each_form_of_init(tmp_path):
    assert init_path_for("a", tmp_path / "a", None, 1) is None
    assert init_path_for("a", tmp_path / "a", "auto", 3) is None
    f = tmp_path / "labels.json"
    assert init_path_for("a", tmp_path / "a", str(f), 1) == f
    with pytest.raises(PftrackError, match="--init DIR"):
        init_path_for("a", tmp_path / "a", str(f), 2)
    d = tmp_path / "init"
    d.mkdir()
    (d / "walk.csv").write_text("")
    assert init_path_for("walk", tmp_path / "walk", str(d), 2) == d / "walk.csv"
    # A video input named by its stem.
    assert init_path_for("other", tmp_path / "walk.mp4", str(d), 2) == d / "walk.csv"
    with pytest.raises(PftrackError, match="no nobody.json"):
        init_path_for("nobody", tmp_path / "nobody", str(d), 2)


def test_a_labels_file_and_a_poses_file_give_the_same_states(tmp_path):
    j = joints()
    (tmp_path / "l.json").write_text(json.dumps(
        {"frames": [{"joints": {n: list(map(float, xy)) for n, xy in zip(JOINTS, j[k])}} for k in range(2)]}))
    assert np.allclose(read_labels_json(tmp_path / "l.json"), j)
    angles, _, root = angles_from_joints(j)
    write_poses_csv(tmp_path / "p.csv", PoseTable(np.arange(2), np.arange(2) / 25.0, angles, j))
    a, b = load_init(tmp_path / "l.json"), load_init(tmp_path / "p.csv")
    assert a.shape == (2, N_BONES + 2) and np.allclose(a, b, atol=1e-3)
    assert np.allclose(a[:, N_BONES:], j[:, 0])                 # the root joint


def test_a_table_without_frame_1_is_refused():
    t = PoseTable(np.array([0]), np.array([0.0]), np.zeros((1, N_BONES)), np.zeros((1, 15, 2)))
    with pytest.raises(ParseError, match="no row for frame 1"):
        init_states_from_table(t)


def test_given_poses_are_mapped_into_the_tracked_frame(tmp_path):
    states = pack_state(np.linspace(-30, 30, 2 * N_BONES).reshape(2, N_BONES), [[40.0, 50.0], [42.0, 50.0]])
    s = given_start(states, tmp_path / "l.json", Orientation("rtl", 100))
    assert np.allclose(s.states, mirror_states(states, 100))
    assert s.record == {"kind": "file", "path": str((tmp_path / "l.json").resolve())}
    assert np.allclose(given_start(states, tmp_path / "l.json", Orientation("ltr", 100)).states, states)
