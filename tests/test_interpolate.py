"""interp_scalar is numpy.interp for one value, to the last bit."""

import numpy as np

from sharedsteer.interpolate import interp_scalar


def test_interp_scalar_equals_numpy_interp_bit_for_bit():
    rng = np.random.default_rng(3)
    xp = np.cumsum(rng.uniform(0.01, 2.0, 40))
    fp = rng.normal(size=40)
    xs = np.concatenate([rng.uniform(xp[0] - 3, xp[-1] + 3, 5000), xp, [xp[0] - 1e-300, xp[-1] + 1e-9]])
    xp_l, fp_l = xp.tolist(), fp.tolist()
    for x in xs:
        assert interp_scalar(float(x), xp_l, fp_l) == float(np.interp(x, xp, fp))
