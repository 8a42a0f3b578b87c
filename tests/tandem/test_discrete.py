"""The exact step at the control period, and the comfort metric it gives."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from truckroll_env.model import zoh
from truckroll_env.ride.comfort import comfort_frequency_domain as ride_comfort
from truckroll_env.tandem.analyses import comfort_time_domain
from truckroll_env.tandem.comfort import WeightingFilters, comfort_frequency_domain
from truckroll_env.tandem.discrete import DiscreteTandem, discretize
from truckroll_env.tandem.plant import TandemPlant
from truckroll_env.tandem.road import RoadTable, draw_road

U80 = 80 / 3.6


@pytest.fixture(scope="module")
def plant() -> TandemPlant:
    return TandemPlant(U80)


@pytest.fixture(scope="module")
def disc(plant: TandemPlant) -> DiscreteTandem:
    return DiscreteTandem(plant, 0.02, 4, "foh")


def _scales(plant: TandemPlant) -> np.ndarray:
    """Typical magnitudes of the states (m, rad, m/s; 1e7 Pa; 1e-3 m), to compare in."""
    s = np.ones(plant.n_states)
    s[plant.pressure_index], s[plant.spool_index] = 1e7, 1e-3
    return s


def test_held_inputs_are_the_exact_zero_order_hold(plant, disc) -> None:
    """Four chained sub-steps against one exponential over the step (both balanced), and
    against scipy's plain exponential, in scaled coordinates."""
    s = _scales(plant)
    Ad, Bd = zoh(plant.A, np.column_stack([plant.B1[:, 0], plant.B2]), 0.02)
    scaled = disc.Ad * s[None, :] / s[:, None]
    tol = 1e-12 * np.abs(scaled).max()
    assert np.allclose(scaled, Ad * s[None, :] / s[:, None], rtol=0, atol=tol)
    plain = scipy.linalg.expm((plant.A * s[None, :] / s[:, None]) * 0.02)
    assert np.allclose(scaled, plain, rtol=0, atol=tol)
    held = np.column_stack([disc.B_delta, disc.B_current]) / s[:, None]
    ref = Bd / s[:, None]
    assert np.allclose(held, ref, rtol=0, atol=1e-12 * np.abs(ref).max(axis=0))
    assert not disc.b_offset.any()


def test_first_order_hold_is_exact_for_a_linear_road(plant, disc) -> None:
    """Knots on a straight line: 4 knots per step and 1 give the same step (both exact)."""
    one = DiscreteTandem(plant, 0.02, 1, "foh")
    start, end = np.linspace(0, 0.01, 6), np.linspace(0.004, -0.003, 6)
    fine = np.linspace(start, end, 5)  # (5 knots, 6 paths)
    x0 = np.random.default_rng(0).normal(size=plant.n_states) * 1e-3
    x0[plant.pressure_index] *= 1e8
    a = disc.step(x0, 0.01, np.full(6, 1e-3), fine)
    b = one.step(x0, 0.01, np.full(6, 1e-3), fine[[0, -1]])
    assert np.allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max())
    # and against the continuous solution of the augmented ramp, by an independent exponential
    n = plant.n_states
    E = np.zeros((n + 12, n + 12))
    E[:n, :n], E[:n, n : n + 6] = plant.A, plant.B1[:, 1:7]
    E[n : n + 6, n + 6 :] = np.eye(6)  # w' = slope
    z0 = np.concatenate([x0, start, (end - start) / 0.02])
    held = plant.B1[:, 0] * 0.01 + plant.B2 @ np.full(6, 1e-3)
    E2 = np.zeros((n + 13, n + 13))
    E2[: n + 12, : n + 12] = E
    E2[:n, -1] = held
    z = scipy.linalg.expm(E2 * 0.02) @ np.concatenate([z0, [1.0]])
    assert np.allclose(a, z[:n], rtol=1e-7, atol=1e-9 * np.abs(z[:n]).max())


