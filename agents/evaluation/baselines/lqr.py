"""The LQR weight sweep: ``python -m agents.evaluation.baselines lqr sweep``.

Zero current and both LQR variants (state feedback, and with steering feedforward) over grids of
cost multipliers and steering-oscillator frequencies, on the training episodes of
:func:`agents.evaluation.baselines.cases.training_cases`; the defaults of
:mod:`agents.controllers.lqr` are this sweep's choice (``docs/lqr.md``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from agents.controllers.lqr import (
    FF_DAMPING,
    LQRFeedforwardPolicy,
    LQRMultipliers,
    LQRPolicy,
    SteeringOscillator,
)
from agents.controllers.policy import ZeroCurrentPolicy
from agents.evaluation.baselines.cases import evaluate_cases, training_cases

SWEEP_LQR_GRID: dict[str, tuple[float, ...]] = {
    "load_transfer": (1.0, 10.0),
    "suspension": (1.0, 30.0, 1000.0),
    "current": (1.0, 1e2, 1e4, 1e5),
}
SWEEP_FF_GRID: dict[str, tuple[float, ...]] = {
    "load_transfer": (1.0,),
    "suspension": (0.3, 1.0, 3.0, 10.0),
    "current": (0.1, 1.0, 10.0),
    "frequency_hz": (0.25, 0.4, 0.6),
}


def sweep(episodes: int = 40, log: Any = None) -> list[dict[str, Any]]:
    """Run zero current and both LQR grids on :func:`training_cases`; one row per setting.

    :param episodes: default-distribution episodes (plus the four DLCs).
    :param log: a text stream for progress lines (None: silent).
    """
    import gymnasium as gym

    import truckroll_env  # noqa: F401 (registers TruckRoll-v0)
    env = gym.make("TruckRoll-v0")
    cases = training_cases(episodes)
    rows: list[dict[str, Any]] = []

    def record(policy_name: str, policy: Any, **setting: float) -> None:
        start = time.perf_counter()
        row = {"policy": policy_name, **setting, **evaluate_cases(env, policy, cases)}
        rows.append(row)
        if log is not None:
            print(f"{policy_name} {setting} mean peak {row['mean_peak']:.4f} "
                  f"({time.perf_counter() - start:.1f} s)", file=log, flush=True)  # fmt: skip

    record("zero", ZeroCurrentPolicy(env))
    keys = list(SWEEP_LQR_GRID)
    for values in (
        np.array(np.meshgrid(*SWEEP_LQR_GRID.values(), indexing="ij")).reshape(len(keys), -1).T
    ):
        setting = dict(zip(keys, map(float, values), strict=True))
        record("lqr", LQRPolicy(env, multipliers=LQRMultipliers(**setting)), **setting)
    keys = list(SWEEP_FF_GRID)
    for values in (
        np.array(np.meshgrid(*SWEEP_FF_GRID.values(), indexing="ij")).reshape(len(keys), -1).T
    ):
        setting = dict(zip(keys, map(float, values), strict=True))
        multipliers = LQRMultipliers(
            setting["load_transfer"], setting["suspension"], setting["current"]
        )
        oscillator = SteeringOscillator(setting["frequency_hz"], FF_DAMPING)
        record("lqr_ff", LQRFeedforwardPolicy(env, multipliers=multipliers, oscillator=oscillator),
               **setting)  # fmt: skip
    env.close()
    return rows


def best_settings(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per LQR variant, the setting of least mean peak among those with no more rollovers than
    zero current's (a lower mean peak bought with an extra rollover is not a better baseline)."""
    zero = next(r for r in rows if r["policy"] == "zero")
    best: dict[str, dict[str, Any]] = {}
    for name in ("lqr", "lqr_ff"):
        eligible = [r for r in rows if r["policy"] == name and r["rollovers"] <= zero["rollovers"]]
        eligible = eligible or [r for r in rows if r["policy"] == name]
        best[name] = min(eligible, key=lambda r: r["mean_peak"])
    return best


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """The sweep as a markdown table; the change of mean peak is relative to zero current."""
    zero = next(r for r in rows if r["policy"] == "zero")
    lines = [
        "| policy | load_transfer | suspension | current | frequency_hz | mean peak abs(R) | vs zero "
        "| worst peak | rollovers | travel-violation steps | mean return |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def cell(r: dict[str, Any], key: str) -> str:
        return f"{r[key]:g}" if key in r else "-"

    for r in rows:
        change = 100 * (r["mean_peak"] / zero["mean_peak"] - 1)
        lines.append(
            f"| {r['policy']} | {cell(r, 'load_transfer')} | {cell(r, 'suspension')} | {cell(r, 'current')} "
            f"| {cell(r, 'frequency_hz')} | {r['mean_peak']:.4f} | {change:+.1f} % | "
            f"{r['worst_peak']:.3f} | {r['rollovers']} | {r['violation_steps']} | "
            f"{r['mean_return']:.1f} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m agents.evaluation.baselines lqr", description=__doc__.split("\n")[0]
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("sweep", help="sweep the LQR weight multipliers on training manoeuvres")
    p.add_argument("--episodes", type=int, default=40,
                   help="episodes from the env's default distribution, seeds 0..N-1 (default 40); "
                        "the four training DLCs are added")  # fmt: skip
    p.add_argument("--out", help="write the rows to this file (.json, else CSV)")
    args = parser.parse_args(argv)
    try:
        training_cases(args.episodes)
    except ValueError as exc:
        parser.error(f"--episodes: {exc}")
    start = time.perf_counter()
    rows = sweep(args.episodes, log=sys.stderr)
    elapsed = time.perf_counter() - start
    print(format_table(rows))
    print()
    zero = next(r for r in rows if r["policy"] == "zero")
    for name, row in best_settings(rows).items():
        setting = {
            k: row[k]
            for k in ("load_transfer", "suspension", "current", "frequency_hz")
            if k in row
        }
        print(f"best {name}: {setting}: mean peak {row['mean_peak']:.4f} vs zero "
              f"{zero['mean_peak']:.4f} ({100 * (row['mean_peak'] / zero['mean_peak'] - 1):+.1f} %), "
              f"rollovers {row['rollovers']} vs {zero['rollovers']}")  # fmt: skip
    print(
        f"{len(rows)} settings x {len(training_cases(args.episodes))} episodes in {elapsed:.0f} s"
    )
    if args.out:
        if args.out.endswith(".json"):
            with open(args.out, "w") as f:
                json.dump(rows, f, indent=1)
        else:
            import csv

            fields = ["policy", "load_transfer", "suspension", "current", "frequency_hz",
                      "mean_peak", "worst_peak", "rollovers", "violation_steps", "mean_return"]  # fmt: skip
            with open(args.out, "w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=fields)
                writer.writeheader()
                writer.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
