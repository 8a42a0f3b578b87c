"""The LQG measurement: ``python -m agents.evaluation.baselines lqg [--sweep] [--suite]``.

Zero current and ``lqg_ff`` on the noisy sensors observation beside ``lqr_ff`` on the full state,
on the training episodes (and, with ``--suite``, on the evaluation suite); ``--sweep`` adds the
process-noise grid behind the defaults of :mod:`agents.controllers.lqg` (``docs/lqr.md``).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

from agents.controllers.lqg import LQGFeedforwardPolicy
from truckroll_env import simulation as sim

#: the process-noise grid of ``--sweep`` (plant std, steering-rate std; scaled units per step)
SWEEP_PLANT_STD: tuple[float, ...] = (3e-5, 1e-4, 3e-4)
SWEEP_STEERING_STD: tuple[float, ...] = (0.007, 0.01, 0.015, 0.02)


def compare(
    cases: Sequence[tuple[int, dict[str, Any] | None]], sensor_noise: float = 0.01
) -> list[dict[str, Any]]:
    """Zero current and ``lqg_ff`` on the sensors observation, ``lqr_ff`` on the state one, on the
    same episodes (a seed fixes every draw but the sensor noise, which only the sensors env has).

    :param cases: ``(seed, options)`` pairs.
    :param sensor_noise: the sensors env's noise std (scaled units).
    """
    import gymnasium as gym

    import truckroll_env  # noqa: F401 (registers TruckRoll-v0)
    from agents.controllers.lqr import LQRFeedforwardPolicy
    from agents.controllers.policy import ZeroCurrentPolicy
    from agents.evaluation.baselines.cases import evaluate_cases

    sensors = gym.make("TruckRoll-v0", observation="sensors", sensor_noise=sensor_noise)
    state = gym.make("TruckRoll-v0")
    rows = [
        {"policy": "zero", **evaluate_cases(sensors, ZeroCurrentPolicy(sensors), cases)},
        {"policy": "lqr_ff (state)", **evaluate_cases(state, LQRFeedforwardPolicy(state), cases)},
        {"policy": "lqg_ff (sensors)",
         **evaluate_cases(sensors, LQGFeedforwardPolicy(sensors), cases)},
    ]  # fmt: skip
    sensors.close()
    state.close()
    return rows


def sweep_process_noise(
    cases: Sequence[tuple[int, dict[str, Any] | None]], sensor_noise: float = 0.01
) -> list[dict[str, Any]]:
    """``lqg_ff`` over the :data:`SWEEP_PLANT_STD` x :data:`SWEEP_STEERING_STD` grid."""
    import gymnasium as gym

    import truckroll_env  # noqa: F401 (registers TruckRoll-v0)
    from agents.evaluation.baselines.cases import evaluate_cases

    env = gym.make("TruckRoll-v0", observation="sensors", sensor_noise=sensor_noise)
    rows = []
    for plant_std in SWEEP_PLANT_STD:
        for steering_std in SWEEP_STEERING_STD:
            policy = LQGFeedforwardPolicy(
                env, plant_process_std=plant_std, steering_process_std=steering_std
            )
            rows.append({"policy": f"lqg_ff plant {plant_std:g} steering {steering_std:g}",
                         **evaluate_cases(env, policy, cases)})  # fmt: skip
    env.close()
    return rows


def format_rows(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as a markdown table."""
    lines = ["| policy | mean peak abs(R) | worst peak | rollovers | travel-violation steps | "
             "mean return |", "|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        lines.append(f"| {r['policy']} | {r['mean_peak']:.4f} | {r['worst_peak']:.3f} | "
                     f"{r['rollovers']} | {r['violation_steps']} | {r['mean_return']:.1f} |")  # fmt: skip
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    from agents.evaluation.baselines.cases import training_cases
    from agents.evaluation.suite import EVAL_SUITE

    parser = argparse.ArgumentParser(
        prog="python -m agents.evaluation.baselines lqg", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--episodes", type=int, default=16,
                        help="training episodes, seeds 0..N-1, plus the four training DLCs "
                             "(default 16)")  # fmt: skip
    parser.add_argument(
        "--sensor-noise",
        type=float,
        default=0.01,
        help="the sensors env's noise std, scaled units (default 0.01)",
    )
    parser.add_argument("--sweep", action="store_true", help="also sweep the process noise")
    parser.add_argument(
        "--suite", action="store_true", help="also compare on the evaluation suite (seeds >= 10000)"
    )
    args = parser.parse_args(argv)
    try:
        cases = training_cases(args.episodes)
        sim.check_real("--sensor-noise", args.sensor_noise, 0.0, sim.MAX_SENSOR_NOISE)
    except ValueError as exc:
        parser.error(str(exc))
    start = time.perf_counter()
    print(f"training episodes ({len(cases)}), sensor_noise {args.sensor_noise:g}")
    print(format_rows(compare(cases, args.sensor_noise)))
    if args.sweep:
        print()
        print(format_rows(sweep_process_noise(cases, args.sensor_noise)))
    if args.suite:
        suite = [(case.seed, case.options) for case in EVAL_SUITE]
        print()
        print(f"evaluation suite ({len(suite)} cases)")
        print(format_rows(compare(suite, args.sensor_noise)))
    print(f"in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
