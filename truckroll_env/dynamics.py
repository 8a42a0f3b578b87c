"""The one step of a TruckRoll truck: the matrices of its modes, and the step over numpy or torch.

Every function here steps any plant a :class:`~truckroll_env.layout.StepLayout` describes (the
two-axle truck, :func:`two_axle_layout`, whose layout the module's constants spell out; the
tandem truck, :mod:`truckroll_env.tandem.simulation`): its states, where its actuators'
pressures and spools are, its contact outputs, the road columns of ``z``. A function given an
:class:`~truckroll_env.simulation.EnvConfig` takes the two-axle layout of that configuration.

A truck's row ``z`` (:data:`Z_LAYOUT` for the two-axle truck) holds its state, the steering it
sees next, its speed, the steering held over the step, a 1, the step's road knots (a plant with a
road) and its normalised action. Within a control step the truck is linear in each of its modes,
and two kinds of mode switch it:

- the contact mode: each stop free, or its upper or lower bump stop met (decided at the step's
  start, :func:`contact_modes`; the two-axle truck's axles, the tandem truck's wheel paths);
- the relief valves: each shut, or open at ``+-P_s`` (switching within the step,
  :mod:`truckroll_env.hydraulics`).

With the valves shut the step is one product, ``z @ F`` (:func:`step_matrix`: the next state, the
outputs and the pressures at the interior sub-step instants); where a relief valve can act,
:func:`finish_step` redoes the step in sub-steps with its events, and recomputes the outputs with
the output map ``W`` (:func:`output_map`). :class:`StepTables` keeps, per plant and contact mode,
``F``, ``W`` and the shut-valve pressure rates, and per relief pattern the sub-step transitions,
stacked so that each truck's can be gathered.

:func:`finish_step` takes the array namespace ``xp`` and uses only what numpy and torch both
provide: the simulator core (:class:`truckroll_env.core.TruckBatch`) and the differentiable
rollouts (:mod:`truckroll_env.differentiable`) run the very same step.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from truckroll_env.actuators import ACTUATORS, orifice_flow_excess
from truckroll_env.arrays import as_array, scatter_rows, to_numpy
from truckroll_env.hydraulics import EVENT_LEVELS, ModeTables, advance, held_at_start
from truckroll_env.layout import MAX_ENTRIES, StepLayout  # noqa: F401  (MAX_ENTRIES re-exported)
from truckroll_env.model import AXLE_MAP, PRESSURE_INDEX, SPOOL_INDEX, STATE_NAMES, zoh
from truckroll_env.simulation import OBS_BOUND, PLANT_OUTPUTS, SENSOR_OBS_NAMES, EnvConfig, Plant

N_STATES = len(STATE_NAMES)
#: the columns of a truck's row ``z``: state, steering next, its rate, speed, steering now, 1, action
Z_LAYOUT: tuple[str, ...] = (*STATE_NAMES, "delta_next", "delta_rate_next", "speed", "delta_now",
                             "one")  # fmt: skip
Z_DELTA_NEXT, Z_RATE_NEXT, Z_SPEED, Z_DELTA_NOW, Z_ONE = range(N_STATES, N_STATES + 5)
Z_ACTION = N_STATES + 5  # first action column
#: the rows of a step product: the next state, then the plant outputs, the actuator forces (N)
#: and the load flows (m^3/s) after the step
OUT_OUTPUTS = N_STATES
R_F, R_R, SUSP_F, SUSP_R, PHI, A_Y = range(OUT_OUTPUTS, OUT_OUTPUTS + len(PLANT_OUTPUTS))
OUT_FORCES = slice(OUT_OUTPUTS + 6, OUT_OUTPUTS + 10)
OUT_FLOWS = slice(OUT_OUTPUTS + 10, OUT_OUTPUTS + 14)
N_OUT = OUT_OUTPUTS + 14
#: past the outputs, a step product holds the four pressures at each interior sub-step instant of
#: the shut-valve step (``k dt / K``, k = 1 .. K - 1): where none of them, nor the step's end,
#: passes the relief setting, no relief valve opens in the step (:mod:`truckroll_env.hydraulics`)
OUT_SAMPLES = N_OUT
OUT_NAMES: tuple[str, ...] = (
    *STATE_NAMES,
    *PLANT_OUTPUTS,
    *(f"F_{j}" for j in ACTUATORS),
    *(f"QL_{j}" for j in ACTUATORS),
)
#: the load flows' columns within the outputs (``out[:, OUT_OUTPUTS:N_OUT]``)
FLOW_COLUMNS = slice(OUT_FLOWS.start - OUT_OUTPUTS, OUT_FLOWS.stop - OUT_OUTPUTS)


def action_expansion(config: EnvConfig) -> np.ndarray:
    """``(4, n_actions)``: the four valve currents (A) per unit of normalised action."""
    i_max = config.actuator.i_max
    if config.n_actions == 4:
        return np.eye(4) * i_max
    return AXLE_MAP.expansion * i_max


_PHI = STATE_NAMES.index("phi")
_PHI_U = np.array([STATE_NAMES.index("phi_uf"), STATE_NAMES.index("phi_ur")])
_LAYOUTS: dict[int, tuple[EnvConfig, StepLayout]] = {}


def two_axle_layout(config: EnvConfig) -> StepLayout:
    """The two-axle truck's :class:`~truckroll_env.layout.StepLayout` in ``config``: 14 states,
    four actuators, the suspension roll of each axle against ``susp_roll_max`` as its contact,
    no road, the product rows :data:`OUT_NAMES`. Cached per configuration object."""
    found = _LAYOUTS.get(id(config))
    if found is not None and found[0] is config:
        return found[1]
    if not isinstance(config, EnvConfig):
        raise ValueError(f"config must be an EnvConfig or a StepLayout, got {config!r}")
    smax = config.vehicle.susp_roll_max
    rows = np.zeros((2, N_STATES))
    rows[[0, 1], _PHI] = 1.0
    rows[[0, 1], _PHI_U] = -1.0
    layout = StepLayout(
        "two-axle", STATE_NAMES, PRESSURE_INDEX, SPOOL_INDEX, OUT_NAMES[OUT_OUTPUTS:],
        FLOW_COLUMNS, rows, np.array([smax, smax]), action_expansion(config), config.actuator.P_s,
        config.dt, config.valve_substeps, config.valve_flow, config.actuator,
        max_entries=MAX_ENTRIES, key=(config.n_actions, config.actuator.i_max, config.valve_substeps),
    )  # fmt: skip
    if len(_LAYOUTS) > 64:
        _LAYOUTS.clear()
    _LAYOUTS[id(config)] = (config, layout)
    return layout


def layout_of(config: EnvConfig | StepLayout) -> StepLayout:
    """The step's descriptor: a :class:`~truckroll_env.layout.StepLayout` as it is, an
    :class:`~truckroll_env.simulation.EnvConfig` as the two-axle truck's (:func:`two_axle_layout`)."""
    return config if isinstance(config, StepLayout) else two_axle_layout(config)


