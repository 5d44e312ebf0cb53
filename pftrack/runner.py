"""Run one function over many independent tasks: in this process, in worker processes, or on Dask.

:func:`run_tasks` calls ``on_result(i, result)`` in the calling process as each
task finishes (in completion order), so the caller can record progress as it
goes. The task function handles the errors it expects (a failed input is a
result); anything else it raises stops the run, unless the task ran in a worker
and the caller passed ``on_error`` (then it is reported to that instead).

Interruption (Ctrl-C) and faults:

* a Ctrl-C is deferred to the next :func:`checkpoint` (the task calls it at every
  progress update, i.e. every frame), where it becomes ``KeyboardInterrupt``: an
  exception raised by the signal at an arbitrary point would be swallowed when it
  lands in a finaliser (``Exception ignored in ...``) and the run would go on. A
  second Ctrl-C interrupts at once;
* worker processes come from :func:`pftrack.parallel.process_pool`; a worker that
  gets SIGINT stops its task at the next checkpoint and refuses the tasks already
  queued to it. The caller, interrupted, forwards SIGINT to the workers, cancels the
  queued tasks, waits for the workers to stop and re-raises the interrupt;
* a worker whose parent dies (``kill -9``) exits at once instead of finishing its
  task unobserved and racing a re-run (its temporary file, if any, is left for the
  re-run to remove);
* Dask tasks are cancelled on interruption; a task already running on a worker
  cannot be stopped and finishes (its files are still written atomically).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import threading
import time
import uuid
from concurrent.futures import FIRST_COMPLETED, wait
from typing import Any, Callable, Sequence

from .errors import PftrackError
from .parallel import process_pool

POLL_S = 0.2
_STOP = False          # a Ctrl-C is waiting for the next checkpoint


def checkpoint() -> None:
    """Raise ``KeyboardInterrupt`` if a Ctrl-C was deferred to this point."""
    if _STOP:
        raise KeyboardInterrupt


def _set_stop() -> None:
    global _STOP
    _STOP = True


@contextlib.contextmanager
def deferred_sigint():
    """In the main thread: the first Ctrl-C sets the flag :func:`checkpoint` raises on, a second
    one interrupts at once."""
    global _STOP
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum, frame):
        _set_stop()
        signal.signal(signal.SIGINT, previous)

    signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        _STOP = False


def _worker_sigint(signum, frame):
    # Busy or idle, a worker is only ever signalled to stop the batch: it refuses its queued tasks too.
    _set_stop()


def _exit_with_parent(sentinel) -> None:
    multiprocessing.connection.wait([sentinel])
    os._exit(70)


def _worker_init() -> None:
    signal.signal(signal.SIGINT, _worker_sigint)
    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=_exit_with_parent, args=(parent.sentinel,), daemon=True).start()


def _in_worker(fn, args):
    checkpoint()
    return fn(*args)


def _interrupt_workers(pool) -> None:
    # The executor keeps its worker processes in a private dict; no public API stops a running task.
    for p in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            if p.is_alive():
                os.kill(p.pid, signal.SIGINT)
        except (OSError, ValueError):
            pass


def _deliver(i: int, future, on_result, on_error) -> None:
    """``on_result(i, result)``, or ``on_error(i, exception)`` when the task raised an ``Exception``
    and there is an ``on_error`` (a ``KeyboardInterrupt`` always propagates)."""
    try:
        res = future.result()
    except Exception as e:
        if on_error is None:
            raise
        on_error(i, e)
        return
    on_result(i, res)


def _run_pool(fn, tasks, jobs, on_result, on_error=None) -> None:
    pool = process_pool(min(jobs, len(tasks)), initializer=_worker_init)
    try:
        futures = {pool.submit(_in_worker, fn, tuple(args)): i for i, args in enumerate(tasks)}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            for f in sorted(done, key=futures.get):
                _deliver(futures[f], f, on_result, on_error)
            checkpoint()
    except BaseException:
        _interrupt_workers(pool)
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def dask_client(address: str, timeout: float = 10.0):
    """A ``distributed.Client`` of the scheduler at ``address``, waiting up to ``timeout`` seconds.

    Raises
    ------
    PftrackError
        ``distributed`` is not installed, or no scheduler answers at ``address``.
    """
    try:
        from distributed import Client
    except ImportError:
        raise PftrackError("--dask needs the Dask distributed package: pip install 'pftrack[dask]'") from None
    try:
        return Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise PftrackError(f"cannot connect to the Dask scheduler at {address}: {e}") from None


def _run_dask(fn, tasks, address, on_result, on_error=None) -> None:
    from distributed import as_completed as dask_completed

    client = dask_client(address)
    try:
        run = uuid.uuid4().hex[:8]
        futures = [client.submit(fn, *args, pure=False, key=f"pftrack-{run}-{i}") for i, args in enumerate(tasks)]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            ready = dask_completed(futures, loop=client.loop)
            while not ready.is_empty():
                for f in ready.next_batch(block=False):
                    _deliver(index[f.key], f, on_result, on_error)
                checkpoint()
                time.sleep(POLL_S / 4)
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        client.close()


def run_tasks(fn: Callable[..., Any], tasks: Sequence[Sequence], on_result: Callable[[int, Any], None],
              jobs: int = 1, dask: str | None = None, local_fn: Callable[..., Any] | None = None,
              on_error: Callable[[int, Exception], None] | None = None) -> None:
    """Call ``fn(*tasks[i])`` for every task and ``on_result(i, result)`` as each finishes.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled for workers and Dask).
    tasks : sequence of argument tuples
    on_result : callable
        Called in this process, in completion order.
    jobs : int
        Worker processes (1: run in this process, in order).
    dask : str, optional
        Address of a Dask scheduler (``tcp://host:8786``): one Dask task per task instead.
    local_fn : callable, optional
        What runs a task in this process (jobs 1, no Dask), e.g. ``fn`` with live progress
        output bound; default ``fn``.
    on_error : callable, optional
        Called in this process as ``on_error(i, exception)`` when a task run by a worker
        process or on Dask raised an ``Exception`` (instead of stopping the run). A task run
        in this process is not covered: its exception propagates with its traceback.

    Raises
    ------
    KeyboardInterrupt
        After stopping the workers (see the module doc); ``fn`` must call
        :func:`checkpoint` now and then for a Ctrl-C to stop it.
    PftrackError
        ``dask`` given but unusable.
    """
    if not tasks:
        return
    with deferred_sigint():
        if dask:
            _run_dask(fn, tasks, dask, on_result, on_error)
        elif jobs > 1 and len(tasks) > 1:
            _run_pool(fn, tasks, jobs, on_result, on_error)
        else:
            run = local_fn or fn
            for i, args in enumerate(tasks):
                checkpoint()
                on_result(i, run(*args))
