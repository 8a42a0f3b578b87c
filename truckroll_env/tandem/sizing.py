"""Sizing of the tandem truck's actuators and bump stops, each value by a stated rule (assumed).

Neither paper sizes actuators for the three-axle truck of "Ride comfort and roll characteristics
of tandem-axled trucks": the rules below carry the two-axle truck's assumed design (the ``truck``
preset of :class:`~truckroll_env.params.ActuatorParams` and the bump stops of
:class:`~truckroll_env.params.VehicleParams`, Vu Van Dinh et al., "Research on building a general
model of active anti-roll system in trucks", 2026; ``docs/model.md`` s.7 and s.9) over to it.

**Actuators.** Each axle has a pair, at ``+-l_act,i`` laterally, beside its leaf springs
(``l_act,i = s_f`` at the front, ``s_r`` at the rears: assumed placement). Their roll-moment
capacity at the relief pressure, ``2 l_act,i A_p,i P_s``, is set in proportion to the sprung roll
moment the axle carries, ``W_s,i (h_cg - h_rc,i)`` per unit lateral acceleration (the sprung
share of its load times the CG height above its roll centre, the moment its gravity term
``docs/ride.md`` s.2 uses), at the two-axle truck's ratio: there, 63 kN m per axle against
``m_s h / 2`` per axle, so the actuators hold the body's whole overturning moment about the
roll axis up to ``a_ref = 2 l_act A_p P_s / (m_s h / 2)`` (8.77 m/s^2, 0.89 g). The capacity is
reached by scaling one actuator geometrically: ``A_p``, ``V_t``, ``K_p``, ``C_tp`` and ``K_x``
by one factor ``s_i`` (a wider cylinder of the same stroke with a proportionally larger valve),
so that pressure, spool travel, current, the bleed time ``V_t / (4 beta_e (K_p + C_tp))`` and the
relief pressure stay those of the preset, and only forces and flows scale. All else is the
preset's.

**Bump stops.** A vertical stop at each spring (six), met when the spring's travel from the
static position exceeds ``travel_max,i = s_i susp_roll_max`` (the travel at which a pure roll of
the axle's suspension reaches the two-axle truck's 6 deg) and then a spring of
``k_stop,i / (2 s_i^2)`` (so a pure roll presses into the pair with the two-axle truck's
``k_stop`` of 2e7 N m/rad), damper ``b_stop,i / (2 s_i^2)``, relaxed at the limit. Front axle:
the two-axle front values; the rear axles: its rear values. Assumed, like their source.
"""

from __future__ import annotations

from dataclasses import dataclass

from truckroll_env.params import ActuatorParams, VehicleParams
from truckroll_env.ride.params import AXLES, TandemTruckParams

__all__ = [
    "SCALED_FIELDS",
    "AxleSizing",
    "BumpStop",
    "reference_lateral_acceleration",
    "size_actuators",
    "bump_stops",
]

#: the actuator fields scaled together by the sizing factor (geometric similarity)
SCALED_FIELDS: tuple[str, ...] = ("A_p", "V_t", "K_p", "C_tp", "K_x")


def _check(name: str, value: object, cls: type) -> None:
    if not isinstance(value, cls):
        raise ValueError(f"{name} must be a {cls.__name__}, got {value!r}")


def spring_half_spacing(truck: TandemTruckParams, axle: int) -> float:
    """Lateral half-spacing (m) of axle ``axle``'s springs: ``s_f`` front, ``s_r`` rear."""
    return truck.s_f if axle == 1 else truck.s_r


def roll_centre_height(truck: TandemTruckParams, axle: int) -> float:
    """Roll-centre height (m) of axle ``axle``: ``h_rc_f`` front, ``h_rc_r`` rear."""
    return truck.h_rc_f if axle == 1 else truck.h_rc_r


def reference_lateral_acceleration(
    base: ActuatorParams | None = None, vehicle: VehicleParams | None = None
) -> float:
    """``a_ref`` (m/s^2): the two-axle truck's actuator capacity per unit sprung roll moment.

    ``2 l_act A_p P_s / (m_s h / 2)``: the lateral acceleration up to which one axle's pair
    holds its half of the body's overturning moment about the roll axis.

    :param base: the two-axle actuator (default: the ``truck`` preset).
    :param vehicle: the two-axle truck (default: the single-unit truck).
    """
    base = base if base is not None else ActuatorParams()
    vehicle = vehicle if vehicle is not None else VehicleParams()
    _check("base", base, ActuatorParams)
    _check("vehicle", vehicle, VehicleParams)
    return 2.0 * base.l_act * base.max_force / (vehicle.m_s * vehicle.h / 2.0)


