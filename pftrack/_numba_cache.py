"""Guard against stale numba caches across kernel modules.

numba's ``cache=True`` keys a cached kernel on the source file that defines
it, so a kernel that calls jitted helpers from *other* modules keeps its old
machine code after only a helper's file changed, silently computing the old
thing. Each kernel package calls :func:`invalidate_if_changed` at import with
all its kernel sources: if their combined hash differs from the one recorded
beside the cache, the package's cache files are removed before any kernel is
compiled or loaded.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from pathlib import Path

_STAMP = "pftrack-kernel-sources.sha256"


def invalidate_if_changed(package_dir: str | Path, sources: list[str]) -> bool:
    """Remove the package's numba cache files if its kernel sources changed; True if removed.

    Only the default cache location (``__pycache__`` beside the sources) is
    handled; with ``NUMBA_CACHE_DIR`` set the user manages the cache. Any
    OS error (read-only install) leaves things as they are.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    d = Path(package_dir)
    h = hashlib.sha256()
    for name in sorted(sources):
        with contextlib.suppress(OSError):
            h.update(name.encode() + b"\0" + (d / name).read_bytes())
    digest = h.hexdigest()
    cache = d / "__pycache__"
    stamp = cache / _STAMP
    try:
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return False
        removed = False
        if cache.is_dir():
            for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
                f.unlink()
                removed = True
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest + "\n")
        return removed
    except OSError:
        return False
