"""The MPC measurement of ``docs/mpc.md``: ``python -m agents.evaluation.baselines mpc [--suite]``.

Zero current, LQR-FF, ``mpc``, ``mpc_preview`` and the clairvoyant bound on two cases (or, with
``--suite``, the evaluation suite's 18), with the MPCs' solve times and OSQP statuses; its
horizon and peak weight are the knobs the defaults of :mod:`agents.controllers.mpc` were chosen
with.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from agents.controllers.mpc import HORIZON_S, PEAK_WEIGHT, MPCPolicy, make_mpc
from truckroll_env import simulation as sim

#: the cases of docs/mpc.md: (label, reset seed, reset options)
MEASURE_CASES: tuple[tuple[str, int, dict[str, Any]], ...] = (
    ("dlc_80", 10002, {"manoeuvre": "dlc", "speed_kmh": 80.0, "amplitude_deg": 2.2}),
    ("fishhook_80", 10005, {"manoeuvre": "fishhook", "speed_kmh": 80.0, "amplitude_deg": 1.9}),
)


def run_case(env: Any, policy: Any, seed: int, options: dict[str, Any]) -> dict[str, Any]:
    """One episode: peak ``max(|R_f|, |R_r|)``, travel-violation and relief steps, lift-off."""
    obs, _ = env.reset(seed=seed, options=options)
    if hasattr(policy, "reset"):
        policy.reset()
    peak, violations, relief, steps, lift_off = 0.0, 0, 0, 0, False
    while True:
        action, _ = policy.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        peak = max(peak, abs(info["R_f"]), abs(info["R_r"]))
        violations += int(info["travel_violation"])
        relief += int(info["relief_active"])
        lift_off = lift_off or bool(info["lift_off"])
        steps += 1
        if terminated or truncated:
            break
    return {"peak": peak, "violation_steps": violations, "relief_steps": relief,
            "lift_off": lift_off, "steps": steps}  # fmt: skip


def measure(
    horizon_s: float = HORIZON_S,
    preview_s: float = 1.0,
    log: Any = None,
    bound: bool = True,
    cases: Sequence[tuple[str, int, dict[str, Any]]] = MEASURE_CASES,
    **kwargs: Any,
) -> list[dict[str, Any]]:
    """Zero current, LQR-FF, ``mpc``, ``mpc_preview`` and the clairvoyant bound
    (:func:`agents.bounds.clairvoyant.clairvoyant_bound`, predicted peak over the episode) on :data:`MEASURE_CASES`.

    :param horizon_s: the MPC horizon (s).
    :param preview_s: the preview of ``mpc_preview`` (s): its env is made with it.
    :param log: a text stream for progress lines (None: silent).
    :param bound: add the clairvoyant bound's row per case.
    :param cases: ``(label, seed, options)`` per case (default :data:`MEASURE_CASES`).
    :param kwargs: further :class:`MPCPolicy` arguments.
    """
    import gymnasium as gym

    import truckroll_env  # noqa: F401 (registers TruckRoll-v0)
    from agents.controllers.registry import make_baseline

    env = gym.make("TruckRoll-v0")
    env_preview = gym.make("TruckRoll-v0", steering_preview=preview_s)
    rows: list[dict[str, Any]] = []
    for label, seed, options in cases:
        entries = [
            ("zero", env, make_baseline("zero", env.unwrapped)),
            ("lqr_ff", env, make_baseline("lqr_ff", env.unwrapped)),
            ("mpc", env, make_mpc(env, False, horizon_s=horizon_s, **kwargs)),
            ("mpc_preview", env_preview,
             make_mpc(env_preview, True, horizon_s=horizon_s, **kwargs)),
        ]  # fmt: skip
        for name, case_env, policy in entries:
            start = time.perf_counter()
            row = {"case": label, "policy": name, **run_case(case_env, policy, seed, options)}
            if isinstance(policy, MPCPolicy):
                row.update(policy.solve_time_stats())
                row["statuses"] = dict(policy.statuses)
                row["solve_times"] = list(policy.solve_times)
            rows.append(row)
            if log is not None:
                print(f"{label} {name}: peak {row['peak']:.4f} "
                      f"({time.perf_counter() - start:.1f} s)", file=log, flush=True)  # fmt: skip
        if bound:
            from agents.bounds.clairvoyant import clairvoyant_bound  # HiGHS only when asked for

            env.reset(seed=seed, options=options)
            core = env.unwrapped
            steps = getattr(env.spec, "max_episode_steps", None) or 500  # the TimeLimit's
            result = clairvoyant_bound(core.episode, core.config, steps=steps)
            # its predicted peak: the LP holds the travel limit and keeps the relief valves shut
            rows.append({"case": label, "policy": "bound (clairvoyant LP)", "peak": result.peak,
                         "violation_steps": "-", "relief_steps": "-", "lift_off": False,
                         "steps": steps})  # fmt: skip
    env.close()
    env_preview.close()
    return rows


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """The rows of :func:`measure` as a markdown table."""
    lines = [
        "| case | policy | peak max abs(R) | vs zero | travel-violation steps | relief steps "
        "| solve ms mean / median / max |",
        "|---|---|---|---|---|---|---|",
    ]
    zero = {r["case"]: r["peak"] for r in rows if r["policy"] == "zero"}
    for r in rows:
        change = 100 * (r["peak"] / zero[r["case"]] - 1) if r["case"] in zero else math.nan
        times = (f"{r['mean_ms']:.1f} / {r['median_ms']:.1f} / {r['max_ms']:.1f}"
                 if "mean_ms" in r else "-")  # fmt: skip
        lines.append(
            f"| {r['case']} | {r['policy']} | {r['peak']:.4f}{' (lift-off)' if r['lift_off'] else ''} "
            f"| {change:+.1f} % | {r['violation_steps']} | {r['relief_steps']} | {times} |"
        )
    return "\n".join(lines)


def format_summary(rows: Sequence[dict[str, Any]]) -> str:
    """Per policy over all cases of :func:`measure`: mean peak, lift-offs, limit steps, solve time."""
    lines = [
        "| policy | cases | mean peak max abs(R) | lift-offs | travel-violation steps | relief steps "
        "| solve ms mean / median / max | OSQP statuses |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in dict.fromkeys(r["policy"] for r in rows):
        group = [r for r in rows if r["policy"] == name]
        peak = np.mean([r["peak"] for r in group])
        lifts = sum(bool(r["lift_off"]) for r in group)
        counts = [
            str(sum(r[key] for r in group)) if all(isinstance(r[key], int) for r in group) else "-"
            for key in ("violation_steps", "relief_steps")
        ]
        times, statuses = "-", "-"
        if all("solve_times" in r for r in group):
            t = 1e3 * np.concatenate([r["solve_times"] for r in group])
            times = f"{t.mean():.1f} / {np.median(t):.1f} / {t.max():.1f}"
            total: dict[str, int] = {}
            for r in group:
                for key, n in r["statuses"].items():
                    total[key] = total.get(key, 0) + n
            statuses = ", ".join(f"{key} {n}" for key, n in total.items())
        lines.append(f"| {name} | {len(group)} | {peak:.4f} | {lifts} | {counts[0]} | {counts[1]} "
                     f"| {times} | {statuses} |")  # fmt: skip
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m agents.evaluation.baselines mpc", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--horizon-s", type=float, default=HORIZON_S,
                        help=f"MPC horizon in s (default {HORIZON_S})")  # fmt: skip
    parser.add_argument("--preview-s", type=float, default=1.0,
                        help="steering preview of mpc_preview in s (default 1.0)")  # fmt: skip
    parser.add_argument("--peak-weight", type=float, default=PEAK_WEIGHT,
                        help=f"weight of the predicted peak |R| (default {PEAK_WEIGHT:g})")  # fmt: skip
    parser.add_argument("--no-bound", action="store_true", help="skip the clairvoyant bound rows")
    parser.add_argument("--suite", action="store_true",
                        help="run the evaluation suite's 18 cases (agents.evaluation.suite) instead of the two "
                             "default cases, and add a summary per policy")  # fmt: skip
    args = parser.parse_args(argv)
    if not (math.isfinite(args.preview_s) and 0 < args.preview_s <= sim.MAX_PREVIEW):
        parser.error(f"--preview-s must be in (0, {sim.MAX_PREVIEW}] s, got {args.preview_s!r}")
    try:
        cases = MEASURE_CASES
        if args.suite:
            from agents.evaluation.suite import suite

            cases = tuple((c.name, c.seed, dict(c.options)) for c in suite())
        rows = measure(args.horizon_s, args.preview_s, log=sys.stderr, bound=not args.no_bound,
                       cases=cases, peak_weight=args.peak_weight)
    except ValueError as exc:
        parser.error(str(exc))
    print(format_table(rows))
    print()
    print(format_summary(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
