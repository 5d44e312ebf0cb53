"""Worker processes that are safe to start from a process already running numba's OpenMP threads.

Forking a process whose OpenMP runtime has started threads is unsafe (GNU
OpenMP aborts the child: "fork() called from a process already using GNU
OpenMP"), and any pftrack process that has scored a likelihood has. Workers
therefore come from a ``forkserver`` (a clean process that forks the
workers) where the platform has one, else from ``spawn``.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor


def process_pool(jobs: int, initializer=None, initargs=()) -> ProcessPoolExecutor:
    """A ``ProcessPoolExecutor`` of ``jobs`` workers started by forkserver (or spawn)."""
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    return ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context(method),
                               initializer=initializer, initargs=initargs)
