"""The software and machine a result was computed on, for ``run.json`` and ``results.json``.

Two runs of the same command on the same data can differ with the machine: numba compiles its
kernels for the host CPU (``cache=True`` caches them per CPU), and a kernel vectorised with
AVX-512 sums in another order than one with AVX2. The particle search's estimates agree to two
decimals across such machines; Powell's line searches can follow the last bits to another local
minimum (docs/results.md, "Machines"). So a result records both.
"""

from __future__ import annotations

import os
import platform

import numpy as np

from . import __version__


def versions() -> dict:
    """Versions of pftrack and the libraries whose numbers a result depends on."""
    import cv2
    import numba
    import scipy

    return {"pftrack": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__, "opencv": cv2.__version__}


def machine() -> dict:
    """The machine: ``cpus``, ``platform``, ``python``, ``cpu_model`` (``/proc/cpuinfo``, null
    elsewhere) and ``jit_target``, the CPU name LLVM compiles numba's kernels for (e.g. ``znver5``)."""
    return {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "cpu_model": cpu_model(), "jit_target": jit_target()}


def cpu_model() -> str | None:
    """The CPU's model name (``/proc/cpuinfo``, else ``platform.processor()``), or None."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def jit_target() -> str | None:
    """The host CPU name LLVM targets when numba compiles a kernel, or None when unknown."""
    try:
        from llvmlite import binding
        return str(binding.get_host_cpu_name())
    except Exception:   # an llvmlite without it: the record says unknown rather than failing a run
        return None
