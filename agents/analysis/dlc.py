"""The double lane change (seed Fig. 6-8): path, actuator time responses, controllers compared.

The controllers run through the env (``gymnasium.make("TruckRoll-v0")``), so the physical limits
apply (current ``|i| <= i_max``, relief pressure ``|dP| <= P_s``, lift-off ends the run):

* ``"zero"``: valves closed, :class:`agents.controllers.registry.ZeroCurrentPolicy`;
* ``"lqr"``, ``"lqr_ff"``: the LQR baselines of :mod:`agents.controllers.lqr` with their default settings.

The passive truck (no actuators) comes from :func:`agents.controllers.passive.simulate_passive` on the same
manoeuvre. :mod:`agents` is imported inside the functions that need it, never by
``truckroll_env`` itself.

The path in the plane (seed Fig. 6) integrates the heading from the yaw rate, ``psi' = psi_dot``,
and the position from the velocity direction ``psi + beta``: ``X' = v cos(psi + beta)``,
``Y' = v sin(psi + beta)`` (trapezoidal rule on the env's samples; small-angle linear model, the
path is a kinematic read-out of it).

Why the DLC path returns to ``Y = 0``: the profile is a sine, a straight hold and the inverted sine,
so both ``integral delta dt`` and ``integral t delta dt`` vanish. On the linear model the final
heading is ``G_psi(0) integral delta dt = 0`` and the final offset is a combination of those two
moments, so the truck leaves the manoeuvre on its original line; what remains at the end of the
episode is the zero-order hold's and the yaw transient's residue.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import cumulative_trapezoid

from truckroll_env.model import ACTUATORS, TruckModel, simulate
from truckroll_env.units import DEG, KMH

DEFAULT_AMPLITUDE_DEG = 2.2  # the evaluation suite's DLC (agents/evaluation/suite.py), front-wheel angle
DEFAULT_SPEED_KMH = 60.0  # the seed's section 4.2
DEFAULT_SEED = 0
POLICIES: tuple[str, ...] = ("zero", "lqr", "lqr_ff")
POLICY_LABELS: dict[str, str] = {
    "passive": "passive (no actuators)",
    "zero": "zero current (valves closed)",
    "lqr": "LQR state feedback",
    "lqr_ff": "LQR + steering feedforward",
}
ACTUATOR_SIGNALS: tuple[str, ...] = ("F", "QL", "Xv", "i")
VEHICLE_SIGNALS: tuple[str, ...] = ("phi", "R_f", "R_r", "a_y")


def vehicle_path(
    t: np.ndarray, beta: np.ndarray, psi_dot: np.ndarray, speed: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heading and position in the plane from yaw rate and side slip (seed Fig. 6).

    :param t: sample times (s), increasing.
    :param beta: side-slip angle at the CG (rad) at ``t``.
    :param psi_dot: yaw rate (rad/s) at ``t``.
    :param speed: forward speed ``v`` (m/s).
    :return: ``(X, Y, psi)``: longitudinal and lateral position (m), heading (rad), from 0 at
        ``t[0]``.
    """
    t, beta, psi_dot = (np.asarray(a, dtype=float) for a in (t, beta, psi_dot))
    psi = cumulative_trapezoid(psi_dot, t, initial=0.0)
    course = psi + beta  # direction of the CG velocity
    X = cumulative_trapezoid(speed * np.cos(course), t, initial=0.0)
    Y = cumulative_trapezoid(speed * np.sin(course), t, initial=0.0)
    return X, Y, psi


