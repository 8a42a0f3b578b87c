"""Exact discretisation of the tandem plant at the control period, the road on an internal grid.

One control step ``dt`` (0.02 s in the env) holds the valve currents and the steer angle
(zero-order hold, as the two-axle env) and drives the road through the ``substeps + 1`` knots
``w_{k,0..n}`` of an internal grid ``h = dt / substeps`` (``w_{k,n} = w_{k+1,0}``), piecewise
linear between them (first-order hold, ``"foh"``) or piecewise constant (``"zoh"``). Both are
exact for their input: the step is

    x_{k+1} = Ad x_k + b_delta delta_k + B_i i_k + sum_j B_road[:, j] w_{k,j} (+ b_0)

one matrix product per step (``b_0``: the constant of a bump-stop contact mode), built from one
balanced matrix exponential of the plant augmented with its road (:func:`road_hold`). The hold
and the internal step that keep the comfort metric converged at 0.02 s were measured
(``python -m truckroll_env.tandem hold``, ``docs/tandem.md``): :data:`DEFAULT_HOLD` and
:data:`DEFAULT_SUBSTEPS`.

The ISO 2631-1 filters (:mod:`~truckroll_env.tandem.comfort`) can be appended to the state, so
the weighted seat accelerations are stepped with the truck.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from truckroll_env.manoeuvres import DEFAULT_DT
from truckroll_env.model import zoh
from truckroll_env.simulation import DT_RANGE, check_real
from truckroll_env.tandem.comfort import WeightingFilters, augment
from truckroll_env.tandem.plant import (
    DISTURBANCE_NAMES,
    ROAD_NAMES,
    ROAD_RATE_NAMES,
    TandemPlant,
)
from truckroll_env.tandem.road import RoadTable

__all__ = [
    "HOLDS",
    "DEFAULT_HOLD",
    "DEFAULT_SUBSTEPS",
    "DEFAULT_LEAD_SECONDS",
    "MAX_SUBSTEPS",
    "road_hold",
    "OutputMap",
    "DiscreteTandem",
    "discretize",
]

HOLDS: tuple[str, ...] = ("foh", "zoh")
#: the road's hold between knots and the knots per control step (measured, docs/tandem.md)
DEFAULT_HOLD = "foh"
DEFAULT_SUBSTEPS = 4
MAX_SUBSTEPS = 50
#: s of road before ``t = 0`` that an episode settles over (:meth:`DiscreteTandem.settle`):
#: measured, the closed valves' lightly damped body bounce and pitch (zeta ~0.02) leave the
#: 12.5 s comfort metric 0.4 % high after 10 s, 1 % after 5 s; the passive truck settles in 3 s
DEFAULT_LEAD_SECONDS = 10.0
_ROAD = [DISTURBANCE_NAMES.index(n) for n in ROAD_NAMES]
_RATE = [DISTURBANCE_NAMES.index(n) for n in ROAD_RATE_NAMES]
_DELTA = DISTURBANCE_NAMES.index("delta_f")


def check_substeps(substeps: Any) -> int:
    """``substeps`` as an int in ``[1, MAX_SUBSTEPS]``, else a ``ValueError`` naming it."""
    if (
        isinstance(substeps, bool)
        or not isinstance(substeps, (int, np.integer))
        or not 1 <= substeps <= MAX_SUBSTEPS
    ):
        raise ValueError(f"substeps must be an integer in [1, {MAX_SUBSTEPS}], got {substeps!r}")
    return int(substeps)


def _check_hold(hold: Any) -> str:
    if not isinstance(hold, str) or hold not in HOLDS:
        raise ValueError(f"hold must be one of {HOLDS}, got {hold!r}")
    return hold


def road_hold(
    A: NDArray[np.float64],
    B_held: NDArray[np.float64],
    B_road: NDArray[np.float64],
    B_rate: NDArray[np.float64],
    dt: float,
    substeps: int,
    hold: str = DEFAULT_HOLD,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Exact step of ``x' = A x + B_held c + B_road w + B_rate w'`` over ``dt``.

    ``c`` is held over the step; ``w`` is linear (``"foh"``) or constant (``"zoh"``) between
    the ``substeps + 1`` knots of the step. One zero-order hold
    (:func:`truckroll_env.model.zoh`, balanced) of the system augmented with the road,
    ``[x, w]' = [[A, B_road], [0, 0]] [x, w] + [[B_held, B_rate], [0, I]] [c, w']`` over
    ``h = dt / substeps``, gives per sub-step ``x+ = P x + G w_j + S w'_j + H c``; with the
    slope ``w'_j = (w_{j+1} - w_j) / h`` (``0`` for ``"zoh"``) the sub-steps are chained.

    :param A: ``(n, n)``.
    :param B_held: ``(n, m)`` columns held over the step.
    :param B_road: ``(n, p)`` road elevations.
    :param B_rate: ``(n, p)`` road rates; must be zero for ``"zoh"`` (its jumps have no rate).
    :param dt: step (s).
    :param substeps: knots per step less one.
    :param hold: ``"foh"`` or ``"zoh"``.
    :returns: ``Ad (n, n)``, ``B_held_d (n, m)``, ``B_road_d (n, substeps + 1, p)``.
    """
    substeps, hold = check_substeps(substeps), _check_hold(hold)
    n, m, p = A.shape[0], B_held.shape[1], B_road.shape[1]
    if hold == "zoh" and np.abs(B_rate).max(initial=0.0) > 0:
        raise ValueError("a zero-order hold of the road needs a plant without road-rate input")
    h = dt / substeps
    Aa = np.zeros((n + p, n + p))
    Aa[:n, :n], Aa[:n, n:] = A, B_road
    Ba = np.zeros((n + p, m + p))
    Ba[:n, :m], Ba[:n, m:], Ba[n:, m:] = B_held, B_rate, np.eye(p)
    Pa, Ga = zoh(Aa, Ba, h)
    P, G = Pa[:n, :n], Pa[:n, n:]
    H, S = Ga[:n, :m], Ga[:n, m:]
    if hold == "foh":
        left, right = G - S / h, S / h  # on w_j and on w_{j+1}
    else:
        left, right = G, np.zeros_like(G)
    Ad = np.eye(n)
    Bh = np.zeros((n, m))
    Br = np.zeros((n, substeps + 1, p))
    for j in range(substeps):  # x_{j+1} = P x_j + left w_j + right w_{j+1} + H c
        Bh = P @ Bh + H
        Br = np.einsum("ab,bjp->ajp", P, Br)
        Br[:, j] += left
        Br[:, j + 1] += right
        Ad = P @ Ad
    return Ad, Bh, Br


