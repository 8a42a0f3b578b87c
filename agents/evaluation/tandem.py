"""TruckRollTandem-v0's baselines on a fixed suite, and the trade-off of its linear controllers.

    python -m agents.evaluation.tandem suite [--runs RUN ...] [--cases dlc_80_C ...] [--out DIR]
    python -m agents.evaluation.tandem pareto --out DIR [--runs RUN ...] [--comfort-weights 0 0.02 ...]
    python -m agents.evaluation.tandem tune

**The suite** (:data:`TANDEM_SUITE`): the double lane change at 60 and 80 km/h and the fishhook
at 80 km/h, each on an ISO 8608 class B and class C road, every case at its standard test's
nominal shape with a fixed steering amplitude: the one that gives the closed valves a peak
``max_i |R_i|`` of :data:`TARGET_PEAK_R` on a flat road (the env's calibration at
``target_peak_load_transfer=0.6``, read off and fixed, so that the passive truck meets the same
steering; the road adds to the peak). Seeds from :data:`TANDEM_SEED_BASE` = 11 000, disjoint from every training seed (below
10 000) and from ``TruckRoll-v0``'s suite (10 000-10 109); the B and C cases of a manoeuvre
share a seed, so their roads have the same phases and differ by the class's factor 2 only
(the env's class option keeps the other draws). Every policy meets the same episodes.

**Metrics** per policy (:func:`summarise`): mean over the cases of the episode's peak
``max_i |R_i|`` (``info["episode_peak_R"]``; an episode that lifts a wheel ends there, its peak
>= 1), mean ISO 2631-1 total value ``a_v`` at the seat over the episode (``info["a_v"]`` at its
last step, axes y, z, roll; m/s^2), the steps with a relief valve open (``relief_active``), the
steps on a bump stop (``travel_violation``), the rollovers (lift-offs) and the mean return.

**The baselines** (:data:`agents.controllers.registry.TANDEM_BASELINES`): ``passive`` (no
actuators: the env made with ``actuated=False``), ``zero`` (valves closed), ``lqr``, ``lqr_ff``
(:mod:`agents.controllers.tandem_lqr`, designed at :data:`DESIGN_CURRENT_WEIGHT`, the rest the
env's reward weights).

**Trained policies** (``--runs``): run folders or model zips of ``train.py --env
TruckRollTandem-v0`` (:class:`agents.learning.checkpoint.CheckpointPolicy`, its best model unless
``--model final``), each in the env it was trained with (its interface arguments), on the same
episodes. Runs of one configuration trained with different seeds (:mod:`agents.evaluation.seeds`'
grouping) get a row of their own: the mean over the seeds of the mean peak and of the mean
``a_v``, each with its 95 % percentile bootstrap interval over the seeds (whole seeds drawn).

**The Pareto front** (``pareto``): each linear controller over the comfort weight ``w_c`` (the
rollover weight ``w_R`` 1, the current weight :data:`DESIGN_CURRENT_WEIGHT`), its mean peak
``|R|`` against its mean ``a_v`` on the suite, with passive and closed valves beside them:
``tandem_pareto.png`` and ``pareto.json`` in ``--out``; ``--runs`` adds the trained policies, one
point per seed group, labelled with the reward's comfort weight they trained on.

**Tuning** (``tune``): the current weight of the default designs, on the suite's cases at
training seeds (:data:`TUNING_SEED_BASE`), never on the suite's.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import truckroll_env  # noqa: F401  (registers TruckRollTandem-v0)
from agents.controllers.policy import BasePolicy
from agents.controllers.registry import (
    TANDEM_BASELINES,
    TANDEM_ENV_KWARGS,
    TANDEM_LINEAR_BASELINES,
    make_tandem_baseline,
)
from agents.controllers.tandem_lqr import DEFAULT_CURRENT_WEIGHT
from agents.evaluation.suite import EVAL_SEED_BASE, Case
from truckroll_env.core import rollout
from truckroll_env.manoeuvres import nominal_shape

ENV_ID = "TruckRollTandem-v0"
#: the tandem suite's seeds: above TruckRoll-v0's suite (10 000-10 109), above every training seed
TANDEM_SEED_BASE = EVAL_SEED_BASE + 1000
#: the tuning sweep's seeds: training seeds (below EVAL_SEED_BASE), the same cases otherwise
TUNING_SEED_BASE = 1000
#: zero-current peak max_i |R_i| on a flat road that set each case's amplitude (assumed: on
#: class C the road brings the closed valves near lift-off)
TARGET_PEAK_R = 0.6
#: (name, manoeuvre, speed km/h, steering amplitude deg) of the suite, each on class B and C; the
#: amplitude is the env's calibration to TARGET_PEAK_R with actuators at zero current, flat road
#: (``reset(options={"target_peak_load_transfer": 0.6, ...})``, ``info["amplitude_deg"]``)
_MANOEUVRES: tuple[tuple[str, str, float, float], ...] = (
    ("dlc_60", "dlc", 60.0, 5.023),
    ("dlc_80", "dlc", 80.0, 3.286),
    ("fishhook_80", "fishhook", 80.0, 1.957),
)
ROAD_CLASSES: tuple[str, ...] = ("B", "C")
#: the current weight w_i of the default LQR designs (tuned by ``tune``); the others are the env's
DESIGN_CURRENT_WEIGHT = DEFAULT_CURRENT_WEIGHT
#: the comfort weights w_c (s^4/m^2) of the Pareto sweep
PARETO_COMFORT_WEIGHTS: tuple[float, ...] = (0.0, 0.002, 0.005, 0.01, 0.02, 0.05, 0.2)
TUNING_CURRENT_WEIGHTS: tuple[float, ...] = (0.01, 0.1, 1.0, 3.0, 10.0, 30.0, 100.0)
#: the per-policy metrics of :func:`summarise`
METRICS: tuple[str, ...] = ("peak_R", "a_v", "relief_steps", "stop_steps", "rollovers",
                            "return")  # fmt: skip


def tandem_cases(seed_base: int = TANDEM_SEED_BASE) -> tuple[Case, ...]:
    """The suite's cases with seeds from ``seed_base`` (one seed per manoeuvre and speed).

    :param seed_base: the first seed (:data:`TANDEM_SEED_BASE` for the suite,
        :data:`TUNING_SEED_BASE` for tuning).
    """
    cases = []
    for k, (name, manoeuvre, speed, amplitude) in enumerate(_MANOEUVRES):
        for road_class in ROAD_CLASSES:
            options = (("manoeuvre", manoeuvre), ("shape", nominal_shape(manoeuvre)),
                       ("speed_kmh", speed), ("amplitude_deg", amplitude),
                       ("road_class", road_class))  # fmt: skip
            cases.append(Case(f"{name}_{road_class}", seed_base + k, manoeuvre, speed, amplitude,
                              extra_options=options))  # fmt: skip
    return tuple(cases)


TANDEM_SUITE: tuple[Case, ...] = tandem_cases()


def select_cases(names: Sequence[str] | None) -> tuple[Case, ...]:
    """The suite, or its named subset.

    :raises ValueError: an unknown case name, listing the valid ones.
    """
    if not names:
        return TANDEM_SUITE
    by_name = {c.name: c for c in TANDEM_SUITE}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise ValueError(f"unknown case {', '.join(map(repr, unknown))}; valid cases: "
                         f"{', '.join(by_name)}")  # fmt: skip
    return tuple(by_name[n] for n in names)


def make_env(name: str) -> gym.Env:
    """The env a tandem baseline runs in (``passive``: without actuators)."""
    return gym.make(ENV_ID, **TANDEM_ENV_KWARGS.get(name, {}))


def baseline(name: str, env: gym.Env, **weights: float | None) -> BasePolicy:
    """A tandem baseline for ``env`` (the linear ones' design weights by keyword)."""
    return make_tandem_baseline(name, env.unwrapped, **weights)


def run_case(env: gym.Env, policy: BasePolicy, case: Case) -> dict[str, Any]:
    """One case through the env (TimeLimit included): its metrics.

    :return: ``case``, ``peak_R`` (-), ``a_v`` (m/s^2), ``relief_steps``, ``stop_steps``,
        ``rollover``, ``steps``, ``return``.
    """
    traj = rollout(env, policy, case.seed, case.options)
    return {
        "case": case.name,
        "peak_R": float(traj["episode_peak_R"][-1]),
        "a_v": float(traj["a_v"][-1]),
        "relief_steps": int(traj["relief_active"].sum()),
        "stop_steps": int(traj["travel_violation"].sum()),
        "rollover": bool(traj["lift_off"].any()),
        "steps": int(traj.steps),
        "return": float(traj["reward"].sum()),
    }


def summarise(episodes: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Mean peak ``|R|``, mean ``a_v`` and mean return; relief and stop steps and rollovers summed."""
    return {
        "peak_R": float(np.mean([e["peak_R"] for e in episodes])),
        "a_v": float(np.mean([e["a_v"] for e in episodes])),
        "relief_steps": int(sum(e["relief_steps"] for e in episodes)),
        "stop_steps": int(sum(e["stop_steps"] for e in episodes)),
        "rollovers": int(sum(e["rollover"] for e in episodes)),
        "return": float(np.mean([e["return"] for e in episodes])),
    }


def evaluate_policy(name: str, cases: Sequence[Case], **weights: float | None) -> dict[str, Any]:
    """A tandem baseline on ``cases``: its episodes and their summary.

    :param name: a tandem baseline (:data:`TANDEM_BASELINES`).
    :param cases: the cases.
    :param weights: the linear baselines' design weights.
    """
    env = make_env(name)
    policy = baseline(name, env, **weights)
    episodes = [run_case(env, policy, case) for case in cases]
    env.close()
    return {"policy": name, "weights": _weights_label(name, policy), "episodes": episodes,
            **summarise(episodes)}  # fmt: skip


def evaluate_checkpoint(path: str, cases: Sequence[Case], model: str = "best",
                        trusted: bool = False) -> dict[str, Any]:  # fmt: skip
    """A trained policy (run folder or zip of ``TruckRollTandem-v0``) on ``cases``, in the env it
    was trained with: its episodes and their summary.

    :raises ValueError: a checkpoint that is not a TruckRollTandem-v0 policy, or unreadable.
    """
    from agents.learning.checkpoint import CheckpointPolicy

    policy = CheckpointPolicy(path, trusted=trusted, model=model)
    if policy.env_id != ENV_ID:
        raise ValueError(f"{policy.name}: trained on {policy.env_id}, not {ENV_ID} (its suite is "
                         f"python -m agents.evaluation)")  # fmt: skip
    env = gym.make(ENV_ID, **policy.env_kwargs)
    episodes = [run_case(env, policy, case) for case in cases]
    env.close()
    config = policy.files.config
    weights = (config.get("env_kwargs") or {}).get("reward_weights")
    return {"policy": policy.name, "weights": _trained_weights_label(weights),
            "comfort": _trained_comfort(weights), "episodes": episodes, "checkpoint": policy,
            **summarise(episodes)}  # fmt: skip


def _trained_comfort(weights: Any) -> float:
    from truckroll_env.tandem.reward import TandemRewardWeights

    if isinstance(weights, dict) and "comfort" in weights:
        return float(weights["comfort"])
    return float(TandemRewardWeights().comfort)


def _trained_weights_label(weights: Any) -> str:
    return f"trained w_c={_trained_comfort(weights):g}"


def seed_groups(rows: Sequence[dict[str, Any]], n_resamples: int = 2000,
                seed: int = 0) -> list[dict[str, Any]]:  # fmt: skip
    """The trained rows grouped by configuration (their seeds apart), each group's mean peak and
    mean ``a_v`` over its seeds with 95 % percentile bootstrap intervals (whole seeds drawn,
    :func:`agents.evaluation.seeds.bootstrap_seed_scores`; no interval for one seed)."""
    from agents.evaluation.seeds import (
        CONFIDENCE,
        bootstrap_seed_scores,
        config_key,
        group_name,
        group_title,
        run_info,
    )

    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(group_name(config_key(run_info(row["checkpoint"]))), []).append(row)
    out = []
    tail = 100 * (1 - CONFIDENCE) / 2
    for members in groups.values():
        title = group_title(run_info(members[0]["checkpoint"]))
        stats: dict[str, Any] = {"policy": f"{title} ({len(members)} seeds)",
                                 "weights": members[0]["weights"], "seeds": len(members),
                                 "comfort": members[0]["comfort"],
                                 "members": [m["policy"] for m in members]}  # fmt: skip
        for metric in ("peak_R", "a_v"):
            cells = np.array([[[e[metric]] for e in m["episodes"]] for m in members])
            stats[metric] = float(cells.mean(axis=(1, 2)).mean())
            if len(members) > 1:
                boot = bootstrap_seed_scores(cells, n_resamples, seed).mean(axis=1)
                lo, hi = np.percentile(boot, [tail, 100 - tail])
                stats[f"{metric}_ci"] = (float(lo), float(hi))
            else:
                stats[f"{metric}_ci"] = (float("nan"), float("nan"))
        for key in ("relief_steps", "stop_steps", "rollovers"):
            stats[key] = int(sum(m[key] for m in members))
        stats["return"] = float(np.mean([m["return"] for m in members]))
        out.append(stats)
    return out


def seeds_table(groups: Sequence[dict[str, Any]]) -> str:
    """A markdown table of the seed groups: mean [95 % interval] of peak and ``a_v``."""
    lines = ["| trained policy | reward | seeds | mean peak abs(R) [95 % CI] | mean a_v m/s^2 "
             "[95 % CI] | relief steps | stop steps | rollovers |",
             "|---|---|--:|--:|--:|--:|--:|--:|"]  # fmt: skip
    for g in groups:
        cells = []
        for metric, digits in (("peak_R", 4), ("a_v", 3)):
            lo, hi = g[f"{metric}_ci"]
            ci = "" if np.isnan(lo) else f" [{lo:.{digits}f}, {hi:.{digits}f}]"
            cells.append(f"{g[metric]:.{digits}f}{ci}")
        lines.append(f"| {g['policy']} | {g['weights']} | {g['seeds']} | {cells[0]} | {cells[1]} | "
                     f"{g['relief_steps']} | {g['stop_steps']} | {g['rollovers']} |")  # fmt: skip
    return "\n".join(lines)


def _weights_label(name: str, policy: Any) -> str:
    w = getattr(policy, "weights", None)
    if w is None:
        return "-"
    return f"w_R={w.load_transfer:g} w_c={w.comfort:g} w_i={w.current:g}"


def table(rows: Sequence[dict[str, Any]]) -> str:
    """A markdown table of summaries."""
    lines = ["| policy | weights | mean peak abs(R) | mean a_v m/s^2 | relief steps | stop steps "
             "| rollovers | mean return |",
             "|---|---|--:|--:|--:|--:|--:|--:|"]  # fmt: skip
    for r in rows:
        lines.append(f"| {r['policy']} | {r['weights']} | {r['peak_R']:.4f} | {r['a_v']:.4f} | "
                     f"{r['relief_steps']} | {r['stop_steps']} | {r['rollovers']} | "
                     f"{r['return']:.2f} |")  # fmt: skip
    return "\n".join(lines)


def case_table(rows: Sequence[dict[str, Any]]) -> str:
    """Peak ``|R|`` / ``a_v`` per case and policy."""
    cases = [e["case"] for e in rows[0]["episodes"]]
    lines = ["| policy | " + " | ".join(cases) + " |", "|---|" + "--:|" * len(cases)]
    for r in rows:
        cells = [f"{e['peak_R']:.3f} / {e['a_v']:.2f}{' (lift-off)' if e['rollover'] else ''}"
                 for e in r["episodes"]]  # fmt: skip
        lines.append(f"| {r['policy']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run_suite(cases: Sequence[Case], names: Sequence[str] = tuple(TANDEM_BASELINES)) -> list[dict]:
    """Every named baseline on ``cases``, in order.

    :raises ValueError: an unknown baseline name.
    """
    for name in names:
        if name not in TANDEM_BASELINES:
            raise ValueError(f"unknown tandem baseline {name!r}; valid tandem baselines: "
                             f"{', '.join(TANDEM_BASELINES)}")  # fmt: skip
    return [evaluate_policy(name, cases) for name in names]


def compare_run(path: str, out: Path | None = None, model: str = "best") -> list[dict[str, Any]]:
    """A trained policy beside every tandem baseline on the suite (``train.py``'s closing
    comparison): the table printed, and ``suite.json`` written to ``out``."""
    rows = [evaluate_checkpoint(path, TANDEM_SUITE, model), *run_suite(TANDEM_SUITE)]
    print(f"TruckRollTandem-v0 suite: {len(TANDEM_SUITE)} cases")
    print(table(rows))
    if out is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "suite.json").write_text(json.dumps(_strip(rows), indent=2))
    return rows


def run_pareto(cases: Sequence[Case], comfort_weights: Sequence[float],
               current: float = DESIGN_CURRENT_WEIGHT) -> dict[str, Any]:  # fmt: skip
    """The linear controllers over the comfort weight, passive and closed valves beside them."""
    result: dict[str, Any] = {"cases": [c.name for c in cases], "current": current,
                              "references": run_suite(cases, ("passive", "zero"))}  # fmt: skip
    for name in TANDEM_LINEAR_BASELINES:
        result[name] = [evaluate_policy(name, cases, comfort=w, current=current)
                        for w in comfort_weights]  # fmt: skip
    return result


def plot_pareto(result: dict[str, Any], path: Path) -> None:
    """Mean peak ``|R|`` against mean ``a_v``: each linear controller's curve over ``w_c``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    for name, marker in zip(TANDEM_LINEAR_BASELINES, ("o", "s"), strict=True):
        rows = result[name]
        x = [r["a_v"] for r in rows]
        y = [r["peak_R"] for r in rows]
        ax.plot(x, y, marker=marker, label=f"{name} (w_c swept)")
        for r, xi, yi in zip(rows, x, y, strict=True):
            w_c = r["weights"].split("w_c=")[1].split()[0]
            ax.annotate(w_c, (xi, yi), textcoords="offset points", xytext=(4, 4), fontsize=7)
    trained = sorted(result.get("trained") or [], key=lambda g: g["comfort"])
    if trained:  # one point per seed group, its intervals over the seeds as error bars
        x = np.array([g["a_v"] for g in trained])
        y = np.array([g["peak_R"] for g in trained])
        xerr = np.array([[g["a_v"] - g["a_v_ci"][0], g["a_v_ci"][1] - g["a_v"]] for g in trained]).T
        yerr = np.array([[g["peak_R"] - g["peak_R_ci"][0], g["peak_R_ci"][1] - g["peak_R"]]
                         for g in trained]).T  # fmt: skip
        ax.errorbar(x, y, xerr=np.nan_to_num(xerr), yerr=np.nan_to_num(yerr), marker="D", ls="none",
                    capsize=3, label="trained (reward's w_c; 95 % CI over seeds)")  # fmt: skip
        for g, xi, yi in zip(trained, x, y, strict=True):
            ax.annotate(f"{g['comfort']:g}", (xi, yi), textcoords="offset points",
                        xytext=(4, -10), fontsize=7)  # fmt: skip
    for ref, marker in zip(result["references"], ("^", "v"), strict=True):
        label = {"passive": "passive (no actuators)", "zero": "closed valves"}[ref["policy"]]
        ax.plot([ref["a_v"]], [ref["peak_R"]], marker=marker, ls="none", ms=9, label=label)
    ax.set_xlabel("mean ISO 2631-1 total value a_v at the seat (m/s^2)")
    ax.set_ylabel("mean peak max_i |R_i|")
    ax.set_title(f"TruckRollTandem-v0: rollover risk against comfort\n{len(result['cases'])} suite "
                 f"cases, w_R = 1, w_i = {result['current']:g}; labels: w_c (s^4/m^2)",
                 fontsize=9)  # fmt: skip
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def pareto_table(result: dict[str, Any]) -> str:
    rows = list(result["references"])
    for name in TANDEM_LINEAR_BASELINES:
        rows += result[name]
    return table(rows)


def _strip(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows as JSON takes them (a trained row's policy object left out)."""
    return [{k: v for k, v in r.items() if k != "checkpoint"} for r in rows]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.evaluation.tandem",
                                     description="TruckRollTandem-v0's baselines on its fixed "
                                                 "suite, and their rollover-comfort trade-off")  # fmt: skip
    sub = parser.add_subparsers(dest="command", required=True)
    p_suite = sub.add_parser("suite", help="the baselines on the fixed suite")
    p_suite.add_argument("--cases", nargs="*", default=None)
    p_suite.add_argument("--baselines", nargs="*", default=list(TANDEM_BASELINES))
    p_suite.add_argument("--out", type=Path, default=None, help="folder for suite.json")
    p_suite.add_argument("--runs", nargs="*", default=[], metavar="RUN",
                         help="trained policies (run folders or model zips of TruckRollTandem-v0)")
    p_suite.add_argument("--model", choices=("best", "final"), default="best",
                         help="of a run folder: its best or its final model")
    p_par = sub.add_parser("pareto", help="the linear controllers over the comfort weight")
    p_par.add_argument("--out", type=Path, required=True,
                       help="folder for tandem_pareto.png and pareto.json")
    p_par.add_argument("--cases", nargs="*", default=None)
    p_par.add_argument("--comfort-weights", nargs="*", type=float,
                       default=list(PARETO_COMFORT_WEIGHTS), help="w_c values (s^4/m^2)")
    p_par.add_argument("--current", type=float, default=DESIGN_CURRENT_WEIGHT,
                       help="the designs' current weight w_i")
    p_par.add_argument("--runs", nargs="*", default=[], metavar="RUN",
                       help="trained policies to add (one point per seed group)")
    p_par.add_argument("--model", choices=("best", "final"), default="best")
    sub.add_parser("tune", help="the default designs' current weight, on training seeds")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    try:
        if args.command == "suite":
            cases = select_cases(args.cases)
            trained = [evaluate_checkpoint(r, cases, args.model) for r in args.runs]
            rows = [*trained, *run_suite(cases, args.baselines)]
            print(f"{len(cases)} cases (seeds {sorted({c.seed for c in cases})})")
            print(table(rows))
            print()
            print("peak max_i |R_i| / a_v (m/s^2) per case:")
            print(case_table(rows))
            groups = seed_groups(trained)
            if groups:
                print()
                print("trained policies over their seeds (95 % bootstrap intervals):")
                print(seeds_table(groups))
            if args.out is not None:
                args.out.mkdir(parents=True, exist_ok=True)
                (args.out / "suite.json").write_text(json.dumps(_strip(rows), indent=2))
                (args.out / "seeds.json").write_text(json.dumps(groups, indent=2))
        elif args.command == "pareto":
            cases = select_cases(args.cases)
            result = run_pareto(cases, args.comfort_weights, args.current)
            trained = [evaluate_checkpoint(r, cases, args.model) for r in args.runs]
            result["trained"] = seed_groups(trained)
            print(pareto_table(result))
            if result["trained"]:
                print()
                print(seeds_table(result["trained"]))
            args.out.mkdir(parents=True, exist_ok=True)
            plot_pareto(result, args.out / "tandem_pareto.png")
            (args.out / "pareto.json").write_text(json.dumps(result, indent=2))
            print(f"wrote {args.out / 'tandem_pareto.png'}")
        else:
            cases = tandem_cases(TUNING_SEED_BASE)
            rows = run_suite(cases, ("passive", "zero"))
            rows += [evaluate_policy(name, cases, current=w)
                     for name in TANDEM_LINEAR_BASELINES for w in TUNING_CURRENT_WEIGHTS]  # fmt: skip
            print(f"tuning on seeds {sorted({c.seed for c in cases})} (training seeds)")
            print(table(rows))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wall time {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
