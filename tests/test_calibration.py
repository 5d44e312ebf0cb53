"""The posterior spread's calibration: recovering a known error model, coverage, the tracker's use of it."""

import numpy as np
import pytest
from scipy import stats

from pftrack.track.calibration import (COVER_1, COVER_2, calibrate_spread, coverage,
                                       fit_spread_calibration)


def test_the_cover_targets_are_the_gaussian_ones():
    assert COVER_1 == pytest.approx(stats.norm.cdf(1) - stats.norm.cdf(-1), abs=1e-4)
    assert COVER_2 == pytest.approx(stats.norm.cdf(2) - stats.norm.cdf(-2), abs=1e-4)


@pytest.mark.parametrize("a, b", [(1.0, 0.0), (2.5, 0.0), (1.5, 3.0), (0.5, 6.0)])
def test_fit_recovers_a_known_error_model(a, b):
    rng = np.random.default_rng(int(10 * a + b))
    sigma = rng.uniform(0.5, 4.0, 8000)
    true_sd = np.sqrt((a * sigma) ** 2 + b * b)
    err = rng.normal(0.0, true_sd)
    fa, fb = fit_spread_calibration(err, sigma)
    cal = np.sqrt((fa * sigma) ** 2 + fb * fb)
    c1, c2 = coverage(err, cal)
    assert c1 == pytest.approx(COVER_1, abs=0.01) and c2 == pytest.approx(COVER_2, abs=0.01)
    # The fitted spread is the true one to within a few per cent where it matters.
    assert np.median(np.abs(cal / true_sd - 1.0)) < 0.08


def test_an_over_confident_cloud_is_inflated():
    rng = np.random.default_rng(3)
    sigma = rng.uniform(0.5, 2.0, 5000)
    err = rng.normal(0.0, 3.0 * sigma)          # the cloud is 3x too narrow
    c1, _ = coverage(err, sigma)
    assert c1 < 0.35
    a, b = fit_spread_calibration(err, sigma)
    assert a > 2.0


def test_calibrate_spread_changes_only_the_joint_angles():
    spread = np.tile(np.arange(1.0, 17.0), (3, 1))
    pairs = [(2.0, 0.0)] * 5 + [(1.0, 3.0)] * 5
    out = calibrate_spread(spread, pairs)
    np.testing.assert_allclose(out[:, :5], 2.0 * spread[:, :5])
    np.testing.assert_allclose(out[:, 5:10], np.hypot(spread[:, 5:10], 3.0))
    np.testing.assert_array_equal(out[:, 10:], spread[:, 10:])
    np.testing.assert_array_equal(calibrate_spread(spread, None), spread)
    with pytest.raises(ValueError, match="10"):
        calibrate_spread(spread, [(1.0, 0.0)] * 3)
