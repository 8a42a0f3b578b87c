"""What every learner's run needs, whatever it learns with: the env id's check, a clean stop on
SIGTERM, and the versions a run records (``agents.learning.training`` and ``agents.learning.apg``
both import them from here, so that neither imports the other)."""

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


