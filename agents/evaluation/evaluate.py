"""Evaluate checkpoints against the baselines on the fixed suite: honest numbers, side by side.

    python -m agents.evaluation RUN_OR_CHECKPOINT [MORE ...] [--out DIR] [--cases dlc_80 ...]

Every policy drives the same plant through the same cases (:mod:`agents.evaluation.suite`): the given
checkpoints (with their normalisation statistics), zero current (valves closed), LQR, LQR with
steering feedforward, the truck without actuators (passive, simulated from the model), and two
clairvoyant bounds (:mod:`agents.bounds`):

* ``bound``: the optimal current sequence of each case within every limit, the relief valves
  never opening (the pressure below ``P_s`` at every sub-step instant the env checks); replayed
  through the env. The ratio column is measured against it.
* ``bound_relaxed``: the floor for every policy that stays inside the suspension-travel limit,
  relief valves open or shut: the actuators as force sources, ``|dP(t)| <= P_s`` at every
  instant and the valve ignored (a policy that crosses the travel limit, shown in
  ``travel-limit episodes``, can go below both). Its peak only: it has no currents.

Inference time: the CPU time of each step's ``policy.predict`` (:func:`truckroll_env.core.rollout`;
what a policy builds once per episode, such as a gain-scheduled design at the episode's speed,
is built before the first step, untimed), its mean and worst over the episodes, beside the control
period ``dt``; the MPCs' steps that applied their fallback (an unconverged solve) are counted.
The bounds and the passive truck are not controllers: no time.

Episodes run in ``jobs`` worker processes (``-j``; forked, so every policy object is the parent's):
the results are those of the serial run, to the last digit (tested), but the step times.

Energy is the hydraulic supply energy ``sum_j integral P_s |Q_L,j| dt`` (J), what a constant-
pressure supply delivers to the four valves; the r.m.s. current is taken over the fixed episode
length (an episode that ends early counts zero current after its end), so that both compare
across policies.

Output:
a markdown table on stdout, ``summary.csv``, ``episodes.csv`` and ``evaluation.json`` in ``--out``,
and time-history plots of chosen cases. Checkpoints of one configuration are grouped over their
seeds (:mod:`agents.evaluation.seeds`): mean and IQM with bootstrap intervals, ``seeds.csv``, ``seeds.png``.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import multiprocessing
import os
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TextIO

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
from agents.controllers.policy import BasePolicy
from agents.controllers.registry import PREVIEW_BASELINES, make_baseline
from agents.evaluation.seeds import (
    BOOTSTRAP_SEED,
    N_RESAMPLES,
    check_resamples,
)
from agents.evaluation.seeds import report as report_seeds
from agents.evaluation.suite import Case, suite
from agents.learning.checkpoint import CheckpointPolicy
from truckroll_env import PREVIEW_SECONDS
from truckroll_env.core import rollout
from truckroll_env.reward import reward_from_cost, stage_cost
from truckroll_env.units import DEG

BASELINES = (
    "passive", "zero", "lqr", "lqr_ff", "lqg_ff", "mpc", "mpc_preview", "lqr_preview", "bound",
    "bound_relaxed",
)  # fmt: skip
#: the baselines of train.py's closing comparison: all but the MPCs (their 36 suite episodes take
#: about 35 s of CPU: docs/mpc.md) and the bounds (since their LPs bound the pressure at every
#: sub-step instant, 36 LPs take some 45 min on one core); `python -m agents.evaluation RUN` adds them
QUICK_BASELINES = tuple(b for b in BASELINES if not b.startswith(("mpc", "bound")))
HISTORY_KEYS = ("t", "delta_f", "R_f", "R_r", "phi", "currents")


def progress_wanted(choice: bool | None, stream: TextIO) -> bool:
    """Whether to show a progress display on ``stream``.

    :param choice: ``True`` or ``False`` forces it (``-P/--progress``, ``--no-progress``);
        ``None`` shows it only when ``stream`` is a terminal, so logs, pipes, tests and CI keep
        their output unchanged.
    :param stream: the stream the display would be drawn on.
    """
    if choice is not None:
        return bool(choice)
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty()) if callable(isatty) else False
    except ValueError:  # a closed stream
        return False


@dataclass
class EpisodeResult:
    """The metrics of one policy on one case."""

    policy: str
    case: str
    peak_R: float
    rollover: bool
    violation_steps: int
    peak_roll_deg: float
    relief_steps: int
    rms_current_mA: float
    hydraulic_energy_J: float
    episode_return: float
    steps: int
    #: what a policy does before the steering starts: peak |phi| (deg) up to the onset
    lean_before_onset_deg: float = float("nan")
    #: the policy's inference time: mean and worst CPU time of a step's predict (ms)
    mean_step_ms: float = float("nan")
    max_step_ms: float = float("nan")
    #: how fast the currents move: rms of their change per step over dt (mA/s); chatter shows here
    rms_current_rate_mA_s: float = float("nan")
    #: steps that applied the policy's fallback (an MPC's unconverged solve); NaN: it has none
    fallbacks: float = float("nan")
    history: dict[str, np.ndarray] = field(default_factory=dict, repr=False)


def run_episode(env: gym.Env, policy: BasePolicy, case: Case) -> EpisodeResult:
    """One case with one policy through the env (TimeLimit included), by the core's rollout."""
    traj = rollout(env, policy, case.seed, case.options)
    config = env.unwrapped.config
    act = config.actuator
    steps = traj.steps
    currents = traj["currents"]
    horizon = max(_horizon(env), steps)
    before = traj["t"] <= traj["episode"].manoeuvre.onset
    lean = float(np.abs(traj["phi"][before]).max()) / DEG if before.any() else 0.0
    step_ms = 1e3 * np.asarray(traj["step_time"])
    fallbacks = getattr(policy, "episode_fallbacks", None)
    return EpisodeResult(
        policy=getattr(policy, "name", type(policy).__name__),
        case=case.name,
        peak_R=traj.peak_load_transfer,
        rollover=bool(traj["lift_off"].any()),
        violation_steps=int(traj["travel_violation"].sum()),
        peak_roll_deg=float(np.abs(traj["phi"]).max()) / DEG if steps else 0.0,
        relief_steps=int(traj["relief_active"].sum()),
        rms_current_mA=float(np.sqrt(np.sum(currents**2) / (horizon * currents.shape[1])) * 1e3),
        # the supply power P_s |Q_L| of each valve, summed: what a constant-pressure supply delivers
        hydraulic_energy_J=float(config.dt * act.P_s * np.abs(traj["load_flow"]).sum()),
        episode_return=float(traj["reward"].sum()),
        steps=steps,
        lean_before_onset_deg=lean,
        rms_current_rate_mA_s=_rms_rate(currents, config.dt),
        mean_step_ms=float(step_ms.mean()) if steps else float("nan"),
        max_step_ms=float(step_ms.max()) if steps else float("nan"),
        fallbacks=float(fallbacks) if fallbacks is not None else float("nan"),
        history={"t": traj["t"], "delta_f": traj["delta_f"], "R_f": traj["R_f"],
                 "R_r": traj["R_r"], "phi": traj["phi"], "currents": currents},
    )  # fmt: skip


