"""Restarts: the same sequence tracked with several seeds, and the per-frame mean of the tracks.

Each track of a particle search ends in a basin of its own, a few degrees from the truth in
directions that differ from seed to seed; on gait curves their mean is closer to the truth than
any one of them, and closer than the track of the lowest energy (docs/gait_analysis.md, "A
thorough search"). Before averaging, every track takes the left/right labels of the reference
track (the one of the lowest total energy), frame by frame: a track exchanged against it would
otherwise average a left leg with a right one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..angles import wrap_deg
from ..pose import N_BONES, N_DOF
from .labels import label_variants


@dataclass
class Combined:
    """The mean of several tracks of one sequence.

    Attributes
    ----------
    states : (F, 16) mean states (NaN where the reference track has none)
    spread : (F, 16) sqrt(mean posterior variance + variance between the tracks)
    energy : (F,) mean of the tracks' objectives (no energy is computed at the mean state)
    reference : index of the reference track (lowest total energy)
    exchanged : {"legs": n, "arms": n}, frames of the other tracks whose labels were exchanged
    """

    states: np.ndarray
    spread: np.ndarray
    energy: np.ndarray
    reference: int
    exchanged: dict


def reference_track(energies: np.ndarray) -> int:
    """The track of the lowest total energy over the frames every track has (ties: the first).

    Parameters
    ----------
    energies : (K, F) array, NaN where a track has no estimate
    """
    e = np.asarray(energies, float)
    common = np.isfinite(e).all(axis=0)
    totals = e[:, common].sum(axis=1) if common.any() else np.zeros(len(e))
    return int(np.argmin(totals))


def align_labels(states: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, the labelling of ``states`` (as given, legs, arms or both exchanged) nearest to ``reference``.

    Parameters
    ----------
    states, reference : (F, 16) arrays

    Returns
    -------
    aligned : (F, 16) array
    variant : (F,) int, 0 as given, 1 arms, 2 legs, 3 both exchanged (:func:`label_variants`' order)
    """
    s, r = np.asarray(states, float), np.asarray(reference, float)
    variants = label_variants(s)                                              # (4, F, 16)
    d = (wrap_deg(variants[..., :N_BONES] - r[:, :N_BONES]) ** 2).sum(axis=2)  # (4, F)
    known = np.isfinite(s).all(axis=1) & np.isfinite(r).all(axis=1)
    variant = np.where(known, np.argmin(np.where(known, d, 0.0), axis=0), 0)
    return variants[variant, np.arange(len(s))], variant


def combine_tracks(states, spreads, energies) -> Combined:
    """The per-frame mean of K tracks of one sequence, each relabelled onto the reference track.

    Parameters
    ----------
    states : (K, F, 16) array, NaN where a track has no estimate
    spreads : (K, F, 16) array, posterior standard deviations (NaN: unknown, e.g. the optimizer)
    energies : (K, F) array

    Returns
    -------
    Combined
        Angles are averaged as differences from the reference (wrapped to (-180, 180]), so a
        mean never crosses the wrap the wrong way; the root is a plain mean.
    """
    S = np.asarray(states, float)
    if S.ndim != 3 or S.shape[2] != N_DOF or len(S) < 1:
        raise ValueError(f"combine_tracks needs (K, F, {N_DOF}) states, got shape {S.shape}")
    sp, E = np.asarray(spreads, float), np.asarray(energies, float)
    ref = reference_track(E)
    aligned = np.empty_like(S)
    exchanged = {"legs": 0, "arms": 0}
    for k in range(len(S)):
        aligned[k], variant = align_labels(S[k], S[ref]) if k != ref else (S[k], np.zeros(S.shape[1], int))
        exchanged["legs"] += int(np.count_nonzero(variant >= 2))
        exchanged["arms"] += int(np.count_nonzero(variant % 2 == 1))
    dev = aligned - S[ref]
    dev[..., :N_BONES] = wrap_deg(dev[..., :N_BONES])
    valid = np.isfinite(dev).all(axis=2)                      # (K, F)
    n = valid.sum(axis=0)
    with np.errstate(invalid="ignore"):
        mean_dev = np.where(valid[..., None], dev, 0.0).sum(axis=0) / n[:, None]
        between = np.where(valid[..., None], (dev - mean_dev) ** 2, 0.0).sum(axis=0) / n[:, None]
        within = np.where(valid[..., None], sp ** 2, 0.0).sum(axis=0) / n[:, None]
        energy = np.where(valid, E, 0.0).sum(axis=0) / n
    # A frame the reference has no estimate of stays unknown (its silhouette is missing for every track).
    out = S[ref] + mean_dev
    out[:, :N_BONES] = wrap_deg(out[:, :N_BONES])
    out[n == 0] = np.nan
    return Combined(out, np.sqrt(within + between), np.where(n > 0, energy, np.nan), ref, exchanged)
