"""ISO 8608 road profiles."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as ss

from truckroll_env.ride.road import (
    CLASS_GD0,
    N0,
    class_gd0,
    octave_bands,
    profile_pair,
    psd,
    synthesize,
)


def test_class_geometric_means() -> None:
    assert class_gd0("A") == pytest.approx(16e-6)
    assert class_gd0("c") == pytest.approx(256e-6)
    assert class_gd0("H") == pytest.approx(262144e-6)
    assert len(CLASS_GD0) == 8
    assert psd(N0, "C") == pytest.approx(256e-6)
    assert psd(2 * N0, "C") == pytest.approx(64e-6)  # waviness 2


@pytest.mark.parametrize("bad", ["I", "", "AB", 3])
def test_unknown_class(bad) -> None:
    with pytest.raises(ValueError, match="road_class"):
        class_gd0(bad)


def _band_ratio(z: np.ndarray, dx: float, road_class: str) -> list[float]:
    f, P = ss.welch(z, fs=1 / dx, nperseg=2**15)
    df = f[1] - f[0]
    out = []
    for lo, hi in octave_bands():
        k = (f >= lo) & (f < hi)
        exact = class_gd0(road_class) * N0**2 * (1 / lo - 1 / hi)  # integral of G_d over band
        out.append(P[k].sum() * df / exact)
    return out


def test_octave_bands_cover_iso_range() -> None:
    bands = octave_bands()
    assert len(bands) == 8
    assert bands[0][0] == pytest.approx(0.011) and bands[-1][1] == pytest.approx(2.816)


@pytest.mark.parametrize("road_class", ["B", "D"])
def test_synthesis_reproduces_class_psd_in_octave_bands(road_class: str) -> None:
    dx = 0.1
    _, z = synthesize(30000.0, dx, road_class, np.random.default_rng(7))
    r = _band_ratio(z[0], dx, road_class)
    assert np.all(np.abs(np.array(r) - 1) < 0.10), r


def test_pair_tracks_reproduce_psd_and_correlation() -> None:
    dx, rho = 0.1, 0.6
    _, left, right = profile_pair(30000.0, dx, "C", rho, np.random.default_rng(3))
    for z in (left[0], right[0]):
        r = _band_ratio(z, dx, "C")
        assert np.all(np.abs(np.array(r) - 1) < 0.10), r
    # the two sources sit on disjoint line sets: their covariance over the period is exactly
    # zero, so cov(left, right) = rho var(left) to round-off
    cov = np.mean(left[0] * right[0])
    assert cov == pytest.approx(rho * np.mean(left[0] ** 2), rel=1e-9)
    c = cov / np.sqrt(np.mean(left[0] ** 2) * np.mean(right[0] ** 2))
    assert c == pytest.approx(rho, abs=0.02)


def test_delay_is_a_shift_and_seed_reproducible() -> None:
    _, z = synthesize(500.0, 0.1, "C", np.random.default_rng(1), shifts=(0.0, 4.1))
    assert np.abs(z[1] - np.roll(z[0], 41)).max() < 1e-12
    _, z2 = synthesize(500.0, 0.1, "C", np.random.default_rng(1), shifts=(0.0, 4.1))
    assert np.array_equal(z, z2)


def test_bad_correlation() -> None:
    with pytest.raises(ValueError, match="correlation"):
        profile_pair(100.0, 0.1, "C", 1.5, np.random.default_rng(0))
