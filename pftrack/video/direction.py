"""The walking direction of an input without translation: from the silhouettes' own shape.

Aligned silhouettes (:mod:`pftrack.video.kind`) never move across the frame, so the
centroid (:func:`pftrack.video.normalise.orientation`) cannot tell the direction. The
database walks toward +x: the first frames are initialised automatically as they are and
mirrored (:func:`pftrack.track.initialise.auto_init`, K frames of likelihood and motion),
and the orientation whose best start has the lower mean energy wins. A walker seen from
the wrong side fits no database pose well (knees and feet bend the wrong way), so the
margin is wide (mean energies of about 1 against 10 on rendered walks,
``tests/test_video_direction.py``). The winner's start is kept for tracking.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pathlib import Path

from .initialise import Start, automatic_start, given_start
from .kind import InputKind
from .normalise import Orientation, orientation


@dataclass
class EnergyDirection:
    """The orientation chosen by energy, the energy of each side and the winner's start."""

    frame: Orientation
    energies: dict          # direction -> mean energy of its best automatic start
    start: Start

    def record(self) -> dict:
        """The ``run.json`` ``direction_method`` record."""
        return {"method": "energy", "energy": {k: round(float(v), 4) for k, v in self.energies.items()}}


def energy_direction(head: list[np.ndarray], db, body, weights, seed: int) -> EnergyDirection:
    """Decide ltr or rtl by initialising the first masks (input orientation) both ways.

    Parameters
    ----------
    head : the first masks as in the input
    db, body : the tracker's database and body model (in the tracked frame, walking toward +x)
    weights : objective weights (None: the body kind's defaults)
    seed : the initialisation's seed
    """
    width = int(head[0].shape[1])
    starts, energies = {}, {}
    for direction in ("ltr", "rtl"):
        frame = Orientation(direction, width)
        starts[direction] = automatic_start([frame.mask(m) for m in head], db, body, weights, seed)
        energies[direction] = starts[direction].record["score"]
    best = min(energies, key=energies.get)
    return EnergyDirection(Orientation(best, width), energies, starts[best])


def orient_and_start(head: list[np.ndarray], kind: InputKind, direction: str, init: np.ndarray | None,
                     init_path: Path | None, db, body, weights, seed: int) -> tuple[Orientation, dict, Start]:
    """The orientation of an input, how it was decided, and the start in the tracked frame.

    Aligned inputs with ``direction`` auto: by energy (:func:`energy_direction`, whose start is
    kept when ``init`` is None); otherwise the given direction or the centroid's
    (:func:`pftrack.video.normalise.orientation`). ``init`` (input pixels) is mapped into the
    tracked frame; without it the start is found automatically.

    Returns
    -------
    (Orientation, dict, Start)
        The dict is ``run.json``'s ``direction_method``.
    """
    start = None
    if kind.aligned and direction == "auto":
        by_energy = energy_direction(head, db, body, weights, seed)
        frame, record, start = by_energy.frame, by_energy.record(), by_energy.start
    else:
        frame = orientation(head, direction)
        record = {"method": "option" if direction != "auto" else "centroid"}
    if init is not None:
        start = given_start(init, init_path, frame)
    elif start is None:
        start = automatic_start([frame.mask(m) for m in head], db, body, weights, seed)
    return frame, record, start
