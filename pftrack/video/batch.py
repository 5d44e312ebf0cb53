"""The batch runner: every input of ``pftrack track``, here, in worker processes or on Dask.

An input that fails is a ``failed`` entry of ``summary.json`` with its one-line reason
(a user error, or an unexpected error of a task run by a worker process or a Dask
worker); the others go on. A full disk or a read-only file system stops the batch.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import json
import os
import re
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Callable

from ..errors import PftrackError
from ..fileio import write_text_atomic
from ..progress import DISABLED, Progress
from .motiondb import default_database
from .options import TrackOptions, is_done, job_key
from .pipeline import track_input
from .record import run_log
from .source import frame_rate


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`track_inputs`; ``summary`` is what ``summary.json`` holds now."""

    def __init__(self, summary: dict):
        super().__init__()
        self.summary = summary


# Write errors that would fail every later input as well: they stop the batch.
_FATAL_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS}
_TEMP_RANDOM = re.compile(r"[a-z0-9_]{8}")


def is_atomic_temp(filename: str) -> bool:
    """Is this the name of a temporary file of :func:`pftrack.fileio.atomic_path`?

    Those are ``.<name>.<8 random characters><the name's suffixes, or .tmp>``; one is
    left behind only when its process was killed (``kill -9``) while writing.
    """
    if not filename.startswith("."):
        return False
    f = filename[1:]
    for i, ch in enumerate(f):
        if ch == "." and i > 0:
            name, rest = f[:i], f[i + 1:]
            if _TEMP_RANDOM.fullmatch(rest[:8]) and rest[8:] == ("".join(Path(name).suffixes) or ".tmp"):
                return True
    return False


def remove_stale_temps(folder: Path, subfolders=("overlay", "masks")) -> int:
    """Delete the temporary files killed runs left in ``folder`` (and its ``subfolders``); how many."""
    n = 0
    for d in [Path(folder)] + [Path(folder) / s for s in subfolders]:
        try:
            files = [f for f in d.iterdir() if is_atomic_temp(f.name) and f.is_file()]
        except OSError:
            continue
        for f in files:
            with contextlib.suppress(OSError):
                f.unlink()
                n += 1
    return n


