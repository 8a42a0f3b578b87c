"""Analyses of the tandem-axle truck: modes, road frequency responses, anti-roll bar study.

All inputs and outputs are SI (rad/s, m/s, m, rad); :mod:`truckroll_env.ride.__main__` converts
to Hz, km/h and degrees at the command line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from truckroll_env.ride.model import DOFS, RideModel, assemble
from truckroll_env.ride.params import AXLES, TandemTruckParams
from truckroll_env.units import kmh_to_ms

__all__ = [
    "SEED_TABLE2",
    "FRF_OUTPUTS",
    "Mode",
    "undamped_modes",
    "state_modes",
    "lowest_sway_frequency",
    "road_input_vector",
    "road_frf",
    "SteadyTurn",
    "steady_turn",
    "yaw_rate_gain",
    "bicycle_yaw_rate_gain",
    "roll_gradient",
    "ArbResult",
    "arb_study",
]

SEED_TABLE2: tuple[float, ...] = (
    5.584,
    5.651,
    10.572,
    14.774,
    23.136,
    53.516,
    93.88,
    101.00,
    101.50,
    101.53,
    110.43,
    116.36,
    292.85,
    298.27,
)
"""The seed's Table 2: 14 undamped natural frequencies (rad/s), ascending."""

FRF_OUTPUTS: tuple[str, ...] = (
    "z_s",
    "theta",
    "phi",
    "y_s",
    "psi",
    "z_1",
    "y_1",
    "phi_1",
    "z_2",
    "y_2",
    "phi_2",
    "z_3",
    "y_3",
    "phi_3",
)
"""DOFs plotted by the ``frf`` verb, in the seed's figure order (Figs. 3-16)."""

_SWAY = ("phi", "y_s")


@dataclass(frozen=True)
class Mode:
    """One mode.

    :param omega: natural frequency (rad/s): undamped, or ``|lambda|`` of a state eigenvalue.
    :param zeta: damping ratio (0 for undamped modes; 1 for real first-order eigenvalues).
    :param energy: kinetic-energy fraction of each DOF (sums to 1), ordered as :data:`DOFS`.
    :param oscillatory: ``False`` for real (first-order) state eigenvalues.
    """

    omega: float
    zeta: float
    energy: tuple[float, ...]
    oscillatory: bool = True

    @property
    def hz(self) -> float:
        """Natural frequency (Hz)."""
        return self.omega / (2 * np.pi)

    def dominant(self, threshold: float = 0.15, most: int = 3) -> list[tuple[str, float]]:
        """DOFs holding at least ``threshold`` of the modal kinetic energy (at least one).

        :param threshold: energy fraction, 0..1.
        :param most: at most this many DOFs.
        """
        order = np.argsort(self.energy)[::-1]
        out = [(DOFS[j], self.energy[j]) for j in order[:most] if self.energy[j] >= threshold]
        return out or [(DOFS[order[0]], self.energy[order[0]])]

    def fraction(self, dofs: tuple[str, ...]) -> float:
        """Energy fraction held by the given DOFs."""
        return float(sum(self.energy[DOFS.index(d)] for d in dofs))


def _energy(model: RideModel, shape: NDArray[np.complex128]) -> tuple[float, ...]:
    e = np.abs(shape) ** 2 * np.diag(model.M)
    total = e.sum()
    if not total > 0:  # no motion of the DOFs at all (a mode of states added to the model)
        return tuple(0.0 for _ in e)
    return tuple(float(v) for v in e / total)


def undamped_modes(model: RideModel) -> list[Mode]:
    """The 14 undamped modes of a standing-form model, ascending (``K phi = w^2 M phi``).

    :param model: a standing-form model (symmetric ``K``).
    :raises ValueError: for the rolling form (no stiffness in lateral position and heading).
    """
    if model.form != "standing":
        raise ValueError(
            f"undamped_modes needs the standing form, got form={model.form!r}; "
            f"use state_modes for the rolling form"
        )
    w2, V = sla.eigh(model.K, model.M)
    return [
        Mode(float(np.sqrt(max(w2[j], 0.0))), 0.0, _energy(model, V[:, j])) for j in range(len(w2))
    ]


def state_modes(model: RideModel, A: NDArray[np.float64] | None = None) -> list[Mode]:
    """First-order (damped) modes of the state matrix, one per complex pair, by ``|lambda|``.

    :param model: either form.
    :param A: a state matrix whose first states are the model's ``[q, v]`` and which may have
        more (a plant with actuator states, :mod:`truckroll_env.tandem`); default: the model's.
        The energy fractions are those of the 14 DOFs in each eigenvector.
    """
    A = model.state_matrices()["A"] if A is None else np.asarray(A, float)
    lam, V = np.linalg.eig(A)
    # rigid-body zeros (lateral position and heading of the rolling form) come out of eig as
    # round-off-sized, possibly complex, values: treat them as real zeros
    tiny = 1e-6 * float(np.abs(lam).max())
    out = []
    for j in np.argsort(np.abs(lam)):
        lj = lam[j]
        mag = float(abs(lj))
        if mag < tiny:
            if lj.imag < 0:
                continue
            out.append(Mode(0.0, 1.0, _energy(model, V[: model.n, j]), False))
            continue
        if lj.imag < -1e-9 * mag:
            continue  # keep one of each conjugate pair
        osc = bool(lj.imag > 1e-9 * mag)
        zeta = float(-lj.real / mag) if mag > 0 else 1.0
        out.append(Mode(mag, zeta if osc else 1.0, _energy(model, V[: model.n, j]), osc))
    return out


