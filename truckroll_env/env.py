"""TruckRoll-v0: active anti-roll control of a two-axle truck with four ESVH actuators."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from truckroll_env import simulation as sim
from truckroll_env.core import TruckBatch, check_action
from truckroll_env.model import STATE_NAMES
from truckroll_env.units import DEG, KMH


class TruckRollEnv(gym.Env[np.ndarray, np.ndarray]):
    r"""
    ## Description

    A two-axle heavy truck (linear yaw-roll model, 14 states) with an active anti-roll system: four
    electro-hydraulic servo-valve (ESVH) actuators between the body and the axles, two per axle. A
    steering manoeuvre (double lane change, fishhook, ...) throws the truck into roll; the agent sets
    the four valve currents, the currents move the spools, the spools set the pressures, and the
    pressures push the body against its roll. The goal is a low rollover risk: a small normalised
    load transfer ``R = k_t phi_u / (l_w F_z)`` on each axle. A wheel lifts off at ``|R| = 1``.

    The plant is :class:`truckroll_env.model.TruckModel` at the episode's speed, stepped exactly
    (zero-order hold) every ``dt`` seconds, with the physical limits of real hardware: the valve
    current ``|i| <= i_max``; the relief valves, which hold each pressure within ``|dP| <= P_s``
    at every instant (a valve opens the instant its pressure reaches ``P_s``, found within the
    step to 2.4 us, holds it there while the valve and the piston push it outward, and shuts when
    they no longer do: :mod:`truckroll_env.hydraulics`), so that no actuator ever pushes with more
    than ``A_p P_s``; and the bump stops: past a suspension roll
    ``|phi - phi_u| = susp_roll_max`` (6 deg) an axle meets a stiff roll spring (``k_stop``,
    2e7 N m/rad, assumed) between body and axle, so the body cannot lean further than the stop
    allows; the truck is then piecewise linear, each contact mode stepped exactly with its own
    discrete plant (the mode of a step is the one its start is in). A step on the stop is also
    penalised and reported (``travel_violation``); a step with a relief valve open is reported
    (``relief_active``) and counted in the constraint cost.

    The servo-valve's flow is the seed paper's linear law ``Q_L = K_x Xv - K_p dP`` by default,
    its linearisation at the null; ``valve_flow="orifice"`` takes the orifice law it linearises,
    ``Q_L = K_x Xv sqrt(1 - sign(Xv) dP / P_s) - K_p dP`` (Merritt, "Hydraulic Control Systems",
    1967), with the same null gains: a spool opened towards a chamber near the supply pressure
    passes ever less flow, so the pressure approaches ``P_s`` instead of running past it, and the
    relief valve opens only when the body itself drives a chamber past the setting. The orifice
    law is stepped in ``valve_substeps`` sub-steps (8 by default) by Heun's method
    (``docs/model.md`` s.10 has both laws, their limits and the convergence measured).

    ## Action Space

    ``Box(-1, 1, (4,), float32)``: the normalised valve currents, ``i = action * i_max``
    (``i_max = 20 mA`` by default). Values outside [-1, 1] are clipped; NaN, inf or a wrong shape
    raise ``ValueError``.

    | Num | Action | Min | Max | Unit |
    |-----|--------|-----|-----|------|
    | 0 | front-left current ``i_fl / i_max`` | -1 | 1 | - |
    | 1 | front-right current ``i_fr / i_max`` | -1 | 1 | - |
    | 2 | rear-left current ``i_rl / i_max`` | -1 | 1 | - |
    | 3 | rear-right current ``i_rr / i_max`` | -1 | 1 | - |

    With ``action_mode="antisymmetric"``: ``Box(-1, 1, (2,))``, the front and rear axle currents
    ``i_f, i_r`` with ``i_fl = -i_f, i_fr = i_f`` (rear alike). Common-mode current moves no vehicle
    state (see ``docs/model.md``), so this mode loses nothing and halves the action space.

    ## Observation Space

    ``Box(-10, 10, float32)``: each signal divided by a fixed scale (values of order one; the clip
    at +-10 is never reached before lift-off). The scales come from the nominal parameters, so with
    ``randomize=True`` observations 4 and 5 read ``R`` of the nominal truck, not of the drawn one. ``observation="state"`` (default), shape ``(17,)``:

    | Num | Observation | Scale | Unit |
    |-----|-------------|-------|------|
    | 0 | side slip ``beta`` | 0.05 | rad |
    | 1 | yaw rate ``psi_dot`` | 0.5 | rad/s |
    | 2 | body roll ``phi`` | 10 deg | rad |
    | 3 | body roll rate ``phi_dot`` | 0.5 | rad/s |
    | 4, 5 | axle roll ``phi_uf, phi_ur`` | nominal roll at lift-off (obs = ``R_f, R_r``) | rad |
    | 6, 8, 10, 12 | pressure ``dP_fl, dP_fr, dP_rl, dP_rr`` | ``P_s`` | Pa |
    | 7, 9, 11, 13 | spool ``Xv_fl, ..., Xv_rr`` | ``K_v i_max`` | m |
    | 14 | steering angle ``delta_f`` | 0.1 | rad |
    | 15 | steering rate | 0.5 | rad/s |
    | 16 | speed ``v`` | 100 km/h | m/s |

    ``observation="sensors"``, shape ``(11,)``: what a truck can measure, each with Gaussian noise
    of standard deviation ``sensor_noise`` (in scaled units) drawn from ``self.np_random``:

    | Num | Observation | Scale | Unit |
    |-----|-------------|-------|------|
    | 0 | lateral acceleration ``a_y`` | g | m/s^2 |
    | 1 | yaw rate | 0.5 | rad/s |
    | 2 | body roll rate | 0.5 | rad/s |
    | 3, 4 | suspension roll ``phi - phi_uf``, ``phi - phi_ur`` | ``susp_roll_max`` | rad |
    | 5-8 | pressures ``dP_fl, dP_fr, dP_rl, dP_rr`` | ``P_s`` | Pa |
    | 9 | steering angle | 0.1 | rad |
    | 10 | speed | 100 km/h | m/s |

    With ``steering_preview=T`` (s) both observations end with the steering angle at the next
    ``T / 0.1`` instants 0.1 s apart (``delta_f_in_0.10s``, ...; scale 0.1 rad): what a driver model,
    a planned path or a map could tell the controller. Off by default: the baselines and the
    benchmark's headline numbers are causal without it. With ``steering_history=T`` (s) the
    observation then holds the steering angle of the last ``T / 0.1`` instants 0.1 s apart
    (``delta_f_0.10s_ago``, ...; 0 before the episode's start): causal, what the controller has
    seen, kept so that a memoryless policy can tell a manoeuvre's phase. With ``reward="peak"`` the observation
    ends with one more entry, the episode's running peak ``max(|R_f|, |R_r|)`` so far
    (``peak_R_so_far``, scale 1), which the peak reward depends on.

    ## Rewards

    Dense. Each step costs (``truckroll_env.reward``)::

        cost = w_R (R_f^2 + R_r^2) / 2 + w_s (s_f^2 + s_r^2) / 2 + w_i mean_j (i_j / i_max)^2
               + w_v [any |s| > 1],        s = (phi - phi_u) / susp_roll_max

    and the reward is ``1 - min(cost, 1)``, in [0, 1]; the step on which a wheel lifts off earns 0.
    Every surviving step is worth at least as much as none, so ending the episode early can never
    pay (a negative cost with a finite lift-off penalty teaches a policy to roll over early).
    Defaults ``w_R = 1, w_s = 0.1, w_i = 0.01, w_v = 1`` (:class:`RewardWeights`: a step past
    the bump stop earns nothing); the LQR
    baseline is designed on the same quadratic form. ``info`` holds every term
    (``cost_load_transfer``, ``cost_suspension``, ``cost_current``, ``cost_violation``,
    ``cost_peak`` and their sum ``reward_cost``), with ``R_f, R_r, susp_roll_f, susp_roll_r, phi, a_y, delta_f``,
    ``F_act`` (N, per actuator), ``load_flow`` (m^3/s, per actuator), ``currents`` (A), ``speed``
    (m/s), ``speed_kmh``, ``manoeuvre``, ``amplitude_deg``, ``onset_s``, ``direction``,
    ``travel_violation`` (on a bump stop), ``relief_active``, ``lift_off``, ``episode_peak_R``
    (the running peak ``max |R|``) and ``time`` (s).

    ``reward="peak"`` (an option for training, not the benchmark's reward) subtracts, outside the
    clip, ``cost_peak = w_p (M_t - M_{t-1})`` with ``M_t`` the running peak ``max(|R_f|, |R_r|)``
    and ``w_p = RewardWeights.peak`` (100): these charges sum to ``w_p`` times the episode's peak,
    the benchmark's metric, while the quadratic terms still shape every step. The reward can then
    be negative. With the default ``"quadratic"``, ``cost_peak`` is 0.

    The constraint cost of constrained RL is ``info["cost"]``, as safety-gymnasium and OmniSafe
    read it (Lagrangian PPO and the like need no wrapper)::

        cost = stop_contact_cost [on a bump stop] + lift_off_cost [a wheel lifts off]
               + relief_cost [a relief valve open during the step]

    with ``stop_contact_cost = lift_off_cost = relief_cost = 1`` per step by default
    (:class:`RewardWeights`, assumed); it is not part of the reward. A result "inside the
    physics" has none of the three.

    ## Starting State

    The truck runs straight at the episode's speed, all 14 states zero. ``reset()`` draws from
    ``self.np_random``: the manoeuvre (uniformly among ``manoeuvres``), the speed (uniform on a
    0.5 km/h grid in ``speed_range_kmh``), the manoeuvre's onset (uniform in 0.5-3 s, on the
    control grid), its direction (the first turn left or right, even odds) and its shape
    parameters (lane-change periods, hold, second amplitude, ramp and dwell times, the random
    profile's band and length: each uniform in a range a driver produces, see
    :mod:`truckroll_env.manoeuvres`), so that neither the start nor the first samples of steering
    reveal the rest; and the amplitude, set so that the truck at zero current reaches a peak
    ``max(|R_f|, |R_r|)`` drawn uniformly from ``target_peak_load_transfer`` (0.6-1.2: about a
    third of the episodes roll over without control). ``reset(options=...)`` fixes any of
    ``manoeuvre``, ``speed_kmh``, ``amplitude_deg``, ``target_peak_load_transfer``, ``onset_s``
    (0-3 s), ``direction`` (+1 or -1) and ``shape`` (the family's shape dataclass, or a dict of
    its fields; needs ``manoeuvre``), for paired comparisons; a fixed one leaves the other draws
    as they were for the same seed. With ``randomize=True`` the payload, CG height, road adhesion
    and cornering stiffness are drawn too (:class:`truckroll_env.simulation.RandomizationRanges`).
    Every argument and option is checked for its type and range (``ValueError`` naming it).

    ## Episode End

    * Termination: wheel lift-off, ``max(|R_f|, |R_r|) >= 1`` (the linear model is invalid past it);
      with ``terminate_on_travel_limit=True`` also a suspension-travel violation.
    * Truncation: only through ``TimeLimit``: ``max_episode_steps`` at registration is the
      episode length ``truckroll_env.simulation.EPISODE_SECONDS`` (12.5 s: the latest manoeuvre
      ends by 10.5 s and settles within 2 s) at the default ``dt``, 625 steps; pass
      ``max_episode_steps=config.episode_steps`` to ``gymnasium.make`` with another ``dt``.

    ## Arguments

    | Argument | Default | Meaning |
    |----------|---------|---------|
    | ``render_mode`` | None | ``"rgb_array"`` (rear view) or ``"human"`` |
    | ``dt`` | 0.02 | control period (s), 0.001-0.1 |
    | ``variant`` | ``"consistent"`` | model variant, or ``"published"`` (the seed's signs) |
    | ``vehicle`` | ``VehicleParams()`` | truck parameters (SI); a truck that falls over at rest is refused |
    | ``actuator`` | ``ActuatorParams()`` | actuator parameters (SI), incl. ``i_max``, ``P_s`` |
    | ``reward_weights`` | ``RewardWeights()`` | cost weights ``w_R, w_s, w_i, w_v`` |
    | ``action_mode`` | ``"independent"`` | or ``"antisymmetric"`` (one current per axle) |
    | ``observation`` | ``"state"`` | or ``"sensors"`` |
    | ``sensor_noise`` | 0.01 | noise std of the sensor observation (scaled units), 0-1 |
    | ``manoeuvres`` | all six | names drawn from at reset |
    | ``speed_range_kmh`` | (60, 100) | speed range drawn from at reset (km/h), inside 10-150 |
    | ``target_peak_load_transfer`` | (0.6, 1.2) | zero-current peak ``|R|`` range setting amplitude, inside (0, 2] |
    | ``randomize`` | False | draw vehicle parameters per episode |
    | ``randomization`` | ``RandomizationRanges()`` | their ranges |
    | ``terminate_on_travel_limit`` | False | also terminate on a suspension-travel violation |
    | ``steering_preview`` | 0.0 | seconds of future steering in the observation (0, or 0.1-5 s) |
    | ``vary_manoeuvres`` | True | draw onset, direction and shape; False: the nominal shape at 1 s, turning left first (the fixed prior of earlier versions, a leak: for studies only) |
    | ``reward`` | ``"quadratic"`` | or ``"peak"``: also charge each rise of the running peak ``|R|`` (see Rewards) |
    | ``steering_history`` | 0.0 | seconds of past steering in the observation (0, or 0.1-5 s) |
    | ``valve_flow`` | ``"linear"`` | the servo-valve's flow law, or ``"orifice"`` (see Description) |
    | ``valve_substeps`` | None | sub-steps of the valve in a control step (None: 4 for the linear law, where they only start the search for a relief event, 8 for the orifice law), 1-256 |

    ```python
    >>> import gymnasium as gym
    >>> import truckroll_env
    >>> env = gym.make("TruckRoll-v0")
    >>> obs, info = env.reset(seed=0, options={"manoeuvre": "dlc", "speed_kmh": 80})
    >>> obs.shape, info["manoeuvre"], info["speed_kmh"]
    ((17,), 'dlc', 80.0)
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> 0.0 <= reward <= 1.0
    True

    ```

    ## Version History

    * v0: initial release (consistent model variant, survival-shaped reward, optional steering
      preview). Within v0, before any published result: manoeuvres of random onset, direction and
      shape, and a 12.5 s episode (the fixed prior remains as ``vary_manoeuvres=False``); physical
      bump stops; a causal steering rate; ``info["cost"]`` is the constraint cost (the reward's
      cost is ``info["reward_cost"]``); the ``reward="peak"`` option (``info["cost_peak"]``,
      zero by default) and the ``steering_history`` observation; relief valves that act within
      the step (before: a clip of the pressure at the step's end, under which an actuator pushed
      with up to 1.9 ``A_p P_s`` for a whole step), the relief in ``info["cost"]``, and the
      ``valve_flow="orifice"`` option.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(self, render_mode: str | None = None, **config: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}; valid: "
                f"{', '.join(self.metadata['render_modes'])}"
            )
        self.render_mode = render_mode
        self.config = sim.config_from_kwargs(**config)
        self.dt = self.config.dt
        self.core = TruckBatch(self.config, 1)
        self.action_space = spaces.Box(-1.0, 1.0, (self.config.n_actions,), np.float32)
        self._scales = self.core.observation_scales
        self.observation_space = spaces.Box(
            -sim.OBS_BOUND, sim.OBS_BOUND, (self._scales.size,), np.float32
        )
        self.observation_names = sim.observation_names(self.config)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self._ended = False
        self._last_info: dict[str, Any] = {}
        self._static_info: dict[str, Any] = {}
        self.last_observation: np.ndarray | None = None
        self._renderer: Any = None

    @property
    def episode(self) -> sim.Episode | None:
        """The current episode (plant, manoeuvre, steering), None before the first reset."""
        return self.core.episodes[0]

    @property
    def state(self) -> np.ndarray:
        """The truck's 14 states (SI units, ``truckroll_env.model.STATE_NAMES``)."""
        return self.core.state[0]

    @property
    def step_count(self) -> int:
        return int(self.core.step_count[0])

    @property
    def observation_scales(self) -> np.ndarray:
        """The divisors (SI units) that scale each observation (``observation_names``)."""
        return self._scales.copy()

    @property
    def last_info(self) -> dict[str, Any]:
        """The info of the last ``reset`` or ``step``."""
        return self._last_info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.core.reset([0], rngs=[self.np_random], options=options)
        self._ended = False
        episode = self.core.episodes[0]
        self._static_info = {
            "manoeuvre": episode.manoeuvre.name,
            "amplitude_deg": episode.manoeuvre.amplitude / DEG,
            "speed": episode.speed,
            "speed_kmh": round(episode.speed / KMH, 6),
            "onset_s": episode.manoeuvre.onset,
            "direction": episode.manoeuvre.direction,
        }
        obs = self.core.observe()[0]
        info = self._episode_info(self.core.reset_info(0))
        self._last_info = info
        self.last_observation = obs
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._ended or not self._static_info:
            if not self._static_info:
                raise gym.error.ResetNeeded("call reset() before step()")
            # past lift-off the linear model means nothing (and may diverge)
            raise gym.error.ResetNeeded("the episode has ended (terminated); call reset()")
        if self._np_random is not self.core.rngs[0]:  # the user set env.np_random
            self.core.rngs[0] = self.np_random
        clipped = check_action(action, self.core.n_actions)
        obs, reward, terminated, info = self.core.step_one(clipped)
        info = self._episode_info(info)
        self._last_info = info
        self.last_observation = obs
        self._ended = terminated
        if self.render_mode == "human":
            self.render()
        # truncation is left to the TimeLimit wrapper added by gymnasium.make
        return obs, reward, terminated, False, info

    def _episode_info(self, info: dict[str, Any]) -> dict[str, Any]:
        info["time"] = self.core.step_count[0] * self.dt
        info.update(self._static_info)
        return info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; make the env with "
                'gymnasium.make("TruckRoll-v0", render_mode="rgb_array")'
            )
            return None
        if self.episode is None:
            raise gym.error.ResetNeeded("call reset() before render()")
        from truckroll_env.render import TruckRenderer  # Pillow only when rendering

        if self._renderer is None:
            self._renderer = TruckRenderer()
        info = self._last_info
        x = dict(zip(STATE_NAMES, self.state.tolist(), strict=True))
        image = self._renderer.frame(
            phi=x["phi"],
            phi_uf=x["phi_uf"],
            phi_ur=x["phi_ur"],
            forces=info["F_act"],
            force_max=self.config.actuator.max_force,
            load_transfer=(info["R_f"], info["R_r"]),
            steering=info["delta_f"],
            time=info["time"],
            speed=info["speed"],
            manoeuvre=info["manoeuvre"],
            susp_roll_max=self.config.vehicle.susp_roll_max,
        )
        if self.render_mode == "human":
            self._renderer.show(image)
            return None
        return image

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
