"""Reference analyses of the tandem plant: modes, steady cornering, comfort, the road hold.

All in SI (rad/s, m/s, m/s^2, rad); :mod:`truckroll_env.tandem.__main__` converts to Hz, km/h,
degrees and g at the command line. ``docs/tandem.md`` tabulates what they give.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from truckroll_env.ride.analyses import Mode, state_modes
from truckroll_env.ride.comfort import comfort_frequency_domain as ride_comfort
from truckroll_env.ride.params import AXLES, TandemTruckParams
from truckroll_env.tandem.comfort import (
    AXES,
    ComfortMeter,
    WeightingFilters,
    comfort_frequency_domain,
)
from truckroll_env.tandem.discrete import DiscreteTandem
from truckroll_env.tandem.plant import TandemPlant
from truckroll_env.tandem.road import draw_road

__all__ = [
    "PlantMode",
    "plant_modes",
    "SteadyCornering",
    "steady_cornering",
    "steering_response",
    "comfort_time_domain",
    "HoldRow",
    "hold_study",
    "lead_in_study",
]


@dataclasses.dataclass(frozen=True)
class PlantMode:
    """A mode of the plant: a ride-model mode, or one of the valve spools.

    :param mode: the mode (frequency, damping, DOF energy of its eigenvector).
    :param spool: it is a spool's ``-1 / tau`` eigenvalue.
    """

    mode: Mode
    spool: bool


def plant_modes(plant: TandemPlant) -> list[PlantMode]:
    """The first-order modes of the plant by ``|lambda|`` (:func:`ride.analyses.state_modes`
    on the plant's state matrix), the spools' ``-1/tau`` eigenvalues marked."""
    rates = {law.spool_rate for law in plant.laws}
    out = []
    for m in state_modes(plant.ride, plant.A):
        spool = (not m.oscillatory) and any(np.isclose(m.omega, r, rtol=1e-9) for r in rates)
        out.append(PlantMode(m, spool))
    return out


@dataclasses.dataclass(frozen=True)
class SteadyCornering:
    """Steady cornering at zero current (per unit lateral acceleration, SI).

    :param roll_gradient: body roll per lateral acceleration (rad per m/s^2).
    :param load_transfer: ``R_i`` per m/s^2, axles 1-3.
    :param liftoff_acceleration: lateral acceleration at which the first axle reaches
        ``|R| = 1`` (m/s^2).
    :param first_axle: that axle (1, 2 or 3).
    :param susp_roll: ``phi - phi_i`` per m/s^2 (rad per m/s^2).
    """

    roll_gradient: float
    load_transfer: tuple[float, float, float]
    liftoff_acceleration: float
    first_axle: int
    susp_roll: tuple[float, float, float]


def steady_cornering(plant: TandemPlant) -> SteadyCornering:
    """Roll gradient, load transfer per axle and the first lift-off of a steady turn.

    :param plant: the plant (zero current: the actuators bleed to zero pressure at DC).
    """
    names = ["phi", "a_y", *(f"R_{i}" for i in AXLES), *(f"susp_roll_{i}" for i in AXLES)]
    g = plant.dc_gain(names)
    a_y = g[1]
    R = g[2:5] / a_y
    first = int(np.argmax(np.abs(R)))
    return SteadyCornering(
        float(g[0] / a_y),
        tuple(float(r) for r in R),  # type: ignore[arg-type]
        float(1.0 / np.abs(R[first])),
        AXLES[first],
        tuple(float(s) for s in g[5:8] / a_y),  # type: ignore[arg-type]
    )


def steering_response(
    plant: TandemPlant, frequency: float, names: Sequence[str]
) -> NDArray[np.complex128]:
    """Complex response of the named outputs per rad of sinusoidal steer at ``frequency`` (Hz),
    zero current (for a plant with actuators: valves closed)."""
    if not (np.isfinite(frequency) and frequency > 0):
        raise ValueError(f"frequency must be positive (Hz), got {frequency!r}")
    C, D1, _ = plant.output_matrix(names)
    s = 2j * np.pi * frequency
    x = np.linalg.solve(s * np.eye(plant.n_states) - plant.A, plant.B1[:, 0])
    return C @ x + D1[:, 0]


def comfort_time_domain(
    plant: TandemPlant,
    road_class: str,
    *,
    seed: int = 0,
    correlation: float = 0.0,
    period: float = 60.0,
    lead: float = 15.0,
    dt: float = 0.02,
    substeps: int = 4,
    hold: str = "foh",
    axes: Sequence[str] = tuple(AXES),
) -> dict[str, float]:
    """Weighted r.m.s. per axis and ``a_v`` from a straight run on a synthesised road.

    The plant, zero current, no steering, with the weighting filters appended, is settled over
    ``lead`` seconds (the end of the periodic road) and the weighted signals sampled after each
    of the control steps of one period.

    :param plant: the plant.
    :param road_class: ISO 8608 class.
    :param seed: the road's generator seed.
    :param correlation: left/right coherence.
    :param period: the road's period and the analysed time (s).
    :param lead: settling time before it (s).
    :param dt: control period (s).
    :param substeps: road knots per control step.
    :param hold: ``"foh"`` or ``"zoh"``.
    :param axes: the comfort axes.
    :returns: ``{axis: a_w, "a_v": total}`` (SI).
    """
    filters = WeightingFilters(axes)
    disc = DiscreteTandem(plant, dt, substeps, hold, filters)
    road = draw_road(
        np.random.default_rng(seed), plant.speed, dt=dt, substeps=substeps, period=period,
        road_class=road_class, correlation=correlation, truck=plant.truck,
    )  # fmt: skip
    x0 = disc.settle(road, int(round(lead / dt)))
    _, Y = disc.simulate(road, road.period_steps, filters.output_names, x0=x0)
    meter = ComfortMeter(filters)
    for y in Y:
        meter.update(y[None])
    out = dict(zip(filters.axes, (float(v) for v in meter.a_w[0]), strict=True))
    out["a_v"] = float(meter.a_v[0])
    return out


@dataclasses.dataclass(frozen=True)
class HoldRow:
    """One case of the road-hold measurement.

    :param speed: m/s.
    :param closed_valves: the plant with actuators (zero current) or the passive one.
    :param hold: ``"foh"`` or ``"zoh"``.
    :param substeps: knots per 0.02 s step.
    :param time_domain: ``{axis: a_w, "a_v": ...}`` of :func:`comfort_time_domain`.
    :param frequency_domain: the same from :func:`comfort_frequency_domain`.
    """

    speed: float
    closed_valves: bool
    hold: str
    substeps: int
    time_domain: dict[str, float]
    frequency_domain: dict[str, float]

    def error(self, axis: str = "a_v") -> float:
        """Relative error of the time domain against the frequency domain (-)."""
        return self.time_domain[axis] / self.frequency_domain[axis] - 1.0


def hold_study(
    speeds: Sequence[float],
    substeps: Sequence[int] = (1, 2, 4, 8),
    holds: Sequence[str] = ("foh", "zoh"),
    *,
    road_class: str = "C",
    seed: int = 0,
    period: float = 60.0,
    truck: TandemTruckParams | None = None,
) -> list[HoldRow]:
    """The comfort metric at the 0.02 s control period against the frequency domain.

    For each speed, passive and closed-valve plant, hold and number of road knots per step.

    :param speeds: m/s.
    :param substeps: knots per step to try.
    :param holds: holds to try.
    :param road_class: ISO 8608 class.
    :param seed: road seed.
    :param period: analysed time (s).
    :param truck: the truck.
    """
    rows = []
    for U in speeds:
        for closed in (False, True):
            plant = TandemPlant(U, truck) if closed else TandemPlant.passive(U, truck)
            fd = comfort_frequency_domain(plant, road_class)
            for hold in holds:
                for n in substeps:
                    td = comfort_time_domain(
                        plant, road_class, seed=seed, period=period, substeps=n, hold=hold
                    )
                    rows.append(HoldRow(U, closed, hold, int(n), td, fd))
    return rows


def lead_in_study(
    speed: float,
    leads: Sequence[float] = (0.0, 1.0, 2.0, 3.0, 5.0, 10.0),
    *,
    seeds: int = 8,
    road_class: str = "C",
    episode: float = 12.5,
    reference: float = 40.0,
) -> dict[tuple[bool, float], dict[str, float]]:
    """The comfort metric of one episode after a lead-in, relative to a long lead-in.

    Per plant (passive, closed valves) and lead-in: the r.m.s. over ``seeds`` roads
    (``sqrt`` of the mean of the mean squares) of each axis and of ``a_v`` over an ``episode``
    (the road's period), divided by the same after ``reference`` seconds of lead-in.

    :param speed: m/s.
    :param leads: lead-in durations (s).
    :param seeds: number of road seeds.
    :param road_class: ISO 8608 class.
    :param episode: the episode and the road's period (s).
    :param reference: the long lead-in (s).
    :returns: ``{(closed_valves, lead): {axis: ratio, "a_v": ratio}}``.
    """
    out = {}
    for closed in (False, True):
        plant = TandemPlant(speed) if closed else TandemPlant.passive(speed)
        ref = _mean_squares(plant, reference, seeds, road_class, episode)
        for lead in leads:
            ms = _mean_squares(plant, lead, seeds, road_class, episode)
            out[(closed, float(lead))] = {k: float(np.sqrt(ms[k] / ref[k])) for k in ms}
    return out


def _mean_squares(
    plant: TandemPlant, lead: float, seeds: int, road_class: str, episode: float
) -> dict[str, float]:
    runs = [
        comfort_time_domain(plant, road_class, seed=s, period=episode, lead=lead)
        for s in range(seeds)
    ]
    return {k: float(np.mean([r[k] ** 2 for r in runs])) for k in runs[0]}


def ride_reference(road_class: str, speed: float) -> NDArray[np.float64]:
    """``truckroll_env.ride``'s frequency-domain ``(a_wx, a_wy, a_wz, a_v)`` (m/s^2)."""
    return np.array(ride_comfort(road_class, speed).as_tuple())
