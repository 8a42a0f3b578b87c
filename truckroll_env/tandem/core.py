"""The tandem truck on the simulator core: N trucks stepped together (numpy only, no Gymnasium).

:class:`TandemBatch` is :class:`truckroll_env.core.BatchCore` (the rows ``z``, the product
grouped by plant, the contact modes' matrices, the relief valves' finish of
:func:`truckroll_env.dynamics.finish_step`, the step tables) with the tandem truck's plant
descriptor (:func:`truckroll_env.tandem.simulation.tandem_layout`), its episodes (manoeuvre and
road, :func:`~truckroll_env.tandem.simulation.draw_tandem_episode`), its lead-in, its reward
(:func:`truckroll_env.tandem.reward.tandem_step_terms`), its running ISO 2631-1 comfort values
and its info. :class:`truckroll_env.tandem.env.TruckRollTandemEnv` is it with N = 1 plus the
Gymnasium API, :class:`truckroll_env.tandem.vector.TruckRollTandemVectorEnv` with N plus autoreset.

A truck's row ``z`` carries, beside the state, the steering and the action, the road's knots of
the step (six wheel paths at :data:`~truckroll_env.tandem.simulation.ROAD_SEGMENTS` + 1 knots):
one fused product per step steps truck, road and comfort filters exactly
(``docs/tandem.md``).

**Lead-in.** An episode starts from the state the truck reaches over the last ``lead_in_s``
seconds of its (periodic) road, with zero current and no steering, from rest on the lead-in's
first road elevations (the static equilibrium there, so that the road does not start with a
step): settled on its road. The lead-in runs the free linear step as one product per step for all its steps at once; if
at any step a pressure passes the relief setting or a spring meets its stop, it is rerun from
that step through the exact step (relief valves and contact modes, the very step of the
episode), so the lead-in is the episode's physics either way.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from truckroll_env.core import BatchCore
from truckroll_env.dynamics import contact_modes, finish_step, output_map, step_matrix
from truckroll_env.simulation import OBS_BOUND
from truckroll_env.tandem.comfort import AXES
from truckroll_env.tandem.plant import ACTUATORS
from truckroll_env.tandem.reward import TANDEM_COST_TERMS, action_power, tandem_step_terms
from truckroll_env.tandem.simulation import (
    COMFORT_AXES,
    LOAD_TRANSFERS,
    TRAVEL_OUTPUTS,
    WEIGHTED_OUTPUTS,
    TandemConfig,
    TandemEpisode,
    draw_tandem_episode,
    observation_index,
    observation_scales,
    tandem_layout,
)

#: per-truck scalars of a step's info
TANDEM_INFO_KEYS: tuple[str, ...] = (
    *LOAD_TRANSFERS, "phi", "a_y", "delta_f", *WEIGHTED_OUTPUTS,
    *(f"a_w_{a}" for a in COMFORT_AXES), "a_v", *TANDEM_COST_TERMS, "reward_cost", "cost",
    "travel_violation", "lift_off", "relief_active", "episode_peak_R",
)  # fmt: skip
#: per-truck vectors of a step's info: valve currents (A), actuator forces (N), load flows
#: (m^3/s) per actuator; spring travels (m) per wheel path; suspension rolls (rad) per axle
TANDEM_INFO_VECTORS: tuple[str, ...] = ("currents", "F_act", "load_flow", "travel", "susp_roll")
_BOOL_INFO = ("travel_violation", "lift_off", "relief_active")


class TandemBatch(BatchCore):
    """N tandem trucks, each with its own episode, road and generator, stepped as arrays.

    :param config: the validated configuration (the env's arguments).
    :param num_envs: number of trucks N.

    Attributes: ``episodes`` (one :class:`~truckroll_env.tandem.simulation.TandemEpisode` per
    truck), ``step_count``, ``peak_R`` (running peak ``max_i |R_i|``), ``rngs``,
    ``observation_scales``, ``layout`` and the state view :attr:`state`; the running comfort
    :attr:`a_w` and :attr:`a_v`.
    """

    def __init__(self, config: TandemConfig, num_envs: int = 1) -> None:
        if not isinstance(config, TandemConfig):
            raise ValueError(f"config must be a TandemConfig, got {config!r}")
        layout = tandem_layout(config)
        super().__init__(config, num_envs, layout)
        N, L = self.num_envs, layout
        self.observation_scales = observation_scales(config)
        self._inv_scales = 1.0 / self.observation_scales
        self._obs_index = observation_index(config, layout)
        col = L.output_index
        self._R = np.array([col(n) for n in LOAD_TRANSFERS])
        self._travel = np.array([col(n) for n in TRAVEL_OUTPUTS])
        self._weighted = np.array([col(n) for n in WEIGHTED_OUTPUTS])
        self._susp = np.array([col(f"susp_roll_{i}") for i in (1, 2, 3)])
        self._phi, self._a_y = col("phi"), col("a_y")
        actuated = config.actuated
        self._forces = np.array([col(f"F_{j}") for j in ACTUATORS] if actuated else [], np.intp)
        self._flows = np.array([col(f"QL_{j}") for j in ACTUATORS] if actuated else [], np.intp)
        self._travel_max = L.contact_limits
        self._factors = np.array([AXES[a].factor for a in COMFORT_AXES])
        self._expansion = L.expansion
        self._weights = config.reward_weights
        self._terminate_on_travel = config.terminate_on_travel_limit
        self._steering = np.zeros((N, 0))
        self._steering_rate = np.zeros((N, 0))
        self._knots = np.zeros((N, 0, L.road_paths))
        self._knot_offsets = np.arange(L.road_segments + 1)
        self.sum_squares = np.zeros((N, len(COMFORT_AXES)))
        self.comfort_samples = np.zeros(N, dtype=np.int64)
        #: the steps the last reset's lead-ins ran through the exact step (a relief valve or a
        #: stop acted), per truck reset
        self.exact_lead_steps: dict[int, int] = {}

    # -- state ------------------------------------------------------------------------------------

    @property
    def state(self) -> NDArray[np.float64]:
        """``(N, n_states)``: the trucks' states (a view; SI units, ``layout.state_names``)."""
        return self.z[:, : self.layout.n_states]

    @property
    def speeds(self) -> NDArray[np.float64]:
        """``(N,)`` the trucks' speeds (m/s)."""
        return self.z[:, self.layout.z_speed]

    @property
    def a_w(self) -> NDArray[np.float64]:
        """``(N, 3)``: r.m.s. of the weighted seat accelerations of each episode so far
        (:data:`~truckroll_env.tandem.simulation.COMFORT_AXES`; m/s^2, rad/s^2 for roll)."""
        return np.sqrt(self.sum_squares / np.maximum(self.comfort_samples, 1)[:, None])

    @property
    def a_v(self) -> NDArray[np.float64]:
        """``(N,)``: the ISO 2631-1 total value ``sqrt(sum (k a_w)^2)`` of each episode so far."""
        scaled = self.a_w * self._factors
        return np.sqrt(scaled[:, 0] ** 2 + scaled[:, 1] ** 2 + scaled[:, 2] ** 2)

    # -- resets -----------------------------------------------------------------------------------

    def reset(
        self,
        indices: Sequence[int] | np.ndarray | None = None,
        rngs: Sequence[np.random.Generator] | None = None,
        options: Mapping[str, Any] | None = None,
        episodes: Sequence[TandemEpisode] | None = None,
    ) -> None:
        """Start new episodes for the trucks ``indices`` (default: all), each after its lead-in.

        :param indices: which trucks.
        :param rngs: a generator per index to use from now on (default: keep each truck's).
        :param options: reset options for every one of them
            (:data:`~truckroll_env.tandem.simulation.TANDEM_OPTION_KEYS`).
        :param episodes: instead of drawing, run these episodes (one per index).
        """
        idx = self._rows if indices is None else np.asarray(indices, dtype=np.intp).reshape(-1)
        for j, i in enumerate(idx.tolist()):
            if rngs is not None:
                self.rngs[i] = rngs[j]
            if episodes is not None:
                episode = episodes[j]
                if not isinstance(episode, TandemEpisode) or episode.plant.dt != self.config.dt:
                    raise ValueError(f"episode {j} is not a TandemEpisode at dt {self.config.dt}")
            else:
                episode = draw_tandem_episode(self.config, self.rngs[i], options)
            self._start(i, episode)
        self._settle(idx)

    def _start(self, i: int, episode: TandemEpisode) -> None:
        if self.episodes[i] is None:
            self._unreset -= 1
        self.episodes[i] = episode
        self._use_plant(i, episode.plant)
        steps = episode.steering.size
        if self._steering.shape[1] < steps:  # the first episode (all have one length per dt)
            self._steering = np.zeros((self.num_envs, steps))
            self._steering_rate = np.zeros((self.num_envs, steps))
            self._extend_tables(steps)
        self._steering[i] = 0.0
        self._steering_rate[i] = 0.0
        self._steering[i, :steps] = episode.steering
        self._steering_rate[i, :steps] = episode.steering_rate
        if steps < self._steering.shape[1]:  # a table extended past an earlier horizon
            t = np.arange(steps, self._steering.shape[1]) * self.config.dt
            self._steering[i, steps:] = episode.manoeuvre.steering(t)
            self._steering_rate[i, steps:] = episode.manoeuvre.steering_rate(t)
        knots = episode.road.knots
        if self._knots.shape[1] != knots.shape[0]:
            if any(e is not None and e is not episode and e.road.knots.shape != knots.shape
                   for e in self.episodes):  # fmt: skip
                raise ValueError("every truck's road must have the same length of table")
            self._knots = np.zeros((self.num_envs, *knots.shape))
            for j, e in enumerate(self.episodes):
                if e is not None:
                    self._knots[j] = e.road.knots
        self._knots[i] = knots
        self.step_count[i] = 0
        self.peak_R[i] = 0.0
        self.sum_squares[i] = 0.0
        self.comfort_samples[i] = 0
        L = self.layout
        row = self.z[i]
        row[: L.n_states] = 0.0
        row[L.z_delta_next] = episode.steering[0]  # what the first observation shows
        row[L.z_rate_next] = episode.steering_rate[0]
        row[L.z_speed] = episode.speed
        row[L.z_delta_now] = 0.0
        row[L.z_one] = 1.0
        row[L.z_action :] = 0.0
        row[L.z_road] = self._step_knots(np.array([i]), np.array([-1]))[0]

    def _step_knots(self, idx: NDArray[np.intp], steps: NDArray[np.int64]) -> NDArray[np.float64]:
        """``(len(idx), n_road)``: the road knots of step ``steps[j]`` of truck ``idx[j]``
        (wrapping: the road is periodic; negative steps are the lead-in)."""
        L = self.layout
        n_knots = self._knots.shape[1]
        j = (steps[:, None] * L.road_segments + self._knot_offsets[None, :]) % n_knots
        return self._knots[idx[:, None], j].reshape(len(idx), L.n_road)

    def _settle(self, idx: NDArray[np.intp]) -> None:
        """The lead-in of the trucks ``idx`` (just started): their states at ``t = 0``."""
        L = self.layout
        n, P_s = L.n_states, L.P_s
        exact: list[tuple[int, int, NDArray[np.float64]]] = []
        self.exact_lead_steps = {}
        for i in idx.tolist():
            episode = self.episodes[i]
            steps = int(episode.lead_steps)
            if steps == 0:
                continue
            F = step_matrix(episode.plant, L, (0,) * L.contact_limits.size)
            knots = self._step_knots(np.full(steps, i), np.arange(-steps, 0))
            drive = knots @ F[L.z_road] + episode.speed * F[L.z_speed] + F[L.z_one]
            Ad = F[:n, :n]
            X = np.zeros((steps + 1, n))
            # from rest on the road's first knot (no step into the road at the start)
            X[0] = episode.plant.model.static_state(knots[0, : L.road_paths])
            for k in range(steps):
                X[k + 1] = X[k] @ Ad + drive[k, :n]
            out = X[:-1] @ F[:n] + drive  # each step's shut-valve product, free of the stops
            contact = X[:-1] @ L.contact_rows.T
            bad = ((np.abs(contact) > L.contact_limits).any(1)
                   | (np.abs(X[:-1][:, L.pressure_index]) >= P_s).any(1)
                   | (np.abs(out[:, L.pressure_index]) > P_s).any(1)
                   | (np.abs(out[:, L.n_out :]) > P_s).any(1))  # fmt: skip
            first = np.flatnonzero(bad)
            if first.size:
                exact.append((i, int(first[0]) - steps, X[first[0]]))
            else:
                self.z[i, :n] = X[steps]
        if exact:
            self._exact_lead_in(exact)

    def _exact_lead_in(self, trucks: list[tuple[int, int, NDArray[np.float64]]]) -> None:
        """Step the lead-ins that met a relief valve or a stop through the exact step, all
        together, each from its first such step (``(truck, step, state)``; steps negative)."""
        L = self.layout
        n = L.n_states
        idx = np.array([t[0] for t in trucks], dtype=np.intp)
        start = np.array([t[1] for t in trucks], dtype=np.int64)
        z = self.z[idx].copy()
        z[:, :n] = np.array([t[2] for t in trucks])
        z[:, L.z_delta_next] = z[:, L.z_rate_next] = z[:, L.z_delta_now] = 0.0
        z[:, L.z_action :] = 0.0
        plants = [self._plants[i] for i in idx.tolist()]
        k = start.copy()
        active = np.ones(idx.size, dtype=bool)
        for i, s in zip(idx.tolist(), start.tolist(), strict=True):
            self.exact_lead_steps[i] = -s
        while active.any():
            rows = np.flatnonzero(active)
            zr = z[rows]
            zr[:, L.z_road] = self._step_knots(idx[rows], k[rows])
            contact = contact_modes(np, zr, L)
            out = np.stack([zr[j] @ step_matrix(plants[r], L, tuple(contact[j].tolist()))
                            for j, r in enumerate(rows.tolist())])  # fmt: skip
            self.tables.trim()

            def entries(sel: NDArray[np.intp], rows=rows, contact=contact) -> NDArray[np.int64]:
                return self.tables.entries([plants[r] for r in rows[sel].tolist()], contact[sel])

            out, _ = finish_step(np, zr, out, entries, self.tables)
            z[rows, :n] = out[:, :n]
            k[rows] += 1
            active = k < 0
        self.z[idx, :n] = z[:, :n]

    # -- observation ------------------------------------------------------------------------------

    def observe(self, indices: NDArray[np.intp] | None = None,
                out: NDArray[np.float64] | None = None) -> NDArray[np.float32]:  # fmt: skip
        """The scaled observations (float32) of the trucks ``indices`` (default all).

        :param out: their step products (state and outputs); recomputed from the state if
            omitted (at a reset).
        """
        idx = self._rows if indices is None else np.asarray(indices, dtype=np.intp)
        L = self.layout
        z = self.z[idx]
        if out is None:
            out = self._outputs_now(idx)
        source = np.concatenate([out[:, : L.n_out], z[:, L.z_delta_next : L.z_speed + 1]], 1)
        obs = source[:, self._obs_index] * self._inv_scales
        return np.clip(obs, -OBS_BOUND, OBS_BOUND).astype(np.float32)

    def _outputs_now(self, idx: NDArray[np.intp]) -> NDArray[np.float64]:
        """``(len(idx), n_out)``: state and outputs at the current instant, from ``z`` alone."""
        L = self.layout
        n = L.n_states
        rows = self.z[idx]
        contact = contact_modes(np, rows, L)
        out = np.zeros((len(idx), L.n_out))
        for j, i in enumerate(idx.tolist()):
            W = output_map(self._plants[i], L, tuple(contact[j].tolist()))
            zr = rows[j]
            tail = np.concatenate([zr[:n], [zr[L.z_delta_next], 1.0], zr[L.z_road],
                                   zr[L.z_action :]])  # fmt: skip
            out[j, :n] = zr[:n]
            out[j, n:] = tail @ W
        return out

    # -- stepping ---------------------------------------------------------------------------------

    def _load(self, actions: NDArray[np.float64]) -> None:
        """Put the step's actions, steering and road knots in the rows ``z``."""
        z, k, L = self.z, self.step_count, self.layout
        if int(k.max()) + 2 >= self._steering.shape[1]:
            self._extend_tables()
        rows = self._rows
        z[:, L.z_action :] = actions
        z[:, L.z_delta_now] = self._steering[rows, k]
        z[:, L.z_delta_next] = self._steering[rows, k + 1]
        z[:, L.z_rate_next] = self._steering_rate[rows, k + 1]
        z[:, L.z_road] = self._step_knots(rows, k)

    def _extend_tables(self, steps: int | None = None) -> None:
        """Past the precomputed horizon (an episode run beyond its time limit): double it (or
        make it ``steps`` long), each truck's steering computed from its manoeuvre."""
        steps = 2 * self._steering.shape[1] if steps is None else steps
        t = np.arange(steps) * self.config.dt
        self._steering = np.zeros((self.num_envs, steps))
        self._steering_rate = np.zeros((self.num_envs, steps))
        for i, ep in enumerate(self.episodes):
            if ep is not None:
                self._steering[i] = ep.manoeuvre.steering(t)
                self._steering_rate[i] = ep.manoeuvre.steering_rate(t)

    def step(self, actions: NDArray[np.float64],
             observe: NDArray[np.bool_] | None = None) -> dict[str, NDArray]:  # fmt: skip
        """Step every truck with its (validated and clipped) normalised action.

        :param actions: ``(N, n_actions)`` in [-1, 1].
        :param observe: which trucks to observe (default all; the others' rows of ``obs`` are zero).
        :return: ``obs``, ``reward``, ``terminated`` and every :data:`TANDEM_INFO_KEYS` entry
            ``(N,)`` and :data:`TANDEM_INFO_VECTORS` entry ``(N, m)``.
        """
        z, L = self.z, self.layout
        self._load(actions)
        out = self._product()
        contact = contact_modes(np, z, L)  # at the step's start
        for i in np.flatnonzero(contact.any(axis=1)).tolist():  # on a stop: its contact mode's step
            out[i] = z[i] @ self._contact_matrix(i, tuple(contact[i].tolist()))
        self.tables.trim()
        out, relieved = finish_step(np, z, out, lambda idx: self._entries(idx, contact),
                                    self.tables)  # fmt: skip
        z[:, : L.n_states] = out[:, : L.n_states]
        self.step_count += 1
        R = out[:, self._R]
        travel = out[:, self._travel]
        weighted = out[:, self._weighted]
        power = action_power(actions)
        terms = tandem_step_terms(R, travel / self._travel_max, weighted, self._factors, power,
                                  self._weights, relieved)  # fmt: skip
        self.sum_squares += weighted * weighted
        self.comfort_samples += 1
        self.peak_R = np.maximum(self.peak_R, np.abs(R).max(axis=1))
        a_w = self.a_w
        result: dict[str, NDArray] = {
            "obs": self._observe_step(out, observe),
            "reward": terms["reward"],
            "terminated": terms["lift_off"] | (terms["travel_violation"] & self._terminate_on_travel),
            "phi": out[:, self._phi], "a_y": out[:, self._a_y],
            "delta_f": z[:, L.z_delta_next].copy(), "relief_active": relieved,
            "episode_peak_R": self.peak_R.copy(), "a_v": self.a_v,
            "currents": actions @ self._expansion.T, "F_act": out[:, self._forces],
            "load_flow": out[:, self._flows], "travel": travel, "susp_roll": out[:, self._susp],
        }  # fmt: skip
        for k, name in enumerate(LOAD_TRANSFERS):
            result[name] = R[:, k]
        for k, axis in enumerate(COMFORT_AXES):
            result[f"aw_{axis}"] = weighted[:, k]
            result[f"a_w_{axis}"] = a_w[:, k]
        for name in (*TANDEM_COST_TERMS, "travel_violation", "lift_off"):
            result[name] = terms[name]
        result["reward_cost"] = terms["cost"]
        result["cost"] = terms["constraint_cost"]
        return result

    def _observe_step(self, out: NDArray[np.float64],
                      mask: NDArray[np.bool_] | None) -> NDArray[np.float32]:  # fmt: skip
        if mask is None or mask.all():
            return self.observe(out=out)
        obs = np.zeros((self.num_envs, self.observation_scales.size), np.float32)
        if mask.any():
            idx = np.flatnonzero(mask)
            obs[idx] = self.observe(idx, out=out[idx])
        return obs

    def reset_info(self, i: int = 0) -> dict[str, Any]:
        """The step info of truck ``i`` at its reset instant (no step taken: costs zero)."""
        out = self._outputs_now(np.array([i]))[0]
        L = self.layout
        info: dict[str, Any] = {name: float(out[c]) for name, c in zip(LOAD_TRANSFERS, self._R,
                                                                       strict=True)}  # fmt: skip
        info.update(phi=float(out[self._phi]), a_y=float(out[self._a_y]),
                    delta_f=float(self.z[i, L.z_delta_next]))  # fmt: skip
        for k, axis in enumerate(COMFORT_AXES):
            info[f"aw_{axis}"] = float(out[self._weighted[k]])
            info[f"a_w_{axis}"] = 0.0
        info["a_v"] = 0.0
        for name in (*TANDEM_COST_TERMS, "reward_cost", "cost"):
            info[name] = 0.0
        info.update(travel_violation=False, lift_off=False, relief_active=False,
                    episode_peak_R=0.0, currents=np.zeros(L.n_act), F_act=out[self._forces],
                    load_flow=out[self._flows], travel=out[self._travel],
                    susp_roll=out[self._susp])  # fmt: skip
        return info

    def step_info(self, result: Mapping[str, NDArray], i: int) -> dict[str, Any]:
        """Truck ``i``'s info of a :meth:`step` result, as Python scalars and arrays."""
        info: dict[str, Any] = {}
        for name in TANDEM_INFO_KEYS:
            value = result[name][i]
            info[name] = bool(value) if name in _BOOL_INFO else float(value)
        for name in TANDEM_INFO_VECTORS:
            info[name] = result[name][i].copy()
        return info


__all__ = ["TANDEM_INFO_KEYS", "TANDEM_INFO_VECTORS", "TandemBatch"]
