"""The configuration, plants and episodes of TruckRoll (numpy and scipy only, no Gymnasium).

What every consumer of the simulator shares: the validated configuration :class:`EnvConfig` (its
fields are the env's keyword arguments), the cached discrete plants (:func:`build_plant`), the
drawing of an episode (manoeuvre, speed, amplitude, parameters: :func:`draw_episode`) and the
observation layout. The stepping itself is :class:`truckroll_env.core.TruckBatch`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from truckroll_env.actuators import check_valve_flow
from truckroll_env.hydraulics import SUBSTEPS
from truckroll_env.manoeuvres import (  # noqa: F401  (the episode's timing, re-exported)
    DEFAULT_DT,
    DIRECTIONS,
    EPISODE_SECONDS,
    LATEST_END_TIME,
    MANOEUVRES,
    MAX_ONSET,
    ONSET,
    SETTLE_SECONDS,
    SHAPES,
    Manoeuvre,
    check_manoeuvre,
    draw_manoeuvre,
    episode_steps,
    make_manoeuvre,
)
from truckroll_env.model import (
    MIN_SPEED,
    STATE_NAMES,
    VARIANTS,
    TruckModel,
    check_variant,
    is_statically_roll_stable,
)
from truckroll_env.params import ActuatorParams, VehicleParams
from truckroll_env.reward import RewardWeights
from truckroll_env.units import DEG, KMH

DT_RANGE = (1e-3, 0.1)  # s: finer is pointless for a 50 Hz valve and costly; coarser misses it
#: sub-steps of the valve within a control step, at most (a convergence study's finest)
MAX_VALVE_SUBSTEPS = 256
SPEED_RANGE_KMH = (60.0, 100.0)  # drawn per episode
#: speeds the linear model means for a heavy truck: above walking pace, below any top speed
SPEED_LIMITS_KMH = (10.0, 150.0)
SPEED_GRID_KMH = 0.5  # drawn speeds lie on this grid, so that discrete plants are reused
TARGET_PEAK_R = (0.6, 1.2)  # zero-current peak |R| that sets a drawn amplitude
MAX_TARGET_PEAK_R = 2.0  # twice lift-off: past it the linear model means nothing
MAX_AMPLITUDE_DEG = 20.0  # front-wheel angle: the linear tyre model is void far beyond this
OBS_BOUND = 10.0  # observation Box bound; no state reaches it before lift-off
PREVIEW_INTERVAL = 0.1  # s, spacing of the optional steering preview samples
MAX_PREVIEW = 5.0  # s
MAX_SENSOR_NOISE = 1.0  # scaled units: noise as large as the signal scale
MAX_TABLE_ENTRIES = 2**24  # trucks x steps of the precomputed steering tables (~400 MB)

ACTION_MODES = ("independent", "antisymmetric")
OBSERVATION_MODES = ("state", "sensors")
#: the reward's forms: the benchmark's quadratic one, or with the rise of the running peak charged
#: (``RewardWeights.peak``; the running peak is then the observation's last entry)
REWARD_MODES = ("quadratic", "peak")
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


# ---- validation helpers ------------------------------------------------------------------------


def is_real(value: Any) -> bool:
    """A real number: Python and numpy ints and floats, but not bools."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def check_real(name: str, value: Any, low: float, high: float, *, low_open: bool = False) -> float:
    """``value`` as a float if it is a real number in ``[low, high]`` (``(low, high]`` with
    ``low_open``), else a ``ValueError`` naming ``name``, the value and the range."""
    lo = "(" if low_open else "["
    if is_real(value):
        v = float(value)
        if math.isfinite(v) and (v > low if low_open else v >= low) and v <= high:
            return v
    raise ValueError(f"{name} must be a number in {lo}{low:g}, {high:g}], got {value!r}")


