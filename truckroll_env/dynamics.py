"""The one step of a TruckRoll truck: the matrices of its modes, and the step over numpy or torch.

A truck's row ``z`` (:data:`Z_LAYOUT`) holds its state, the steering it sees next, its speed, the
steering held over the step, a 1 and its normalised action. Within a control step the truck is
linear in each of its modes, and two kinds of mode switch it:

- the contact mode: each axle free, on its upper or on its lower bump stop (decided at the
  step's start, :func:`contact_modes`);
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
    config: EnvConfig,
    model: Any,
    offset: np.ndarray | None,
    dt: float,
) -> np.ndarray:
    """The step matrix of one contact mode, in the columns of a truck's row ``z``: ``z @ M`` is
    the next state (exact zero-order hold of ``x' = A x + B1 delta + B2 i + offset``), the
    outputs ``C x_next + D1 delta_next + D2 i (+ the offset's a_y)`` and the pressures at the
    step's interior sub-step instants (:data:`OUT_SAMPLES`), all with the relief valves shut."""
    G = action_expansion(config)  # currents = G a
    c = offset
    blocks = []
    inputs = np.column_stack([model.B1, model.B2] if offset is None else [model.B1, model.B2, c])
    for t in substep_times(dt, config.valve_substeps):  # the state after k dt / K; the last is the step's end
        Ad, Bd = zoh(model.A, inputs, t)
        H = np.zeros((N_STATES, Z_ACTION + config.n_actions))  # x(t_k) = H z
        H[:, :N_STATES] = Ad
        H[:, Z_DELTA_NOW] = Bd[:, 0]
        H[:, Z_ONE] = 0.0 if offset is None else Bd[:, 5]
        H[:, Z_ACTION:] = Bd[:, 1:5] @ G
        blocks.append(H)
    H = blocks[-1]
    C, D1, D2 = _output_rows(model)
    Y = C @ H
    Y[:, Z_DELTA_NEXT] += D1
    Y[:, Z_ACTION:] += D2 @ G
    if offset is not None:  # a_y = v (beta' + psi_dot): beta' carries the offset's first entry
        Y[A_Y - OUT_OUTPUTS, Z_ONE] += model.speed * offset[STATE_NAMES.index("beta")]
    samples = [b[PRESSURE_INDEX] for b in blocks[:-1]]
    M = np.ascontiguousarray(np.vstack([H, Y, *samples]).T)
    M.setflags(write=False)
    return M


def _contact_model(plant: Plant, contact: tuple[int, int]) -> tuple[Any, np.ndarray | None]:
    """The truck in a contact mode and its offset (``None``: both axles off their stops)."""
    if contact == (0, 0):
        return plant.model, None
    key = ("contact model", contact)
    cached = plant.step_cache.get(key)
    if cached is None:
        cached = plant.step_cache[key] = plant.model.bump_stop_contact(*contact)
    return cached


def step_matrix(plant: Plant, config: EnvConfig, contact: tuple[int, int] = (0, 0)) -> np.ndarray:
    """``(len(Z_LAYOUT) + n_actions, N_OUT + 4 (K - 1))``: ``z @ M`` is the next state, the
    outputs and the interior pressure samples, with the axles in ``contact`` (0, +1 or -1 per
    axle: off or on their bump stops) and the relief valves shut. Cached on the plant.

    The truck is piecewise linear: each contact mode is the exact zero-order hold of its own
    affine model (:meth:`truckroll_env.model.TruckModel.bump_stop_contact`), built on first use.
    """
    key = ("step", contact, config.n_actions, config.actuator.i_max, config.valve_substeps)
    cached = plant.step_cache.get(key)
    if cached is None:
        model, offset = _contact_model(plant, contact)
        cached = plant.step_cache[key] = _fused(config, model, offset, plant.dt)
    return cached


def output_map(plant: Plant, config: EnvConfig, contact: tuple[int, int]) -> np.ndarray:
    """``(N_STATES + 2 + n_actions, N_OUT - OUT_OUTPUTS)``: the outputs from the step's end,
    ``[x_next, delta_next, 1, a] @ W`` (for a step that did not end as one product). Cached."""
    key = ("outputs", contact, config.n_actions, config.actuator.i_max)
    cached = plant.step_cache.get(key)
    if cached is None:
        model, offset = _contact_model(plant, contact)
        C, D1, D2 = _output_rows(model)
        W = np.zeros((N_STATES + 2 + config.n_actions, C.shape[0]))
        W[:N_STATES] = C.T
        W[N_STATES] = D1
        if offset is not None:
            W[N_STATES + 1, A_Y - OUT_OUTPUTS] = model.speed * offset[STATE_NAMES.index("beta")]
        W[N_STATES + 2 :] = (D2 @ action_expansion(config)).T
        W.setflags(write=False)
        cached = plant.step_cache[key] = W
    return cached


_PHI = STATE_NAMES.index("phi")
_PHI_U = np.array([STATE_NAMES.index("phi_uf"), STATE_NAMES.index("phi_ur")])
#: entries kept in :class:`StepTables` before it starts afresh (each about 40 kB): memory stays
#: bounded when every episode brings a new plant (``randomize=True``)
MAX_ENTRIES = 4096


def contact_modes(xp: Any, z: Any, susp_roll_max: float) -> Any:
    """``(N, 2)`` ints: each axle's contact mode at the step's start, 0 (free), +1 or -1."""
    susp = z[:, _PHI, None] - z[:, _PHI_U]
    return (susp > susp_roll_max).long() - (susp < -susp_roll_max).long() if xp is not np else (
        (susp > susp_roll_max).astype(np.int64) - (susp < -susp_roll_max))  # fmt: skip


class StepTables:
    """Per (plant, contact mode) the step's matrices, and the relief modes' transitions, stacked.

    An entry is a plant (its :attr:`~truckroll_env.simulation.Plant.key`) in a contact mode; it
    holds the fused step matrix ``F`` (:func:`step_matrix`), the output map ``W``
    (:func:`output_map`), and its relief modes' sub-step transitions (:attr:`modes`, a
    :class:`~truckroll_env.hydraulics.ModeTables`). Built on first use, bounded by
    :data:`MAX_ENTRIES` (past it, :meth:`trim` starts afresh between steps).

    :param config: the env's configuration (action layout, sub-steps).
    """

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        self._reset()

    def _reset(self) -> None:
        #: counts the fresh starts: an entry index is valid within one generation
        self.generation = getattr(self, "generation", -1) + 1
        self._index: dict[tuple[int, tuple[int, int]], int] = {}
        self._entries: list[tuple[Plant, tuple[int, int]]] = []
        self._stacked: dict[Any, tuple[Any, Any]] = {}
        self.modes = ModeTables(self.config.valve_substeps, EVENT_LEVELS, self._mode_source)

    def __len__(self) -> int:
        return len(self._entries)

    def trim(self) -> None:
        """Start afresh if the tables have grown past :data:`MAX_ENTRIES` (between steps only:
        it invalidates every entry and mode index)."""
        if len(self._entries) + len(self.modes) > MAX_ENTRIES:
            self._reset()

    def entry(self, plant: Plant, contact: tuple[int, int]) -> int:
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
        return np.array([self.entry(p, (int(c[0]), int(c[1])))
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
            F = np.stack([step_matrix(p, self.config, c) for p, c in self._entries])
            W = np.stack([output_map(p, self.config, c) for p, c in self._entries])
            found = (F, W) if xp is np else (as_array(xp, F, like), as_array(xp, W, like))
            self._stacked[key] = found
        return found


def needs_valves(xp: Any, z: Any, out: Any, config: EnvConfig) -> Any:
    """``(N,)`` bools: the trucks whose step a relief valve can act in (every truck under the
    orifice law): a pressure at the setting at the step's start, or past it at the step's end or
    at an interior sub-step instant of the shut-valve step (``out``: the shut-valve products)."""
    if config.valve_flow == "orifice":
        return z[:, 0] == z[:, 0]
    P_s = config.actuator.P_s
    return ((xp.abs(z[:, PRESSURE_INDEX]) >= P_s).any(1)
            | (xp.abs(out[:, PRESSURE_INDEX]) > P_s).any(1)
            | (xp.abs(out[:, OUT_SAMPLES:]) > P_s).any(1))  # fmt: skip


def flow_excess(xp: Any, x: Any, config: EnvConfig) -> Any:
    """The orifice law's inflow beyond the linear law's, per actuator (m^3/s), of states ``x``."""
    return orifice_flow_excess(xp, x[:, SPOOL_INDEX], x[:, PRESSURE_INDEX], config.actuator)


def finish_step(xp: Any, z: Any, out: Any, entries: Callable[[np.ndarray], np.ndarray],
                tables: StepTables, mask: Any = None) -> tuple[Any, Any]:  # fmt: skip
    """The step's end of the trucks whose relief valves can act in it (and all, under the
    orifice law): their rows of ``out`` replaced by the state the valves' events give and its
    outputs (:func:`truckroll_env.hydraulics.advance`).

    :param xp: ``numpy`` or ``torch``.
    :param z: ``(N, len(Z_LAYOUT) + n_actions)`` the rows at the step's start, the step's inputs in.
    :param out: ``(N, width)`` their shut-valve products ``z @ F`` (state, outputs, samples).
    :param entries: ``entries(trucks) -> (n,)`` numpy ints: the :meth:`StepTables.entry` of each
        of the trucks ``trucks`` (numpy indices into the batch).
    :param tables: the step's tables.
    :param mask: ``(N,)`` which trucks to redo (default :func:`needs_valves`).
    :return: ``out`` (a new array where rows changed) and ``(N,)`` bools: a relief valve was open
        at some instant of the truck's step.
    """
    config = tables.config
    if mask is None:
        mask = needs_valves(xp, z, out, config)
    picked = np.flatnonzero(to_numpy(mask))
    relieved = z[:, 0] != z[:, 0]  # all False, of the namespace's bool type
    if picked.size == 0:
        return out, relieved
    rows = picked if xp is np else as_array(xp, picked, z)
    zs = z[rows]
    x0 = zs[:, :N_STATES]
    expansion = as_array(xp, action_expansion(config).T, z)
    one = 0.0 * x0[:, :1] + 1.0
    v = xp.concatenate([zs[:, Z_DELTA_NOW : Z_DELTA_NOW + 1], zs[:, Z_ACTION:] @ expansion,
                        0.0 * x0[:, :4], one], 1)  # fmt: skip
    mine = entries(picked)
    shut = np.zeros((picked.size, len(PRESSURE_INDEX)))
    modes = tables.modes
    free = modes.lookup(mine.tolist(), shut)
    _, D = modes.stacked(xp, z)
    held = held_at_start(xp, x0, v, D[as_array(xp, free, z) if xp is not np else free],
                         config.actuator.P_s)  # fmt: skip
    excess = (lambda x: flow_excess(xp, x, config)) if config.valve_flow == "orifice" else None
    x1, _, opened = advance(xp, x0, v, held, lambda h: modes.lookup(mine.tolist(), h), modes,
                            config.actuator.P_s, excess)  # fmt: skip
    F, W = tables.stacked(xp, z)
    tail = xp.concatenate([x1, zs[:, Z_DELTA_NEXT : Z_DELTA_NEXT + 1], one, zs[:, Z_ACTION:]], 1)
    outputs = xp.matmul(tail[:, None, :], W[as_array(xp, mine, z) if xp is not np else mine])[:, 0]
    if excess is not None:  # the load flows of the orifice law
        flows = FLOW_COLUMNS
        outputs = xp.concatenate([outputs[:, : flows.start], outputs[:, flows] + excess(x1),
                                  outputs[:, flows.stop :]], 1)  # fmt: skip
    new = xp.concatenate([x1, outputs, out[rows][:, N_OUT:]], 1)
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
           "contact_modes", "finish_step", "needs_valves", "output_map", "step_matrix",
           "substep_times"]  # fmt: skip
