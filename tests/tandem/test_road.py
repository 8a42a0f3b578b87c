"""The per-episode road table: ISO 8608 PSD, delays, coherence, reproducibility, cost."""

from __future__ import annotations

import time

import numpy as np
import pytest

from truckroll_env.ride.params import TandemTruckParams
from truckroll_env.ride.road import N0, class_gd0, octave_bands
from truckroll_env.tandem.road import class_range, draw_road

U80 = 80 / 3.6


def test_same_generator_same_road_and_the_class_range() -> None:
    a = draw_road(np.random.default_rng(5), U80)
    b = draw_road(np.random.default_rng(5), U80)
    c = draw_road(np.random.default_rng(6), U80)
    assert np.array_equal(a.knots, b.knots) and a.road_class == b.road_class
    assert not np.array_equal(a.knots, c.knots)
    drawn = {draw_road(np.random.default_rng(s), U80).road_class for s in range(40)}
    assert drawn == {"B", "C"}
    assert class_range(("a", "D")) == ("A", "B", "C", "D")
    # a fixed class keeps the phases of the same seed: only the amplitude changes, by 2 per class
    fixed = [draw_road(np.random.default_rng(5), U80, road_class=k).knots for k in ("B", "C")]
    assert np.allclose(fixed[1], 2.0 * fixed[0], rtol=1e-12, atol=1e-15)


def test_table_layout_and_periodic_steps() -> None:
    road = draw_road(np.random.default_rng(1), U80, substeps=4)
    assert road.h == pytest.approx(0.005) and road.period == pytest.approx(12.5)
    assert road.knots.shape == (2500, 6) and road.period_steps == 625
    w = road.steps(0, 3)
    assert w.shape == (3, 5, 6)
    assert np.array_equal(w[0, -1], w[1, 0])  # a step's last knot is the next one's first
    assert np.array_equal(road.steps(-2, 1)[0], road.steps(623, 1)[0])  # the lead-in wraps
    assert np.array_equal(road.at_steps(2, 1)[0], w[2, 0])
    assert not road.knots.flags.writeable


def _octave_ratios(z: np.ndarray, dx: float, road_class: str) -> np.ndarray:
    """Power of a periodic record in each ISO octave over the class value (exact lines)."""
    N = z.size
    spec = np.fft.rfft(z) / N
    power = 2 * np.abs(spec) ** 2  # one-sided line powers
    n = np.arange(spec.size) / (N * dx)
    out = []
    for lo, hi in octave_bands():
        k = (n >= lo) & (n < hi)
        exact = class_gd0(road_class) * N0**2 * (1 / lo - 1 / hi)
        out.append(power[k].sum() / exact)
    return np.array(out)


@pytest.mark.parametrize("road_class", ["B", "C"])
def test_psd_is_iso_8608s_class_value(road_class: str) -> None:
    """Every ISO octave of each wheel path holds the class's power (a long period: many lines)."""
    road = draw_road(np.random.default_rng(3), U80, period=600.0, road_class=road_class)
    dx = U80 * road.h
    for path in range(6):
        r = _octave_ratios(road.knots[:, path], dx, road_class)
        assert np.all(np.abs(r - 1) < 0.06), (path, r)


def test_rear_paths_are_the_front_path_delayed() -> None:
    truck = TandemTruckParams()
    road = draw_road(np.random.default_rng(2), U80, correlation=0.4)
    N, dx = road.knots.shape[0], U80 * road.h
    n = np.arange(N // 2 + 1) / (N * dx)
    for side in (0, 1):
        front = np.fft.rfft(road.knots[:, side])
        for axle, col in ((2, 2 + side), (3, 4 + side)):
            rear = np.fft.rfft(road.knots[:, col])
            delayed = front * np.exp(-2j * np.pi * n * truck.axle_x(axle))
            assert np.allclose(rear, delayed, rtol=0, atol=1e-9 * np.abs(front).max())
    # a speed at which the delay is a whole number of knots: a plain shift
    U = truck.l_2 / (100 * 0.005)  # 8.16 m/s: axle 2 is 100 knots behind
    r = draw_road(np.random.default_rng(4), U, period=10.0, truck=truck)
    assert np.allclose(r.knots[:, 2], np.roll(r.knots[:, 0], 100), rtol=0, atol=1e-12)


def test_left_right_coherence_as_the_ride_analysis() -> None:
    rho = 0.6
    road = draw_road(np.random.default_rng(8), U80, correlation=rho, period=100.0)
    left, right = road.knots[:, 0], road.knots[:, 1]
    assert np.mean(left * right) == pytest.approx(rho * np.mean(left**2), rel=1e-9)


def test_batched_resets_are_cheap() -> None:
    rngs = [np.random.default_rng(s) for s in range(64)]
    t0 = time.perf_counter()
    tables = [draw_road(r, U80) for r in rngs]
    per_reset = (time.perf_counter() - t0) / len(rngs)
    assert per_reset < 0.02, per_reset  # measured ~1 ms on the project's machine
    assert all(np.isfinite(t.knots).all() for t in tables)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"classes": ("C", "B")}, "low <= high"),
        ({"classes": ("B", "Q")}, "road_class"),
        ({"classes": "BC"}, "pair"),
        ({"road_class": "Z"}, "road_class"),
        ({"correlation": 1.5}, "correlation"),
        ({"substeps": 0}, "substeps"),
        ({"dt": 0.5}, "dt"),
        ({"period": -1.0}, "period"),
    ],
)
def test_bad_arguments_name_the_field(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        draw_road(np.random.default_rng(0), U80, **kwargs)
    with pytest.raises(ValueError, match="rng"):
        draw_road(0, U80)  # type: ignore[arg-type]