@dataclass(frozen=True)
class AxleSizing:
    """One axle's actuator pair as sized (SI units).

    :param axle: 1 (front), 2, 3.
    :param demand: sprung roll moment per unit lateral acceleration, ``W_s,i (h_cg - h_rc,i)``
        (kg m).
    :param capacity: the pair's roll moment at the relief pressure, ``a_ref`` times ``demand``
        (N m).
    :param scale: the factor ``s_i`` on :data:`SCALED_FIELDS` of the base actuator (-).
    :param params: the axle's actuator parameters (both of the pair).
    """

    axle: int
    demand: float
    capacity: float
    scale: float
    params: ActuatorParams

    @property
    def hydraulic_roll_stiffness(self) -> float:
        """Closed-valve roll stiffness of the pair, ``2 (l_act A_p)^2 / c`` (N m/rad)."""
        p = self.params
        return 2.0 * (p.l_act * p.A_p) ** 2 / p.compliance

    @property
    def hydraulic_stiffness(self) -> float:
        """Closed-valve stiffness of one actuator along its axis, ``A_p^2 / c`` (N/m)."""
        return self.params.A_p**2 / self.params.compliance


def size_actuators(
    truck: TandemTruckParams | None = None,
    base: ActuatorParams | None = None,
    vehicle: VehicleParams | None = None,
) -> tuple[AxleSizing, AxleSizing, AxleSizing]:
    """The three axles' actuators by the rule of this module's docstring (assumed).

    :param truck: the tandem truck (default: the reference truck of ``docs/ride.md`` s.4).
    :param base: the actuator scaled (default: the ``truck`` preset).
    :param vehicle: the two-axle truck whose ratio is carried over (default: single-unit truck).
    :returns: front, first rear, second rear.
    """
    truck = truck if truck is not None else TandemTruckParams()
    base = base if base is not None else ActuatorParams()
    _check("truck", truck, TandemTruckParams)
    a_ref = reference_lateral_acceleration(base, vehicle)
    out = []
    for i in AXLES:
        demand = truck.sprung_share(i) * (truck.h_cg - roll_centre_height(truck, i))
        capacity = a_ref * demand
        lever = spring_half_spacing(truck, i)
        scale = capacity / (2.0 * lever * base.max_force)
        changes = {name: getattr(base, name) * scale for name in SCALED_FIELDS}
        params = base.replace(l_act=lever, **changes)
        out.append(AxleSizing(i, demand, capacity, scale, params))
    return tuple(out)  # type: ignore[return-value]


@dataclass(frozen=True)
class BumpStop:
    """The vertical bump stops of one axle (both sides alike, SI units).

    :param axle: 1, 2, 3.
    :param travel_max: spring travel from the static position at which the stop is met (m).
    :param k: stop stiffness past it (N/m).
    :param c: stop damping (N s/m).
    """

    axle: int
    travel_max: float
    k: float
    c: float


def bump_stops(
    truck: TandemTruckParams | None = None, vehicle: VehicleParams | None = None
) -> tuple[BumpStop, BumpStop, BumpStop]:
    """The bump stops of the three axles by the rule of this module's docstring (assumed).

    :param truck: the tandem truck.
    :param vehicle: the two-axle truck whose stops are carried over.
    """
    truck = truck if truck is not None else TandemTruckParams()
    vehicle = vehicle if vehicle is not None else VehicleParams()
    _check("truck", truck, TandemTruckParams)
    _check("vehicle", vehicle, VehicleParams)
    out = []
    for i in AXLES:
        s = spring_half_spacing(truck, i)
        end = "f" if i == 1 else "r"
        k_roll = getattr(vehicle, f"k_stop_{end}")
        b_roll = getattr(vehicle, f"b_stop_{end}")
        out.append(BumpStop(i, s * vehicle.susp_roll_max, k_roll / (2 * s**2), b_roll / (2 * s**2)))
    return tuple(out)  # type: ignore[return-value]
