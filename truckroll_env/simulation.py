"""The simulator behind TruckRoll-v0 and its batched twin (numpy and scipy only, no Gymnasium).

One place for what the single env (:mod:`truckroll_env.env`) and the batched env
(:mod:`truckroll_env.vector`) share: the validated configuration, the cached discrete plants, the
drawing of an episode (manoeuvre, speed, amplitude, parameters), one exact zero-order-hold step with
the physical limits, the observation and the reward terms. Every function that steps works on one
env (``x`` of shape ``(14,)``) or on a batch (``(N, 14)``) alike.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from truckroll_env.manoeuvres import MANOEUVRES, Manoeuvre, check_manoeuvre, make_manoeuvre
from truckroll_env.model import (
    STATE_NAMES,
    TruckModel,
    check_speed,
    check_variant,
    is_statically_roll_stable,
)
from truckroll_env.params import ActuatorParams, VehicleParams
from truckroll_env.reward import RewardWeights, reward_from_cost, stage_cost
from truckroll_env.units import DEG, KMH

DEFAULT_DT = 0.02  # s, control period
EPISODE_SECONDS = 10.0  # s, default episode (TimeLimit at registration)
SPEED_RANGE_KMH = (60.0, 100.0)  # drawn per episode
SPEED_GRID_KMH = 0.5  # drawn speeds lie on this grid, so that discrete plants are reused
TARGET_PEAK_R = (0.6, 1.2)  # zero-current peak |R| that sets a drawn amplitude
OBS_BOUND = 10.0  # observation Box bound; no state reaches it before lift-off
PREVIEW_INTERVAL = 0.1  # s, spacing of the optional steering preview samples
MAX_PREVIEW = 5.0  # s

ACTION_MODES = ("independent", "antisymmetric")
OBSERVATION_MODES = ("state", "sensors")
PLANT_OUTPUTS = ("R_f", "R_r", "susp_roll_f", "susp_roll_r", "phi", "a_y")

#: Fixed observation scales (SI), so that each observation is of order one.
SCALE_BETA = 0.05  # rad
SCALE_YAW_RATE = 0.5  # rad/s
SCALE_ROLL = 10.0 * DEG  # rad
SCALE_ROLL_RATE = 0.5  # rad/s
SCALE_STEERING = 0.1  # rad
SCALE_STEERING_RATE = 0.5  # rad/s
SCALE_SPEED = 100.0 * KMH  # m/s

STATE_OBS_NAMES: tuple[str, ...] = (*STATE_NAMES, "delta_f", "delta_f_rate", "speed")
SENSOR_OBS_NAMES: tuple[str, ...] = (
    "a_y", "psi_dot", "phi_dot", "susp_roll_f", "susp_roll_r",
    "dP_fl", "dP_fr", "dP_rl", "dP_rr", "delta_f", "speed",
)  # fmt: skip


@dataclass(frozen=True)
class RandomizationRanges:
    """Per-episode parameter draws of ``randomize=True`` (uniform, as factors of the nominal).

    Payload scales the sprung mass and its inertias together; CG height scales ``h``.
    """

    payload: tuple[float, float] = (0.8, 1.2)
    cg_height: tuple[float, float] = (0.9, 1.15)
    road_adhesion: tuple[float, float] = (0.6, 1.0)  # mu itself, not a factor
    cornering_stiffness: tuple[float, float] = (0.85, 1.15)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            low, high = getattr(self, f.name)
            if not (math.isfinite(low) and math.isfinite(high) and 0 < low <= high):
                raise ValueError(
                    f"RandomizationRanges.{f.name} must be 0 < low <= high, got {(low, high)!r}"
                )


@dataclass(frozen=True)
class EnvConfig:
    """The validated configuration of a TruckRoll env (see the env's Arguments table)."""

    dt: float = DEFAULT_DT
    variant: str = "consistent"
    vehicle: VehicleParams = dataclasses.field(default_factory=VehicleParams)
    actuator: ActuatorParams = dataclasses.field(default_factory=ActuatorParams)
    reward_weights: RewardWeights = dataclasses.field(default_factory=RewardWeights)
    action_mode: str = "independent"
    observation: str = "state"
    sensor_noise: float = 0.01
    manoeuvres: tuple[str, ...] = MANOEUVRES
    speed_range_kmh: tuple[float, float] = SPEED_RANGE_KMH
    target_peak_load_transfer: tuple[float, float] = TARGET_PEAK_R
    randomize: bool = False
    randomization: RandomizationRanges = dataclasses.field(default_factory=RandomizationRanges)
    terminate_on_travel_limit: bool = False
    steering_preview: float = 0.0

    def __post_init__(self) -> None:
        if not (isinstance(self.dt, (int, float)) and math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {self.dt!r}")
        check_variant(self.variant)
        for name, cls in (
            ("vehicle", VehicleParams),
            ("actuator", ActuatorParams),
            ("reward_weights", RewardWeights),
            ("randomization", RandomizationRanges),
        ):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}, got {getattr(self, name)!r}")
        _check_choice("action_mode", self.action_mode, ACTION_MODES)
        _check_choice("observation", self.observation, OBSERVATION_MODES)
        if not (math.isfinite(self.sensor_noise) and self.sensor_noise >= 0):
            raise ValueError(f"sensor_noise must be finite and >= 0, got {self.sensor_noise!r}")
        if isinstance(self.manoeuvres, str) or not self.manoeuvres:
            raise ValueError(
                f"manoeuvres must be a non-empty sequence of names, got {self.manoeuvres!r}"
            )
        for name in self.manoeuvres:
            check_manoeuvre(name)
        _check_range("speed_range_kmh", self.speed_range_kmh, check=lambda v: check_speed(v * KMH))
        _check_range("target_peak_load_transfer", self.target_peak_load_transfer)
        p = self.steering_preview
        if (
            isinstance(p, bool)
            or not isinstance(p, (int, float))
            or not (math.isfinite(p) and 0 <= p <= MAX_PREVIEW)
        ):
            raise ValueError(
                f"steering_preview must be a number of seconds in [0, {MAX_PREVIEW}], got {p!r}"
            )

    @property
    def preview_stride(self) -> int:
        """Steps between two preview samples (``PREVIEW_INTERVAL`` rounded to whole steps)."""
        return max(1, round(PREVIEW_INTERVAL / self.dt))

    @property
    def n_preview(self) -> int:
        """Number of future steering samples in the observation."""
        return int(round(self.steering_preview / (self.preview_stride * self.dt)))

    @property
    def n_actions(self) -> int:
        return 4 if self.action_mode == "independent" else 2


def _check_choice(name: str, value: Any, valid: Sequence[str]) -> None:
    if value not in valid:
        raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(valid)}")


