"""Rewinding an incomplete start (issue 14): the first frames tracked again backward.

The unit parts against hand cases; then a gait-model walk (its own seed, the held-out body shape,
neither in the database) whose first frames lost the lower third of the silhouette, as a person
in clutter or entering the frame does, tracked from a start pose whose legs are off: the frames
before the first whole silhouettes must be tracked again backward, and end closer to the truth
than the forward track left them.
"""

import numpy as np
import pytest
from conftest import gait_model_case

from pftrack.database import MotionDatabase, SequenceInfo
from pftrack.evaluation.metrics import per_frame_joint_error
from pftrack.pose import BONE_INDEX
from pftrack.track.rewind import incomplete_start, splice_backward
from pftrack.track.tracker import Tracker, TrackerSettings

FPS = 30.0
N_FRAMES = 40
WALK_SEED = [4, 2]
CUT = 3                      # frames 0 .. CUT - 1 lose their lower third


def _sizes(fragments, n=40, frac=0.65):
    z = np.ones((n, 2)) + np.random.default_rng(0).normal(0, 0.02, (n, 2))
    z[list(fragments), 1] = frac
    return z


def test_incomplete_start_by_hand():
    assert incomplete_start(_sizes([]), 0.8, 0.85) == 0
    assert incomplete_start(_sizes([0, 1, 2, 3]), 0.8, 0.85) == 4
    # A lone whole frame among fragments does not end the start: three in a row do.
    assert incomplete_start(_sizes([0, 1, 3, 5]), 0.8, 0.85) == 6
    # Fragments later on are not a start.
    assert incomplete_start(_sizes([10, 11, 12]), 0.8, 0.85) == 0
    # The area counts as the height does.
    z = _sizes([])
    z[:3, 0] = 0.5
    assert incomplete_start(z, 0.8, 0.85) == 3
    # More fragments than whole frames among those held: the reference is still a whole one.
    assert incomplete_start(_sizes(range(22)), 0.8, 0.85) == 22
    # Nothing known about frame 0, or too few frames known: no rewind.
    z = _sizes([0, 1])
    z[0] = np.nan
    assert incomplete_start(z, 0.8, 0.85) == 0
    assert incomplete_start(_sizes([0, 1], n=5), 0.8, 0.85) == 0
    assert incomplete_start(np.zeros((0, 2)), 0.8, 0.85) == 0


def test_splice_backward_maps_backward_entries_to_frames():
    fwd = {"x": list(range(10)), "s": ["ok"] * 10}
    back = {"x": [100 + i for i in range(7)], "s": [f"b{i}" for i in range(7)]}   # frames 6, 5, ..., 0
    assert splice_backward(fwd, back, 6) == [0, 1, 2, 3, 4]
    assert fwd["x"] == [106, 105, 104, 103, 102, 5, 6, 7, 8, 9]
    assert fwd["s"][:6] == ["b6", "b5", "b4", "b3", "b2", "ok"]


def _toy_db():
    rng = np.random.default_rng(3)
    n = [5, 3, 4]
    starts = np.cumsum([0] + n[:-1])
    seqs = [SequenceInfo(f"s{k}", f"m{k % 2}", "a", FPS, int(starts[k]), n[k]) for k in range(3)]
    total = sum(n)
    return MotionDatabase(rng.normal(0, 20, (total, 14)).astype(np.float32), rng.normal(0, 1, (total, 2)).astype(np.float32),
                          rng.random((total, 150)).astype(np.float32),
                          np.repeat(np.arange(3), n).astype(np.int32),
                          np.concatenate([np.arange(k) for k in n]).astype(np.int32),
                          rng.random((3, 14)).astype(np.float32), seqs, FPS)


def test_time_reversed_database_plays_each_sequence_backward():
    db = _toy_db()
    r = db.time_reversed()
    for s in db.sequences:
        rows = np.arange(s.start, s.start + s.n_frames)
        assert np.array_equal(r.angles[rows], db.angles[rows[::-1]])
        assert np.array_equal(r.features[rows], db.features[rows[::-1]])
        assert np.array_equal(r.root[rows], db.root[rows[::-1]])
        assert np.array_equal(r.frame[rows], np.arange(s.n_frames))
        assert (r.seq[rows] == db.seq[rows]).all()
    rr = r.time_reversed()
    for f in ("angles", "root", "features", "seq", "frame", "lengths"):
        assert np.array_equal(getattr(rr, f), getattr(db, f))
    assert r.meta["time_reversed"] and not rr.meta["time_reversed"]


def _case(cut=CUT, keep=0.65):
    """The walk, its first ``cut`` masks keeping the top ``keep`` of their height, a start pose off."""
    db, seq = gait_model_case(N_FRAMES, FPS, WALK_SEED)
    masks = seq.masks.copy()
    for t in range(cut):
        rows = np.flatnonzero(masks[t].any(axis=1))
        masks[t, rows[0] + int(keep * (rows[-1] - rows[0])):] = 0
    start = seq.truth[:2].copy()
    for b, d in (("l_thigh", 15.0), ("r_thigh", -15.0), ("l_shin", 15.0), ("r_shin", -10.0)):
        start[:, BONE_INDEX[b]] += d
    return db, seq, masks, start


@pytest.fixture(scope="module")
def case():
    return _case()


def _track(case, **settings):
    db, seq, masks, start = case
    return Tracker(db, seq.bodies["deformable"], TrackerSettings(**settings), seed=0).track(iter(masks), start)


def test_an_incomplete_start_is_tracked_again_backward(case):
    _, seq, _, _ = case
    fwd = _track(case, rewind=0)
    rew = _track(case)
    assert fwd.labels["rewound"] == []
    k = rew.labels["rewound"]
    assert k == list(range(CUT + TrackerSettings().rewind - 1))
    e_fwd = per_frame_joint_error(fwd.states, seq.truth)
    e_rew = per_frame_joint_error(rew.states, seq.truth)
    # The rewound frames end nearer the truth (forward about 3.3 deg, backward about 2.4), and the
    # frames after them are the forward track's.
    assert e_rew[k].mean() < 0.8 * e_fwd[k].mean()
    assert np.array_equal(rew.states[len(k) + 2:], fwd.states[len(k) + 2:])


def test_a_whole_start_is_not_rewound(case):
    db, seq, _, _ = case
    r = Tracker(db, seq.bodies["deformable"], TrackerSettings(), seed=0).track(iter(seq.masks), seq.truth[:2])
    assert r.labels["rewound"] == []


if __name__ == "__main__":
    # The figures of docs/video_tracking.md, "Rewinding an incomplete start": the mean joint angle
    # error over the rewound frames, forward and rewound, for a few incomplete starts.
    for cut, keep in ((3, 0.65), (5, 0.65), (5, 0.8)):
        c = _case(cut, keep)
        fwd, rew = _track(c, rewind=0), _track(c)
        k = rew.labels["rewound"]
        e_f, e_r = (per_frame_joint_error(r.states, c[1].truth)[k].mean() for r in (fwd, rew))
        print(f"first {cut} frames keep {keep:.0%} of the height: {len(k)} frames rewound, "
              f"forward {e_f:.2f} deg, rewound {e_r:.2f} deg")