def check_flag(name: str, value: Any) -> bool:
    """``value`` if it is a bool (or numpy bool), else a ``ValueError``."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ValueError(f"{name} must be True or False, got {value!r}")


def check_pair(
    name: str, value: Any, low: float, high: float, *, low_open: bool = False
) -> tuple[float, float]:
    """A ``(low, high)`` pair of reals inside ``[low, high]``, ordered, as floats."""
    lo = "(" if low_open else "["
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 2:
        raise ValueError(f"{name} must be a (low, high) pair of numbers, got {value!r}")
    try:
        a = check_real(name, value[0], low, high, low_open=low_open)
        b = check_real(name, value[1], low, high, low_open=low_open)
    except ValueError:
        raise ValueError(
            f"{name} must be a (low, high) pair inside {lo}{low:g}, {high:g}], got {value!r}"
        ) from None
    if a > b:
        raise ValueError(f"{name} must satisfy low <= high, got {value!r}")
    return a, b


def _check_choice(name: str, value: Any, valid: Sequence[str]) -> None:
    if not isinstance(value, str) or value not in valid:
        raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(valid)}")


def check_speed_kmh(name: str, value: Any) -> float:
    """A speed in km/h inside :data:`SPEED_LIMITS_KMH`, as m/s."""
    low, high = SPEED_LIMITS_KMH
    return check_real(name, value, low, high) * KMH


# ---- configuration -----------------------------------------------------------------------------

#: physical range of each randomisation factor (payload, CG height, cornering: factors of the
#: nominal; road adhesion: mu itself, from ice-free wet to dry asphalt)
RANDOMIZATION_LIMITS: dict[str, tuple[float, float]] = {
    "payload": (0.2, 2.0),
    "cg_height": (0.5, 1.5),
    "road_adhesion": (0.1, 1.2),
    "cornering_stiffness": (0.5, 1.5),
}


@dataclass(frozen=True)
class RandomizationRanges:
    """Per-episode parameter draws of ``randomize=True`` (uniform; each inside
    :data:`RANDOMIZATION_LIMITS`).

    Payload scales the sprung mass and its inertias together (factor); CG height scales ``h``
    (factor); road adhesion is ``mu`` itself; cornering stiffness scales ``C_f, C_r`` (factor).
    """

    payload: tuple[float, float] = (0.8, 1.2)
    cg_height: tuple[float, float] = (0.9, 1.15)
    road_adhesion: tuple[float, float] = (0.6, 1.0)
    cornering_stiffness: tuple[float, float] = (0.85, 1.15)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            low, high = RANDOMIZATION_LIMITS[f.name]
            pair = check_pair(f"RandomizationRanges.{f.name}", getattr(self, f.name), low, high)
            object.__setattr__(self, f.name, pair)

    def worst_vehicle(self, vehicle: VehicleParams) -> VehicleParams:
        """The least roll-stable truck of the ranges: heaviest payload at the highest CG."""
        return vehicle.replace(m_s=vehicle.m_s * self.payload[1], h=vehicle.h * self.cg_height[1])


def _check_sampled_seconds(name: str, value: Any) -> float:
    """A span of steering samples in the observation: 0 (off) or 0.1-5 s."""
    ok = is_real(value) and math.isfinite(float(value)) and (
        float(value) == 0.0 or PREVIEW_INTERVAL - 1e-9 <= float(value) <= MAX_PREVIEW
    )
    if not ok:
        raise ValueError(
            f"{name} must be 0 (off) or a number of seconds in [{PREVIEW_INTERVAL:g}, "
            f"{MAX_PREVIEW:g}] (one sample every {PREVIEW_INTERVAL:g} s), got {value!r}"
        )
    return float(value)


@dataclass(frozen=True)
class EnvConfig:
    """The validated configuration of a TruckRoll env; its fields are the env's keyword
    arguments (the env docstring's Arguments table), each checked for type and physical range."""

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
    vary_manoeuvres: bool = True
    reward: str = "quadratic"
    steering_history: float = 0.0
    valve_flow: str = "linear"
    valve_substeps: int | None = None

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        try:
            put("dt", check_real("dt", self.dt, *DT_RANGE))
        except ValueError:
            raise ValueError(
                f"dt must be a positive number of seconds in [{DT_RANGE[0]:g}, {DT_RANGE[1]:g}], "
                f"got {self.dt!r}"
            ) from None
        if not isinstance(self.variant, str) or self.variant not in VARIANTS:
            check_variant(str(self.variant) if isinstance(self.variant, str) else repr(self.variant))
        for name, cls in (
            ("vehicle", VehicleParams),
            ("actuator", ActuatorParams),
            ("reward_weights", RewardWeights),
            ("randomization", RandomizationRanges),
        ):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}, got {getattr(self, name)!r}")
        if not is_statically_roll_stable(self.vehicle):
            raise ValueError(
                f"vehicle is statically roll-unstable (it would fall over at rest: m_s="
                f"{self.vehicle.m_s:g} kg, h={self.vehicle.h:g} m, k_f={self.vehicle.k_f:g}, "
                f"k_r={self.vehicle.k_r:g} N m/rad); see truckroll_env.model.is_statically_roll_stable"
            )
        _check_choice("action_mode", self.action_mode, ACTION_MODES)
        _check_choice("observation", self.observation, OBSERVATION_MODES)
        _check_choice("reward", self.reward, REWARD_MODES)
        try:
            put("sensor_noise", check_real("sensor_noise", self.sensor_noise, 0.0, MAX_SENSOR_NOISE))
        except ValueError:
            raise ValueError(
                f"sensor_noise must be finite and >= 0 (at most {MAX_SENSOR_NOISE:g}, scaled "
                f"units), got {self.sensor_noise!r}"
            ) from None
        m = self.manoeuvres
        if isinstance(m, (str, bytes)) or not isinstance(m, Sequence) or not m:
            raise ValueError(f"manoeuvres must be a non-empty sequence of names, got {m!r}")
        put("manoeuvres", tuple(check_manoeuvre(name) for name in m))
        put("speed_range_kmh", check_pair("speed_range_kmh", self.speed_range_kmh,
                                          *SPEED_LIMITS_KMH))  # fmt: skip
        put("target_peak_load_transfer", check_pair(
            "target_peak_load_transfer", self.target_peak_load_transfer, 0.0, MAX_TARGET_PEAK_R,
            low_open=True))  # fmt: skip
        put("randomize", check_flag("randomize", self.randomize))
        put("vary_manoeuvres", check_flag("vary_manoeuvres", self.vary_manoeuvres))
        put("terminate_on_travel_limit",
            check_flag("terminate_on_travel_limit", self.terminate_on_travel_limit))  # fmt: skip
        if self.randomize and not is_statically_roll_stable(
            self.randomization.worst_vehicle(self.vehicle)
        ):
            raise ValueError(
                f"randomization can draw a statically roll-unstable truck (payload x"
                f"{self.randomization.payload[1]:g} at CG height x"
                f"{self.randomization.cg_height[1]:g} falls over at rest); narrow "
                f"RandomizationRanges {self.randomization}"
            )
        for name in ("steering_preview", "steering_history"):
            put(name, _check_sampled_seconds(name, getattr(self, name)))
        put("valve_flow", check_valve_flow(self.valve_flow))
        substeps = self.valve_substeps
        if substeps is None:
            put("valve_substeps", SUBSTEPS[self.valve_flow])
        elif (isinstance(substeps, bool) or not isinstance(substeps, numbers.Integral)
              or not 1 <= substeps <= MAX_VALVE_SUBSTEPS):  # fmt: skip
            raise ValueError(f"valve_substeps must be None (the flow law's default) or an "
                             f"integer in [1, {MAX_VALVE_SUBSTEPS}], got {substeps!r}")  # fmt: skip
        else:
            put("valve_substeps", int(substeps))

    @property
    def episode_steps(self) -> int:
        """Steps of an episode: :data:`EPISODE_SECONDS` at this ``dt``."""
        return episode_steps(self.dt)

    @property
    def preview_stride(self) -> int:
        """Steps between two preview samples (``PREVIEW_INTERVAL`` rounded to whole steps)."""
        return max(1, round(PREVIEW_INTERVAL / self.dt))

    @property
    def n_preview(self) -> int:
        """Number of future steering samples in the observation."""
        return int(round(self.steering_preview / (self.preview_stride * self.dt)))

    @property
    def n_history(self) -> int:
        """Number of past steering samples in the observation."""
        return int(round(self.steering_history / (self.preview_stride * self.dt)))

    @property
    def n_actions(self) -> int:
        return 4 if self.action_mode == "independent" else 2


