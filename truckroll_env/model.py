"""The integrated linear model: yaw-roll truck plus four ESVH actuators (numpy and scipy only).

Source: ``docs/model.md`` s.2-5, the repaired, checked form of the model of Vu Van Dinh et al.,
"Research on building a general model of active anti-roll system in trucks" (2026). The model
is ``E x' = A0 x + B01 w + B02 u`` with ``w = delta_f`` (front-wheel steering angle, rad) and
``u = [i_fl, i_fr, i_rl, i_rr]`` (valve currents, A), and continuous-time ``x' = A x + B1 w + B2 u``. Every other part of TruckRoll (the env, the batched env, the LQR, the
bound and the analyses) builds on :class:`TruckModel`.

Two variants differ by three signs (``docs/model.md`` s.3): ``"consistent"`` (default) and
``"published"`` (the paper as printed, for reproducing it).

Run ``python -m truckroll_env.model --speed-kmh 60`` for a summary of both variants.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from truckroll_env.actuators import ACTUATOR_SIGN, ACTUATORS, ESVHActuators
from truckroll_env.params import ActuatorParams, VehicleParams
from truckroll_env.units import DEG, kmh_to_ms, ms_to_kmh

MIN_SPEED = 1.0  # m/s; E is singular at v = 0 and the tyre model degenerates below walking pace

__all__ = ["ACTUATORS", "ACTUATOR_SIGN", "AXLE_MAP", "AxleMap", "TruckModel", "STATE_NAMES"]

VEHICLE_STATES: tuple[str, ...] = ("beta", "psi_dot", "phi", "phi_dot", "phi_uf", "phi_ur")
STATE_NAMES: tuple[str, ...] = VEHICLE_STATES + ESVHActuators.state_names
INPUT_NAMES: tuple[str, ...] = ESVHActuators.input_names
DISTURBANCE_NAMES: tuple[str, ...] = ("delta_f",)
#: the antisymmetric model's states: one actuator per axle, ``dP_f = (dP_fr - dP_fl) / 2``
AXLE_STATE_NAMES: tuple[str, ...] = VEHICLE_STATES + ("dP_f", "Xv_f", "dP_r", "Xv_r")
AXLE_INPUT_NAMES: tuple[str, ...] = ("i_f", "i_r")


def state_index(names: Sequence[str], layout: Sequence[str] = STATE_NAMES) -> np.ndarray:
    """The positions of the named states in a state vector of ``layout`` (default: 14 states).

    :raises ValueError: on a name that is not in the layout.
    """
    unknown = [n for n in names if n not in layout]
    if unknown:
        raise ValueError(f"unknown state {', '.join(map(repr, unknown))}; valid: {', '.join(layout)}")
    return np.array([list(layout).index(n) for n in names], dtype=np.intp)


#: Named index sets of the 14-state vector: the pressures and spool travels of the four actuators.
PRESSURE_STATES: tuple[str, ...] = tuple(f"dP_{j}" for j in ACTUATORS)
SPOOL_STATES: tuple[str, ...] = tuple(f"Xv_{j}" for j in ACTUATORS)
PRESSURE_INDEX = state_index(PRESSURE_STATES)
SPOOL_INDEX = state_index(SPOOL_STATES)


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order hold of ``x' = A x + B u``: ``(Ad, Bd)`` at sample time ``dt`` (s).

    One matrix exponential of the augmented matrix ``[[A, B], [0, 0]] dt``, balanced first by an
    exact diagonal similarity (powers of two): pressures (~1e7 Pa) and spool travels (~1e-3 m)
    differ by ten orders of magnitude, and balancing takes the exponential's relative error from
    ~1e-11 to ~1e-14.
    """
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    M_bal, (scale, _) = scipy.linalg.matrix_balance(M * dt, permute=False, separate=True)
    Phi = scipy.linalg.expm(M_bal) * scale[:, None] / scale[None, :]
    return Phi[:n, :n].copy(), Phi[:n, n:].copy()


