"""A natively batched TruckRoll-v0: N trucks stepped with array operations.

``gymnasium.make_vec("TruckRoll-v0", num_envs=N, vectorization_mode="vector_entry_point")``.
Each sub-env has its own generator, seeded ``seed + i`` as :class:`gymnasium.vector.SyncVectorEnv`
seeds its envs, so sub-env ``i`` steps exactly as a single ``TruckRoll-v0`` reset with
``seed + i``. It is the simulator core :class:`truckroll_env.core.TruckBatch` with N trucks plus
Gymnasium's autoreset; only a reset touches a single truck. Autoreset follows ``autoreset_mode`` (``NEXT_STEP`` by default, Gymnasium's
convention; ``SAME_STEP`` puts the last observation in ``infos["final_obs"]``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from truckroll_env import simulation as sim
from truckroll_env.core import STEP_INFO_KEYS, STEP_INFO_VECTORS, TruckBatch, check_action

#: per-step info arrays of the batched env: the core's step info
INFO_KEYS: tuple[str, ...] = (*STEP_INFO_KEYS, *STEP_INFO_VECTORS, "speed")
AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
MAX_NUM_ENVS = 2**16


def check_autoreset_mode(mode: Any) -> AutoresetMode:
    """``NEXT_STEP`` or ``SAME_STEP``, given as the enum, its name or its value."""
    if isinstance(mode, AutoresetMode):
        value = mode
    elif isinstance(mode, str) and mode.upper() in AutoresetMode.__members__:
        value = AutoresetMode[mode.upper()]
    else:
        try:
            value = AutoresetMode(mode)
        except ValueError:
            value = None  # type: ignore[assignment]
    if value not in AUTORESET_MODES:
        raise ValueError(f"unknown autoreset_mode {mode!r}; valid: NEXT_STEP, SAME_STEP")
    return value


class TruckRollVectorEnv(VectorEnv):
    """N TruckRoll-v0 trucks in arrays. Takes the keyword arguments of :class:`TruckRollEnv`.

    The tandem truck's batched env (:class:`truckroll_env.tandem.vector.TruckRollTandemVectorEnv`)
    is this class with its own configuration, core and info keys (the class attributes).

    :param num_envs: number of trucks N (1 to 65536).
    :param max_episode_steps: truncation after this many steps (default: the episode length,
        ``simulation.EPISODE_SECONDS`` at the env's ``dt``); None: never truncate.
    :param autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default) or ``SAME_STEP`` (or their names).
    :param kwargs: the single env's arguments (``dt``, ``variant``, ``vehicle``, ...), except
        ``render_mode``, which the batched env does not support.
    """

    #: the configuration from the env's keyword arguments, the core, the per-step info keys
    make_config = staticmethod(sim.config_from_kwargs)
    core_class: type = TruckBatch
    info_keys: tuple[str, ...] = INFO_KEYS
    check_options = staticmethod(sim.check_options)

    def __init__(
        self,
        num_envs: int,
        max_episode_steps: int | None | str = "episode",
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        if (
            isinstance(num_envs, (bool, np.bool_))
            or not isinstance(num_envs, (int, np.integer))
            or not 1 <= num_envs <= MAX_NUM_ENVS
        ):
            raise ValueError(
                f"num_envs must be an integer in [1, {MAX_NUM_ENVS}], got {num_envs!r}"
            )
        mode = check_autoreset_mode(autoreset_mode)
        if kwargs.pop("render_mode", None) is not None:
            raise ValueError("the batched TruckRoll env does not render; use the single env")
        self.config = self.make_config(**kwargs)
        if isinstance(max_episode_steps, str) and max_episode_steps == "episode":
            max_episode_steps = self.config.episode_steps
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, (bool, np.bool_))
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(
                f"max_episode_steps must be a positive integer or None, got {max_episode_steps!r}"
            )
        self.num_envs = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.render_mode = None
        self.core = self.core_class(self.config, self.num_envs)
        self.single_action_space = spaces.Box(-1.0, 1.0, (self.config.n_actions,), np.float32)
        self._scales = self.core.observation_scales
        self.single_observation_space = spaces.Box(
            -sim.OBS_BOUND, sim.OBS_BOUND, (self._scales.size,), np.float32
        )
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.core.rngs = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._was_reset = False

    @property
    def episodes(self) -> list[sim.Episode | None]:
        return self.core.episodes

    @property
    def state(self) -> np.ndarray:
        """``(N, 14)``: the trucks' states (SI units)."""
        return self.core.state

    @property
    def step_count(self) -> np.ndarray:
        return self.core.step_count

    @property
    def _rngs(self) -> list[np.random.Generator]:
        return self.core.rngs

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every truck (``seed + i`` for truck i, or one seed per truck in a list).

        ``options`` as the single env's, plus ``"reset_mask"`` (bool array): reset only those.
        """
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, bool)))
        if mask.shape != (self.num_envs,) or mask.dtype != bool:
            raise ValueError(
                f"reset_mask must be a bool array of shape ({self.num_envs},), got {mask!r}"
            )
        self.check_options(options)
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed list must have {self.num_envs} entries, got {len(seeds)}")
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0])
        indices = np.flatnonzero(mask)
        rngs = [
            self.core.rngs[i] if seeds[i] is None else seeding.np_random(seeds[i])[0]
            for i in indices.tolist()
        ]
        self.core.reset(indices, rngs=rngs, options=options or None)
        self._needs_reset[mask] = False
        self._was_reset = True
        return self.core.observe(), {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._was_reset:
            raise gym.error.ResetNeeded("call reset() before step()")
        clipped = check_action(actions, self.config.n_actions, batch=self.num_envs)
        restart = self._needs_reset  # NEXT_STEP: these trucks restart now
        result = self.core.step(clipped, observe=~restart)
        obs = result["obs"]
        rewards = result["reward"].astype(np.float64)
        terminated = result["terminated"].copy()
        # as TimeLimit: the time limit truncates even on the step a wheel lifts off
        truncated = (
            np.zeros(self.num_envs, bool)
            if self.max_episode_steps is None
            else self.core.step_count >= self.max_episode_steps
        )
        info_keys = self.info_keys
        infos: dict[str, Any] = {key: result[key] for key in info_keys if key != "speed"}
        infos["speed"] = self.core.z[:, self.core.layout.z_speed].copy()
        valid = np.ones(self.num_envs, bool)  # which trucks' step infos are real steps
        done = terminated | truncated
        mode = self.metadata["autoreset_mode"]
        if mode == AutoresetMode.NEXT_STEP and restart.any():
            # the truck that ended last step is not stepped: it restarts, reward 0, no step info
            obs[restart] = self._restart(restart)
            rewards[restart] = 0.0
            terminated[restart] = truncated[restart] = done[restart] = False
            valid[restart] = False
            for key in info_keys:
                value = infos[key]
                infos[key] = np.where(restart.reshape((-1,) + (1,) * (value.ndim - 1)),
                                      np.zeros_like(value), value)  # fmt: skip
        if mode == AutoresetMode.SAME_STEP and done.any():
            # Gymnasium's layout: the last step's observation and info under final_*
            infos["final_obs"] = np.where(done[:, None], obs, 0.0).astype(np.float32)
            infos["_final_obs"] = done.copy()
            infos["final_info"] = {key: infos[key].copy() for key in info_keys}
            infos["final_info"].update({f"_{key}": done for key in info_keys})
            infos["_final_info"] = done.copy()
            obs[done] = self._restart(done)
            valid[done] = False
            self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        else:
            self._needs_reset = done
        for key in info_keys:
            infos[f"_{key}"] = valid
        return obs, rewards, terminated, truncated, infos

    def _restart(self, mask: np.ndarray) -> np.ndarray:
        """Reset the masked trucks (their own generators) and return their first observations."""
        indices = np.flatnonzero(mask)
        self.core.reset(indices)
        return self.core.observe(indices)
