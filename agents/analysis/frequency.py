"""Frequency responses from the steering angle to the actuators and the vehicle (seed Fig. 4-5).

For each speed and each loop case the model is put into a :func:`control.ss` system with named
inputs, outputs and states, and its response is computed by :func:`control.frequency_response`:

* ``"open"``: zero valve current (valves closed). The current outputs ``i_j`` are then zero
  identically; the actuators act as a stiff, leaking hydraulic anti-roll bar.
* ``"lqr"``: the state-feedback LQR of :mod:`agents.controllers.lqr` at the speed, ``u = -K_phys x``.
* ``"lqr_ff"``: the LQR with steering feedforward, ``u = -K_phys x - K_d0 delta_f - K_d1 delta_f'``.

Every system has two inputs, ``delta_f`` (rad) and ``delta_f_rate`` (rad/s), so that the three
cases are built alike: the feedforward current reacts to the steering *rate*, and ``i`` then has a
direct term in ``s delta_f`` (an improper transfer from ``delta_f`` alone). The response to the
steering angle is the combination ``H(jw) = H_delta(jw) + jw H_rate(jw)``; in the open loop and
the plain LQR the ``delta_f_rate`` column is zero.

Gains: :func:`agents.controllers.lqr.design_lqr` works in scaled coordinates (state / observation scale,
current / ``i_max``) on the 10-state antisymmetric model. In physical units
``K_phys = i_max K diag(1 / scales)`` on the 10 states; with ``x10 = P x14`` and the axle currents
expanded as ``i_fl = -i_f, i_fr = i_f`` (rear alike), ``K14 = S K_phys P``. The discrete gain
(designed for the env's 0.02 s zero-order hold) is applied here as a continuous static gain: a
fair model of the sampled loop well below the Nyquist frequency ``pi / dt = 157 rad/s``, less so
towards the top of the 0.1-100 rad/s grid.

:mod:`agents.controllers.lqr` is imported inside :func:`lqr_gains` only, so that ``truckroll_env`` itself never
imports ``agents``.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import control
import numpy as np

from truckroll_env import simulation as sim
from truckroll_env.model import ACTUATORS, AXLE_MAP, AXLE_STATE_NAMES, STATE_NAMES, TruckModel
from truckroll_env.units import DEG, KMH

CASES: tuple[str, ...] = ("open", "lqr", "lqr_ff")
CASE_LABELS: dict[str, str] = {
    "open": "open loop (zero current)",
    "lqr": "LQR state feedback",
    "lqr_ff": "LQR + steering feedforward",
}
#: per-actuator signals of the seed's Fig. 4-5, as output-name prefixes of TruckModel
ACTUATOR_SIGNALS: tuple[str, ...] = ("F", "QL", "Xv", "i")
VEHICLE_OUTPUTS: tuple[str, ...] = ("phi", "R_f", "R_r", "a_y")
ACTUATOR_OUTPUTS: tuple[str, ...] = tuple(f"{s}_{j}" for j in ACTUATORS for s in ACTUATOR_SIGNALS)
OUTPUTS: tuple[str, ...] = ACTUATOR_OUTPUTS + VEHICLE_OUTPUTS
INPUTS: tuple[str, ...] = ("delta_f", "delta_f_rate")

#: unit of each response per rad of steering (for CSV headers and axis labels)
UNITS: dict[str, str] = {
    "F": "N/rad",
    "QL": "m^3/s/rad",
    "Xv": "m/rad",
    "i": "A/rad",
    "phi": "rad/rad",
    "R_f": "1/rad",
    "R_r": "1/rad",
    "a_y": "m/s^2/rad",
}
#: S of the docstring: the four currents from the two axle currents (i_fl = -i_f, i_fr = i_f)
AXLE_EXPANSION = AXLE_MAP.expansion  # the four valve currents of the two axle currents

DEFAULT_OMEGA = (0.1, 100.0)  # rad/s, the seed's plotting range
DEFAULT_POINTS = 400


def unit_of(name: str) -> str:
    """The unit of the response ``name`` (e.g. ``"F_fl"``) per rad of steering."""
    return UNITS.get(name, UNITS.get(name.split("_")[0], "-"))


def check_omega(omega_min: float, omega_max: float, points: int) -> np.ndarray:
    """A logarithmic frequency grid (rad/s), validated.

    :param omega_min: lowest frequency (rad/s), > 0.
    :param omega_max: highest frequency (rad/s), > ``omega_min``.
    :param points: number of points, >= 3 (python-control reads a pair as limits, not a grid).
    :raises ValueError: on a non-positive, non-finite or empty range, or too few points.
    """
    lo, hi = float(omega_min), float(omega_max)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo > 0):
        raise ValueError(f"omega-min must be a positive finite number (rad/s), got {omega_min!r}")
    if not hi > lo:
        raise ValueError(f"omega-min ({lo:g}) must be less than omega-max ({hi:g}) rad/s")
    if isinstance(points, bool) or int(points) != points or points < 3:
        raise ValueError(f"points must be an integer >= 3, got {points!r}")
    return np.logspace(np.log10(lo), np.log10(hi), int(points))


@dataclass(frozen=True, eq=False)
class LoopGains:
    """Physical feedback and feedforward gains on the 14-state model.

    ``u = -K x - K_d [delta_f, delta_f']`` with ``u`` the four valve currents (A).

    :param K: (4, 14) state-feedback gain, A per state unit.
    :param K_d: (4, 2) steering gains, A/rad and A/(rad/s) (zero without feedforward).
    """

    K: np.ndarray
    K_d: np.ndarray


def lqr_gains(case: str, speed: float, config: sim.EnvConfig | None = None) -> LoopGains:
    """The physical gains of one loop case at one speed.

    :param case: ``"open"``, ``"lqr"`` or ``"lqr_ff"``.
    :param speed: forward speed (m/s).
    :param config: the env configuration the LQR is designed for (default :class:`EnvConfig`).
    """
    if case not in CASES:
        raise ValueError(f"unknown case {case!r}; valid cases: {', '.join(CASES)}")
    if case == "open":
        return LoopGains(np.zeros((4, 14)), np.zeros((4, 2)))
    # the tool layer closes the loop with the baseline; imported here, never by truckroll_env
    from agents.controllers.lqr import (
        DEFAULT_FF_MULTIPLIERS,
        DEFAULT_LQR_MULTIPLIERS,
        PROJECTION_10,
        SteeringOscillator,
        design_lqr,
    )

    config = sim.EnvConfig() if config is None else config
    if case == "lqr":
        design = design_lqr(config, speed, DEFAULT_LQR_MULTIPLIERS)
    else:
        design = design_lqr(config, speed, DEFAULT_FF_MULTIPLIERS, oscillator=SteeringOscillator())
    by_name = sim.state_scales(config)
    scales10 = np.array([by_name[name] for name in AXLE_STATE_NAMES])
    i_max = config.actuator.i_max
    K10 = i_max * design.K[:, :10] / scales10[None, :]  # A per physical state unit
    K = AXLE_EXPANSION @ K10 @ PROJECTION_10
    K_d = np.zeros((4, 2))
    if design.K.shape[1] == 12:
        d_scales = np.array([sim.SCALE_STEERING, sim.SCALE_STEERING_RATE])
        K_d = AXLE_EXPANSION @ (i_max * design.K[:, 10:12] / d_scales[None, :])
    return LoopGains(K, K_d)


def loop_matrices(
    model: TruckModel, gains: LoopGains, outputs: Sequence[str] = OUTPUTS
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` of the loop with inputs ``(delta_f, delta_f_rate)``.

    With ``u = -K x - K_d w``, ``w = (delta_f, delta_f')``: ``x' = (A - B2 K) x + (B1 e1' - B2 K_d) w``
    and ``y = (C - D2 K) x + (D1 e1' - D2 K_d) w``.

    :param model: the 14-state model.
    :param gains: the physical gains (zero for the open loop).
    :param outputs: output names of :meth:`TruckModel.output_matrix`.
    """
    C, D1, D2 = model.output_matrix(list(outputs))
    Bw = np.hstack([model.B1, np.zeros_like(model.B1)])
    Dw = np.hstack([D1, np.zeros_like(D1)])
    A = model.A - model.B2 @ gains.K
    B = Bw - model.B2 @ gains.K_d
    Cc = C - D2 @ gains.K
    D = Dw - D2 @ gains.K_d
    return A, B, Cc, D


def loop_system(
    speed: float,
    case: str,
    config: sim.EnvConfig | None = None,
    outputs: Sequence[str] = OUTPUTS,
) -> control.StateSpace:
    """The named :func:`control.ss` system of one case at one speed (m/s)."""
    config = sim.EnvConfig() if config is None else config
    model = TruckModel(speed, vehicle=config.vehicle, actuator=config.actuator,
                       variant=config.variant)  # fmt: skip
    A, B, C, D = loop_matrices(model, lqr_gains(case, speed, config), outputs)
    return control.ss(A, B, C, D, inputs=list(INPUTS), outputs=list(outputs),
                      states=list(STATE_NAMES), name=f"{case}_{speed / KMH:g}kmh")  # fmt: skip


@dataclass(frozen=True, eq=False)
class FrequencyResult:
    """The response of one case at one speed to the steering angle.

    :param case: loop case.
    :param speed: forward speed (m/s).
    :param omega: frequencies (rad/s).
    :param outputs: output names.
    :param H: complex responses per rad of steering, shape (len(outputs), len(omega)).
    :param max_real_pole: largest real part of the loop's poles (1/s); < 0 means stable.
    """

    case: str
    speed: float
    omega: np.ndarray
    outputs: tuple[str, ...]
    H: np.ndarray
    max_real_pole: float

    def response(self, name: str) -> np.ndarray:
        """The complex response of output ``name`` over :attr:`omega`."""
        return self.H[self.outputs.index(name)]

    def peak(self, name: str) -> tuple[float, float]:
        """``(peak |H|, frequency of the peak in rad/s)`` of output ``name`` over the grid."""
        mag = np.abs(self.response(name))
        k = int(np.argmax(mag))
        return float(mag[k]), float(self.omega[k])

    def left_right_residual(self) -> float:
        """Largest ``|F_l + F_r| / max(|F_l|, |F_r|)`` over the grid and both axles."""
        worst = 0.0
        for axle in "fr":
            left, right = self.response(f"F_{axle}l"), self.response(f"F_{axle}r")
            ref = np.maximum(np.abs(left), np.abs(right))
            worst = max(worst, float(np.max(np.abs(left + right) / np.where(ref > 0, ref, 1.0))))
        return worst


def frequency_response(
    speed: float,
    case: str,
    omega: np.ndarray,
    config: sim.EnvConfig | None = None,
    outputs: Sequence[str] = OUTPUTS,
) -> FrequencyResult:
    """Steering-to-output responses of one case at one speed via :func:`control.frequency_response`.

    :param speed: forward speed (m/s).
    :param case: ``"open"``, ``"lqr"`` or ``"lqr_ff"``.
    :param omega: frequencies (rad/s), at least three.
    :param config: env configuration (model variant, presets, LQR design basis).
    :param outputs: output names.
    """
    sys_ = loop_system(speed, case, config, outputs)
    omega = np.asarray(omega, dtype=float)
    data = control.frequency_response(sys_, omega)
    H2 = np.asarray(data.complex).reshape(len(outputs), 2, omega.size)
    # the response to delta_f itself: the rate input carries s delta_f = j w delta_f
    H = H2[:, 0, :] + 1j * omega[None, :] * H2[:, 1, :]
    if case == "open":
        # zero current: the spool obeys Xv' = (K_v i - Xv) / tau with i = 0, so Xv and i are zero
        # identically; A = E^-1 A0 leaves ~1e-18 m/rad of round-off there, which is set to 0
        for k, name in enumerate(outputs):
            if name.split("_")[0] in ("Xv", "i"):
                H[k] = 0.0
    max_real = float(np.max(np.linalg.eigvals(sys_.A).real))
    return FrequencyResult(case, float(speed), omega, tuple(outputs), H, max_real)


def sweep(
    speeds: Sequence[float], cases: Sequence[str], omega: np.ndarray,
    config: sim.EnvConfig | None = None,
) -> dict[str, list[FrequencyResult]]:  # fmt: skip
    """:func:`frequency_response` for every case and speed (m/s): ``{case: [result per speed]}``."""
    return {case: [frequency_response(v, case, omega, config) for v in speeds] for case in cases}


# ---- output: CSV, summary, figures --------------------------------------------------------------


def _phase_deg(H: np.ndarray) -> np.ndarray:
    """Unwrapped phase (deg) along the frequency axis; NaN where the response is exactly zero."""
    phase = np.degrees(np.unwrap(np.angle(H)))
    return np.where(np.abs(H) > 0, phase, np.nan)


def write_csv(results: Sequence[FrequencyResult], path: Path) -> None:
    """One CSV for one case: ``omega_rad_s``, then magnitude and phase per speed and signal."""
    omega = results[0].omega
    header = ["omega_rad_s"]
    columns = [omega]
    for r in results:
        tag = f"{r.speed / KMH:g}kmh"
        for name in r.outputs:
            unit = unit_of(name).replace("/", "_per_").replace("^", "")
            header += [f"{name}_{tag}_mag_{unit}", f"{name}_{tag}_phase_deg"]
            columns += [np.abs(r.response(name)), _phase_deg(r.response(name))]
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for row in np.column_stack(columns):
            writer.writerow([f"{v:.10g}" for v in row])


def summary(results: dict[str, list[FrequencyResult]]) -> str:
    """The printed summary: peak responses per case and speed, and the left/right relation."""
    lines = [
        "peak |F_act / delta_f| per axle (left actuator; the right one has the same magnitude)"
    ]
    lines.append(f"{'case':<8} {'speed':>9} {'axle':<6} {'N/rad':>12} {'N/deg':>10} "
                 f"{'at rad/s':>9} {'Hz':>7}")  # fmt: skip
    for case, rs in results.items():
        for r in rs:
            for axle, name in (("front", "F_fl"), ("rear", "F_rl")):
                peak, w = r.peak(name)
                # a peak on the last grid point is no resonance: the response still rises there
                edge = "  (grid edge: still rising)" if w >= r.omega[-1] else ""
                lines.append(f"{case:<8} {r.speed / KMH:6.0f} km/h {axle:<6} {peak:12.4g} "
                             f"{peak * DEG:10.4g} {w:9.3g} {w / (2 * np.pi):7.3g}{edge}")  # fmt: skip
    lines.append("")
    lines.append("peak of each response (per rad of steering) and its frequency (rad/s)")
    names = ("QL_fl", "Xv_fl", "i_fl", "QL_rl", "Xv_rl", "i_rl") + VEHICLE_OUTPUTS
    for case, rs in results.items():
        for r in rs:
            cells = []
            for name in names:
                peak, w = r.peak(name)
                cells.append(f"{name} {peak:.3g} @ {w:.3g}" if peak > 0 else f"{name} 0")
            lines.append(f"{case:<8} {r.speed / KMH:4.0f} km/h: " + "; ".join(cells))
    lines.append("")
    worst = max(r.left_right_residual() for rs in results.values() for r in rs)
    stable = all(r.max_real_pole < 0 for rs in results.values() for r in rs)
    lines.append(
        f"left/right: largest |F_l + F_r| / |F| over the grid, all speeds and cases: {worst:.2e} "
        "(F_act,l = -F_act,r is an identity of the model: docs/model.md, section 'Left and right: an identity, not a validation'; it validates nothing)"
    )
    lines.append(
        "all loops stable (continuous poles in the left half plane)" if stable else
        "WARNING: an unstable loop: " + ", ".join(
            f"{r.case} {r.speed / KMH:g} km/h ({r.max_real_pole:+.3g} 1/s)"
            for rs in results.values() for r in rs if r.max_real_pole >= 0)
    )  # fmt: skip
    return "\n".join(lines)


_SIGNAL_TITLES = {"F": "actuator force $F_{act}$", "QL": "load flow $Q_L$",
                  "Xv": "spool displacement $X_v$", "i": "valve current $i$"}  # fmt: skip
_VEHICLE_TITLES = {"phi": r"sprung roll $\phi$", "R_f": "load transfer $R_f$",
                   "R_r": "load transfer $R_r$", "a_y": "lateral acceleration $a_y$"}  # fmt: skip
_CASE_STYLES = {"open": "-", "lqr": "--", "lqr_ff": ":"}


def _speed_colors(n: int) -> list[Any]:
    import matplotlib.pyplot as plt

    return [plt.get_cmap("viridis")(x) for x in np.linspace(0.0, 0.8, max(n, 1))]


def plot_axle(results: Sequence[FrequencyResult], axle: str, path: Path, dpi: int = 90) -> None:
    """One axle's actuator responses (seed Fig. 4 or 5) for one case, speeds overlaid.

    :param results: one case, one result per speed.
    :param axle: ``"f"`` or ``"r"``.
    :param path: PNG file to write.
    :param dpi: resolution (dots per inch).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    case = results[0].case
    fig, axes = plt.subplots(2, 4, figsize=(14, 6.2), sharex=True)
    colors = _speed_colors(len(results))
    for col, signal in enumerate(ACTUATOR_SIGNALS):
        ax_m, ax_p = axes[0, col], axes[1, col]
        zero = all(not np.any(r.response(f"{signal}_{axle}l")) for r in results)
        for r, color in zip(results, colors, strict=True):
            for side, style in (("l", "-"), ("r", "--")):
                H = r.response(f"{signal}_{axle}{side}")
                if zero:
                    continue
                ax_m.loglog(r.omega, np.abs(H), style, color=color, lw=1.4)
                ax_p.semilogx(r.omega, _phase_deg(H), style, color=color, lw=1.4)
        if zero:
            for ax in (ax_m, ax_p):
                ax.set_xscale("log")
                ax.set_xlim(results[0].omega[0], results[0].omega[-1])
                ax.set_yticks([])
                ax.text(0.5, 0.5, f"{signal} = 0 identically\n(valves closed: zero current)\n"
                        "meaningful in closed loop only", transform=ax.transAxes,
                        ha="center", va="center", fontsize=9, color="0.3")  # fmt: skip
        ax_m.set_title(_SIGNAL_TITLES[signal])
        ax_m.set_ylabel(f"|{signal}/δf|  ({UNITS[signal]})")
        ax_p.set_ylabel("phase (deg)")
        ax_p.set_xlabel("frequency ω (rad/s)")
        for ax in (ax_m, ax_p):
            ax.grid(True, which="major", alpha=0.3)
    handles = [Line2D([], [], color=c, lw=1.6, label=f"{r.speed / KMH:g} km/h")
               for r, c in zip(results, colors, strict=True)]  # fmt: skip
    handles += [Line2D([], [], color="k", ls="-", label="left (l)"),
                Line2D([], [], color="k", ls="--", label="right (r)")]  # fmt: skip
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False)
    name = "front" if axle == "f" else "rear"
    fig.suptitle(f"ESVH actuators, {name} axle: response to the steering angle δf, "
                 f"{CASE_LABELS[case]}\n(left and right magnitudes coincide; phases differ "
                 "by 180°)")  # fmt: skip
    # fixed margins: tight_layout costs seconds per figure on log axes
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.14, top=0.87, wspace=0.38, hspace=0.08)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def plot_vehicle(results: dict[str, list[FrequencyResult]], path: Path, dpi: int = 90) -> None:
    """Roll, load transfers and lateral acceleration per rad of steering, all cases and speeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig, axes = plt.subplots(2, 4, figsize=(14, 6.2), sharex=True)
    first = next(iter(results.values()))
    colors = _speed_colors(len(first))
    for col, name in enumerate(VEHICLE_OUTPUTS):
        for case, rs in results.items():
            for r, color in zip(rs, colors, strict=True):
                H = r.response(name)
                axes[0, col].loglog(r.omega, np.abs(H), _CASE_STYLES[case], color=color, lw=1.4)
                axes[1, col].semilogx(r.omega, _phase_deg(H), _CASE_STYLES[case], color=color,
                                      lw=1.4)  # fmt: skip
        axes[0, col].set_title(_VEHICLE_TITLES[name])
        axes[0, col].set_ylabel(f"|{name}/δf|  ({UNITS[name]})")
        axes[1, col].set_ylabel("phase (deg)")
        axes[1, col].set_xlabel("frequency ω (rad/s)")
        for ax in axes[:, col]:
            ax.grid(True, which="major", alpha=0.3)
    handles = [Line2D([], [], color=c, lw=1.6, label=f"{r.speed / KMH:g} km/h")
               for r, c in zip(first, colors, strict=True)]  # fmt: skip
    handles += [Line2D([], [], color="k", ls=_CASE_STYLES[c], label=CASE_LABELS[c])
                for c in results]  # fmt: skip
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False)
    fig.suptitle("Vehicle response to the steering angle δf (linear model, consistent variant)")
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.14, top=0.87, wspace=0.38, hspace=0.08)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def write_outputs(results: dict[str, list[FrequencyResult]], out: Path) -> list[Path]:
    """Write every CSV and PNG of the ``frequency`` verb into ``out``; return the paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for case, rs in results.items():
        csv_path = out / f"frequency_{case}.csv"
        write_csv(rs, csv_path)
        paths.append(csv_path)
        for axle, name in (("f", "front"), ("r", "rear")):
            png = out / f"frequency_{name}_{case}.png"
            plot_axle(rs, axle, png)
            paths.append(png)
    png = out / "frequency_vehicle.png"
    plot_vehicle(results, png)
    paths.append(png)
    return paths
