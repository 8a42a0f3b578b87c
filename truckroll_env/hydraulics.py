"""The valve within a control step: relief valves that act the instant a pressure reaches the
setting, and the valve's flow law (written once, for numpy and torch alike).

Over a 20 ms step the valve currents and the steering are held, and the truck is linear, so the
step is one exact matrix product (:mod:`truckroll_env.core`) as long as no relief valve opens.
A relief valve opens when an actuator's pressure reaches the setting ``P_s``: from that instant
the pressure stays at ``+-P_s`` and the excess flow leaves through the valve, until the valve and
the piston no longer push it outward. That is a mode of the truck like the bump stops' contact
modes, with its own exact linear dynamics (:meth:`truckroll_env.model.TruckModel.hydraulic_system`:
the held pressure's equation becomes ``dP' = 0``). Within a step the modes switch at events:

- a pressure of a shut valve passes ``+-P_s`` (the valve opens: the pressure is held there);
- a held pressure's free rate (what the shut valve's equation would give) turns inward (it shuts).

:func:`advance` steps trucks through a control step in :data:`SUBSTEPS` sub-steps, each the exact
transition of the current mode; a sub-step whose end shows an event is bisected with the exact
transitions of its halves, quarters, ... down to ``2**-EVENT_LEVELS`` of it (2.4 us at the
default 20 ms step: the time of every event is found to that resolution, the held pressure is
exact, and no pressure passes ``P_s`` by more than a pressure rate times 2.4 us), the mode
switches there and the rest of the sub-step runs in the new mode. The core runs this only for
the trucks whose step could meet an event (a pressure at the setting at the step's start, or past
it at any sub-step instant of the shut-valve step); every other truck keeps its one exact product.

The flow law ``valve_flow="orifice"`` (Merritt's orifice law; the linear law is its linearisation
at the null: :func:`truckroll_env.actuators.orifice_flow_excess`) makes the step nonlinear: each
sub-step takes the orifice law's extra inflow as a held input, evaluated by Heun's method (at the
sub-step's start and at its predicted end, averaged), second order in the sub-step.

Every function here takes the array namespace ``xp`` (``numpy`` or ``torch``) and uses only what
both provide, so that the differentiable rollouts run the very same step as the env. Nothing is
fixed to the two-axle truck but the defaults: the pressures' positions are :class:`ModeTables`'
(``pressure_index``), the sub-step's sizes its modes' (a plant with a road steps its state
extended by the road elevations, the road's slope among the held inputs, one per sub-step:
:mod:`truckroll_env.layout`).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Any

import numpy as np

from truckroll_env.arrays import as_array, to_numpy
from truckroll_env.model import PRESSURE_INDEX, STATE_NAMES, zoh

N_STATES = len(STATE_NAMES)
N_ACT = len(PRESSURE_INDEX)
#: the held inputs of a sub-step: steering, the four currents, the four extra inflows, a 1
V_LAYOUT: tuple[str, ...] = ("delta_f", "i_fl", "i_fr", "i_rl", "i_rr",
                             "q_fl", "q_fr", "q_rl", "q_rr", "one")  # fmt: skip
V_DELTA, V_CURRENT, V_INFLOW, V_ONE = 0, slice(1, 5), slice(5, 9), 9
N_V = len(V_LAYOUT)
#: sub-steps of a control step, per flow law: the event search's first resolution (linear law:
#: the step is exact between events), and the orifice law's integration step (converged: LQR-FF's
#: suite figure moves by 2.5e-5 from 8 to 16 sub-steps, docs/model.md s.10)
SUBSTEPS: dict[str, int] = {"linear": 4, "orifice": 8}
#: bisection levels of an event within a sub-step: its time is found to 2**-EVENT_LEVELS of it
EVENT_LEVELS = 10


def mode_transitions(model: Any, held: tuple[int, ...], offset: np.ndarray | None, h: float,
                     levels: int = EVENT_LEVELS,
                     pressure_index: np.ndarray = PRESSURE_INDEX) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The exact transitions of one mode over a sub-step and its halvings, and the free rates.

    :param model: the truck of the mode's contact: its ``hydraulic_system(held, offset)`` gives
        the sub-step's system ``x' = A x + B v`` (the two-axle
        :meth:`~truckroll_env.model.TruckModel.hydraulic_system`, ``v`` of :data:`V_LAYOUT`; a
        plant with a road gives it on the state extended by the road, :mod:`truckroll_env.layout`).
    :param held: per actuator 0, +1 or -1 (:meth:`~truckroll_env.model.TruckModel.hydraulic_system`).
    :param offset: the contact mode's state-derivative offset, or ``None``.
    :param h: the sub-step (s).
    :param levels: halvings of ``h`` to tabulate.
    :param pressure_index: the pressures' positions among the sub-step's states (default the
        two-axle truck's).
    :return: ``T`` ``(levels + 1, n + n_v, n)``, ``[x, v] @ T[m]`` being the state after
        ``h / 2**m``; and ``D`` ``(n + n_v, n_act)``, ``[x, v] @ D`` the pressures' rates (Pa/s)
        with every relief valve shut (what decides an event).
    """
    A, B = model.hydraulic_system(held, offset)
    n, n_v = A.shape[0], B.shape[1]
    T = np.empty((levels + 1, n + n_v, n))
    # the finest piece by one exponential, each coarser one as the square of the next finer:
    # Phi(2 t) = Phi(t)^2 for the augmented transition [[Ad, Bd], [0, I]] (exact, and ten
    # squarings cost less than one exponential)
    Ad, Bd = zoh(A, B, h / 2**levels)
    Phi = np.eye(n + n_v)
    Phi[:n, :n], Phi[:n, n:] = Ad, Bd
    for m in range(levels, -1, -1):
        T[m] = Phi[:n].T
        Phi = Phi @ Phi
    for j, hj in enumerate(held):  # a held pressure stays exactly where it is
        if hj:
            T[:, :, pressure_index[j]] = 0.0
            T[:, pressure_index[j], pressure_index[j]] = 1.0
    A_free, B_free = model.hydraulic_system((0,) * len(pressure_index), offset)
    D = np.vstack([A_free[pressure_index].T, B_free[pressure_index].T])
    return T, D


