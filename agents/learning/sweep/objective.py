"""The objective of a trial: the mean peak ``max|R|`` on validation episodes, never the suite's."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

from agents.learning.sweep.config import SweepError

#: validation episodes: ``reset(seed=VALIDATION_SEED_BASE + k)``, k < ``--val-episodes``
VALIDATION_SEED_BASE = 9_000
#: at most this many validation episodes: their seeds stay below the suite's (10 000)
MAX_VALIDATION_EPISODES = 1_000


def validation_cases(n_episodes: int) -> tuple[Any, ...]:
    """The validation episodes: seeds ``VALIDATION_SEED_BASE + k``, the env's own draw."""
    from agents.evaluation.suite import Case

    if not 1 <= n_episodes <= MAX_VALIDATION_EPISODES:
        raise SweepError(f"--val-episodes must be in 1..{MAX_VALIDATION_EPISODES}, "
                         f"got {n_episodes}")  # fmt: skip
    return tuple(Case(f"validation_{k}", VALIDATION_SEED_BASE + k) for k in range(n_episodes))


def training_seeds(seed: int, n_envs: int) -> set[int]:
    """The seeds a run of ``train`` with ``seed`` gives its envs: the training envs
    ``seed + i`` and the evaluation env ``seed + EVAL_SEED_OFFSET``."""
    from agents.learning.training import EVAL_SEED_OFFSET, TRAIN_SEED_OFFSET

    return {seed + TRAIN_SEED_OFFSET + i for i in range(n_envs)} | {seed + EVAL_SEED_OFFSET}


def check_validation_seeds(seeds: Sequence[int], n_envs: int, n_episodes: int) -> None:
    """:raises SweepError: a training or training-evaluation seed among the validation seeds."""
    from agents.learning.training import EVAL_SEED_OFFSET

    validation = {c.seed for c in validation_cases(n_episodes)}
    for seed in seeds:
        shared = sorted(training_seeds(seed, n_envs) & validation)
        if shared:
            raise SweepError(
                f"--seeds {seed}: its training or evaluation envs use seed(s) {shared[:3]}, "
                f"which are validation seeds ({VALIDATION_SEED_BASE}.."
                f"{VALIDATION_SEED_BASE + n_episodes - 1}); pick seeds below "
                f"{VALIDATION_SEED_BASE - EVAL_SEED_OFFSET}"
            )


def validation_objective(run: str | os.PathLike[str], n_episodes: int) -> float:
    """The mean peak ``max|R|`` of the run's ``best_model.zip`` over the validation episodes, on
    the run's own env (its ``config.yml`` env arguments): what :func:`agents.evaluation.evaluate.evaluate`
    gives for it on :func:`validation_cases`."""
    from agents.evaluation.evaluate import evaluate
    from agents.learning.checkpoint import CheckpointPolicy
    from agents.learning.run_folder import RunFolder

    config = RunFolder(run).read_config()
    policy = CheckpointPolicy(run, env_kwargs=dict(config.get("env_kwargs") or {}))
    results = evaluate([policy], validation_cases(n_episodes))
    return float(sum(r.peak_R for r in results) / len(results))