def linear_path(
    speed: float, steering: np.ndarray, dt: float, vehicle: Any = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The path of the passive truck (no actuators) under a held steering sequence.

    :param speed: forward speed (m/s).
    :param steering: front-wheel angle (rad) held over each of the N steps.
    :param dt: sample time (s).
    :param vehicle: vehicle parameters (default preset).
    :return: ``(X, Y, psi)`` at the N + 1 sample instants (m, m, rad).
    """
    model = TruckModel.passive(speed, vehicle=vehicle)
    x = simulate(model, dt, np.asarray(steering, dtype=float))
    t = np.arange(x.shape[0]) * dt
    return vehicle_path(t, x[:, 0], x[:, 1], speed)


@dataclass(eq=False)
class DLCRun:
    """The time histories of one controller (or the passive truck) on the manoeuvre.

    :param name: ``"passive"``, ``"zero"``, ``"lqr"`` or ``"lqr_ff"``.
    :param speed: forward speed (m/s).
    :param signals: name -> samples: ``t`` (s), ``delta_f`` (rad), ``X, Y`` (m), ``psi`` (rad),
        ``phi`` (rad), ``R_f, R_r`` (-), ``a_y`` (m/s^2) and, for the env runs, per actuator
        ``F_j`` (N), ``QL_j`` (m^3/s), ``Xv_j`` (m), ``i_j`` (A).
    :param lift_off: True if a wheel lifted off (the run stops there).
    :param travel_violations: steps past the suspension-travel limit.
    :param relief_steps: steps on which a relief valve opened.
    """

    name: str
    speed: float
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    lift_off: bool = False
    travel_violations: int = 0
    relief_steps: int = 0

    def peak(self, name: str) -> float:
        """Peak absolute value of a signal."""
        return float(np.max(np.abs(self.signals[name])))

    def left_right_residual(self) -> float:
        """Largest ``max_t |F_l + F_r| / max_t |F_l|`` over both axles (env runs only)."""
        worst = 0.0
        for axle in "fr":
            left, right = self.signals[f"F_{axle}l"], self.signals[f"F_{axle}r"]
            ref = max(float(np.max(np.abs(left))), float(np.max(np.abs(right))))
            if ref > 0:
                worst = max(worst, float(np.max(np.abs(left + right))) / ref)
        return worst


def run_env(
    policy_name: str, speed_kmh: float, amplitude_deg: float, seed: int = DEFAULT_SEED
) -> DLCRun:
    """One controller on the DLC, through ``gymnasium.make("TruckRoll-v0")``.

    :param policy_name: ``"zero"``, ``"lqr"`` or ``"lqr_ff"``.
    :param speed_kmh: forward speed (km/h: the env's reset option).
    :param amplitude_deg: steering amplitude (deg: the env's reset option).
    :param seed: reset seed (the DLC draws nothing, but the run is pinned all the same).
    """
    import gymnasium as gym

    import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
    from agents.controllers.registry import make_baseline
    from truckroll_env.core import rollout
    from truckroll_env.manoeuvres import ONSET, nominal_shape

    env = gym.make("TruckRoll-v0")
    try:
        # the seed paper's lane change: the nominal shape, at 1 s, to the left first
        options = {"manoeuvre": "dlc", "speed_kmh": speed_kmh, "amplitude_deg": amplitude_deg,
                   "onset_s": ONSET, "direction": 1, "shape": nominal_shape("dlc")}  # fmt: skip
        env.reset(seed=seed, options=options)
        policy = make_baseline(policy_name, env)
        core = env.unwrapped
        model = core.episode.plant.model
        states = [core.state.copy()]
        first = core.last_info
        traj = rollout(env, policy, seed, options, on_step=lambda _: states.append(core.state.copy()))
    finally:
        env.close()
    run = DLCRun(policy_name, traj["episode"].speed)
    run.lift_off = bool(traj["lift_off"].any())
    run.travel_violations = int(traj["travel_violation"].sum())
    run.relief_steps = int(traj["relief_active"].sum())
    states = states[-(traj.steps + 1):]  # the rollout resets once more: keep its own states
    rows: dict[str, list[Any]] = {"t": [0.0, *traj["t"]], "delta_f": [first["delta_f"],
                                  *traj["delta_f"]], "currents": [first["currents"],
                                  *traj["currents"]], "x": states}  # fmt: skip
    for name in VEHICLE_SIGNALS:
        rows[name] = [first[name], *traj[name]]
    x = np.array(rows["x"])
    currents = np.array(rows["currents"])
    sig = {k: np.asarray(rows[k], dtype=float) for k in ("t", "delta_f", *VEHICLE_SIGNALS)}
    sig["X"], sig["Y"], sig["psi"] = vehicle_path(sig["t"], x[:, 0], x[:, 1], run.speed)
    names = [f"{s}_{j}" for j in ACTUATORS for s in ACTUATOR_SIGNALS]
    C, D1, D2 = model.output_matrix(names)
    y = x @ C.T + sig["delta_f"][:, None] * D1[:, 0] + currents @ D2.T
    for k, name in enumerate(names):
        sig[name] = y[:, k]
    run.signals = sig
    return run


def run_passive(
    speed_kmh: float, amplitude_deg: float, dt: float = 0.02, steps: int | None = None
) -> DLCRun:
    """The truck without actuators on the same DLC, via :func:`agents.controllers.passive.simulate_passive`.

    :param speed_kmh: forward speed (km/h).
    :param amplitude_deg: steering amplitude (deg).
    :param dt: sample time (s), the env's.
    :param steps: steps (default: the env's episode at ``dt``).
    """
    from agents.controllers.passive import simulate_passive
    from truckroll_env.manoeuvres import make_manoeuvre
    from truckroll_env.simulation import episode_steps

    steps = episode_steps(dt) if steps is None else steps
    speed = speed_kmh * KMH
    manoeuvre = make_manoeuvre("dlc", amplitude_deg * DEG, speed)
    res = simulate_passive(manoeuvre, dt, steps)
    sig = {k: np.asarray(res[k], dtype=float) for k in ("t", "delta_f", *VEHICLE_SIGNALS)}
    X, Y, psi = linear_path(speed, sig["delta_f"][:-1], dt)
    n = sig["t"].size  # simulate_passive stops at lift-off
    sig["X"], sig["Y"], sig["psi"] = X[:n], Y[:n], psi[:n]
    return DLCRun("passive", speed, sig, lift_off=bool(res["lift_off"]))


def run_all(
    speed_kmh: float, amplitude_deg: float, policies: Sequence[str] = POLICIES,
    seed: int = DEFAULT_SEED,
) -> dict[str, DLCRun]:  # fmt: skip
    """The passive truck and every controller: ``{name: run}``."""
    runs = {"passive": run_passive(speed_kmh, amplitude_deg)}
    for name in policies:
        runs[name] = run_env(name, speed_kmh, amplitude_deg, seed)
    return runs


# ---- output ------------------------------------------------------------------------------------


def write_csv(run: DLCRun, path: Path) -> None:
    """One CSV per run: every signal of :attr:`DLCRun.signals`, SI units in the header."""
    units = {"t": "s", "delta_f": "rad", "X": "m", "Y": "m", "psi": "rad", "phi": "rad",
             "R_f": "1", "R_r": "1", "a_y": "m_per_s2", "F": "N", "QL": "m3_per_s", "Xv": "m",
             "i": "A"}  # fmt: skip
    names = list(run.signals)
    header = [f"{n}_{units.get(n, units.get(n.split('_')[0], '1'))}" for n in names]
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for row in np.column_stack([run.signals[n] for n in names]):
            writer.writerow([f"{v:.10g}" for v in row])


def summary(runs: dict[str, DLCRun], amplitude_deg: float) -> str:
    """The printed summary: peaks per run, final lateral offset and the left/right relation."""
    speed = next(iter(runs.values())).speed
    lines = [f"double lane change at {speed / KMH:g} km/h, steering amplitude {amplitude_deg:g} deg "
             "(front-wheel angle; the evaluation suite's DLC is 2.2 deg)"]  # fmt: skip
    lines.append(f"{'run':<8} {'|phi| deg':>9} {'|R_f|':>7} {'|R_r|':>7} {'|a_y| m/s2':>10} "
                 f"{'|F_f| kN':>9} {'|F_r| kN':>9} {'|i| mA':>7} {'Y_max m':>8} {'Y_end m':>8} "
                 "lift-off")  # fmt: skip
    for name, r in runs.items():
        s = r.signals
        env_run = "F_fl" in s
        f_f = f"{r.peak('F_fl') / 1e3:9.2f}" if env_run else f"{'-':>9}"
        f_r = f"{r.peak('F_rl') / 1e3:9.2f}" if env_run else f"{'-':>9}"
        cur = (f"{max(r.peak(f'i_{j}') for j in ACTUATORS) * 1e3:7.3f}" if env_run
               else f"{'-':>7}")  # fmt: skip
        lines.append(f"{name:<8} {r.peak('phi') / DEG:9.3f} {r.peak('R_f'):7.3f} "
                     f"{r.peak('R_r'):7.3f} {r.peak('a_y'):10.3f} {f_f} {f_r} {cur} "
                     f"{r.peak('Y'):8.3f} {s['Y'][-1]:+8.1e} {'yes' if r.lift_off else 'no'}")  # fmt: skip
    env_runs = [r for r in runs.values() if "F_fl" in r.signals]
    if env_runs:
        worst = max(r.left_right_residual() for r in env_runs)
        lines.append(
            f"left/right: largest max_t|F_l + F_r| / max_t|F| over the env runs: {worst:.2e} "
            "(an identity of the model: docs/model.md, section 'Left and right: an identity, not a validation'; it validates nothing)"
        )
    for r in env_runs:
        if r.travel_violations or r.relief_steps:
            lines.append(f"{r.name}: {r.travel_violations} steps past the suspension-travel "
                         f"limit, relief valve open on {r.relief_steps} steps")  # fmt: skip
    return "\n".join(lines)


_STYLES = {"passive": ("0.55", "-"), "zero": ("C0", "-"), "lqr": ("C1", "--"),
           "lqr_ff": ("C2", "-.")}  # fmt: skip
_TITLES = {"F": "actuator force $F_{act}$ (kN)", "QL": r"load flow $Q_L$ (L/s)",
           "Xv": "spool displacement $X_v$ (mm)", "i": "valve current $i$ (mA)"}  # fmt: skip
#: below these a signal is round-off (the spool is driven by the current alone): m, A
_NEGLIGIBLE = {"F": 0.0, "QL": 0.0, "Xv": 1e-15, "i": 1e-15}
_PLOT_SCALE = {"F": 1e-3, "QL": 1e3, "Xv": 1e3, "i": 1e3}  # SI -> kN, L/s, mm, mA for reading


def plot_overview(runs: dict[str, DLCRun], amplitude_deg: float, path: Path, dpi: int = 90) -> None:
    """Path in the plane (seed Fig. 6) and roll, R_f, R_r for every run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 7.5))
    ax = axes[0, 0]
    for name, r in runs.items():
        color, ls = _STYLES[name]
        ax.plot(r.signals["X"], r.signals["Y"], ls, color=color, lw=1.5, label=POLICY_LABELS[name])
    ax.set_xlabel("longitudinal position X (m)")
    ax.set_ylabel("lateral position Y (m)")
    ax.set_title("(a) path of the CG (axes not to scale)")
    panels = (("phi", 1 / DEG, "sprung roll φ (deg)", "(b) roll angle"),
              ("R_f", 1.0, "load transfer R_f (-)", "(c) front-axle load transfer"),
              ("R_r", 1.0, "load transfer R_r (-)", "(d) rear-axle load transfer"))  # fmt: skip
    for ax, (name, scale, ylabel, title) in zip(axes.flat[1:], panels, strict=True):
        for run_name, r in runs.items():
            color, ls = _STYLES[run_name]
            ax.plot(r.signals["t"], r.signals[name] * scale, ls, color=color, lw=1.5,
                    label=POLICY_LABELS[run_name])  # fmt: skip
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper left", fontsize=8)
    speed = next(iter(runs.values())).speed
    fig.suptitle(f"Double lane change at {speed / KMH:g} km/h, steering amplitude "
                 f"{amplitude_deg:g} deg (controllers run through the env, with its limits)")  # fmt: skip
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.08, top=0.91, wspace=0.22, hspace=0.32)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def plot_axle(runs: dict[str, DLCRun], axle: str, path: Path, dpi: int = 80) -> None:
    """One axle's actuator time responses (seed Fig. 7 or 8): signals by row, controllers by column.

    :param axle: ``"f"`` or ``"r"``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env_runs = [r for r in runs.values() if "F_fl" in r.signals]
    fig, axes = plt.subplots(4, len(env_runs), figsize=(4.2 * len(env_runs), 9), sharex=True,
                             squeeze=False)  # fmt: skip
    for col, r in enumerate(env_runs):
        for row, signal in enumerate(ACTUATOR_SIGNALS):
            ax = axes[row, col]
            t = r.signals["t"]
            # valves closed: Xv is zero but for ~1e-20 m of round-off from the discrete plant
            closed = np.max(np.abs(r.signals[f"{signal}_{axle}l"])) < _NEGLIGIBLE[signal]
            for side, ls, label in (("l", "-", "left"), ("r", "--", "right")):
                if closed:
                    ax.plot(t, np.zeros_like(t), ls, color="C3" if side == "l" else "C0",
                            lw=1.3, label=label)  # fmt: skip
                    continue
                ax.plot(t, r.signals[f"{signal}_{axle}{side}"] * _PLOT_SCALE[signal], ls,
                        color="C3" if side == "l" else "C0", lw=1.3, label=label)  # fmt: skip
            if closed:
                ax.text(0.5, 0.75, f"{signal} = 0 identically (valves closed)",
                        transform=ax.transAxes, ha="center", va="center", color="0.3",
                        fontsize=9, bbox={"facecolor": "white", "edgecolor": "none"})  # fmt: skip
            ax.grid(True, alpha=0.3)
            if col == 0:
                ax.set_ylabel(_TITLES[signal], fontsize=9)
            if row == 0:
                ax.set_title(POLICY_LABELS[r.name], fontsize=10)
            if row == 3:
                ax.set_xlabel("time t (s)")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    name = "front" if axle == "f" else "rear"
    speed = env_runs[0].speed
    fig.suptitle(f"ESVH actuators, {name} axle, double lane change at {speed / KMH:g} km/h: "
                 "left (solid) and right (dashed)")  # fmt: skip
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.06, top=0.93, wspace=0.25, hspace=0.12)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def write_outputs(runs: dict[str, DLCRun], amplitude_deg: float, out: Path) -> list[Path]:
    """Write every CSV and PNG of the ``dlc`` verb into ``out``; return the paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, r in runs.items():
        p = out / f"dlc_{name}.csv"
        write_csv(r, p)
        paths.append(p)
    p = out / "dlc_overview.png"
    plot_overview(runs, amplitude_deg, p)
    paths.append(p)
    for axle, name in (("f", "front"), ("r", "rear")):
        p = out / f"dlc_{name}.png"
        plot_axle(runs, axle, p)
        paths.append(p)
    return paths
