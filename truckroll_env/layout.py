"""The plant descriptor of the one step: what the step needs to know of a plant and its settings.

The simulator core steps any plant that is linear within a control step between mode switches
(bump-stop contact, relief valves), with ESVH actuators and, optionally, a road under its wheels.
What differs from plant to plant is a layout, not a simulator: how many states and where the
actuators' pressures and spools sit among them, how many actuators and how the normalised action
sets their currents, which outputs decide the contact mode, which disturbance columns a truck's
row ``z`` carries, which output rows a step product holds. :class:`StepLayout` is that
descriptor; :mod:`truckroll_env.dynamics` (the fused step, the relief valves' finish) and
:mod:`truckroll_env.hydraulics` (the relief modes) read everything plant-specific from it.

A truck's row ``z`` (:meth:`StepLayout.z_names`)::

    [ state (n_states) | delta_next, delta_rate_next, speed, delta_now, 1 | road knots | action ]

``road knots`` is empty for a plant without a road input (the two-axle truck); for a plant driven
by a road (the tandem truck) it holds the elevations of the ``road_paths`` wheel paths at the
``road_segments + 1`` knots of the step (knot-major: knot 0's paths first), linear between knots.

A sub-step of the relief valves (:mod:`truckroll_env.hydraulics`) steps the state extended by the
road elevations ``[x, w]``, with the held inputs ``v = [delta, i (n_act), q (n_act), 1, w']``
(``w'`` only with a road: the slope of the road segment the sub-step lies in).

The two-axle layout is :func:`two_axle_layout`; the tandem's is built by
:mod:`truckroll_env.tandem.simulation`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

#: the columns of ``z`` between the state and the road knots, in order
Z_COMMON: tuple[str, ...] = ("delta_next", "delta_rate_next", "speed", "delta_now", "one")
#: bytes of step tables (step matrices, relief modes' transitions) a layout sized by
#: :func:`entries_within` keeps before starting afresh
TABLE_BYTES = 160e6
#: entries of the step tables kept before they start afresh, by default (the two-axle truck's:
#: each about 40 kB)
MAX_ENTRIES = 4096


@dataclass(frozen=True, eq=False)
class StepLayout:
    """The descriptor of one plant kind in one configuration, as the step reads it.

    :param name: the plant kind, for messages (``"two-axle"``, ``"tandem"``).
    :param state_names: the states of the step, in order (SI units).
    :param pressure_index: ``(n_act,)`` positions of the actuators' pressures among the states.
    :param spool_index: ``(n_act,)`` positions of their spool travels.
    :param output_names: the rows of a step product after the state (plant outputs).
    :param flow_columns: the actuators' load flows among ``output_names`` (the orifice law
        corrects them).
    :param contact_rows: ``(n_contact, n_states)``: the outputs whose size against
        ``contact_limits`` sets a truck's contact mode at a step's start (+1 past ``+limit``,
        -1 past ``-limit``, else 0).
    :param contact_limits: ``(n_contact,)`` the limits (units of the contact outputs).
    :param expansion: ``(n_act, n_actions)`` valve currents (A) per unit of normalised action.
    :param P_s: the relief setting (Pa), every actuator's.
    :param dt: the control period (s).
    :param substeps: sub-steps of the relief valves' step (a multiple of ``road_segments``).
    :param valve_flow: the valve's flow law, ``"linear"`` or ``"orifice"``.
    :param flow_params: what the orifice law reads (``K_x``, per actuator or one, and ``P_s``).
    :param road_paths: wheel paths of the road input (0: no road).
    :param road_segments: road knots per step less one (0 without a road).
    :param max_entries: entries (plant contact modes and relief modes) of the step tables kept
        before they start afresh (:func:`entries_within` sizes it by memory).
    :param key: what, beyond the plant and its contact mode, the step matrices depend on (the
        action's expansion, the sub-steps): the key of the plant's cached matrices.
    """

    name: str
    state_names: tuple[str, ...]
    pressure_index: np.ndarray
    spool_index: np.ndarray
    output_names: tuple[str, ...]
    flow_columns: slice
    contact_rows: np.ndarray
    contact_limits: np.ndarray
    expansion: np.ndarray
    P_s: float
    dt: float
    substeps: int
    valve_flow: str = "linear"
    flow_params: Any = None
    road_paths: int = 0
    road_segments: int = 0
    max_entries: int = MAX_ENTRIES
    key: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.state_names)
        for name in ("pressure_index", "spool_index"):
            index = np.asarray(getattr(self, name), dtype=np.intp)
            if index.ndim != 1 or (index.size and (index.min() < 0 or index.max() >= n)):
                raise ValueError(f"StepLayout.{name} must index the {n} states, got {index!r}")
            object.__setattr__(self, name, index)  # writable: torch indexes by it
        if self.spool_index.size != self.pressure_index.size:
            raise ValueError("StepLayout: one spool per pressure")
        rows = np.asarray(self.contact_rows, dtype=float).reshape(-1, n)
        limits = np.asarray(self.contact_limits, dtype=float).reshape(-1)
        if rows.shape[0] != limits.size or np.any(limits <= 0):
            raise ValueError("StepLayout: one positive limit per contact row")
        expansion = np.asarray(self.expansion, dtype=float)
        if expansion.ndim != 2 or expansion.shape[0] != self.pressure_index.size:
            raise ValueError(f"StepLayout.expansion must be (n_act, n_actions), got "
                             f"{expansion.shape}")  # fmt: skip
        if (self.road_paths == 0) != (self.road_segments == 0):
            raise ValueError("StepLayout: a road needs both paths and segments")
        if self.road_segments and self.substeps % self.road_segments:
            raise ValueError(f"StepLayout.substeps ({self.substeps}) must be a multiple of the "
                             f"road segments ({self.road_segments})")  # fmt: skip
        for array in (rows, limits, expansion):
            array.setflags(write=False)
        object.__setattr__(self, "contact_rows", rows)
        object.__setattr__(self, "contact_limits", limits)
        object.__setattr__(self, "expansion", expansion)

    # -- sizes ------------------------------------------------------------------------------------

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def n_act(self) -> int:
        """Number of actuators (pressures)."""
        return int(self.pressure_index.size)

    @property
    def n_actions(self) -> int:
        return int(self.expansion.shape[1])

    @property
    def n_road(self) -> int:
        """Road columns of ``z``: ``road_paths (road_segments + 1)``."""
        return self.road_paths * (self.road_segments + 1) if self.road_paths else 0

    # -- the row z --------------------------------------------------------------------------------

    @property
    def z_delta_next(self) -> int:
        return self.n_states

    @property
    def z_rate_next(self) -> int:
        return self.n_states + 1

    @property
    def z_speed(self) -> int:
        return self.n_states + 2

    @property
    def z_delta_now(self) -> int:
        return self.n_states + 3

    @property
    def z_one(self) -> int:
        return self.n_states + 4

    @property
    def z_road(self) -> slice:
        """The road knots' columns of ``z`` (knot-major)."""
        start = self.n_states + len(Z_COMMON)
        return slice(start, start + self.n_road)

    @property
    def z_action(self) -> int:
        """The first action column of ``z``."""
        return self.n_states + len(Z_COMMON) + self.n_road

    @property
    def z_width(self) -> int:
        return self.z_action + self.n_actions

    def z_names(self) -> tuple[str, ...]:
        """The names of ``z``'s columns."""
        road = tuple(f"w{k}_{p}" for k in range(self.road_segments + 1 if self.road_paths else 0)
                     for p in range(self.road_paths))  # fmt: skip
        return (*self.state_names, *Z_COMMON, *road, *(f"a_{j}" for j in range(self.n_actions)))

    # -- a step product ---------------------------------------------------------------------------

    @property
    def n_out(self) -> int:
        """Columns of a product before the interior pressure samples: state, then outputs."""
        return self.n_states + len(self.output_names)

    @property
    def width(self) -> int:
        """Columns of a step product: state, outputs, the pressures at the interior sub-step
        instants of the shut-valve step."""
        return self.n_out + self.n_act * (self.substeps - 1)

    def output_index(self, name: str) -> int:
        """The column of an output (or a state) in a step product."""
        names = (*self.state_names, *self.output_names)
        if name not in names:
            raise ValueError(f"unknown output {name!r} of the {self.name} step")
        return names.index(name)

    # -- a relief sub-step ------------------------------------------------------------------------

    @property
    def n_sub(self) -> int:
        """States of a relief sub-step: the state and the road elevations."""
        return self.n_states + self.road_paths

    @property
    def n_v(self) -> int:
        """Held inputs of a relief sub-step: steering, currents, inflows, 1, road rates."""
        return 2 + 2 * self.n_act + self.road_paths

    @property
    def road_step(self) -> float:
        """The road knots' spacing (s)."""
        return self.dt / self.road_segments if self.road_segments else self.dt

    def replace(self, **changes: Any) -> StepLayout:
        return dataclasses.replace(self, **changes)


def entries_within(layout: StepLayout, levels: int, table_bytes: float = TABLE_BYTES) -> int:
    """The step tables' entries that fit in ``table_bytes``: one relief mode's transitions
    (``levels + 1`` matrices of a sub-step) and one step matrix per entry; at least 64.

    :param layout: the layout (its sizes).
    :param levels: the relief event's bisection levels (:data:`truckroll_env.hydraulics.EVENT_LEVELS`).
    :param table_bytes: the memory budget (bytes).
    """
    mode = (levels + 1) * (layout.n_sub + layout.n_v) * layout.n_sub * 8
    step = 8 * layout.z_width * layout.width
    return max(64, int(table_bytes // (mode + step)))


__all__ = ["MAX_ENTRIES", "TABLE_BYTES", "Z_COMMON", "StepLayout", "entries_within"]