def _rms_rate(currents: np.ndarray, dt: float) -> float:
    """rms over steps and valves of ``(i_k - i_(k-1)) / dt`` (mA/s), the first step from zero."""
    if not len(currents):
        return 0.0
    change = np.diff(currents, axis=0, prepend=np.zeros((1, currents.shape[1])))
    return float(np.sqrt(np.mean(change**2)) / dt * 1e3)


def _horizon(env: gym.Env) -> int:
    """The episode length of the env: its TimeLimit, else the configured episode."""
    spec_steps = env.spec.max_episode_steps if env.spec is not None else None
    return int(spec_steps or env.unwrapped.config.episode_steps)


def run_passive(env: gym.Env, case: Case) -> EpisodeResult:
    """The truck without actuators on the case's steering, scored by the env's own cost."""
    from agents.controllers.passive import simulate_passive

    env.reset(seed=case.seed, options=case.options)
    core = env.unwrapped
    episode, config = core.episode, core.config
    steps = _horizon(env)
    sim = simulate_passive(episode.manoeuvre, config.dt, steps, vehicle=episode.plant.model.vehicle,
                           variant=config.variant)  # fmt: skip
    R = np.column_stack([sim["R_f"], sim["R_r"]])[1:]
    susp = np.column_stack([sim["susp_roll_f"], sim["susp_roll_r"]])[1:]
    terms = stage_cost(R, susp, np.zeros((len(R), 4)), config.vehicle.susp_roll_max,
                       config.reward_weights)  # fmt: skip
    lift = np.max(np.abs(R), axis=1) >= 1.0
    rewards = np.where(lift, 0.0, reward_from_cost(terms["cost"]))
    n = len(R)
    return EpisodeResult(
        policy="passive",
        case=case.name,
        peak_R=float(np.abs(R).max()),
        rollover=bool(lift.any()),
        violation_steps=int(terms["travel_violation"].sum()),
        peak_roll_deg=float(np.abs(sim["phi"]).max() / DEG),
        relief_steps=0,
        rms_current_mA=float("nan"),
        hydraulic_energy_J=float("nan"),
        episode_return=float(rewards[:n].sum()),
        steps=n,
        history={
            "t": np.asarray(sim["t"])[1:],
            "delta_f": np.asarray(sim["delta_f"])[1:],
            "R_f": R[:, 0],
            "R_r": R[:, 1],
            "phi": np.asarray(sim["phi"])[1:],
            "currents": np.zeros((n, 4)),
        },  # fmt: skip
    )