def config_from_kwargs(**kwargs: Any) -> EnvConfig:
    """Build an :class:`EnvConfig` from env keyword arguments (None means the default)."""
    names = {f.name for f in dataclasses.fields(EnvConfig)}
    unknown = sorted(set(kwargs) - names)
    if unknown:
        raise ValueError(
            f"unknown TruckRoll argument {', '.join(unknown)}; valid: {', '.join(sorted(names))}"
        )
    for key in ("vehicle", "actuator", "reward_weights", "randomization"):
        if key in kwargs and kwargs[key] is None:
            del kwargs[key]
    return EnvConfig(**kwargs)


# ---- plants ------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Plant:
    """The discrete plant of one (speed, parameters, variant, dt), built once and cached.

    ``x_{k+1} = Ad x_k + Bd1 delta_k + Bd2 i_k``; the outputs :data:`PLANT_OUTPUTS` are
    ``C x + D1 delta + D2 i``. ``key`` is the argument tuple of :func:`build_plant`.
    """

    model: TruckModel
    dt: float
    Ad: np.ndarray
    Bd1: np.ndarray  # (n,)
    Bd2: np.ndarray  # (n, 4)
    C: np.ndarray  # (len(PLANT_OUTPUTS), n)
    D1: np.ndarray  # (len(PLANT_OUTPUTS),)
    D2: np.ndarray  # (len(PLANT_OUTPUTS), 4)
    key: tuple[Any, ...] = ()
    #: per-layout step matrices of the simulator core (bounded: one per layout in use)
    step_cache: dict[Any, Any] = dataclasses.field(default_factory=dict, repr=False)

    @property
    def steps(self) -> int:
        """Steps in an episode, plus one: the horizon of the precomputed steering."""
        return episode_steps(self.dt) + 1

    @functools.cached_property
    def load_transfer_impulse(self) -> np.ndarray:
        """``(steps, 2)``: ``R_f, R_r`` at step k after a unit steering pulse held over step 0."""
        # R_{k+1} = C_R Ad^k Bd1: the Krylov columns Ad^k Bd1 by doubling, ~log2(steps) products
        columns = self.Bd1[:, None]
        power = self.Ad
        while columns.shape[1] < self.steps - 1:
            columns = np.hstack([columns, power @ columns])
            power = power @ power
        impulse = np.zeros((self.steps, 2))
        impulse[1:] = (self.C[:2] @ columns[:, : self.steps - 1]).T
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


