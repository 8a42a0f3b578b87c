"""TruckRoll-v0: active anti-roll control of a two-axle truck with four ESVH actuators."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from truckroll_env import simulation as sim
from truckroll_env.params import ActuatorParams, VehicleParams
from truckroll_env.reward import COST_TERMS, RewardWeights
from truckroll_env.units import KMH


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
    current ``|i| <= i_max``, the relief pressure ``|dP| <= P_s`` (the pressure state cannot pass
    it), and a suspension roll travel ``|phi - phi_u| <= susp_roll_max`` (6 deg, an assumed
    bump stop: crossing it is a penalised constraint violation, reported in ``info``).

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
    benchmark's headline numbers are causal without it.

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
    (``cost_load_transfer``, ``cost_suspension``, ``cost_current``, ``cost_violation``, ``cost``),
    with ``R_f, R_r, phi, a_y, delta_f, F_act`` (N, per actuator), ``currents`` (A), ``speed``
    (m/s), ``speed_kmh``, ``manoeuvre``, ``amplitude_deg``, ``travel_violation``,
    ``relief_active``, ``lift_off`` and ``episode_peak_R`` (the running peak ``max |R|``).

    ## Starting State

    The truck runs straight at the episode's speed, all 14 states zero. ``reset()`` draws from
    ``self.np_random``: the manoeuvre (uniformly among ``manoeuvres``), the speed (uniform on a
    0.5 km/h grid in ``speed_range_kmh``) and the amplitude, set so that the truck at zero current
    reaches a peak ``max(|R_f|, |R_r|)`` drawn uniformly from ``target_peak_load_transfer``
    (0.6-1.2: about a third of the episodes roll over without control). ``reset(options=...)``
    fixes any of ``manoeuvre``, ``speed_kmh``, ``amplitude_deg``, ``target_peak_load_transfer``.
    With ``randomize=True`` the payload, CG height, road adhesion and cornering stiffness are
    drawn too (:class:`truckroll_env.simulation.RandomizationRanges`).

    ## Episode End

    * Termination: wheel lift-off, ``max(|R_f|, |R_r|) >= 1`` (the linear model is invalid past it);
      with ``terminate_on_travel_limit=True`` also a suspension-travel violation.
    * Truncation: only through ``TimeLimit`` (``max_episode_steps=500`` at registration: 10 s at
      the default ``dt = 0.02 s``; pass ``max_episode_steps`` to ``gymnasium.make`` with another dt).

    ## Arguments

    | Argument | Default | Meaning |
    |----------|---------|---------|
    | ``render_mode`` | None | ``"rgb_array"`` (rear view) or ``"human"`` |
    | ``dt`` | 0.02 | control period (s) |
    | ``variant`` | ``"consistent"`` | model variant, or ``"published"`` (the seed's signs) |
    | ``vehicle`` | ``VehicleParams()`` | truck parameters (SI) |
    | ``actuator`` | ``ActuatorParams()`` | actuator parameters (SI), incl. ``i_max``, ``P_s`` |
    | ``reward_weights`` | ``RewardWeights()`` | cost weights ``w_R, w_s, w_i, w_v`` |
    | ``action_mode`` | ``"independent"`` | or ``"antisymmetric"`` (one current per axle) |
    | ``observation`` | ``"state"`` | or ``"sensors"`` |
    | ``sensor_noise`` | 0.01 | noise std of the sensor observation (scaled units) |
    | ``manoeuvres`` | all six | names drawn from at reset |
    | ``speed_range_kmh`` | (60, 100) | speed range drawn from at reset (km/h) |
    | ``target_peak_load_transfer`` | (0.6, 1.2) | zero-current peak ``|R|`` range setting amplitude |
    | ``randomize`` | False | draw vehicle parameters per episode |
    | ``randomization`` | ``RandomizationRanges()`` | their ranges |
    | ``terminate_on_travel_limit`` | False | also terminate on a suspension-travel violation |
    | ``steering_preview`` | 0.0 | seconds of future steering in the observation (0-5 s) |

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
      preview).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        render_mode: str | None = None,
        dt: float = sim.DEFAULT_DT,
        variant: str = "consistent",
        vehicle: VehicleParams | None = None,
        actuator: ActuatorParams | None = None,
        reward_weights: RewardWeights | None = None,
        action_mode: str = "independent",
        observation: str = "state",
        sensor_noise: float = 0.01,
        manoeuvres: tuple[str, ...] | list[str] = sim.MANOEUVRES,
        speed_range_kmh: tuple[float, float] = sim.SPEED_RANGE_KMH,
        target_peak_load_transfer: tuple[float, float] = sim.TARGET_PEAK_R,
        randomize: bool = False,
        randomization: sim.RandomizationRanges | None = None,
        terminate_on_travel_limit: bool = False,
        steering_preview: float = 0.0,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}; valid: "
                f"{', '.join(self.metadata['render_modes'])}"
            )
        self.render_mode = render_mode
        kwargs: dict[str, Any] = {
            "dt": dt, "variant": variant, "vehicle": vehicle, "actuator": actuator,
            "reward_weights": reward_weights, "action_mode": action_mode,
            "observation": observation, "sensor_noise": sensor_noise, "manoeuvres": manoeuvres,
            "speed_range_kmh": speed_range_kmh,
            "target_peak_load_transfer": target_peak_load_transfer, "randomize": randomize,
            "terminate_on_travel_limit": terminate_on_travel_limit,
            "steering_preview": steering_preview,
        }  # fmt: skip
        if randomization is not None:
            kwargs["randomization"] = randomization
        self.config = sim.config_from_kwargs(**kwargs)
        self.dt = self.config.dt
        self.action_space = spaces.Box(-1.0, 1.0, (self.config.n_actions,), np.float32)
        self._scales = sim.observation_scales(self.config)
        self.observation_space = spaces.Box(
            -sim.OBS_BOUND, sim.OBS_BOUND, (self._scales.size,), np.float32
        )
        self.observation_names = sim.observation_names(self.config)
        self.episode: sim.Episode | None = None
        self.state = np.zeros(14)
        self.step_count = 0
        self._ended = False
        self._peak_R = 0.0
        self._last_info: dict[str, Any] = {}
        self._renderer: Any = None

    @property
    def observation_scales(self) -> np.ndarray:
        """The divisors (SI units) that scale each observation (``observation_names``)."""
        return self._scales.copy()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.episode = sim.draw_episode(self.config, self.np_random, options)
        self.state = np.zeros(14)
        self.step_count = 0
        self._ended = False
        self._peak_R = 0.0
        zero = np.zeros(4)
        delta, rate = sim.steering_at(self.episode, 0)
        plant = self.episode.plant
        outputs = sim.plant_outputs(self.state, plant.C, plant.D1, plant.D2, delta, zero)
        obs = self._observe(outputs, delta, rate)
        info = self._info(outputs, delta, zero, terms=None, relieved=False)
        self._last_info = info
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if self.episode is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        if self._ended:  # past lift-off the linear model means nothing (and may diverge)
            raise gym.error.ResetNeeded("the episode has ended (terminated); call reset()")
        clipped = sim.check_action(action, self.config.n_actions)
        currents = sim.currents_from_action(clipped, self.config.actuator.i_max)
        plant = self.episode.plant
        delta, _ = sim.steering_at(self.episode, self.step_count)
        self.state, relieved = sim.advance(
            self.state, plant.Ad, plant.Bd1, plant.Bd2, delta, currents, self.config.actuator.P_s
        )
        self.step_count += 1
        delta, rate = sim.steering_at(self.episode, self.step_count)
        outputs = sim.plant_outputs(self.state, plant.C, plant.D1, plant.D2, delta, currents)
        terms = sim.evaluate_step(self.config, outputs, currents)
        self._peak_R = max(self._peak_R, abs(float(outputs[0])), abs(float(outputs[1])))
        obs = self._observe(outputs, delta, rate)
        info = self._info(outputs, delta, currents, terms, bool(relieved))
        self._last_info = info
        self._ended = bool(terms["terminated"])
        if self.render_mode == "human":
            self.render()
        # truncation is left to the TimeLimit wrapper added by gymnasium.make
        return obs, float(terms["reward"]), bool(terms["terminated"]), False, info

    def _observe(self, outputs: np.ndarray, delta: float, rate: float) -> np.ndarray:
        assert self.episode is not None
        preview = sim.preview_at(self.episode, self.step_count, self.config)
        return sim.observe(
            self.config, self._scales, self.state, outputs, delta, rate, self.episode.speed,
            self.np_random, preview,
        )  # fmt: skip

    def _info(
        self,
        outputs: np.ndarray,
        delta: float,
        currents: np.ndarray,
        terms: dict[str, np.ndarray] | None,
        relieved: bool,
    ) -> dict[str, Any]:
        assert self.episode is not None
        act = self.config.actuator
        info: dict[str, Any] = {
            "time": self.step_count * self.dt,
            "manoeuvre": self.episode.manoeuvre.name,
            "amplitude_deg": float(np.degrees(self.episode.manoeuvre.amplitude)),
            "speed": self.episode.speed,
            "speed_kmh": round(self.episode.speed / KMH, 6),
            "R_f": float(outputs[0]),
            "R_r": float(outputs[1]),
            "susp_roll_f": float(outputs[2]),
            "susp_roll_r": float(outputs[3]),
            "phi": float(outputs[4]),
            "a_y": float(outputs[5]),
            "delta_f": delta,
            "F_act": act.A_p * self.state[6::2].copy(),
            "currents": np.asarray(currents, float).copy(),
            "relief_active": relieved,
        }
        if terms is None:
            terms = sim.evaluate_step(self.config, outputs, np.asarray(currents, float))
            for name in (*COST_TERMS, "cost"):
                terms[name] = np.zeros(())
        for name in (*COST_TERMS, "cost"):
            info[name] = float(terms[name])
        info["travel_violation"] = bool(terms["travel_violation"])
        info["lift_off"] = bool(terms["lift_off"])
        info["episode_peak_R"] = self._peak_R  # running max(|R_f|, |R_r|) of the episode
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
        image = self._renderer.frame(
            phi=self.state[2],
            phi_uf=self.state[4],
            phi_ur=self.state[5],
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
