"""Faults of a `pftrack track` batch: kill -9 and Ctrl-C at several points, read-only and full disks.

After every interruption a re-run of the same command must finish the batch with
no half-written file left, every poses.csv readable, and no finished input tracked
twice (its run.json untouched). Ctrl-C exits 130 with one line and leaves
summary.json consistent with the files.
"""

import errno
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from pftrack import cli
from pftrack.fileio import atomic_path
from pftrack.posesio import read_poses_csv
from pftrack.videotrack import is_atomic_temp, remove_stale_temps
from test_batch import make_batch

DEADLINE_S = 120          # a generous bound for any one wait: a stuck run fails instead of hanging


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    return make_batch(tmp_path_factory.mktemp("faults"))


def start(batch, out, *extra):
    args = [sys.executable, "-m", "pftrack", "--quiet", *map(str, batch["args"]), "--out", str(out), "--save-masks",
            *map(str, extra)]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def wait_for(cond, p, what):
    t0 = time.monotonic()
    while not cond():
        if p.poll() is not None:
            pytest.fail(f"the run ended (exit {p.returncode}) before {what}: {p.stderr.read()}")
        if time.monotonic() - t0 > DEADLINE_S:
            p.kill()
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.005)


def masks_written(out, name, n):
    return lambda: len(list((out / name / "masks").glob("[0-9]*.png"))) >= n


def temp_files(out):
    return [p for p in out.rglob(".*") if p.is_file() and is_atomic_temp(p.name)]


def check_consistent(batch, out):
    """summary.json agrees with the files: done inputs have their run.json with the job key, others none."""
    s = json.loads((out / "summary.json").read_text())
    assert [e["name"] for e in s["inputs"]] == list(batch["names"])
    for e in s["inputs"]:
        run_json = out / e["name"] / "run.json"
        if e["status"] in ("done", "skipped"):
            assert json.loads(run_json.read_text())["job_key"]
            assert len(read_poses_csv(out / e["name"] / "poses.csv")) == batch["frames"]
        else:
            assert e["status"] in ("pending", "interrupted"), e
            assert not run_json.exists(), e
    return {e["name"]: e["status"] for e in s["inputs"]}


def test_kill_and_ctrl_c_then_resume(batch, tmp_path):
    out = tmp_path / "out"
    a, b, c = batch["names"]
    # 1. kill -9 as soon as the first input is done.
    p = start(batch, out)
    wait_for(lambda: (out / a / "run.json").exists(), p, "the first run.json")
    p.send_signal(signal.SIGKILL)
    p.wait()
    run_a = (out / a / "run.json").read_bytes()
    mtime_a = (out / a / "run.json").stat().st_mtime_ns
    # 2. Ctrl-C (to the process group, as a terminal does) in the middle of the second input.
    p = start(batch, out)
    wait_for(masks_written(out, b, 3), p, f"{b}'s third mask")
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=DEADLINE_S)
    lines = err.strip().splitlines()
    assert p.returncode == 130 and len(lines) == 1, err
    assert lines[0].startswith("pftrack: interrupted: ") and "run the same command again to resume" in lines[0]
    status = check_consistent(batch, out)
    assert status[a] == "skipped" and status[c] == "interrupted", status
    assert not temp_files(out), temp_files(out)          # Ctrl-C removes its temporary files
    # 3. kill -9 in the middle of the third input.
    p = start(batch, out)
    wait_for(masks_written(out, c, 3), p, f"{c}'s third mask")
    p.send_signal(signal.SIGKILL)
    p.wait()
    run_b = (out / b / "run.json").read_bytes()
    mtime_b = (out / b / "run.json").stat().st_mtime_ns
    # 4. The re-run finishes the batch.
    p = start(batch, out)
    _, err = p.communicate(timeout=DEADLINE_S)
    assert p.returncode == 0, err
    assert check_consistent(batch, out) == {a: "skipped", b: "skipped", c: "done"}
    assert (out / a / "run.json").read_bytes() == run_a and (out / a / "run.json").stat().st_mtime_ns == mtime_a
    assert (out / b / "run.json").read_bytes() == run_b and (out / b / "run.json").stat().st_mtime_ns == mtime_b
    assert not temp_files(out), temp_files(out)
    for name in batch["names"]:
        assert len(list((out / name / "masks").glob("*.png"))) == batch["frames"]
        assert json.loads((out / name / "run.json").read_text())["inputs"]["frames"] == batch["frames"]


def _descendants(pid):
    """Process ids whose parent chain reaches ``pid`` (from /proc)."""
    parents = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                parents[int(d.name)] = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    out, frontier = set(), {pid}
    while frontier:
        frontier = {q for q, pp in parents.items() if pp in frontier} - out
        out |= frontier
    return out


