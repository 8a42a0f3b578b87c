"""TruckRollTandem-v0: active anti-roll of a three-axle truck, rollover risk against ride comfort."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from truckroll_env.core import check_action
from truckroll_env.simulation import OBS_BOUND
from truckroll_env.tandem import simulation as tsim
from truckroll_env.tandem.core import TANDEM_INFO_KEYS, TANDEM_INFO_VECTORS, TandemBatch
from truckroll_env.units import DEG, KMH


class TruckRollTandemEnv(gym.Env[np.ndarray, np.ndarray]):
    r"""
    ## Description

    A tandem-axle (6x4, 25 t) truck on a rough road, with an active anti-roll system: an
    electro-hydraulic servo-valve (ESVH) actuator pair between the body and each of its three
    axles (six actuators). A steering manoeuvre throws the truck into roll while an ISO 8608 road
    shakes it; the agent sets the six valve currents. Holding the body against the manoeuvre
    lowers the rollover risk, the normalised load transfer ``R_i`` of each axle (a side lifts off
    at ``|R_i| = 1``); but the same actuators, stiff when their valves are closed, pass the road
    to the driver's seat: the ISO 2631-1 comfort worsens three to five times on a class C road
    with the valves closed (``docs/tandem.md`` s.6). The reward trades the two with one weight.

    The plant is :class:`truckroll_env.tandem.plant.TandemPlant` (the 14-DOF truck of "Ride
    comfort and roll characteristics of tandem-axled trucks" in its rolling-tyre form at the
    episode's speed, with the anti-roll bars kept unless ``bars=False``; the actuators sized for
    this truck by a stated rule, assumed, ``docs/tandem.md`` s.2) with the seat's ISO 2631-1
    weighting filters appended to its state, stepped exactly every ``dt`` by the simulator core
    of ``TruckRoll-v0`` (one fused product per step, :mod:`truckroll_env.dynamics`): currents and
    steering held over the step, the road linear between four knots per step (first-order hold,
    measured: within 0.25 % of the frequency domain in the comfort metric). The limits are
    ``TruckRoll-v0``'s: the valve current ``|i| <= i_max``; relief valves that hold every
    pressure within ``|dP| <= P_s`` at every instant, acting within the step
    (:mod:`truckroll_env.hydraulics`); a bump stop at each of the six springs, met when its
    travel from the static position passes ``travel_max`` (55.4 mm front, 44.9 mm rear;
    assumed), the truck then piecewise linear (each contact mode stepped exactly); and wheel
    lift-off, which ends the episode. With ``actuated=False`` the truck has no actuators (the
    passive truck: springs, dampers and anti-roll bars; the action is accepted and ignored).

    ## Action Space

    ``Box(-1, 1, (6,), float32)``: the normalised valve currents, ``i = action * i_max``
    (``i_max = 20 mA``). Values outside [-1, 1] are clipped; NaN, inf or a wrong shape raise
    ``ValueError``.

    | Num | Action | Min | Max | Unit |
    |-----|--------|-----|-----|------|
    | 0, 1 | front axle, left and right current ``i_1l / i_max``, ``i_1r / i_max`` | -1 | 1 | - |
    | 2, 3 | first rear axle, ``i_2l / i_max``, ``i_2r / i_max`` | -1 | 1 | - |
    | 4, 5 | second rear axle, ``i_3l / i_max``, ``i_3r / i_max`` | -1 | 1 | - |

    With ``action_mode="antisymmetric"``: ``Box(-1, 1, (3,))``, one current per axle,
    ``i_il = -i_i``, ``i_ir = +i_i``. Unlike the two-axle truck's, the common mode moves this
    truck (each strut acts on body bounce and pitch too): the antisymmetric mode controls roll
    only, and its struts stay closed to the road's bounce.

    ## Observation Space

    ``Box(-10, 10, (44,), float32)`` (``(32,)`` with ``actuated=False``): each signal over a fixed
    scale (``observation_names`` and ``observation_scales`` hold both). The state of the plant but
    what drifts without bound: the body's lateral position and heading, and the axles' absolute
    lateral positions, are replaced by coordinates relative to the body.

    | Num | Observation | Scale | Unit |
    |-----|-------------|-------|------|
    | 0, 1, 2 | body bounce ``z_s``, pitch ``theta``, roll ``phi`` | 0.05, 0.02, 10 deg | m, rad, rad |
    | 3, 6, 9 | axle bounce ``z_1, z_2, z_3`` | 0.05 | m |
    | 4, 7, 10 | axle roll ``phi_1, phi_2, phi_3`` | 0.02 | rad |
    | 5, 8, 11 | axle lateral position relative to the body ``y_i - y_s - l_i psi`` (``l_i`` the axle's lever of the yaw) | 0.01 | m |
    | 12, 13, 14 | body bounce, pitch, roll rates | 0.5 | m/s, rad/s, rad/s |
    | 15 | body lateral velocity in its own axes ``v_lat = y_s' - U psi`` | 1 | m/s |
    | 16 | yaw rate ``psi_dot`` | 0.5 | rad/s |
    | 17-25 | per axle: bounce rate, roll rate, relative lateral rate ``y_i' - y_s' - l_i psi'`` (the first two as the plant's state, ``q' - M^-1 Bc w``) | 1 | m/s, rad/s, m/s |
    | 26, 28, ..., 36 | pressure ``dP_1l, dP_1r, dP_2l, dP_2r, dP_3l, dP_3r`` | ``P_s`` | Pa |
    | 27, 29, ..., 37 | spool ``Xv_1l, ..., Xv_3r`` | ``K_v i_max`` | m |
    | 38 | steering angle ``delta_f`` | 0.1 | rad |
    | 39 | steering rate | 0.5 | rad/s |
    | 40 | speed ``U`` | 100 km/h | m/s |
    | 41, 42, 43 | ISO 2631-1 weighted seat accelerations ``aw_y`` (W_d), ``aw_z`` (W_k), ``aw_roll`` (W_e) | 1 | m/s^2, m/s^2, rad/s^2 |

    The weighting filters' 20 internal states are not observed (their outputs 41-43 are); the
    road is not observed. Without actuators entries 26-37 are absent.

    ## Rewards

    Dense. Each step costs (:mod:`truckroll_env.tandem.reward`)::

        cost = w_R mean_i R_i^2 + w_c sum_a (k_a aw_a)^2 + w_s mean_p (e_p / e_max,p)^2
               + w_i mean_j a_j^2 + w_v [any |e_p| > e_max,p]

    with ``R_i`` the load transfer of axle i (``(F_right - F_left) / (W_i g)`` from the tyre
    forces), ``aw_a`` the weighted seat accelerations after the step (axes y, z, roll; ``k_a`` =
    1, 1, 0.63 m/rad: ISO 2631-1's factors at the seat), ``e_p`` the spring travel of wheel path p,
    ``a`` the normalised action. The reward is ``1 - min(cost, 1)``, in [0, 1], and 0 on the step
    a wheel lifts off: every surviving step is worth at least as much as none (as in
    ``TruckRoll-v0``). The comfort terms of an episode of ``K`` steps sum to ``w_c K a_v^2``,
    ``a_v`` the episode's ISO 2631-1 total value: ``w_c`` (``comfort``, 0.02 s^4/m^2 by default,
    assumed) is the documented trade between rollover risk and comfort. Defaults
    (:class:`~truckroll_env.tandem.reward.TandemRewardWeights`) ``w_R = 1, w_c = 0.02, w_s = 0.1,
    w_i = 0.01, w_v = 1``.

    ``info`` holds, every step: ``R_1, R_2, R_3``, ``episode_peak_R`` (the running peak
    ``max_i |R_i|``: the episode's rollover risk), ``aw_y, aw_z, aw_roll`` (the weighted seat
    accelerations now), ``a_w_y, a_w_z, a_w_roll`` (their r.m.s. over the episode so far) and
    ``a_v`` (the ISO 2631-1 total value so far, ``sqrt(sum (k_a a_w,a)^2)``, m/s^2), ``phi``,
    ``a_y``, ``delta_f``, the cost terms (``cost_load_transfer``, ``cost_comfort``,
    ``cost_suspension``, ``cost_current``, ``cost_violation``) and their sum ``reward_cost``,
    ``travel_violation``, ``lift_off``, ``relief_active``, per actuator ``currents`` (A), ``F_act``
    (tension, N), ``load_flow`` (m^3/s), per wheel path ``travel`` (m), per axle ``susp_roll``
    (rad), and ``time`` (s), ``speed`` (m/s), ``speed_kmh``, ``manoeuvre``, ``amplitude_deg``,
    ``onset_s``, ``direction``, ``road_class``.

    The constraint cost of constrained RL is ``info["cost"]``, as in ``TruckRoll-v0``::

        cost = stop_contact_cost [on a bump stop] + lift_off_cost [a wheel lifts off]
               + relief_cost [a relief valve open during the step]

    (each 1 by default, assumed; not part of the reward).

    ## Starting State

    ``reset()`` draws from ``self.np_random``, in this order: the manoeuvre, the speed, its onset,
    direction and shape, and its target peak, exactly as ``TruckRoll-v0`` draws them (the same
    seed gives the same manoeuvre, speed, onset, direction, shape and target), the amplitude
    calibrated on this truck so that at zero current on a flat road it reaches a peak
    ``max_i |R_i|`` of the target (0.6-1.2 by default); then the road: its ISO 8608 class, uniform
    over ``road_classes`` (B-C by default), and its random phases on the six wheel paths (the
    right track's coherence with the left ``road_correlation``, 0 by default, as the ride
    analysis's; each rear axle on the front track delayed by its distance behind it), periodic
    over the episode's 12.5 s. The truck starts settled on its road: from rest on the road's
    elevations ``lead_in_s`` seconds before ``t = 0`` (10 s by default), it is driven to ``t = 0``
    over the end of the road's period with zero current and no steering (the exact step, relief
    valves and stops included). ``reset(options=...)`` fixes any of ``manoeuvre``, ``speed_kmh``,
    ``amplitude_deg``, ``target_peak_load_transfer``, ``onset_s``, ``direction``, ``shape`` (as
    ``TruckRoll-v0``'s) and ``road_class`` (``"A"``-``"H"``; the class draw is still made, so a
    fixed class keeps the other draws of the same seed). Every argument and option is checked
    for its type and range (``ValueError`` naming it).

    ## Episode End

    * Termination: wheel lift-off, ``max_i |R_i| >= 1`` (the linear tyres would carry tension past
      it); with ``terminate_on_travel_limit=True`` also a spring past its bump stop.
    * Truncation: only through ``TimeLimit``: ``max_episode_steps`` at registration is the
      episode length (12.5 s) at the default ``dt``, 625 steps; pass
      ``max_episode_steps=config.episode_steps`` to ``gymnasium.make`` with another ``dt``.

    ## Arguments

    | Argument | Default | Meaning |
    |----------|---------|---------|
    | ``render_mode`` | None | none supported (``None`` only) |
    | ``dt`` | 0.02 | control period (s), 0.001-0.1 |
    | ``truck`` | ``TandemTruckParams()`` | truck parameters (SI; ``docs/ride.md`` s.4) |
    | ``actuators`` | None | three ``ActuatorParams`` (front, rear 1, rear 2), one relief setting and current range; None: sized for the truck (``docs/tandem.md`` s.2) |
    | ``bars`` | True | keep the passive anti-roll bars (False: the hydraulic pairs alone hold roll) |
    | ``actuated`` | True | False: the passive truck, no actuators (the action is ignored) |
    | ``reward_weights`` | ``TandemRewardWeights()`` | cost weights ``w_R, w_c, w_s, w_i, w_v`` and the constraint cost's; or a mapping of the fields to change (``{"comfort": 0.05}``, as ``--env-kwargs`` and a yml write it) |
    | ``action_mode`` | ``"independent"`` | or ``"antisymmetric"`` (one current per axle) |
    | ``manoeuvres`` | all six | names drawn from at reset |
    | ``speed_range_kmh`` | (60, 100) | speed range drawn from at reset (km/h), inside 10-150 |
    | ``target_peak_load_transfer`` | (0.6, 1.2) | zero-current peak ``max_i |R_i|`` range setting the amplitude, inside (0, 2] |
    | ``vary_manoeuvres`` | True | draw onset, direction and shape (False: the nominal shape at 1 s, turning left first) |
    | ``road_classes`` | (``"B"``, ``"C"``) | the inclusive range of ISO 8608 classes drawn from at reset, inside A-H |
    | ``road_correlation`` | 0.0 | left-right coherence of the wheel tracks, 0-1 |
    | ``lead_in_s`` | 10.0 | seconds of road driven before ``t = 0`` (0-60) |
    | ``terminate_on_travel_limit`` | False | also terminate on a spring past its stop |
    | ``valve_substeps`` | None | sub-steps of the relief valves' step (None: 4), a multiple of 4 in 4-256 |

    ```python
    >>> import gymnasium as gym
    >>> import truckroll_env
    >>> env = gym.make("TruckRollTandem-v0")
    >>> obs, info = env.reset(seed=0, options={"manoeuvre": "dlc", "speed_kmh": 80,
    ...                                        "road_class": "B"})
    >>> obs.shape, info["manoeuvre"], info["speed_kmh"], info["road_class"]
    ((44,), 'dlc', 80.0, 'B')
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> 0.0 <= reward <= 1.0
    True

    ```

    ## Version History

    * v0: initial release (issue 21): the tandem truck on the one core of ``TruckRoll-v0``, six
      currents, the steering manoeuvres of ``TruckRoll-v0`` on ISO 8608 roads of classes B-C, the
      ISO 2631-1 comfort at the seat in the reward and in ``info``.
    """

    metadata = {"render_modes": [], "render_fps": 50}

    def __init__(self, render_mode: str | None = None, **config: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"unknown render_mode {render_mode!r}; TruckRollTandem-v0 does not "
                             f"render (None only)")  # fmt: skip
        self.render_mode = None
        self.config = tsim.tandem_config_from_kwargs(**config)
        self.dt = self.config.dt
        self.core = TandemBatch(self.config, 1)
        self.action_space = spaces.Box(-1.0, 1.0, (self.config.n_actions,), np.float32)
        self._scales = self.core.observation_scales
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (self._scales.size,),
                                            np.float32)  # fmt: skip
        self.observation_names = tsim.observation_names(self.config)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        #: what :func:`truckroll_env.core.rollout` records per step
        self.step_info_keys = (*TANDEM_INFO_KEYS, *TANDEM_INFO_VECTORS)
        self._ended = False
        self._last_info: dict[str, Any] = {}
        self._static_info: dict[str, Any] = {}
        self.last_observation: np.ndarray | None = None

    @property
    def episode(self) -> tsim.TandemEpisode | None:
        """The current episode (plant, manoeuvre, steering, road), None before the first reset."""
        return self.core.episodes[0]

    @property
    def state(self) -> np.ndarray:
        """The truck's state (SI units, ``core.layout.state_names``: the plant's, then the
        weighting filters')."""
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
            "road_class": episode.road.road_class,
        }
        obs = self.core.observe()[0]
        info = self._episode_info(self.core.reset_info(0))
        self._last_info = info
        self.last_observation = obs
        return obs, info

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._ended or not self._static_info:
            if not self._static_info:
                raise gym.error.ResetNeeded("call reset() before step()")
            raise gym.error.ResetNeeded("the episode has ended (terminated); call reset()")
        if self._np_random is not self.core.rngs[0]:  # the user set env.np_random
            self.core.rngs[0] = self.np_random
        clipped = check_action(action, self.core.n_actions)
        result = self.core.step(clipped[None, :])
        obs = result["obs"][0]
        reward = float(result["reward"][0])
        terminated = bool(result["terminated"][0])
        info = self._episode_info(self.core.step_info(result, 0))
        self._last_info = info
        self.last_observation = obs
        self._ended = terminated
        return obs, reward, terminated, False, info

    def _episode_info(self, info: dict[str, Any]) -> dict[str, Any]:
        info["time"] = self.core.step_count[0] * self.dt
        info.update(self._static_info)
        return info

    def render(self) -> None:
        gym.logger.warn("TruckRollTandem-v0 does not render")
        return None