PLANT_CACHE_SIZE = 256  # distinct plants kept (81 speeds of the default range fit many times)


@functools.lru_cache(maxsize=PLANT_CACHE_SIZE)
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
    key = (speed, vehicle, actuator, variant, dt)
    return Plant(model, dt, Ad, Bd1[:, 0].copy(), Bd2, C, D1[:, 0].copy(), D2, key)


# ---- episodes ----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Episode:
    """What one episode is: the plant, the manoeuvre, and its steering sampled at the steps.

    ``steering[k]`` is the angle at ``t = k dt`` (held over step k), ``steering_rate[k]`` its rate;
    both reach past the episode by the preview. ``target_peak_load_transfer`` is the zero-current
    peak the amplitude was calibrated to, if it was drawn or given.
    """

    plant: Plant
    manoeuvre: Manoeuvre
    steering: np.ndarray  # rad, at t = k dt
    steering_rate: np.ndarray  # rad/s, at t = k dt
    target_peak_load_transfer: float | None

    @property
    def speed(self) -> float:
        return self.manoeuvre.speed


OPTION_KEYS = (
    "manoeuvre", "speed_kmh", "amplitude_deg", "target_peak_load_transfer", "onset_s", "direction",
    "shape",
)  # fmt: skip
_OPTION_KEYS = OPTION_KEYS  # the name earlier versions used


