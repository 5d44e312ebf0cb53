"""The initialisation stage: the poses of frames 0 and 1, given (``--init``) or found automatically.

Automatic initialisation is :func:`pftrack.track.initialise.auto_init` on the masks as
tracked (mirrored for a right-to-left walk); given poses are mapped into that frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import PftrackError
from .normalise import Orientation


@dataclass
class Start:
    """The initial states in the tracked frame and the ``run.json`` ``initialisation`` record."""

    states: np.ndarray      # (2, 16)
    record: dict


def init_path_for(name: str, path: Path, init: str | None, n_inputs: int) -> Path | None:
    """The init file of an input (--init FILE for one input, --init DIR/<name>.json|.csv), or None
    for automatic initialisation (--init auto, the default).

    Raises
    ------
    PftrackError
        --init FILE with several inputs, or --init DIR without this input's file.
    """
    if init is None or init == "auto":
        return None
    ip = Path(init)
    if not ip.is_dir():
        if n_inputs > 1:
            raise PftrackError("--init FILE gives the poses of one input; with several inputs pass "
                               "--init DIR holding <name>.json (or .csv) per input, or --init auto")
        return ip
    for c in (ip / f"{name}.json", ip / f"{name}.csv", ip / f"{path.stem}.json", ip / f"{path.stem}.csv"):
        if c.is_file():
            return c
    raise PftrackError(f"--init {ip}: no {name}.json or {name}.csv for this input "
                       "(add its labels, or track it with --init auto)")


def given_start(init: np.ndarray, init_path: Path, frame: Orientation) -> Start:
    """Given initial states (input pixels) as tracked."""
    return Start(frame.states(init), {"kind": "file", "path": str(Path(init_path).resolve())})


def automatic_start(masks: list[np.ndarray], db, body, weights: dict | None, seed: int) -> Start:
    """Initial states found from the first masks (already as tracked) by ``auto_init``.

    ``weights`` default to the body kind's (:func:`pftrack.track.objective.default_weights`).
    """
    from ..track.initialise import auto_init
    from ..track.objective import default_weights

    t0 = time.perf_counter()
    auto = auto_init(masks, db, body, weights=weights or default_weights(body.kind), seed=seed)
    return Start(auto.states, auto.record() | {"seconds": round(time.perf_counter() - t0, 3)})
