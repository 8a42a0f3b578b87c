"""Pruning: each evaluation during training reported to the trial, poor trials stopped there."""

from __future__ import annotations

import math

import optuna
from stable_baselines3.common.callbacks import BaseCallback

from agents.learning.sweep.config import SweepError

#: the median pruner's trials that are never pruned, and its warm-up in evaluations
PRUNER_STARTUP_TRIALS = 3
PRUNER_WARMUP_EVALUATIONS = 1
PRUNERS = ("median", "halving", "none")


class PruneOnEvaluation(BaseCallback):
    """Run after each evaluation of :func:`agents.learning.training.train` (its ``after_eval``): reports
    the evaluation's mean peak ``max|R|`` to the trial at the step reached, and ends the
    training when the pruner says so (:attr:`pruned_at` is then that step)."""

    def __init__(self, trial: optuna.Trial) -> None:
        super().__init__()
        self.trial = trial
        self.pruned_at: int | None = None
        self.reported: list[tuple[int, float]] = []

    def _on_step(self) -> bool:
        parent = self.parent
        assert parent is not None, "PruneOnEvaluation runs after an evaluation (train's after_eval)"
        value = float(getattr(parent, "last_mean_peak_R", math.nan))
        if not math.isfinite(value):  # an env without peaks: the return, as a cost
            value = -float(parent.last_mean_reward)
        step = int(parent.num_timesteps)
        self.trial.report(value, step)
        self.reported.append((step, value))
        model = self.model
        total = getattr(model, "_total_timesteps", None)
        if total is not None and step + parent.eval_freq * model.n_envs > total:
            return True  # the last evaluation: the budget is spent, pruning would only lose it
        if self.trial.should_prune():
            self.pruned_at = step
            return False
        return True


def make_pruner(name: str, eval_freq: int) -> optuna.pruners.BasePruner:
    """``--pruner``: ``median`` (after :data:`PRUNER_STARTUP_TRIALS` trials, never in the first
    :data:`PRUNER_WARMUP_EVALUATIONS` evaluation(s) of ``eval_freq`` steps), ``halving``
    (successive halving, its minimum resource found by Optuna) or ``none``."""
    if name == "median":
        return optuna.pruners.MedianPruner(
            n_startup_trials=PRUNER_STARTUP_TRIALS,
            n_warmup_steps=PRUNER_WARMUP_EVALUATIONS * eval_freq + 1,
        )
    if name == "halving":
        return optuna.pruners.SuccessiveHalvingPruner(min_resource="auto", reduction_factor=3)
    if name == "none":
        return optuna.pruners.NopPruner()
    raise SweepError(f"unknown --pruner {name!r}; valid: {', '.join(PRUNERS)}")