def run_bound(env: gym.Env, case: Case, relax_relief: bool = False) -> EpisodeResult:
    """The clairvoyant bound of the case: replayed through the env, or (relaxed) as the LP says."""
    from agents.bounds.clairvoyant import ReplayPolicy, clairvoyant_bound

    env.reset(seed=case.seed, options=case.options)
    core = env.unwrapped
    steps = _horizon(env)
    result = clairvoyant_bound(core.episode, core.config, steps=steps, relax_relief=relax_relief)
    if not relax_relief:
        policy = ReplayPolicy(result, observation_dim=env.observation_space.shape[0],
                              action_mode=core.config.action_mode)  # fmt: skip
        # a replay of an offline, clairvoyant solution: no controller's inference time
        return dataclasses.replace(run_episode(env, policy, case), mean_step_ms=float("nan"),
                                   max_step_ms=float("nan"))  # fmt: skip
    nan = float("nan")
    return EpisodeResult(
        policy="bound_relaxed", case=case.name, peak_R=result.peak, rollover=result.peak >= 1.0,
        violation_steps=0, peak_roll_deg=float(np.abs(result.phi).max() / DEG), relief_steps=0,
        rms_current_mA=nan, hydraulic_energy_J=nan, episode_return=nan, steps=steps,
        history={"t": result.time[1:], "delta_f": core.episode.steering[1 : steps + 1],
                 "R_f": result.R_f[1:], "R_r": result.R_r[1:], "phi": result.phi[1:],
                 "currents": result.currents},
    )  # fmt: skip


