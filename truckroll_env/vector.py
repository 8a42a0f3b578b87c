"""A natively batched TruckRoll-v0: N trucks stepped with array operations.

``gymnasium.make_vec("TruckRoll-v0", num_envs=N, vectorization_mode="vector_entry_point")``.
Each sub-env has its own generator, seeded ``seed + i`` as :class:`gymnasium.vector.SyncVectorEnv`
seeds its envs, so sub-env ``i`` steps exactly as a single ``TruckRoll-v0`` reset with
``seed + i``. The step itself is one batched matrix product for all N trucks; only a reset touches
a single truck. Autoreset follows ``autoreset_mode`` (``NEXT_STEP`` by default, Gymnasium's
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
from truckroll_env.reward import COST_TERMS

#: per-step info arrays of the batched env
INFO_KEYS: tuple[str, ...] = (
    "R_f", "R_r", "phi", "a_y", "delta_f", "speed", *COST_TERMS, "cost",
    "lift_off", "travel_violation", "relief_active",
)  # fmt: skip


class TruckRollVectorEnv(VectorEnv):
    """N TruckRoll-v0 trucks in arrays. Takes the keyword arguments of :class:`TruckRollEnv`.

    :param num_envs: number of trucks N.
    :param max_episode_steps: truncation after this many steps (the registered 500 by default).
    :param autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default) or ``SAME_STEP``.
    :param kwargs: the single env's arguments (``dt``, ``variant``, ``vehicle``, ...), except
        ``render_mode``, which the batched env does not support.
    """

    def __init__(
        self,
        num_envs: int,
        max_episode_steps: int | None = 500,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if max_episode_steps is not None and (
            not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1
        ):
            raise ValueError(
                f"max_episode_steps must be a positive integer, got {max_episode_steps!r}"
            )
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"unknown autoreset_mode {autoreset_mode!r}; valid: NEXT_STEP, SAME_STEP"
            ) from None
        if mode == AutoresetMode.DISABLED:
            raise ValueError("autoreset_mode DISABLED is not supported; use NEXT_STEP or SAME_STEP")
        if kwargs.pop("render_mode", None) is not None:
            raise ValueError("the batched TruckRoll env does not render; use the single env")
        self.config = sim.config_from_kwargs(**kwargs)
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.render_mode = None
        self.single_action_space = spaces.Box(-1.0, 1.0, (self.config.n_actions,), np.float32)
        self._scales = sim.observation_scales(self.config)
        self.single_observation_space = spaces.Box(
            -sim.OBS_BOUND, sim.OBS_BOUND, (self._scales.size,), np.float32
        )
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

        n, N = 14, self.num_envs
        self._rngs: list[np.random.Generator] = [seeding.np_random()[0] for _ in range(N)]
        self.episodes: list[sim.Episode | None] = [None] * N
        self.state = np.zeros((N, n))
        self.step_count = np.zeros(N, dtype=np.int64)
        self._Ad = np.zeros((N, n, n))
        self._Bd1 = np.zeros((N, n))
        self._Bd2 = np.zeros((N, n, 4))
        self._C = np.zeros((N, len(sim.PLANT_OUTPUTS), n))
        self._D1 = np.zeros((N, len(sim.PLANT_OUTPUTS)))
        self._D2 = np.zeros((N, len(sim.PLANT_OUTPUTS), 4))
        self._steering = np.zeros((N, 0))
        self._steering_rate = np.zeros((N, 0))
        self._speed = np.zeros(N)
        self._needs_reset = np.zeros(N, dtype=bool)
        self._was_reset = False

    # -- resets -----------------------------------------------------------------------------------

    def _reset_one(self, i: int, seed: int | None, options: dict[str, Any] | None) -> None:
        if seed is not None:
            self._rngs[i] = seeding.np_random(seed)[0]
        episode = sim.draw_episode(self.config, self._rngs[i], options)
        plant = episode.plant
        self.episodes[i] = episode
        self.state[i] = 0.0
        self.step_count[i] = 0
        self._Ad[i], self._Bd1[i], self._Bd2[i] = plant.Ad, plant.Bd1, plant.Bd2
        self._C[i], self._D1[i], self._D2[i] = plant.C, plant.D1, plant.D2
        steps = episode.steering.size
        if self._steering.shape[1] != steps:
            self._steering = np.zeros((self.num_envs, steps))
            self._steering_rate = np.zeros((self.num_envs, steps))
        self._steering[i] = episode.steering
        self._steering_rate[i] = episode.steering_rate
        self._speed[i] = episode.speed

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every truck (``seed + i`` for truck i, or one seed per truck in a list).

        ``options`` as the single env's, plus ``"reset_mask"`` (bool array): reset only those.
        """
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, bool)), dtype=bool)
        if mask.shape != (self.num_envs,):
            raise ValueError(f"reset_mask must have shape ({self.num_envs},), got {mask.shape}")
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed list must have {self.num_envs} entries, got {len(seeds)}")
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0])
        for i in np.flatnonzero(mask):
            self._reset_one(int(i), seeds[i], options or None)
        self._needs_reset[mask] = False
        self._was_reset = True
        zero = np.zeros((self.num_envs, 4))
        outputs = sim.plant_outputs(self.state, self._C, self._D1, self._D2, self._steer(0), zero)
        return self._observe(outputs), {}

    # -- stepping ---------------------------------------------------------------------------------

    def _steer(self, offset: int) -> np.ndarray:
        k = self.step_count + offset
        horizon = self._steering.shape[1]
        inside = k < horizon
        values = self._steering[np.arange(self.num_envs), np.minimum(k, horizon - 1)]
        for i in np.flatnonzero(~inside):  # past the precomputed horizon: rare
            values[i] = sim.steering_at(self.episodes[i], int(k[i]))[0]  # type: ignore[arg-type]
        return values

    def _steer_rate(self) -> np.ndarray:
        k = self.step_count
        horizon = self._steering_rate.shape[1]
        values = self._steering_rate[np.arange(self.num_envs), np.minimum(k, horizon - 1)]
        for i in np.flatnonzero(k >= horizon):
            values[i] = sim.steering_at(self.episodes[i], int(k[i]))[1]  # type: ignore[arg-type]
        return values

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._was_reset:
            raise gym.error.ResetNeeded("call reset() before step()")
        clipped = sim.check_action(actions, self.config.n_actions, batch=self.num_envs)
        currents = sim.currents_from_action(clipped, self.config.actuator.i_max)
        restart = self._needs_reset.copy()  # NEXT_STEP: these trucks restart now
        self.state, relieved = sim.advance(
            self.state, self._Ad, self._Bd1, self._Bd2, self._steer(0), currents,
            self.config.actuator.P_s,
        )  # fmt: skip
        self.step_count += 1
        delta = self._steer(0)
        outputs = sim.plant_outputs(self.state, self._C, self._D1, self._D2, delta, currents)
        terms = sim.evaluate_step(self.config, outputs, currents)
        rewards = terms["reward"].astype(np.float64)
        terminated = terms["terminated"].copy()
        # as TimeLimit: the time limit truncates even on the step a wheel lifts off
        truncated = (
            np.zeros(self.num_envs, bool)
            if self.max_episode_steps is None
            else self.step_count >= self.max_episode_steps
        )
        infos: dict[str, Any] = {
            "R_f": outputs[:, 0], "R_r": outputs[:, 1], "phi": outputs[:, 4],
            "a_y": outputs[:, 5], "delta_f": delta, "speed": self._speed.copy(),
            "relief_active": relieved,
        }  # fmt: skip
        for name in (*COST_TERMS, "cost", "lift_off", "travel_violation"):
            infos[name] = terms[name]
        valid = np.ones(self.num_envs, bool)  # which trucks' step infos are real steps
        obs = np.zeros((self.num_envs, self._scales.size), np.float32)
        running = ~restart  # a restarting truck's observation comes from its reset, below
        if running.any():
            obs[running] = self._observe(outputs[running], running)
        done = terminated | truncated
        mode = self.metadata["autoreset_mode"]
        if mode == AutoresetMode.NEXT_STEP and restart.any():
            # the truck that ended last step is not stepped: it restarts, reward 0, no step info
            obs[restart] = self._restart(restart)
            rewards[restart] = 0.0
            terminated[restart] = truncated[restart] = done[restart] = False
            valid[restart] = False
            for key in INFO_KEYS:
                infos[key] = np.where(restart, np.zeros_like(infos[key]), infos[key])
        if mode == AutoresetMode.SAME_STEP and done.any():
            # Gymnasium's layout: the last step's observation and info under final_*
            infos["final_obs"] = np.where(done[:, None], obs, 0.0).astype(np.float32)
            infos["_final_obs"] = done.copy()
            infos["final_info"] = {key: infos[key].copy() for key in INFO_KEYS}
            infos["final_info"].update({f"_{key}": done.copy() for key in INFO_KEYS})
            infos["_final_info"] = done.copy()
            obs[done] = self._restart(done)
            valid[done] = False
        else:
            self._needs_reset = done
        for key in INFO_KEYS:
            infos[f"_{key}"] = valid.copy()
        return obs, rewards, terminated, truncated, infos

    def _restart(self, mask: np.ndarray) -> np.ndarray:
        """Reset the masked trucks (their own generators) and return their first observations."""
        for i in np.flatnonzero(mask):
            self._reset_one(int(i), None, None)
        outputs = sim.plant_outputs(
            self.state[mask], self._C[mask], self._D1[mask], self._D2[mask],
            self._steering[mask, 0], np.zeros((int(mask.sum()), 4)),
        )  # fmt: skip
        return self._observe(outputs, mask)

    def _observe(self, outputs: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        idx = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        k = self.step_count[idx]
        horizon = self._steering.shape[1]
        kk = np.minimum(k, horizon - 1)
        delta = self._steering[idx, kk]
        rate = self._steering_rate[idx, kk]
        if np.any(k >= horizon):
            full_delta, full_rate = self._steer(0), self._steer_rate()
            delta, rate = full_delta[idx], full_rate[idx]
        x = self.state[idx]
        cfg = self.config
        ahead = k[:, None] + cfg.preview_stride * np.arange(1, cfg.n_preview + 1)[None, :]
        preview = self._steering[idx[:, None], np.minimum(ahead, horizon - 1)]
        for j in np.flatnonzero(np.any(ahead >= horizon, axis=1)):  # past the horizon: rare
            preview[j] = sim.preview_at(self.episodes[idx[j]], int(k[j]), cfg)  # type: ignore[arg-type]
        if cfg.observation == "sensors" and cfg.sensor_noise > 0:
            # per-truck generators, in the single env's order: identical trajectories
            return np.stack([
                sim.observe(cfg, self._scales, x[j], outputs[j], delta[j], rate[j],
                            self._speed[i], self._rngs[i], preview[j])
                for j, i in enumerate(idx)
            ])  # fmt: skip
        return sim.observe(
            cfg, self._scales, x, outputs, delta, rate, self._speed[idx], self._rngs[0], preview
        )
