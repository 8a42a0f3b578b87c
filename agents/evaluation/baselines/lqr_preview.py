"""The preview LQR's weight sweep: ``python -m agents.evaluation.baselines lqr_preview``.

Zero current, LQR-FF (its defaults) and :class:`agents.controllers.lqr_preview.LQRPreviewPolicy`
over a grid of cost multipliers and its two tails, on LQR-FF's training episodes
(``docs/lqr.md``, "Preview LQR").
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from collections.abc import Sequence
from typing import Any

from agents.controllers.lqr import LQRMultipliers
from agents.controllers.lqr_preview import PREVIEW_TAILS, LQRPreviewPolicy
from truckroll_env import PREVIEW_SECONDS

SWEEP_GRID: dict[str, tuple[float, ...]] = {
    "load_transfer": (1.0, 3.0, 10.0),
    "suspension": (0.3, 1.0, 3.0, 10.0),
    "current": (0.1, 1.0, 10.0),
}


def sweep(
    episodes: int = 40,
    tails: Sequence[str] = PREVIEW_TAILS,
    preview_s: float = PREVIEW_SECONDS,
    log: Any = None,
) -> list[dict[str, Any]]:
    """Zero current, LQR-FF (its defaults) and the preview LQR over :data:`SWEEP_GRID` and
    ``tails``, on LQR-FF's training cases (:func:`agents.evaluation.baselines.cases.training_cases`), in an env made with
    ``steering_preview=preview_s``; one row per setting.

    :param episodes: default-distribution episodes (plus the four training DLCs).
    :param tails: the tails to sweep.
    :param preview_s: the env's preview (s).
    :param log: a text stream for progress lines (None: silent).
    """
    import gymnasium as gym

    import truckroll_env  # noqa: F401 (registers TruckRoll-v0)
    from agents.controllers.lqr import LQRFeedforwardPolicy
    from agents.controllers.policy import ZeroCurrentPolicy
    from agents.evaluation.baselines.cases import evaluate_cases, training_cases

    env = gym.make("TruckRoll-v0", steering_preview=preview_s)
    cases = training_cases(episodes)
    rows: list[dict[str, Any]] = []

    def record(policy_name: str, policy: Any, **setting: Any) -> None:
        start = time.perf_counter()
        row = {"policy": policy_name, **setting, **evaluate_cases(env, policy, cases)}
        rows.append(row)
        if log is not None:
            print(f"{policy_name} {setting} mean peak {row['mean_peak']:.4f}, rollovers "
                  f"{row['rollovers']}, stop steps {row['violation_steps']} "
                  f"({time.perf_counter() - start:.1f} s)", file=log, flush=True)  # fmt: skip

    record("zero", ZeroCurrentPolicy(env))
    record("lqr_ff", LQRFeedforwardPolicy(env))
    for tail in tails:
        for values in itertools.product(*SWEEP_GRID.values()):
            setting = dict(zip(SWEEP_GRID, map(float, values), strict=True))
            policy = LQRPreviewPolicy(env, multipliers=LQRMultipliers(**setting), tail=tail)
            record("lqr_preview", policy, tail=tail, **setting)
    env.close()
    return rows


def best_setting(rows: Sequence[dict[str, Any]], tail: str) -> dict[str, Any]:
    """LQR-FF's rule: least mean peak among the settings of ``tail`` with no more rollovers than
    zero current and no step on the bump stops."""
    zero = next(r for r in rows if r["policy"] == "zero")
    mine = [r for r in rows if r["policy"] == "lqr_preview" and r["tail"] == tail]
    eligible = [r for r in mine if r["rollovers"] <= zero["rollovers"] and r["violation_steps"] == 0]
    return min(eligible or mine, key=lambda r: r["mean_peak"])


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """The sweep as a markdown table; the change of mean peak is relative to zero current."""
    zero = next(r for r in rows if r["policy"] == "zero")
    lines = ["| policy | tail | load_transfer | suspension | current | mean peak abs(R) | vs zero "
             "| worst peak | rollovers | stop-contact steps | mean return |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        cells = [f"{r[k]:g}" if isinstance(r.get(k), float) else str(r.get(k, "-"))
                 for k in ("tail", "load_transfer", "suspension", "current")]  # fmt: skip
        change = 100 * (r["mean_peak"] / zero["mean_peak"] - 1)
        lines.append(f"| {r['policy']} | {' | '.join(cells)} | {r['mean_peak']:.4f} | "
                     f"{change:+.1f} % | {r['worst_peak']:.3f} | {r['rollovers']} | "
                     f"{r['violation_steps']} | {r['mean_return']:.1f} |")  # fmt: skip
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.evaluation.baselines lqr_preview",
                                     description="sweep the preview LQR's cost multipliers on "
                                                 "LQR-FF's training cases")  # fmt: skip
    parser.add_argument("--episodes", type=int, default=40,
                        help="default-distribution episodes, seeds 0..N-1 (default 40), plus the "
                             "four training DLCs")  # fmt: skip
    parser.add_argument("--tails", nargs="*", default=list(PREVIEW_TAILS), choices=PREVIEW_TAILS)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rows = sweep(args.episodes, args.tails, log=sys.stderr)
    print(format_table(rows))
    for tail in args.tails:
        best = best_setting(rows, tail)
        print(f"best {tail}: ({best['load_transfer']:g}, {best['suspension']:g}, "
              f"{best['current']:g}): mean peak {best['mean_peak']:.4f}, rollovers "
              f"{best['rollovers']}")  # fmt: skip
    print(f"{len(rows)} settings in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