def _alive(pid):
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find the worker processes")
def test_ctrl_c_and_kill_9_with_jobs_stop_the_workers_then_resume(batch, tmp_path):
    out = tmp_path / "out"
    any_mask = lambda n: lambda: any(masks_written(out, name, n)() for name in batch["names"])  # noqa: E731
    p = start(batch, out, "--jobs", "2")
    wait_for(any_mask(3), p, "a worker's third mask")
    os.killpg(p.pid, signal.SIGINT)                      # the parent, the forkserver and the workers
    _, err = p.communicate(timeout=DEADLINE_S)
    lines = err.strip().splitlines()
    assert p.returncode == 130 and len(lines) == 1 and lines[0].startswith("pftrack: interrupted: "), err
    assert "interrupted" in check_consistent(batch, out).values()
    assert not temp_files(out), temp_files(out)
    t0 = time.time_ns()
    p = start(batch, out, "--jobs", "2")
    fresh = lambda: sum(q.stat().st_mtime_ns > t0 for q in out.glob("*/masks/*.png")) >= 3  # noqa: E731
    wait_for(fresh, p, "three masks written by the workers")
    workers = _descendants(p.pid)
    assert workers                                       # the forkserver and its workers
    p.send_signal(signal.SIGKILL)
    p.wait()
    t0 = time.monotonic()
    while any(_alive(q) for q in workers) and time.monotonic() - t0 < 10:
        time.sleep(0.05)
    assert not any(_alive(q) for q in workers), "worker processes outlived their killed parent"
    done_before = {n: (out / n / "run.json").read_bytes() for n in batch["names"] if (out / n / "run.json").exists()}
    p = start(batch, out)
    _, err = p.communicate(timeout=DEADLINE_S)
    assert p.returncode == 0, err
    status = check_consistent(batch, out)
    for n in batch["names"]:
        assert status[n] == ("skipped" if n in done_before else "done")
    for n, data in done_before.items():
        assert (out / n / "run.json").read_bytes() == data
    assert not temp_files(out), temp_files(out)


# -- stale temporary files -------------------------------------------------------------------------

def test_stale_temp_names_match_the_atomic_writer(tmp_path):
    """The clean-up recognises exactly the atomic writer's temporary files."""
    names = []
    for target in ("poses.csv", "run.json", "summary.json", "default_db_15fps_20w_15s_seed0.npz", "noext"):
        with pytest.raises(KeyboardInterrupt):
            with atomic_path(tmp_path / target) as tmp:
                names.append(tmp.name)
                assert is_atomic_temp(tmp.name), tmp.name
                raise KeyboardInterrupt
    assert not list(tmp_path.iterdir())
    for n in names:                        # as kill -9 leaves them
        (tmp_path / n).write_text("half")
    for keep in (".cache", ".hidden.txt", "poses.csv", ".poses.csv.abc.csv", ".poses.csv.ABCDEFGH.csv",
                 ".poses.csv.abcdefgh.json"):
        (tmp_path / keep).write_text("keep")
    assert remove_stale_temps(tmp_path) == len(names)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [".cache", ".hidden.txt", "poses.csv", ".poses.csv.abc.csv", ".poses.csv.ABCDEFGH.csv",
         ".poses.csv.abcdefgh.json"])


# -- read-only and full disks (in this process: the error comes before or instead of the work) -----

def _one_line_error(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pftrack: error: "), err
    return err[0]


def test_read_only_output_folder_is_refused_before_tracking(batch, tmp_path, capsys, monkeypatch):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    if os.access(out, os.W_OK):             # root ignores the mode: make the writes fail as they would
        real = tempfile.mkstemp

        def refuse(*a, dir=None, **kw):
            if dir is not None and Path(dir).resolve().is_relative_to(out.resolve()):
                raise PermissionError(errno.EACCES, "Permission denied")
            return real(*a, dir=dir, **kw)
        monkeypatch.setattr(tempfile, "mkstemp", refuse)
    try:
        code = cli.main(["--quiet", *map(str, batch["args"]), "--out", str(out)])
    finally:
        out.chmod(0o755)
    assert code == 2
    assert _one_line_error(capsys) == f"pftrack: error: cannot write to the output folder {out}: Permission denied"
    assert list(out.iterdir()) == []


def test_full_disk_stops_the_batch_with_one_line_and_resumes(batch, tmp_path, capsys, monkeypatch):
    out = tmp_path / "full"
    a, b, c = batch["names"]
    real = os.replace

    def full(src, dst):
        # The disk fills up while the first input's poses.json is written.
        if Path(dst).name == "poses.json":
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(src, dst)
    monkeypatch.setattr(os, "replace", full)
    code = cli.main(["--quiet", *map(str, batch["args"]), "--out", str(out)])
    assert code == 2
    line = _one_line_error(capsys)
    assert f"cannot write {out / a / 'poses.json'}: No space left on device" in line
    assert "the batch stopped; re-run the same command to resume" in line
    s = {e["name"]: e for e in json.loads((out / "summary.json").read_text())["inputs"]}
    assert s[a]["status"] == "failed" and "No space left on device" in s[a]["reason"]
    assert s[b]["status"] == s[c]["status"] == "pending"       # not attempted on a full disk
    assert not temp_files(out) and not (out / a / "run.json").exists()
    # Space freed: the same command finishes the batch.
    monkeypatch.setattr(os, "replace", real)
    assert cli.main(["--quiet", *map(str, batch["args"]), "--out", str(out)]) == 0
    assert check_consistent(batch, out) == {a: "done", b: "done", c: "done"}
