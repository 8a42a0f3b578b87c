"""ISO 2631-1 weightings and comfort at the driver's seat."""

from __future__ import annotations

import numpy as np
import pytest

from truckroll_env.ride.comfort import (
    comfort_frequency_domain,
    comfort_time_domain,
    weighting,
)

U80 = 80 / 3.6

# ISO 2631-1:1997 Table 3 (values x 1000 in the standard)
WK_TABLE = {
    1.0: 0.482,
    4.0: 0.967,
    6.3: 1.054,
    31.5: 0.405,
    0.5: 0.418,
    2.0: 0.531,
    8.0: 1.036,
    63.0: 0.186,
}
WD_TABLE = {0.5: 0.853, 1.0: 1.011, 2.0: 0.890, 4.0: 0.512, 8.0: 0.253, 16.0: 0.125}


@pytest.mark.parametrize(("f", "value"), sorted(WK_TABLE.items()))
def test_wk_tabulated(f: float, value: float) -> None:
    assert abs(weighting("k", f)) == pytest.approx(value, abs=0.0006)


@pytest.mark.parametrize(("f", "value"), sorted(WD_TABLE.items()))
def test_wd_tabulated(f: float, value: float) -> None:
    assert abs(weighting("d", f)) == pytest.approx(value, abs=0.0006)


def test_unknown_weighting() -> None:
    with pytest.raises(ValueError, match="kind"):
        weighting("q", 1.0)


@pytest.mark.parametrize(
    ("road_class", "kmh", "rho", "seed"), [("C", 80.0, 0.0, 0), ("B", 60.0, 0.5, 11)]
)
def test_frequency_and_time_domain_agree(road_class, kmh, rho, seed) -> None:
    fd = comfort_frequency_domain(road_class, kmh / 3.6, rho)
    td = comfort_time_domain(road_class, kmh / 3.6, rho, seed=seed, duration=40.0)
    for a, b in zip(fd.as_tuple(), td.as_tuple(), strict=True):
        assert b == pytest.approx(a, rel=0.05)
    assert fd.a_v == pytest.approx(np.sqrt(fd.a_wx**2 + fd.a_wy**2 + fd.a_wz**2))


def test_linearity_one_class_up_doubles_every_axis() -> None:
    c = comfort_frequency_domain("C", U80, 0.3)
    d = comfort_frequency_domain("D", U80, 0.3)
    assert np.allclose(np.array(d.as_tuple()), 2 * np.array(c.as_tuple()), rtol=1e-12)


def test_identical_tracks_excite_no_lateral() -> None:
    r = comfort_frequency_domain("C", U80, 1.0)
    assert r.a_wy < 1e-12 * r.a_wz
    r0 = comfort_frequency_domain("C", U80, 0.0)
    assert r0.a_wy > 0.1 * r0.a_wz


@pytest.mark.parametrize("speed", [0.0, -1.0, float("nan")])
def test_bad_speed(speed: float) -> None:
    with pytest.raises(ValueError, match="speed"):
        comfort_frequency_domain("C", speed)


def test_bad_class_and_correlation() -> None:
    with pytest.raises(ValueError, match="road_class"):
        comfort_frequency_domain("X", U80)
    with pytest.raises(ValueError, match="correlation"):
        comfort_time_domain("C", U80, -0.2)