def _check_range(name: str, value: Any, check: Any = None) -> None:
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (low, high) pair, got {value!r}") from None
    if not (math.isfinite(low) and math.isfinite(high) and 0 < low <= high):
        raise ValueError(f"{name} must satisfy 0 < low <= high, got {value!r}")
    if check is not None:
        try:
            check(low)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None


@dataclass(frozen=True, eq=False)
class Plant:
    """The discrete plant of one (speed, parameters, variant, dt), built once and cached."""

    model: TruckModel
    dt: float
    Ad: np.ndarray
    Bd1: np.ndarray  # (n,)
    Bd2: np.ndarray  # (n, 4)
    C: np.ndarray  # (len(PLANT_OUTPUTS), n)
    D1: np.ndarray  # (len(PLANT_OUTPUTS),)
    D2: np.ndarray  # (len(PLANT_OUTPUTS), 4)

    @property
    def steps(self) -> int:
        """Steps in the default episode, plus one: the horizon of the precomputed steering."""
        return int(math.ceil(EPISODE_SECONDS / self.dt)) + 1

    @functools.cached_property
    def load_transfer_impulse(self) -> np.ndarray:
        """``(steps, 2)``: ``R_f, R_r`` at step k after a unit steering pulse held over step 0."""
        C_R = self.C[:2]
        impulse = np.zeros((self.steps, 2))
        x = self.Bd1.copy()  # R_{k+1} = C_R Ad^k Bd1
        for k in range(1, self.steps):
            impulse[k] = C_R @ x
            x = self.Ad @ x
        return impulse

    def peak_load_transfer(self, steering: np.ndarray) -> float:
        """Peak ``max(|R_f|, |R_r|)`` at zero current for a held steering sequence (rad)."""
        n = min(steering.size, self.steps)
        peak = 0.0
        for axle in range(2):
            # R_k = sum_j g_(k-j) w_j with g the impulse response above
            response = np.convolve(self.load_transfer_impulse[:n, axle], steering[:n])[:n]
            peak = max(peak, float(np.abs(response).max()))
        return peak