class ModeTables:
    """The sub-step transitions of every (plant, contact, relief) mode met so far, stacked so
    that each truck's can be gathered by its mode index; built on first use.

    :param substeps: sub-steps per control step.
    :param levels: bisection levels (:data:`EVENT_LEVELS`).
    :param builder: ``builder(key) -> (model, offset, dt)``: the truck of a key (a plant in a
        contact mode), its contact offset and its control period.
    :param pressure_index: the pressures' positions among a sub-step's states (default the
        two-axle truck's; :attr:`truckroll_env.layout.StepLayout.pressure_index`).
    """

    def __init__(self, substeps: int, levels: int,
                 builder: Callable[[Hashable], tuple[Any, np.ndarray | None, float]],
                 pressure_index: np.ndarray = PRESSURE_INDEX) -> None:  # fmt: skip
        self.substeps, self.levels, self.builder = int(substeps), int(levels), builder
        self.pressure_index = np.asarray(pressure_index, dtype=np.intp)
        n_act = self.pressure_index.size
        #: the extra inflows' columns of a sub-step's held inputs (after steering and currents)
        self.inflow = slice(1 + n_act, 1 + 2 * n_act)
        self._index: dict[tuple[Hashable, tuple[int, ...]], int] = {}
        self._n = 0
        # growing buffers (capacity doubled when full): adding a mode copies nothing else;
        # sized by the first mode (the sub-step's states and inputs are the plant's)
        self._T = np.empty((0, self.levels + 1, 0, 0))
        self._D = np.empty((0, 0, n_act))
        self._copies: dict[Any, tuple[Any, Any, int]] = {}  # per torch device: its copy, its size
        units = 2**self.levels
        # the coarsest level whose piece fits in r remaining units: levels - floor(log2 r)
        fit = np.zeros(units + 1, dtype=np.int64)
        fit[1:] = self.levels - np.floor(np.log2(np.arange(1, units + 1))).astype(np.int64)
        self.fit_level = fit
        self.piece = (2 ** (self.levels - np.arange(self.levels + 1))).astype(np.int64)
        # the modes of integer plant keys by which valves are open (a binary code), -1 where not
        # built: a batch's lookup is one gather, not a dictionary probe per truck
        self._codes = 2 ** np.arange(n_act, dtype=np.int64)
        self._dense = np.full((0, 2**n_act), -1, dtype=np.int64)

    def __len__(self) -> int:
        return self._n

    def index(self, plant_key: Hashable, held: tuple[int, ...]) -> int:
        """The mode index of a plant-and-contact key with relief pattern ``held``.

        A mode is which valves are open, not at which side: a held pressure's equation is
        ``dP' = 0`` at either setting (:func:`mode_transitions` reads ``held`` only as open or
        shut), so the patterns that differ in sides share one mode (16 of the 81 for four
        actuators: the tables hold five times fewer)."""
        held = tuple(1 if h else 0 for h in held)
        key = (plant_key, held)
        found = self._index.get(key)
        if found is None:
            model, offset, dt = self.builder(plant_key)
            T, D = mode_transitions(model, held, offset, dt / self.substeps, self.levels,
                                    self.pressure_index)  # fmt: skip
            if self._T.shape[0] == 0:
                self._T = np.empty((8, *T.shape))
                self._D = np.empty((8, *D.shape))
            if self._n == self._T.shape[0]:
                self._T = np.concatenate([self._T, np.empty_like(self._T)])
                self._D = np.concatenate([self._D, np.empty_like(self._D)])
            found = self._index[key] = self._n
            self._T[found], self._D[found] = T, D
            self._n += 1
        return found

    def stacked(self, xp: Any, like: Any = None) -> tuple[Any, Any]:
        """``(T, D)`` of every mode, stacked, as arrays of ``xp`` (on ``like``'s device, dtype)."""
        n = self._n
        if xp is np:
            return self._T[:n], self._D[:n]
        key = (getattr(like, "device", None), getattr(like, "dtype", None))
        T, D, size = self._copies.get(key, (None, None, 0))
        if T is None or T.shape[0] < n:  # a new copy, as large as the buffer
            T, D, size = as_array(xp, self._T, like), as_array(xp, self._D, like), n
        elif size < n:  # only the modes added since
            T[size:n] = as_array(xp, self._T[size:n], like)
            D[size:n] = as_array(xp, self._D[size:n], like)
            size = n
        self._copies[key] = (T, D, size)
        return T[:n], D[:n]

    def lookup(self, plant_keys: list[Hashable] | np.ndarray, held: Any) -> np.ndarray:
        """The mode index of each truck (numpy ints), from its key (a plant in a contact mode)
        and the relief pattern of its row of ``held`` (``(n, n_act)``, -1, 0 or +1).

        :param plant_keys: hashable keys, or a numpy array of non-negative integer keys (the
            :class:`~truckroll_env.dynamics.StepTables` entries): looked up as one gather.
        """
        patterns = np.asarray(to_numpy(held), dtype=np.int64)
        if not isinstance(plant_keys, np.ndarray):
            return np.array([self.index(k, tuple(p)) for k, p in zip(plant_keys, patterns.tolist(),
                                                                      strict=True)], dtype=np.int64)  # fmt: skip
        keys = plant_keys.astype(np.int64, copy=False)
        codes = (patterns != 0) @ self._codes
        if keys.size and int(keys.max()) >= self._dense.shape[0]:
            grown = np.full((max(2 * self._dense.shape[0], int(keys.max()) + 1), self._dense.shape[1]),
                            -1, dtype=np.int64)  # fmt: skip
            grown[: self._dense.shape[0]] = self._dense
            self._dense = grown
        found = self._dense[keys, codes]
        for j in np.flatnonzero(found < 0).tolist():  # modes met for the first time: built
            k, c = int(keys[j]), int(codes[j])
            if self._dense[k, c] < 0:
                self._dense[k, c] = self.index(k, tuple(patterns[j].tolist()))
            found[j] = self._dense[k, c]
        return found


