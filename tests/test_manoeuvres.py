"""Steering profiles: the shapes the docstring promises, to round-off."""

from __future__ import annotations

import numpy as np
import pytest

from truckroll_env.manoeuvres import (
    DWELL,
    LANE_CHANGE_PERIOD,
    MANOEUVRES,
    ONSET,
    SINE_DWELL_FREQ,
    make_manoeuvre,
)

A = 0.04  # rad


def test_every_profile_is_straight_before_the_onset() -> None:
    t = np.linspace(0, ONSET - 1e-9, 50)
    for name in MANOEUVRES:
        m = make_manoeuvre(name, A, 20.0, np.random.default_rng(0))
        assert np.all(m.steering(t) == 0.0), name


def test_double_lane_change_shape() -> None:
    m = make_manoeuvre("dlc", A, 20.0)
    quarter = LANE_CHANGE_PERIOD / 4
    assert m.steering(ONSET + quarter) == pytest.approx(A, rel=1e-12)
    assert m.steering(ONSET + 3 * quarter) == pytest.approx(-A, rel=1e-12)
    hold = np.linspace(ONSET + LANE_CHANGE_PERIOD, ONSET + LANE_CHANGE_PERIOD + 1.0 - 1e-9, 20)
    assert np.all(m.steering(hold) == 0.0)
    second = ONSET + LANE_CHANGE_PERIOD + 1.0
    assert m.steering(second + quarter) == pytest.approx(-A, rel=1e-12)  # the inverse sine
    assert np.all(m.steering(np.linspace(second + LANE_CHANGE_PERIOD, 10, 20)) == 0.0)


def test_step_fishhook_and_sine_with_dwell_levels() -> None:
    step = make_manoeuvre("step", A, 20.0)
    assert step.steering(ONSET + 0.125) == pytest.approx(A / 2, rel=1e-12)
    assert np.all(step.steering(np.linspace(ONSET + 0.25, 10, 20)) == pytest.approx(A))
    hook = make_manoeuvre("fishhook", A, 20.0)
    assert hook.steering(1.4) == pytest.approx(A) and hook.steering(3.0) == pytest.approx(-A)
    assert hook.steering(6.0) == pytest.approx(0.0, abs=1e-15)
    sd = make_manoeuvre("sine_dwell", A, 20.0)
    t_peak = ONSET + 0.75 / SINE_DWELL_FREQ
    dwell = np.linspace(t_peak, t_peak + DWELL, 11)
    np.testing.assert_allclose(sd.steering(dwell), -A, rtol=1e-12)
    assert sd.steering(ONSET + 0.25 / SINE_DWELL_FREQ) == pytest.approx(A, rel=1e-12)
    # the rate is the derivative: zero on the dwell, A 2 pi f at the start
    assert abs(sd.steering_rate(t_peak + DWELL / 2)) < 1e-9
    assert sd.steering_rate(ONSET + 0.1 / SINE_DWELL_FREQ) == pytest.approx(
        A * 2 * np.pi * SINE_DWELL_FREQ * np.cos(2 * np.pi * 0.1), rel=1e-6
    )


def test_random_profile_peaks_at_the_amplitude_and_is_reproducible() -> None:
    t = np.linspace(0, 10, 2001)
    a = make_manoeuvre("random", A, 20.0, np.random.default_rng(7))
    b = make_manoeuvre("random", A, 20.0, np.random.default_rng(7))
    c = make_manoeuvre("random", A, 20.0, np.random.default_rng(8))
    assert np.abs(a.steering(t)).max() == pytest.approx(A, rel=1e-12)
    np.testing.assert_array_equal(a.steering(t), b.steering(t))
    assert not np.allclose(a.steering(t), c.steering(t))
    # band-limited: no content above 1.5 Hz beyond leakage
    spectrum = np.abs(np.fft.rfft(a.steering(np.arange(0, 40.96, 0.01))))
    freqs = np.fft.rfftfreq(4096, 0.01)
    assert spectrum[freqs > 1.5].max() < 0.05 * spectrum.max()


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("dlcc", A, 20.0), "unknown manoeuvre 'dlcc'; valid manoeuvres: dlc, slc"),
        (("dlc", -A, 20.0), "amplitude must be positive"),
        (("dlc", A, float("nan")), "speed must be positive"),
        (("random", A, 20.0), "needs a random generator"),
    ],
)
def test_bad_manoeuvres_are_rejected(args: tuple, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_manoeuvre(*args)
