"""Physical parameters of the truck and its ESVH actuators, in SI units.

Every field carries its unit and its source (or the word "assumed") in its dataclass metadata,
which :func:`describe` prints. The equations that use them live in :mod:`truckroll_env.model`;
the whole set is tabulated with its sources in ``docs/model.md``, s.7.

Parameters are frozen and validated at construction: a non-finite value, or a zero or negative
value of a quantity that must be positive (mass, inertia, stiffness, area, volume, bulk modulus,
time constant, pressure, length), raises :class:`ValueError` naming the field and the value.
Nothing is clamped. ``params.replace(field=value)`` returns a validated copy.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, TypeVar

GRAVITY = 9.81  # m/s^2, standard value used throughout (docs/model.md)

_SPEC = "docs/model.md s.7 (model of Vu Van Dinh et al., 2026)"
_SUT = f"{_SPEC}, single-unit truck of Gaspar, Szaszi & Bokor (recalled, corroborated)"
_TRUCK_ACT = f"{_SPEC}, 'truck' preset: assumed sizing for this truck"
_AH = f"{_SPEC}, 'alleyne_hedrick' preset (literature servo-valve constants)"

# Sign rules a field can carry: "positive" (> 0), "nonnegative" (>= 0), "any" (finite).
_P = "positive"
_NN = "nonnegative"
_ANY = "any"


def _param(default: float, unit: str, source: str, rule: str = _P) -> Any:
    return field(default=default, metadata={"unit": unit, "source": source, "rule": rule})


T = TypeVar("T", bound="_Params")


class _Params:
    """Validation, ``replace`` and a readable summary shared by the parameter dataclasses."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            _check_value(type(self).__name__, f.name, getattr(self, f.name), f.metadata["rule"])
        self._check_consistency()

    def _check_consistency(self) -> None:
        """Cross-field checks; overridden where a class has any."""

    def replace(self: T, **changes: float) -> T:
        """Return a validated copy with the given fields replaced.

        :param changes: field names and new values, in the field's SI unit.
        :raises ValueError: on an unknown field or an invalid value.
        """
        names = {f.name for f in dataclasses.fields(self)}  # type: ignore[arg-type]
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ValueError(
                f"{type(self).__name__} has no field {', '.join(unknown)}; "
                f"valid fields: {', '.join(sorted(names))}"
            )
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    def as_dict(self) -> dict[str, float]:
        """The fields and their values (SI units)."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]


def _check_value(owner: str, name: str, value: Any, rule: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{owner}.{name} must be a real number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{owner}.{name} must be finite, got {value!r}")
    if rule == _P and value <= 0:
        raise ValueError(f"{owner}.{name} must be positive, got {value!r}")
    if rule == _NN and value < 0:
        raise ValueError(f"{owner}.{name} must be non-negative, got {value!r}")


@dataclass(frozen=True)
class VehicleParams(_Params):
    """The two-axle yaw-roll truck. Default: the ``single_unit_truck`` preset.

    Heights: ``h`` is the sprung CG above the roll axis, ``r`` the roll axis above the ground,
    ``h_uf``/``h_ur`` the axle CGs above the ground. Roll stiffnesses ``k_f``/``k_r`` include the
    passive anti-roll bars.
    """

    m_s: float = _param(12487.0, "kg", _SUT)
    m_uf: float = _param(706.0, "kg", _SUT)
    m_ur: float = _param(1000.0, "kg", _SUT)
    h: float = _param(1.15, "m", _SUT)
    h_uf: float = _param(0.53, "m", _SUT)
    h_ur: float = _param(0.53, "m", _SUT)
    r: float = _param(0.83, "m", _SUT)
    I_xx: float = _param(24201.0, "kg m^2", _SUT)
    I_xz: float = _param(4200.0, "kg m^2", _SUT, _ANY)
    I_zz: float = _param(34917.0, "kg m^2", _SUT)
    l_f: float = _param(1.95, "m", _SUT)
    l_r: float = _param(1.54, "m", _SUT)
    l_w: float = _param(0.93, "m (half track)", _SUT)
    C_f: float = _param(582e3, "N/rad", _SUT)
    C_r: float = _param(783e3, "N/rad", _SUT)
    mu: float = _param(1.0, "-", _SUT)
    k_f: float = _param(380e3, "N m/rad", _SUT)
    k_r: float = _param(684e3, "N m/rad", _SUT)
    b_f: float = _param(100e3, "N m s/rad", _SUT)
    b_r: float = _param(100e3, "N m s/rad", _SUT)
    k_tf: float = _param(2060e3, "N m/rad", _SUT)
    k_tr: float = _param(3337e3, "N m/rad", _SUT)
    g: float = _param(GRAVITY, "m/s^2", "standard gravity")
    susp_roll_max: float = _param(
        6.0 * math.pi / 180.0, "rad", "assumed bump-stop limit of |phi - phi_u| per axle"
    )
    # the bump stops, met past susp_roll_max: a stiff roll spring (and an optional damper) between
    # body and axle. Assumed: 2e7 N m/rad, the order of the hydraulic bar, lets the actuators at
    # the relief pressure (63 kN m per axle) press 0.18 deg into the stop. No damping by default:
    # a damper engaging at contact would step the force by b_stop times the approach rate, where
    # the spring's force rises from zero
    k_stop_f: float = _param(2e7, "N m/rad", "assumed bump-stop roll stiffness, front", _NN)
    k_stop_r: float = _param(2e7, "N m/rad", "assumed bump-stop roll stiffness, rear", _NN)
    b_stop_f: float = _param(0.0, "N m s/rad", "assumed bump-stop damping, front", _NN)
    b_stop_r: float = _param(0.0, "N m s/rad", "assumed bump-stop damping, rear", _NN)

    @classmethod
    def single_unit_truck(cls) -> VehicleParams:
        """The two-axle single-unit truck (the default)."""
        return cls()

    @property
    def mass(self) -> float:
        """Total mass ``m_s + m_uf + m_ur`` (kg)."""
        return self.m_s + self.m_uf + self.m_ur

    @property
    def wheelbase(self) -> float:
        """``L = l_f + l_r`` (m)."""
        return self.l_f + self.l_r

    @property
    def static_axle_loads(self) -> tuple[float, float]:
        """Static vertical axle loads ``(F_zf, F_zr)`` (N), docs/model.md s.5."""
        L = self.wheelbase
        return (
            self.g * (self.m_s * self.l_r / L + self.m_uf),
            self.g * (self.m_s * self.l_f / L + self.m_ur),
        )

    @property
    def liftoff_axle_roll(self) -> tuple[float, float]:
        """Axle roll at wheel lift-off, ``l_w F_z / k_t`` per axle ``(front, rear)`` (rad)."""
        F_zf, F_zr = self.static_axle_loads
        return self.l_w * F_zf / self.k_tf, self.l_w * F_zr / self.k_tr

    @property
    def understeer_gradient(self) -> float:
        """Bicycle-model ``K = m (l_r C_r - l_f C_f) / (L^2 mu C_f C_r)`` (s^2/m^2), docs/model.md s.6."""
        return (
            self.mass
            * (self.l_r * self.C_r - self.l_f * self.C_f)
            / (self.wheelbase**2 * self.mu * self.C_f * self.C_r)
        )


@dataclass(frozen=True)
class ActuatorParams(_Params):
    """One ESVH actuator (all four are alike). Default: the ``truck`` preset.

    ``K_p`` is the valve's flow-pressure coefficient, ``C_tp`` the cylinder leakage; only their sum
    enters the pressure dynamics, and at least one must be positive (leakage is what bleeds the
    pressure at DC). ``P_s`` is the supply (relief) pressure, ``i_max`` the largest valve current.
    """

    A_p: float = _param(3.0e-3, "m^2", _TRUCK_ACT)
    V_t: float = _param(9.0e-4, "m^3", _TRUCK_ACT)
    beta_e: float = _param(1.0e9, "Pa", _TRUCK_ACT)
    K_p: float = _param(0.8e-12, "m^5/(N s)", _TRUCK_ACT, _NN)
    C_tp: float = _param(0.2e-12, "m^5/(N s)", _TRUCK_ACT, _NN)
    K_x: float = _param(0.6, "m^2/s", _TRUCK_ACT)
    tau: float = _param(0.02, "s", _TRUCK_ACT)
    K_v: float = _param(0.05, "m/A", "assumed")
    i_max: float = _param(0.020, "A", "assumed")
    l_act: float = _param(0.5, "m", "assumed")
    P_s: float = _param(21e6, "Pa", _TRUCK_ACT)

    def _check_consistency(self) -> None:
        if self.K_p + self.C_tp <= 0:
            raise ValueError(
                f"ActuatorParams.K_p + C_tp must be positive (a leak-free valve has no DC "
                f"equilibrium), got K_p={self.K_p!r}, C_tp={self.C_tp!r}"
            )

    @classmethod
    def truck(cls) -> ActuatorParams:
        """The ``truck`` preset (the default): about 63 kN per actuator at ``P_s``."""
        return cls()

    @classmethod
    def alleyne_hedrick(cls) -> ActuatorParams:
        """The literature preset, sized for a car (about 3.5 kN per actuator).

        docs/model.md s.7 gives ``V_t/(4 beta_e) = 2.215e-14 m^5/N`` and ``K_p + C_tp = 2.215e-14``;
        ``beta_e = 1 GPa`` and putting the whole sum into ``C_tp`` are assumed splits that leave
        the model unchanged.
        """
        beta_e = 1.0e9
        return cls(
            A_p=3.35e-4,
            V_t=4.0 * beta_e * 2.215e-14,
            beta_e=beta_e,
            K_p=0.0,
            C_tp=2.215e-14,
            K_x=0.110,
            tau=1.0 / 30.0,
            P_s=10.34e6,
        )

    @property
    def compliance(self) -> float:
        """``c = V_t / (4 beta_e)`` (m^5/N), the pressure-rise compliance."""
        return self.V_t / (4.0 * self.beta_e)

    @property
    def leakage(self) -> float:
        """``K_p + C_tp`` (m^5/(N s))."""
        return self.K_p + self.C_tp

    @property
    def max_force(self) -> float:
        """``A_p P_s`` (N), the force at the relief pressure."""
        return self.A_p * self.P_s


def describe(params: _Params | None = None) -> str:
    """A table of a parameter set: name, value, unit, source.

    :param params: a :class:`VehicleParams` or :class:`ActuatorParams`; ``None`` (the default):
        both default sets, the truck and its actuators, one table after the other.

    >>> print(describe().splitlines()[1])
    m_s             12487  kg             docs/model.md s.7 (model of Vu Van Dinh et al., 2026), single-unit truck of Gaspar, Szaszi & Bokor (recalled, corroborated)
    """
    if params is None:
        return "\n\n".join(describe(p) for p in (VehicleParams(), ActuatorParams()))
    if not isinstance(params, _Params):
        raise ValueError(f"params must be a VehicleParams or an ActuatorParams, got {params!r}")
    rows = [
        f"{f.name:8s} {getattr(params, f.name):>12.6g}  {f.metadata['unit']:14s} "
        f"{f.metadata['source']}"
        for f in dataclasses.fields(params)  # type: ignore[arg-type]
    ]
    return "\n".join([type(params).__name__, *rows])