def lowest_sway_frequency(model: RideModel) -> float:
    """Lowest natural frequency (rad/s) of a mode dominated by body roll and lurch.

    Standing form: undamped modes; rolling form: oscillatory state modes (``|lambda|``). A mode
    is a sway mode when body roll and lurch hold the largest share of its kinetic energy among
    the body's DOFs and at least half of it overall.

    :param model: either form.
    """
    modes = undamped_modes(model) if model.form == "standing" else state_modes(model)
    for m in modes:
        if m.oscillatory and m.fraction(_SWAY) >= 0.5:
            return m.omega
    raise ValueError("no sway mode found")


def road_input_vector(
    params: TandemTruckParams, omega: NDArray[np.float64], speed: float, phase: str
) -> NDArray[np.complex128]:
    """Complex amplitudes of the six wheel paths for a unit sinusoidal road under the front axle.

    Left and right in phase (``"in"``) or in anti-phase (``"anti"``, right = -left); axle ``i``
    sees the front input delayed by ``x_i / U``.

    :param params: truck parameters.
    :param omega: angular frequencies (rad/s).
    :param speed: forward speed (m/s), positive.
    :param phase: ``"in"`` or ``"anti"``.
    :returns: array (len(omega), 6).
    :raises ValueError: on a non-positive speed or an unknown phase.
    """
    if not np.isfinite(speed) or speed <= 0:
        raise ValueError(f"speed must be positive (m/s), got {speed!r}")
    if phase not in ("in", "anti"):
        raise ValueError(f"phase must be 'in' or 'anti', got {phase!r}")
    side = 1.0 if phase == "in" else -1.0
    w = np.atleast_1d(np.asarray(omega, float))
    cols = []
    for i in AXLES:
        d = np.exp(-1j * w * params.axle_x(i) / speed)
        cols += [d, side * d]
    return np.stack(cols, axis=1)


def road_frf(
    model: RideModel, omega: NDArray[np.float64], phase: str, speed: float | None = None
) -> NDArray[np.complex128]:
    """Response of all 14 DOFs to a unit sinusoidal road (m/m or rad/m), with wheelbase delay.

    :param model: either form.
    :param omega: angular frequencies (rad/s), positive.
    :param phase: ``"in"`` or ``"anti"`` (left/right).
    :param speed: speed for the wheelbase delay (m/s); default: the rolling model's speed.
    :returns: array (len(omega), 14).
    """
    U = speed if speed is not None else model.speed
    if U is None:
        raise ValueError("speed is required for the wheelbase delay of a standing-form model")
    H = model.receptance(omega)
    w = road_input_vector(model.params, omega, U, phase)
    return np.einsum("fij,fj->fi", H, w)


@dataclass(frozen=True)
class SteadyTurn:
    """Steady cornering of the rolling form under a constant front steer angle.

    In the ground-fixed coordinates ``q(t) = a + b t + c t^2/2`` with ``b = r e_rot + v e_lat``
    (rigid yaw rate and lateral velocity) and ``c = U r e_lat`` (centripetal acceleration).

    :param a: constant part of ``q`` (deflections, roll angles), gauge ``y_s = psi = 0``.
    :param r: yaw rate (rad/s).
    :param v: lateral velocity of the sprung CG at zero heading (m/s).
    :param a_y: lateral acceleration ``U r`` (m/s^2).
    """

    a: NDArray[np.float64]
    r: float
    v: float
    a_y: float