@dataclasses.dataclass(frozen=True)
class OutputMap:
    """Outputs after a step: ``y_{k+1} = C x_{k+1} + D_delta delta_{k+1} + D_i i_k
    + sum_j D_road[:, j] w_{k,j} + d_0`` (the road's rate is the slope of the last sub-step).

    :param names: the outputs.
    :param C: ``(m, n_states)``.
    :param D_delta: ``(m,)``, on the steer angle at the output's instant.
    :param D_current: ``(m, n_inputs)``, on the currents held over the step.
    :param D_road: ``(m, substeps + 1, 6)``, on the step's road knots.
    :param d_offset: ``(m,)``, the constant of a contact mode.
    """

    names: tuple[str, ...]
    C: NDArray[np.float64]
    D_delta: NDArray[np.float64]
    D_current: NDArray[np.float64]
    D_road: NDArray[np.float64]
    d_offset: NDArray[np.float64]


class DiscreteTandem:
    """The tandem plant's exact step at the control period (optionally with comfort filters).

    :param plant: the continuous plant (any contact mode).
    :param dt: control period (s), in :data:`truckroll_env.simulation.DT_RANGE`.
    :param substeps: road knots per control step less one (internal step ``dt / substeps``).
    :param hold: the road between knots, ``"foh"`` (default) or ``"zoh"``.
    :param filters: ISO 2631-1 weighting filters appended to the state (default none).

    Attributes: ``Ad (n, n)``, ``B_delta (n,)``, ``B_current (n, n_inputs)``,
    ``B_road (n, substeps + 1, 6)``, ``b_offset (n,)``; ``state_names`` (the plant's, then the
    filters'), ``pressure_index``, ``spool_index``, ``h`` (s).

    >>> d = DiscreteTandem(TandemPlant(80 / 3.6))
    >>> d.Ad.shape, d.B_road.shape
    ((40, 40), (40, 5, 6))
    """

    def __init__(
        self,
        plant: TandemPlant,
        dt: float = DEFAULT_DT,
        substeps: int = DEFAULT_SUBSTEPS,
        hold: str = DEFAULT_HOLD,
        filters: WeightingFilters | None = None,
    ) -> None:
        if not isinstance(plant, TandemPlant):
            raise ValueError(f"plant must be a TandemPlant, got {plant!r}")
        if filters is not None and not isinstance(filters, WeightingFilters):
            raise ValueError(f"filters must be WeightingFilters or None, got {filters!r}")
        self.plant = plant
        self.dt = check_real("dt", dt, *DT_RANGE)
        self.substeps = check_substeps(substeps)
        self.hold = _check_hold(hold)
        self.filters = filters
        self.h = self.dt / self.substeps
        if filters is not None:
            A, B1, B2, offset = augment(plant, filters)
            self.state_names: tuple[str, ...] = (*plant.state_names, *filters.state_names)
        else:
            A, B1, B2, offset = plant.A, plant.B1, plant.B2, plant.contact_offset
            self.state_names = plant.state_names
        held = np.column_stack([B1[:, _DELTA], B2, offset])
        self.Ad, Bh, self.B_road = road_hold(
            A, held, B1[:, _ROAD], B1[:, _RATE], self.dt, self.substeps, self.hold
        )
        nu = plant.n_inputs
        self.B_delta = Bh[:, 0].copy()
        self.B_current = Bh[:, 1 : 1 + nu].copy()
        self.b_offset = Bh[:, 1 + nu].copy()
        self.pressure_index = plant.pressure_index
        self.spool_index = plant.spool_index
        self._contacts: dict[tuple[int, ...], DiscreteTandem] = {}

    @property
    def n_states(self) -> int:
        return self.Ad.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B_current.shape[1]

    @property
    def output_names(self) -> tuple[str, ...]:
        """The plant's outputs and, with filters, the weighted signals ``aw_<axis>``."""
        extra = self.filters.output_names if self.filters is not None else ()
        return (*self.plant.output_names, *extra)

    def output_map(self, names: Sequence[str] | str) -> OutputMap:
        """The named outputs after a step (:class:`OutputMap`).

        :param names: plant outputs (:meth:`TandemPlant.output_matrix`) or ``aw_<axis>``.
        :raises ValueError: on an unknown name.
        """
        names = (names,) if isinstance(names, str) else tuple(names)
        n, nu, ns = self.n_states, self.n_inputs, self.substeps
        m = len(names)
        C, D_delta = np.zeros((m, n)), np.zeros(m)
        D_current, D_road, d0 = np.zeros((m, nu)), np.zeros((m, ns + 1, 6)), np.zeros(m)
        filt = self.filters.output_names if self.filters is not None else ()
        plain = [k for k, name in enumerate(names) if name not in filt]
        self.plant.output_rows([names[k] for k in plain])  # raises on an unknown name
        if plain:
            sel = [names[k] for k in plain]
            Cp, D1, D2 = self.plant.output_matrix(sel)
            C[plain, : self.plant.n_states] = Cp
            D_delta[plain] = D1[:, _DELTA]
            D_current[plain] = D2
            D_road[plain, ns] = D1[:, _ROAD]
            if self.hold == "foh":  # the rate: the slope of the last sub-step
                D_road[plain, ns] += D1[:, _RATE] / self.h
                D_road[plain, ns - 1] -= D1[:, _RATE] / self.h
            elif np.abs(D1[:, _RATE]).max(initial=0.0) > 0:
                raise ValueError(
                    f"outputs {sel} feed the road rate through, which a zero-order hold "
                    f"does not define"
                )
            d0[plain] = self.plant.output_offset(sel)
        for k, name in enumerate(names):
            if name in filt:
                assert self.filters is not None
                row = self.filters.output_names.index(name)
                C[k, self.plant.n_states :] = self.filters.C[row]
        return OutputMap(names, C, D_delta, D_current, D_road, d0)

    # ------------------------------------------------------------------ stepping
    def step(
        self,
        x: NDArray[np.float64],
        delta: NDArray[np.float64] | float,
        current: NDArray[np.float64] | None,
        knots: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """The next state(s): the reference of the fused product (batched over a leading axis).

        :param x: ``(n,)`` or ``(N, n)``.
        :param delta: steer angle held over the step (rad), scalar or ``(N,)``.
        :param current: currents held over the step (A), ``(n_inputs,)``/``(N, n_inputs)`` or
            ``None`` (zero).
        :param knots: the step's road knots (m), ``(substeps + 1, 6)`` or ``(N, substeps + 1, 6)``.
        """
        out = x @ self.Ad.T + np.multiply.outer(np.asarray(delta, float), self.B_delta)
        out = out + np.tensordot(knots, self.B_road, axes=([-2, -1], [1, 2]))
        out = out + self.b_offset
        if current is not None and self.n_inputs:
            out = out + np.asarray(current, float) @ self.B_current.T
        return out

    def outputs(
        self,
        omap: OutputMap,
        x_next: NDArray[np.float64],
        delta_next: NDArray[np.float64] | float,
        current: NDArray[np.float64] | None,
        knots: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """The outputs of ``omap`` after a step (batched like :meth:`step`)."""
        y = x_next @ omap.C.T + np.multiply.outer(np.asarray(delta_next, float), omap.D_delta)
        y = y + np.tensordot(knots, omap.D_road, axes=([-2, -1], [1, 2])) + omap.d_offset
        if current is not None and self.n_inputs:
            y = y + np.asarray(current, float) @ omap.D_current.T
        return y

    def settle(self, road: RoadTable, lead_steps: int) -> NDArray[np.float64]:
        """The state at ``t = 0`` after ``lead_steps`` control steps on the road before it, with
        zero current and no steering (the lead-in is the end of the road's period), from rest.

        What an episode starts from, so that the ride is stationary from its first step.

        :param road: the episode's road (same ``substeps``).
        :param lead_steps: control steps of lead-in, at least 0.
        """
        self._check_road(road)
        if isinstance(lead_steps, bool) or not isinstance(lead_steps, (int, np.integer)):
            raise ValueError(f"lead_steps must be an integer, got {lead_steps!r}")
        if lead_steps < 0:
            raise ValueError(f"lead_steps must be >= 0, got {lead_steps!r}")
        x = np.zeros(self.n_states)
        for knots in road.steps(-int(lead_steps), int(lead_steps)):
            x = self.step(x, 0.0, None, knots)
        return x

    def simulate(
        self,
        road: RoadTable,
        steps: int,
        outputs: Sequence[str] = (),
        *,
        x0: NDArray[np.float64] | None = None,
        steering: NDArray[np.float64] | None = None,
        currents: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The linear plant over ``steps`` control steps from ``t = 0`` (no relief, no stops).

        :param road: the road (same ``substeps``).
        :param steps: number of steps.
        :param outputs: names of outputs recorded after each step.
        :param x0: state at ``t = 0`` (default rest; see :meth:`settle`).
        :param steering: steer angle (rad) at the control instants, ``(steps + 1,)``: held over
            step k, and the output's instant for ``k + 1``; default zero.
        :param currents: ``(steps, n_inputs)`` held over each step (A); default zero.
        :returns: the states ``(steps + 1, n)`` and the outputs ``(steps, len(outputs))``.
        """
        self._check_road(road)
        delta = np.zeros(steps + 1) if steering is None else np.asarray(steering, float)
        if delta.shape != (steps + 1,):
            raise ValueError(f"steering must have shape {(steps + 1,)}, got {delta.shape}")
        if currents is not None:
            currents = np.asarray(currents, float)
            if currents.shape != (steps, self.n_inputs):
                raise ValueError(
                    f"currents must have shape {(steps, self.n_inputs)}, got {currents.shape}"
                )
        omap = self.output_map(outputs)
        X = np.zeros((steps + 1, self.n_states))
        if x0 is not None:
            X[0] = x0
        Y = np.zeros((steps, len(omap.names)))
        knots = road.steps(0, steps)
        for k in range(steps):
            i_k = None if currents is None else currents[k]
            X[k + 1] = self.step(X[k], delta[k], i_k, knots[k])
            if omap.names:
                Y[k] = self.outputs(omap, X[k + 1], delta[k + 1], i_k, knots[k])
        return X, Y

    def _check_road(self, road: RoadTable) -> None:
        if not isinstance(road, RoadTable):
            raise ValueError(f"road must be a RoadTable, got {road!r}")
        if road.substeps != self.substeps or not np.isclose(road.h, self.h, rtol=1e-12):
            raise ValueError(
                f"road has {road.substeps} knots per step of {road.h * road.substeps:g} s, the "
                f"plant {self.substeps} per {self.dt:g} s"
            )

    def contact(self, contact: Sequence[int]) -> DiscreteTandem:
        """The step of a bump-stop contact mode (:meth:`TandemPlant.bump_stop_contact`), built
        on first use and cached."""
        plant, _ = self.plant.bump_stop_contact(contact)
        key = plant.contact
        if plant is self.plant:
            return self
        if key not in self._contacts:
            self._contacts[key] = DiscreteTandem(
                plant, self.dt, self.substeps, self.hold, self.filters
            )
        return self._contacts[key]

    def __repr__(self) -> str:
        return (
            f"DiscreteTandem({self.plant!r}, dt={self.dt:g} s, substeps={self.substeps}, "
            f"hold={self.hold!r}, states={self.n_states})"
        )


def discretize(
    plant: TandemPlant,
    dt: float = 0.02,
    substeps: int | None = None,
    hold: str | None = None,
    filters: WeightingFilters | None = None,
) -> DiscreteTandem:
    """The exact step of ``plant`` at ``dt`` (:class:`DiscreteTandem`), cached on the plant per
    argument set, like :meth:`truckroll_env.model.TruckModel.discretize`.

    :param dt: control period (s).
    :param substeps: road knots per step (default the measured :data:`DEFAULT_SUBSTEPS`).
    :param hold: the road's hold (default :data:`DEFAULT_HOLD`, first order).
    :param filters: :class:`~truckroll_env.tandem.comfort.WeightingFilters` to append, or ``None``.
    """
    substeps = DEFAULT_SUBSTEPS if substeps is None else substeps
    hold = DEFAULT_HOLD if hold is None else hold
    key = (dt, substeps, hold, None if filters is None else filters.axes)
    cache = plant.__dict__.setdefault("_discrete", {})
    if key not in cache:
        cache[key] = DiscreteTandem(plant, dt, substeps, hold, filters)
    return cache[key]
