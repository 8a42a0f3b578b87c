"""Residual learning: the agent learns a correction on top of a baseline controller.

The env's action becomes ``clip(base(obs) + scale * a, -1, 1)``, where ``base`` is a baseline
policy (LQR with steering feedforward, by default) acting on the env's raw observation and ``a`` the
agent's action in [-1, 1]. A zero residual reproduces the baseline exactly, so the agent starts from
a controller that already beats closed valves instead of from random currents.

Two forms, one rule: :class:`ResidualWrapper` wraps a single Gymnasium env and
:class:`ResidualVecEnv` any SB3 ``VecEnv`` (the batched TruckRoll env included), both inside
``VecNormalize`` so that the baseline sees unnormalised observations.

The hyperparameter files name the residual as rl_zoo3 names any wrapper, so that rl_zoo3 trains
and replays the same agent::

    env_wrapper:
      - agents.residual.ResidualWrapper: {base: lqr_ff, scale: 0.3}

``train.py`` reads that entry back into its batched stack (:data:`WRAPPER_PATH`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from agents.controllers.policy import BasePolicy
from agents.controllers.registry import make_baseline

#: the import path of :class:`ResidualWrapper`, as a yml's ``env_wrapper`` entry names it
WRAPPER_PATH = "agents.residual.ResidualWrapper"


def check_scale(scale: Any) -> float:
    """Validate the residual scale (a positive fraction of the current range)."""
    try:
        value = float(scale)
    except (TypeError, ValueError):
        raise ValueError(f"residual scale must be a number in (0, 2], got {scale!r}") from None
    if not (np.isfinite(value) and 0 < value <= 2):
        raise ValueError(f"residual scale must be a number in (0, 2], got {scale!r}")
    return value


def combine(base_action: np.ndarray, residual: np.ndarray, scale: float) -> np.ndarray:
    """``clip(base + scale * clip(residual), -1, 1)`` as float32."""
    residual = np.clip(np.asarray(residual, dtype=np.float64), -1.0, 1.0)
    return np.clip(base_action + scale * residual, -1.0, 1.0).astype(np.float32)


class ResidualWrapper(gym.Wrapper):
    """A single env whose action is a residual on top of ``base``.

    :param env: a TruckRoll env (``observation="state"`` for the LQR bases).
    :param base: the baseline policy acting on the env's raw observations, or its name
        (``"lqr_ff"``, see :func:`agents.controllers.registry.make_baseline`), built for ``env``.
    :param scale: the residual's authority, as a fraction of the normalised current range.
    """

    def __init__(self, env: gym.Env, base: BasePolicy | str = "lqr_ff", scale: float = 0.3) -> None:
        super().__init__(env)
        if isinstance(base, str):
            base = make_baseline(base, env.unwrapped)
        self.base = base
        self.scale = check_scale(scale)
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.base.reset()
        self._obs = obs
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, Any, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        base_action, _ = self.base.predict(self._obs)
        env_action = combine(base_action, action, self.scale)
        obs, reward, terminated, truncated, info = self.env.step(env_action)
        info["base_action"] = base_action
        self._obs = obs
        return obs, reward, terminated, truncated, info


class ResidualVecEnv(VecEnvWrapper):
    """The residual rule on a whole ``VecEnv``, with the baseline evaluated as one batch."""

    def __init__(self, venv: VecEnv, base: BasePolicy, scale: float = 0.3) -> None:
        super().__init__(venv)
        self.base = base
        self.scale = check_scale(scale)
        self._obs: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.base.reset()
        self._obs = obs
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        assert self._obs is not None, "reset() first"
        base_actions, _ = self.base.predict(self._obs)
        self.venv.step_async(combine(base_actions, actions, self.scale))

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = obs  # after an autoreset this is the new episode's first observation
        return obs, rewards, dones, infos
