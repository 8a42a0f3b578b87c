"""The clairvoyant bound on the suite's cases: ``python -m agents.evaluation.baselines bound [CASE ...]``.

Per case, zero current beside the bound, the bound without the travel limit and with relaxed
relief, its replay through the env and the solve time: the table of ``docs/oracle.md``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

from agents.bounds.clairvoyant import clairvoyant_bound, replay_in_env, simulate_actions
from truckroll_env import simulation as sim
from truckroll_env.units import DEG


def suite_table(names: Sequence[str] | None = None, steps: int | None = None) -> str:
    """The bound of the suite's named cases next to zero current, as a markdown table.

    Each case's episode is the env's own: ``TruckRoll-v0`` reset with the case's seed and options.

    :param names: case names of ``agents.evaluation.suite`` (default: the double lane changes).
    :param steps: horizon in steps (default: the episode at dt = 0.02 s).
    """
    steps = sim.episode_steps() if steps is None else steps
    import gymnasium as gym

    import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
    from agents.evaluation.suite import NAMED_CASES, suite

    cases = suite(list(names)) if names else tuple(c for c in NAMED_CASES if c.manoeuvre == "dlc")
    rows = [
        "| case | zero current | bound | bound / zero | replayed in env (relief?) | "
        "no travel limit | relaxed relief | susp. roll (deg) | body roll (deg) | solve (s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for case in cases:
        env = gym.make("TruckRoll-v0", max_episode_steps=steps)
        env.reset(seed=case.seed, options=case.options)
        episode, config = env.unwrapped.episode, env.unwrapped.config
        bound = clairvoyant_bound(episode, config, steps)
        zero = simulate_actions(episode, config, None, steps)
        free = clairvoyant_bound(episode, config, steps, travel_limit=False)
        relaxed = clairvoyant_bound(episode, config, steps, relax_relief=True)
        R, relief = replay_in_env(bound, env)
        lift = " (lift-off)" if zero.peak >= 1.0 else ""
        rows.append(
            f"| {case.name} | {zero.peak:.4f}{lift} | {bound.peak:.4f} | "
            f"{bound.peak / zero.peak:.3f} | {np.abs(R).max():.4f} ({'yes' if relief else 'no'}) | "
            f"{free.peak:.4f} | {relaxed.peak:.4f} | {bound.peak_susp_roll / DEG:.2f} | "
            f"{bound.peak_body_roll / DEG:.2f} | {bound.solve_time:.2f} |"
        )
        env.close()
    return "\n".join(rows)


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: the table of :func:`suite_table`; exit status 2 with one line on an unknown case."""
    parser = argparse.ArgumentParser(
        prog="python -m agents.evaluation.baselines bound",
        description="The clairvoyant bound of the suite's cases (default: its double lane "
                    "changes) next to zero current, dt 0.02 s.",
    )  # fmt: skip
    parser.add_argument("cases", nargs="*", metavar="CASE", help="suite cases")
    args = parser.parse_args(argv)
    try:
        print(suite_table(args.cases or None))
    except (ValueError, RuntimeError) as exc:
        parser.exit(2, f"error: {exc}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
