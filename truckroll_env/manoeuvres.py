"""Steering manoeuvres: named, parameterised front-wheel angle profiles ``delta_f(t)``.

A manoeuvre is a unit profile of the time since its onset ``tau = t - onset`` (s), signed by its
``direction`` (+1 or -1: the sign of the first turn) and scaled by its ``amplitude`` (rad, the peak
``|delta_f|``: every unit profile peaks at exactly 1). It is zero before the onset and from its
``end_time = onset + shape.duration`` on: every manoeuvre completes. Its shape parameters live in a
small frozen dataclass per profile (:class:`DlcShape`, ...); ``shape=None`` means the nominal shape
below, the profile of the earlier, fixed manoeuvres.

========== ==================================================================================
name       unit profile (nominal shape)
========== ==================================================================================
dlc        double lane change: one full sine of period ``period`` (2.5 s), ``hold`` straight
           (1 s), then the inverse sine of period ``second_period`` (2.5 s) and relative
           amplitude ``second_ratio`` (1)
slc        single lane change: one full sine of period ``period`` (2.5 s)
step       step steer (J-turn): ramp to 1 in ``ramp`` (0.25 s), hold ``hold`` (3 s), ramp back
           to 0 in ``ramp``
fishhook   ramp to 1 in ``ramp`` (0.25 s), hold ``dwell`` (0.25 s), ramp to ``-second_ratio``
           in ``reversal_ramp`` (0.5 s), hold ``hold`` (3 s), back to 0 in ``reversal_ramp``
sine_dwell sine of ``frequency`` (0.7 Hz), held ``dwell`` (0.5 s) at its second (negative)
           peak, then its last quarter back to 0
random     band-limited random steering: ``components`` (8) sinusoids with frequencies
           uniform on ``[band_low, band_high]`` (0.2-1.0 Hz), random phases, weights
           ``~ 1/f``; faded in and out linearly over ``RANDOM_FADE`` (1 s) within a length of
           ``duration`` (7 s); its sign is set so that it first turns towards ``direction``
========== ==================================================================================

Where a ratio exceeds 1 the profile is rescaled so that its larger part peaks at 1 (the amplitude
is always the peak steering). :func:`draw_shape` draws every parameter uniformly within the range
a driver produces (integers for ``components``); :func:`draw_onset` and :func:`draw_direction`
draw the onset (uniform on ``ONSET_RANGE``, 0.5-3 s) and the direction (even odds), and
:func:`draw_manoeuvre` draws all three. Shapes outside their ranges are rejected, so that
:data:`LATEST_END_TIME` (10.5 s) bounds the end of every valid manoeuvre.

========================== ============ ========== =============================================
parameter                  range        nominal    source
========================== ============ ========== =============================================
onset (all)                0.5-3 s      1 s        assumed (a driver's reaction, unknown to the controller)
dlc ``period``             1.5-3 s      2.5 s      assumed: the ISO 3888-1 track's 30 m transition
                                                   takes 1.1-1.8 s at 60-100 km/h; a truck's
                                                   evasive lane change is slower
dlc ``hold``               0-1.5 s      1 s        ISO 3888-1's 25 m middle lane is 0.9-1.5 s at
                                                   60-100 km/h; 0 (back to back, ISO 3888-2-like)
                                                   assumed
dlc ``second_period``      1.5-3 s      2.5 s      as ``period``
dlc ``second_ratio``       0.7-1.3      1          assumed (the return is a lane change of its own
                                                   amplitude; the lateral offsets follow from the
                                                   periods and the calibrated amplitude)
slc ``period``             1.5-3 s      2.5 s      as the dlc's
step ``ramp``              0.15-0.5 s   0.25 s     assumed (a fast handwheel ramp)
step ``hold``              3 s (fixed)  3 s        assumed: over two periods of the 0.72 Hz
                                                   passive roll mode, so the peak is reached
                                                   during the hold, not at the episode's end
fishhook ``ramp``          0.15-0.5 s   0.25 s     NHTSA fishhook (rollover NCAP, 2003): both
                                                   ramps at a 720 deg/s handwheel rate; the times
                                                   depend on the handwheel amplitude: assumed
fishhook ``dwell``         0-0.5 s      0.25 s     NHTSA times the reversal by roll-rate
                                                   feedback; range assumed
fishhook ``reversal_ramp`` 0.3-1 s      0.5 s      twice the ramp at the same rate (NHTSA);
                                                   range assumed
fishhook ``second_ratio``  0.7-1.3      1          NHTSA: equal and opposite (1); range assumed
fishhook ``hold``          1-3 s        3 s        NHTSA: 3 s; shorter holds assumed
sine_dwell ``frequency``   0.5-1 Hz     0.7 Hz     FMVSS 126 S7.9 (49 CFR 571.126): 0.7 Hz; range
                                                   assumed
sine_dwell ``dwell``       0-1 s        0.5 s      FMVSS 126: 0.5 s; range assumed
random ``band_low``        0.1-0.3 Hz   0.2 Hz     assumed
random ``band_high``       0.6-1.2 Hz   1.0 Hz     assumed (drivers steer mostly below 1 Hz)
random ``components``      4-12         8          assumed
random ``duration``        4-7 s        7 s        assumed (includes the 1 s fades)
========================== ============ ========== =============================================

The speed (m/s) is part of a manoeuvre because its severity depends on it: the env picks the
amplitude for a given speed so that the uncontrolled truck reaches a target load transfer.
numpy only; SI units (rad, s, m/s, Hz).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from typing import ClassVar, Union

import numpy as np

ONSET = 1.0  # s, the nominal onset (straight running before the manoeuvre)
ONSET_RANGE = (0.5, 3.0)  # s, drawn onsets (assumed); a given onset may be anywhere in [0, 3]
MAX_ONSET = ONSET_RANGE[1]
DIRECTIONS = (1, -1)  # the sign of the first turn

# nominal shape values (the earlier fixed manoeuvres)
LANE_CHANGE_PERIOD = 2.5  # s
DLC_HOLD = 1.0  # s
RAMP = 0.25  # s, step-steer and fishhook ramp time
STEP_HOLD = 3.0  # s, assumed (see the module docstring)
SINE_DWELL_FREQ = 0.7  # Hz, FMVSS 126
DWELL = 0.5  # s, FMVSS 126
RANDOM_BAND = (0.2, 1.0)  # Hz
RANDOM_COMPONENTS = 8
RANDOM_DURATION = 7.0  # s, from the onset to the end of the fade-out
RANDOM_FADE = 1.0  # s, linear fade-in and fade-out of the random profile
_RANDOM_GRID = 0.005  # s, grid on which the random profile's peak is bracketed before refinement


def _sine_period(tau: np.ndarray, start: float, period: float) -> np.ndarray:
    s = tau - start
    return np.where((s >= 0) & (s < period), np.sin(2 * np.pi * s / period), 0.0)


def _ramp(tau: np.ndarray, start: float, duration: float) -> np.ndarray:
    return np.clip((tau - start) / duration, 0.0, 1.0)


class _Shape:
    """Common behaviour of the shape dataclasses: validated ranges, uniform draws, durations."""

    #: field name -> (low, high), the range a driver produces (SI units).
    RANGES: ClassVar[dict[str, tuple[float, float]]] = {}
    #: fields drawn as integers.
    INTEGER_FIELDS: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        for name, (low, high) in self.RANGES.items():
            value = getattr(self, name)
            if name in self.INTEGER_FIELDS:
                valid = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
            else:
                valid = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(
                    value, bool
                )
                valid = valid and math.isfinite(value)
            if not (valid and low <= value <= high):
                kind = "an integer" if name in self.INTEGER_FIELDS else "a number"
                raise ValueError(
                    f"{type(self).__name__}.{name} must be {kind} in [{low:g}, {high:g}], "
                    f"got {value!r}"
                )

    @classmethod
    def draw(cls, rng: np.random.Generator) -> _Shape:
        """Every parameter uniform on its range, drawn in field order (fixed ones not drawn)."""
        values: dict[str, float | int] = {}
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            low, high = cls.RANGES[f.name]
            if low == high:
                values[f.name] = type(f.default)(low)
            elif f.name in cls.INTEGER_FIELDS:
                values[f.name] = int(rng.integers(int(low), int(high) + 1))
            else:
                values[f.name] = float(rng.uniform(low, high))
        return cls(**values)

    @classmethod
    def longest(cls) -> _Shape:
        """The shape of the longest duration within the ranges (a corner: durations are monotone)."""
        names = list(cls.RANGES)
        corners = (
            cls(**{n: type(getattr(cls(), n))(v) for n, v in zip(names, values, strict=True)})
            for values in itertools.product(*(cls.RANGES[n] for n in names))
        )
        return max(corners, key=lambda s: s.duration)

    @property
    def duration(self) -> float:
        """Time (s) from the onset until the steering is back to rest for good."""
        raise NotImplementedError

    def unit(self, tau: np.ndarray) -> np.ndarray:
        """The unit profile (peak 1, first turn positive) at times ``tau`` (s) since the onset."""
        raise NotImplementedError


def _ratio_levels(ratio: float) -> tuple[float, float]:
    """Levels of the first and second part, so that the larger one is 1."""
    scale = max(1.0, ratio)
    return 1.0 / scale, ratio / scale


@dataclass(frozen=True)
class DlcShape(_Shape):
    """Double lane change: sine of ``period`` (s), ``hold`` (s), inverse sine of ``second_period``
    (s) with relative amplitude ``second_ratio``."""

    period: float = LANE_CHANGE_PERIOD
    hold: float = DLC_HOLD
    second_period: float = LANE_CHANGE_PERIOD
    second_ratio: float = 1.0

    RANGES: ClassVar[dict[str, tuple[float, float]]] = {
        "period": (1.5, 3.0),
        "hold": (0.0, 1.5),
        "second_period": (1.5, 3.0),
        "second_ratio": (0.7, 1.3),
    }

    @property
    def duration(self) -> float:
        return self.period + self.hold + self.second_period

    def unit(self, tau: np.ndarray) -> np.ndarray:
        first, second = _ratio_levels(self.second_ratio)
        start = self.period + self.hold
        return first * _sine_period(tau, 0.0, self.period) - second * _sine_period(
            tau, start, self.second_period
        )


@dataclass(frozen=True)
class SlcShape(_Shape):
    """Single lane change: one full sine of ``period`` (s)."""

    period: float = LANE_CHANGE_PERIOD

    RANGES: ClassVar[dict[str, tuple[float, float]]] = {"period": (1.5, 3.0)}

    @property
    def duration(self) -> float:
        return self.period

    def unit(self, tau: np.ndarray) -> np.ndarray:
        return _sine_period(tau, 0.0, self.period)


@dataclass(frozen=True)
class StepShape(_Shape):
    """Step steer: ramp to 1 in ``ramp`` (s), hold ``hold`` (s, fixed), ramp back in ``ramp``."""

    ramp: float = RAMP
    hold: float = STEP_HOLD

    RANGES: ClassVar[dict[str, tuple[float, float]]] = {
        "ramp": (0.15, 0.5),
        "hold": (STEP_HOLD, STEP_HOLD),
    }

    @property
    def duration(self) -> float:
        return 2 * self.ramp + self.hold

    def unit(self, tau: np.ndarray) -> np.ndarray:
        release = self.ramp + self.hold
        return _ramp(tau, 0.0, self.ramp) - _ramp(tau, release, self.ramp)


@dataclass(frozen=True)
class FishhookShape(_Shape):
    """Fishhook: ramp to 1 in ``ramp`` (s), ``dwell`` (s), ramp to ``-second_ratio`` in
    ``reversal_ramp`` (s), ``hold`` (s), back to 0 in ``reversal_ramp``."""

    ramp: float = RAMP
    dwell: float = RAMP
    reversal_ramp: float = 2 * RAMP
    second_ratio: float = 1.0
    hold: float = 3.0

    RANGES: ClassVar[dict[str, tuple[float, float]]] = {
        "ramp": (0.15, 0.5),
        "dwell": (0.0, 0.5),
        "reversal_ramp": (0.3, 1.0),
        "second_ratio": (0.7, 1.3),
        "hold": (1.0, 3.0),
    }

    @property
    def duration(self) -> float:
        return self.ramp + self.dwell + 2 * self.reversal_ramp + self.hold

    def unit(self, tau: np.ndarray) -> np.ndarray:
        first, second = _ratio_levels(self.second_ratio)
        reversal = self.ramp + self.dwell
        back = reversal + self.reversal_ramp + self.hold
        return (
            first * _ramp(tau, 0.0, self.ramp)
            - (first + second) * _ramp(tau, reversal, self.reversal_ramp)
            + second * _ramp(tau, back, self.reversal_ramp)
        )


@dataclass(frozen=True)
class SineDwellShape(_Shape):
    """Sine with dwell: a sine of ``frequency`` (Hz) held ``dwell`` (s) at its second peak."""

    frequency: float = SINE_DWELL_FREQ
    dwell: float = DWELL

    RANGES: ClassVar[dict[str, tuple[float, float]]] = {
        "frequency": (0.5, 1.0),
        "dwell": (0.0, 1.0),
    }

    @property
    def duration(self) -> float:
        return 1.0 / self.frequency + self.dwell

    def unit(self, tau: np.ndarray) -> np.ndarray:
        period = 1.0 / self.frequency
        t_peak = 0.75 * period  # the second peak, -1
        phase = np.where(tau < t_peak, tau, np.maximum(tau - self.dwell, t_peak))
        active = (tau >= 0) & (phase < period)
        return np.where(active, np.sin(2 * np.pi * self.frequency * phase), 0.0)


@dataclass(frozen=True)
class RandomShape(_Shape):
    """Band-limited random steering: ``components`` sinusoids in ``[band_low, band_high]`` (Hz),
    lasting ``duration`` (s) with linear fades of ``RANDOM_FADE`` (s). The sinusoids themselves are
    drawn by :func:`make_manoeuvre` (``Manoeuvre.random_terms``)."""

    band_low: float = RANDOM_BAND[0]
    band_high: float = RANDOM_BAND[1]
    components: int = RANDOM_COMPONENTS
    duration: float = RANDOM_DURATION  # type: ignore[assignment]

    RANGES: ClassVar[dict[str, tuple[float, float]]] = {
        "band_low": (0.1, 0.3),
        "band_high": (0.6, 1.2),
        "components": (4, 12),
        "duration": (4.0, 7.0),
    }
    INTEGER_FIELDS: ClassVar[tuple[str, ...]] = ("components",)

    def envelope(self, tau: np.ndarray) -> np.ndarray:
        """Linear fade-in and fade-out over ``RANDOM_FADE`` (s); zero outside ``[0, duration]``."""
        fade_in = np.clip(tau / RANDOM_FADE, 0.0, 1.0)
        fade_out = np.clip((self.duration - tau) / RANDOM_FADE, 0.0, 1.0)
        return fade_in * fade_out


#: Random terms of the random profile: (frequency Hz, phase rad, weight) per sinusoid.
RandomTerms = tuple[tuple[float, float, float], ...]
Shape = Union[DlcShape, SlcShape, StepShape, FishhookShape, SineDwellShape, RandomShape]  # noqa: UP007

#: The shape dataclass of each manoeuvre.
SHAPES: dict[str, type[_Shape]] = {
    "dlc": DlcShape,
    "slc": SlcShape,
    "step": StepShape,
    "fishhook": FishhookShape,
    "sine_dwell": SineDwellShape,
    "random": RandomShape,
}

#: Valid manoeuvre names.
MANOEUVRES: tuple[str, ...] = tuple(SHAPES)


def check_manoeuvre(name: object) -> str:
    """Return ``name`` if it is a known manoeuvre, else raise ``ValueError`` listing them."""
    if name not in MANOEUVRES:
        raise ValueError(f"unknown manoeuvre {name!r}; valid manoeuvres: {', '.join(MANOEUVRES)}")
    return str(name)


def nominal_shape(name: str) -> Shape:
    """The nominal shape of manoeuvre ``name`` (the profile of the earlier fixed manoeuvres)."""
    return SHAPES[check_manoeuvre(name)]()  # type: ignore[return-value]


def draw_shape(name: str, rng: np.random.Generator) -> Shape:
    """Draw the shape parameters of ``name`` uniformly within their ranges (module docstring)."""
    return SHAPES[check_manoeuvre(name)].draw(rng)  # type: ignore[return-value]


def draw_onset(rng: np.random.Generator) -> float:
    """Draw an onset time (s) uniformly on ``ONSET_RANGE``."""
    return float(rng.uniform(*ONSET_RANGE))


def draw_direction(rng: np.random.Generator) -> int:
    """Draw a direction, +1 or -1 with even odds."""
    return int(DIRECTIONS[int(rng.integers(2))])


def latest_end_time(names: tuple[str, ...] | list[str] = MANOEUVRES) -> float:
    """The latest ``end_time`` (s) of any valid manoeuvre among ``names``: the latest onset plus
    the longest shape within the ranges. An episode must hold it plus a settle time."""
    if isinstance(names, str) or not names:
        raise ValueError(f"names must be a non-empty sequence of manoeuvre names, got {names!r}")
    return MAX_ONSET + max(SHAPES[check_manoeuvre(n)].longest().duration for n in names)


@dataclass(frozen=True)
class Manoeuvre:
    """One steering manoeuvre: a profile, its amplitude (rad) and the speed it is driven at (m/s).

    Build it with :func:`make_manoeuvre` or :func:`draw_manoeuvre`. ``onset`` (s) is when the
    steering starts, ``direction`` (+1 or -1) the sign of its first turn, ``shape`` its shape
    dataclass (``None``: the nominal one). ``random_terms`` holds the frequencies (Hz), phases
    (rad) and weights of the random profile, normalised by :func:`make_manoeuvre` to a peak of 1
    and a positive first turn; it is empty for the others. The steering is computed from these
    fields on every call, so ``dataclasses.replace`` of ``amplitude``, ``onset`` or ``direction``
    gives the moved manoeuvre (a random profile's ``shape`` is tied to its terms: rebuild it).
    """

    name: str
    amplitude: float
    speed: float
    random_terms: RandomTerms = field(default=(), repr=False)
    onset: float = ONSET
    direction: int = 1
    shape: Shape | None = None

    def __post_init__(self) -> None:
        check_manoeuvre(self.name)
        onset = self.onset
        if isinstance(onset, bool) or not isinstance(onset, (int, float, np.floating, np.integer)):
            raise ValueError(f"manoeuvre onset must be a number of seconds, got {onset!r}")
        if not (math.isfinite(onset) and 0.0 <= onset <= MAX_ONSET):
            raise ValueError(f"manoeuvre onset must be in [0, {MAX_ONSET:g}] s, got {onset!r}")
        object.__setattr__(self, "onset", float(onset))
        if isinstance(self.direction, bool) or self.direction not in DIRECTIONS:
            raise ValueError(f"manoeuvre direction must be +1 or -1, got {self.direction!r}")
        object.__setattr__(self, "direction", int(self.direction))
        if self.shape is None:
            object.__setattr__(self, "shape", nominal_shape(self.name))
        elif type(self.shape) is not SHAPES[self.name]:
            raise ValueError(
                f"manoeuvre {self.name!r} needs a {SHAPES[self.name].__name__} shape, got "
                f"{self.shape!r}"
            )

    @property
    def end_time(self) -> float:
        """Time (s) from which the steering is zero for good: ``onset + shape.duration``."""
        return self.onset + self.shape.duration  # type: ignore[union-attr]

    def unit_profile(self, t: np.ndarray) -> np.ndarray:
        """The signed profile with unit amplitude at times ``t`` (s): peak ``|.|`` of 1."""
        tau = np.asarray(t, dtype=float) - self.onset
        if self.name == "random":
            unit = _random_profile(tau, self.random_terms, self.shape)  # type: ignore[arg-type]
        else:
            unit = self.shape.unit(tau)  # type: ignore[union-attr]
        # exactly at rest outside [onset, end_time): sums of ramps leave round-off behind
        active = (tau >= 0.0) & (tau < self.shape.duration)  # type: ignore[union-attr]
        unit = np.where(active, unit, 0.0)
        return unit if self.direction == 1 else -unit

    def steering(self, t: np.ndarray | float) -> np.ndarray:
        """Front-wheel angle ``delta_f`` (rad) at times ``t`` (s)."""
        return self.amplitude * self.unit_profile(np.asarray(t, dtype=float))

    def steering_rate(self, t: np.ndarray | float, h: float = 1e-4) -> np.ndarray:
        """``d delta_f / dt`` (rad/s) as a sensor at ``t`` sees it: the backward difference over
        the last ``h`` (s). Causal: at a kink (the onset, a ramp's start) it reads the rate
        before it, so the rate never shows a turn the angle has not begun."""
        t = np.asarray(t, dtype=float)
        return (self.steering(t) - self.steering(t - h)) / h


def _random_signal(tau: np.ndarray, terms: RandomTerms) -> np.ndarray:
    signal = np.zeros_like(tau)
    for freq, phase, weight in terms:
        signal = signal + weight * np.sin(2 * np.pi * freq * tau + phase)
    return signal


def _random_profile(tau: np.ndarray, terms: RandomTerms, shape: RandomShape) -> np.ndarray:
    inside = (tau >= 0) & (tau <= shape.duration)
    return np.where(inside, shape.envelope(tau) * _random_signal(tau, terms), 0.0)


def _random_peak(terms: RandomTerms, shape: RandomShape) -> float:
    """Peak ``|profile|`` over continuous time: the grid's largest sample refined by the vertex of
    the parabola through it and its neighbours (relative error ~1e-9: the error of a grid
    maximum is ``(2 pi f h)^2 / 8``, the vertex's is of fourth order in ``h``)."""
    n = int(math.ceil(shape.duration / _RANDOM_GRID)) + 1
    tau = np.linspace(0.0, shape.duration, n)
    value = np.abs(_random_profile(tau, terms, shape))
    top = int(np.argmax(value))
    if 0 < top < n - 1:
        y0, y1, y2 = value[top - 1 : top + 2]
        curvature = y0 - 2.0 * y1 + y2
        if curvature < 0:
            h = tau[1] - tau[0]
            vertex = tau[top] + 0.5 * h * (y0 - y2) / curvature
            refined = float(np.abs(_random_profile(np.array([vertex]), terms, shape))[0])
            return max(float(value[top]), refined)
    return float(value[top])


def _random_terms(rng: np.random.Generator, shape: RandomShape) -> RandomTerms:
    k = shape.components
    freqs = rng.uniform(shape.band_low, shape.band_high, size=k)
    phases = rng.uniform(0.0, 2 * np.pi, size=k)
    weights = rng.uniform(0.5, 1.0, size=k) / freqs  # more low-frequency content
    terms = tuple(zip(freqs, phases, weights, strict=True))
    # the profile starts as tau * signal(0): make its first turn positive, its peak 1
    sign = 1.0 if float(_random_signal(np.zeros(1), terms)[0]) >= 0 else -1.0
    weights = sign * weights / _random_peak(terms, shape)
    return tuple(
        (float(f), float(p), float(w)) for f, p, w in zip(freqs, phases, weights, strict=True)
    )


def make_manoeuvre(
    name: str,
    amplitude: float,
    speed: float,
    rng: np.random.Generator | None = None,
    *,
    onset: float = ONSET,
    direction: int = 1,
    shape: Shape | None = None,
) -> Manoeuvre:
    """Build a manoeuvre.

    :param name: one of :data:`MANOEUVRES`.
    :param amplitude: peak front-wheel angle (rad), positive and finite.
    :param speed: forward speed (m/s), positive and finite.
    :param rng: the generator of the random profile's sinusoids (required for ``"random"``,
        unused otherwise).
    :param onset: time (s) the steering starts, in ``[0, MAX_ONSET]``.
    :param direction: the sign of the first turn, +1 or -1.
    :param shape: the shape dataclass of ``name`` (see :data:`SHAPES`); ``None``: the nominal one.
    :raises ValueError: on an unknown name, an invalid amplitude, speed, onset, direction or
        shape, or a random manoeuvre without ``rng``.
    """
    check_manoeuvre(name)
    for label, value in (("amplitude", amplitude), ("speed", speed)):
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"manoeuvre {label} must be positive and finite, got {value!r}")
    manoeuvre = Manoeuvre(
        name, float(amplitude), float(speed), onset=onset, direction=direction, shape=shape
    )
    if name != "random":
        return manoeuvre
    if rng is None:
        raise ValueError("the 'random' manoeuvre needs a random generator (rng)")
    terms = _random_terms(rng, manoeuvre.shape)  # type: ignore[arg-type]
    return dataclasses.replace(manoeuvre, random_terms=terms)


def draw_manoeuvre(
    name: str,
    amplitude: float,
    speed: float,
    rng: np.random.Generator,
    *,
    onset: float | None = None,
    direction: int | None = None,
    shape: Shape | None = None,
) -> Manoeuvre:
    """Draw a manoeuvre's onset, direction and shape from ``rng``, in this order, then build it.

    The three are always drawn, a given one then replacing its draw, so that fixing one leaves the
    others unchanged for the same generator state (paired comparisons).

    :param name: one of :data:`MANOEUVRES`.
    :param amplitude: peak front-wheel angle (rad), positive and finite.
    :param speed: forward speed (m/s), positive and finite.
    :param rng: the generator of every draw (and of the random profile's sinusoids).
    :param onset: fixes the onset (s) instead of the draw.
    :param direction: fixes the direction (+1 or -1) instead of the draw.
    :param shape: fixes the shape instead of the draw.
    """
    check_manoeuvre(name)
    drawn_onset = draw_onset(rng)
    drawn_direction = draw_direction(rng)
    drawn_shape = draw_shape(name, rng)
    return make_manoeuvre(
        name,
        amplitude,
        speed,
        rng,
        onset=drawn_onset if onset is None else onset,
        direction=drawn_direction if direction is None else direction,
        shape=drawn_shape if shape is None else shape,
    )


#: The latest end time (s) of any valid manoeuvre: the latest onset, 3 s, plus the longest
#: shape, the double lane change's 3 + 1.5 + 3 s.
LATEST_END_TIME: float = latest_end_time()

#: s, the control period of the env (the valve's current is held over it)
DEFAULT_DT = 0.02
#: s, after the latest end of any manoeuvre: measured, |R| is back under 5 % of its peak within
#: 1.54 s of the steering's end (a step steer at 100 km/h, zero current)
SETTLE_SECONDS = 2.0
#: s, the episode length: every manoeuvre completes and settles inside it (the registered
#: TimeLimit and every consumer's horizon are derived from it)
EPISODE_SECONDS = LATEST_END_TIME + SETTLE_SECONDS


def episode_steps(dt: float = DEFAULT_DT) -> int:
    """Steps of an :data:`EPISODE_SECONDS` episode at control period ``dt`` (s)."""
    return int(math.ceil(EPISODE_SECONDS / dt - 1e-9))
