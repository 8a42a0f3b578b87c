"""The tandem-axle truck with an ESVH actuator pair per axle: a continuous plant with named signals.

The mechanical part is the 14-DOF truck of "Ride comfort and roll characteristics of
tandem-axled trucks" in its rolling-tyre form at the speed ``U``, exactly as
:func:`truckroll_env.ride.model.assemble` builds it from its element list (``docs/ride.md`` s.2),
with state ``[q, v]``, ``v = q' - M^-1 Bc w`` (the road-rate change of variable). Added to it,
per axle ``i`` and side ``s``, an actuator between a body point and an axle point at
``(x_i, +-l_act,i)``, written as the ride model writes its elements: its extension is
``e = g q`` with ``g = z^T [G_body(p) - G_axle(p)]`` (:meth:`~truckroll_env.ride.model.Element.g`),
so it acts on bounce, roll and pitch of the body and on bounce and roll of its axle. With the law
of :func:`truckroll_env.actuators.esvh_law` (the two-axle model's, Vu Van Dinh et al.,
"Research on building a general model of active anti-roll system in trucks", 2026,
``docs/model.md`` s.2)::

    M q'' + C q' + K q = Bk w + Bc w' + B_delta delta_f - sum_j g_j^T A_p,j dP_j
    (V_t / 4 beta_e) dP_j' = -(K_p + C_tp) dP_j + K_x Xv_j + A_p,j g_j q'
    tau Xv_j' = -Xv_j + K_v i_j

``dP > 0`` is tension (the actuator pulls body and axle together) and rises as the actuator is
extended; for the pair of an axle this is the two-axle model's sign rule exactly, so a positive
antisymmetric current (``i_ir = -i_il > 0``) rolls the body outward in a left turn, as there.

First-order form ``x' = A x + B1 d + B2 u`` with the states :attr:`TandemPlant.state_names`
(the 14 DOFs, their rates ``v``, then ``dP, Xv`` per actuator), the inputs ``u`` the six valve
currents, the disturbances ``d``: ``delta_f``, the six road elevations ``w`` and their rates
``w'`` (the rates drive no state, the change of variable absorbs them; only the tyre forces and
the axle accelerations feed them through). Outputs: :meth:`TandemPlant.output_matrix`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import control
import numpy as np
from numpy.typing import NDArray

from truckroll_env.actuators import ESVHLaw, esvh_law
from truckroll_env.model import check_speed
from truckroll_env.params import ActuatorParams
from truckroll_env.ride.model import DOFS, WHEEL_PATHS, Element, RideModel, assemble
from truckroll_env.ride.params import AXLES, TandemTruckParams
from truckroll_env.tandem.sizing import (
    BumpStop,
    bump_stops,
    size_actuators,
    spring_half_spacing,
)

__all__ = [
    "SIDES",
    "ACTUATORS",
    "MECHANICAL_STATES",
    "ACTUATOR_STATES",
    "STATE_NAMES",
    "INPUT_NAMES",
    "AXLE_INPUT_NAMES",
    "DISTURBANCE_NAMES",
    "ROAD_NAMES",
    "ROAD_RATE_NAMES",
    "TRAVEL_NAMES",
    "SteadyState",
    "TandemPlant",
]

SIDES: tuple[str, ...] = ("l", "r")
#: actuators: axle number and side, ``1l, 1r, 2l, 2r, 3l, 3r``
ACTUATORS: tuple[str, ...] = tuple(f"{i}{s}" for i in AXLES for s in SIDES)
#: side sign: +1 left (y > 0), -1 right
SIDE_SIGN: dict[str, int] = {"l": 1, "r": -1}
MECHANICAL_STATES: tuple[str, ...] = (*DOFS, *(f"{d}_dot" for d in DOFS))
ACTUATOR_STATES: tuple[str, ...] = tuple(n for j in ACTUATORS for n in (f"dP_{j}", f"Xv_{j}"))
STATE_NAMES: tuple[str, ...] = (*MECHANICAL_STATES, *ACTUATOR_STATES)
INPUT_NAMES: tuple[str, ...] = tuple(f"i_{j}" for j in ACTUATORS)
AXLE_INPUT_NAMES: tuple[str, ...] = tuple(f"i_{i}" for i in AXLES)
ROAD_NAMES: tuple[str, ...] = tuple(f"w_{p}" for p in WHEEL_PATHS)
ROAD_RATE_NAMES: tuple[str, ...] = tuple(f"wdot_{p}" for p in WHEEL_PATHS)
DISTURBANCE_NAMES: tuple[str, ...] = ("delta_f", *ROAD_NAMES, *ROAD_RATE_NAMES)
#: spring travel from the static position per wheel path (m, extension positive): bump stops
TRAVEL_NAMES: tuple[str, ...] = tuple(f"travel_{p}" for p in WHEEL_PATHS)
_Z = (0.0, 0.0, 1.0)
_N_DOF = len(DOFS)
_N_MECH = len(MECHANICAL_STATES)
_D_DELTA = 0
_D_ROAD = slice(1, 7)
_D_RATE = slice(7, 13)

#: the antisymmetric input map: six valve currents per unit of the three axle currents,
#: ``i_il = -i_i``, ``i_ir = +i_i`` (the two-axle model's convention)
AXLE_EXPANSION: NDArray[np.float64] = np.zeros((len(INPUT_NAMES), len(AXLES)))
for _k, _i in enumerate(AXLES):
    AXLE_EXPANSION[INPUT_NAMES.index(f"i_{_i}l"), _k] = -1.0
    AXLE_EXPANSION[INPUT_NAMES.index(f"i_{_i}r"), _k] = 1.0
AXLE_EXPANSION.setflags(write=False)


def _check_contact(contact: Any) -> tuple[int, ...]:
    if isinstance(contact, (str, bytes)) or not isinstance(contact, Sequence):
        raise ValueError(f"contact must be a sequence of 6 values in (-1, 0, 1), got {contact!r}")
    out = tuple(contact)
    if len(out) != len(WHEEL_PATHS) or any(isinstance(c, bool) or c not in (-1, 0, 1) for c in out):
        raise ValueError(
            f"contact must have one value in (-1, 0, 1) per wheel path {WHEEL_PATHS}, "
            f"got {contact!r}"
        )
    return tuple(int(c) for c in out)


@dataclasses.dataclass(frozen=True)
class SteadyState:
    """Steady cornering (or a steady road lift) of the linear plant under constant inputs.

    ``x(t) = a + beta t + gamma t^2 / 2`` with the rigid yaw rate and lateral velocity in
    ``beta`` and the centripetal acceleration ``U r`` in ``gamma``: deflections, pressures and
    every output that does not depend on the heading or the lateral position are constant.

    :param x: the constant part ``a`` of the state, gauge ``y_s = psi = 0`` (SI units).
    :param yaw_rate: ``r`` (rad/s).
    :param lateral_velocity: lateral velocity of the sprung CG at zero heading (m/s).
    :param a_y: lateral acceleration ``U r`` (m/s^2).
    :param growth: ``(beta, gamma)``, the growing parts of the state.
    """

    x: NDArray[np.float64]
    yaw_rate: float
    lateral_velocity: float
    a_y: float
    growth: tuple[NDArray[np.float64], NDArray[np.float64]]


class TandemPlant:
    """The 14-DOF tandem truck in its rolling-tyre form with (or without) six ESVH actuators.

    :param speed: forward speed ``U`` (m/s), at least :data:`truckroll_env.model.MIN_SPEED`.
    :param truck: the truck (default: the reference truck of ``docs/ride.md`` s.4).
    :param actuators: one :class:`~truckroll_env.params.ActuatorParams` per axle (front first),
        both of a pair alike; default: :func:`~truckroll_env.tandem.sizing.size_actuators`.
    :param bars: keep the passive anti-roll bars (default); ``False`` removes them
        (:meth:`TandemTruckParams.without_bars`), the hydraulic pair alone holding roll.
    :param stops: the bump stops per axle (default: :func:`~truckroll_env.tandem.sizing.bump_stops`).

    Attributes: ``A, B1, B2`` (continuous, ``x' = A x + B1 d + B2 u``), ``state_names``,
    ``input_names``, ``disturbance_names``, ``output_names``, ``pressure_index``,
    ``spool_index``, ``axle_expansion`` (six currents per unit of the three axle currents),
    ``ride`` (the :class:`~truckroll_env.ride.model.RideModel` underneath), ``laws`` (one
    :class:`~truckroll_env.actuators.ESVHLaw` per actuator).

    >>> p = TandemPlant(80 / 3.6)
    >>> p.A.shape, p.B1.shape, p.B2.shape
    ((40, 40), (40, 13), (40, 6))
    >>> TandemPlant.passive(80 / 3.6).A.shape
    (28, 28)
    """

    def __init__(
        self,
        speed: float,
        truck: TandemTruckParams | None = None,
        actuators: Sequence[ActuatorParams] | None = None,
        *,
        bars: bool = True,
        stops: Sequence[BumpStop] | None = None,
    ) -> None:
        truck = truck if truck is not None else TandemTruckParams()
        if not isinstance(truck, TandemTruckParams):
            raise ValueError(f"truck must be a TandemTruckParams, got {truck!r}")
        if actuators is None:
            actuators = tuple(s.params for s in size_actuators(truck))
        self._build(speed, truck, actuators, bars, stops, (0,) * len(WHEEL_PATHS))

    @classmethod
    def passive(
        cls,
        speed: float,
        truck: TandemTruckParams | None = None,
        *,
        bars: bool = True,
        stops: Sequence[BumpStop] | None = None,
    ) -> TandemPlant:
        """The truck without actuators: the ride model's 28 states, no inputs."""
        plant = cls.__new__(cls)
        truck = truck if truck is not None else TandemTruckParams()
        if not isinstance(truck, TandemTruckParams):
            raise ValueError(f"truck must be a TandemTruckParams, got {truck!r}")
        plant._build(speed, truck, (), bars, stops, (0,) * len(WHEEL_PATHS))
        return plant

    # ------------------------------------------------------------------ assembly
    def _build(
        self,
        speed: float,
        truck: TandemTruckParams,
        actuators: Sequence[ActuatorParams],
        bars: Any,
        stops: Sequence[BumpStop] | None,
        contact: tuple[int, ...],
    ) -> None:
        self.speed = check_speed(speed)
        if not isinstance(bars, (bool, np.bool_)):
            raise ValueError(f"bars must be True or False, got {bars!r}")
        self.bars = bool(bars)
        self.truck = truck
        actuators = tuple(actuators)
        if actuators and (
            len(actuators) != len(AXLES)
            or not all(isinstance(a, ActuatorParams) for a in actuators)
        ):
            raise ValueError(
                f"actuators must be three ActuatorParams (front, rear 1, rear 2), got {actuators!r}"
            )
        self.actuators: tuple[ActuatorParams, ...] = actuators
        self.stops: tuple[BumpStop, ...] = tuple(stops) if stops is not None else bump_stops(truck)
        if len(self.stops) != len(AXLES) or not all(isinstance(s, BumpStop) for s in self.stops):
            raise ValueError(f"stops must be three BumpStop (one per axle), got {stops!r}")
        self.contact = contact
        ride = assemble(truck if self.bars else truck.without_bars(), "rolling", self.speed)
        self.travel_elements = tuple(self._travel_elements(truck))
        offset_force = np.zeros(_N_DOF)
        if any(contact):
            K, C = ride.K.copy(), ride.C.copy()
            for el, c in zip(self.travel_elements, contact, strict=True):
                if c == 0:
                    continue
                stop = self.stops[int(el.name.split()[-1][0]) - 1]
                g = el.g(ride.bodies)
                K += stop.k * np.outer(g, g)
                C += stop.c * np.outer(g, g)
                # spring relaxed at the limit: force -k (g q - c travel_max) along g
                offset_force += stop.k * c * stop.travel_max * g
            ride = dataclasses.replace(ride, K=K, C=C)
        self.ride: RideModel = ride
        sm = ride.state_matrices()
        self._sm = sm
        self.laws: tuple[ESVHLaw, ...] = tuple(
            esvh_law(actuators[AXLES.index(int(j[0]))]) for j in ACTUATORS
        ) if actuators else ()  # fmt: skip
        n_act = len(self.laws)
        self.state_names: tuple[str, ...] = STATE_NAMES if n_act else MECHANICAL_STATES
        self.input_names: tuple[str, ...] = INPUT_NAMES if n_act else ()
        self.disturbance_names: tuple[str, ...] = DISTURBANCE_NAMES
        n = len(self.state_names)
        A = np.zeros((n, n))
        B1 = np.zeros((n, len(DISTURBANCE_NAMES)))
        B2 = np.zeros((n, len(self.input_names)))
        A[:_N_MECH, :_N_MECH] = sm["A"]
        B1[:_N_MECH, _D_DELTA] = sm["Bd"][:, 0]
        B1[:_N_MECH, _D_ROAD] = sm["Bw"]
        self.actuator_elements = tuple(self._actuator_elements(truck)) if n_act else ()
        self._G_act = np.array([el.g(ride.bodies) for el in self.actuator_elements]).reshape(
            n_act, _N_DOF
        )
        Mi = np.linalg.inv(ride.M)
        MiBc = sm["Dv_w"]
        idx = {name: k for k, name in enumerate(self.state_names)}
        for k, (j, law) in enumerate(zip(ACTUATORS[:n_act], self.laws, strict=True)):
            g = self._G_act[k]
            p, xv = idx[f"dP_{j}"], idx[f"Xv_{j}"]
            # the force along the extension, tension_sign * A_p * dP, on the DOFs
            A[_N_DOF:_N_MECH, p] = Mi @ g * (law.tension_sign * law.area)
            # c dP' = -(K_p + C_tp) dP + K_x Xv + A_p e',  e' = g q' = g (v + M^-1 Bc w)
            A[p, p] = -law.leakage / law.compliance
            A[p, xv] = law.K_x / law.compliance
            A[p, _N_DOF:_N_MECH] = law.area / law.compliance * g
            B1[p, _D_ROAD] = law.area / law.compliance * (g @ MiBc)
            A[xv, xv] = -law.spool_rate
            B2[xv, k] = law.spool_gain
        self.A, self.B1, self.B2 = A, B1, B2
        offset = np.zeros(n)
        offset[_N_DOF:_N_MECH] = Mi @ offset_force
        self.contact_offset = offset
        self.pressure_index = np.array([idx[f"dP_{j}"] for j in ACTUATORS[:n_act]], dtype=np.intp)
        self.spool_index = np.array([idx[f"Xv_{j}"] for j in ACTUATORS[:n_act]], dtype=np.intp)
        self.axle_expansion = AXLE_EXPANSION if n_act else np.zeros((0, len(AXLES)))
        outputs = self._define_outputs()
        self._output_index = {name: k for k, name in enumerate(outputs)}
        self._C = np.array([r[0] for r in outputs.values()])
        self._D1 = np.array([r[1] for r in outputs.values()])
        self._D2 = np.array([r[2] for r in outputs.values()]).reshape(len(outputs), n_act)
        self._offsets = np.array([self._output_offsets.get(name, 0.0) for name in outputs])

    def _actuator_elements(self, truck: TandemTruckParams) -> list[Element]:
        out = []
        for j, law in zip(ACTUATORS, self.laws, strict=True):
            i = int(j[0])
            y = SIDE_SIGN[j[1]] * law.params.l_act
            pt = (-truck.axle_x(i), y, truck.r_tyre)
            out.append(Element(f"actuator {j}", "actuator", "translational", "sprung", pt,
                               f"axle{i}", pt, _Z))  # fmt: skip
        return out

    def _travel_elements(self, truck: TandemTruckParams) -> list[Element]:
        """The spring elements' geometry, one per wheel path: its extension is the travel."""
        out = []
        for path in WHEEL_PATHS:
            i = int(path[0])
            y = SIDE_SIGN[path[1].lower()] * spring_half_spacing(truck, i)
            pt = (-truck.axle_x(i), y, truck.r_tyre)
            out.append(Element(f"stop {path}", "stop", "translational", "sprung", pt,
                               f"axle{i}", pt, _Z))  # fmt: skip
        return out

    # ------------------------------------------------------------------ outputs
    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B2.shape[1]

    @property
    def n_disturbances(self) -> int:
        return self.B1.shape[1]

    def _define_outputs(self) -> dict[str, tuple[NDArray, NDArray, NDArray]]:
        """Each output as ``(C row, D1 row, D2 row)``: ``y = C x + D1 d + D2 u``."""
        n, nd, nu = self.n_states, self.n_disturbances, self.n_inputs
        ride, sm, truck = self.ride, self._sm, self.truck
        MiBc = sm["Dv_w"]

        def rows(c: NDArray | None = None, d1: NDArray | None = None,
                 d2: NDArray | None = None) -> tuple[NDArray, NDArray, NDArray]:  # fmt: skip
            return (
                np.zeros(n) if c is None else np.asarray(c, float),
                np.zeros(nd) if d1 is None else np.asarray(d1, float),
                np.zeros(nu) if d2 is None else np.asarray(d2, float),
            )

        def position(g: NDArray) -> tuple[NDArray, NDArray, NDArray]:
            c = np.zeros(n)
            c[:_N_DOF] = g
            return rows(c)

        def rate(g: NDArray) -> tuple[NDArray, NDArray, NDArray]:
            """``g q' = g (v + M^-1 Bc w)``."""
            c, d1 = np.zeros(n), np.zeros(nd)
            c[_N_DOF:_N_MECH] = g
            d1[_D_ROAD] = g @ MiBc
            return rows(c, d1)

        offsets: dict[str, float] = {}

        def acceleration(g: NDArray, name: str) -> tuple[NDArray, NDArray, NDArray]:
            """``g q'' = g (v' + M^-1 Bc w')``, ``v'`` from the state equation (and the contact
            mode's constant, kept in :meth:`output_offset`)."""
            offsets[name] = float(g @ self.contact_offset[_N_DOF:_N_MECH])
            c = g @ self.A[_N_DOF:_N_MECH]
            d1 = g @ self.B1[_N_DOF:_N_MECH]
            d1[_D_RATE] += g @ MiBc
            return rows(c, d1, g @ self.B2[_N_DOF:_N_MECH])

        out: dict[str, tuple[NDArray, NDArray, NDArray]] = {}
        eye = np.eye(n)
        for k, name in enumerate(self.state_names):
            out[name] = rows(eye[k])
        for k, name in enumerate(DISTURBANCE_NAMES):
            out[name] = rows(None, np.eye(nd)[k])
        for k, name in enumerate(self.input_names):
            out[name] = rows(None, None, np.eye(nu)[k])
        # tyre vertical forces: the change of each tyre's load, -k (g q - w) - c (g q' - w')
        side_force = {path: rows() for path in WHEEL_PATHS}
        tyre_moment = {i: rows() for i in AXLES}
        for el in ride.elements:
            if el.group != "tyre":
                continue
            g = el.g(ride.bodies)
            sel = np.eye(len(WHEEL_PATHS))[el.road]
            pos, vel = position(g), rate(g)
            d1 = np.zeros(nd)
            d1[_D_ROAD] = el.k * sel
            d1[_D_RATE] = el.c * sel
            force = tuple(-el.k * a - el.c * b for a, b in zip(pos, vel, strict=True))
            force = (force[0], force[1] + d1, force[2])
            path = WHEEL_PATHS[el.road]
            side_force[path] = tuple(a + b for a, b in zip(side_force[path], force, strict=True))
            # about the ground line, positive when it loads the right side: -y F
            i = int(path[0])
            tyre_moment[i] = tuple(
                a - el.p1[1] * b for a, b in zip(tyre_moment[i], force, strict=True)
            )
        for path in WHEEL_PATHS:
            out[f"dFz_{path}"] = side_force[path]
        for i in AXLES:
            static = truck.static_tyre_load(i) * truck.n_tyres(i)  # W_i g, both sides
            left, right = side_force[f"{i}L"], side_force[f"{i}R"]
            out[f"R_{i}"] = tuple((r - l) / static for l, r in zip(left, right, strict=True))
            out[f"M_tyre_{i}"] = tyre_moment[i]
            out[f"susp_roll_{i}"] = position(self._dof("phi") - self._dof(f"phi_{i}"))
        for el in self.travel_elements:
            out[f"travel_{el.name.split()[-1]}"] = position(el.g(ride.bodies))
        # the actuators: extension, tension force, load flow, roll moment on the body per axle
        moment = {i: rows() for i in AXLES}
        idx = {name: k for k, name in enumerate(self.state_names)}
        for k, (j, law) in enumerate(zip(ACTUATORS, self.laws, strict=False)):
            g = self._G_act[k]
            c = np.zeros(n)
            c[idx[f"dP_{j}"]] = law.force_gain
            out[f"F_{j}"] = rows(c)
            q = np.zeros(n)
            q[idx[f"Xv_{j}"]] = law.flow_spool
            q[idx[f"dP_{j}"]] = law.flow_pressure
            out[f"QL_{j}"] = rows(q)
            out[f"ext_{j}"] = position(g)
            m = np.zeros(n)  # generalized force on body roll: tension_sign A_p dP (de/dphi)
            m[idx[f"dP_{j}"]] = law.tension_sign * law.area * g[DOFS.index("phi")]
            i = int(j[0])
            moment[i] = tuple(a + b for a, b in zip(moment[i], rows(m), strict=True))
        if self.laws:
            for i in AXLES:
                out[f"M_{i}"] = moment[i]
        # accelerations: the sprung CG's lateral one, the seat's as a body-fixed accelerometer
        sprung = ride.bodies["sprung"]
        out["a_y"] = acceleration(sprung.T[1], "a_y")
        S, tilt = ride.seat_maps()
        for axis, s_row, t_row in zip("xyz", S, tilt, strict=True):
            c, d1, d2 = acceleration(s_row, f"seat_{axis}")
            c = c.copy()
            c[:_N_DOF] += t_row
            if np.abs(d1[_D_RATE]).max() > 0:
                raise AssertionError("the seat must not feed through the road rate")
            out[f"seat_{axis}"] = (c, d1, d2)
        out["seat_roll"] = acceleration(sprung.R[0], "seat_roll")
        self._output_offsets = offsets
        return out

    @staticmethod
    def _dof(name: str) -> NDArray[np.float64]:
        e = np.zeros(_N_DOF)
        e[DOFS.index(name)] = 1.0
        return e

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names accepted by :meth:`output_matrix`."""
        return tuple(self._output_index)

    def output_matrix(
        self, names: Sequence[str] | str
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(C, D1, D2)`` such that ``y = C x + D1 d + D2 u`` for the named outputs.

        Names (SI units): every state, disturbance and input; ``R_1..R_3`` (normalised load
        transfer, ``(F_right - F_left) / (W_i g)`` from the tyre forces: positive in a left
        turn's outward roll, lift-off of a side at 1); ``dFz_1L..dFz_3R`` (change of a side's
        tyre loads, N); ``M_tyre_1..3`` (the tyres' roll moment about the ground line, N m,
        positive loading the right); ``susp_roll_1..3`` (``phi - phi_i``, rad);
        ``travel_1L..3R`` (spring extension from static, m: the bump stops'); ``a_y`` (sprung CG
        lateral acceleration, m/s^2); ``seat_x, seat_y, seat_z`` (body-fixed accelerometer at
        the driver's seat, ``a_x - g theta``, ``a_y + g phi``, ``a_z``, m/s^2) and
        ``seat_roll`` (rad/s^2); with actuators ``F_j`` (tension, N), ``QL_j`` (m^3/s),
        ``ext_j`` (extension, m), ``M_1..3`` (the pair's roll moment on the body, N m).

        :param names: output names, or one name.
        :raises ValueError: on an unknown name, listing the valid ones.
        """
        rows = self.output_rows(names)
        return self._C[rows], self._D1[rows], self._D2[rows]

    def output_rows(self, names: Sequence[str] | str) -> NDArray[np.intp]:
        """Positions of the named outputs in :attr:`output_names`.

        :raises ValueError: on an unknown name, listing the valid ones.
        """
        names = [names] if isinstance(names, str) else list(names)
        unknown = [name for name in names if name not in self._output_index]
        if unknown:
            raise ValueError(
                f"unknown output {', '.join(map(repr, unknown))}; valid outputs: "
                f"{', '.join(self._output_index)}"
            )
        return np.array([self._output_index[name] for name in names], dtype=np.intp)

    def output_offset(self, names: Sequence[str] | str) -> NDArray[np.float64]:
        """The constant term of the named outputs: zero but for the accelerations of a bump-stop
        contact mode, which carry the stop's preload (:meth:`bump_stop_contact`).

        :param names: output names (:attr:`output_names`).
        """
        return self._offsets[self.output_rows(names)]

    # ------------------------------------------------------------------ contact modes
    def bump_stop_contact(self, contact: Sequence[int]) -> tuple[TandemPlant, NDArray[np.float64]]:
        """The plant with springs pressed into their bump stops: ``x' = A x + B1 d + B2 u + c``.

        Past ``travel_max`` a stop adds its stiffness ``k`` (and damping ``c``) along the spring,
        relaxed at the limit: the force on the DOFs is ``-k (e - sign travel_max) g`` with
        ``e = g q`` the travel. The linear part is the model with the stop's element added; the
        constant is ``offset``. At the limit both agree (the stop's force is zero there).

        :param contact: per wheel path (:data:`~truckroll_env.ride.model.WHEEL_PATHS` order),
            0 free, +1 past the rebound limit (``e > travel_max``), -1 past the bump limit.
        :return: the contact plant and its offset (state derivative, SI units).
        """
        contact = _check_contact(contact)
        if not any(contact):
            return self, np.zeros(self.n_states)
        plant = TandemPlant.__new__(TandemPlant)
        plant._build(self.speed, self.truck, self.actuators, self.bars, self.stops, contact)
        return plant, plant.contact_offset.copy()

    def hydraulic_system(
        self, held: Sequence[int] | None = None, offset: NDArray[np.float64] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(A_h, B_h)`` of ``x' = A_h x + B_h v``, ``v = [d (13), i (6), q (6), 1]``: the plant
        with some relief valves open and an extra inflow ``q`` (m^3/s) into each actuator, as
        :meth:`truckroll_env.model.TruckModel.hydraulic_system` for the two-axle truck.

        An actuator with ``held[j] != 0`` keeps its pressure where it is (``dP_j' = 0``, the
        excess flow leaving through the relief valve; body and axle keep feeling it). ``q`` enters
        the pressure equation's right-hand side (``c dP' = ... + q``): what a flow law other than
        the linear one adds (:func:`truckroll_env.actuators.orifice_flow_excess`, with each
        axle's own ``K_x``). ``offset`` is a constant state derivative (a contact mode's), in the
        last column; it moves no pressure.

        :param held: per actuator (:data:`ACTUATORS` order) 0, +1 or -1; default all shut.
        :param offset: the contact mode's offset (default this plant's own, zero when free).
        :raises ValueError: for the passive plant, or ``held`` not six of -1, 0, +1.
        """
        if not self.laws:
            raise ValueError("the passive plant has no actuators, so no relief valves")
        n_act = len(self.laws)
        held = (0,) * n_act if held is None else tuple(held)
        if len(held) != n_act or any(isinstance(h, bool) or h not in (-1, 0, 1) for h in held):
            raise ValueError(
                f"held must be six of -1, 0, +1 ({', '.join(ACTUATORS)}), got {held!r}"
            )
        c = self.contact_offset if offset is None else np.asarray(offset, dtype=float)
        if c.shape != (self.n_states,):
            raise ValueError(f"offset must have shape ({self.n_states},), got {c.shape}")
        inflow = np.zeros((self.n_states, n_act))
        for k, law in enumerate(self.laws):
            inflow[self.pressure_index[k], k] = 1.0 / law.compliance
        c = c.copy()
        c[self.pressure_index] = 0.0
        A = self.A.copy()
        B = np.hstack([self.B1, self.B2, inflow, c[:, None]])
        for k, h in enumerate(held):
            if h:
                A[self.pressure_index[k]] = 0.0
                B[self.pressure_index[k]] = 0.0
        return A, B

    def travel_limits(self) -> NDArray[np.float64]:
        """``travel_max`` (m) of each wheel path's stop, in :data:`TRAVEL_NAMES` order."""
        return np.array([self.stops[int(p[0]) - 1].travel_max for p in WHEEL_PATHS])

    # ------------------------------------------------------------------ analyses
    def eigenvalues(self) -> NDArray[np.complex128]:
        """Eigenvalues of ``A`` (1/s), sorted by decreasing real part."""
        lam = np.linalg.eigvals(self.A)
        return lam[np.argsort(-lam.real, kind="stable")]

    def steady_state(
        self,
        disturbance: Sequence[float] | NDArray[np.float64] | None = None,
        current: Sequence[float] | NDArray[np.float64] | None = None,
    ) -> SteadyState:
        """Exact steady state under constant disturbances and currents (zero-frequency limit).

        The rigid lateral position and heading have no stiffness (the rolling tyres), so a
        constant steer is a steady turn: ``x = a + beta t + gamma t^2 / 2`` with
        ``beta = [r e_rot + v e_lat, U r e_lat, 0]``, ``gamma = [U r e_lat, 0, 0]``, and
        ``A a + B1 d + B2 u = beta`` with the gauge ``a[y_s] = a[psi] = 0`` is one linear solve.

        :param disturbance: ``d`` (:attr:`disturbance_names`, SI), default zero.
        :param current: ``u`` (A), default zero.
        """
        d = np.zeros(self.n_disturbances) if disturbance is None else np.asarray(disturbance, float)
        u = np.zeros(self.n_inputs) if current is None else np.asarray(current, float)
        if d.shape != (self.n_disturbances,) or u.shape != (self.n_inputs,):
            raise ValueError(
                f"disturbance must have shape ({self.n_disturbances},) and current "
                f"({self.n_inputs},), got {d.shape} and {u.shape}"
            )
        n, U = self.n_states, self.speed
        e_lat = self.ride.rigid_motion((0.0, 1.0, 0.0), (0.0, 0.0, 0.0))
        e_rot = self.ride.rigid_motion((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
        beta_r, beta_v = np.zeros(n), np.zeros(n)  # beta per unit r and per unit v
        beta_r[:_N_DOF], beta_r[_N_DOF:_N_MECH] = e_rot, U * e_lat
        beta_v[:_N_DOF] = e_lat
        K = np.zeros((n + 2, n + 2))
        K[:n, :n] = self.A
        K[:n, n], K[:n, n + 1] = -beta_r, -beta_v
        K[n, DOFS.index("y_s")] = 1.0
        K[n + 1, DOFS.index("psi")] = 1.0
        rhs = np.concatenate([-(self.B1 @ d + self.B2 @ u + self.contact_offset), [0.0, 0.0]])
        sol = np.linalg.solve(K, rhs)
        r, v = float(sol[n]), float(sol[n + 1])
        gamma = np.zeros(n)
        gamma[:_N_DOF] = U * r * e_lat
        return SteadyState(sol[:n], r, v, U * r, (r * beta_r + v * beta_v, gamma))

    def steady_outputs(
        self,
        names: Sequence[str] | str,
        disturbance: Sequence[float] | NDArray[np.float64] | None = None,
        current: Sequence[float] | NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """The named outputs in the steady state (:meth:`steady_state`).

        :raises ValueError: for an output that grows in a steady turn (the heading, the lateral
            position or its rate).
        """
        st = self.steady_state(disturbance, current)
        C, D1, D2 = self.output_matrix(names)
        d = np.zeros(self.n_disturbances) if disturbance is None else np.asarray(disturbance, float)
        u = np.zeros(self.n_inputs) if current is None else np.asarray(current, float)
        beta, gamma = st.growth
        scale = np.abs(C) @ (np.abs(st.x) + np.abs(beta) + np.abs(gamma)) + 1e-300
        drift = (np.abs(C @ beta) + np.abs(C @ gamma)) / scale
        if np.any(drift > 1e-9):
            bad = [n for n, g in zip(np.atleast_1d(names), drift, strict=True) if g > 1e-9]
            raise ValueError(f"output {', '.join(map(repr, bad))} grows in the steady state")
        return C @ st.x + D1 @ d + D2 @ u + self.output_offset(names)

    def dc_gain(self, names: Sequence[str] | str, disturbance: str = "delta_f") -> NDArray:
        """Steady-state outputs per unit of one disturbance (zero current).

        :param names: output names.
        :param disturbance: the disturbance's name (default the steer angle, per rad).
        """
        if disturbance not in DISTURBANCE_NAMES:
            raise ValueError(
                f"unknown disturbance {disturbance!r}; valid: {', '.join(DISTURBANCE_NAMES)}"
            )
        d = np.zeros(self.n_disturbances)
        d[DISTURBANCE_NAMES.index(disturbance)] = 1.0
        return self.steady_outputs(names, d)

    def system(
        self, outputs: Sequence[str], inputs: Sequence[str] = ROAD_NAMES
    ) -> control.StateSpace:
        """A python-control system from the named disturbances or currents to named outputs.

        :param outputs: output names.
        :param inputs: disturbance or input names (default the six road elevations).
        """
        C, D1, D2 = self.output_matrix(outputs)
        Bfull = np.hstack([self.B1, self.B2])
        Dfull = np.hstack([D1, D2])
        names = (*DISTURBANCE_NAMES, *self.input_names)
        unknown = [s for s in inputs if s not in names]
        if unknown:
            raise ValueError(f"unknown input {', '.join(map(repr, unknown))}; valid: {names}")
        cols = [names.index(s) for s in inputs]
        return control.ss(self.A, Bfull[:, cols], C, Dfull[:, cols])

    def __repr__(self) -> str:
        kind = "passive" if not self.laws else "six ESVH actuators"
        return (
            f"TandemPlant(speed={self.speed:.4g} m/s, {kind}, bars={self.bars}, "
            f"states={self.n_states}, contact={self.contact})"
        )