def steady_turn(model: RideModel, delta: float = 1.0) -> SteadyTurn:
    """Exact steady-state turn of a rolling-form model (the zero-frequency limit).

    Substituting ``q = a + b t + c t^2/2`` into the equations of motion leaves
    ``K a + r (C e_rot + U M e_lat) + v C e_lat = B_delta delta`` (the ``t`` and ``t^2`` terms
    vanish identically), solved with the gauge ``a[y_s] = a[psi] = 0``.

    :param model: rolling form.
    :param delta: front steer angle (rad).
    """
    if model.form != "rolling" or model.speed is None:
        raise ValueError(f"steady_turn needs the rolling form, got form={model.form!r}")
    U = model.speed
    e_lat = model.rigid_motion((0.0, 1.0, 0.0), (0.0, 0.0, 0.0))
    e_rot = model.rigid_motion((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    n = model.n
    A = np.zeros((n + 2, n + 2))
    A[:n, :n] = model.K
    A[:n, n] = model.C @ e_rot + U * model.M @ e_lat
    A[:n, n + 1] = model.C @ e_lat
    A[n, DOFS.index("y_s")] = 1.0
    A[n + 1, DOFS.index("psi")] = 1.0
    rhs = np.concatenate([model.B_delta[:, 0] * delta, [0.0, 0.0]])
    sol = np.linalg.solve(A, rhs)
    r = float(sol[n])
    return SteadyTurn(sol[:n], r, float(sol[n + 1]), U * r)


def yaw_rate_gain(model: RideModel) -> float:
    """Steady-state (zero-frequency) yaw-rate gain ``r / delta_f`` (1/s), rolling form.

    :param model: rolling form.
    """
    return steady_turn(model, 1.0).r


def bicycle_yaw_rate_gain(params: TandemTruckParams, speed: float) -> float:
    """Steady-state yaw-rate gain (1/s) of the multi-axle bicycle model with front steer.

    Total mass and its mass centre (sprung plus unsprung), axle cornering stiffnesses
    ``C_i`` (sum of the tyres): ``sum F_i = m U r``, ``sum x_i F_i = 0``,
    ``F_i = -C_i ((v + x_i r)/U - delta_i)``.

    :param params: truck parameters.
    :param speed: forward speed (m/s), positive.
    """
    if not np.isfinite(speed) or speed <= 0:
        raise ValueError(f"speed must be positive (m/s), got {speed!r}")
    m = params.total_mass
    x_G = (
        -(params.m_s * params.x_cg + sum(params.unsprung_mass(i) * params.axle_x(i) for i in AXLES))
        / m
    )
    x = np.array([-params.axle_x(i) - x_G for i in AXLES])  # forward of the mass centre
    Ca = np.array([params.axle_cornering_stiffness(i) for i in AXLES])
    steer = np.array([1.0, 0.0, 0.0])
    U = speed
    # unknowns (v, r): force and moment balance
    A = np.array([[Ca.sum() / U, (Ca @ x) / U + m * U], [(Ca @ x) / U, (Ca @ x**2) / U]])
    b = np.array([Ca @ steer, (Ca * x) @ steer])
    _, r = np.linalg.solve(A, b)
    return float(r)


def roll_gradient(model: RideModel) -> float:
    """Body roll per unit lateral acceleration (rad per m/s^2; positive = rolls outward).

    Rolling form: steady cornering (:func:`steady_turn`), ``phi / (U r)``. Standing form:
    static solution under D'Alembert lateral loads ``-m_j a_y`` on every body, reacted by the
    lateral tyre springs.

    :param model: either form.
    """
    iphi = DOFS.index("phi")
    if model.form == "rolling":
        st = steady_turn(model, 1.0)
        return float(st.a[iphi] / st.a_y)
    F = np.zeros(model.n)
    for b in model.bodies.values():
        F -= b.mass * b.T[1]
    return float(np.linalg.solve(model.K, F)[iphi])


@dataclass(frozen=True)
class ArbResult:
    """With/without anti-roll bar comparison.

    :param speed: forward speed of the rolling form (m/s).
    :param omega_standing: undamped natural frequencies, with and without bars (rad/s).
    :param sway_standing: lowest sway frequency, standing form, with/without (rad/s).
    :param sway_rolling: lowest sway ``|lambda|``, rolling form, with/without (rad/s).
    :param sway_zeta_rolling: its damping ratio with/without.
    :param roll_gradient_rolling: rad/(m/s^2), with/without, steady cornering.
    :param roll_gradient_standing: rad/(m/s^2), with/without, static lateral load.
    """

    speed: float
    omega_standing: tuple[NDArray[np.float64], NDArray[np.float64]]
    sway_standing: tuple[float, float]
    sway_rolling: tuple[float, float]
    sway_zeta_rolling: tuple[float, float]
    roll_gradient_rolling: tuple[float, float]
    roll_gradient_standing: tuple[float, float]


def arb_study(params: TandemTruckParams | None = None, speed: float = kmh_to_ms(80.0)) -> ArbResult:
    """Natural frequencies, sway mode and roll gradient with and without the anti-roll bars.

    :param params: truck parameters (the bars are set to zero for "without").
    :param speed: forward speed of the rolling form (m/s).
    """
    p = params if params is not None else TandemTruckParams()
    sets = (p, p.without_bars())
    st = [assemble(q) for q in sets]
    ro = [assemble(q, "rolling", speed) for q in sets]
    sway_modes = []
    for m in ro:
        w = lowest_sway_frequency(m)
        sway_modes.append(next(md for md in state_modes(m) if md.omega == w))
    return ArbResult(
        speed=speed,
        omega_standing=tuple(np.array([md.omega for md in undamped_modes(m)]) for m in st),
        sway_standing=tuple(lowest_sway_frequency(m) for m in st),
        sway_rolling=tuple(md.omega for md in sway_modes),
        sway_zeta_rolling=tuple(md.zeta for md in sway_modes),
        roll_gradient_rolling=tuple(roll_gradient(m) for m in ro),
        roll_gradient_standing=tuple(roll_gradient(m) for m in st),
    )
