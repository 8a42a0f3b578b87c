"""Scenario sets: the steering scenarios on one plant that the causal and preview bounds hold over.

:func:`scenario_set` takes any list of episodes or steering arrays at one speed (one plant: the
speed is observed from the start, so scenario sets are grouped by speed); :func:`draw_scenarios`
draws one from a seed through a ``draw`` function (default :func:`env_draw`: ``TruckRoll-v0``
reset at the speed, manoeuvre and amplitude as the env draws them) and, while the env cannot draw
them itself, shifts the onset by whole steps and flips the direction (:func:`transform_episode`);
:func:`library_scenarios` is the fixed library of every manoeuvre at three onsets, both ways;
:func:`tree_scenarios` a set whose scenarios share their start (one first turn, then different
second turns, holds and amplitudes), where the first samples no longer tell the future.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from truckroll_env import simulation as sim
from truckroll_env.manoeuvres import ONSET, ONSET_RANGE, SHAPES, nominal_shape
from truckroll_env.units import KMH

#: Steering (rad) and steering rate (rad/s) values closer than this count as equal: two scenarios
#: share a node while every observed value agrees to this tolerance.
EQUAL_TOL = 1e-12
#: The env's onset range (s): what :func:`draw_scenarios` re-times hand-made sets over.
ONSET_RANGE_S = ONSET_RANGE


@dataclass(frozen=True, eq=False)
class ScenarioSet:
    """Steering scenarios on one plant (one speed), as the env holds them over each step.

    :param plant: the discrete plant every scenario is driven on (the 14-state env plant).
    :param steering: ``(S, L)`` steering angle (rad) held over steps ``0 .. L-1``.
    :param steering_rate: ``(S, L)`` steering rate (rad/s) the ``"state"`` observation reports at
        each step, or None (then only the angles are observed).
    :param labels: one name per scenario.
    :param episodes: per scenario an :class:`~truckroll_env.simulation.Episode` with this steering
        (for :func:`agents.bounds.clairvoyant.simulate_actions`), or None where built from a bare array.
    :param sources: per scenario the ``(seed, options)`` that reset ``TruckRoll-v0`` to it, or None
        where it was transformed (the env cannot reproduce it).
    """

    plant: sim.Plant
    steering: np.ndarray
    steering_rate: np.ndarray | None
    labels: tuple[str, ...]
    episodes: tuple[sim.Episode | None, ...]
    sources: tuple[tuple[int, dict[str, Any]] | None, ...]

    @property
    def n_scenarios(self) -> int:
        """Number of scenarios ``S``."""
        return int(self.steering.shape[0])

    @property
    def speed(self) -> float:
        """Forward speed (m/s)."""
        return float(self.plant.model.speed)

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return float(self.plant.dt)

    def mirrored(self) -> ScenarioSet:
        """This set followed by every scenario with its steering negated (the other direction)."""
        items: list[Any] = []
        for s in range(self.n_scenarios):
            ep = self.episodes[s]
            items.append(transform_episode(ep, 0, -1) if ep is not None else -self.steering[s])
        rates = None if self.steering_rate is None else np.vstack(
            [self.steering_rate, -self.steering_rate]
        )
        other = scenario_set(items, self.steering.shape[1], plant=self.plant,
                             labels=[f"mirror({name})" for name in self.labels])  # fmt: skip
        return ScenarioSet(
            self.plant,
            np.vstack([self.steering, other.steering]),
            rates,
            self.labels + other.labels,
            self.episodes + other.episodes,
            self.sources + tuple(self._mirror_source(s) for s in range(self.n_scenarios)),
        )

    def _mirror_source(self, s: int) -> tuple[int, dict[str, Any]] | None:
        """The env reset of scenario ``s``'s mirror image: the same seed with the direction
        fixed to the other one (a fixed direction leaves every other draw as it was)."""
        source, episode = self.sources[s], self.episodes[s]
        if source is None or episode is None:
            return None
        seed, options = source
        return seed, {**options, "direction": -episode.manoeuvre.direction}


def _same_plant(a: sim.Plant, b: sim.Plant) -> bool:
    return a is b or (
        math.isclose(a.dt, b.dt, rel_tol=1e-12)
        and np.array_equal(a.Ad, b.Ad)
        and np.array_equal(a.Bd1, b.Bd1)
        and np.array_equal(a.Bd2, b.Bd2)
    )


def scenario_set(
    items: Sequence[sim.Episode | np.ndarray],
    steps: int,
    *,
    plant: sim.Plant | None = None,
    labels: Sequence[str] | None = None,
    sources: Sequence[tuple[int, dict[str, Any]] | None] | None = None,
) -> ScenarioSet:
    """A scenario set from episodes and/or steering arrays, all at one speed.

    :param items: episodes (their held steering and rate are used) or 1-D steering arrays (rad,
        the angle held over each step; their rate is taken as unobserved, i.e. zero for every
        scenario, so a set that mixes both kinds has no rates at all).
    :param steps: the horizon (steps); every item must cover ``steps`` steps.
    :param plant: the plant, required if no item is an episode; else every episode's plant must
        be the same (same speed, parameters, variant and dt).
    :param labels: a name per scenario (default: the manoeuvre and amplitude, or ``"array k"``).
    :param sources: per item the ``(seed, options)`` of ``TruckRoll-v0`` that reproduces it.
    :raises ValueError: on an empty set, mixed plants, short or non-finite steering.
    """
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    if len(items) == 0:
        raise ValueError("items must hold at least one episode or steering array, got none")
    steering = np.zeros((len(items), steps))
    rates: np.ndarray | None = np.zeros((len(items), steps))
    episodes: list[sim.Episode | None] = []
    names: list[str] = []
    for s, item in enumerate(items):
        if isinstance(item, sim.Episode):
            if plant is None:
                plant = item.plant
            elif not _same_plant(plant, item.plant):
                raise ValueError(
                    f"items[{s}] is on another plant ({item.speed / KMH:.1f} km/h, dt "
                    f"{item.plant.dt} s) than the set ({plant.model.speed / KMH:.1f} km/h, dt "
                    f"{plant.dt} s); group scenarios by speed and parameters"
                )
            values = [sim.steering_at(item, k) for k in range(steps)]
            steering[s] = [v[0] for v in values]
            if rates is not None:
                rates[s] = [v[1] for v in values]
            episodes.append(item)
            names.append(f"{item.manoeuvre.name} {np.degrees(item.manoeuvre.amplitude):.3g} deg")
        else:
            arr = np.asarray(item, dtype=float)
            if arr.ndim != 1 or arr.size < steps:
                raise ValueError(
                    f"items[{s}] must be a 1-D steering array of at least {steps} steps, got "
                    f"shape {arr.shape}"
                )
            steering[s] = arr[:steps]
            rates = None
            episodes.append(None)
            names.append(f"array {s}")
    if plant is None:
        raise ValueError("plant is required when no item is an episode")
    if plant.model.n_states != 14:
        raise ValueError("plant must be the 14-state env plant with actuators")
    if not np.all(np.isfinite(steering)):
        raise ValueError("steering must be finite")
    if labels is not None:
        if len(labels) != len(items):
            raise ValueError(f"labels must have {len(items)} entries, got {len(labels)}")
        names = [str(n) for n in labels]
    if sources is None:
        sources = [None] * len(items)
    elif len(sources) != len(items):
        raise ValueError(f"sources must have {len(items)} entries, got {len(sources)}")
    return ScenarioSet(plant, steering, rates, tuple(names), tuple(episodes), tuple(sources))


def transform_episode(episode: sim.Episode, shift_steps: int, direction: int) -> sim.Episode:
    """The episode with its manoeuvre delayed by ``shift_steps`` steps and its sign ``direction``.

    Its held steering and rate arrays (``episode.steering``, ``steering_rate``, of the same length)
    are shifted by whole steps (zeros enter before the onset; a negative shift starts it earlier
    and takes the tail from the manoeuvre's profile) and multiplied by ``direction``. The
    ``manoeuvre`` field is kept as it is, so ``simulation.steering_at`` beyond the arrays (past the
    env's horizon and preview) would not be transformed.

    :param episode: the env's episode.
    :param shift_steps: delay of the manoeuvre (steps; negative: earlier).
    :param direction: +1 or -1.
    :raises ValueError: on a direction other than +-1, or a negative shift that would cut the
        steering (the manoeuvre would start before ``t = 0``).
    """
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction!r}")
    if isinstance(shift_steps, bool) or not isinstance(shift_steps, (int, np.integer)):
        raise ValueError(f"shift_steps must be an integer number of steps, got {shift_steps!r}")
    d = int(shift_steps)
    length = episode.steering.size
    dt = episode.plant.dt
    if d >= 0:
        angle = np.concatenate([np.zeros(d), episode.steering[: length - d]])
        rate = np.concatenate([np.zeros(d), episode.steering_rate[: length - d]])
    else:
        t = np.arange(length - d) * dt
        base = np.asarray(episode.manoeuvre.steering(t), dtype=float)
        base_rate = np.asarray(episode.manoeuvre.steering_rate(t), dtype=float)
        if not np.array_equal(base[:length], episode.steering):
            raise ValueError("the episode's steering is not its manoeuvre's; only delays apply")
        if np.any(np.abs(base[:-d]) > EQUAL_TOL) or np.any(np.abs(base_rate[:-d]) > EQUAL_TOL):
            raise ValueError(
                f"shift_steps={d} starts the manoeuvre before t = 0 (its steering is non-zero in "
                f"the first {-d} steps); the earliest shift is later"
            )
        angle, rate = base[-d:], base_rate[-d:]
    return dataclasses.replace(episode, steering=direction * angle, steering_rate=direction * rate)


def env_draw(
    speed_kmh: float,
    manoeuvres: Sequence[str] | None = None,
    nominal_timing: bool = False,
    **env_kwargs: Any,
) -> Callable[[int], tuple[sim.Episode, dict[str, Any]]]:
    """A draw for :func:`draw_scenarios`: ``TruckRoll-v0`` reset at one speed with a seed.

    Manoeuvre (unless ``manoeuvres`` is given: then one of them, chosen by the seed), onset,
    direction, shape and amplitude are the env's own draws: the env's distribution at that speed.

    :param speed_kmh: the speed (km/h), fixed for the whole set.
    :param manoeuvres: manoeuvre names to choose among (default: the env's own choice).
    :param nominal_timing: fix the onset at ``manoeuvres.ONSET`` and the first turn positive
        (for :func:`draw_scenarios` to re-time them itself).
    :param env_kwargs: ``gymnasium.make`` arguments (``dt``, ``vehicle`` ...).
    :return: ``draw(seed) -> (episode, options)``; ``reset(seed=seed, options=options)``
        reproduces the episode.
    """
    import gymnasium as gym

    import truckroll_env  # noqa: F401  (registers TruckRoll-v0)

    env = gym.make("TruckRoll-v0", **env_kwargs)
    names = tuple(manoeuvres) if manoeuvres else None

    def draw(seed: int) -> tuple[sim.Episode, dict[str, Any]]:
        options: dict[str, Any] = {"speed_kmh": float(speed_kmh)}
        if names:
            options["manoeuvre"] = names[int(np.random.default_rng(seed).integers(len(names)))]
        if nominal_timing:
            options.update(onset_s=ONSET, direction=1)
        env.reset(seed=seed, options=options)
        return env.unwrapped.episode, options

    return draw


def draw_scenarios(
    n: int,
    seed: int,
    steps: int,
    draw: Callable[[int], tuple[sim.Episode, dict[str, Any]]],
    *,
    onset_range_s: tuple[float, float] | None = None,
    random_direction: bool = False,
    both_directions: bool = False,
) -> ScenarioSet:
    """Draw ``n`` scenarios at one speed from ``seed``.

    Each scenario is ``draw(episode_seed)`` (seeds from ``numpy.random.default_rng(seed)``), then,
    optionally re-timed to an onset drawn uniformly (on the step grid) from ``onset_range_s`` and
    given a direction +-1 with even odds (the env draws both itself: by default they are kept).

    :param n: number of drawn scenarios.
    :param seed: seed of the whole set.
    :param steps: horizon (steps).
    :param draw: ``draw(seed) -> (episode, options)``, e.g. :func:`env_draw`.
    :param onset_range_s: onset range (s), or None to keep the drawn episode's onset.
    :param random_direction: flip each scenario's direction with probability 1/2.
    :param both_directions: add the mirror image of every scenario (2 n scenarios).
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    if onset_range_s is not None:
        low, high = (float(v) for v in onset_range_s)
        if not (math.isfinite(low) and math.isfinite(high) and 0.0 <= low <= high):
            raise ValueError(f"onset_range_s must satisfy 0 <= low <= high (s), got {onset_range_s!r}")
    rng = np.random.default_rng(seed)
    items: list[sim.Episode] = []
    labels: list[str] = []
    sources: list[tuple[int, dict[str, Any]] | None] = []
    for _ in range(n):
        episode_seed = int(rng.integers(2**31 - 1))
        episode, options = draw(episode_seed)
        dt = episode.plant.dt
        shift, onset = 0, ONSET
        if onset_range_s is not None:
            onset_step = int(rng.integers(round(low / dt), round(high / dt) + 1))
            shift = onset_step - round(ONSET / dt)
            onset = onset_step * dt
        direction = -1 if random_direction and rng.random() < 0.5 else 1
        if shift or direction < 0:
            items.append(transform_episode(episode, shift, direction))
            sources.append(None)
        else:
            items.append(episode)
            sources.append((episode_seed, options))
        if onset_range_s is None:
            onset, direction = episode.manoeuvre.onset, direction * episode.manoeuvre.direction
        labels.append(
            f"{episode.manoeuvre.name} {'+' if direction > 0 else '-'}"
            f"{np.degrees(episode.manoeuvre.amplitude):.3g} deg at {onset:.2f} s"
        )
    result = scenario_set(items, steps, labels=labels, sources=sources)
    return result.mirrored() if both_directions else result


def library_scenarios(
    speed_kmh: float,
    steps: int,
    manoeuvres: Sequence[str] = ("dlc", "slc", "step", "fishhook", "sine_dwell"),
    onsets_s: Sequence[float] = (1.0, 2.0, 3.0),
    target_peak: float = 0.9,
    **env_kwargs: Any,
) -> ScenarioSet:
    """The fixed library: every manoeuvre x onset x both directions, calibrated to one peak.

    Each manoeuvre is ``TruckRoll-v0``'s at ``speed_kmh`` with the amplitude that gives the
    zero-current truck the peak ``target_peak`` (the env's ``target_peak_load_transfer`` option),
    then delayed to each onset and mirrored: ``2 len(manoeuvres) len(onsets_s)`` scenarios.
    """
    import gymnasium as gym

    import truckroll_env  # noqa: F401

    env = gym.make("TruckRoll-v0", **env_kwargs)
    items: list[sim.Episode] = []
    labels: list[str] = []
    for name in manoeuvres:
        options = {"manoeuvre": name, "speed_kmh": float(speed_kmh),
                   "target_peak_load_transfer": float(target_peak), "onset_s": ONSET,
                   "direction": 1, "shape": nominal_shape(name)}  # fmt: skip
        env.reset(seed=0, options=options)
        episode = env.unwrapped.episode
        for onset in onsets_s:
            shift = round(float(onset) / episode.plant.dt) - round(ONSET / episode.plant.dt)
            items.append(transform_episode(episode, shift, 1))
            labels.append(f"{name} at {float(onset):.2f} s")
    env.close()
    return scenario_set(items, steps, labels=labels).mirrored()



#: Per manoeuvre of :func:`tree_scenarios`: the shape fields drawn per branch (the rest of the
#: shape, its first turn, is the nominal one), and the field that scales the second turn.
TREE_BRANCH_FIELDS: dict[str, tuple[str, ...]] = {
    "dlc": ("hold", "second_period", "second_ratio"),
    "fishhook": ("dwell", "reversal_ramp", "second_ratio", "hold"),
}


def tree_scenarios(
    branches: int,
    seed: int,
    speed_kmh: float,
    steps: int,
    manoeuvre: str = "dlc",
    *,
    target_peak: float = 0.85,
    onset_s: float = ONSET,
    both_directions: bool = True,
    **env_kwargs: Any,
) -> ScenarioSet:
    """Scenarios that share their start: one first turn, then ``branches`` different futures.

    Every scenario is ``TruckRoll-v0``'s ``manoeuvre`` at ``speed_kmh`` from the same onset and
    direction, with the same first turn (the nominal shape's, of the amplitude that gives the
    zero-current truck the peak ``target_peak`` on the nominal shape); per branch the fields of
    :data:`TREE_BRANCH_FIELDS` (for a double lane change the hold, the second period and the
    second turn's ratio; for a fishhook the dwell before the reversal, the reversal ramp, the
    second turn's ratio and its hold) are drawn uniformly from the shape's ranges. The amplitude
    of a branch is the first turn's times ``max(1, second_ratio)`` (the env's profile scales its
    larger part to 1), so that the first turns agree to the last bit but one. A causal policy
    cannot tell the branches apart until they part: the causal bound on this set is the price of
    not knowing the second turn (:func:`agents.bounds.preview.preview_bound`).

    :param branches: number of futures (a positive integer); with ``both_directions`` the set
        holds twice as many scenarios (each branch and its mirror image).
    :param seed: seed of the branches' draws (``numpy.random.default_rng``).
    :param speed_kmh: the speed (km/h); ``steps`` the horizon (steps).
    :param manoeuvre: ``"dlc"`` or ``"fishhook"``.
    :param target_peak: zero-current peak ``max|R|`` of the nominal shape, which sets the first
        turn's amplitude (-).
    :param onset_s: the shared onset (s).
    :param env_kwargs: ``gymnasium.make`` arguments (``dt`` ...).
    :raises ValueError: on a bad argument, naming it.
    """
    import gymnasium as gym

    import truckroll_env  # noqa: F401

    if isinstance(branches, bool) or not isinstance(branches, (int, np.integer)) or branches < 1:
        raise ValueError(f"branches must be a positive integer, got {branches!r}")
    if manoeuvre not in TREE_BRANCH_FIELDS:
        raise ValueError(
            f"manoeuvre must be one of {', '.join(TREE_BRANCH_FIELDS)} for a tree, got {manoeuvre!r}"
        )
    env = gym.make("TruckRoll-v0", **env_kwargs)
    nominal = nominal_shape(manoeuvre)
    base = {"manoeuvre": manoeuvre, "speed_kmh": float(speed_kmh), "onset_s": float(onset_s),
            "direction": 1}  # fmt: skip
    env.reset(seed=0, options={**base, "shape": nominal,
                               "target_peak_load_transfer": float(target_peak)})  # fmt: skip
    first_deg = float(np.degrees(env.unwrapped.episode.manoeuvre.amplitude))
    shape_cls = SHAPES[manoeuvre]
    rng = np.random.default_rng(seed)
    items: list[sim.Episode] = []
    labels: list[str] = []
    sources: list[tuple[int, dict[str, Any]] | None] = []
    for b in range(int(branches)):
        fields = dataclasses.asdict(nominal)
        for name in TREE_BRANCH_FIELDS[manoeuvre]:
            low, high = shape_cls.RANGES[name]
            fields[name] = float(rng.uniform(low, high))
        options = {**base, "amplitude_deg": first_deg * max(1.0, fields["second_ratio"]),
                   "shape": fields}  # fmt: skip
        env.reset(seed=b, options=options)
        items.append(env.unwrapped.episode)
        sources.append((b, options))
        drawn = ", ".join(f"{name} {fields[name]:.2f}" for name in TREE_BRANCH_FIELDS[manoeuvre])
        labels.append(f"{manoeuvre} tree {b}: {drawn}")
    env.close()
    result = scenario_set(items, steps, labels=labels, sources=sources)
    return result.mirrored() if both_directions else result
