"""Steering manoeuvres: named, parameterised front-wheel angle profiles ``delta_f(t)``.

Every profile starts at rest with zero steering until ``t = 1 s`` (``ONSET``), then:

========== ================================================================================
name       profile (amplitude ``A``, rad)
========== ================================================================================
dlc        double lane change: one full sine of period 2.5 s, 1 s straight, the inverse sine
slc        single lane change: one full sine of period 2.5 s
step       step steer (J-turn): ramp to ``A`` in 0.25 s, hold
fishhook   ramp to ``A`` in 0.25 s, hold 0.25 s, ramp to ``-A`` in 0.5 s, hold 3 s, back to 0
sine_dwell sine with dwell: 0.7 Hz sine, held 0.5 s at its second (negative) peak, then back
random     band-limited random steering: 8 sinusoids, 0.2-1.0 Hz, random phases, faded in
           over 1 s and scaled to peak ``A`` (the only profile that needs a random generator)
========== ================================================================================

The speed (m/s) is part of a manoeuvre because its severity depends on it: the env picks the
amplitude for a given speed so that the uncontrolled truck reaches a target load transfer.
numpy only; SI units (rad, s, m/s).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

ONSET = 1.0  # s, straight running before every manoeuvre
LANE_CHANGE_PERIOD = 2.5  # s
DLC_HOLD = 1.0  # s
RAMP = 0.25  # s, step-steer and fishhook ramp time
SINE_DWELL_FREQ = 0.7  # Hz
DWELL = 0.5  # s
RANDOM_BAND = (0.2, 1.0)  # Hz
RANDOM_COMPONENTS = 8
RANDOM_HORIZON = 10.0  # s, over which the random profile is scaled to its peak


def _sine_period(t: np.ndarray, start: float, period: float) -> np.ndarray:
    tau = t - start
    return np.where((tau >= 0) & (tau < period), np.sin(2 * np.pi * tau / period), 0.0)


def _ramp(t: np.ndarray, start: float, duration: float) -> np.ndarray:
    return np.clip((t - start) / duration, 0.0, 1.0)


def _dlc(t: np.ndarray) -> np.ndarray:
    second = ONSET + LANE_CHANGE_PERIOD + DLC_HOLD
    return _sine_period(t, ONSET, LANE_CHANGE_PERIOD) - _sine_period(t, second, LANE_CHANGE_PERIOD)


def _slc(t: np.ndarray) -> np.ndarray:
    return _sine_period(t, ONSET, LANE_CHANGE_PERIOD)


def _step(t: np.ndarray) -> np.ndarray:
    return _ramp(t, ONSET, RAMP)


def _fishhook(t: np.ndarray) -> np.ndarray:
    t1 = ONSET + RAMP + RAMP  # end of the first hold
    t2 = t1 + 2 * RAMP + 3.0  # end of the second hold
    return _ramp(t, ONSET, RAMP) - 2 * _ramp(t, t1, 2 * RAMP) + _ramp(t, t2, 2 * RAMP)


def _sine_dwell(t: np.ndarray) -> np.ndarray:
    period = 1.0 / SINE_DWELL_FREQ
    t_peak = ONSET + 0.75 * period  # second peak, -1
    tau = np.where(t < t_peak, t - ONSET, np.maximum(t - DWELL, t_peak) - ONSET)
    active = (tau >= 0) & (tau < period)
    return np.where(active, np.sin(2 * np.pi * SINE_DWELL_FREQ * tau), 0.0)


_UNIT_PROFILES: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "dlc": _dlc,
    "slc": _slc,
    "step": _step,
    "fishhook": _fishhook,
    "sine_dwell": _sine_dwell,
}

#: Valid manoeuvre names.
MANOEUVRES: tuple[str, ...] = (*_UNIT_PROFILES, "random")


def check_manoeuvre(name: object) -> str:
    """Return ``name`` if it is a known manoeuvre, else raise ``ValueError`` listing them."""
    if name not in MANOEUVRES:
        raise ValueError(f"unknown manoeuvre {name!r}; valid manoeuvres: {', '.join(MANOEUVRES)}")
    return str(name)


@dataclass(frozen=True)
class Manoeuvre:
    """One steering manoeuvre: a profile, its amplitude (rad) and the speed it is driven at (m/s).

    Build it with :func:`make_manoeuvre`. ``random_terms`` holds the frequencies (Hz), phases (rad)
    and weights of the random profile; it is empty for the others.
    """

    name: str
    amplitude: float
    speed: float
    random_terms: tuple[tuple[float, float, float], ...] = field(default=(), repr=False)

    def unit_profile(self, t: np.ndarray) -> np.ndarray:
        """The profile with unit amplitude at times ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        if self.name != "random":
            return _UNIT_PROFILES[self.name](t)
        return _random_profile(t, self.random_terms)

    def steering(self, t: np.ndarray | float) -> np.ndarray:
        """Front-wheel angle ``delta_f`` (rad) at times ``t`` (s)."""
        return self.amplitude * self.unit_profile(np.asarray(t, dtype=float))

    def steering_rate(self, t: np.ndarray | float, h: float = 1e-4) -> np.ndarray:
        """``d delta_f / dt`` (rad/s) by a central difference of step ``h`` (s)."""
        t = np.asarray(t, dtype=float)
        return (self.steering(t + h) - self.steering(t - h)) / (2 * h)


def _random_terms(rng: np.random.Generator) -> tuple[tuple[float, float, float], ...]:
    freqs = rng.uniform(*RANDOM_BAND, size=RANDOM_COMPONENTS)
    phases = rng.uniform(0.0, 2 * np.pi, size=RANDOM_COMPONENTS)
    weights = rng.uniform(0.5, 1.0, size=RANDOM_COMPONENTS) / freqs  # more low-frequency content
    t = np.linspace(0.0, RANDOM_HORIZON, 2001)
    raw = _random_profile(t, tuple(zip(freqs, phases, weights, strict=True)))
    weights = weights / np.abs(raw).max()
    return tuple(
        (float(f), float(p), float(w)) for f, p, w in zip(freqs, phases, weights, strict=True)
    )


def _random_profile(t: np.ndarray, terms: tuple[tuple[float, float, float], ...]) -> np.ndarray:
    signal = np.zeros_like(t)
    for freq, phase, weight in terms:
        signal = signal + weight * np.sin(2 * np.pi * freq * (t - ONSET) + phase)
    fade = np.clip(t - ONSET, 0.0, 1.0)  # faded in over 1 s from the onset
    return fade * signal


def make_manoeuvre(
    name: str,
    amplitude: float,
    speed: float,
    rng: np.random.Generator | None = None,
) -> Manoeuvre:
    """Build a manoeuvre.

    :param name: one of :data:`MANOEUVRES`.
    :param amplitude: peak front-wheel angle (rad), positive and finite.
    :param speed: forward speed (m/s), positive and finite.
    :param rng: the generator of the random profile (required for ``"random"``, unused otherwise).
    :raises ValueError: on an unknown name or an invalid amplitude or speed.
    """
    check_manoeuvre(name)
    for label, value in (("amplitude", amplitude), ("speed", speed)):
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"manoeuvre {label} must be positive and finite, got {value!r}")
    terms: tuple[tuple[float, float, float], ...] = ()
    if name == "random":
        if rng is None:
            raise ValueError("the 'random' manoeuvre needs a random generator (rng)")
        terms = _random_terms(rng)
    return Manoeuvre(name, float(amplitude), float(speed), terms)