def _check_writable(folder: Path) -> None:
    """Refuse an output folder that cannot be written before any input is tracked."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".pftrack-write-test.", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise PftrackError(f"cannot write to the output folder {folder}: {e.strerror or e}") from None


def _track_task(name: str, path: Path, odir: Path, opts: TrackOptions, n_inputs: int, cache_dir: Path,
                progress: Progress | None = None, warn: Callable | None = None) -> dict:
    """Track one input of a batch, here, in a worker process or on a Dask worker.

    Returns its summary entry fields, plus ``messages`` (the warnings, when no live
    ``warn`` was given) and ``log`` (:func:`run_log`) for the caller to print. A user
    error is a ``failed`` entry; any other exception propagates (to the runner, which
    makes it a ``failed`` entry too when the task ran in a worker: :func:`_failed_task`).
    """
    from ..runner import checkpoint

    messages: list[str] = []
    t0 = time.perf_counter()
    res: dict = {}
    # Every progress update (each frame) is a point where a Ctrl-C stops the input.
    progress = (progress or Progress(enabled=False)).with_check(checkpoint)
    try:
        remove_stale_temps(odir)
        run = track_input(name, path, odir, opts, n_inputs=n_inputs, cache_dir=cache_dir,
                          progress=progress, warn=warn or messages.append)
        res.update(status="done", frames=run["inputs"]["frames"], frames_per_status=run["frames_per_status"],
                   mirrored=run["mirrored"], per_frame_s=run["seconds"]["per_frame_mean"],
                   log=run_log(name, run))
    except PftrackError as e:
        cause = e.__cause__
        res.update(status="failed", reason=str(e),
                   fatal=isinstance(cause, OSError) and cause.errno in _FATAL_ERRNOS)
    res["seconds"] = round(time.perf_counter() - t0, 3)
    res["messages"] = messages
    return res


def _failed_task(exc: Exception) -> dict:
    """The summary entry fields of a task that raised an unexpected error in a worker."""
    return {"status": "failed", "reason": f"unexpected error in the worker: {type(exc).__name__}: {exc}"[:500],
            "seconds": None, "messages": []}


def build_default_databases(tasks, opts: TrackOptions, cache_dir: Path, warn: Callable | None = None,
                            progress: Progress | None = None) -> list[Path]:
    """Build (or find) the default database of every rate the tasks' inputs are tracked at, here.

    Run by the client before a batch goes to worker processes or Dask: the workers then
    load the cached file instead of each building it, and a Dask worker (a daemonic
    process, which may not start the build's process pool) never builds it. An input
    that cannot be opened is skipped: its task fails with the reason.

    Returns
    -------
    list of Path
        The database files, one per rate.
    """
    from ..io.sources import open_source

    rates = set()
    for task in tasks:
        try:
            rates.add(frame_rate(opts, open_source(task[1])))
        except PftrackError:
            continue
    return [default_database(fps, cache_dir, warn, progress)[1] for fps in sorted(rates)]


def track_inputs(inputs, out_dir, opts: TrackOptions, progress: Progress | None = None, warn=None, say=None,
                 jobs: int = 1, dask: str | None = None) -> dict:
    """Track every input (frames folders, videos, collections); write and return ``summary.json``.

    One frames folder or video is written directly in ``out_dir``; several (or a
    collection folder) under ``out_dir/<name>/``. An input that fails is recorded with
    its reason and the others go on, except after a full disk or a read-only file
    system (PftrackError). ``summary.json`` is rewritten as each input finishes, so it
    stays consistent when the run is stopped.

    Parameters
    ----------
    inputs : list of paths
    out_dir : path
    opts : TrackOptions
    progress : pftrack.progress.Progress, optional
        Bars (per step with ``jobs=1``, per input otherwise) and the ``--verbose`` log.
    warn, say : callable, optional
        Print a warning, a line of the normal output.
    jobs : int
        Inputs tracked at once in worker processes (:func:`pftrack.parallel.process_pool`).
    dask : str, optional
        Address of a Dask scheduler: one task per input there (the workers must see the
        same paths: ``pip install 'pftrack[dask]'``).

    Raises
    ------
    Interrupted
        Ctrl-C; ``summary.json`` lists the inputs done so far, the others as
        ``interrupted``.
    """
    from ..io.sources import expand_inputs
    from ..runner import run_tasks

    progress = progress or DISABLED
    out = Path(out_dir)
    named = expand_inputs(inputs)
    single = len(named) == 1 and len(inputs) == 1 and Path(named[0][1]) == Path(inputs[0])
    _check_writable(out)
    remove_stale_temps(out, subfolders=(".cache",))
    entries, tasks, todo = [], [], []
    for name, path in named:
        odir = out if single else out / name
        entry = {"name": name, "input": str(path), "out": str(odir), "status": "pending"}
        entries.append(entry)
        if not opts.force and is_done(odir, job_key(path, opts)):
            entry.update(status="skipped", reason="already done (use --force to redo)", seconds=0.0)
            if say:
                say(f"{name}: already done, skipped (--force to redo)")
        else:
            # Absolute paths: a Dask worker does not run in this directory.
            todo.append(entry)
            tasks.append((name, Path(path).absolute(), odir.absolute(), opts, len(named),
                          (out / ".cache").absolute()))

    def write_summary() -> dict:
        summary = {"pftrack_summary": 1, "command": opts.argv, "inputs": entries,
                   "counts": dict(Counter(e["status"] for e in entries))}
        if not single or entries[0]["status"] != "failed":
            write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
        return summary

    parallel = bool(dask) or (jobs > 1 and len(tasks) > 1)
    if parallel and not opts.db:
        build_default_databases(tasks, opts, (out / ".cache").absolute(), warn, progress)
    batch_bar = progress.bar("inputs", len(tasks), unit="inputs") if parallel else None
    finished = 0

    def on_result(i: int, res: dict) -> None:
        nonlocal finished
        entry = todo[i]
        for m in res.pop("messages"):
            if warn:
                warn(f"{entry['name']}: {m}")
        log, fatal, per_frame = res.pop("log", None), res.pop("fatal", False), res.pop("per_frame_s", None)
        entry.update(res)
        finished += 1
        if batch_bar:
            batch_bar(finished)
        if log:
            progress.log(log)
        if say and entry["status"] == "done":
            st = ", ".join(f"{k} {v}" for k, v in entry["frames_per_status"].items() if v)
            say(f"{entry['name']}: wrote {entry['out']}/poses.csv: {entry['frames']} frames ({st}), "
                f"{per_frame:.3f} s per frame")
        if fatal:
            raise PftrackError(entry["reason"] + (" (the batch stopped; re-run the same command to resume)"
                                                  if len(named) > 1 else ""))
        write_summary()

    try:
        run_tasks(_track_task, tasks, on_result, jobs=jobs, dask=dask,
                  local_fn=functools.partial(_track_task, progress=progress, warn=warn),
                  on_error=lambda i, exc: on_result(i, _failed_task(exc)))
    except KeyboardInterrupt:
        for e in todo:
            if e["status"] == "pending":
                e["status"] = "interrupted"
        summary = {}
        with contextlib.suppress(PftrackError):
            summary = write_summary()
        raise Interrupted(summary) from None
    except PftrackError:
        with contextlib.suppress(PftrackError):
            write_summary()
        raise
    finally:
        if batch_bar:
            batch_bar.close()
    return write_summary()
