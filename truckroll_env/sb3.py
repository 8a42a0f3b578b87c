"""The batched TruckRoll env as a Stable-Baselines3 ``VecEnv`` (SB3 does not take Gymnasium's).

>>> from truckroll_env.sb3 import TruckRollSB3VecEnv
>>> venv = TruckRollSB3VecEnv(num_envs=8)
>>> venv.seed(0)
[0, 1, 2, 3, 4, 5, 6, 7]
>>> venv.reset().shape
(8, 17)
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from truckroll_env.vector import TruckRollVectorEnv


class TruckRollSB3VecEnv(VecEnv):
    """N trucks stepped as arrays, behind SB3's ``VecEnv`` interface.

    SB3's conventions hold: a finished episode resets in the same step, its last observation in
    ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]`` telling a time
    limit from a lift-off. The info of an episode's last step also holds its rollover metrics:
    ``episode_peak_R`` (peak ``max(|R_f|, |R_r|)``) and ``rollover`` (a wheel lifted off).

    :param num_envs: number of trucks.
    :param max_episode_steps: truncation after this many steps (default: the episode length).
    :param kwargs: the arguments of :class:`truckroll_env.env.TruckRollEnv`.

    The tandem truck's adapter (:class:`truckroll_env.tandem.sb3.TruckRollTandemSB3VecEnv`) is
    this class over its batched env, its axles' load transfers and its comfort metric.
    """

    #: the batched env underneath, and the load transfers whose peak an episode reports
    vector_class: type = TruckRollVectorEnv
    load_transfer_keys: tuple[str, ...] = ("R_f", "R_r")

    def __init__(
        self, num_envs: int, max_episode_steps: int | None | str = "episode", **kwargs: Any
    ) -> None:
        self.venv = self.vector_class(
            num_envs,
            max_episode_steps=max_episode_steps,
            autoreset_mode=AutoresetMode.SAME_STEP,
            **kwargs,
        )
        self.render_mode = None
        super().__init__(
            num_envs, self.venv.single_observation_space, self.venv.single_action_space
        )
        self._actions: np.ndarray | None = None
        self._peak_R = np.zeros(num_envs)

    @property
    def config(self) -> Any:
        return self.venv.config

    def reset(self) -> VecEnvObs:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        distinct = {repr(sorted(o.items())) for o in self._options}
        if len(distinct) == 1:
            obs, _ = self.venv.reset(seed=seeds, options=self._options[0] or None)
        else:  # different options per truck: one reset per truck
            obs = np.zeros((self.num_envs, *self.observation_space.shape), np.float32)
            for i in range(self.num_envs):
                mask = np.arange(self.num_envs) == i
                seed_i = None if seeds is None else [seeds[i]] * self.num_envs
                obs_i, _ = self.venv.reset(
                    seed=seed_i, options={**self._options[i], "reset_mask": mask}
                )
                obs[i] = obs_i[i]
        self._peak_R[:] = 0.0
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        assert self._actions is not None, "step_async() first"
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        step_info = infos["final_info"] if dones.any() else infos  # final_info: the ended ones
        R = [np.abs(np.where(dones, step_info[k], infos[k])) for k in self.load_transfer_keys]
        self._peak_R = np.maximum(self._peak_R, functools.reduce(np.maximum, R))
        info_list: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            info_list[i] = {
                "terminal_observation": infos["final_obs"][i],
                "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                "episode_peak_R": float(self._peak_R[i]),
                "rollover": bool(step_info["lift_off"][i]),
                **self._episode_metrics(step_info, i),
            }
            self._peak_R[i] = 0.0
        return obs, rewards.astype(np.float32), dones, info_list

    def _episode_metrics(self, step_info: dict[str, Any], i: int) -> dict[str, Any]:
        """More metrics of truck ``i``'s ended episode for its last info (none here)."""
        return {}

    def close(self) -> None:
        self.venv.close()

    def _indices(self, indices: VecEnvIndices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.venv, attr_name) if attr_name != "render_mode" else None
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            f"the batched TruckRoll env shares its attributes; cannot set {attr_name}"
        )

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        raise AttributeError(f"the batched TruckRoll env has no per-truck method {method_name}")

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Iterable[np.ndarray]:
        return []