class AxleMap:
    """The exact map between the 14-state model and its 10-state antisymmetric equivalent.

    ``expand`` maps the axle currents ``(i_f, i_r)`` to the four valve currents
    ``(-i_f, i_f, -i_r, i_r)``; ``project`` maps a 14-state vector to the 10 states
    (``dP_f = (dP_fr - dP_fl) / 2``, rear alike); ``lift`` maps the 10 states back onto the
    antisymmetric subspace of the 14. Exact because the common mode is decoupled (``docs/model.md``).
    Works on single vectors and on batches (last axis).
    """

    def __init__(self) -> None:
        T = np.zeros((len(STATE_NAMES), len(AXLE_STATE_NAMES)))  # x14 = T x10 on the subspace
        for k, name in enumerate(VEHICLE_STATES):
            T[STATE_NAMES.index(name), k] = 1.0
        for axle in "fr":
            for kind in ("dP", "Xv"):
                col = AXLE_STATE_NAMES.index(f"{kind}_{axle}")
                T[STATE_NAMES.index(f"{kind}_{axle}l"), col] = -1.0
                T[STATE_NAMES.index(f"{kind}_{axle}r"), col] = 1.0
        S = np.zeros((len(INPUT_NAMES), len(AXLE_INPUT_NAMES)))  # u4 = S u2
        for col, axle in enumerate("fr"):
            S[INPUT_NAMES.index(f"i_{axle}l"), col] = -1.0
            S[INPUT_NAMES.index(f"i_{axle}r"), col] = 1.0
        self.lift_matrix: np.ndarray = T
        self.projection: np.ndarray = np.linalg.pinv(T)  # exact: (x_r - x_l) / 2 rows
        self.expansion: np.ndarray = S
        for m in (self.lift_matrix, self.projection, self.expansion):
            m.setflags(write=False)

    def project(self, x14: np.ndarray) -> np.ndarray:
        """The 10 antisymmetric states of 14-state vectors (last axis)."""
        return np.asarray(x14) @ self.projection.T

    def lift(self, x10: np.ndarray) -> np.ndarray:
        """The 14-state vectors of 10-state ones (on the antisymmetric subspace)."""
        return np.asarray(x10) @ self.lift_matrix.T

    def expand(self, u2: np.ndarray) -> np.ndarray:
        """The four valve currents of the axle currents ``(i_f, i_r)`` (last axis)."""
        return np.asarray(u2) @ self.expansion.T


#: The one axle map of the project.
AXLE_MAP = AxleMap()


@dataclass(frozen=True)
class VariantSigns:
    """The three sign switches of docs/model.md s.3."""

    s_in: int  # unsprung inertia term
    s_g: int  # rear unsprung gravity term
    s_a: int  # actuator moment on the axle


VARIANTS: dict[str, VariantSigns] = {
    "consistent": VariantSigns(s_in=-1, s_g=+1, s_a=-1),
    "published": VariantSigns(s_in=+1, s_g=-1, s_a=+1),
}


def check_speed(speed: Any) -> float:
    """Validate a forward speed in m/s and return it as a float."""
    try:
        v = float(speed)
    except (TypeError, ValueError):
        raise ValueError(f"speed must be a number in m/s, got {speed!r}") from None
    if not np.isfinite(v) or v < MIN_SPEED:
        raise ValueError(f"speed must be finite and at least {MIN_SPEED} m/s, got {speed!r}")
    return v


