"""The configuration, plants and episodes of TruckRollTandem-v0 (numpy and scipy only, no Gymnasium).

What the tandem env adds to the simulator core, as :mod:`truckroll_env.simulation` does for the
two-axle truck: the validated configuration :class:`TandemConfig` (its fields are the env's
keyword arguments), the step's model of the tandem truck (:class:`TandemStepModel`: the
:class:`~truckroll_env.tandem.plant.TandemPlant` with the ISO 2631-1 weighting filters of the
driver's seat appended to its state, and the road under its six wheel paths), its plant descriptor
(:func:`tandem_layout`, a :class:`~truckroll_env.layout.StepLayout`), the cached plants
(:func:`build_tandem_plant`), the drawing of an episode (:func:`draw_tandem_episode`: the
manoeuvre as ``TruckRoll-v0`` draws it, the road) and the observation layout. The stepping is
:class:`truckroll_env.tandem.core.TandemBatch`.
"""

from __future__ import annotations

import dataclasses
import functools
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from truckroll_env import simulation as sim
from truckroll_env.hydraulics import EVENT_LEVELS, SUBSTEPS
from truckroll_env.layout import StepLayout, entries_within
from truckroll_env.manoeuvres import DEFAULT_DT, EPISODE_SECONDS, MANOEUVRES, Manoeuvre
from truckroll_env.params import ActuatorParams
from truckroll_env.ride import road as iso8608
from truckroll_env.ride.model import DOFS, WHEEL_PATHS
from truckroll_env.ride.params import AXLES, TandemTruckParams
from truckroll_env.tandem.comfort import AXES, WeightingFilters, augment
from truckroll_env.tandem.discrete import DEFAULT_LEAD_SECONDS, DEFAULT_SUBSTEPS, DiscreteTandem
from truckroll_env.tandem.plant import (
    ACTUATORS,
    AXLE_EXPANSION,
    DISTURBANCE_NAMES,
    ROAD_NAMES,
    ROAD_RATE_NAMES,
    TandemPlant,
)
from truckroll_env.tandem.reward import TandemRewardWeights, check_weights
from truckroll_env.tandem.road import DEFAULT_CLASSES, RoadTable, class_range
from truckroll_env.tandem.sizing import size_actuators
from truckroll_env.units import KMH

#: the comfort axes of the env (ISO 2631-1 at the seat): lateral, vertical, roll
COMFORT_AXES: tuple[str, ...] = ("y", "z", "roll")
#: road knots per control step less one (the road linear between knots; measured, docs/tandem.md)
ROAD_SEGMENTS = DEFAULT_SUBSTEPS
MAX_LEAD_SECONDS = 60.0
MAX_VALVE_SUBSTEPS = sim.MAX_VALVE_SUBSTEPS
ACTION_MODES = sim.ACTION_MODES
PLANT_CACHE_SIZE = 96  # distinct speeds kept (81 on the default range's 0.5 km/h grid)

_ROAD = [DISTURBANCE_NAMES.index(n) for n in ROAD_NAMES]
_RATE = [DISTURBANCE_NAMES.index(n) for n in ROAD_RATE_NAMES]
_DELTA = DISTURBANCE_NAMES.index("delta_f")
_N_DOF = len(DOFS)

#: the lateral coordinates of the axles relative to the body (drift-free), and the body's lateral
#: velocity in its own axes: the observation's stand-ins for ``y_s``, ``psi`` and the axles'
#: absolute lateral positions, which drift without bound (no stiffness to the ground)
RELATIVE_OUTPUTS: tuple[str, ...] = (
    *(f"y_{i}_rel" for i in AXLES), "v_lat", *(f"y_{i}_rel_dot" for i in AXLES),
)  # fmt: skip
WEIGHTED_OUTPUTS: tuple[str, ...] = tuple(f"aw_{a}" for a in COMFORT_AXES)
SEAT_OUTPUTS: tuple[str, ...] = tuple(AXES[a].output for a in COMFORT_AXES)
TRAVEL_OUTPUTS: tuple[str, ...] = tuple(f"travel_{p}" for p in WHEEL_PATHS)
LOAD_TRANSFERS: tuple[str, ...] = tuple(f"R_{i}" for i in AXLES)