def _pressure_columns(xp: Any, like: Any, pressure_index: np.ndarray) -> Any:
    """``(n_act, n)``: ``y @ S`` puts per-actuator values in the state's pressure columns."""
    select = np.zeros((pressure_index.size, like.shape[1]))
    select[np.arange(pressure_index.size), pressure_index] = 1.0
    return as_array(xp, select, like)


def held_at_start(xp: Any, x: Any, v: Any, D: Any, P_s: float,
                  pressure_index: np.ndarray = PRESSURE_INDEX) -> Any:  # fmt: skip
    """``(n, n_act)``: which relief valves are open at a step's start, -1, 0 or +1: a pressure at
    the setting whose shut-valve rate (``[x, v] @ D``, ``D`` per truck) does not turn it inward.

    :param pressure_index: the pressures among the states (default the two-axle truck's)."""
    p = x[:, pressure_index]
    rate = _product(xp, x, v, D)
    side = xp.sign(p)
    return xp.where((xp.abs(p) >= P_s) & (side * rate >= 0), side, 0.0 * p)


def advance(
    xp: Any,
    x: Any,
    v: Any,
    held: Any,
    modes: Callable[[Any], np.ndarray],
    tables: ModeTables,
    P_s: float,
    excess: Callable[[Any], Any] | None = None,
) -> tuple[Any, Any, Any]:
    """Step trucks through one control step, their relief valves acting within it.

    :param xp: the array namespace, ``numpy`` or ``torch``.
    :param x: ``(n, n_sub)`` the sub-step states at the step's start (SI; the two-axle truck's
        14 states, a road plant's state and road elevations, :mod:`truckroll_env.layout`).
    :param v: ``(n, n_v)`` the inputs held over the step (:data:`V_LAYOUT` for the two-axle
        truck; inflows zero), or a list of one such array per sub-step (a road's slope changes
        from road segment to road segment).
    :param held: ``(n, n_act)`` the relief valves open at the start, -1, 0 or +1 (floats:
        :func:`held_at_start`).
    :param modes: ``modes(held) -> (n,)`` numpy ints, each truck's mode index
        (:meth:`ModeTables.lookup` with its plant and contact key); ``modes(held_rows, rows)``
        the same for the trucks ``rows`` only (numpy indices; the numpy path asks so).
    :param tables: the modes' transitions.
    :param P_s: the relief setting (Pa).
    :param excess: the flow law's extra inflow, ``excess(x) -> (n, n_act)`` (m^3/s), for the
        orifice law; ``None`` for the linear law.
    :return: the states at the step's end, the valves open then, and ``(n,)`` bools: a relief
        valve was open at some instant of the step.
    """
    if xp is np:
        return _advance_numpy(x, v, held, modes, tables, P_s, excess)
    ints = np.zeros(x.shape[0], dtype=np.int64)
    zero_int = as_array(xp, ints, x)
    fit, piece = as_array(xp, tables.fit_level, x), as_array(xp, tables.piece, x)
    pressure_index, inflow = tables.pressure_index, tables.inflow
    to_state = _pressure_columns(xp, x, pressure_index)
    relieved = (held != 0).any(1)
    mode = as_array(xp, modes(held), x)
    T, D = tables.stacked(xp, x)  # after the lookup: it may have built new modes
    units = 2**tables.levels
    per_substep = v if isinstance(v, (list, tuple)) else None
    for s in range(tables.substeps):
        if per_substep is not None:
            v = per_substep[s]
        if excess is not None:
            v = _heun_inflow(xp, x, v, held, T[mode, 0], excess, inflow)
        remaining = zero_int + units
        cap = zero_int
        while True:
            active = remaining > 0
            if not bool(active.any()):
                break
            level = xp.maximum(cap, fit[remaining])
            x_try = _product(xp, x, v, T[mode, level])
            held_state = xp.matmul(held, to_state)  # a held pressure is exactly +-P_s
            x_try = xp.where(held_state != 0, held_state * P_s, x_try)
            p = x_try[:, pressure_index]
            rate = _product(xp, x_try, v, D[mode])
            opens = (held == 0) & (xp.abs(p) > P_s)
            shuts = (held != 0) & (held * rate < 0)
            event = (opens | shuts).any(1) & active
            at_finest = level == tables.levels
            accept = active & (~event | at_finest)
            x = xp.where(accept[:, None], x_try, x)
            remaining = remaining - xp.where(accept, piece[level], 0 * remaining)
            switch = event & at_finest  # the event lies in this finest piece: the mode switches
            cap = xp.where(event & ~at_finest, level + 1, xp.where(switch, 0 * cap, cap))
            if bool(switch.any()):
                opening = opens & switch[:, None]
                side = xp.sign(p)
                held = xp.where(opening, side, xp.where(shuts & switch[:, None], 0.0 * held, held))
                # the opening pressure is set at the setting (it passed it within 2**-levels)
                limit = xp.matmul(xp.where(opening, side, 0.0 * p), to_state)
                x = xp.where(limit != 0, limit * P_s, x)
                relieved = relieved | opening.any(1)
                mode = as_array(xp, modes(held), x)
                T, D = tables.stacked(xp, x)
        if excess is not None:
            v = _with_inflow(xp, v, 0.0 * held, inflow)
    return x, held, relieved