def _output_rows(model: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(C, D1, D2)`` of every product row past the state (:data:`OUT_NAMES`: the plant outputs,
    the actuator forces and the load flows), as the model defines them: ``C x + D1 delta + D2 i``."""
    C, D1, D2 = model.output_matrix(OUT_NAMES[OUT_OUTPUTS:])
    return C, D1[:, 0], D2


def output_rows(plant: Plant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(C, D1, D2)`` of the product rows after the state, for the free plant (cached)."""
    cached = plant.step_cache.get("rows")
    if cached is None:
        cached = plant.step_cache["rows"] = _output_rows(plant.model)
    return cached


def _layout_rows(layout: StepLayout, model: Any) -> tuple[np.ndarray, ...]:
    """``(C, D1, D2)`` of the layout's product rows past the state, and for a road plant
    ``(D_w, D_wdot)``, the rows on the road elevations and their rates at the output's instant."""
    C, D1, D2 = model.output_matrix(layout.output_names)
    if not layout.road_paths:
        return C, D1[:, 0], D2
    D_w, D_wdot = model.output_road(layout.output_names)
    return C, D1[:, 0], D2, D_w, D_wdot


def _knot(layout: StepLayout, j: int) -> np.ndarray:
    """``(road_paths, z_width)``: the road elevations of knot ``j`` of the step, from ``z``."""
    E = np.zeros((layout.road_paths, layout.z_width))
    E[np.arange(layout.road_paths), layout.z_road.start + j * layout.road_paths
      + np.arange(layout.road_paths)] = 1.0  # fmt: skip
    return E


def _road_blocks(layout: StepLayout, model: Any, offset: np.ndarray | None,
                 dt: float) -> list[np.ndarray]:  # fmt: skip
    """``x(t_k) = H_k z`` at the sub-step instants ``t_k = k dt / K`` of a plant driven by a road
    linear between the step's knots: the sub-steps of the system extended by the road,
    ``[x, w]' = [[A, B_w], [0, 0]] [x, w] + [[B_held, B_wdot], [0, I]] [held, w']``, each exact
    (one balanced exponential), chained with the slope of the road segment it lies in."""
    n, P, S, K = layout.n_states, layout.road_paths, layout.road_segments, layout.substeps
    n_act = layout.n_act
    held = np.column_stack([model.B1, model.B2, np.zeros(n) if offset is None else offset])
    Aa = np.zeros((n + P, n + P))
    Aa[:n, :n], Aa[:n, n:] = model.A, model.B_road
    Ba = np.zeros((n + P, held.shape[1] + P))
    Ba[:n, : held.shape[1]], Ba[:n, held.shape[1] :] = held, model.B_rate
    Ba[n:, held.shape[1] :] = np.eye(P)
    Pa, Ga = zoh(Aa, Ba, dt / K)
    inputs = np.zeros((held.shape[1], layout.z_width))  # the held inputs from z
    inputs[0, layout.z_delta_now] = 1.0
    inputs[1 : 1 + n_act, layout.z_action :] = layout.expansion
    inputs[1 + n_act, layout.z_one] = 1.0
    M = np.zeros((n + P, layout.z_width))
    M[:n, :n] = np.eye(n)
    M[n:] = _knot(layout, 0)
    blocks = []
    for k in range(K):
        j = k * S // K  # the road segment of sub-step k
        slope = (_knot(layout, j + 1) - _knot(layout, j)) / layout.road_step
        M = Pa @ M + Ga @ np.vstack([inputs, slope])
        blocks.append(M[:n].copy())
    return blocks


def substep_times(dt: float, substeps: int) -> tuple[float, ...]:
    """The sub-step instants of a control step, ``k dt / K`` for ``k = 1 .. K`` (s): the last is
    the step's end, the others the interior instants whose pressures a step product samples
    (:data:`OUT_SAMPLES`). A controller that must keep the relief valves shut holds its pressure
    limit at these same instants (:mod:`agents.controllers.mpc`).

    :param dt: the control period (s), > 0.
    :param substeps: ``K``, the env's ``valve_substeps`` (>= 1).
    :raises ValueError: on a non-positive ``dt`` or ``substeps``, naming it.
    """
    if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    if not (isinstance(substeps, (int, np.integer)) and not isinstance(substeps, bool)
            and substeps >= 1):  # fmt: skip
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    return tuple(dt * k / substeps for k in range(1, int(substeps) + 1))


def _fused(
    layout: StepLayout,
    model: Any,
    offset: np.ndarray | None,
    dt: float,
) -> np.ndarray:
    """The step matrix of one contact mode, in the columns of a truck's row ``z``: ``z @ M`` is
    the next state (exact zero-order hold of ``x' = A x + B1 delta + B2 i + offset``, the road
    of a road plant linear between the step's knots), the outputs ``C x_next + D1 delta_next
    + D2 i (+ the road's rows, + the contact mode's constant)`` and the pressures at the step's
    interior sub-step instants (:data:`OUT_SAMPLES`), all with the relief valves shut."""
    G = layout.expansion  # currents = G a
    n, K = layout.n_states, layout.substeps
    Z_NOW, Z_1, Z_A = layout.z_delta_now, layout.z_one, layout.z_action
    blocks = []
    if layout.road_paths:
        blocks = _road_blocks(layout, model, offset, dt)
    else:
        c = offset
        n_act = layout.n_act
        inputs = np.column_stack([model.B1, model.B2] if offset is None else [model.B1, model.B2, c])
        for t in substep_times(dt, K):  # the state after k dt / K; the last is the step's end
            Ad, Bd = zoh(model.A, inputs, t)
            H = np.zeros((n, layout.z_width))  # x(t_k) = H z
            H[:, :n] = Ad
            H[:, Z_NOW] = Bd[:, 0]
            H[:, Z_1] = 0.0 if offset is None else Bd[:, 1 + n_act]
            H[:, Z_A:] = Bd[:, 1 : 1 + n_act] @ G
            blocks.append(H)
    H = blocks[-1]
    rows = _layout_rows(layout, model)
    C, D1, D2 = rows[:3]
    Y = C @ H
    Y[:, layout.z_delta_next] += D1
    Y[:, Z_A:] += D2 @ G
    if layout.road_paths:  # the road at the step's end, its rate the last segment's slope
        S = layout.road_segments
        D_w, D_wdot = rows[3:]
        end, before = _knot(layout, S), _knot(layout, S - 1)
        Y += D_w @ end + D_wdot @ (end - before) / layout.road_step
    if offset is not None:  # the outputs' constant in the contact mode (a_y: v beta'(offset))
        d = model.output_offset(layout.output_names, offset)
        nonzero = np.flatnonzero(d)
        Y[nonzero, Z_1] += d[nonzero]
    samples = [b[layout.pressure_index] for b in blocks[:-1]]
    M = np.ascontiguousarray(np.vstack([H, Y, *samples]).T)
    M.setflags(write=False)
    return M


def _contact_model(plant: Plant, contact: tuple[int, ...]) -> tuple[Any, np.ndarray | None]:
    """The truck in a contact mode and its offset (``None``: every stop free)."""
    if not any(contact):
        return plant.model, None
    key = ("contact model", contact)
    cached = plant.step_cache.get(key)
    if cached is None:
        cached = plant.step_cache[key] = plant.model.bump_stop_contact(*contact)
    return cached


def step_matrix(plant: Plant, config: EnvConfig | StepLayout,
                contact: tuple[int, ...] = (0, 0)) -> np.ndarray:  # fmt: skip
    """``(z_width, width)``: ``z @ M`` is the next state, the outputs and the interior pressure
    samples, with the stops in ``contact`` (0, +1 or -1 per contact output: off or on their
    bump stops) and the relief valves shut. Cached on the plant.

    :param plant: the plant (the two-axle :class:`~truckroll_env.simulation.Plant`, or any with
        ``model``, ``dt`` and ``step_cache``).
    :param config: the step's descriptor, or the two-axle env's configuration (its layout).
    :param contact: the contact mode, one entry per contact output of the layout.

    The truck is piecewise linear: each contact mode is the exact zero-order hold of its own
    affine model (:meth:`truckroll_env.model.TruckModel.bump_stop_contact`), built on first use.
    """
    layout = layout_of(config)
    key = ("step", contact, *layout.key)
    cached = plant.step_cache.get(key)
    if cached is None:
        model, offset = _contact_model(plant, contact)
        cached = plant.step_cache[key] = _fused(layout, model, offset, plant.dt)
    return cached


def output_map(plant: Plant, config: EnvConfig | StepLayout,
               contact: tuple[int, ...]) -> np.ndarray:  # fmt: skip
    """``(n_states + 2 + n_road + n_actions, n_outputs)``: the outputs from the step's end,
    ``[x_next, delta_next, 1, road knots, a] @ W`` (for a step that did not end as one
    product). Cached."""
    layout = layout_of(config)
    key = ("outputs", contact, *layout.key)
    cached = plant.step_cache.get(key)
    if cached is None:
        n, n_road = layout.n_states, layout.n_road
        model, offset = _contact_model(plant, contact)
        rows = _layout_rows(layout, model)
        C, D1, D2 = rows[:3]
        W = np.zeros((n + 2 + n_road + layout.n_actions, C.shape[0]))
        W[:n] = C.T
        W[n] = D1
        if offset is not None:
            d = model.output_offset(layout.output_names, offset)
            nonzero = np.flatnonzero(d)
            W[n + 1, nonzero] = d[nonzero]
        if layout.road_paths:
            D_w, D_wdot = rows[3:]
            P, S, h = layout.road_paths, layout.road_segments, layout.road_step
            last, before = n + 2 + S * P, n + 2 + (S - 1) * P
            W[last : last + P] += (D_w + D_wdot / h).T
            W[before : before + P] -= (D_wdot / h).T
        W[n + 2 + n_road :] = (D2 @ layout.expansion).T
        W.setflags(write=False)
        cached = plant.step_cache[key] = W
    return cached


def contact_modes(xp: Any, z: Any, susp_roll_max: float | StepLayout) -> Any:
    """``(N, n_contact)`` ints: each contact output's mode at the step's start, 0 (free), +1 or -1.

    :param susp_roll_max: the two-axle truck's travel limit (rad): its two axles' suspension
        rolls; or a :class:`~truckroll_env.layout.StepLayout`: its contact rows and limits.
    """
    if isinstance(susp_roll_max, StepLayout):
        layout = susp_roll_max
        rows = layout.contact_rows.T if xp is np else as_array(xp, layout.contact_rows.T, z)
        limits = layout.contact_limits if xp is np else as_array(xp, layout.contact_limits, z)
        c = z[:, : layout.n_states] @ rows
        return (c > limits).astype(np.int64) - (c < -limits) if xp is np else (
            (c > limits).long() - (c < -limits).long())  # fmt: skip
    susp = z[:, _PHI, None] - z[:, _PHI_U]
    return (susp > susp_roll_max).long() - (susp < -susp_roll_max).long() if xp is not np else (
        (susp > susp_roll_max).astype(np.int64) - (susp < -susp_roll_max))  # fmt: skip


class StepTables:
    """Per (plant, contact mode) the step's matrices, and the relief modes' transitions, stacked.

    An entry is a plant (its :attr:`~truckroll_env.simulation.Plant.key`) in a contact mode; it
    holds the fused step matrix ``F`` (:func:`step_matrix`), the output map ``W``
    (:func:`output_map`), and its relief modes' sub-step transitions (:attr:`modes`, a
    :class:`~truckroll_env.hydraulics.ModeTables`). Built on first use, bounded by the layout's
    ``max_entries`` (past it, :meth:`trim` starts afresh between steps).

    :param config: the step's descriptor (:class:`~truckroll_env.layout.StepLayout`), or the
        two-axle env's configuration (its layout: action layout, sub-steps).
    """

    def __init__(self, config: EnvConfig | StepLayout) -> None:
        self.config = config
        self.layout = layout_of(config)
        self._reset()

    def _reset(self) -> None:
        #: counts the fresh starts: an entry index is valid within one generation
        self.generation = getattr(self, "generation", -1) + 1
        self._index: dict[tuple[int, tuple[int, ...]], int] = {}
        self._entries: list[tuple[Plant, tuple[int, ...]]] = []
        self._stacked: dict[Any, tuple[Any, Any]] = {}
        self.modes = ModeTables(self.layout.substeps, EVENT_LEVELS, self._mode_source,
                                self.layout.pressure_index)  # fmt: skip

    def __len__(self) -> int:
        return len(self._entries)

    def trim(self) -> None:
        """Start afresh if the tables have grown past the layout's ``max_entries`` (between
        steps only: it invalidates every entry and mode index)."""
        if len(self._entries) + len(self.modes) > self.layout.max_entries:
            self._reset()

    def entry(self, plant: Plant, contact: tuple[int, ...]) -> int:
        """The entry of ``plant`` in ``contact`` (built on first use)."""
        key = (id(plant), contact)  # the entry keeps the plant alive: its id stays its own
        found = self._index.get(key)
        if found is None:
            found = self._index[key] = len(self._entries)
            self._entries.append((plant, contact))
            self._stacked.clear()
        return found

    def entries(self, plants: list[Plant], contact: np.ndarray) -> np.ndarray:
        """``(n,)`` ints: the entry of each truck's plant in its row of ``contact``."""
        return np.array([self.entry(p, tuple(c))
                         for p, c in zip(plants, contact.tolist(), strict=True)], dtype=np.int64)  # fmt: skip

    def _mode_source(self, entry: int) -> tuple[Any, np.ndarray | None, float]:
        plant, contact = self._entries[entry]
        model, offset = _contact_model(plant, contact)
        return model, offset, plant.dt

    def stacked(self, xp: Any, like: Any = None) -> tuple[Any, Any]:
        """``(F, W)`` of every entry, stacked, as arrays of ``xp`` (on ``like``'s device)."""
        key = (getattr(xp, "__name__", ""), getattr(like, "device", None),
               getattr(like, "dtype", None))  # fmt: skip
        found = self._stacked.get(key)
        if found is None:
            F = np.stack([step_matrix(p, self.layout, c) for p, c in self._entries])
            W = np.stack([output_map(p, self.layout, c) for p, c in self._entries])
            found = (F, W) if xp is np else (as_array(xp, F, like), as_array(xp, W, like))
            self._stacked[key] = found
        return found


def needs_valves(xp: Any, z: Any, out: Any, config: EnvConfig | StepLayout) -> Any:
    """``(N,)`` bools: the trucks whose step a relief valve can act in (every truck under the
    orifice law): a pressure at the setting at the step's start, or past it at the step's end or
    at an interior sub-step instant of the shut-valve step (``out``: the shut-valve products)."""
    layout = layout_of(config)
    if layout.valve_flow == "orifice":
        return z[:, 0] == z[:, 0]
    P_s, index = layout.P_s, layout.pressure_index
    # the pressures at the start, and (shut valves) at the end and at every interior instant
    ahead = xp.concatenate([out[:, index], out[:, layout.n_out :]], 1)
    return (xp.abs(z[:, index]) >= P_s).any(1) | (xp.abs(ahead) > P_s).any(1)


def flow_excess(xp: Any, x: Any, config: EnvConfig | StepLayout) -> Any:
    """The orifice law's inflow beyond the linear law's, per actuator (m^3/s), of states ``x``."""
    layout = layout_of(config)
    return orifice_flow_excess(xp, x[:, layout.spool_index], x[:, layout.pressure_index],
                               layout.flow_params)  # fmt: skip


def finish_step(xp: Any, z: Any, out: Any, entries: Callable[[np.ndarray], np.ndarray],
                tables: StepTables, mask: Any = None) -> tuple[Any, Any]:  # fmt: skip
    """The step's end of the trucks whose relief valves can act in it (and all, under the
    orifice law): their rows of ``out`` replaced by the state the valves' events give and its
    outputs (:func:`truckroll_env.hydraulics.advance`).

    :param xp: ``numpy`` or ``torch``.
    :param z: ``(N, z_width)`` the rows at the step's start, the step's inputs in
        (:class:`~truckroll_env.layout.StepLayout` of ``tables``).
    :param out: ``(N, width)`` their shut-valve products ``z @ F`` (state, outputs, samples).
    :param entries: ``entries(trucks) -> (n,)`` numpy ints: the :meth:`StepTables.entry` of each
        of the trucks ``trucks`` (numpy indices into the batch).
    :param tables: the step's tables.
    :param mask: ``(N,)`` which trucks to redo (default :func:`needs_valves`).
    :return: ``out`` (a new array where rows changed) and ``(N,)`` bools: a relief valve was open
        at some instant of the truck's step.
    """
    layout = tables.layout
    if mask is None:
        mask = needs_valves(xp, z, out, layout)
    picked = np.flatnonzero(to_numpy(mask))
    relieved = z[:, 0] != z[:, 0]  # all False, of the namespace's bool type
    if picked.size == 0:
        return out, relieved
    n, n_act, Z_A = layout.n_states, layout.n_act, layout.z_action
    rows = picked if xp is np else as_array(xp, picked, z)
    zs = z[rows]
    x0 = zs[:, :n]
    expansion = as_array(xp, layout.expansion.T, z)
    one = 0.0 * x0[:, :1] + 1.0
    v = xp.concatenate([zs[:, layout.z_delta_now : layout.z_delta_now + 1],
                        zs[:, Z_A:] @ expansion, 0.0 * x0[:, :n_act], one], 1)  # fmt: skip
    if layout.road_paths:  # the sub-step's state carries the road, its inputs the road's slope
        P, S, K = layout.road_paths, layout.road_segments, layout.substeps
        knots = zs[:, layout.z_road]
        x0 = xp.concatenate([x0, knots[:, :P]], 1)
        slopes = [(knots[:, (j + 1) * P : (j + 2) * P] - knots[:, j * P : (j + 1) * P])
                  / layout.road_step for j in range(S)]  # fmt: skip
        v = [xp.concatenate([v, slopes[k * S // K]], 1) for k in range(K)]
    v0 = v[0] if isinstance(v, list) else v
    mine = entries(picked)
    shut = np.zeros((picked.size, n_act))
    modes = tables.modes
    free = modes.lookup(mine, shut)
    _, D = modes.stacked(xp, z)
    held = held_at_start(xp, x0, v0, D[as_array(xp, free, z) if xp is not np else free],
                         layout.P_s, layout.pressure_index)  # fmt: skip
    excess = (lambda x: flow_excess(xp, x, layout)) if layout.valve_flow == "orifice" else None
    def mode_of(h: Any, trucks: np.ndarray | None = None) -> np.ndarray:
        return modes.lookup(mine if trucks is None else mine[trucks], h)

    x1, _, opened = advance(xp, x0, v, held, mode_of, modes, layout.P_s, excess)
    if layout.road_paths:
        x1 = x1[:, :n]
    F, W = tables.stacked(xp, z)
    parts = [x1, zs[:, layout.z_delta_next : layout.z_delta_next + 1], one]
    if layout.road_paths:
        parts.append(zs[:, layout.z_road])
    tail = xp.concatenate([*parts, zs[:, Z_A:]], 1)
    outputs = xp.matmul(tail[:, None, :], W[as_array(xp, mine, z) if xp is not np else mine])[:, 0]
    if excess is not None:  # the load flows of the orifice law
        flows = layout.flow_columns
        outputs = xp.concatenate([outputs[:, : flows.start], outputs[:, flows] + excess(x1),
                                  outputs[:, flows.stop :]], 1)  # fmt: skip
    new = xp.concatenate([x1, outputs, out[rows][:, layout.n_out :]], 1)
    return scatter_rows(xp, out, rows, new), scatter_rows(xp, relieved, rows, opened)


#: the observation's first entries: the state, the steering seen next, its rate, the speed
N_STATE_OBS = N_STATES + 3


def sensor_index() -> np.ndarray:
    """Where the sensor observation's entries sit in ``[out[:, :N_OUT], z's steering and speed]``."""
    source = (*OUT_NAMES, "delta_next", "delta_rate_next", "speed")
    names = {"delta_f": "delta_next"}
    return np.array([source.index(names.get(n, n)) for n in SENSOR_OBS_NAMES], dtype=np.intp)


def observation(xp: Any, z: Any, out: Any, extra: Any, noise: Any, inv_scales: Any,
                config: EnvConfig) -> Any:  # fmt: skip
    """The scaled observation: the state or sensor entries, then ``extra`` (the steering preview
    and history samples and the running peak, as configured, or ``None``), over their scales,
    plus ``noise`` (or ``None``), clipped to +-``OBS_BOUND``.

    :param z: ``(N, ...)`` the rows after the step (the state next, the steering seen next).
    :param out: ``(N, width)`` the step's rows (for the sensor observation).
    """
    if config.observation == "state":
        raw = z[:, :N_STATE_OBS]
    else:
        both = xp.concatenate([out[:, :N_OUT], z[:, Z_DELTA_NEXT : Z_SPEED + 1]], 1)
        index = sensor_index()
        raw = both[:, index if xp is np else as_array(xp, index, z)]
    if extra is not None:
        raw = xp.concatenate([raw, extra], 1)
    obs = raw * inv_scales
    if noise is not None:
        obs = obs + noise
    return xp.clip(obs, -OBS_BOUND, OBS_BOUND)


__all__ = ["N_OUT", "N_STATES", "OUT_NAMES", "StepTables", "Z_LAYOUT", "action_expansion",
           "contact_modes", "finish_step", "layout_of", "needs_valves", "output_map", "step_matrix",
           "substep_times", "two_axle_layout"]  # fmt: skip