@functools.lru_cache(maxsize=512)
def build_plant(
    speed: float,
    vehicle: VehicleParams,
    actuator: ActuatorParams,
    variant: str,
    dt: float,
) -> Plant:
    """The cached discrete plant: one matrix exponential per distinct argument set."""
    model = TruckModel(speed, vehicle=vehicle, actuator=actuator, variant=variant)
    Ad, Bd1, Bd2 = model.discretize(dt)
    C, D1, D2 = model.output_matrix(PLANT_OUTPUTS)
    return Plant(model, dt, Ad, Bd1[:, 0].copy(), Bd2, C, D1[:, 0].copy(), D2)


@dataclass(frozen=True, eq=False)
class Episode:
    """What one episode is: the plant, the manoeuvre, and its steering sampled at the steps."""

    plant: Plant
    manoeuvre: Manoeuvre
    steering: np.ndarray  # rad, at t = k dt
    steering_rate: np.ndarray  # rad/s, at t = k dt
    target_peak_load_transfer: float | None  # the peak the amplitude was drawn for, if drawn

    @property
    def speed(self) -> float:
        return self.manoeuvre.speed


_OPTION_KEYS = ("manoeuvre", "speed_kmh", "amplitude_deg", "target_peak_load_transfer")


def draw_episode(config: EnvConfig, rng: np.random.Generator, options: Mapping | None) -> Episode:
    """Draw an episode from ``rng``, with any of :data:`_OPTION_KEYS` fixed by ``options``.

    The amplitude, unless given, is set so that the zero-current truck on the linear model (the
    relief limit aside) reaches a peak ``max |R|`` drawn uniformly from the target range. It is
    always calibrated on the consistent variant (the published one is unstable at zero current),
    so both variants drive the same manoeuvres.
    """
    options = dict(options or {})
    unknown = sorted(set(options) - set(_OPTION_KEYS))
    if unknown:
        raise ValueError(
            f"unknown reset option {', '.join(map(repr, unknown))}; valid options: "
            f"{', '.join(_OPTION_KEYS)}"
        )
    if "manoeuvre" in options:
        name = check_manoeuvre(options["manoeuvre"])
    else:
        name = config.manoeuvres[int(rng.integers(len(config.manoeuvres)))]
    if "speed_kmh" in options:
        speed_kmh = options["speed_kmh"]
        try:
            speed = check_speed(float(speed_kmh) * KMH)
        except (TypeError, ValueError):
            raise ValueError(
                f"option speed_kmh must be a number of at least {3.6:.1f} km/h, got {speed_kmh!r}"
            ) from None
    else:
        low, high = config.speed_range_kmh
        speed_kmh = low + SPEED_GRID_KMH * int(rng.integers(int((high - low) / SPEED_GRID_KMH) + 1))
        speed = speed_kmh * KMH
    vehicle = _draw_vehicle(config, rng) if config.randomize else config.vehicle
    plant = build_plant(speed, vehicle, config.actuator, config.variant, config.dt)

    profile_rng = rng if name == "random" else None
    unit = make_manoeuvre(name, 1.0, speed, profile_rng)
    t = np.arange(plant.steps) * config.dt
    # the episode's steering reaches past the horizon by the preview
    t_all = np.arange(plant.steps + config.n_preview * config.preview_stride) * config.dt
    target: float | None = None
    if "amplitude_deg" in options:
        amplitude = _positive_option("amplitude_deg", options["amplitude_deg"]) * DEG
    else:
        if "target_peak_load_transfer" in options:
            target = _positive_option(
                "target_peak_load_transfer", options["target_peak_load_transfer"]
            )
        else:
            target = float(rng.uniform(*config.target_peak_load_transfer))
        calibration = (
            plant
            if config.variant == "consistent"
            else build_plant(speed, vehicle, config.actuator, "consistent", config.dt)
        )
        if name == "random":
            unit_peak = calibration.peak_load_transfer(unit.steering(t))
        else:  # deterministic profile: one convolution per plant and manoeuvre
            unit_peak = _unit_peak(calibration, name, unit.steering(t).tobytes())
        amplitude = target / unit_peak
    manoeuvre = dataclasses.replace(unit, amplitude=float(amplitude))
    return Episode(
        plant, manoeuvre, manoeuvre.steering(t_all), manoeuvre.steering_rate(t_all), target
    )


@functools.lru_cache(maxsize=4096)
def _unit_peak(plant: Plant, name: str, steering: bytes) -> float:
    """Zero-current peak ``max|R|`` of a unit-amplitude profile (cached: plants are cached too)."""
    return plant.peak_load_transfer(np.frombuffer(steering))


