"""The episodes the baselines are tuned on, and one episode's summary.

The tuning sweeps (:mod:`agents.evaluation.baselines`) score every setting on the same training
episodes: draws of the env's own distribution on seeds ``0 .. N - 1`` and four double lane
changes at speeds the suite does not use, all on seeds below the evaluation suite's, so that no
baseline is tuned on the cases it is compared on.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from truckroll_env.core import rollout as core_rollout

#: double lane changes of the sweep: training speeds (km/h) that are not the suite's 60-100 grid
TRAINING_DLC_SPEEDS_KMH: tuple[float, ...] = (65.0, 75.0, 85.0, 95.0)
#: their severity: the zero-current truck reaches this peak |R| on the linear model
TRAINING_DLC_TARGET = 0.9
TRAINING_SEED_LIMIT = 10_000  # seeds >= this are the evaluation suite's (agents/evaluation/suite.py)


def training_cases(episodes: int) -> list[tuple[int, dict[str, Any] | None]]:
    """The sweep's episodes as ``(seed, options)``: ``episodes`` default draws, then the DLCs.

    :param episodes: number of episodes drawn from the env's default distribution (seeds
        ``0 .. episodes - 1``).
    :raises ValueError: if a seed would reach the evaluation suite's range.
    """
    if not isinstance(episodes, int) or episodes < 0 or episodes > TRAINING_SEED_LIMIT:
        raise ValueError(
            f"episodes must be an integer in [0, {TRAINING_SEED_LIMIT}], got {episodes!r}"
        )
    cases: list[tuple[int, dict[str, Any] | None]] = [(seed, None) for seed in range(episodes)]
    for k, speed in enumerate(TRAINING_DLC_SPEEDS_KMH):
        options = {"manoeuvre": "dlc", "speed_kmh": speed,
                   "target_peak_load_transfer": TRAINING_DLC_TARGET}  # fmt: skip
        cases.append((k, options))
    return cases


def evaluate_cases(
    env: Any, policy: Any, cases: Sequence[tuple[int, dict[str, Any] | None]]
) -> dict[str, float]:
    """Mean and worst peak ``max(|R_f|, |R_r|)``, rollovers, travel-violation steps, mean return."""
    runs = [rollout(env, policy, seed, options) for seed, options in cases]
    peaks = np.array([r["peak_load_transfer"] for r in runs])
    return {
        "mean_peak": float(peaks.mean()),
        "worst_peak": float(peaks.max()),
        "rollovers": int(sum(r["lift_off"] for r in runs)),
        "violation_steps": int(sum(r["travel_violations"] for r in runs)),
        "mean_return": float(np.mean([r["return"] for r in runs])),
    }





def rollout(
    env: Any,
    policy: Any,
    seed: int | None = None,
    options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Run one episode of ``policy`` in a single TruckRoll env; its summary metrics.

    The episode runs through :func:`truckroll_env.core.rollout`, the project's one episode loop.

    :param env: a single env, normally from ``gymnasium.make`` (its TimeLimit ends the episode).
    :param policy: anything with SB3's ``predict(obs, state, episode_start, deterministic)``.
    :param seed: the reset seed.
    :param options: the reset options (manoeuvre, speed_kmh, ...).
    :return: ``peak_load_transfer`` (peak ``max(|R_f|, |R_r|)``), ``lift_off``, ``return``,
        ``steps``, ``travel_violations`` (steps), ``relief_steps``, ``manoeuvre``, ``speed_kmh``.
    """
    return core_rollout(env, policy, seed, options).summary()
