"""What every learner's run needs, whatever it learns with: the env id's check, a clean stop on
SIGTERM, the versions a run records, the final save and the closing comparison
(``agents.learning.training``, ``agents.learning.apg`` and ``agents.learning.imitation`` all import
them from here, so that none imports another)."""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

import gymnasium as gym
import numpy as np

import truckroll_env


def check_env_id(env_id: str) -> None:
    """A registered Gymnasium id, else a ValueError."""
    try:
        gym.spec(env_id)
    except gym.error.Error as exc:
        raise ValueError(f"unknown env id {env_id!r} (--env): {exc}") from None


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


@contextmanager
def on_sigterm(action: Any = _raise_interrupt) -> Iterator[None]:
    """While inside, SIGTERM (what ``timeout``, schedulers and cluster managers send) does
    ``action``: by default it raises ``KeyboardInterrupt`` as Ctrl-C does, so that the run saves
    and exits cleanly; ``signal.SIG_IGN`` ignores it (while saving)."""
    try:
        previous = signal.signal(signal.SIGTERM, action)
    except ValueError:  # not the main thread: signals cannot be handled here
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _versions() -> dict[str, str]:
    import stable_baselines3
    import torch

    return {
        "truckroll": truckroll_env.__version__,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "gymnasium": gym.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }


def save_final(run: Any, model: Any, env_id: str, replay_buffer: bool = False) -> Any:
    """The end of every learner's run: the final model saved (``<env_id>.zip``, with its
    statistics, and its replay buffer if asked), and saved as ``best_model.zip`` too when no
    evaluation chose one. Returns the final model's path.

    :param run: the :class:`~agents.learning.run_folder.RunFolder`.
    """
    from agents.learning.run_folder import save_model

    final = run.final_model(env_id)
    save_model(model, final, replay_buffer=replay_buffer)
    if not run.best_model.exists():  # no evaluation ran: the final is the best
        save_model(model, run.best_model)
    return final


def closing_comparison(run: Any, env_id: str, env_kwargs: dict[str, Any],
                       progress: bool | None) -> None:  # fmt: skip
    """Every learner's closing comparison of its best model with the baselines on the env's
    suite: ``TruckRoll-v0``'s (every baseline but the MPCs and the bounds,
    :data:`~agents.evaluation.evaluate.QUICK_BASELINES`, which ``python -m agents.evaluation RUN``
    adds; on every core), or ``TruckRollTandem-v0``'s
    (:func:`agents.evaluation.tandem.compare_run`), written to the run's evaluation folder.

    :param run: the :class:`~agents.learning.run_folder.RunFolder`.
    """
    if env_id == truckroll_env.TANDEM_ENV_ID:
        from agents.evaluation.tandem import compare_run

        compare_run(str(run.path), run.evaluation)
        return
    from agents.evaluation.evaluate import QUICK_BASELINES, evaluate_paths, progress_wanted
    from agents.learning.checkpoint import plant_kwargs

    evaluate_paths([str(run.path)], out=run.evaluation, plot_cases=["dlc_80"],
                   baselines=QUICK_BASELINES, env_kwargs=plant_kwargs(dict(env_kwargs)),
                   progress=progress_wanted(progress, sys.stderr), jobs=None)  # fmt: skip