def default_jobs() -> int:
    """The cores this process may run on: the default number of evaluation workers."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # no sched_getaffinity (not Linux)
        return max(1, os.cpu_count() or 1)


def check_jobs(jobs: Any) -> int:
    """``jobs`` as a worker count: ``None`` is every core (:func:`default_jobs`).

    :raises ValueError: unless ``None`` or an integer >= 1, naming ``jobs``.
    """
    if jobs is None:
        return default_jobs()
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 1:
        raise ValueError(f"jobs must be an integer >= 1 (worker processes), got {jobs!r}")
    return int(jobs)


#: relative cost of an episode per baseline, to start the slow ones first in the workers
_EPISODE_COST = {"mpc": 8.0, "mpc_preview": 8.0, "bound": 4.0, "bound_relaxed": 4.0}


def _entry_env(entry: BasePolicy | str, env_kwargs: dict[str, Any]) -> tuple[gym.Env, Any]:
    """The env an entry runs in and its policy (``None``: passive or a bound)."""
    if isinstance(entry, str):
        kwargs = dict(env_kwargs)
        if entry in PREVIEW_BASELINES and not kwargs.get("steering_preview"):
            kwargs["steering_preview"] = PREVIEW_SECONDS
        if entry == "lqg_ff":  # it estimates the state from the noisy sensors
            kwargs["observation"] = "sensors"
        env = gym.make("TruckRoll-v0", **kwargs)
        policy = None
        if entry not in ("passive", "bound", "bound_relaxed"):
            policy = make_baseline(entry, env.unwrapped)
            policy.name = entry
        return env, policy
    return gym.make("TruckRoll-v0", **getattr(entry, "env_kwargs", env_kwargs)), entry


def _run_one(entry: BasePolicy | str, env: gym.Env, policy: Any, case: Case) -> EpisodeResult:
    if entry == "passive":
        return run_passive(env, case)
    if entry in ("bound", "bound_relaxed"):
        return run_bound(env, case, relax_relief=entry == "bound_relaxed")
    assert policy is not None
    return run_episode(env, policy, case)


#: a worker's work (inherited through fork) and its envs and policies, built on first use
_WORK: dict[str, Any] = {}


def _init_worker(policies: Sequence[BasePolicy | str], cases: Sequence[Case],
                 env_kwargs: dict[str, Any]) -> None:  # fmt: skip
    _WORK.clear()
    _WORK.update(policies=policies, cases=cases, env_kwargs=env_kwargs, built={})
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _run_task(task: tuple[int, int]) -> tuple[int, int, EpisodeResult]:
    i, j = task
    built = _WORK["built"]
    entry = _WORK["policies"][i]
    if i not in built:
        built[i] = _entry_env(entry, _WORK["env_kwargs"])
    env, policy = built[i]
    return i, j, _run_one(entry, env, policy, _WORK["cases"][j])


def evaluate(
    policies: Sequence[BasePolicy | str],
    cases: Sequence[Case],
    env_kwargs: dict[str, Any] | None = None,
    progress: bool = False,
    jobs: int | None = 1,
) -> list[EpisodeResult]:
    """Run every policy (objects, or baseline names of :data:`BASELINES`) on every case.

    ``mpc_preview`` and ``lqr_preview`` are given the true steering of the next ``PREVIEW_SECONDS``
    through their env's observation (unless ``env_kwargs`` sets a ``steering_preview``), and
    ``lqg_ff`` the noisy ``"sensors"`` observation (the same episodes: the observation changes
    what a policy sees, not what it meets).

    :param progress: draw a bar over the policies x cases episodes on stderr (stdout, which
        carries the table, is untouched).
    :param jobs: worker processes for the episodes (``None``: every core; 1: this process). The
        workers are forked (each starts with this process's policy objects, so a checkpoint is
        not loaded again); where ``fork`` is not available the episodes run here. The results are
        those of the serial run in its order, to the last digit, but the step times.
    :raises ValueError: an unknown baseline, two policies of one name, or a bad ``jobs``.
    """
    env_kwargs = dict(env_kwargs or {})
    n_jobs = check_jobs(jobs)
    names = [entry if isinstance(entry, str) else getattr(entry, "name", "policy")
             for entry in policies]  # fmt: skip
    if len(set(names)) != len(names):
        raise ValueError(f"two policies share a name (their rows would merge): {names}")
    for entry in policies:
        if isinstance(entry, str) and entry not in BASELINES:
            raise ValueError(f"unknown baseline {entry!r}; valid: {', '.join(BASELINES)}")
    tasks = [(i, j) for i in range(len(policies)) for j in range(len(cases))]
    n_jobs = min(n_jobs, len(tasks))
    if "fork" not in multiprocessing.get_all_start_methods():
        n_jobs = 1
    bar = tqdm(total=len(tasks), desc="evaluation", unit="episode", file=sys.stderr,
               disable=not progress, leave=False, dynamic_ncols=True)  # fmt: skip
    found: dict[tuple[int, int], EpisodeResult] = {}
    with bar:
        if n_jobs <= 1:
            for i, entry in enumerate(policies):
                bar.set_postfix_str(names[i], refresh=False)
                env, policy = _entry_env(entry, env_kwargs)
                for j, case in enumerate(cases):
                    found[i, j] = _run_one(entry, env, policy, case)
                    bar.update()
        else:
            # the slow episodes first, so that no worker is left with a long one at the end
            order = sorted(tasks, key=lambda t: -_EPISODE_COST.get(names[t[0]], 1.0))
            context = multiprocessing.get_context("fork")
            with context.Pool(n_jobs, initializer=_init_worker,
                              initargs=(list(policies), list(cases), env_kwargs)) as pool:  # fmt: skip
                for i, j, result in pool.imap_unordered(_run_task, order, chunksize=1):
                    found[i, j] = result
                    bar.set_postfix_str(names[i], refresh=False)
                    bar.update()
    return [found[t] for t in tasks]


def summarise(results: Sequence[EpisodeResult]) -> list[dict[str, Any]]:
    """One row per policy: means, worst case, counts and the ratio to the bound's mean peak."""
    policies = list(dict.fromkeys(r.policy for r in results))
    bound = [r.peak_R for r in results if r.policy == "bound"]
    bound_mean = float(np.mean(bound)) if bound else float("nan")
    rows = []
    for name in policies:
        rs = [r for r in results if r.policy == name]
        peaks = np.array([r.peak_R for r in rs])
        rows.append({
            "policy": name,
            "episodes": len(rs),
            "mean_peak_R": float(peaks.mean()),
            "worst_peak_R": float(peaks.max()),
            "rollovers": int(sum(r.rollover for r in rs)),
            "violation_episodes": int(sum(r.violation_steps > 0 for r in rs)),
            "mean_peak_roll_deg": float(np.mean([r.peak_roll_deg for r in rs])),
            "lean_before_onset_deg": float(np.mean([r.lean_before_onset_deg for r in rs])),
            "relief_steps": int(sum(r.relief_steps for r in rs)),
            "rms_current_mA": float(np.mean([r.rms_current_mA for r in rs])),
            "rms_current_rate_mA_s": float(np.mean([r.rms_current_rate_mA_s for r in rs])),
            "supply_energy_kJ": float(np.mean([r.hydraulic_energy_J for r in rs])) / 1e3,
            "mean_return": float(np.mean([r.episode_return for r in rs])),
            "peak_R_vs_bound": float(peaks.mean() / bound_mean) if bound else float("nan"),
            **_step_times(rs),
        })  # fmt: skip
    return rows


