"""The motion database stage: ``--db`` at the input's rate, or the embedded default one.

The default database is rendered from the gait model at the input's fps and cached
under ``cache_dir``; a batch run in worker processes or on Dask builds it once first
(:func:`pftrack.video.batch.track_inputs`), so a task only loads it.
"""

from __future__ import annotations

import multiprocessing
from pathlib import Path
from typing import Callable

from ..errors import PftrackError
from ..fileio import atomic_path
from ..progress import DISABLED, Progress

DEFAULT_DB = {"walks": 20, "seconds": 4.0, "shapes": 15, "seed": 0}
BUILD_JOBS = 2


def default_database_path(fps: float, cache_dir: str | Path) -> Path:
    """Where :func:`default_database` caches the default database at ``fps``."""
    c = DEFAULT_DB
    return Path(cache_dir) / f"default_db_{fps:g}fps_{c['walks']}w_{c['shapes']}s_seed{c['seed']}.npz"


def build_jobs() -> int:
    """Processes that render the default database: 1 inside a daemonic process (a Dask worker,
    a multiprocessing pool worker), which may not have children."""
    return 1 if multiprocessing.current_process().daemon else BUILD_JOBS


def default_database(fps: float, cache_dir: str | Path, warn: Callable | None = None,
                     progress: Progress | None = None):
    """The embedded default database at ``fps`` (sampled from the gait model), cached in ``cache_dir``.

    ``progress`` draws a bar over the rendered (walk, shape) pairs while it is built.

    Returns
    -------
    (MotionDatabase, Path)
        The database and its cache file.
    """
    from ..database import MotionDatabase, build_database
    from ..render.shapes import default_shapes
    from ..sources import default_motions

    c = DEFAULT_DB
    path = default_database_path(fps, cache_dir)
    if path.exists():
        try:
            return MotionDatabase.load(path), path
        except PftrackError:
            pass                           # a damaged cache is rebuilt
    if warn:
        warn(f"building the default motion database at {fps:g} fps (cached in {path.parent})")
    bar = (progress or DISABLED).bar("default database", c["walks"] * c["shapes"], unit="walks")
    db = build_database(default_motions(c["walks"], c["seconds"], fps, seed=c["seed"]),
                        default_shapes()[:c["shapes"]], fps=fps, jobs=build_jobs(), progress=bar)
    bar.close()
    db.meta.update(source="embedded gait model", seed=c["seed"])
    with atomic_path(path) as tmp:
        db.save(tmp)
    return db, path


def load_database(db: str | None):
    """The ``--db`` database and its path, or (None, None) for the default one."""
    from ..database import MotionDatabase

    if not db:
        return None, None
    return MotionDatabase.load(Path(db)), Path(db)


def database_at(db, db_path, fps: float, cache_dir: str | Path, warn: Callable | None = None,
                progress: Progress | None = None):
    """The database to track at ``fps``: the default one when ``db`` is None, else ``db`` resampled
    to ``fps`` if it has another rate (the local AR(2) models must be learnt at the video's rate).

    Returns
    -------
    (MotionDatabase, Path)
    """
    if db is None:
        return default_database(fps, cache_dir, warn, progress)
    if abs(fps - db.fps) > 1e-6 * db.fps:
        db = db.resampled(fps)
        if warn:
            warn(f"note: the database ({db.meta['resampled_from_fps']:g} fps) was resampled to the video's "
                 f"{fps:g} fps (features interpolated; `pftrack db build --fps {fps:g}` renders them exactly)")
    return db, db_path
