"""Episodes of the simulator core stepped by torch, so that a gradient flows through them.

:class:`DifferentiableBatch` runs N episodes (drawn as the env draws them,
:func:`truckroll_env.simulation.draw_episode`) side by side with torch tensors: the same step as
the env's core, from the same definition (:func:`truckroll_env.dynamics.finish_step`: the fused
step matrices of each contact mode, the relief valves' events within the step, the orifice law;
:func:`truckroll_env.reward.step_terms`; :func:`truckroll_env.dynamics.observation`), and the
same matrices (:class:`truckroll_env.dynamics.StepTables`). Actions are torch tensors; so are the
observations, the outputs and the reward terms it returns, and every one of them is a
differentiable function of the actions so far. The discrete choices (a truck's contact mode, the
relief valves' switching instants, found to 2.4 us) carry no gradient: the gradient is that of the
piecewise-linear plant in the modes the episode ran through.

Equal to the numpy core to round-off on the same episodes and actions (tested on and off the
bump stops, with relief valves opening). CPU, or CUDA where present (``device="cuda"``); float64
by default.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from truckroll_env.dynamics import (
    A_Y,
    N_STATES,
    OUT_FLOWS,
    OUT_FORCES,
    PHI,
    R_F,
    R_R,
    SUSP_F,
    SUSP_R,
    StepTables,
    action_expansion,
    contact_modes,
    finish_step,
    observation,
)
from truckroll_env.model import PRESSURE_INDEX
from truckroll_env.reward import step_terms
from truckroll_env.simulation import EnvConfig, Episode, observation_scales


class DifferentiableBatch:
    """N episodes stepped together by torch, differentiable in the actions.

    :param config: the env's configuration (the same arguments as ``TruckRoll-v0``'s).
    :param episodes: one :class:`~truckroll_env.simulation.Episode` per truck (at ``config.dt``).
    :param device: the torch device (``"cpu"``, ``"cuda"``).
    :param dtype: the float type of the states (float64: the numpy core's precision).
    :param rngs: per truck, the generator of the sensor observation's noise (the env's
        ``np_random`` after the reset, for equality with it); default: none drawn when the
        noise is zero, else fresh generators seeded 0, 1, ...
    :param tables: the step's matrices to share with another batch of the same configuration.

    Attributes: ``state`` ``(N, 14)`` (SI, :data:`truckroll_env.model.STATE_NAMES`),
    ``step_count`` (all trucks step together), ``peak_R`` ``(N,)`` the running peak ``max |R|``.
    """

    def __init__(
        self,
        config: EnvConfig,
        episodes: Sequence[Episode],
        device: str | torch.device = "cpu",
        dtype: torch.dtype = torch.float64,
        rngs: Sequence[np.random.Generator] | None = None,
        tables: StepTables | None = None,
    ) -> None:
        if not isinstance(config, EnvConfig):
            raise ValueError(f"config must be an EnvConfig, got {config!r}")
        if not episodes:
            raise ValueError("episodes: give at least one Episode")
        for j, episode in enumerate(episodes):
            if not isinstance(episode, Episode) or episode.plant.dt != config.dt:
                raise ValueError(f"episode {j} is not an Episode at dt {config.dt}")
        self.config = config
        self.episodes = list(episodes)
        self.num_envs = N = len(self.episodes)
        self.device, self.dtype = torch.device(device), dtype
        self.tables = tables if tables is not None else StepTables(config)
        self._plants = [e.plant for e in self.episodes]
        steps = max(e.steering.size for e in self.episodes)
        steering = np.zeros((N, steps))
        rate = np.zeros((N, steps))
        for i, e in enumerate(self.episodes):
            steering[i, : e.steering.size] = e.steering
            rate[i, : e.steering_rate.size] = e.steering_rate
        like = torch.zeros((), dtype=dtype, device=self.device)
        self._steering_np = steering
        self._steering = torch.as_tensor(steering, dtype=dtype, device=self.device)
        self._steering_rate = torch.as_tensor(rate, dtype=dtype, device=self.device)
        self._speed = torch.as_tensor([e.speed for e in self.episodes], dtype=dtype,
                                      device=self.device)[:, None]  # fmt: skip
        self._inv_scales = torch.as_tensor(1.0 / observation_scales(config), dtype=dtype,
                                           device=self.device)  # fmt: skip
        self._expansion = torch.as_tensor(action_expansion(config).T, dtype=dtype,
                                          device=self.device)  # fmt: skip
        self._preview = 1 + config.preview_stride * np.arange(1, config.n_preview + 1)
        self._history = config.preview_stride * np.arange(1, config.n_history + 1)
        noisy = config.observation == "sensors" and config.sensor_noise > 0
        if rngs is None and noisy:
            rngs = [np.random.default_rng(i) for i in range(N)]
        if rngs is not None and len(rngs) != N:
            raise ValueError(f"rngs: one generator per episode ({N}), got {len(rngs)}")
        self.rngs = list(rngs) if rngs is not None else None
        self._like = like
        self._clear()

    def reset(self) -> torch.Tensor:
        """Back to the episodes' start (every state zero); return the first observation."""
        self._clear()
        return self.observe()

    def _clear(self) -> None:
        N = self.num_envs
        self.state = torch.zeros((N, N_STATES), dtype=self.dtype, device=self.device)
        self.actions = torch.zeros((N, self.config.n_actions), dtype=self.dtype,
                                   device=self.device)  # fmt: skip
        self.step_count = 0
        self.peak_R = torch.zeros(N, dtype=self.dtype, device=self.device)
        self._out: torch.Tensor | None = None

    def _rows(self, k: int, actions: torch.Tensor) -> torch.Tensor:
        """The trucks' rows ``z`` (:data:`truckroll_env.dynamics.Z_LAYOUT`) for the step from k."""
        if getattr(self, "_one", None) is None:
            self._one = torch.ones((self.num_envs, 1), dtype=self.dtype, device=self.device)
        return torch.cat([self.state, self._steering[:, k + 1 : k + 2],
                          self._steering_rate[:, k + 1 : k + 2], self._speed,
                          self._steering[:, k : k + 1], self._one, actions.to(self.dtype)], 1)  # fmt: skip

    def step(self, actions: torch.Tensor, terms: bool = True) -> dict[str, torch.Tensor]:
        """One step of every truck with its normalised action (``(N, n_actions)``, clipped to
        [-1, 1] as the env clips it: no gradient flows through a clipped entry).

        :param terms: also the reward and its terms; ``False``: only the observation, the
            outputs, the pressures and the events (a learner with a loss of its own, faster).

        :return: ``obs``, ``reward``, ``terminated`` (lift-off, or the travel limit where the
            config terminates on it), the outputs ``R_f, R_r, susp_roll_f, susp_roll_r, phi,
            a_y``, ``pressures`` ``(N, 4)`` (Pa), ``F_act``, ``load_flow``, ``currents``,
            ``relief_active``, ``travel_violation``, ``lift_off``, every cost term of
            :func:`truckroll_env.reward.step_terms`, ``cost`` (the constraint cost) and
            ``episode_peak_R``: all ``(N,)`` or ``(N, 4)`` tensors.
        """
        if actions.shape != (self.num_envs, self.config.n_actions):
            raise ValueError(f"actions must have shape {(self.num_envs, self.config.n_actions)}, "
                             f"got {tuple(actions.shape)}")  # fmt: skip
        finite = torch.isfinite(actions.detach()).all(1)
        if not bool(finite.all()):  # as the env: NaN is no action (and would spread to the state)
            rows = torch.nonzero(~finite).flatten().tolist()
            raise ValueError(f"actions must be finite; the rows of trucks {rows} are not")
        k = self.step_count
        if k + 1 >= self._steering.shape[1]:
            raise ValueError(f"the episodes' steering ends at step {self._steering.shape[1] - 1}")
        actions = torch.clamp(actions.to(self.dtype), -1.0, 1.0)
        z = self._rows(k, actions)
        contact = contact_modes(torch, z.detach(), self.config.vehicle.susp_roll_max).cpu().numpy()
        entries = self._free_entries()
        touching = np.flatnonzero(contact.any(axis=1))
        if touching.size:  # on a bump stop: that truck's step is its contact mode's
            entries = entries.copy()
            entries[touching] = self.tables.entries([self._plants[i] for i in touching.tolist()],
                                                    contact[touching])  # fmt: skip
        F, _ = self.tables.stacked(torch, self._like)
        index = torch.as_tensor(entries, device=self.device)
        out = torch.matmul(z[:, None, :], F[index])[:, 0]
        out, relieved = finish_step(torch, z, out, lambda idx: entries[idx], self.tables)
        self.state = out[:, :N_STATES]
        self.step_count = k + 1
        self._out = out
        z_next = torch.cat([self.state, z[:, N_STATES:]], 1)
        if not terms:
            R_f, R_r, s_f, s_r = out[:, R_F], out[:, R_R], out[:, SUSP_F], out[:, SUSP_R]
            smax = self.config.vehicle.susp_roll_max
            return {"obs": self.observe(z_next, out), "R_f": R_f, "R_r": R_r,
                    "susp_roll_f": s_f, "susp_roll_r": s_r, "pressures": out[:, PRESSURE_INDEX],
                    "relief_active": relieved,
                    "travel_violation": (s_f.abs() > smax) | (s_r.abs() > smax),
                    "lift_off": (R_f.abs() >= 1.0) | (R_r.abs() >= 1.0)}  # fmt: skip
        peak = torch.maximum(self.peak_R, torch.maximum(out[:, R_F].abs(), out[:, R_R].abs()))
        power = (actions * actions).sum(1) / self.config.n_actions
        rise = (peak - self.peak_R) * float(self.config.reward == "peak")
        terms = step_terms(out[:, R_F], out[:, R_R], out[:, SUSP_F], out[:, SUSP_R], power,
                           self.config.reward_weights, self.config.vehicle.susp_roll_max, rise,
                           relieved)  # fmt: skip
        self.peak_R = peak
        result = {
            "obs": self.observe(z_next, out),
            "reward": terms["reward"],
            "terminated": terms["lift_off"] | (terms["travel_violation"]
                                               & self.config.terminate_on_travel_limit),
            "R_f": out[:, R_F], "R_r": out[:, R_R], "susp_roll_f": out[:, SUSP_F],
            "susp_roll_r": out[:, SUSP_R], "phi": out[:, PHI], "a_y": out[:, A_Y],
            "pressures": out[:, PRESSURE_INDEX], "F_act": out[:, OUT_FORCES],
            "load_flow": out[:, OUT_FLOWS], "currents": actions @ self._expansion,
            "relief_active": relieved, "episode_peak_R": peak,
        }  # fmt: skip
        for name, value in terms.items():
            if name not in ("reward", "cost", "constraint_cost"):
                result[name] = value
        result["reward_cost"] = terms["cost"]
        result["cost"] = terms["constraint_cost"]
        return result

    def _free_entries(self) -> np.ndarray:
        """Each truck's entry with both axles off their stops (kept while the tables last)."""
        if getattr(self, "_free_generation", None) != self.tables.generation:
            free = np.zeros((self.num_envs, 2), dtype=np.int64)
            self._free = self.tables.entries(self._plants, free)
            self._free_generation = self.tables.generation
        return self._free

    def observe(self, z: torch.Tensor | None = None, out: torch.Tensor | None = None) -> torch.Tensor:
        """The trucks' observations as the env's (same layout and scales), as a tensor."""
        cfg = self.config
        k = self.step_count
        if z is None:  # at the episodes' start: the rows the core's reset writes
            zero = torch.zeros_like(self._speed)
            z = torch.cat([self.state, self._steering[:, :1], self._steering_rate[:, :1],
                           self._speed, zero, zero + 1.0, self.actions], 1)  # fmt: skip
        if cfg.observation != "state" and out is None:
            out = self._outputs_now(z)
        extra = []
        if cfg.n_preview:  # as the core: the samples k + stride j ahead
            extra.append(self._steering[:, (k - 1 + self._preview).tolist()])
        if cfg.n_history:
            back = k - self._history
            past = self._steering[:, np.maximum(back, 0).tolist()]
            extra.append(past * torch.as_tensor(back >= 0, dtype=self.dtype, device=self.device))
        if cfg.reward == "peak":
            extra.append(self.peak_R[:, None])
        noise = None
        if self.rngs is not None and cfg.observation == "sensors" and cfg.sensor_noise > 0:
            n_obs = self._inv_scales.numel()
            noise = torch.as_tensor(np.array([cfg.sensor_noise * r.standard_normal(n_obs)
                                              for r in self.rngs]), dtype=self.dtype,
                                    device=self.device)  # fmt: skip
        return observation(torch, z, out, torch.cat(extra, 1) if extra else None, noise,
                           self._inv_scales, cfg)  # fmt: skip

    def _outputs_now(self, z: torch.Tensor) -> torch.Tensor:
        """The rows ``[state, outputs]`` at the current instant (before any step: the reset's)."""
        free = np.zeros((self.num_envs, 2), dtype=np.int64)
        entries = torch.as_tensor(self.tables.entries(self._plants, free), device=self.device)
        _, W = self.tables.stacked(torch, self._like)
        tail = torch.cat([z[:, :N_STATES], z[:, N_STATES : N_STATES + 1],
                          torch.ones_like(z[:, :1]), self.actions], 1)  # fmt: skip
        return torch.cat([z[:, :N_STATES], torch.matmul(tail[:, None, :], W[entries])[:, 0]], 1)


def rollout_terms(batch: DifferentiableBatch, policy: Any, steps: int | None = None) -> dict[str, Any]:
    """Run ``policy`` (``obs -> actions``, torch) through the batch's episodes from their start;
    return the per-step tensors stacked over time (``(steps, N)``, ``(steps, N, 4)``).

    :param steps: how many steps (default: the episode length of the configuration).
    """
    steps = batch.config.episode_steps if steps is None else int(steps)
    obs = batch.reset()
    history: dict[str, list[torch.Tensor]] = {}
    for _ in range(steps):
        info = batch.step(policy(obs))
        obs = info.pop("obs")
        for key, value in info.items():
            history.setdefault(key, []).append(value)
    return {key: torch.stack(values) for key, values in history.items()}


__all__ = ["DifferentiableBatch", "rollout_terms"]