def _step_times(rs: Sequence[EpisodeResult]) -> dict[str, float]:
    """A policy's inference time over its episodes: mean (over all steps) and worst step (ms),
    and its fallbacks (NaN for a policy without one, or without a time)."""
    timed = [r for r in rs if math.isfinite(r.mean_step_ms)]
    steps = sum(r.steps for r in timed)
    mean = sum(r.mean_step_ms * r.steps for r in timed) / steps if steps else float("nan")
    worst = max((r.max_step_ms for r in timed), default=float("nan"))
    counted = [r.fallbacks for r in rs if math.isfinite(r.fallbacks)]
    fallbacks = float(sum(counted)) if counted and len(counted) == len(rs) else float("nan")
    return {"step_ms_mean": float(mean), "step_ms_worst": float(worst), "fallbacks": fallbacks}


_COLUMNS = [
    ("policy", "policy", "{}"),
    ("mean_peak_R", "mean peak abs(R)", "{:.3f}"),
    ("worst_peak_R", "worst peak abs(R)", "{:.3f}"),
    ("rollovers", "rollovers", "{}"),
    ("violation_episodes", "stop-contact episodes", "{}"),
    ("mean_peak_roll_deg", "peak roll (deg)", "{:.2f}"),
    ("lean_before_onset_deg", "lean before onset (deg)", "{:.2f}"),
    ("relief_steps", "relief steps", "{}"),
    ("rms_current_mA", "rms current (mA)", "{:.2f}"),
    ("rms_current_rate_mA_s", "rms current rate (mA/s)", "{:.0f}"),
    ("supply_energy_kJ", "supply energy (kJ)", "{:.1f}"),
    ("mean_return", "mean return", "{:.1f}"),
    ("peak_R_vs_bound", "peak / bound", "{:.2f}"),
    ("step_ms_mean", "step ms mean", "{:.3f}"),
    ("step_ms_worst", "step ms worst", "{:.2f}"),
    ("fallbacks", "fallbacks", "{:.0f}"),
]


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """The summary as a markdown table (NaN shown as a dash)."""

    def fmt(value: Any, spec: str) -> str:
        if isinstance(value, float) and not np.isfinite(value):
            return "-"
        return spec.format(value)

    head = "| " + " | ".join(title for _, title, _ in _COLUMNS) + " |"
    rule = "|" + "|".join("---" for _ in _COLUMNS) + "|"
    body = ["| " + " | ".join(fmt(r[k], s) for k, _, s in _COLUMNS) + " |" for r in rows]
    return "\n".join([head, rule, *body])


