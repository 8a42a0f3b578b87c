"""ISO 2631-1 comfort at the driver's seat of the tandem truck, in the time domain, step by step.

The weightings are those of :mod:`truckroll_env.ride.comfort` (ISO 2631-1:1997 Annex A, the same
analog sections :func:`~truckroll_env.ride.comfort.weighting_sections`), realised as continuous
state-space filters and appended to the plant's states (:func:`augment`), so that the step of
:class:`~truckroll_env.tandem.discrete.DiscreteTandem` advances truck and filters together,
exactly: the weighted accelerations are states, sampled at each control step without aliasing
the seat acceleration first.

Axes at the seat (:data:`AXES`): ``x`` and ``y`` with ``W_d``, ``z`` with ``W_k`` (factors 1,
as :mod:`truckroll_env.ride.comfort`), and roll with ``W_e`` and the seat-surface rotational
factor ``k_rx = 0.63 m/rad`` (ISO 2631-1:1997 s.8.2.3, comfort; recalled). The total value is
``a_v = sqrt(sum_k (k_k a_wk)^2)``, the r.m.s. ``a_wk`` over the samples taken
(:class:`ComfortMeter`). The seat reads ``a_x - g theta``, ``a_y + g phi``, ``a_z`` as a
body-fixed accelerometer does.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import control
import numpy as np
from numpy.typing import NDArray

from truckroll_env.ride import road as iso8608
from truckroll_env.ride.comfort import weighted_rms_frequency_domain, weighting_sections
from truckroll_env.tandem.plant import ROAD_NAMES, TandemPlant

__all__ = [
    "AXES",
    "Axis",
    "WeightingFilters",
    "weighting_system",
    "augment",
    "ComfortMeter",
    "comfort_frequency_domain",
]


@dataclasses.dataclass(frozen=True)
class Axis:
    """One axis of the comfort total.

    :param output: the plant output weighted (m/s^2, or rad/s^2 for rotations).
    :param kind: the ISO 2631-1 weighting, ``"k"``, ``"d"`` or ``"e"``.
    :param factor: the multiplying factor ``k`` (1, or m/rad for rotations).
    """

    output: str
    kind: str
    factor: float


#: the axes of the total value, by name
AXES: dict[str, Axis] = {
    "x": Axis("seat_x", "d", 1.0),
    "y": Axis("seat_y", "d", 1.0),
    "z": Axis("seat_z", "k", 1.0),
    "roll": Axis("seat_roll", "e", 0.63),
}


def weighting_system(kind: str) -> control.StateSpace:
    """The ISO 2631-1 weighting ``kind`` as a continuous state-space system (rad/s).

    The cascade of :func:`~truckroll_env.ride.comfort.weighting_sections`, each second-order
    section realised by python-control; strictly proper (the 100 Hz band limit), ``D = 0``.

    :param kind: ``"k"``, ``"d"`` or ``"e"``.
    """
    sys: control.StateSpace | None = None
    for b, a in weighting_sections(kind):
        sec = control.tf2ss(b, a)
        sys = sec if sys is None else control.series(sys, sec)
    assert sys is not None
    if np.abs(sys.D).max() != 0:
        raise AssertionError(f"weighting {kind!r} must be strictly proper")
    return sys


def _check_axes(axes: Sequence[str]) -> tuple[str, ...]:
    if isinstance(axes, str) or not axes:
        raise ValueError(f"axes must be a non-empty sequence of {sorted(AXES)}, got {axes!r}")
    bad = [a for a in axes if a not in AXES]
    if bad or len(set(axes)) != len(axes):
        raise ValueError(f"axes must be distinct names among {sorted(AXES)}, got {axes!r}")
    return tuple(axes)


class WeightingFilters:
    """The weighting filters of the comfort axes, block diagonal: ``x_f' = A x_f + B s``.

    ``s`` are the seat signals of the axes (the plant outputs :attr:`Axis.output`), the outputs
    ``C x_f`` the weighted signals, named ``aw_<axis>`` (m/s^2; rad/s^2 for roll).

    :param axes: the axes (default all of :data:`AXES`).
    """

    def __init__(self, axes: Sequence[str] = tuple(AXES)) -> None:
        self.axes = _check_axes(axes)
        blocks = [weighting_system(AXES[a].kind) for a in self.axes]
        sizes = [b.nstates for b in blocks]
        n = sum(sizes)
        self.A = np.zeros((n, n))
        self.B = np.zeros((n, len(blocks)))
        self.C = np.zeros((len(blocks), n))
        names: list[str] = []
        start = 0
        for k, (axis, blk) in enumerate(zip(self.axes, blocks, strict=True)):
            sl = slice(start, start + blk.nstates)
            self.A[sl, sl] = blk.A
            self.B[sl, k] = np.asarray(blk.B)[:, 0]
            self.C[k, sl] = np.asarray(blk.C)[0]
            names += [f"W{AXES[axis].kind}_{axis}_{j}" for j in range(blk.nstates)]
            start += blk.nstates
        self.state_names: tuple[str, ...] = tuple(names)
        self.output_names: tuple[str, ...] = tuple(f"aw_{a}" for a in self.axes)
        self.inputs: tuple[str, ...] = tuple(AXES[a].output for a in self.axes)
        self.factors = np.array([AXES[a].factor for a in self.axes])

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def __repr__(self) -> str:
        return f"WeightingFilters(axes={self.axes}, states={self.n_states})"


def augment(
    plant: TandemPlant, filters: WeightingFilters
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The plant with the weighting filters appended: ``[x, x_f]' = A x + B1 d + B2 u + c``.

    The filters are driven by the plant's seat outputs ``s = C_s x + D1_s d + D2_s u``.

    :returns: ``(A, B1, B2, offset)`` of the augmented system (the offset is the plant's
        contact offset, zero on the filter states).
    """
    Cs, D1s, D2s = plant.output_matrix(filters.inputs)
    n, nf = plant.n_states, filters.n_states
    A = np.zeros((n + nf, n + nf))
    A[:n, :n] = plant.A
    A[n:, :n] = filters.B @ Cs
    A[n:, n:] = filters.A
    B1 = np.vstack([plant.B1, filters.B @ D1s])
    B2 = np.vstack([plant.B2, filters.B @ D2s])
    offset = np.zeros(n + nf)
    offset[:n] = plant.contact_offset
    # in a bump-stop contact mode the seat accelerations carry the stop's preload too
    offset[n:] = filters.B @ plant.output_offset(filters.inputs)
    return A, B1, B2, offset


