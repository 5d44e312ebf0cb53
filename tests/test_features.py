"""The 150-bin width/height profile feature against hand-computed profiles."""

import numpy as np
import pytest

from pftrack.errors import PftrackError
from pftrack.features import resample_profile, silhouette_feature


def test_resample_profile_hand_cases():
    assert np.allclose(resample_profile(np.array([1.0, 3.0, 5.0, 7.0]), 2), [2.0, 6.0])
    assert np.allclose(resample_profile(np.array([1.0, 2.0, 3.0]), 2), [4 / 3, 8 / 3])
    assert np.allclose(resample_profile(np.array([4.0]), 3), [4.0, 4.0, 4.0])


def test_feature_of_small_mask_equals_hand_profile():
    # An L-shaped silhouette, placed off-centre in a larger image: the box is 50 x 25 pixels.
    img = np.zeros((80, 60), np.uint8)
    box = np.zeros((50, 25), np.uint8)
    box[:, :5] = 255          # a vertical bar 5 px wide
    box[40:, :] = 255         # a foot 25 px wide, 10 rows high
    img[10:60, 20:45] = box
    f = silhouette_feature(img)
    # Width profile: 50 rows -> 100 bins, each row covers two bins.
    row_w = np.where(np.arange(50) >= 40, 25, 5) / 25.0
    assert np.allclose(f[:100], np.repeat(row_w, 2))
    # Height profile: 25 columns -> 50 bins, each column covers two bins.
    col_h = np.where(np.arange(25) < 5, 50, 10) / 50.0
    assert np.allclose(f[100:], np.repeat(col_h, 2))
    assert f.shape == (150,) and f.dtype == np.float32


def test_feature_is_translation_invariant_and_rejects_empty():
    rng = np.random.default_rng(0)
    m = (rng.random((30, 12)) > 0.3).astype(np.uint8)
    m[0, 0] = m[-1, -1] = 1
    a = np.zeros((100, 100), np.uint8); a[5:35, 7:19] = m
    b = np.zeros((100, 100), np.uint8); b[60:90, 80:92] = m
    assert np.array_equal(silhouette_feature(a), silhouette_feature(b))
    with pytest.raises(PftrackError, match="empty"):
        silhouette_feature(np.zeros((10, 10)))


def test_mask_counts_are_numpy_counts_along_each_axis():
    from pftrack._mask_kernels import mask_counts

    rng = np.random.default_rng(11)
    for dtype in (np.uint8, bool, np.float64, np.int32):
        for shape in ((1, 1), (7, 300), (224, 146)):
            m = (rng.random(shape) < rng.choice([0.0, 0.01, 0.5])).astype(dtype) * (255 if dtype == np.uint8 else 1)
            for view in (m, m[:, ::-1], m.T):
                rows, cols = mask_counts(view)
                assert np.array_equal(rows, np.count_nonzero(view, axis=1))
                assert np.array_equal(cols, np.count_nonzero(view, axis=0))


def test_feature_from_counts_is_the_feature_of_the_cropped_box():
    # The reference: crop to the bounding box and sum its rows and columns (the feature's definition).
    from pftrack._mask_kernels import mask_counts
    from pftrack.features import HEIGHT_BINS, WIDTH_BINS, feature_from_counts, resample_profile

    rng = np.random.default_rng(12)
    for _ in range(20):
        m = np.zeros((120, 90), bool)
        r0, c0 = rng.integers(0, 40, 2)
        m[r0:r0 + rng.integers(2, 80), c0:c0 + rng.integers(2, 50)] = rng.random((1, 1)) < 2
        m &= rng.random(m.shape) < 0.8
        rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
        box = m[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
        ref = np.concatenate([resample_profile(box.sum(axis=1) / box.shape[1], WIDTH_BINS),
                              resample_profile(box.sum(axis=0) / box.shape[0], HEIGHT_BINS)]).astype(np.float32)
        assert np.array_equal(feature_from_counts(*mask_counts(m)), ref)
