"""The road of a tandem-truck episode: ISO 8608 profiles on the six wheel paths, as a table.

Per episode, from an explicit :class:`numpy.random.Generator` (same generator state, same road):
the ISO 8608 class, drawn uniformly from a documented range of classes (default ``B``-``C``, the
classes of the issue's suite), then the random phases of the left track and of an independent
one, synthesised by :func:`truckroll_env.ride.road.profile_pair` (the road of the ride analysis,
``docs/ride.md`` s.5): right track ``rho left + sqrt(1 - rho^2) independent`` (constant
coherence ``rho``, default 0 as there), each rear axle on the front track delayed by its distance
behind the front axle, ``x_i / U`` (an exact fractional delay of the line spectrum).

The table holds the elevations at the knots ``t_j = j h`` of the internal grid
(``h = dt / substeps``, the step of :class:`~truckroll_env.tandem.discrete.DiscreteTandem`),
spatial step ``U h``, over one period of the synthesised profile: ``period`` seconds, a whole
number of control steps (default the env's episode, 12.5 s). The profile is periodic, so the
table serves any number of steps (knot ``j`` is row ``j mod N``), and the lead-in before
``t = 0`` that settles the truck on it is the end of the period.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from truckroll_env.manoeuvres import DEFAULT_DT, EPISODE_SECONDS
from truckroll_env.model import check_speed
from truckroll_env.ride import road as iso8608
from truckroll_env.ride.params import AXLES, TandemTruckParams
from truckroll_env.simulation import DT_RANGE, check_real

__all__ = ["CLASS_ORDER", "DEFAULT_CLASSES", "RoadTable", "draw_road", "class_range"]

CLASS_ORDER = "ABCDEFGH"
#: the classes drawn per episode by default (inclusive range)
DEFAULT_CLASSES: tuple[str, str] = ("B", "C")


def class_range(classes: Any) -> tuple[str, ...]:
    """The ISO 8608 classes of an inclusive range ``(low, high)``, e.g. ``("B", "C")``.

    :raises ValueError: on an unknown class or ``low`` after ``high``.
    """
    if isinstance(classes, (str, bytes)) or not isinstance(classes, Sequence) or len(classes) != 2:
        raise ValueError(f"road classes must be a (low, high) pair of A-H, got {classes!r}")
    for c in classes:
        iso8608.class_gd0(c)  # raises on an unknown class
    lo, hi = (str(c).strip().upper() for c in classes)
    if CLASS_ORDER.index(lo) > CLASS_ORDER.index(hi):
        raise ValueError(f"road classes must satisfy low <= high, got {classes!r}")
    return tuple(CLASS_ORDER[CLASS_ORDER.index(lo) : CLASS_ORDER.index(hi) + 1])


@dataclasses.dataclass(frozen=True, eq=False)
class RoadTable:
    """One episode's road: elevations of the six wheel paths at the knots ``t_j = j h``.

    :param knots: ``(N, 6)`` elevations (m), paths in :data:`~truckroll_env.ride.model.WHEEL_PATHS`
        order; periodic: knot ``j`` is row ``j mod N``.
    :param h: knot spacing (s).
    :param substeps: knots per control step (``dt = substeps h``).
    :param speed: the speed it was laid out for (m/s).
    :param road_class: ISO 8608 class.
    :param correlation: left/right coherence ``rho``.
    """

    knots: NDArray[np.float64]
    h: float
    substeps: int
    speed: float
    road_class: str
    correlation: float

    @property
    def period(self) -> float:
        """Length of the table in time (s)."""
        return self.knots.shape[0] * self.h

    @property
    def period_steps(self) -> int:
        """Control steps per period."""
        return self.knots.shape[0] // self.substeps

    def steps(self, first: int, count: int) -> NDArray[np.float64]:
        """The knots of control steps ``first .. first + count - 1``: ``(count, substeps + 1, 6)``.

        Step ``k`` runs from knot ``k substeps`` to ``(k + 1) substeps`` (both ends); negative
        steps are the lead-in (the end of the period).

        :param first: first step (any integer).
        :param count: number of steps, at least 0.
        """
        if count < 0:
            raise ValueError(f"count must be >= 0, got {count!r}")
        n = self.substeps
        j = (first + np.arange(count))[:, None] * n + np.arange(n + 1)[None, :]
        return self.knots[j % self.knots.shape[0]]

    def at_steps(self, first: int, count: int) -> NDArray[np.float64]:
        """Elevations at the control instants ``first .. first + count - 1``: ``(count, 6)``."""
        j = (first + np.arange(count)) * self.substeps
        return self.knots[j % self.knots.shape[0]]


def draw_road(
    rng: np.random.Generator,
    speed: float,
    *,
    dt: float = DEFAULT_DT,
    substeps: int = 4,
    period: float = EPISODE_SECONDS,
    classes: tuple[str, str] = DEFAULT_CLASSES,
    road_class: str | None = None,
    correlation: float = 0.0,
    truck: TandemTruckParams | None = None,
    band: tuple[float, float] = iso8608.ISO_BAND,
) -> RoadTable:
    """Draw an episode's road from ``rng``: the class (unless given), then the phases.

    :param rng: the generator (all randomness).
    :param speed: forward speed (m/s): spatial step ``speed h``.
    :param dt: control period (s).
    :param substeps: knots per control step (the internal step is ``dt / substeps``).
    :param period: length of the table (s), rounded up to whole control steps; default the
        env's episode.
    :param classes: inclusive ``(low, high)`` range of ISO 8608 classes drawn uniformly.
    :param road_class: a fixed class instead (the draw is still made, so a fixed class leaves
        the phases of the same seed unchanged).
    :param correlation: left/right coherence ``rho`` in [0, 1].
    :param truck: the truck (axle positions; default the reference truck).
    :param band: spatial-frequency band kept (cycle/m); lines above the table's Nyquist
        frequency ``1 / (2 speed h)`` are absent.
    :raises ValueError: on a bad value, naming it.
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {rng!r}")
    U = check_speed(speed)
    dt = check_real("dt", dt, *DT_RANGE)
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    period = check_real("period", period, dt, 3600.0)
    pool = class_range(classes)
    rho = iso8608.check_correlation(correlation)
    truck = truck if truck is not None else TandemTruckParams()
    if not isinstance(truck, TandemTruckParams):
        raise ValueError(f"truck must be a TandemTruckParams, got {truck!r}")
    drawn = pool[int(rng.integers(len(pool)))]
    if road_class is not None:
        iso8608.class_gd0(road_class)
        drawn = road_class.strip().upper()
    n_steps = math.ceil(period / dt - 1e-9)
    h = dt / int(substeps)
    N = n_steps * int(substeps)
    shifts = tuple(truck.axle_x(i) for i in AXLES)
    # the profile has exactly N samples at spacing U h: length N U h
    _, left, right = iso8608.profile_pair(
        N * U * h, U * h, drawn, rho, rng, shifts=shifts, band=band
    )
    if left.shape[1] != N:
        raise AssertionError(f"profile has {left.shape[1]} samples, expected {N}")
    knots = np.empty((N, 6))
    knots[:, 0::2] = left.T
    knots[:, 1::2] = right.T
    knots.setflags(write=False)
    return RoadTable(knots, h, int(substeps), U, drawn, rho)