def _advance_numpy(x: np.ndarray, v: Any, held: np.ndarray, modes: Callable[..., np.ndarray],
                   tables: ModeTables, P_s: float,
                   excess: Callable[[Any], Any] | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """:func:`advance` in numpy on the trucks still searching an event only: the same arithmetic,
    row by row (each row's products and comparisons are those of the batched form), but a
    sub-step's later pieces cost only the trucks whose first piece met an event, and a mode
    switch looks up only the trucks that switched (``modes(held, rows)``)."""
    x, held = np.array(x, dtype=float), np.array(held, dtype=float)
    n = x.shape[0]
    fit, piece, finest = tables.fit_level, tables.piece, tables.levels
    pressure_index, inflow = tables.pressure_index, tables.inflow
    to_state = _pressure_columns(np, x, pressure_index)
    relieved = (held != 0).any(1)
    mode = np.array(modes(held), dtype=np.int64)
    T, D = tables.stacked(np)
    units = 2**tables.levels
    per_substep = v if isinstance(v, (list, tuple)) else None
    every = np.arange(n)
    for s in range(tables.substeps):
        if per_substep is not None:
            v = per_substep[s]
        if excess is not None:
            v = _heun_inflow(np, x, v, held, T[mode, 0], excess, inflow)
        remaining = np.full(n, units, dtype=np.int64)
        cap = np.zeros(n, dtype=np.int64)
        rows = every
        while rows.size:
            xr, vr, hr, mr = x[rows], v[rows], held[rows], mode[rows]
            level = np.maximum(cap[rows], fit[remaining[rows]])
            x_try = _product(np, xr, vr, T[mr, level])
            held_state = hr @ to_state  # a held pressure is exactly +-P_s
            x_try = np.where(held_state != 0, held_state * P_s, x_try)
            p = x_try[:, pressure_index]
            rate = _product(np, x_try, vr, D[mr])
            opens = (hr == 0) & (np.abs(p) > P_s)
            shuts = (hr != 0) & (hr * rate < 0)
            event = (opens | shuts).any(1)
            at_finest = level == finest
            accept = ~event | at_finest
            x[rows[accept]] = x_try[accept]
            remaining[rows] -= np.where(accept, piece[level], 0)
            switch = event & at_finest  # the event lies in this finest piece: the mode switches
            cap[rows] = np.where(event & ~at_finest, level + 1, np.where(switch, 0, cap[rows]))
            if switch.any():
                k = np.flatnonzero(switch)
                switched = rows[k]
                opening, side = opens[k], np.sign(p[k])
                held[switched] = np.where(opening, side, np.where(shuts[k], 0.0, hr[k]))
                # the opening pressure is set at the setting (it passed it within 2**-levels)
                limit = np.where(opening, side, 0.0) @ to_state
                x[switched] = np.where(limit != 0, limit * P_s, x[switched])
                relieved[switched] |= opening.any(1)
                mode[switched] = modes(held[switched], switched)
                T, D = tables.stacked(np)
            rows = rows[remaining[rows] > 0]
        if excess is not None:
            v = _with_inflow(np, v, 0.0 * held, inflow)
    return x, held, relieved


def _heun_inflow(xp: Any, x: Any, v: Any, held: Any, T_whole: Any, excess: Callable[[Any], Any],
                 inflow: slice) -> Any:  # fmt: skip
    """The sub-step's inputs with the orifice law's extra inflow by Heun's method: its value at
    the start and at the predicted end (``T_whole``: each truck's whole-sub-step transition),
    averaged; none into a held pressure."""
    q0 = xp.where(held == 0, excess(x), 0.0 * held)
    predicted = _product(xp, x, _with_inflow(xp, v, q0, inflow), T_whole)
    q = 0.5 * (q0 + xp.where(held == 0, excess(predicted), 0.0 * held))
    return _with_inflow(xp, v, q, inflow)


def _product(xp: Any, x: Any, v: Any, M: Any) -> Any:
    """Each truck's ``[x, v]`` times its own matrix: ``(n, a), (n, a, b) -> (n, b)``."""
    return xp.matmul(xp.concatenate([x, v], 1)[:, None, :], M)[:, 0, :]


def _with_inflow(xp: Any, v: Any, q: Any, inflow: slice = V_INFLOW) -> Any:
    return xp.concatenate([v[:, : inflow.start], q, v[:, inflow.stop :]], 1)


__all__ = ["EVENT_LEVELS", "SUBSTEPS", "V_LAYOUT", "ModeTables", "advance", "held_at_start",
           "mode_transitions"]  # fmt: skip