def write_outputs(results: Sequence[EpisodeResult], rows: Sequence[dict[str, Any]], out: Path,
                  plot_cases: Sequence[str] = ()) -> None:  # fmt: skip
    """``summary.csv``, ``episodes.csv``, ``evaluation.json`` and ``history_<case>.png``."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "summary.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    episode_rows = [{k: v for k, v in asdict(r).items() if k != "history"} for r in results]
    with open(out / "episodes.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(episode_rows[0]))
        writer.writeheader()
        writer.writerows(episode_rows)
    with open(out / "evaluation.json", "w") as f:
        json.dump({"summary": rows, "episodes": episode_rows}, f, indent=2, default=float)
    for case in plot_cases:
        plot_case(results, case, out / f"history_{case}.png")


def plot_case(results: Sequence[EpisodeResult], case: str, path: Path) -> None:
    """Steering, R_f, R_r, body roll and front-axle current of every policy on one case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # the relaxed bound's free pressure resets are not a physical trajectory: not plotted
    rs = [r for r in results if r.case == case and r.policy != "bound_relaxed"]
    if not rs:
        raise ValueError(f"no results for case {case!r}")
    fig, axes = plt.subplots(5, 1, figsize=(8, 10.5), sharex=True)
    ref = max(rs, key=lambda r: len(r.history["t"])).history  # a lift-off cuts its trace short
    axes[0].plot(ref["t"], np.asarray(ref["delta_f"]) / DEG, "k")
    axes[0].set_ylabel("steering (deg)")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    # policies that coincide (zero current and LQR, a residual and its base) must stay visible:
    # each has its own colour and dash pattern, and earlier ones are drawn wider underneath
    dashes = ("-", "--", "-.", ":", (0, (6, 2, 1, 2, 1, 2)), (0, (1, 1)))
    for k, r in enumerate(rs):
        h = r.history
        style = {"color": colours[k % len(colours)], "ls": dashes[k % len(dashes)],
                 "lw": max(2.8 - 0.4 * k, 1.0), "label": r.policy}  # fmt: skip
        axes[1].plot(h["t"], h["R_f"], **style)
        axes[2].plot(h["t"], h["R_r"], **style)
        axes[3].plot(h["t"], np.asarray(h["phi"]) / DEG, **style)
        if r.policy != "passive":
            currents = np.asarray(h["currents"])
            # the antisymmetric part of the front axle, (i_fr - i_fl) / 2, in mA
            axes[4].plot(h["t"], (currents[:, 1] - currents[:, 0]) / 2 * 1e3, **style)
    labels = ("R_f", "R_r", "body roll (deg)", "front axle current (mA)")
    for ax, label in zip(axes[1:], labels, strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1:3]:
        ax.axhline(1.0, color="r", lw=0.8, ls="--")
        ax.axhline(-1.0, color="r", lw=0.8, ls="--")
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"case {case}: lower |R| is better; a trace that stops early is a lift-off "
                 "(red dashes: |R| = 1)", fontsize=10)
    # the legend sits above the panels, off the data
    handles, names = axes[1].get_legend_handles_labels()
    fig.legend(handles, names, loc="upper center", bbox_to_anchor=(0.5, 0.97), ncol=3,
               fontsize=8, frameon=False, handlelength=3.5)  # fmt: skip
    fig.tight_layout(rect=(0, 0, 1, 0.935))
    fig.savefig(path, dpi=90)
    plt.close(fig)


