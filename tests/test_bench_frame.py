"""The per-frame stage benchmark (``python -m pftrack.bench.frame``): its figures' structure, not their size."""

import json

import numpy as np

from pftrack.bench import frame as bench_frame
from pftrack.database import build_database
from pftrack.render.shapes import get_shape
from pftrack.sideview import to_camera
from pftrack.synthetic import synthetic_walk


def _db(fps=30.0):
    train = [to_camera(synthetic_walk(n_frames=40, fps=fps, speed=s, cycle_s=c, phase=p))
             for s, c, p in ((1.1, 1.2, 0.0), (1.4, 1.0, 1.0))]
    for k, m in enumerate(train):
        m.name = f"train{k}"
    return build_database(train, [get_shape("m_average"), get_shape("f_average")], fps=fps, height_px=80)


def test_every_stage_is_timed_on_the_searched_frames(tmp_path, capsys):
    db = _db()
    r = bench_frame.run_frame_benchmark(db, frames=7, method="apf")
    assert r["searched_frames"] == 5 and r["database_rows"] == len(db)
    ms = r["ms_median"]
    assert set(ms) == set(bench_frame.STAGES)
    # Every stage the tracker runs on a searched frame was reached (a wrapper that missed
    # its call would leave 0); the likelihood dominates a frame.
    for s in ("feature", "set_feature", "query", "nearest", "prior", "dynamics", "set_pose",
              "scorer_setup", "search_overhead", "likelihood"):
        assert ms[s] > 0.0, s
    assert r["outside_likelihood_ms_median"] < r["frame_ms_median"]
    assert np.isclose(r["local_ms_median"], sum(ms[s] for s in bench_frame.LOCAL_STAGES))
    # The command: the database from a file, the figures as JSON.
    path = tmp_path / "db.npz"
    db.save(path)
    assert bench_frame.main(["--db", str(path), "--frames", "5", "--method", "optimizer", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["searched_frames"] == 3 and out["method"] == "optimizer"
    assert out["ms_median"]["dynamics"] > 0.0


def test_timing_leaves_the_track_unchanged():
    """The timed tracker is the real one: wrapping its stages changes no estimate."""
    from pftrack.track.tracker import Tracker, TrackerSettings

    db = _db()
    _, seq = bench_frame._sequence(db, None, "", 6)
    settings = TrackerSettings(method="apf", particles=60, layers=2)
    plain = Tracker(db, seq.bodies["deformable"], settings, seed=0).track(seq.masks, seq.truth[:2])
    clock = bench_frame._Clock()
    tr, patches = bench_frame._timed_tracker(db, seq.bodies["deformable"], settings, clock)
    from contextlib import ExitStack
    with ExitStack() as stack:
        for p in patches:
            stack.enter_context(p)
        timed = tr.track(seq.masks, seq.truth[:2], progress=lambda t: clock.next_frame())
    assert np.array_equal(plain.states, timed.states)
    assert len(clock.frames) == 6 and all("dynamics" in f for f in clock.frames[2:])


def test_retrieval_stage_benchmark_times_every_call():
    from pftrack.bench.retrieval import run_stage_benchmark

    db = _db()
    r = run_stage_benchmark(db, repeats=2, region=10)
    # Two shapes share each pose (and the periodic analytic walk repeats some exactly).
    assert r["rows"] == len(db) and r["distinct_poses"] == len(np.unique(db.angles[:, :10], axis=0)) <= len(db) // 2
    assert set(r["ms_median"]) == {"features_blocked", "features_rows_1t", "features_rows_2t", "query",
                                   "pose_distances", "nearest_900", "prior", "ar2_fit"}
    assert all(v > 0.0 for v in r["ms_median"].values())
