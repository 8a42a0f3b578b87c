"""The simulator core: N >= 1 trucks stepped together (numpy only, no Gymnasium).

:class:`TruckBatch` owns everything that makes a TruckRoll step: the states, each truck's episode
(plant, manoeuvre, steering and its preview), the random generators, the physical limits, the
reward terms and one info schema. :class:`truckroll_env.env.TruckRollEnv` is the core with N = 1
plus the Gymnasium API, :class:`truckroll_env.vector.TruckRollVectorEnv` the core with N plus
autoreset; the SB3 adapter wraps the latter, and the evaluation, the bounds' replay, the LQR sweep
and the seed analyses run their episodes through :func:`rollout` over the core.

One step is one fused product. Each truck keeps a row ``z`` (:data:`Z_LAYOUT`): its state, the
steering it will see next, its speed, the steering held over this step, a constant 1 and its
normalised action. A plant's step matrix maps ``z`` to the next state and the plant outputs
(:data:`truckroll_env.simulation.PLANT_OUTPUTS`) at once; the relief valves then clip the
pressures (and the outputs are corrected for it), and the ``"state"`` observation is ``z``'s first
17 entries over their scales. Trucks that share a plant (speeds lie on a 0.5 km/h grid) share a
matrix: a batch is stepped by one batched product per group of plants.

A single truck (N = 1) takes :meth:`TruckBatch.step_one`, the same arithmetic on Python floats
after the product (numpy's per-call cost would dominate a 14-state step); the reward is the one
definition :func:`truckroll_env.reward.step_terms` either way.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from truckroll_env.dynamics import (  # noqa: F401  (the layout, re-exported for the core's users)
    A_Y,
    N_OUT,
    N_STATE_OBS,
    N_STATES,
    OUT_FLOWS,
    OUT_FORCES,
    OUT_NAMES,
    OUT_OUTPUTS,
    OUT_SAMPLES,
    PHI,
    R_F,
    R_R,
    SUSP_F,
    SUSP_R,
    Z_ACTION,
    Z_DELTA_NEXT,
    Z_DELTA_NOW,
    Z_LAYOUT,
    Z_ONE,
    Z_RATE_NEXT,
    Z_SPEED,
    StepTables,
    action_expansion,
    contact_modes,
    finish_step,
    observation,
    output_map,
    output_rows,
    step_matrix,
    two_axle_layout,
)
from truckroll_env.layout import StepLayout
from truckroll_env.model import PRESSURE_INDEX, SPOOL_INDEX
from truckroll_env.reward import COST_TERMS, step_terms
from truckroll_env.simulation import (
    MAX_TABLE_ENTRIES,
    OBS_BOUND,
    PLANT_OUTPUTS,
    EnvConfig,
    Episode,
    draw_episode,
    observation_scales,
)

_P0, _P1, _P2, _P3 = PRESSURE_INDEX.tolist()

#: per-truck scalars of a step's info, in every consumer (single env, batch, evaluation)
STEP_INFO_KEYS: tuple[str, ...] = (
    *PLANT_OUTPUTS[:5], "a_y", "delta_f", *COST_TERMS, "reward_cost", "cost", "travel_violation",
    "lift_off",
    "relief_active", "episode_peak_R",
)  # fmt: skip
#: per-truck vectors of a step's info: valve currents (A), actuator forces (N), load flows (m^3/s)
STEP_INFO_VECTORS: tuple[str, ...] = ("currents", "F_act", "load_flow")
_BOOL_INFO = ("travel_violation", "lift_off", "relief_active")


def check_action(action: Any, n_actions: int, batch: int | None = None) -> np.ndarray:
    """Validate an action (``ValueError`` on a wrong shape, NaN or inf), then clip it to [-1, 1]
    (the documented clipping: currents beyond ``i_max`` are the valve's saturation)."""
    a = np.asarray(action, dtype=np.float64)
    expected = (n_actions,) if batch is None else (batch, n_actions)
    if a.shape != expected:
        raise ValueError(f"action must have shape {expected}, got {a.shape}")
    low, high = a.min(), a.max()
    if not (-np.inf < low and high < np.inf):  # NaN fails both comparisons
        raise ValueError(f"action must be finite, got {action!r}")
    if low < -1.0 or high > 1.0:
        a = np.minimum(np.maximum(a, -1.0), 1.0)
    elif a is action:
        a = a.copy()  # the caller's array stays the caller's
    return a


class BatchCore:
    """What every batch of trucks shares, whatever its plant: the rows ``z`` of N trucks, each
    truck's plant and generator, and the step's product grouped by plant.

    Trucks that share a plant share its step matrix (:func:`~truckroll_env.dynamics.step_matrix`):
    the batch is stepped by one batched product per group of plants (:meth:`_product`), a truck on
    a bump stop by its contact mode's matrix (:meth:`_contact_matrix`), and the relief valves'
    finish reads the entries of :attr:`tables` (:meth:`_entries`). The two-axle
    :class:`TruckBatch` and the tandem truck's batch
    (:class:`truckroll_env.tandem.core.TandemBatch`) are this core with their own episodes,
    rewards and infos.

    :param config: the env's configuration (kept as ``config``).
    :param num_envs: number of trucks N.
    :param layout: the step's descriptor (:class:`~truckroll_env.layout.StepLayout`).
    :param tables: what the step tables are built from (the two-axle configuration, or the layout).
    """

    def __init__(self, config: Any, num_envs: int, layout: StepLayout,
                 tables: Any = None) -> None:  # fmt: skip
        self.config = config
        self.layout = layout
        self.num_envs = N = int(num_envs)
        self.n_actions = layout.n_actions
        self.rngs: list[np.random.Generator] = [np.random.default_rng() for _ in range(N)]
        self.episodes: list[Any] = [None] * N
        self.step_count = np.zeros(N, dtype=np.int64)
        self.peak_R = np.zeros(N)
        # one spare row: the padding of the grouped product points at it
        self._zbuf = np.zeros((N + 1, layout.z_width))
        self.z = self._zbuf[:N]
        self.z[:, layout.z_one] = 1.0
        self._plants: list[Any] = [None] * N
        #: the step's matrices per plant and contact mode, and the relief modes' transitions
        self.tables = StepTables(layout if tables is None else tables)
        self._slot = np.zeros(N, dtype=np.intp)  # each truck's plant, as an index into _matrices
        self._slot_of: dict[int, int] = {}
        self._matrices: list[np.ndarray] = []
        self._slot_plants: list[Any] = []
        self._stack: np.ndarray | None = None  # the step matrices of the slots, stacked
        self._unreset = N  # trucks never reset yet
        self._rows = np.arange(N)
        self._groups_dirty = True
        self._group: Any = None

    def _use_plant(self, i: int, plant: Any) -> None:
        """Truck ``i`` drives ``plant`` from now on (its free step matrix slotted for the product)."""
        if self._plants[i] is not plant:
            self._plants[i] = plant
            self._groups_dirty = True
            s = self._slot_of.get(id(plant))
            if s is None:
                s = self._slot_of[id(plant)] = len(self._matrices)
                self._matrices.append(step_matrix(plant, self.tables.config))
                self._slot_plants.append(plant)  # keeps id() unique while slotted
            self._slot[i] = s
            if len(self._matrices) > 2 * self.num_envs + 8:
                self._prune()

    def _regroup(self) -> None:
        """Group the trucks by plant for the batched product (after resets changed plants)."""
        if self._unreset:
            raise RuntimeError("TruckBatch.step() before every truck was reset")
        in_use = np.unique(self._slot)
        if in_use.size < len(self._matrices) and (
            in_use.size == 1 or 2 * in_use.size < len(self._matrices)
        ):
            self._prune()
        slot = self._slot
        n_slots = len(self._matrices)
        if n_slots == 1:
            self._group = (self._matrices[0], None, None, None)
        else:
            order = np.argsort(slot, kind="stable")
            counts = np.bincount(slot, minlength=n_slots)
            width = int(counts.max())
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            rank = np.arange(self.num_envs) - np.repeat(starts, counts)  # place within its group
            pad = np.full((n_slots, width), self.num_envs, dtype=np.intp)  # the spare row
            pad[slot[order], rank] = order
            position = np.empty(self.num_envs, dtype=np.intp)  # each truck's row in the groups
            position[order] = slot[order] * width + rank
            if self._stack is None or self._stack.shape[0] != n_slots:
                self._stack = np.stack(self._matrices)  # only when plants come or go
            self._group = (self._stack, pad, position, None)
        self._groups_dirty = False

    def _prune(self) -> None:
        """Forget the plants no truck drives any more (bounds the stack and the plants it holds)."""
        self._stack = None
        in_use = np.unique(self._slot).tolist()
        keep = {s: k for k, s in enumerate(in_use)}
        self._matrices = [self._matrices[s] for s in in_use]
        self._slot_plants = [self._slot_plants[s] for s in in_use]
        self._slot_of = {pid: keep[s] for pid, s in self._slot_of.items() if s in keep}
        self._slot[:] = np.array([keep[int(s)] for s in self._slot.tolist()], dtype=np.intp)

    def _product(self) -> np.ndarray:
        """``(N, N_OUT + samples)``: every truck's row times its plant's step matrix."""
        if self._groups_dirty:
            self._regroup()
        stack, pad, position, _ = self._group
        if pad is None:
            return self.z @ stack
        grouped = np.matmul(self._zbuf[pad], stack)  # (plants, width, columns)
        return np.take(grouped.reshape(-1, stack.shape[2]), position, axis=0)

    def _contact_matrix(self, i: int, contact: tuple[int, ...]) -> np.ndarray:
        plant = self._plants[i]
        assert plant is not None
        return step_matrix(plant, self.tables.config, contact)

    def _entries(self, idx: np.ndarray, contact: np.ndarray) -> np.ndarray:
        """The :class:`~truckroll_env.dynamics.StepTables` entries of the trucks ``idx``."""
        return self.tables.entries([self._plants[i] for i in idx.tolist()], contact[idx])  # type: ignore[misc]


class TruckBatch(BatchCore):
    """N two-axle trucks, each with its own episode and generator, stepped as arrays.

    :param config: the validated configuration (the env's arguments).
    :param num_envs: number of trucks N.

    Attributes: ``episodes`` (one :class:`~truckroll_env.simulation.Episode` per truck),
    ``step_count`` ``(N,)``, ``peak_R`` ``(N,)`` (running peak ``max|R|`` of each episode),
    ``rngs`` (one generator per truck), ``observation_scales`` and the state view :attr:`state`.
    """

    def __init__(self, config: EnvConfig, num_envs: int = 1) -> None:
        if not isinstance(config, EnvConfig):
            raise ValueError(f"config must be an EnvConfig, got {config!r}")
        steps = config.episode_steps + 1 + config.n_preview * config.preview_stride
        if num_envs * steps > MAX_TABLE_ENTRIES:
            raise ValueError(
                f"num_envs x episode steps = {num_envs} x {steps} exceeds {MAX_TABLE_ENTRIES} "
                f"(the steering tables would not fit): use fewer trucks or a larger dt"
            )
        super().__init__(config, num_envs, two_axle_layout(config), config)
        N = self.num_envs
        self.observation_scales = observation_scales(config)
        self._inv_scales = 1.0 / self.observation_scales
        self._expansion = action_expansion(config)
        self._act = config.actuator
        self._orifice = config.valve_flow == "orifice"
        self._steering = np.zeros((N, 0))
        self._steering_rate = np.zeros((N, 0))
        self._preview_offsets = 1 + config.preview_stride * np.arange(1, config.n_preview + 1)
        self._history_offsets = config.preview_stride * np.arange(1, config.n_history + 1)
        self._weights = config.reward_weights
        self._smax = config.vehicle.susp_roll_max
        self._terminate_on_travel = config.terminate_on_travel_limit
        self._P_s = config.actuator.P_s
        self._peak_one = 0.0
        self._susp_one = (0.0, 0.0)
        self._peak_reward = config.reward == "peak"
        self._plain_state_obs = (
            config.observation == "state" and not config.n_preview and not config.n_history
            and not self._peak_reward
        )  # fmt: skip
        # steps of steering a step reads ahead: the next sample and the farthest preview
        self._lookahead = 2 + (int(self._preview_offsets[-1]) if config.n_preview else 0)

    # -- state ------------------------------------------------------------------------------------

    @property
    def state(self) -> np.ndarray:
        """``(N, 14)``: the trucks' states (a view; SI units, :data:`STATE_NAMES`)."""
        return self.z[:, :N_STATES]

    # -- resets -----------------------------------------------------------------------------------

    def reset(
        self,
        indices: Sequence[int] | np.ndarray | None = None,
        rngs: Sequence[np.random.Generator] | None = None,
        options: Mapping[str, Any] | None = None,
        episodes: Sequence[Episode] | None = None,
    ) -> None:
        """Start new episodes for the trucks ``indices`` (default: all).

        :param indices: which trucks.
        :param rngs: a generator per index to use from now on (default: keep each truck's).
        :param options: reset options for every one of them (``simulation.OPTION_KEYS``).
        :param episodes: instead of drawing, run these episodes (one per index).
        """
        idx = self._rows if indices is None else np.asarray(indices, dtype=np.intp).reshape(-1)
        for j, i in enumerate(idx.tolist()):
            if rngs is not None:
                self.rngs[i] = rngs[j]
            if episodes is not None:
                episode = episodes[j]
                if not isinstance(episode, Episode) or episode.plant.dt != self.config.dt:
                    raise ValueError(f"episode {j} is not an Episode at dt {self.config.dt}")
            else:
                episode = draw_episode(self.config, self.rngs[i], options)
            self._start(i, episode)

    def _start(self, i: int, episode: Episode) -> None:
        if self.episodes[i] is None:
            self._unreset -= 1
        self.episodes[i] = episode
        self._use_plant(i, episode.plant)
        steps = episode.steering.size
        if self._steering.shape[1] != steps:
            self._resize_tables(steps)
        self._steering[i] = episode.steering
        self._steering_rate[i] = episode.steering_rate
        self.step_count[i] = 0
        self.peak_R[i] = 0.0
        if i == 0:
            self._peak_one = 0.0
            self._susp_one = (0.0, 0.0)
        row = self.z[i]
        row[:N_STATES] = 0.0
        row[Z_DELTA_NEXT] = episode.steering[0]  # what the first observation shows
        row[Z_RATE_NEXT] = episode.steering_rate[0]
        row[Z_SPEED] = episode.speed
        row[Z_DELTA_NOW] = 0.0
        row[Z_ACTION:] = 0.0

    def _resize_tables(self, steps: int) -> None:
        old, old_rate = self._steering, self._steering_rate
        self._steering = np.zeros((self.num_envs, steps))
        self._steering_rate = np.zeros((self.num_envs, steps))
        for i, ep in enumerate(self.episodes):  # only when episodes of another length mix
            if ep is not None and i < old.shape[0] and old.shape[1]:
                self._fill_table(i, ep, steps)
        del old, old_rate

    def _fill_table(self, i: int, episode: Episode, steps: int) -> None:
        t = np.arange(steps) * self.config.dt
        self._steering[i] = episode.manoeuvre.steering(t)
        self._steering[i, : min(steps, episode.steering.size)] = episode.steering[:steps]
        self._steering_rate[i] = episode.manoeuvre.steering_rate(t)
        self._steering_rate[i, : min(steps, episode.steering.size)] = episode.steering_rate[:steps]

    def _extend_tables(self) -> None:
        """Past the precomputed horizon (an episode run beyond its time limit): double it."""
        steps = 2 * self._steering.shape[1]
        self._steering = np.zeros((self.num_envs, steps))
        self._steering_rate = np.zeros((self.num_envs, steps))
        for i, ep in enumerate(self.episodes):
            if ep is not None:
                self._fill_table(i, ep, steps)

    # -- observation ------------------------------------------------------------------------------

    def observe(
        self, indices: np.ndarray | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """The scaled observations (float32) of the trucks ``indices`` (default all), noise drawn
        from each truck's generator, in truck order. ``out``: the step's product rows (needed by
        the sensor observation; recomputed from the state if omitted)."""
        idx = self._rows if indices is None else indices
        cfg = self.config
        z = self.z if indices is None else self.z[idx]
        if cfg.observation != "state" and out is None:
            out = self._outputs_now(idx)
        extra = []
        if cfg.n_preview:
            k = self.step_count[idx]
            ahead = (k - 1)[:, None] + self._preview_offsets[None, :]
            if ahead.size and ahead.max() >= self._steering.shape[1]:
                self._extend_tables()
            extra.append(self._steering[idx[:, None], ahead])
        if cfg.n_history:  # the steering of the past samples; straight ahead before the start
            back = self.step_count[idx][:, None] - self._history_offsets[None, :]
            past = self._steering[np.asarray(idx)[:, None], np.maximum(back, 0)]
            extra.append(np.where(back >= 0, past, 0.0))
        if self._peak_reward:  # the running peak makes the peak reward Markov
            extra.append(self.peak_R[idx, None])
        noise = None
        if cfg.observation == "sensors" and cfg.sensor_noise > 0:
            n_obs = self.observation_scales.size
            # each truck's own generator, in order
            noise = np.array([cfg.sensor_noise * self.rngs[i].standard_normal(n_obs)
                              for i in np.asarray(idx).tolist()]).reshape(-1, n_obs)  # fmt: skip
        obs = observation(np, z, out, np.concatenate(extra, axis=1) if extra else None, noise,
                          self._inv_scales, cfg)  # fmt: skip
        return obs.astype(np.float32)

    def _outputs_now(self, idx: np.ndarray) -> np.ndarray:
        """The product rows (state and outputs) at the current instant, from the state alone."""
        out = np.zeros((len(idx), N_OUT))
        for j, i in enumerate(np.asarray(idx).tolist()):
            plant = self._plants[i]
            assert plant is not None
            C, D1, D2 = output_rows(plant)
            x = self.z[i, :N_STATES]
            currents = self._expansion @ self.z[i, Z_ACTION:]
            out[j, :N_STATES] = x
            out[j, OUT_OUTPUTS:] = C @ x + D1 * self.z[i, Z_DELTA_NEXT] + D2 @ currents
        return out

    # -- stepping ---------------------------------------------------------------------------------

    def _load(self, actions: np.ndarray) -> None:
        """Put the step's actions and steering (held now, seen next, its rate) in the rows ``z``."""
        z, k = self.z, self.step_count
        if int(k.max()) + self._lookahead >= self._steering.shape[1]:
            self._extend_tables()
        rows = self._rows
        z[:, Z_ACTION:] = actions
        z[:, Z_DELTA_NOW] = self._steering[rows, k]
        z[:, Z_DELTA_NEXT] = self._steering[rows, k + 1]
        z[:, Z_RATE_NEXT] = self._steering_rate[rows, k + 1]

    def step(self, actions: np.ndarray, observe: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Step every truck with its (already validated and clipped) normalised action.

        :param actions: ``(N, n_actions)`` in [-1, 1] (see :func:`check_action`).
        :param observe: which trucks to observe (default all; the others' rows of ``obs`` are
            zero and their generators untouched, e.g. trucks about to restart).
        :return: the observation ``obs`` ``(N, n_obs)``, ``reward``, ``terminated`` and every
            :data:`STEP_INFO_KEYS` entry ``(N,)`` and :data:`STEP_INFO_VECTORS` entry ``(N, 4)``.
        """
        z, k = self.z, self.step_count
        self._load(actions)
        out = self._product()
        contact = contact_modes(np, z, self._smax)  # at the step's start
        touching = np.flatnonzero(contact.any(axis=1))
        for i in touching.tolist():  # on a bump stop: that truck's step is its contact mode's
            out[i] = z[i] @ self._contact_matrix(i, (int(contact[i, 0]), int(contact[i, 1])))
        self.tables.trim()
        out, relieved = finish_step(np, z, out, lambda idx: self._entries(idx, contact),
                                    self.tables)  # fmt: skip
        z[:, :N_STATES] = out[:, :N_STATES]
        k += 1
        peak = np.maximum(self.peak_R, np.maximum(np.abs(out[:, R_F]), np.abs(out[:, R_R])))
        terms = step_terms(
            out[:, R_F], out[:, R_R], out[:, SUSP_F], out[:, SUSP_R],
            np.einsum("ij,ij->i", actions, actions) / self.n_actions, self._weights, self._smax,
            (peak - self.peak_R) * self._peak_reward,  # an array either way: info is per truck
            relieved,
        )  # fmt: skip
        self.peak_R = peak
        result: dict[str, np.ndarray] = {
            "obs": self._observe_step(out, observe),
            "reward": terms["reward"],
            "terminated": terms["lift_off"] | (terms["travel_violation"] & self._terminate_on_travel),
            "R_f": out[:, R_F], "R_r": out[:, R_R], "susp_roll_f": out[:, SUSP_F],
            "susp_roll_r": out[:, SUSP_R], "phi": out[:, PHI], "a_y": out[:, A_Y],
            "delta_f": z[:, Z_DELTA_NEXT].copy(), "relief_active": relieved,
            "episode_peak_R": self.peak_R.copy(),
            "currents": actions @ self._expansion.T,
            "F_act": out[:, OUT_FORCES],
            "load_flow": out[:, OUT_FLOWS],
        }  # fmt: skip
        for name in (*COST_TERMS, "travel_violation", "lift_off"):
            result[name] = terms[name]
        result["reward_cost"] = terms["cost"]
        result["cost"] = terms["constraint_cost"]
        return result

    def _observe_step(self, out: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
        if mask is None or mask.all():
            return self.observe(out=out)
        obs = np.zeros((self.num_envs, self.observation_scales.size), np.float32)
        if mask.any():
            idx = np.flatnonzero(mask)
            obs[idx] = self.observe(idx, out=out[idx])
        return obs

    def step_one(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, dict[str, Any]]:
        """The single truck's step (N = 1): the same step as :meth:`step` on Python floats.

        :param action: ``(n_actions,)`` in [-1, 1] (validated and clipped).
        :return: observation, reward, terminated and the step info (:data:`STEP_INFO_KEYS`,
            :data:`STEP_INFO_VECTORS`).
        """
        z = self._zbuf[0]
        k = int(self.step_count[0])
        if k + self._lookahead >= self._steering.shape[1]:
            self._extend_tables()
        steering = self._steering[0]
        z[Z_ACTION:] = action
        z[Z_DELTA_NOW] = steering[k]
        delta_next = float(steering[k + 1])
        z[Z_DELTA_NEXT] = delta_next
        z[Z_RATE_NEXT] = self._steering_rate[0, k + 1]
        if self._groups_dirty:
            self._regroup()
        s_f, s_r = self._susp_one  # at the step's start
        smax = self._smax
        contact = (int(s_f > smax) - int(s_f < -smax), int(s_r > smax) - int(s_r < -smax))
        P_s = self._P_s
        at_setting = not (
            -P_s < z[_P0] < P_s and -P_s < z[_P1] < P_s and -P_s < z[_P2] < P_s
            and -P_s < z[_P3] < P_s
        )  # fmt: skip
        # on a bump stop: the step of its contact mode
        out = z @ (self._group[0] if contact == (0, 0) else self._contact_matrix(0, contact))
        v = out.tolist()
        relieved = False
        if (self._orifice or at_setting or max(map(abs, v[OUT_SAMPLES:])) > P_s
                or not (-P_s <= v[_P0] <= P_s and -P_s <= v[_P1] <= P_s
                        and -P_s <= v[_P2] <= P_s and -P_s <= v[_P3] <= P_s)):  # fmt: skip
            self.tables.trim()
            contacts = np.array([contact])
            rows, opened = finish_step(np, self.z, out[None, :], lambda idx: self._entries(idx, contacts),
                                       self.tables, np.ones(1, dtype=bool))  # fmt: skip
            out, relieved = rows[0], bool(opened[0])
            v = out.tolist()
        z[:N_STATES] = out[:N_STATES]
        self.step_count[0] = k + 1
        a = action.tolist()
        power = sum([x * x for x in a]) / self.n_actions
        R_f, R_r, s_f, s_r, phi, a_y = v[OUT_OUTPUTS : OUT_OUTPUTS + 6]
        self._susp_one = (s_f, s_r)
        peak = max(self._peak_one, abs(R_f), abs(R_r))
        rise = peak - self._peak_one if self._peak_reward else 0.0
        terms = step_terms(R_f, R_r, s_f, s_r, power, self._weights, self._smax, rise, relieved)
        self._peak_one = peak
        self.peak_R[0] = peak
        if self._plain_state_obs:
            obs = z[:N_STATE_OBS] * self._inv_scales
            np.minimum(obs, OBS_BOUND, out=obs)
            np.maximum(obs, -OBS_BOUND, out=obs)
            obs = obs.astype(np.float32)
        else:
            obs = self.observe(out=out[None, :])[0]
        terms["R_f"], terms["R_r"], terms["susp_roll_f"], terms["susp_roll_r"] = R_f, R_r, s_f, s_r
        terms["phi"], terms["a_y"], terms["delta_f"] = phi, a_y, delta_next
        terms["relief_active"] = relieved
        terms["episode_peak_R"] = peak
        terms["currents"] = self._expansion @ action
        terms["F_act"] = out[OUT_FORCES]
        terms["load_flow"] = out[OUT_FLOWS]
        reward = terms.pop("reward")
        terms["reward_cost"] = terms["cost"]
        terms["cost"] = terms.pop("constraint_cost")
        terminated = terms["lift_off"] or (terms["travel_violation"] and self._terminate_on_travel)
        return obs, reward, terminated, terms

    def reset_info(self, i: int = 0) -> dict[str, Any]:
        """The step info of truck ``i`` at its reset instant (no step taken: costs zero)."""
        out = self._outputs_now(np.array([i]))[0]
        act = self._act
        zero = np.zeros(4)
        info: dict[str, Any] = {
            "R_f": float(out[R_F]), "R_r": float(out[R_R]), "susp_roll_f": float(out[SUSP_F]),
            "susp_roll_r": float(out[SUSP_R]), "phi": float(out[PHI]), "a_y": float(out[A_Y]),
            "delta_f": float(self.z[i, Z_DELTA_NEXT]),
        }  # fmt: skip
        for name in (*COST_TERMS, "reward_cost", "cost"):
            info[name] = 0.0
        info.update(travel_violation=False, lift_off=False, relief_active=False,
                    episode_peak_R=0.0, currents=zero.copy(),
                    F_act=act.A_p * out[PRESSURE_INDEX],
                    load_flow=act.K_x * out[SPOOL_INDEX] - act.K_p * out[PRESSURE_INDEX])  # fmt: skip
        return info


# ---- episodes through the core -----------------------------------------------------------------


class Trajectory(dict):
    """The time histories of one episode run by :func:`rollout`: every step-info key as an array
    over the steps taken (entry k is after step k + 1), plus ``t`` (s), ``actions``, ``obs``
    (the observations the policy saw, one per step), ``reward``, ``terminated``, ``truncated``,
    ``step_time`` (s, the CPU time of each step's ``policy.predict``: the controller's inference
    time) and the episode's ``episode`` (:class:`~truckroll_env.simulation.Episode`)."""

    @property
    def steps(self) -> int:
        return int(len(self["reward"]))

    @property
    def load_transfer_keys(self) -> tuple[str, ...]:
        """The axles' load transfers recorded: ``R_f, R_r`` (two-axle) or ``R_1, R_2, R_3``."""
        return tuple(k for k in ("R_f", "R_r", "R_1", "R_2", "R_3") if k in self)

    @property
    def peak_load_transfer(self) -> float:
        """The episode's peak load transfer over its axles, ``max(|R_f|, |R_r|)`` (-)."""
        if not self.steps:
            return 0.0
        return float(max(np.abs(self[k]).max() for k in self.load_transfer_keys))

    def summary(self) -> dict[str, Any]:
        """``peak_load_transfer``, ``lift_off``, ``return``, ``steps``, ``travel_violations``
        (steps), ``relief_steps``, ``manoeuvre`` and ``speed_kmh``."""
        episode = self["episode"]
        return {
            "peak_load_transfer": self.peak_load_transfer,
            "lift_off": bool(self["lift_off"].any()),
            "return": float(self["reward"].sum()),
            "steps": self.steps,
            "travel_violations": int(self["travel_violation"].sum()),
            "relief_steps": int(self["relief_active"].sum()),
            "manoeuvre": episode.manoeuvre.name,
            "speed_kmh": round(episode.speed * 3.6, 6),
        }


def rollout(
    env: Any,
    policy: Any,
    seed: int | None = None,
    options: Mapping[str, Any] | None = None,
    *,
    reset: bool = True,
    on_step: Callable[[dict[str, Any]], None] | None = None,
) -> Trajectory:
    """Run one episode of ``policy`` in a single TruckRoll env; the one episode loop of the project.

    :param env: a single env (normally from ``gymnasium.make``: its TimeLimit ends the episode),
        ``TruckRoll-v0`` or ``TruckRollTandem-v0`` (its ``step_info_keys`` are recorded).
    :param policy: anything with SB3's ``predict(obs, state, episode_start, deterministic)``; its
        ``reset()``, if any, is called first, and its ``prepare(obs)``, if any, with the first
        observation before the first step (what a policy builds once per episode, such as a
        gain-scheduled controller's design at the episode's speed: untimed).
    :param seed: the reset seed.
    :param options: the reset options.
    :param reset: reset the env first (False: continue from its current state).
    :param on_step: called with each step's info (for rendering or logging).
    :return: the :class:`Trajectory`.
    """
    if hasattr(policy, "reset"):
        policy.reset()
    if reset:
        obs, info = env.reset(seed=seed, options=dict(options) if options else None)
    else:
        obs = env.unwrapped.last_observation
    base = env.unwrapped
    if hasattr(policy, "prepare"):
        policy.prepare(obs)
    # the env's per-step info: the two-axle core's keys, or the env's own (the tandem truck's)
    keys = getattr(base, "step_info_keys", None) or (*STEP_INFO_KEYS, *STEP_INFO_VECTORS)
    history: dict[str, list[Any]] = {k: [] for k in keys}
    actions, observations, rewards, times, step_times = [], [], [], [], []
    terminated = truncated = False
    state = None
    episode_start = np.ones(1, dtype=bool)
    clock = time.process_time
    while not (terminated or truncated):
        start = clock()
        action, state = policy.predict(obs, state=state, episode_start=episode_start,
                                       deterministic=True)  # fmt: skip
        step_times.append(clock() - start)
        episode_start = np.zeros(1, dtype=bool)
        observations.append(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        actions.append(np.asarray(action, dtype=float))
        rewards.append(float(reward))
        times.append(info["time"])
        for key in history:
            history[key].append(info[key])
        if on_step is not None:
            on_step(info)
    traj = Trajectory({k: np.asarray(v) for k, v in history.items()})
    traj.update(
        t=np.asarray(times), actions=np.asarray(actions), obs=np.asarray(observations),
        reward=np.asarray(rewards), terminated=bool(terminated), truncated=bool(truncated),
        step_time=np.asarray(step_times), episode=base.episode,
    )  # fmt: skip
    return traj


__all__ = [
    "STEP_INFO_KEYS",
    "STEP_INFO_VECTORS",
    "BatchCore",
    "TruckBatch",
    "Trajectory",
    "check_action",
    "rollout",
    "step_matrix",
]
