"""Normalisation of the silhouettes to the database's frame: walking direction (mirroring) and scale.

Mirroring convention
--------------------
The database walks toward +x. When the silhouette's centroid moves toward -x over
the first frames (or ``direction="rtl"``), every mask is flipped left-right for
tracking (``x' = W - 1 - x``, W the frame width) and the given initial poses with
it (joints ``x' = W - 1 - x``; angles ``a' = -a``; root ``x' = W - 1 - x``). The
track is mapped back the same way, so ``poses.csv`` is in the input's pixels and
its angles follow the image convention of ``DESIGN.md`` (positive: child toward
+x of the image). Left/right labels are never swapped: they stay the subject's
labels as given by ``--init`` (automatic initialisation works on the mirrored
masks and returns the poses of the mirrored frames directly).

Scale needs no step of its own: the likelihood scales every silhouette to a canonical
height, and the default body model takes the first silhouette's height
(:func:`silhouette_height`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Iterator

import numpy as np

from ..angles import wrap_deg
from .options import check_choice
from ..pose import N_BONES

DIRECTION_FRAMES = 10        # frames whose centroid motion decides the walking direction
DIRECTIONS = ("auto", "ltr", "rtl")
MIRROR_CONVENTION = "x' = W - 1 - x for joints and root, angles negated, left/right labels kept"


def mirror_states(states: np.ndarray, width: int) -> np.ndarray:
    """States of the left-right mirrored image (an involution): angles negated, x' = W - 1 - x."""
    s = np.array(states, float, copy=True)
    s[..., :N_BONES] = wrap_deg(-s[..., :N_BONES])
    s[..., N_BONES] = width - 1 - s[..., N_BONES]
    return s


def mirror_joints(joints: np.ndarray, width: int) -> np.ndarray:
    """Joints (..., 2) of the left-right mirrored image: x' = W - 1 - x (an involution)."""
    j = np.array(joints, float, copy=True)
    j[..., 0] = width - 1 - j[..., 0]
    return j


def walking_direction(masks: Iterable[np.ndarray], min_shift: float = 2.0) -> str:
    """``ltr`` or ``rtl`` from the centroid's x motion over the given masks (``ltr`` if unclear).

    Parameters
    ----------
    masks : iterable of (H, W) arrays
        Empty masks are ignored.
    min_shift : float
        Pixels the centroid must move toward -x, first to last mask, to call it ``rtl``.
    """
    xs = [float(np.nonzero(m)[1].mean()) for m in masks if m.any()]
    if len(xs) >= 2 and xs[-1] - xs[0] < -min_shift:
        return "rtl"
    return "ltr"


def silhouette_height(mask: np.ndarray) -> float:
    """Rows from the silhouette's top to its bottom, in pixels (0 for an empty mask)."""
    rows = np.flatnonzero(mask.any(axis=1))
    return float(rows[-1] - rows[0] + 1) if rows.size else 0.0


@dataclass(frozen=True)
class Orientation:
    """How the input's frames map to the tracked frames (walking toward +x)."""

    direction: str          # ltr or rtl
    width: int              # frame width W, pixels

    @property
    def mirrored(self) -> bool:
        return self.direction == "rtl"

    def mask(self, m: np.ndarray) -> np.ndarray:
        """An input mask as tracked (a view, flipped when mirrored)."""
        return m[:, ::-1] if self.mirrored else m

    def masks(self, masks: Iterable[np.ndarray]) -> Iterator[np.ndarray]:
        return (self.mask(m) for m in masks)

    def states(self, states: np.ndarray) -> np.ndarray:
        """States between the input and the tracked frame (the mapping is its own inverse)."""
        return mirror_states(states, self.width) if self.mirrored else np.asarray(states, float)

    def joints(self, joints: np.ndarray) -> np.ndarray:
        """Joints between the input and the tracked frame (its own inverse)."""
        return mirror_joints(joints, self.width) if self.mirrored else np.asarray(joints, float)

    def record(self) -> dict:
        """The ``run.json`` fields ``direction``, ``mirrored``, ``mirror_convention``."""
        return {"direction": self.direction, "mirrored": self.mirrored, "mirror_convention": MIRROR_CONVENTION}


def orientation(head: list[np.ndarray], direction: str = "auto") -> Orientation:
    """The orientation of an input from its first masks (``head``) or the given ``direction``.

    ``auto`` follows the centroid (:func:`walking_direction`, at least 0.5 % of the frame
    width of travel toward -x for ``rtl``); an unknown ``direction`` raises PftrackError.
    """
    check_choice("walking direction", direction, DIRECTIONS)
    width = int(head[0].shape[1])
    if direction == "auto":
        direction = walking_direction(head[:DIRECTION_FRAMES], max(2.0, 0.005 * width))
    return Orientation(direction, width)