def check_variant(variant: Any) -> VariantSigns:
    """Return the sign switches of a named variant."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; valid variants: {', '.join(VARIANTS)}")
    return VARIANTS[variant]


def _assemble(
    speed: float,
    veh: VehicleParams,
    act: ActuatorParams | None,
    signs: VariantSigns,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """E, A0, B01, B02 of docs/model.md s.4 (the 6-state passive truck when ``act`` is None)."""
    n = 14 if act is not None else 6
    v, g = speed, veh.g
    m = veh.mass
    mu = veh.mu
    Y_bf, Y_br = -mu * veh.C_f, -mu * veh.C_r
    Y_pf, Y_pr = -mu * veh.l_f * veh.C_f / v, mu * veh.l_r * veh.C_r / v
    Y_d = mu * veh.C_f
    N_b = mu * (veh.l_r * veh.C_r - veh.l_f * veh.C_f)
    N_p = -mu * (veh.l_f**2 * veh.C_f + veh.l_r**2 * veh.C_r) / v
    N_d = mu * veh.l_f * veh.C_f
    ms_h = veh.m_s * veh.h

    E = np.zeros((n, n))
    A0 = np.zeros((n, n))
    B01 = np.zeros((n, 1))
    B02 = np.zeros((n, 4 if act is not None else 0))

    # lateral, yaw, sprung roll, front axle, rear axle, roll kinematics (0-based rows)
    E[0, 0], E[0, 3] = m * v, -ms_h
    E[1, 1], E[1, 3] = veh.I_zz, -veh.I_xz
    E[2, 0], E[2, 1], E[2, 3] = -ms_h * v, -veh.I_xz, veh.I_xx + veh.m_s * veh.h**2
    E[2, 4], E[2, 5] = -veh.b_f, -veh.b_r
    E[3, 0], E[3, 4] = -signs.s_in * veh.m_uf * v * (veh.r - veh.h_uf), veh.b_f
    E[4, 0], E[4, 5] = -signs.s_in * veh.m_ur * v * (veh.r - veh.h_ur), veh.b_r
    E[5, 2] = 1.0

    A0[0, 0], A0[0, 1] = Y_bf + Y_br, Y_pf + Y_pr - m * v
    A0[1, 0], A0[1, 1] = N_b, N_p
    A0[2, 1], A0[2, 2], A0[2, 3] = ms_h * v, ms_h * g - veh.k_f - veh.k_r, -(veh.b_f + veh.b_r)
    A0[2, 4], A0[2, 5] = veh.k_f, veh.k_r
    A0[3, 0], A0[3, 1] = veh.r * Y_bf, veh.r * Y_pf + signs.s_in * veh.m_uf * v * (veh.r - veh.h_uf)
    A0[3, 2], A0[3, 3] = veh.k_f, veh.b_f
    A0[3, 4] = veh.m_uf * g * veh.h_uf - veh.k_tf - veh.k_f
    A0[4, 0], A0[4, 1] = veh.r * Y_br, veh.r * Y_pr + signs.s_in * veh.m_ur * v * (veh.r - veh.h_ur)
    A0[4, 2], A0[4, 3] = veh.k_r, veh.b_r
    A0[4, 5] = signs.s_g * veh.m_ur * g * veh.h_ur - veh.k_tr - veh.k_r
    A0[5, 3] = 1.0

    B01[0, 0], B01[1, 0], B01[3, 0] = Y_d, N_d, veh.r * Y_d

    if act is not None:
        ESVHActuators(act).assemble(E, A0, B02, {name: k for k, name in enumerate(STATE_NAMES)},
                                    signs.s_a)  # fmt: skip
    return E, A0, B01, B02


class TruckModel:
    """The two-axle truck with four ESVH actuators, linearised: ``x' = A x + B1 w + B2 u``.

    :param speed: forward speed ``v`` (m/s), at least :data:`MIN_SPEED`.
    :param vehicle: vehicle parameters (default :class:`VehicleParams`, the single-unit truck).
    :param actuator: actuator parameters (default :class:`ActuatorParams`, the ``truck`` preset).
    :param variant: ``"consistent"`` (default) or ``"published"`` (docs/model.md s.3).

    Attributes: ``E, A0, B01, B02`` (docs/model.md s.4), ``A, B1, B2`` (continuous time), ``state_names``,
    ``input_names``, ``disturbance_names``, ``output_names``.

    >>> m = TruckModel(60 / 3.6)
    >>> m.A.shape, m.B1.shape, m.B2.shape
    ((14, 14), (14, 1), (14, 4))
    >>> round(float(m.dc_gain(["psi_dot"])[0]), 4)  # yaw-rate gain, 1/s per rad of steering
    4.5465
    """

    def __init__(
        self,
        speed: float,
        vehicle: VehicleParams | None = None,
        actuator: ActuatorParams | None = None,
        variant: str = "consistent",
    ) -> None:
        self._build(speed, vehicle, actuator, variant, with_actuators=True)

    @classmethod
    def passive(
        cls, speed: float, vehicle: VehicleParams | None = None, variant: str = "consistent"
    ) -> TruckModel:
        """The truck without actuators (6 states, no inputs: ``B2`` has zero columns)."""
        model = cls.__new__(cls)
        model._build(speed, vehicle, None, variant, with_actuators=False)
        return model

    def _build(
        self,
        speed: float,
        vehicle: VehicleParams | None,
        actuator: ActuatorParams | None,
        variant: str,
        with_actuators: bool,
    ) -> None:
        self.speed = check_speed(speed)
        signs = check_variant(variant)
        self.variant = variant
        self.vehicle = vehicle if vehicle is not None else VehicleParams()
        if not isinstance(self.vehicle, VehicleParams):
            raise ValueError(f"vehicle must be a VehicleParams, got {type(vehicle).__name__}")
        if with_actuators:
            self.actuator: ActuatorParams | None = (
                actuator if actuator is not None else ActuatorParams()
            )
            if not isinstance(self.actuator, ActuatorParams):
                raise ValueError(
                    f"actuator must be an ActuatorParams, got {type(actuator).__name__}"
                )
        else:
            self.actuator = None
        E, A0, B01, B02 = _assemble(self.speed, self.vehicle, self.actuator, signs)
        n = E.shape[0]
        state_names = STATE_NAMES[:n]
        input_names = INPUT_NAMES if with_actuators else ()
        self._set_system(E, A0, B01, B02, state_names, input_names)
        self._outputs = self._define_outputs()
        self.axle_map: AxleMap | None = AXLE_MAP if with_actuators else None

    def _set_system(
        self,
        E: np.ndarray,
        A0: np.ndarray,
        B01: np.ndarray,
        B02: np.ndarray,
        state_names: Sequence[str],
        input_names: Sequence[str],
    ) -> None:
        self.E, self.A0, self.B01, self.B02 = E, A0, B01, B02
        lu = scipy.linalg.lu_factor(E)
        self.A = scipy.linalg.lu_solve(lu, A0)
        self.B1 = scipy.linalg.lu_solve(lu, B01)
        self.B2 = scipy.linalg.lu_solve(lu, B02) if B02.shape[1] else np.zeros_like(B02)
        self.state_names: tuple[str, ...] = tuple(state_names)
        self.input_names: tuple[str, ...] = tuple(input_names)
        self.disturbance_names: tuple[str, ...] = DISTURBANCE_NAMES
        self._zoh_cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B2.shape[1]

    def _define_outputs(self) -> dict[str, tuple[np.ndarray, float, np.ndarray]]:
        """Each output as ``(C row, D1, D2 row)``: ``y = C x + D1 w + D2 u`` (docs/model.md s.5)."""
        n, nu = self.n_states, self.n_inputs
        veh = self.vehicle
        idx = {name: k for k, name in enumerate(self.state_names)}

        def row(coeffs: dict[str, float], d1: float = 0.0, d2: np.ndarray | None = None) -> Any:
            c = np.zeros(n)
            for name, value in coeffs.items():
                c[idx[name]] += value
            return c, d1, np.zeros(nu) if d2 is None else d2

        lift_f, lift_r = veh.liftoff_axle_roll  # R = k_t phi_u / (l_w F_z) = phi_u / lift-off roll
        out = {name: row({name: 1.0}) for name in self.state_names}
        out["R_f"] = row({"phi_uf": 1.0 / lift_f})
        out["R_r"] = row({"phi_ur": 1.0 / lift_r})
        # a_y = v (beta' + psi_dot), beta' from the first row of the state equation
        c_ay = self.speed * (self.A[0] + np.eye(n)[idx["psi_dot"]])
        out["a_y"] = (c_ay, self.speed * float(self.B1[0, 0]), self.speed * self.B2[0].copy())
        out["susp_roll_f"] = row({"phi": 1.0, "phi_uf": -1.0})
        out["susp_roll_r"] = row({"phi": 1.0, "phi_ur": -1.0})
        out["delta_f"] = row({}, d1=1.0)
        if self.actuator is not None:
            out.update(ESVHActuators(self.actuator).output_rows(row, nu))
        else:
            out["M_f"] = row({})
            out["M_r"] = row({})
        return out

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names accepted by :meth:`output_matrix`."""
        return tuple(self._outputs)

    def output_matrix(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(C, D1, D2)`` such that ``y = C x + D1 w + D2 u`` for the named outputs.

        :param names: output names, e.g. ``["R_f", "R_r", "a_y"]``; see :attr:`output_names`.
        :raises ValueError: on an unknown name, listing the valid ones.
        """
        if isinstance(names, str):
            names = [names]
        unknown = [name for name in names if name not in self._outputs]
        if unknown:
            raise ValueError(
                f"unknown output {', '.join(map(repr, unknown))}; valid outputs: "
                f"{', '.join(self._outputs)}"
            )
        rows = [self._outputs[name] for name in names]
        C = np.array([r[0] for r in rows]).reshape(len(rows), self.n_states)
        D1 = np.array([[r[1]] for r in rows]).reshape(len(rows), 1)
        D2 = np.array([r[2] for r in rows]).reshape(len(rows), self.n_inputs)
        return C, D1, D2

    def output_offset(self, names: Sequence[str], offset: np.ndarray) -> np.ndarray:
        """The constant of the named outputs in a contact mode whose state derivative carries
        ``offset`` (:meth:`bump_stop_contact`): zero but for ``a_y = v (beta' + psi_dot)``, whose
        ``beta'`` carries the offset's first entry (m/s^2).

        :param names: output names (:attr:`output_names`).
        :param offset: the contact mode's offset ``c`` (SI units).
        """
        self.output_matrix(names)  # raises on an unknown name
        d = np.zeros(len(names))
        for k, name in enumerate(names):
            if name == "a_y":
                d[k] = self.speed * offset[self.state_names.index("beta")]
        return d

    def discretize(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact zero-order-hold discretisation ``(Ad, Bd1, Bd2)`` at sample time ``dt`` (s).

        One matrix exponential of the augmented matrix ``[[A, B1, B2], [0, 0, 0]] dt``, cached
        per ``dt``. The augmented matrix is first balanced by an exact diagonal similarity (powers
        of two): pressures (~1e7 Pa) and spool travels (~1e-3 m) differ by ten orders of magnitude,
        and balancing takes the exponential's relative error from ~1e-11 to ~1e-14.
        """
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}") from None
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt must be positive and finite, got {dt!r}")
        if dt not in self._zoh_cache:
            nw = 1
            Ad, Bd = zoh(self.A, np.hstack([self.B1, self.B2]), dt)
            self._zoh_cache[dt] = (Ad, Bd[:, :nw].copy(), Bd[:, nw:].copy())
        return self._zoh_cache[dt]

    def bump_stop_contact(self, front: int, rear: int) -> tuple[TruckModel, np.ndarray]:
        """The truck with its axles pressed into the bump stops: ``x' = A x + B1 w + B2 u + c``.

        Past ``susp_roll_max`` an axle's stop adds its roll stiffness ``k_stop`` and damping
        ``b_stop`` between body and axle, with the spring relaxed at the limit: the moment on the
        body is ``-k_stop (s - sign s_max) - b_stop s'`` (``s = phi - phi_u``) and its reaction
        acts on the axle. The linear part is the model with ``k + k_stop``, ``b + b_stop``; the
        constant part is the offset ``c``.

        :param front: the front axle's contact, 0 (free), +1 (``s > s_max``) or -1.
        :param rear: the rear axle's, alike.
        :return: the contact model and its offset ``c`` (state derivative, SI units).
        """
        if front not in (-1, 0, 1) or rear not in (-1, 0, 1):
            raise ValueError(f"contact must be -1, 0 or +1 per axle, got {(front, rear)!r}")
        veh = self.vehicle
        changes: dict[str, float] = {}
        c0 = np.zeros(self.n_states)
        for axle, sign, row in (("f", front, 3), ("r", rear, 4)):
            if sign == 0:
                continue
            k_stop, b_stop = getattr(veh, f"k_stop_{axle}"), getattr(veh, f"b_stop_{axle}")
            changes[f"k_{axle}"] = getattr(veh, f"k_{axle}") + k_stop
            changes[f"b_{axle}"] = getattr(veh, f"b_{axle}") + b_stop
            c0[2] += k_stop * sign * veh.susp_roll_max  # on the body
            c0[row] -= k_stop * sign * veh.susp_roll_max  # its reaction on the axle
        if not changes:
            return self, np.zeros(self.n_states)
        contact = TruckModel.__new__(TruckModel)
        contact._build(self.speed, veh.replace(**changes), self.actuator, self.variant,
                       with_actuators=self.actuator is not None)  # fmt: skip
        offset = scipy.linalg.lu_solve(scipy.linalg.lu_factor(contact.E), c0)
        return contact, offset

    def hydraulic_system(
        self, held: Sequence[int] = (0, 0, 0, 0), offset: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(A_h, B_h)`` of ``x' = A_h x + B_h v``, ``v = [delta_f, i (4), q (4), 1]``: the truck
        with some relief valves open, and an extra inflow ``q`` (m^3/s) into each actuator.

        A relief valve holds its actuator's pressure at the setting while the valve and the
        piston would push it further: the pressure equation of an actuator ``j`` with
        ``held[j] != 0`` becomes ``dP_j' = 0`` (the excess flow leaves through the relief valve)
        and ``dP_j`` stays where it is, ``held[j] * P_s``; the body and the axle keep feeling it.
        The inflow ``q`` is what a flow law other than the linear one adds to the pressure
        equation's right-hand side (:func:`truckroll_env.actuators.orifice_flow_excess`); it does
        nothing to a held pressure. ``offset`` is a constant state derivative
        (:meth:`bump_stop_contact`'s), carried in the last column.

        :param held: per actuator (fl, fr, rl, rr): 0 (its relief valve shut), +1 or -1 (open,
            the pressure held at ``+P_s`` or ``-P_s``).
        :param offset: the contact mode's offset ``c`` (``x' = ... + c``); none by default.
        :raises ValueError: a model without actuators, or ``held`` not four of -1, 0, +1.
        """
        if self.actuator is None:
            raise ValueError("the passive truck has no actuators, so no relief valves")
        held = tuple(int(h) for h in held)
        if len(held) != len(PRESSURE_INDEX) or any(h not in (-1, 0, 1) for h in held):
            raise ValueError(f"held must be four of -1, 0, +1 (fl, fr, rl, rr), got {held!r}")
        n = self.n_states
        inflow = np.zeros((n, len(PRESSURE_INDEX)))
        inflow[PRESSURE_INDEX, np.arange(len(PRESSURE_INDEX))] = 1.0
        c0 = np.zeros(n) if offset is None else self.E @ np.asarray(offset, dtype=float)
        c0[PRESSURE_INDEX] = 0.0  # an offset moves no pressure directly (it acts on body and axles)
        E, A0 = self.E.copy(), self.A0.copy()
        B = np.hstack([self.B01, self.B02, inflow, c0[:, None]])
        for j, h in enumerate(held):
            if h:
                p = PRESSURE_INDEX[j]
                E[p, :], A0[p, :], B[p, :] = 0.0, 0.0, 0.0
                E[p, p] = 1.0
        lu = scipy.linalg.lu_factor(E)
        return scipy.linalg.lu_solve(lu, A0), scipy.linalg.lu_solve(lu, B)

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of ``A`` (1/s), sorted by decreasing real part."""
        lam = np.linalg.eigvals(self.A)
        return lam[np.argsort(-lam.real, kind="stable")]

    def dc_gain(self, names: Sequence[str]) -> np.ndarray:
        """Steady-state output per rad of steering, with zero current (``u = 0``)."""
        C, D1, _ = self.output_matrix(names)
        x_ss = -np.linalg.solve(self.A, self.B1)
        return (C @ x_ss + D1)[:, 0]

    def roll_gradient(self) -> float:
        """Steady-state sprung roll per lateral acceleration, rad per (m/s^2), zero current."""
        phi, a_y = self.dc_gain(["phi", "a_y"])
        return float(phi / a_y)

    def liftoff_acceleration(self) -> tuple[float, str]:
        """Steady lateral acceleration (m/s^2) at which the first axle reaches ``|R| = 1``.

        :return: the acceleration and the axle that lifts first (``"front"`` or ``"rear"``).
        """
        R_f, R_r, a_y = np.abs(self.dc_gain(["R_f", "R_r", "a_y"]))
        axle = "front" if R_f >= R_r else "rear"
        return float(a_y / max(R_f, R_r)), axle

    def antisymmetric(self) -> TruckModel:
        """The equivalent 10-state model with one actuator per axle (docs/model.md s.6, law 5).

        States ``beta, psi_dot, phi, phi_dot, phi_uf, phi_ur, dP_f, Xv_f, dP_r, Xv_r`` with
        ``dP_f = (dP_fr - dP_fl) / 2`` (rear alike); inputs ``i_f, i_r`` with ``i_fl = -i_f``,
        ``i_fr = i_f``. Exact for antisymmetric currents, because the common mode is decoupled.
        """
        if self.actuator is None or self.n_states != 14:
            raise ValueError("antisymmetric() needs the 14-state model with actuators")
        T, P, S = AXLE_MAP.lift_matrix, AXLE_MAP.projection, AXLE_MAP.expansion
        reduced = TruckModel.__new__(TruckModel)
        reduced.speed, reduced.variant = self.speed, self.variant
        reduced.vehicle, reduced.actuator = self.vehicle, self.actuator
        reduced._set_system(
            P @ self.E @ T,
            P @ self.A0 @ T,
            P @ self.B01,
            P @ self.B02 @ S,
            AXLE_STATE_NAMES,
            AXLE_INPUT_NAMES,
        )
        reduced.axle_map = AXLE_MAP
        reduced._outputs = {
            name: (c @ T, d1, d2 @ S)
            for name, (c, d1, d2) in self._outputs.items()
            if name not in ESVHActuators.state_names
        }
        n10 = len(AXLE_STATE_NAMES)
        for k, name in enumerate(AXLE_STATE_NAMES):
            reduced._outputs[name] = (np.eye(n10)[k], 0.0, np.zeros(len(AXLE_INPUT_NAMES)))
        return reduced

    def __repr__(self) -> str:
        return (
            f"TruckModel(speed={self.speed:.4g} m/s, variant={self.variant!r}, "
            f"states={self.n_states}, inputs={self.n_inputs})"
        )


def static_roll_stiffness(vehicle: VehicleParams) -> np.ndarray:
    """The roll stiffness matrix (N m/rad) of ``(phi, phi_uf, phi_ur)`` standing still, gravity in.

    The truck is statically roll-stable (it stands up on its suspension and tyres) exactly when
    this matrix is positive definite; the linear model's stability (docs/model.md s.6, law 4) needs it.
    """
    v = vehicle
    g = v.g
    return np.array(
        [
            [v.k_f + v.k_r - v.m_s * g * v.h, -v.k_f, -v.k_r],
            [-v.k_f, v.k_tf + v.k_f - v.m_uf * g * v.h_uf, 0.0],
            [-v.k_r, 0.0, v.k_tr + v.k_r - v.m_ur * g * v.h_ur],
        ]
    )


def is_statically_roll_stable(vehicle: VehicleParams) -> bool:
    """True when :func:`static_roll_stiffness` is positive definite."""
    return bool(np.all(np.linalg.eigvalsh(static_roll_stiffness(vehicle)) > 0))


def simulate(
    model: TruckModel,
    dt: float,
    steering: np.ndarray,
    currents: np.ndarray | None = None,
    x0: np.ndarray | None = None,
) -> np.ndarray:
    """Exact zero-order-hold simulation of the linear model (no physical limits).

    :param model: the model to simulate.
    :param dt: sample time (s).
    :param steering: front-wheel angle ``delta_f`` (rad) held over each of the N steps, shape (N,).
    :param currents: valve currents (A), shape (N, n_inputs); zero if omitted.
    :param x0: initial state, zero if omitted.
    :return: the states at the N + 1 sample instants, shape (N + 1, n_states).
    """
    Ad, Bd1, Bd2 = model.discretize(dt)
    w = np.asarray(steering, dtype=float).reshape(-1)
    u = np.zeros((w.size, model.n_inputs)) if currents is None else np.asarray(currents, float)
    if u.shape != (w.size, model.n_inputs):
        raise ValueError(f"currents must have shape {(w.size, model.n_inputs)}, got {u.shape}")
    x = np.zeros((w.size + 1, model.n_states))
    if x0 is not None:
        x[0] = x0
    for k in range(w.size):
        x[k + 1] = Ad @ x[k] + Bd1[:, 0] * w[k] + Bd2 @ u[k]
    return x


def _mode_table(model: TruckModel) -> list[str]:
    lines = []
    for lam in model.eigenvalues():
        if lam.imag < 0:
            continue
        wn = abs(lam)
        zeta = -lam.real / wn if wn > 0 else float("nan")
        kind = f"{wn / (2 * np.pi):7.3f} Hz  zeta {zeta:6.3f}" if lam.imag > 0 else "real"
        lines.append(f"    {lam.real:12.4f} {lam.imag:+12.4f}j   {kind}")
    return lines


def summary(speed: float, vehicle: VehicleParams | None = None) -> str:
    """A text summary of both variants at ``speed`` (m/s): modes, steady gains, lift-off."""
    lines = [
        f"TruckRoll model at {ms_to_kmh(speed):.1f} km/h ({speed:.3f} m/s), zero valve current"
    ]
    for variant in VARIANTS:
        passive = TruckModel.passive(speed, vehicle=vehicle, variant=variant)
        model = TruckModel(speed, vehicle=vehicle, variant=variant)
        lines.append("")
        lines.append(f"variant {variant!r}, the passive truck (no actuators): "
                     f"{passive.n_states} states")
        lines.append("  eigenvalues (1/s), upper half plane and real (the roll mode is the pair):")
        lines.extend(_mode_table(passive))
        lines.append("")
        lines.append(f"variant {variant!r}, with the four actuators: {model.n_states} states")
        lines.append("  eigenvalues (1/s), upper half plane and real:")
        lines.extend(_mode_table(model))
        lines.append(f"  largest real part: {model.eigenvalues()[0].real:+.4f} 1/s")
        names = ["psi_dot", "a_y", "phi", "R_f", "R_r", "F_fl", "F_rl"]
        gains = model.dc_gain(names) * DEG  # per degree of steering
        units = ["rad/s", "m/s^2", "rad", "-", "-", "N", "N"]
        lines.append("  steady-state gains per degree of front-wheel steering:")
        for name, gain, unit in zip(names, gains, units, strict=True):
            lines.append(f"    {name:8s} {gain:+12.5g} {unit}")
        a_lift, axle = model.liftoff_acceleration()
        lines.append(
            f"  roll gradient: {model.roll_gradient() * model.vehicle.g / DEG:.3f} deg/g; "
            f"{axle} axle lifts first at a steady {a_lift:.3f} m/s^2 "
            f"({a_lift / model.vehicle.g:.3f} g)"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m truckroll_env.model", description="Summarise the linear truck model."
    )
    parser.add_argument("--speed-kmh", type=float, default=60.0, help="forward speed (km/h)")
    args = parser.parse_args(argv)
    try:
        speed = check_speed(kmh_to_ms(args.speed_kmh))
    except ValueError as exc:
        parser.error(f"--speed-kmh: {exc}")
    print(summary(speed))


if __name__ == "__main__":
    main()
