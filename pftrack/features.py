"""The paper's silhouette feature (Sec. 2.1): width and height profiles, 150 bins.

The silhouette is cropped to its bounding box (h rows, w columns). Projecting
it along its rows gives, per row, the silhouette's width; divided by the box
width w this is the **width profile** (h values in [0, 1]). Projecting along
its columns gives, per column, the silhouette's height; divided by the box
height h this is the **height profile** (w values in [0, 1]). The width
profile runs along the body's long axis and is resampled to 100 bins, the
height profile to 50; the feature is their concatenation, width first.

Resampling treats a profile as piecewise constant over its pixels and takes
each bin's exact mean (area averaging), so a profile of 2n pixels resampled
to n bins is the mean of pixel pairs, and the feature does not depend on the
image resolution beyond pixel quantisation.
"""

from __future__ import annotations

import numpy as np

from .errors import PftrackError

WIDTH_BINS = 100
HEIGHT_BINS = 50
FEATURE_SIZE = WIDTH_BINS + HEIGHT_BINS


def resample_profile(profile: np.ndarray, n_bins: int) -> np.ndarray:
    """Area-average a piecewise-constant profile of length L into ``n_bins`` bins.

    Bin j covers [j L / n, (j + 1) L / n) in pixel units; its value is the
    profile's mean over that interval.
    """
    p = np.asarray(profile, dtype=float)
    L = len(p)
    cum = np.concatenate([[0.0], np.cumsum(p)])
    edges = np.linspace(0.0, L, n_bins + 1)
    # The integral of a piecewise-constant function is piecewise linear in x.
    integ = np.interp(edges, np.arange(L + 1, dtype=float), cum)
    return np.diff(integ) * (n_bins / L)


def silhouette_feature(mask: np.ndarray) -> np.ndarray:
    """The 150-bin width/height profile feature of a binary silhouette.

    Parameters
    ----------
    mask : (H, W) array
        Silhouette; any non-zero pixel is foreground.

    Returns
    -------
    (150,) float32 array
        100-bin width profile followed by the 50-bin height profile.

    Raises
    ------
    PftrackError
        If the mask has no foreground pixel.
    """
    m = np.asarray(mask)
    if m.ndim != 2:
        raise PftrackError(f"a silhouette must be a 2D mask, got shape {m.shape}")
    from ._mask_kernels import mask_counts

    return feature_from_counts(*mask_counts(m))


def feature_from_counts(row_counts: np.ndarray, col_counts: np.ndarray) -> np.ndarray:
    """:func:`silhouette_feature` from the mask's foreground counts per row and per column.

    The bounding box holds every foreground pixel, so its row and column sums are the
    whole mask's counts over the box's rows and columns (``pftrack._mask_kernels.mask_counts``).

    Raises
    ------
    PftrackError
        If the counts are all zero (no foreground pixel).
    """
    rows, cols = np.flatnonzero(row_counts), np.flatnonzero(col_counts)
    if rows.size == 0:
        raise PftrackError("empty silhouette: no foreground pixel")
    h, w = rows[-1] - rows[0] + 1, cols[-1] - cols[0] + 1
    width_profile = np.asarray(row_counts[rows[0]:rows[-1] + 1]) / w
    height_profile = np.asarray(col_counts[cols[0]:cols[-1] + 1]) / h
    return np.concatenate([resample_profile(width_profile, WIDTH_BINS),
                           resample_profile(height_profile, HEIGHT_BINS)]).astype(np.float32)
