"""The database stage (pftrack.video.motiondb): --db at the input's rate, the cached default database."""

import multiprocessing

import pytest

from pftrack.database import build_database
from pftrack.render.shapes import default_shapes
from pftrack.sources import default_motions
from pftrack.video import motiondb
from pftrack.video.motiondb import build_jobs, database_at, default_database, default_database_path, load_database

TINY = {"walks": 2, "seconds": 1.0, "shapes": 1, "seed": 0}


@pytest.fixture
def tiny_default(monkeypatch):
    monkeypatch.setattr(motiondb, "DEFAULT_DB", TINY)


def test_default_database_is_built_once_then_loaded_from_the_cache(tmp_path, tiny_default):
    said = []
    db, path = default_database(15.0, tmp_path, said.append)
    assert path == default_database_path(15.0, tmp_path) and path.is_file()
    assert db.fps == 15.0 and len(db.motions) == 2 and len(said) == 1
    db2, path2 = default_database(15.0, tmp_path, said.append)
    assert path2 == path and len(db2) == len(db) and len(said) == 1          # no second build


def test_a_damaged_cache_is_rebuilt(tmp_path, tiny_default):
    path = default_database_path(15.0, tmp_path)
    path.write_bytes(b"not a database")
    db, _ = default_database(15.0, tmp_path)
    assert len(db) > 0


def test_a_given_database_is_resampled_to_the_inputs_rate(tmp_path):
    build_database(default_motions(2, 1.0, 30.0, seed=0), default_shapes()[:1], fps=30.0).save(tmp_path / "d.npz")
    db, path = load_database(str(tmp_path / "d.npz"))
    assert path == tmp_path / "d.npz"
    said = []
    same, _ = database_at(db, path, 30.0, tmp_path, said.append)
    assert same is db and said == []
    slow, p = database_at(db, path, 15.0, tmp_path, said.append)
    assert slow.fps == 15.0 and slow.meta["resampled_from_fps"] == 30.0 and p == path
    assert len(said) == 1 and "resampled" in said[0]
    assert load_database(None) == (None, None)


def _jobs_in_child(q):
    q.put(build_jobs())


def test_a_daemonic_process_builds_without_children():
    # Dask's worker processes are daemonic, and a daemonic process may not start a process pool.
    assert build_jobs() == motiondb.BUILD_JOBS
    ctx = multiprocessing.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_jobs_in_child, args=(q,), daemon=True)
    p.start()
    assert q.get(timeout=60) == 1
    p.join(timeout=60)