def check_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """Validate reset options (names and values); return them as a dict."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(f"reset options must be a dict, got {options!r}")
    options = dict(options)
    unknown = sorted(set(options) - set(OPTION_KEYS), key=str)
    if unknown:
        raise ValueError(
            f"unknown reset option {', '.join(map(repr, unknown))}; valid options: "
            f"{', '.join(OPTION_KEYS)}"
        )
    if "manoeuvre" in options:
        check_manoeuvre(options["manoeuvre"])
    if "speed_kmh" in options:
        low, high = SPEED_LIMITS_KMH
        if not (is_real(options["speed_kmh"]) and low <= float(options["speed_kmh"]) <= high):
            raise ValueError(
                f"option speed_kmh must be a number of at least {low:g} and at most {high:g} "
                f"km/h, got {options['speed_kmh']!r}"
            )
    if "amplitude_deg" in options:
        _positive_option("amplitude_deg", options["amplitude_deg"], MAX_AMPLITUDE_DEG, "deg")
    if "target_peak_load_transfer" in options:
        _positive_option("target_peak_load_transfer", options["target_peak_load_transfer"],
                         MAX_TARGET_PEAK_R, "")  # fmt: skip
    if "onset_s" in options:
        options["onset_s"] = check_real("option onset_s", options["onset_s"], 0.0, MAX_ONSET)
    if "direction" in options:
        d = options["direction"]
        if not (is_real(d) and float(d) in DIRECTIONS):
            raise ValueError(f"option direction must be +1 or -1 (the first turn), got {d!r}")
        options["direction"] = int(d)
    if "shape" in options:
        shape = options["shape"]
        name = options.get("manoeuvre")
        if name is None:
            raise ValueError("option shape needs the option manoeuvre (the shape is its family's)")
        cls = SHAPES[name]
        if isinstance(shape, Mapping):
            try:
                shape = cls(**shape)
            except TypeError as exc:
                raise ValueError(f"option shape for {name}: {exc}") from None
        if not isinstance(shape, cls):
            raise ValueError(
                f"option shape must be a {cls.__name__} or a mapping of its fields, got {shape!r}"
            )
        options["shape"] = shape
    if "amplitude_deg" in options and "target_peak_load_transfer" in options:
        raise ValueError(
            "options amplitude_deg and target_peak_load_transfer both set the amplitude; give one"
        )
    return options


def _positive_option(name: str, value: Any, high: float, unit: str) -> float:
    if not (is_real(value) and 0 < float(value) <= high):
        raise ValueError(
            f"option {name} must be a positive number of at most {high:g}"
            f"{' ' + unit if unit else ''}, got {value!r}"
        )
    return float(value)


def draw_episode(config: EnvConfig, rng: np.random.Generator, options: Mapping | None) -> Episode:
    """Draw an episode from ``rng``, with any of :data:`OPTION_KEYS` fixed by ``options``.

    In this order: the manoeuvre, the speed, the vehicle (``randomize``), then the manoeuvre's
    onset (rounded to the control grid), direction and shape (``vary_manoeuvres``; every draw is
    made even when an option fixes it, so that fixing one leaves the others as they were for the
    same seed), then the target.
    The amplitude, unless given, is set so that the zero-current truck on the linear model (the
    relief limit aside) reaches a peak ``max |R|`` drawn uniformly from the target range. The
    model is symmetric and time-invariant, so the calibration runs on the profile at the nominal
    onset and direction (the same peak, tested) and is cached per plant and shape. It is always
    calibrated on the consistent variant (the published one is unstable at zero current), so both
    variants drive the same manoeuvres.
    """
    options = check_options(options)
    name, speed = draw_name_and_speed(config, rng, options)
    vehicle = _draw_vehicle(config, rng) if config.randomize else config.vehicle
    plant = build_plant(speed, vehicle, config.actuator, config.variant, config.dt)
    unit = draw_unit_manoeuvre(config, name, speed, rng, options)
    # the episode's steering reaches past the horizon by the preview
    t_all = np.arange(plant.steps + config.n_preview * config.preview_stride) * config.dt
    amplitude, target = draw_target(config, rng, options)
    if amplitude is None:
        calibration = (
            plant
            if config.variant == "consistent"
            else build_plant(speed, vehicle, config.actuator, "consistent", config.dt)
        )
        amplitude = target / unit_peak_load_transfer(calibration, unit)
    manoeuvre = dataclasses.replace(unit, amplitude=float(amplitude))
    return Episode(
        plant, manoeuvre, manoeuvre.steering(t_all), manoeuvre.steering_rate(t_all), target
    )


# the draws of an episode's manoeuvre, shared by every TruckRoll env (the tandem truck's draws
# them in the same order from the same generator): each reads ``manoeuvres``,
# ``speed_range_kmh``, ``vary_manoeuvres``, ``dt`` and ``target_peak_load_transfer`` of a config


def draw_name_and_speed(config: Any, rng: np.random.Generator,
                        options: Mapping[str, Any]) -> tuple[str, float]:  # fmt: skip
    """The manoeuvre's name (uniform among ``config.manoeuvres``) and the speed (m/s, uniform on
    the :data:`SPEED_GRID_KMH` grid of ``config.speed_range_kmh``), unless ``options`` (checked)
    fix them."""
    if "manoeuvre" in options:
        name = options["manoeuvre"]
    else:
        name = config.manoeuvres[int(rng.integers(len(config.manoeuvres)))]
    if "speed_kmh" in options:
        speed = float(options["speed_kmh"]) * KMH
    else:
        low, high = config.speed_range_kmh
        speed_kmh = low + SPEED_GRID_KMH * int(rng.integers(int((high - low) / SPEED_GRID_KMH) + 1))
        speed = speed_kmh * KMH
    return name, speed


def draw_unit_manoeuvre(config: Any, name: str, speed: float, rng: np.random.Generator,
                        options: Mapping[str, Any]) -> Manoeuvre:  # fmt: skip
    """The manoeuvre at unit amplitude: its onset (on the control grid), direction and shape
    drawn (``vary_manoeuvres``; every draw made even where an option fixes it, so that fixing one
    leaves the others as they were for the same seed), or the nominal ones."""
    fixed = {"onset": options.get("onset_s"), "direction": options.get("direction"),
             "shape": options.get("shape")}  # fmt: skip
    if config.vary_manoeuvres:
        unit = draw_manoeuvre(name, 1.0, speed, rng, **fixed)
        if fixed["onset"] is None:  # on the control grid: an exact shift of the sampled steering
            unit = dataclasses.replace(unit, onset=round(unit.onset / config.dt) * config.dt)
    else:
        unit = make_manoeuvre(
            name, 1.0, speed, rng if name == "random" else None,
            onset=ONSET if fixed["onset"] is None else fixed["onset"],
            direction=1 if fixed["direction"] is None else fixed["direction"],
            shape=fixed["shape"],
        )  # fmt: skip
    return unit


def draw_target(config: Any, rng: np.random.Generator,
                options: Mapping[str, Any]) -> tuple[float | None, float | None]:  # fmt: skip
    """``(amplitude (rad), None)`` if ``options`` give ``amplitude_deg``, else ``(None, target)``:
    the zero-current peak load transfer the amplitude is to be calibrated to (given, or drawn
    uniformly from ``config.target_peak_load_transfer``)."""
    if "amplitude_deg" in options:
        return float(options["amplitude_deg"]) * DEG, None
    if "target_peak_load_transfer" in options:
        return None, float(options["target_peak_load_transfer"])
    return None, float(rng.uniform(*config.target_peak_load_transfer))


UNIT_PEAK_CACHE_SIZE = 1024
_unit_peaks: OrderedDict[tuple[Any, ...], float] = OrderedDict()


def unit_peak_load_transfer(plant: Plant, manoeuvre: Manoeuvre) -> float:
    """Zero-current peak ``max|R|`` of ``manoeuvre`` at unit amplitude on ``plant``.

    Computed at the nominal onset and direction (the plant is symmetric and time-invariant, and
    every manoeuvre completes inside the horizon, so the peak is the same) and cached in a bounded
    LRU by the plant's key and the shape (never the plant itself, so the cache keeps no plant
    alive). The random profile's terms are drawn per episode: it is computed each time.
    """
    canonical = dataclasses.replace(manoeuvre, amplitude=1.0, onset=ONSET, direction=1)
    t = np.arange(plant.steps) * plant.dt
    if manoeuvre.name == "random":
        return plant.peak_load_transfer(canonical.steering(t))
    key = (plant.key, manoeuvre.name, manoeuvre.shape)
    if key in _unit_peaks:
        _unit_peaks.move_to_end(key)
        return _unit_peaks[key]
    peak = plant.peak_load_transfer(canonical.steering(t))
    _unit_peaks[key] = peak
    if len(_unit_peaks) > UNIT_PEAK_CACHE_SIZE:
        _unit_peaks.popitem(last=False)
    return peak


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
    if not is_statically_roll_stable(vehicle):  # unreachable: EnvConfig checks the worst corner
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


def steering_sequence(episode: Episode, steps: int) -> np.ndarray:
    """The steering angle (rad) held over each of ``steps`` steps, exactly as the env uses it."""
    if steps <= episode.steering.size:
        return episode.steering[:steps].copy()
    t = np.arange(steps) * episode.plant.dt
    return np.asarray(episode.manoeuvre.steering(t), dtype=float)


# ---- observations ------------------------------------------------------------------------------


def state_scales(config: EnvConfig) -> dict[str, float]:
    """The scale (SI) of every state by name: what the ``"state"`` observation divides it by.

    The axle rolls are scaled by the nominal roll at lift-off, so that their observations read
    ``R_f, R_r``; pressures by ``P_s``; spool travels by ``K_v i_max``.
    """
    veh, act = config.vehicle, config.actuator
    lift_f, lift_r = veh.liftoff_axle_roll
    scales = {
        "beta": SCALE_BETA, "psi_dot": SCALE_YAW_RATE, "phi": SCALE_ROLL,
        "phi_dot": SCALE_ROLL_RATE, "phi_uf": lift_f, "phi_ur": lift_r,
    }  # fmt: skip
    for name in STATE_NAMES[6:]:
        scales[name] = act.P_s if name.startswith("dP") else act.K_v * act.i_max
    for axle in "fr":  # the antisymmetric model's states share their actuators' scales
        scales[f"dP_{axle}"], scales[f"Xv_{axle}"] = act.P_s, act.K_v * act.i_max
    return scales


def observation_scales(config: EnvConfig) -> np.ndarray:
    """Divisors that bring each observation to order one (SI units), for the configured mode."""
    veh, act = config.vehicle, config.actuator
    if config.observation == "state":
        by_state = state_scales(config)
        scales = [by_state[name] for name in STATE_NAMES] + [
            SCALE_STEERING, SCALE_STEERING_RATE, SCALE_SPEED
        ]
    else:
        scales = (
            [veh.g, SCALE_YAW_RATE, SCALE_ROLL_RATE, veh.susp_roll_max, veh.susp_roll_max]
            + [act.P_s] * 4
            + [SCALE_STEERING, SCALE_SPEED]
        )
    peak = [1.0] if config.reward == "peak" else []  # the running peak |R| is already of order 1
    steering = [SCALE_STEERING] * (config.n_preview + config.n_history)
    return np.array(scales + steering + peak)


def observation_names(config: EnvConfig) -> tuple[str, ...]:
    """The names of the observation's entries: the state or sensor entries, then the preview
    samples, the past samples and the running peak, as configured."""
    base = STATE_OBS_NAMES if config.observation == "state" else SENSOR_OBS_NAMES
    interval = config.preview_stride * config.dt
    preview = tuple(f"delta_f_in_{j * interval:.2f}s" for j in range(1, config.n_preview + 1))
    history = tuple(f"delta_f_{j * interval:.2f}s_ago" for j in range(1, config.n_history + 1))
    peak = ("peak_R_so_far",) if config.reward == "peak" else ()
    return base + preview + history + peak


__all__ = [
    "EnvConfig",
    "Episode",
    "Plant",
    "RandomizationRanges",
    "build_plant",
    "draw_episode",
    "observation_names",
    "observation_scales",
    "state_scales",
    "MIN_SPEED",
]