def _positive_option(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"option {name} must be a positive number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"option {name} must be a positive number, got {value!r}")
    return v


def _draw_vehicle(config: EnvConfig, rng: np.random.Generator) -> VehicleParams:
    ranges, p = config.randomization, config.vehicle
    payload = rng.uniform(*ranges.payload)
    cornering = rng.uniform(*ranges.cornering_stiffness)
    vehicle = p.replace(
        m_s=p.m_s * payload,
        I_xx=p.I_xx * payload,
        I_zz=p.I_zz * payload,
        I_xz=p.I_xz * payload,
        h=p.h * rng.uniform(*ranges.cg_height),
        mu=float(rng.uniform(*ranges.road_adhesion)),
        C_f=p.C_f * cornering,
        C_r=p.C_r * cornering,
    )
    if not is_statically_roll_stable(vehicle):  # it would fall over at rest: not a truck
        raise ValueError(
            f"randomization drew a statically roll-unstable truck (m_s={vehicle.m_s:.0f} kg, "
            f"h={vehicle.h:.3f} m); narrow RandomizationRanges {ranges}"
        )
    return vehicle


def steering_at(episode: Episode, step: int) -> tuple[float, float]:
    """Steering angle (rad) and rate (rad/s) at step ``step`` (beyond the precomputed horizon too)."""
    if step < episode.steering.size:
        return float(episode.steering[step]), float(episode.steering_rate[step])
    t = step * episode.plant.dt
    return float(episode.manoeuvre.steering(t)), float(episode.manoeuvre.steering_rate(t))


def preview_at(episode: Episode, step: int, config: EnvConfig) -> np.ndarray:
    """The steering angles (rad) of the next ``n_preview`` preview instants after step ``step``."""
    k = step + config.preview_stride * np.arange(1, config.n_preview + 1)
    if k.size == 0 or k[-1] < episode.steering.size:
        return episode.steering[k]
    return np.asarray(episode.manoeuvre.steering(k * config.dt), dtype=float)


def check_action(action: Any, n_actions: int, batch: int | None = None) -> np.ndarray:
    """Validate an action (``ValueError`` on a wrong shape, NaN or inf), then clip it to [-1, 1]."""
    a = np.asarray(action, dtype=np.float64)
    expected = (n_actions,) if batch is None else (batch, n_actions)
    if a.shape != expected:
        raise ValueError(f"action must have shape {expected}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {action!r}")
    return np.clip(a, -1.0, 1.0)


def currents_from_action(action: np.ndarray, i_max: float) -> np.ndarray:
    """The four valve currents (A) of a clipped action, expanding the antisymmetric mode."""
    if action.shape[-1] == 4:
        return action * i_max
    front, rear = action[..., 0], action[..., 1]
    return np.stack([-front, front, -rear, rear], axis=-1) * i_max


def advance(
    x: np.ndarray,
    Ad: np.ndarray,
    Bd1: np.ndarray,
    Bd2: np.ndarray,
    steering: np.ndarray | float,
    currents: np.ndarray,
    relief_pressure: float,
) -> tuple[np.ndarray, np.ndarray]:
    """One exact ZOH step, then the relief valves: ``|dP| <= P_s``.

    Works on one env (``x`` ``(n,)``, ``Ad`` ``(n, n)``) or a batch (``(N, n)``, ``(N, n, n)``).
    :return: the next state and a boolean per env, True where a relief valve opened.
    """
    w = np.asarray(steering)[..., None]
    x_next = (
        np.matmul(Ad, x[..., None])[..., 0] + Bd1 * w + np.matmul(Bd2, currents[..., None])[..., 0]
    )
    pressures = x_next[..., 6::2]
    relieved = np.abs(pressures) > relief_pressure
    x_next[..., 6::2] = np.clip(pressures, -relief_pressure, relief_pressure)
    return x_next, np.any(relieved, axis=-1)


def plant_outputs(
    x: np.ndarray, C: np.ndarray, D1: np.ndarray, D2: np.ndarray, steering: Any, currents: Any
) -> np.ndarray:
    """:data:`PLANT_OUTPUTS` for one env or a batch."""
    w = np.asarray(steering)[..., None]
    return np.matmul(C, x[..., None])[..., 0] + D1 * w + np.matmul(D2, currents[..., None])[..., 0]


def evaluate_step(
    config: EnvConfig, outputs: np.ndarray, currents: np.ndarray
) -> dict[str, np.ndarray]:
    """Reward terms, reward, and the termination flags of a step, from the plant outputs."""
    load_transfer = outputs[..., 0:2]
    terms = stage_cost(
        load_transfer,
        outputs[..., 2:4],
        currents / config.actuator.i_max,
        config.vehicle.susp_roll_max,
        config.reward_weights,
    )
    lift_off = np.max(np.abs(load_transfer), axis=-1) >= 1.0
    terminated = lift_off | (terms["travel_violation"] & config.terminate_on_travel_limit)
    terms["lift_off"] = lift_off
    terms["terminated"] = terminated
    # a lift-off step earns nothing, and forfeits every later step
    terms["reward"] = np.where(lift_off, 0.0, reward_from_cost(terms["cost"]))
    return terms


def observation_scales(config: EnvConfig) -> np.ndarray:
    """Divisors that bring each observation to order one (SI units), for the configured mode."""
    veh, act = config.vehicle, config.actuator
    lift_f, lift_r = veh.liftoff_axle_roll  # axle roll obs is then R itself
    if config.observation == "state":
        actuator_scales = [act.P_s, act.K_v * act.i_max] * 4
        scales = (
            [SCALE_BETA, SCALE_YAW_RATE, SCALE_ROLL, SCALE_ROLL_RATE, lift_f, lift_r]
            + actuator_scales
            + [SCALE_STEERING, SCALE_STEERING_RATE, SCALE_SPEED]
        )
    else:
        scales = (
            [veh.g, SCALE_YAW_RATE, SCALE_ROLL_RATE, veh.susp_roll_max, veh.susp_roll_max]
            + [act.P_s] * 4
            + [SCALE_STEERING, SCALE_SPEED]
        )
    return np.array(scales + [SCALE_STEERING] * config.n_preview)


def observation_names(config: EnvConfig) -> tuple[str, ...]:
    """The names of the observation's entries, preview samples last."""
    base = STATE_OBS_NAMES if config.observation == "state" else SENSOR_OBS_NAMES
    interval = config.preview_stride * config.dt
    preview = tuple(f"delta_f_in_{j * interval:.2f}s" for j in range(1, config.n_preview + 1))
    return base + preview


def observe(
    config: EnvConfig,
    scales: np.ndarray,
    x: np.ndarray,
    outputs: np.ndarray,
    steering: Any,
    steering_rate: Any,
    speed: Any,
    rng: np.random.Generator,
    preview: np.ndarray | None = None,
) -> np.ndarray:
    """The scaled observation (float32) of one env or a batch, noise drawn from ``rng``."""
    steering, steering_rate, speed = (np.asarray(v, float)[..., None] for v in
                                      (steering, steering_rate, speed))  # fmt: skip
    if config.observation == "state":
        raw = np.concatenate([x, steering, steering_rate, speed], axis=-1)
    else:
        raw = np.concatenate(
            [outputs[..., 5:6], x[..., 1:2], x[..., 3:4], outputs[..., 2:4], x[..., 6::2],
             steering, speed],
            axis=-1,
        )  # fmt: skip
    if preview is not None and np.shape(preview)[-1]:
        raw = np.concatenate([raw, np.asarray(preview, float)], axis=-1)
    obs = raw / scales
    if config.observation == "sensors" and config.sensor_noise > 0:
        obs = obs + config.sensor_noise * rng.standard_normal(obs.shape)
    return np.clip(obs, -OBS_BOUND, OBS_BOUND).astype(np.float32)


def config_from_kwargs(**kwargs: Any) -> EnvConfig:
    """Build an :class:`EnvConfig`, turning an unknown keyword into a ``ValueError``."""
    names = {f.name for f in dataclasses.fields(EnvConfig)}
    unknown = sorted(set(kwargs) - names)
    if unknown:
        raise ValueError(
            f"unknown TruckRoll argument {', '.join(unknown)}; valid: {', '.join(sorted(names))}"
        )
    if kwargs.get("vehicle") is None:
        kwargs.pop("vehicle", None)
    if kwargs.get("actuator") is None:
        kwargs.pop("actuator", None)
    if kwargs.get("reward_weights") is None:
        kwargs.pop("reward_weights", None)
    if "manoeuvres" in kwargs and not isinstance(kwargs["manoeuvres"], str):
        kwargs["manoeuvres"] = tuple(kwargs["manoeuvres"])
    for key in ("speed_range_kmh", "target_peak_load_transfer"):
        if key in kwargs and isinstance(kwargs[key], list):
            kwargs[key] = tuple(kwargs[key])
    return EnvConfig(**kwargs)