def env_outputs(actuated: bool) -> tuple[str, ...]:
    """The rows of a tandem step product after the state: the load transfers, the travels, the
    suspension rolls, body roll and lateral acceleration, the seat's raw and weighted
    accelerations, the drift-free lateral coordinates, and with actuators their forces and load
    flows (the flows last: the orifice law's columns)."""
    base = (*LOAD_TRANSFERS, *TRAVEL_OUTPUTS, *(f"susp_roll_{i}" for i in AXLES), "phi", "a_y",
            *SEAT_OUTPUTS, *WEIGHTED_OUTPUTS, *RELATIVE_OUTPUTS)  # fmt: skip
    if not actuated:
        return base
    return (*base, *(f"F_{j}" for j in ACTUATORS), *(f"QL_{j}" for j in ACTUATORS))


# ---- the step's model ---------------------------------------------------------------------------


class TandemStepModel:
    """The tandem truck as the one step reads a plant (:mod:`truckroll_env.dynamics`): the
    continuous plant with the seat's ISO 2631-1 weighting filters appended to its state
    (:func:`~truckroll_env.tandem.comfort.augment`), its steering, currents and road as separate
    input blocks, its outputs by name.

    ``x' = A x + B1 delta + B2 i + B_road w + B_rate w' (+ offset in a contact mode)``; outputs
    ``C x + D1 delta + D2 i + D_w w + D_wdot w' (+ output_offset)``.

    :param plant: the plant (any contact mode; with or without actuators).
    :param filters: the weighting filters of :data:`COMFORT_AXES`.
    """

    def __init__(self, plant: TandemPlant, filters: WeightingFilters) -> None:
        self.plant, self.filters = plant, filters
        A, B1, B2, offset = augment(plant, filters)
        self.A = A
        self.B1 = B1[:, [_DELTA]]
        self.B2 = B2
        self.B_road = B1[:, _ROAD]
        self.B_rate = B1[:, _RATE]
        self.offset = offset
        self.speed = plant.speed
        self.n_plant = plant.n_states
        self.state_names: tuple[str, ...] = (*plant.state_names, *filters.state_names)
        self._relative = self._relative_rows()

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B2.shape[1]

    def _relative_rows(self) -> dict[str, NDArray[np.float64]]:
        """Rows (on the plant's state) of :data:`RELATIVE_OUTPUTS`: ``y_i - y_s - l_i psi``
        (``l_i`` the axle's lever of the rigid yaw), ``y_s' - U psi`` and the rates of the first."""
        ride, n = self.plant.ride, self.n_plant
        e_rot = ride.rigid_motion((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
        idx = {name: k for k, name in enumerate(self.plant.state_names)}
        rows = {}
        for i in AXLES:
            for suffix, offset in (("", 0), ("_dot", _N_DOF)):
                r = np.zeros(n)
                r[offset + DOFS.index(f"y_{i}")] += 1.0
                r[offset + DOFS.index("y_s")] -= 1.0
                r[offset + DOFS.index("psi")] -= e_rot[DOFS.index(f"y_{i}")]
                rows[f"y_{i}_rel{suffix}"] = r
        r = np.zeros(n)
        r[idx["y_s_dot"]], r[idx["psi"]] = 1.0, -self.speed
        rows["v_lat"] = r
        return rows

    def state_map(self, names: Sequence[str]) -> NDArray[np.float64]:
        """``(len(names), n_plant)``: the named coordinates (plant states or
        :data:`RELATIVE_OUTPUTS`) as rows on the plant's state (the filters' excluded)."""
        T = np.zeros((len(names), self.n_plant))
        for k, name in enumerate(names):
            if name in self._relative:
                T[k] = self._relative[name]
            elif name in self.plant.state_names:
                T[k, self.plant.state_names.index(name)] = 1.0
            else:
                raise ValueError(f"unknown coordinate {name!r}")
        return T

    def _split(self, names: Sequence[str]) -> tuple[list[int], list[int], list[int]]:
        filt = self.filters.output_names
        kinds: tuple[list[int], list[int], list[int]] = ([], [], [])
        for k, name in enumerate(names):
            kinds[1 if name in filt else 2 if name in self._relative else 0].append(k)
        return kinds

    def output_matrix(self, names: Sequence[str]) -> tuple[NDArray, NDArray, NDArray]:
        """``(C, D1, D2)`` of the named outputs: on the state, the steering ``(m, 1)`` and the
        currents. Names: the plant's (:meth:`TandemPlant.output_matrix`), ``aw_<axis>`` (the
        weighted seat accelerations) and :data:`RELATIVE_OUTPUTS`."""
        names = [names] if isinstance(names, str) else list(names)
        m = len(names)
        C, D1, D2 = np.zeros((m, self.n_states)), np.zeros((m, 1)), np.zeros((m, self.n_inputs))
        plain, weighted, relative = self._split(names)
        if plain:
            Cp, D1p, D2p = self.plant.output_matrix([names[k] for k in plain])
            C[plain, : self.n_plant] = Cp
            D1[plain, 0] = D1p[:, _DELTA]
            D2[plain] = D2p
        for k in weighted:
            C[k, self.n_plant :] = self.filters.C[self.filters.output_names.index(names[k])]
        for k in relative:
            C[k, : self.n_plant] = self._relative[names[k]]
        return C, D1, D2

    def output_road(self, names: Sequence[str]) -> tuple[NDArray, NDArray]:
        """``(D_w, D_wdot)``: the named outputs' rows on the road elevations and their rates."""
        names = list(names)
        D_w, D_wdot = np.zeros((len(names), len(ROAD_NAMES))), np.zeros((len(names), len(_RATE)))
        plain, _, _ = self._split(names)
        if plain:
            _, D1p, _ = self.plant.output_matrix([names[k] for k in plain])
            D_w[plain], D_wdot[plain] = D1p[:, _ROAD], D1p[:, _RATE]
        return D_w, D_wdot

    def output_offset(self, names: Sequence[str], offset: NDArray | None = None) -> NDArray:
        """The named outputs' constant in this plant's contact mode (the stop's preload in the
        accelerations; the weighted ones are filter states, without one)."""
        names = list(names)
        d = np.zeros(len(names))
        plain, _, _ = self._split(names)
        if plain:
            d[plain] = self.plant.output_offset([names[k] for k in plain])
        return d

    def static_state(self, road: NDArray[np.float64]) -> NDArray[np.float64]:
        """The state at rest on a constant road (m, one elevation per wheel path), zero current
        and steering: the plant's exact steady state (:meth:`TandemPlant.steady_state`), the
        filters' states where the seat's constant signals leave them."""
        d = np.zeros(len(DISTURBANCE_NAMES))
        d[_ROAD] = road
        x = self.plant.steady_state(d).x
        Cs, D1s, _ = self.plant.output_matrix(self.filters.inputs)
        seat = Cs @ x + D1s @ d + self.plant.output_offset(self.filters.inputs)
        x_f = -np.linalg.solve(self.filters.A, self.filters.B @ seat)
        return np.concatenate([x, x_f])

    def bump_stop_contact(self, *contact: int) -> tuple[TandemStepModel, NDArray[np.float64]]:
        """The model with springs pressed into their stops (one of -1, 0, +1 per wheel path,
        :meth:`TandemPlant.bump_stop_contact`) and its state-derivative offset (filters' rows
        included)."""
        plant, _ = self.plant.bump_stop_contact(contact)
        if plant is self.plant:
            return self, np.zeros(self.n_states)
        model = TandemStepModel(plant, self.filters)
        return model, model.offset.copy()

    def hydraulic_system(self, held: Sequence[int],
                         offset: NDArray | None) -> tuple[NDArray, NDArray]:  # fmt: skip
        """The relief sub-step's system (:mod:`truckroll_env.layout`): ``[x, w]' = A [x, w]
        + B v``, ``v = [delta, i (6), q (6), 1, w' (6)]``, the road elevations ``w`` extended to
        the state (``w' = v``'s last six), some relief valves open (``held``: their pressures
        stay), an extra inflow ``q`` (m^3/s) into each actuator
        (:meth:`TandemPlant.hydraulic_system`), the filters driven by the seat outputs."""
        n_p, n = self.n_plant, self.n_states
        off = None if offset is None else np.asarray(offset, float)
        A_h, B_h = self.plant.hydraulic_system(held, None if off is None else off[:n_p])
        Cs, D1s, D2s = self.plant.output_matrix(self.filters.inputs)
        Bf = self.filters.B
        n_d, n_i = len(DISTURBANCE_NAMES), self.n_inputs
        A = np.zeros((n, n))
        A[:n_p, :n_p] = A_h
        A[n_p:, :n_p] = Bf @ Cs
        A[n_p:, n_p:] = self.filters.A
        B = np.zeros((n, B_h.shape[1]))
        B[:n_p] = B_h
        B[n_p:, :n_d] = Bf @ D1s
        B[n_p:, n_d : n_d + n_i] = Bf @ D2s
        B[n_p:, -1] = 0.0 if off is None else off[n_p:]
        # columns of B: d (delta, w, w'), i, q, 1; the sub-step takes [x, w] and [delta, i, q, 1, w']
        P = len(_ROAD)
        cols_v = [_DELTA, *range(n_d, B.shape[1])]
        A_sub = np.zeros((n + P, n + P))
        A_sub[:n, :n], A_sub[:n, n:] = A, B[:, _ROAD]
        B_sub = np.zeros((n + P, len(cols_v) + P))
        B_sub[:n, : len(cols_v)] = B[:, cols_v]
        B_sub[:n, len(cols_v) :] = B[:, _RATE]
        B_sub[n:, len(cols_v) :] = np.eye(P)
        return A_sub, B_sub


# ---- configuration ------------------------------------------------------------------------------


def _check_substeps(value: Any) -> int:
    if value is None:
        return SUBSTEPS["linear"]
    if (isinstance(value, bool) or not isinstance(value, numbers.Integral)
            or not ROAD_SEGMENTS <= value <= MAX_VALVE_SUBSTEPS or value % ROAD_SEGMENTS):  # fmt: skip
        raise ValueError(f"valve_substeps must be None (4) or a multiple of {ROAD_SEGMENTS} (the "
                         f"road's segments per step) in [{ROAD_SEGMENTS}, {MAX_VALVE_SUBSTEPS}], "
                         f"got {value!r}")  # fmt: skip
    return int(value)


def _check_actuators(value: Any, truck: TandemTruckParams) -> tuple[ActuatorParams, ...]:
    if value is None:
        return tuple(s.params for s in size_actuators(truck))
    if (isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 3
            or not all(isinstance(a, ActuatorParams) for a in value)):  # fmt: skip
        raise ValueError(f"actuators must be None (sized for the truck) or three ActuatorParams "
                         f"(front, rear 1, rear 2), got {value!r}")  # fmt: skip
    values = tuple(value)
    for name in ("P_s", "i_max"):
        if len({getattr(a, name) for a in values}) != 1:
            raise ValueError(f"actuators must share {name} (one relief setting, one current "
                             f"range), got {[getattr(a, name) for a in values]}")  # fmt: skip
    return values


@dataclass(frozen=True)
class TandemConfig:
    """The validated configuration of ``TruckRollTandem-v0``; its fields are the env's keyword
    arguments (the env docstring's Arguments table), each checked for type and physical range."""

    dt: float = DEFAULT_DT
    truck: TandemTruckParams = dataclasses.field(default_factory=TandemTruckParams)
    actuators: tuple[ActuatorParams, ...] | None = None
    bars: bool = True
    actuated: bool = True
    reward_weights: TandemRewardWeights = dataclasses.field(default_factory=TandemRewardWeights)
    action_mode: str = "independent"
    manoeuvres: tuple[str, ...] = MANOEUVRES
    speed_range_kmh: tuple[float, float] = sim.SPEED_RANGE_KMH
    target_peak_load_transfer: tuple[float, float] = sim.TARGET_PEAK_R
    vary_manoeuvres: bool = True
    road_classes: tuple[str, str] = DEFAULT_CLASSES
    road_correlation: float = 0.0
    lead_in_s: float = DEFAULT_LEAD_SECONDS
    terminate_on_travel_limit: bool = False
    valve_substeps: int | None = None

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        try:
            put("dt", sim.check_real("dt", self.dt, *sim.DT_RANGE))
        except ValueError:
            raise ValueError(f"dt must be a positive number of seconds in [{sim.DT_RANGE[0]:g}, "
                             f"{sim.DT_RANGE[1]:g}], got {self.dt!r}") from None  # fmt: skip
        if not isinstance(self.truck, TandemTruckParams):
            raise ValueError(f"truck must be a TandemTruckParams, got {self.truck!r}")
        put("bars", sim.check_flag("bars", self.bars))
        put("actuated", sim.check_flag("actuated", self.actuated))
        put("actuators", _check_actuators(self.actuators, self.truck))
        check_weights(self.reward_weights)
        if not isinstance(self.action_mode, str) or self.action_mode not in ACTION_MODES:
            raise ValueError(f"unknown action_mode {self.action_mode!r}; valid: "
                             f"{', '.join(ACTION_MODES)}")  # fmt: skip
        m = self.manoeuvres
        if isinstance(m, (str, bytes)) or not isinstance(m, Sequence) or not m:
            raise ValueError(f"manoeuvres must be a non-empty sequence of names, got {m!r}")
        put("manoeuvres", tuple(sim.check_manoeuvre(name) for name in m))
        put("speed_range_kmh", sim.check_pair("speed_range_kmh", self.speed_range_kmh,
                                              *sim.SPEED_LIMITS_KMH))  # fmt: skip
        put("target_peak_load_transfer", sim.check_pair(
            "target_peak_load_transfer", self.target_peak_load_transfer, 0.0,
            sim.MAX_TARGET_PEAK_R, low_open=True))  # fmt: skip
        put("vary_manoeuvres", sim.check_flag("vary_manoeuvres", self.vary_manoeuvres))
        try:
            class_range(self.road_classes)
        except ValueError as exc:
            raise ValueError(f"road_classes: {exc}") from None
        put("road_classes", tuple(str(c).strip().upper() for c in self.road_classes))
        try:
            put("road_correlation", iso8608.check_correlation(self.road_correlation))
        except ValueError:
            raise ValueError(f"road_correlation must be a number in [0, 1] (the left-right "
                             f"coherence), got {self.road_correlation!r}") from None  # fmt: skip
        put("lead_in_s", sim.check_real("lead_in_s", self.lead_in_s, 0.0, MAX_LEAD_SECONDS))
        put("terminate_on_travel_limit",
            sim.check_flag("terminate_on_travel_limit", self.terminate_on_travel_limit))  # fmt: skip
        put("valve_substeps", _check_substeps(self.valve_substeps))

    @property
    def episode_steps(self) -> int:
        """Steps of an episode: :data:`~truckroll_env.manoeuvres.EPISODE_SECONDS` at ``dt``."""
        return sim.episode_steps(self.dt)

    @property
    def lead_steps(self) -> int:
        """Control steps of the lead-in (``lead_in_s`` rounded to whole steps)."""
        return int(round(self.lead_in_s / self.dt))

    @property
    def n_actions(self) -> int:
        return 6 if self.action_mode == "independent" else 3

    @property
    def i_max(self) -> float:
        assert self.actuators is not None
        return self.actuators[0].i_max

    @property
    def P_s(self) -> float:
        assert self.actuators is not None
        return self.actuators[0].P_s

    # the shared manoeuvre draws read these (truckroll_env.simulation.draw_unit_manoeuvre)
    n_preview = 0
    preview_stride = 1


def tandem_config_from_kwargs(**kwargs: Any) -> TandemConfig:
    """A :class:`TandemConfig` from env keyword arguments (None means the default for the
    parameter objects)."""
    names = {f.name for f in dataclasses.fields(TandemConfig)}
    unknown = sorted(set(kwargs) - names)
    if unknown:
        raise ValueError(f"unknown TruckRollTandem argument {', '.join(unknown)}; valid: "
                         f"{', '.join(sorted(names))}")  # fmt: skip
    for key in ("truck", "reward_weights"):
        if key in kwargs and kwargs[key] is None:
            del kwargs[key]
    weights = kwargs.get("reward_weights")
    if isinstance(weights, Mapping):  # the fields to change, as a yml or --env-kwargs writes them
        fields = {f.name for f in dataclasses.fields(TandemRewardWeights)}
        unknown = sorted(set(weights) - fields)
        if unknown:
            raise ValueError(f"unknown reward_weights field {', '.join(map(repr, unknown))}; "
                             f"valid: {', '.join(sorted(fields))}")  # fmt: skip
        kwargs["reward_weights"] = TandemRewardWeights(**dict(weights))
    return TandemConfig(**kwargs)


# ---- the plant descriptor -----------------------------------------------------------------------


def action_expansion(config: TandemConfig) -> NDArray[np.float64]:
    """``(n_act, n_actions)``: the valve currents (A) per unit of normalised action (six
    independent, or ``i_il = -i_i``, ``i_ir = +i_i`` per axle); no rows without actuators."""
    n = config.n_actions
    if not config.actuated:
        return np.zeros((0, n))
    return (np.eye(6) if n == 6 else AXLE_EXPANSION) * config.i_max


@functools.lru_cache(maxsize=32)
def _layout(config: TandemConfig) -> StepLayout:
    plant = build_tandem_plant(sum(config.speed_range_kmh) / 2 * KMH, config.truck,
                               config.actuators, config.bars, config.actuated, config.dt)  # fmt: skip
    model = plant.model
    outputs = env_outputs(config.actuated)
    n_out = len(outputs)
    flows = slice(n_out - 6, n_out) if config.actuated else slice(n_out, n_out)
    C, _, _ = model.output_matrix(TRAVEL_OUTPUTS)
    layout = StepLayout(
        "tandem", model.state_names, model.plant.pressure_index, model.plant.spool_index,
        outputs, flows, C, model.plant.travel_limits(), action_expansion(config), config.P_s,
        config.dt, config.valve_substeps, "linear", None, road_paths=len(WHEEL_PATHS),
        road_segments=ROAD_SEGMENTS,
        key=("tandem", config.n_actions, config.i_max, config.valve_substeps, config.actuated),
    )  # fmt: skip
    return layout.replace(max_entries=entries_within(layout, EVENT_LEVELS))


def tandem_layout(config: TandemConfig) -> StepLayout:
    """The tandem truck's :class:`~truckroll_env.layout.StepLayout` in ``config``: the plant's
    40 states (28 without actuators) and the 20 filter states, six actuators, the six springs'
    travels against their stops as the contact outputs, the road on six wheel paths with
    :data:`ROAD_SEGMENTS` segments per step, the product rows :func:`env_outputs`. Cached."""
    if not isinstance(config, TandemConfig):
        raise ValueError(f"config must be a TandemConfig, got {config!r}")
    return _layout(config)


# ---- plants -------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TandemEnvPlant:
    """The tandem truck at one speed as the core steps it, built once and cached.

    :param model: the step's model (:class:`TandemStepModel`).
    :param dt: the control period (s).
    :param discrete: the plant's own exact step (no filters), for the steering calibration.
    :param key: the argument tuple of :func:`build_tandem_plant` (with a ``"tandem"`` tag).
    """

    model: TandemStepModel
    dt: float
    discrete: DiscreteTandem
    key: tuple[Any, ...] = ()
    #: the step matrices of the simulator core, per layout and contact mode
    step_cache: dict[Any, Any] = dataclasses.field(default_factory=dict, repr=False)

    @property
    def speed(self) -> float:
        return self.model.speed

    @property
    def steps(self) -> int:
        """Steps in an episode, plus one: the horizon of the precomputed steering."""
        return sim.episode_steps(self.dt) + 1

    @functools.cached_property
    def load_transfer_impulse(self) -> NDArray[np.float64]:
        """``(steps, 3)``: ``R_1..R_3`` at step k after a unit steering pulse held over step 0,
        zero current, no road (the steering calibration's)."""
        d = self.discrete
        C = d.output_map(list(LOAD_TRANSFERS)).C
        columns = d.B_delta[:, None]
        power = d.Ad
        while columns.shape[1] < self.steps - 1:  # Krylov columns by doubling
            columns = np.hstack([columns, power @ columns])
            power = power @ power
        impulse = np.zeros((self.steps, len(LOAD_TRANSFERS)))
        impulse[1:] = (C @ columns[:, : self.steps - 1]).T
        return impulse

    def peak_load_transfer(self, steering: NDArray[np.float64]) -> float:
        """Peak ``max_i |R_i|`` at zero current on a flat road for a held steering sequence."""
        n = min(steering.size, self.steps)
        peak = 0.0
        for axle in range(len(LOAD_TRANSFERS)):
            response = np.convolve(self.load_transfer_impulse[:n, axle], steering[:n])[:n]
            peak = max(peak, float(np.abs(response).max()))
        return peak


@functools.lru_cache(maxsize=4)
def _filters() -> WeightingFilters:
    return WeightingFilters(COMFORT_AXES)


@functools.lru_cache(maxsize=PLANT_CACHE_SIZE)
def build_tandem_plant(speed: float, truck: TandemTruckParams,
                       actuators: tuple[ActuatorParams, ...] | None, bars: bool, actuated: bool,
                       dt: float) -> TandemEnvPlant:  # fmt: skip
    """The cached tandem plant at ``speed`` (m/s): the continuous plant (with the sized or given
    actuators, or none), its filters and its own exact step at ``dt``."""
    if actuated:
        plant = TandemPlant(speed, truck, actuators, bars=bars)
    else:
        plant = TandemPlant.passive(speed, truck, bars=bars)
    model = TandemStepModel(plant, _filters())
    key = ("tandem", speed, truck, actuators, bars, actuated, dt)
    return TandemEnvPlant(model, dt, DiscreteTandem(plant, dt), key)


# ---- episodes -----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TandemEpisode:
    """What one episode of the tandem env is: the plant, the manoeuvre and its steering sampled at
    the steps (reaching one step past the episode), the road, and the lead-in.

    :param plant: the plant at the episode's speed.
    :param manoeuvre: the steering manoeuvre.
    :param steering: ``steering[k]`` the angle at ``t = k dt`` (rad), held over step k.
    :param steering_rate: its rate (rad/s).
    :param target_peak_load_transfer: the zero-current peak the amplitude was calibrated to, if
        drawn or given.
    :param road: the road under the six wheel paths (periodic).
    :param lead_steps: control steps driven over the road's end before ``t = 0``, zero current,
        no steering (the truck starts settled on its road).
    """

    plant: TandemEnvPlant
    manoeuvre: Manoeuvre
    steering: NDArray[np.float64]
    steering_rate: NDArray[np.float64]
    target_peak_load_transfer: float | None
    road: RoadTable
    lead_steps: int

    @property
    def speed(self) -> float:
        return self.manoeuvre.speed


#: the reset options: the two-axle env's and the road's class
TANDEM_OPTION_KEYS: tuple[str, ...] = (*sim.OPTION_KEYS, "road_class")


def check_tandem_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """Validate reset options (:data:`TANDEM_OPTION_KEYS`); return them as a dict."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(f"reset options must be a dict, got {options!r}")
    options = dict(options)
    road_class = options.pop("road_class", None)
    unknown = sorted(set(options) - set(sim.OPTION_KEYS), key=str)
    if unknown:
        raise ValueError(f"unknown reset option {', '.join(map(repr, unknown))}; valid options: "
                         f"{', '.join(TANDEM_OPTION_KEYS)}")  # fmt: skip
    checked = sim.check_options(options)
    if road_class is not None:
        try:
            iso8608.class_gd0(road_class)
        except (ValueError, TypeError):
            raise ValueError(f"option road_class must be an ISO 8608 class A-H, got "
                             f"{road_class!r}") from None  # fmt: skip
        checked["road_class"] = road_class.strip().upper()
    return checked


def draw_tandem_episode(config: TandemConfig, rng: np.random.Generator,
                        options: Mapping[str, Any] | None) -> TandemEpisode:  # fmt: skip
    """Draw an episode from ``rng``, with any of :data:`TANDEM_OPTION_KEYS` fixed by ``options``.

    The manoeuvre exactly as ``TruckRoll-v0`` draws it (:func:`truckroll_env.simulation.draw_episode`:
    the manoeuvre, the speed, then its onset, direction and shape, then the target, from the same
    generator in the same order), its amplitude calibrated on this truck: the zero-current truck
    on a flat road reaches a peak ``max_i |R_i|`` of the target (:meth:`TandemEnvPlant.peak_load_transfer`,
    cached per plant and shape as the two-axle calibration). Then the road
    (:func:`~truckroll_env.tandem.road.draw_road`: its class uniform in ``road_classes``, unless
    the option ``road_class`` fixes it, the draw still made; then its phases), one episode long
    and periodic, the lead-in its end.
    """
    from truckroll_env.tandem.road import draw_road

    options = check_tandem_options(options)
    road_class = options.pop("road_class", None)
    name, speed = sim.draw_name_and_speed(config, rng, options)
    plant = build_tandem_plant(speed, config.truck, config.actuators, config.bars,
                               config.actuated, config.dt)  # fmt: skip
    unit = sim.draw_unit_manoeuvre(config, name, speed, rng, options)
    amplitude, target = sim.draw_target(config, rng, options)
    if amplitude is None:
        amplitude = target / sim.unit_peak_load_transfer(plant, unit)  # type: ignore[arg-type]
    manoeuvre = dataclasses.replace(unit, amplitude=float(amplitude))
    t_all = np.arange(plant.steps + 1) * config.dt
    road = draw_road(rng, speed, dt=config.dt, substeps=ROAD_SEGMENTS, period=EPISODE_SECONDS,
                     classes=config.road_classes, road_class=road_class,
                     correlation=config.road_correlation, truck=config.truck)  # fmt: skip
    return TandemEpisode(plant, manoeuvre, manoeuvre.steering(t_all),
                         manoeuvre.steering_rate(t_all), target, road, config.lead_steps)  # fmt: skip


# ---- observations -------------------------------------------------------------------------------

#: scales (SI) of the observation's entries by kind (assumed: typical magnitudes, so that each
#: entry is of order one; none reaches the +-10 clip before lift-off)
SCALE_BOUNCE = 0.05  # m: body and axle bounce (the stops' travel is 45-55 mm)
SCALE_PITCH = 0.02  # rad
SCALE_AXLE_ROLL = 0.02  # rad
SCALE_LATERAL = 0.01  # m: an axle's lateral position relative to the body
SCALE_BOUNCE_RATE = 0.5  # m/s
SCALE_AXLE_RATE = 1.0  # m/s or rad/s: axle bounce, roll and lateral rates
SCALE_LATERAL_VELOCITY = 1.0  # m/s: the body's lateral velocity in its own axes
SCALE_WEIGHTED = 1.0  # m/s^2 (rad/s^2 for roll): the weighted seat accelerations


def _state_scale(name: str, config: TandemConfig) -> float:
    if name.startswith("dP_"):
        return config.P_s
    if name.startswith("Xv_"):
        assert config.actuators is not None
        return config.actuators[0].K_v * config.i_max
    dof = name.removesuffix("_dot").removesuffix("_rel")
    rate = name.endswith("_dot")
    if dof in ("z_s",):
        return SCALE_BOUNCE_RATE if rate else SCALE_BOUNCE
    if dof == "theta":
        return sim.SCALE_ROLL_RATE if rate else SCALE_PITCH
    if dof == "phi":
        return sim.SCALE_ROLL_RATE if rate else sim.SCALE_ROLL
    if dof == "psi":
        return sim.SCALE_YAW_RATE
    if dof.startswith("z_"):
        return SCALE_AXLE_RATE if rate else SCALE_BOUNCE
    if dof.startswith("phi_"):
        return SCALE_AXLE_RATE if rate else SCALE_AXLE_ROLL
    if dof.startswith("y_"):
        return SCALE_AXLE_RATE if rate else SCALE_LATERAL
    if name == "v_lat":
        return SCALE_LATERAL_VELOCITY
    raise ValueError(f"no observation scale for {name!r}")


def observed_states(config: TandemConfig) -> tuple[str, ...]:
    """The state entries of the observation, in order: every state of the plant but the body's
    lateral position ``y_s`` and heading ``psi`` (and the axles' lateral positions and velocities,
    taken relative to the body, ``y_i_rel``, ``y_i_rel_dot``; the body's lateral velocity in its
    own axes ``v_lat`` for ``y_s_dot``): what does not drift."""
    names = []
    for d in DOFS:
        if d in ("y_s", "psi"):
            continue
        names.append(f"{d}_rel" if d.startswith("y_") else d)
    for d in DOFS:
        if d == "y_s":
            names.append("v_lat")
        elif d.startswith("y_"):
            names.append(f"{d}_rel_dot")
        else:
            names.append(f"{d}_dot")
    if config.actuated:
        names += [n for j in ACTUATORS for n in (f"dP_{j}", f"Xv_{j}")]
    return tuple(names)


def observation_names(config: TandemConfig) -> tuple[str, ...]:
    """The names of the observation's entries: :func:`observed_states`, the steering angle and
    rate seen next and the speed, then the weighted seat accelerations ``aw_y, aw_z, aw_roll``."""
    return (*observed_states(config), "delta_f", "delta_f_rate", "speed", *WEIGHTED_OUTPUTS)


def observation_scales(config: TandemConfig) -> NDArray[np.float64]:
    """The divisors (SI units) that bring each observation entry to order one."""
    scales = [_state_scale(n, config) for n in observed_states(config)]
    scales += [sim.SCALE_STEERING, sim.SCALE_STEERING_RATE, sim.SCALE_SPEED]
    scales += [SCALE_WEIGHTED] * len(WEIGHTED_OUTPUTS)
    return np.array(scales)


def observation_index(config: TandemConfig, layout: StepLayout) -> NDArray[np.intp]:
    """Where the observation's entries sit in ``[out[:, :n_out], delta_next, delta_rate_next,
    speed]`` (a step product's state and outputs, then ``z``'s steering and speed columns)."""
    source = (*layout.state_names, *layout.output_names, "delta_f", "delta_f_rate", "speed")
    return np.array([source.index(n) for n in observation_names(config)], dtype=np.intp)


__all__ = [
    "COMFORT_AXES",
    "ROAD_SEGMENTS",
    "TANDEM_OPTION_KEYS",
    "TandemConfig",
    "TandemEnvPlant",
    "TandemEpisode",
    "TandemStepModel",
    "build_tandem_plant",
    "check_tandem_options",
    "draw_tandem_episode",
    "env_outputs",
    "observation_index",
    "observation_names",
    "observation_scales",
    "tandem_config_from_kwargs",
    "tandem_layout",
]
