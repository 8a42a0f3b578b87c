"""The fixed evaluation suite: the same cases, in the same order, for every policy.

Named cases fix manoeuvre, speed, amplitude and the standard test's shape (the nominal one:
ISO 3888-like lane changes, NHTSA's fishhook, FMVSS 126's sine with dwell); their onset and
direction are drawn from the case's seed, as in training. The randomised cases fix only a seed and
let the env draw the rest (its default distribution). A seed fixes every draw, so every policy
meets exactly the same episodes: the comparisons are paired. Seeds 10_000 and up are reserved for evaluation:
tuning and training use seeds below 10_000, so that no result is tuned on the suite.

The amplitudes were chosen with the zero-current truck in mind (peak ``max|R|`` per degree of
steering from ``simulation.build_plant(...).peak_load_transfer``): the double lane change of 2.2 deg
gives 0.56 at 60 km/h, 0.88 at 80 and lifts a wheel at 90 and 100 km/h; the other named cases
reach about 0.9.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from truckroll_env.manoeuvres import nominal_shape

EVAL_SEED_BASE = 10_000  # seeds reserved for the evaluation suite
N_RANDOM_CASES = 10


@dataclass(frozen=True)
class Case:
    """One evaluation episode: ``reset(seed=seed, options=options)``."""

    name: str
    seed: int
    manoeuvre: str | None = None
    speed_kmh: float | None = None
    amplitude_deg: float | None = None
    #: any further reset options (``(name, value)`` pairs), e.g. a scenario's fixed direction
    extra_options: tuple[tuple[str, Any], ...] = ()

    @property
    def options(self) -> dict[str, Any]:
        if self.extra_options:
            return dict(self.extra_options)
        opts: dict[str, Any] = {}
        if self.manoeuvre is not None:
            opts["manoeuvre"] = self.manoeuvre
            # a named case is its standard test's shape; its onset and direction come from the
            # seed like every other draw, so no policy can count on them
            opts["shape"] = nominal_shape(self.manoeuvre)
        if self.speed_kmh is not None:
            opts["speed_kmh"] = self.speed_kmh
        if self.amplitude_deg is not None:
            opts["amplitude_deg"] = self.amplitude_deg
        return opts


def _named() -> list[Case]:
    cases = [
        Case(f"dlc_{v}", EVAL_SEED_BASE + k, "dlc", float(v), 2.2)
        for k, v in enumerate((60, 70, 80, 90, 100))
    ]
    cases += [
        Case("fishhook_80", EVAL_SEED_BASE + 5, "fishhook", 80.0, 1.9),
        Case("step_70", EVAL_SEED_BASE + 6, "step", 70.0, 2.3),
        Case("sine_dwell_80", EVAL_SEED_BASE + 7, "sine_dwell", 80.0, 2.0),
    ]
    return cases


NAMED_CASES: tuple[Case, ...] = tuple(_named())
RANDOM_CASES: tuple[Case, ...] = tuple(
    Case(f"random_{k}", EVAL_SEED_BASE + 100 + k) for k in range(N_RANDOM_CASES)
)
#: The suite: named cases first, then the randomised ones.
EVAL_SUITE: tuple[Case, ...] = NAMED_CASES + RANDOM_CASES


def suite(names: list[str] | None = None) -> tuple[Case, ...]:
    """The whole suite, or the named subset (``ValueError`` on an unknown case name)."""
    if not names:
        return EVAL_SUITE
    by_name = {c.name: c for c in EVAL_SUITE}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise ValueError(
            f"unknown case {', '.join(map(repr, unknown))}; valid cases: {', '.join(by_name)}"
        )
    return tuple(by_name[n] for n in names)