class ComfortMeter:
    """Running weighted r.m.s. per axis and the total value, for ``N`` trucks at once.

    Feed it the weighted signals ``aw`` (:attr:`WeightingFilters.output_names`) of each sample
    (after each control step); it keeps their running sum of squares. Samples at a fixed period
    of a stationary signal estimate its mean square without bias.

    :param filters: the filters whose outputs are fed (axes and factors).
    :param num: number of trucks ``N``.
    """

    def __init__(self, filters: WeightingFilters, num: int = 1) -> None:
        if isinstance(num, bool) or not isinstance(num, (int, np.integer)) or num < 1:
            raise ValueError(f"num must be a positive integer, got {num!r}")
        self.factors = filters.factors
        self.axes = filters.axes
        self.sum_squares = np.zeros((int(num), len(self.axes)))
        self.count = np.zeros(int(num), dtype=np.int64)

    def reset(self, indices: Sequence[int] | NDArray[np.intp] | None = None) -> None:
        """Forget the samples of the trucks ``indices`` (default all)."""
        idx = slice(None) if indices is None else np.asarray(indices, dtype=np.intp)
        self.sum_squares[idx] = 0.0
        self.count[idx] = 0

    def update(self, aw: NDArray[np.float64]) -> None:
        """Add one sample per truck.

        :param aw: ``(N, n_axes)`` weighted signals (SI units).
        :raises ValueError: on a wrong shape or a non-finite value.
        """
        aw = np.asarray(aw, float)
        if aw.shape != self.sum_squares.shape:
            raise ValueError(f"aw must have shape {self.sum_squares.shape}, got {aw.shape}")
        if not np.all(np.isfinite(aw)):
            raise ValueError("aw must be finite")
        self.sum_squares += aw * aw
        self.count += 1

    @property
    def a_w(self) -> NDArray[np.float64]:
        """``(N, n_axes)``: r.m.s. of each axis so far (0 before the first sample)."""
        return np.sqrt(self.sum_squares / np.maximum(self.count, 1)[:, None])

    @property
    def a_v(self) -> NDArray[np.float64]:
        """``(N,)``: total value ``sqrt(sum (k a_w)^2)`` (m/s^2)."""
        return np.sqrt(((self.a_w * self.factors) ** 2).sum(axis=1))


def comfort_frequency_domain(
    plant: TandemPlant,
    road_class: str,
    correlation: float = 0.0,
    axes: Sequence[str] = tuple(AXES),
    *,
    band: tuple[float, float] = iso8608.ISO_BAND,
    n_freq: int = 4000,
) -> dict[str, float]:
    """Weighted r.m.s. per axis and the total ``a_v`` from the road PSD (zero current).

    The frequency-domain route of :func:`truckroll_env.ride.comfort.comfort_frequency_domain`
    (:func:`~truckroll_env.ride.comfort.weighted_rms_frequency_domain`), on this plant's seat
    outputs: the valves closed for a plant with actuators.

    :param plant: the plant (its speed sets the road's time scale and the wheelbase delays).
    :param road_class: ISO 8608 class ``"A"``-``"H"``.
    :param correlation: left/right correlation in [0, 1].
    :param axes: the axes (default all).
    :param band: spatial-frequency band (cycle/m).
    :param n_freq: frequency grid points.
    :returns: ``{axis: a_w}`` (SI; roll in rad/s^2) and ``"a_v"`` (m/s^2, with the factors).
    """
    axes = _check_axes(axes)
    iso8608.class_gd0(road_class)
    sys = plant.system([AXES[a].output for a in axes], ROAD_NAMES)
    rms = weighted_rms_frequency_domain(
        sys, plant.truck, plant.speed, road_class, correlation, [AXES[a].kind for a in axes],
        band=band, n_freq=n_freq,
    )  # fmt: skip
    out = dict(zip(axes, rms, strict=True))
    out["a_v"] = float(np.sqrt(sum((AXES[a].factor * out[a]) ** 2 for a in axes)))
    return out
