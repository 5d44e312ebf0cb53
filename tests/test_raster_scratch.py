"""rasterize with its own three work arrays against the kernel run on a full _Scratch, bit for bit."""

import numpy as np

from pftrack.likelihood import rasterize
from pftrack.likelihood.api import COORD_LIMIT, _Scratch, _rasterize_union


def test_raster_is_the_kernel_on_the_full_scratch():
    rng = np.random.default_rng(0)
    for _ in range(100):
        h, w = (int(v) for v in rng.integers(1, 120, 2))
        m, k = int(rng.integers(1, 6)), int(rng.integers(3, 70))
        polys = rng.normal([w / 2, h / 2], rng.choice([2.0, 20.0, 200.0]), (m, k, 2))
        s = _Scratch(1, (h, w), k)
        want = np.empty((h, w), np.uint8)
        _rasterize_union(np.clip(polys, -COORD_LIMIT, COORD_LIMIT), want, s.cnt[0], s.xs[0], s.ws[0])
        assert np.array_equal(rasterize(polys, (h, w)), want)
