"""The tracker's gathered clip array against the list of clip views it replaces, bit for bit."""

import dataclasses

import numpy as np

from pftrack.database import SequenceInfo
from pftrack.local.dynamics import fit_ar2, region_clip_array, region_clips


def _db(rng, lengths=(40, 30, 25, 12)):
    seqs, angles, start = [], [], 0
    for m, n in enumerate(lengths):
        t = np.arange(n)
        angles.append(30 * np.sin(2 * np.pi * (t / 25.0 + m / 4))[:, None] * rng.uniform(0.5, 1.5, 14)
                      + rng.normal(0, 1, (n, 14)) + (170.0 if m == 1 else 0.0))   # one motion near the wrap
        seqs.append(SequenceInfo(f"m{m}/s0", f"m{m}", "s0", 30.0, start, n))
        start += n
    A = np.vstack(angles)
    starts = np.concatenate([np.full(s.n_frames, s.start) for s in seqs]).astype(np.int64)
    lens = np.concatenate([np.full(s.n_frames, s.n_frames) for s in seqs]).astype(np.int64)
    return A, starts, lens


def _same_model(a, b) -> bool:
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "noise":
            x, y = np.r_[x.cov.ravel(), x.precision.ravel(), x.log_det], np.r_[y.cov.ravel(), y.precision.ravel(), y.log_det]
        if not np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True):
            return False
    return True


def test_clip_array_is_the_stacked_views_and_fits_the_same_model():
    rng = np.random.default_rng(0)
    A, starts, lens = _db(rng)
    for _ in range(40):
        rows = rng.choice(len(A) - 12, int(rng.integers(1, 60)), replace=False)     # not the short last motion
        rows = np.concatenate([rows, starts[[0, -13]], [len(A) - 13]]) if rng.random() < 0.3 else rows
        got = region_clip_array(A, starts, lens, rows)
        views = region_clips(A, starts, lens, rows)
        assert got is not None and got.flags.c_contiguous and np.array_equal(got, np.stack(views))
        assert _same_model(fit_ar2(got, noise_min_std=2.0), fit_ar2(views, noise_min_std=2.0))


def test_clip_array_declines_short_sequences_and_fortran_angles():
    rng = np.random.default_rng(1)
    A, starts, lens = _db(rng)
    short = np.array([3, len(A) - 1])                  # the last motion is 12 poses, a clip 11: fine
    assert region_clip_array(A, starts, lens, short) is not None
    A2, starts2, lens2 = _db(rng, lengths=(40, 9))
    assert region_clip_array(A2, starts2, lens2, np.array([3, 45])) is None
    assert region_clip_array(np.asfortranarray(A), starts, lens, np.array([3, 50])) is None
    assert region_clip_array(A, starts, lens, np.array([], int)) is None
