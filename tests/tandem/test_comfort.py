"""ISO 2631-1 weighting filters as state space, W_e, the running meter, the sizing rules."""

from __future__ import annotations

import control
import numpy as np
import pytest

from truckroll_env.params import ActuatorParams, VehicleParams
from truckroll_env.ride.comfort import weighting
from truckroll_env.ride.params import TandemTruckParams
from truckroll_env.tandem.comfort import AXES, ComfortMeter, WeightingFilters, weighting_system
from truckroll_env.tandem.sizing import (
    SCALED_FIELDS,
    bump_stops,
    reference_lateral_acceleration,
    size_actuators,
)

# ISO 2631-1:1997 Table 3, W_e (factors x 1000 in the standard)
WE_TABLE = {0.5: 0.862, 1.0: 0.880, 2.0: 0.512, 4.0: 0.253, 8.0: 0.125, 16.0: 0.0625}


@pytest.mark.parametrize(("f", "value"), sorted(WE_TABLE.items()))
def test_we_tabulated(f: float, value: float) -> None:
    assert abs(weighting("e", f)) == pytest.approx(value, abs=0.0006)


@pytest.mark.parametrize("kind", ["k", "d", "e"])
def test_state_space_filters_are_the_analog_weightings(kind: str) -> None:
    f = np.geomspace(0.05, 200.0, 40)
    sys = weighting_system(kind)
    H = np.asarray(control.frequency_response(sys, 2 * np.pi * f).complex).reshape(-1)
    assert np.allclose(H, weighting(kind, f), rtol=1e-9, atol=1e-12)
    assert np.all(np.linalg.eigvals(sys.A).real < 0)


def test_filter_bank_and_meter() -> None:
    filters = WeightingFilters()
    assert filters.axes == ("x", "y", "z", "roll")
    assert filters.output_names == ("aw_x", "aw_y", "aw_z", "aw_roll")
    assert filters.n_states == 6 + 6 + 8 + 6
    assert list(filters.factors) == [1.0, 1.0, 1.0, 0.63] and AXES["roll"].kind == "e"
    meter = ComfortMeter(filters, num=2)
    meter.update(np.array([[1.0, 0.0, 2.0, 1.0], [0.0, 0.0, 0.0, 0.0]]))
    meter.update(np.array([[-1.0, 0.0, 0.0, 1.0], [0.0, 3.0, 0.0, 0.0]]))
    assert np.allclose(meter.a_w[0], [1.0, 0.0, np.sqrt(2.0), 1.0])
    assert meter.a_v[0] == pytest.approx(np.sqrt(1 + 2 + 0.63**2))
    assert meter.a_v[1] == pytest.approx(3 / np.sqrt(2))
    meter.reset([1])
    assert meter.count.tolist() == [2, 0] and meter.a_v[1] == 0.0
    with pytest.raises(ValueError, match="shape"):
        meter.update(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        meter.update(np.full((2, 4), np.nan))
    with pytest.raises(ValueError, match="axes"):
        WeightingFilters(("z", "pitch"))
    with pytest.raises(ValueError, match="num"):
        ComfortMeter(filters, num=0)


def test_sizing_rule_carries_the_two_axle_ratio_over() -> None:
    base, vehicle, truck = ActuatorParams(), VehicleParams(), TandemTruckParams()
    a_ref = reference_lateral_acceleration(base, vehicle)
    assert a_ref == pytest.approx(2 * 0.5 * 63e3 / (12487 * 1.15 / 2), rel=1e-12)
    sized = size_actuators(truck, base, vehicle)
    for s in sized:
        p = s.params
        assert 2 * p.l_act * p.A_p * p.P_s == pytest.approx(s.capacity, rel=1e-12)
        assert s.capacity / s.demand == pytest.approx(a_ref, rel=1e-12)
        for name in SCALED_FIELDS:
            assert getattr(p, name) == pytest.approx(s.scale * getattr(base, name), rel=1e-12)
        # what the scaling keeps: bleed time, relief pressure, pressure per spool travel at DC
        assert p.compliance / p.leakage == pytest.approx(base.compliance / base.leakage)
        assert p.P_s == base.P_s and p.K_x / p.leakage == pytest.approx(base.K_x / base.leakage)
    assert sized[0].params.l_act == truck.s_f and sized[2].params.l_act == truck.s_r
    assert sized[1].capacity == sized[2].capacity
    stops = bump_stops(truck, vehicle)
    for b, s in zip(stops, (truck.s_f, truck.s_r, truck.s_r), strict=True):
        assert b.travel_max / s == pytest.approx(vehicle.susp_roll_max)
        assert 2 * b.k * s**2 == pytest.approx(vehicle.k_stop_f)
    with pytest.raises(ValueError, match="base"):
        reference_lateral_acceleration("big")  # type: ignore[arg-type]
