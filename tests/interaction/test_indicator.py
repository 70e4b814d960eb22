"""The compiled kernels of the geometric contact model: the indicator is C1 and its derivative
matches central differences; the depth is the plane's."""

import numpy as np
import pytest

from mpic.interaction.indicator import contact_indicator, plane_depth


def test_indicator_is_c1_and_matches_its_derivative():
    for margin, band in ((1e-3, 0.02), (-0.5e-3, 1e-3), (-0.25e-3, 1e-3)):
        depths = np.linspace(-margin - band - 1e-3, -margin + 1e-3, 801)
        s = np.array([contact_indicator(d, margin, band)[0] for d in depths])
        assert s[0] == 0.0 and s[-1] == 1.0 and np.all(np.diff(s) >= 0)
        h = 1e-9
        for d in np.linspace(-margin - band, -margin, 23)[1:-1]:
            fd = (contact_indicator(d + h, margin, band)[0]
                  - contact_indicator(d - h, margin, band)[0]) / (2 * h)
            assert contact_indicator(d, margin, band)[1] == pytest.approx(fd, rel=1e-5)
        # C1 at both ends of the ramp
        assert contact_indicator(-margin - band + 1e-12, margin, band)[1] < 1e-5 / band
        assert contact_indicator(-margin - 1e-12, margin, band)[1] < 1e-5 / band


def test_depth_is_positive_inside():
    assert plane_depth(0.0, 0.0, -0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0) == pytest.approx(0.01)
    assert plane_depth(0.2, 0.0, 0.0, 0.5, 0.0, 0.0, -1.0, 0.0, 0.0) == pytest.approx(-0.3)
    assert np.isfinite(plane_depth(1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 0.6, 0.0, 0.8))