def test_outputs_after_a_step_and_the_batch(plant, disc) -> None:
    road = draw_road(np.random.default_rng(0), U80)
    X, Y = disc.simulate(road, 20, ["R_1", "seat_z", "dFz_3R"])
    C, D1, _ = plant.output_matrix(["R_1", "seat_z", "dFz_3R"])
    knots = road.steps(0, 20)
    for k in (3, 19):
        w = knots[k, -1]
        wdot = (knots[k, -1] - knots[k, -2]) / disc.h  # the last sub-step's slope
        ref = C @ X[k + 1] + D1[:, 1:7] @ w + D1[:, 7:] @ wdot
        assert np.allclose(Y[k], ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    batch = disc.step(np.stack([X[3], X[4]]), np.zeros(2), None, knots[3:5])
    assert np.allclose(batch, X[4:6], rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match="rate"):
        DiscreteTandem(plant, 0.02, 4, "zoh").output_map(["R_1"])  # a staircase road has no rate


def test_contact_mode_step_has_its_offset_and_is_cached(plant, disc) -> None:
    c = disc.contact((0, 0, -1, 0, 0, 0))
    assert c is disc.contact((0, 0, -1, 0, 0, 0)) and disc.contact((0,) * 6) is disc
    assert c.b_offset.any() and not disc.b_offset.any()
    # the step of the affine contact system: its constant held like the currents
    contact, offset = plant.bump_stop_contact((0, 0, -1, 0, 0, 0))
    _, Bd = zoh(contact.A, offset[:, None], 0.02)
    s = _scales(plant)
    assert np.allclose(
        c.b_offset / s, Bd[:, 0] / s, rtol=0, atol=1e-12 * np.abs(Bd[:, 0] / s).max()
    )
    # the contact system left alone rests just short of the limit: the stop (relaxed at the
    # limit) against the suspension (relaxed at the static position), the stop far stiffer
    rest = contact.steady_outputs(["travel_2L"])[0]
    limit = plant.travel_limits()[2]
    assert -limit < rest < -0.9 * limit


def test_time_domain_comfort_equals_the_ride_frequency_domain_to_one_percent() -> None:
    """A straight run, class C, 80 km/h, zero current, the passive plant, at the env's 0.02 s
    step with the chosen road hold: ISO 2631-1 per axis against truckroll_env.ride."""
    td = comfort_time_domain(TandemPlant.passive(U80), "C", seed=1, period=40.0, lead=10.0)
    ref = ride_comfort("C", U80)
    for axis, value in zip(("x", "y", "z"), (ref.a_wx, ref.a_wy, ref.a_wz), strict=True):
        assert td[axis] == pytest.approx(value, rel=0.01), axis
    xyz = np.sqrt(td["x"] ** 2 + td["y"] ** 2 + td["z"] ** 2)
    assert xyz == pytest.approx(ref.a_v, rel=0.01)


def test_closed_valve_comfort_time_and_frequency_domain_agree(plant) -> None:
    td = comfort_time_domain(plant, "B", seed=2, period=40.0, lead=10.0)
    fd = comfort_frequency_domain(plant, "B")
    for key in ("y", "z", "roll", "a_v"):
        assert td[key] == pytest.approx(fd[key], rel=0.01), key
    # the closed valves lock the suspension: the vertical ride is several times worse
    assert fd["z"] > 2.5 * comfort_frequency_domain(TandemPlant.passive(U80), "B")["z"]


def test_settle_and_bad_arguments(plant, disc) -> None:
    road = draw_road(np.random.default_rng(0), U80)
    x0 = disc.settle(road, 50)
    assert np.isfinite(x0).all() and np.abs(x0).max() > 0
    assert not disc.settle(road, 0).any()
    filtered = DiscreteTandem(plant, 0.02, 4, "foh", WeightingFilters(("z",)))
    assert filtered.n_states == plant.n_states + 8 and "aw_z" in filtered.output_names
    cached = discretize(plant, 0.02, filters=WeightingFilters(("z",)))
    assert cached is discretize(plant, 0.02, 4, "foh", WeightingFilters(("z",)))
    assert np.array_equal(cached.Ad, filtered.Ad) and cached.substeps == 4
    with pytest.raises(ValueError, match="substeps"):
        DiscreteTandem(plant, 0.02, 0)
    with pytest.raises(ValueError, match="hold"):
        DiscreteTandem(plant, 0.02, 4, "cubic")
    with pytest.raises(ValueError, match="dt"):
        DiscreteTandem(plant, 1.0)
    with pytest.raises(ValueError, match="knots per step"):
        disc.settle(draw_road(np.random.default_rng(0), U80, substeps=2), 5)
    with pytest.raises(ValueError, match="road"):
        disc.simulate("road", 5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown output"):
        disc.output_map(["aw_q"])
    assert isinstance(road, RoadTable)
