"""The one policy interface of TruckRoll: Stable-Baselines3's ``predict``.

Every baseline (zero current, LQR, LQR with feedforward, replayed bound) and every loaded SB3
model answers ``predict(obs, state=None, episode_start=None, deterministic=True)`` with
``(action, state)``, for one observation ``(obs_dim,)`` or a batch ``(n, obs_dim)``, so the
evaluation treats them alike.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np


class BasePolicy(ABC):
    """A policy of normalised valve currents with SB3's ``predict`` signature.

    Subclasses implement :meth:`act` on a batch of observations ``(n, obs_dim)``; ``predict`` does
    the shape handling and checks. Stateless policies ignore ``state`` and ``episode_start``.

    :param observation_dim: the length of one observation.
    :param action_dim: the length of one action (4, or 2 in the antisymmetric mode).
    """

    name: str = "policy"

    def __init__(self, observation_dim: int, action_dim: int) -> None:
        self.observation_dim = int(observation_dim)
        self.action_dim = int(action_dim)

    @abstractmethod
    def act(self, observations: np.ndarray) -> np.ndarray:
        """Actions in [-1, 1] for a batch of observations, shape ``(n, action_dim)``."""

    def reset(self) -> None:  # noqa: B027 (optional hook)
        """Forget any episode memory (called by the evaluation at each episode start)."""

    def prepare(self, observation: np.ndarray) -> None:  # noqa: B027 (optional hook)
        """Build what the episode needs once, before its first step (untimed by the evaluation:
        :func:`truckroll_env.core.rollout`): a gain-scheduled controller's design at the
        episode's speed, a network's first call. Changes no episode memory.

        :param observation: the episode's first observation ``(obs_dim,)``.
        """

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's interface: the action for one observation or a batch, and the (unused) state.

        :raises ValueError: on a wrongly shaped or non-finite observation.
        """
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        if batch.ndim != 2 or batch.shape[1] != self.observation_dim:
            raise ValueError(
                f"{self.name}: observation must have shape ({self.observation_dim},) or "
                f"(n, {self.observation_dim}), got {obs.shape}"
            )
        if not np.all(np.isfinite(batch)):
            raise ValueError(f"{self.name}: observation must be finite")
        actions = np.clip(self.act(batch), -1.0, 1.0).astype(np.float32)
        return (actions[0] if single else actions), state

    def __repr__(self) -> str:
        return f"{type(self).__name__}(obs={self.observation_dim}, actions={self.action_dim})"


def space_dims(env_or_spaces: Any) -> tuple[int, int]:
    """Observation and action lengths of an env (single or batched) or of a pair of spaces."""
    if isinstance(env_or_spaces, tuple) and len(env_or_spaces) == 2:
        obs_space, act_space = env_or_spaces
    else:
        # a batched env's single_* spaces first: its plain spaces carry the batch dimension
        obs_space = getattr(env_or_spaces, "single_observation_space", None)
        if obs_space is None:
            obs_space = getattr(env_or_spaces, "observation_space", None)
        act_space = getattr(env_or_spaces, "single_action_space", None)
        if act_space is None:
            act_space = getattr(env_or_spaces, "action_space", None)
    shapes = [getattr(space, "shape", None) for space in (obs_space, act_space)]
    if any(shape is None or len(shape) != 1 for shape in shapes):
        raise ValueError(
            "expected an env or an (observation_space, action_space) pair of 1-D Boxes, got "
            f"{type(env_or_spaces).__name__}"
        )
    return int(shapes[0][0]), int(shapes[1][0])  # type: ignore[index]


class ZeroCurrentPolicy(BasePolicy):
    """Valves closed: the action is always 0 (no current).

    :param env_or_spaces: the env (its observation and action spaces give the shapes), or an
        ``(observation_space, action_space)`` pair.
    """

    name = "zero"

    def __init__(self, env_or_spaces: Any) -> None:
        super().__init__(*space_dims(env_or_spaces))

    def act(self, observations: np.ndarray) -> np.ndarray:
        return np.zeros((observations.shape[0], self.action_dim))


def describe_policy(policy: Any) -> str:
    """A short label of a policy for tables."""
    return getattr(policy, "name", type(policy).__name__)
