"""The batch runner (pftrack.video.batch, pftrack.runner): the default database against real Dask
processes, and a task that fails in a worker is a failed input, not the end of the batch.

The Dask test starts its own ``dask scheduler`` and ``dask worker --nworkers 2 --nthreads 1`` (process
workers are daemonic: a default database built inside a task could not start its process pool) and
tracks a batch without ``--db``.
"""

import json
import operator
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from pftrack.evaluation.sequences import render_validation_sequence
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.posesio import PoseTable, write_poses_csv
from pftrack.render.shapes import holdout_shape
from pftrack.runner import run_tasks
from pftrack.video.batch import build_default_databases, track_inputs
from pftrack.video.motiondb import default_database_path
from pftrack.video.options import TrackOptions

FPS, N = 15.0, 6
NAMES = ("walk_a", "walk_b")
START_S = 60.0


def make_inputs(d: Path) -> None:
    (d / "init").mkdir(parents=True)
    for i, name in enumerate(NAMES):
        walk = sample_walk(load_default_gait_model(), N, FPS, np.random.default_rng([31 + i, 1]))
        seq = render_validation_sequence(walk, holdout_shape(), FPS, height_px=100, kinds=())
        (d / "inputs" / name).mkdir(parents=True)
        for k, m in enumerate(seq.masks):
            assert cv2.imwrite(str(d / "inputs" / name / f"{k:03d}.png"), np.pad(m, 12) * 255)
        write_poses_csv(d / "init" / f"{name}.csv", PoseTable(np.arange(N), np.arange(N) / FPS, seq.truth[:, :14],
                                                             seq.joints + 12))


def test_tasks_that_raise_in_workers_are_reported_not_raised():
    results, errors = {}, {}
    run_tasks(operator.truediv, [(1, 2), (1, 0), (3, 1)], results.__setitem__, jobs=2,
              on_error=lambda i, e: errors.__setitem__(i, e))
    assert results == {0: 0.5, 2: 3.0} and list(errors) == [1] and isinstance(errors[1], ZeroDivisionError)
    with pytest.raises(ZeroDivisionError):                       # without on_error the run stops, as before
        run_tasks(operator.truediv, [(1, 0), (1, 1)], lambda i, r: None, jobs=2)


def test_an_unexpected_error_in_a_worker_is_a_failed_input(tmp_path, monkeypatch):
    make_inputs(tmp_path)

    def broken_task(*args, **kw):
        raise RuntimeError("disk on fire")

    # jobs=1 would run in this process (its traceback shown); in workers it becomes the input's reason.
    def fake_run_tasks(fn, tasks, on_result, jobs=1, dask=None, local_fn=None, on_error=None):
        for i, _ in enumerate(tasks):
            try:
                broken_task()
            except RuntimeError as e:
                on_error(i, e)

    monkeypatch.setattr("pftrack.runner.run_tasks", fake_run_tasks)
    summary = track_inputs([tmp_path / "inputs"], tmp_path / "out",
                           TrackOptions(db="unused.npz", init=str(tmp_path / "init")), jobs=2)
    assert summary["counts"] == {"failed": 2}
    assert all("RuntimeError: disk on fire" in e["reason"] for e in summary["inputs"])
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["counts"] == {"failed": 2}


def test_default_databases_are_built_once_per_rate(tmp_path, monkeypatch):
    monkeypatch.setattr("pftrack.video.motiondb.DEFAULT_DB", {"walks": 2, "seconds": 1.0, "shapes": 1, "seed": 0})
    make_inputs(tmp_path)
    tasks = [("walk_a", tmp_path / "inputs" / "walk_a"), ("walk_b", tmp_path / "inputs" / "walk_b"),
             ("gone", tmp_path / "inputs" / "gone")]                     # an input that fails on its own
    paths = build_default_databases(tasks, TrackOptions(fps=FPS), tmp_path / "cache")
    assert paths == [default_database_path(FPS, tmp_path / "cache")] and paths[0].is_file()


def _start(cmd, log):
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(p):
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGTERM)
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


@pytest.fixture
def dask_cluster(tmp_path):
    """The address of a real ``dask scheduler`` with two process workers, or a skip with the reason."""
    distributed = pytest.importorskip("distributed", reason="the Dask distributed package is not installed "
                                                            "(pip install 'pftrack[dask]')")
    dask = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")
    if dask is None:
        pytest.skip("the `dask` command is not on PATH")
    sfile, log = tmp_path / "scheduler.json", open(tmp_path / "dask.log", "w")
    procs = [_start([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                     "--scheduler-file", str(sfile)], log)]
    try:
        t0 = time.monotonic()
        while not sfile.is_file() or not sfile.read_text().strip():
            if time.monotonic() - t0 > START_S or procs[0].poll() is not None:
                pytest.skip(f"the dask scheduler did not start: {(tmp_path / 'dask.log').read_text()[-300:]}")
            time.sleep(0.2)
        address = json.loads(sfile.read_text())["address"]
        procs.append(_start([dask, "worker", address, "--nworkers", "2", "--nthreads", "1", "--no-dashboard"],
                            log))
        with distributed.Client(address, timeout=START_S) as client:
            try:
                client.wait_for_workers(2, timeout=START_S)
            except (TimeoutError, OSError) as e:
                pytest.skip(f"the dask workers did not start ({e}): {(tmp_path / 'dask.log').read_text()[-300:]}")
        yield address
    finally:
        for p in reversed(procs):
            _stop(p)
        log.close()


def test_a_batch_without_db_on_real_dask_process_workers(tmp_path, dask_cluster):
    make_inputs(tmp_path)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "pftrack", "--quiet", "track", tmp_path / "inputs", "--out", out,
                        "--init", tmp_path / "init", "--particles", "30", "--layers", "3", "--fps", str(FPS),
                        "--dask", dask_cluster], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["counts"] == {"done": 2}, s
    for name in NAMES:
        run = json.loads((out / name / "run.json").read_text())
        # The workers loaded the database the client built (one file, in the batch's cache).
        assert run["inputs"]["database"] == str(default_database_path(FPS, (out / ".cache").resolve()))


def test_a_task_failing_on_a_real_dask_worker_is_a_failed_input(tmp_path, dask_cluster):
    make_inputs(tmp_path)
    # A Dask worker unpickles a TrackOptions whose settings the tracker refuses with a TypeError (no user
    # error path checks them there): the task raises on the worker.
    summary = track_inputs([tmp_path / "inputs"], tmp_path / "out",
                           TrackOptions(init=str(tmp_path / "init"), fps=FPS, settings={"no_such_setting": 1}),
                           dask=dask_cluster)
    assert summary["counts"] == {"failed": 2}, summary
    assert all("unexpected error in the worker: TypeError" in e["reason"] for e in summary["inputs"])