def evaluate_paths(
    paths: Sequence[str],
    out: Path | None = None,
    cases: Sequence[str] | None = None,
    baselines: Sequence[str] = BASELINES,
    plot_cases: Sequence[str] = (),
    env_kwargs: dict[str, Any] | None = None,
    device: str = "cpu",
    trusted: bool = False,
    progress: bool = False,
    n_resamples: int = N_RESAMPLES,
    bootstrap_seed: int = BOOTSTRAP_SEED,
    model: str = "best",
    jobs: int | None = None,
) -> list[dict[str, Any]]:
    """Load checkpoints, evaluate them with the baselines, print and write the results, then
    the checkpoints grouped by configuration over their seeds (:mod:`agents.evaluation.seeds`).

    :param model: which model of each run folder: ``"best"`` (``best_model.zip``, the best
        evaluation during training) or ``"final"`` (the model at the end of training).

    :param plot_cases: cases to plot (with ``out``); each must be among the cases run.
    :param progress: a bar over the episodes on stderr while they run (see :func:`evaluate`).
    :param trusted: the checkpoints may be read with pickle (old ``.pkl`` statistics, zip fields
        that cannot be rebuilt): only for files from a trusted source, since a pickle can run code.
    :param n_resamples: the bootstrap resamples of the seeds' intervals.
    :param bootstrap_seed: the seed of those resamples.
    :param jobs: worker processes for the episodes (``None``: every core; :func:`evaluate`).
    """
    check_resamples(n_resamples)
    check_jobs(jobs)
    selected = suite(list(cases) if cases else None)
    names = [c.name for c in selected]
    not_run = [c for c in plot_cases if c not in names]
    if not_run:
        raise ValueError(f"cannot plot {', '.join(not_run)}: not among the cases run "
                         f"({', '.join(names)})")  # fmt: skip
    checkpoints = [CheckpointPolicy(p, device=device, env_kwargs=env_kwargs, trusted=trusted,
                                    model=model) for p in paths]  # fmt: skip
    tandem = [c.name for c in checkpoints if c.env_id != "TruckRoll-v0"]
    if tandem:
        raise ValueError(f"{', '.join(tandem)}: trained on TruckRollTandem-v0, which has its own "
                         f"suite: python -m agents.evaluation.tandem suite --runs ...")  # fmt: skip
    policies: list[BasePolicy | str] = [*checkpoints, *baselines]
    results = evaluate(policies, selected, env_kwargs, progress=progress, jobs=jobs)
    rows = summarise(results)
    print(f"evaluation suite: {len(selected)} cases ({', '.join(names)})")
    print(markdown_table(rows))
    dt = gym.make("TruckRoll-v0", **dict(env_kwargs or {})).unwrapped.config.dt
    print(f"step ms: CPU time of a step's predict, mean and worst, against the control period of "
          f"{1e3 * dt:g} ms; fallbacks: steps an MPC's solve did not converge in its bound")
    if out is not None:
        write_outputs(results, rows, Path(out), plot_cases)
        print(f"wrote {out}/summary.csv, episodes.csv, evaluation.json")
    report_seeds(checkpoints, results, rows, out, n_resamples, bootstrap_seed)
    return rows


