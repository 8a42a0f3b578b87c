"""The causal and preview bounds: the least mean peak any policy with ``T`` seconds of preview reaches.

For a set of ``S`` steering scenarios at one speed (one plant: the speed is observed from the start,
so scenario sets are grouped by speed), :func:`preview_bound` solves one linear program over all of
them: minimise the mean over the scenarios of each scenario's peak ``max_k max(|R_f,k|, |R_r,k|)``,
on the env's antisymmetric 10-state plant from ``x_0 = 0``, within the env's current, relief and
travel limits (as :func:`agents.oracle.clairvoyant_bound`), subject to non-anticipativity: the
currents of two scenarios are equal at step ``k`` whenever what a policy has seen by then is equal,
that is their steering agrees on steps ``[0, k + P]`` (``P = T / dt`` steps of preview) and, because
the env's ``"state"`` observation also holds the steering rate, their steering rates agree on
``[0, k]``. ``T = 0`` is the causal bound, ``T = inf`` the mean of the per-scenario clairvoyant
bounds. It is a lower bound, on that scenario set, for every policy that sees no more than that.

It is built as a scenario tree: at step ``k`` one node per group of scenarios with equal observed
prefix holds the current ``u_k``, the state ``x_{k+1}`` (equal within a group: it depends only on
past steering and currents) and the running peak ``m_{k+1} >= max(m_k, |R(x_{k+1})|)``; the
objective is the scenario-weighted sum of the last nodes' running peaks. See ``docs/oracle.md``.

Scenario sets: :func:`scenario_set` takes any list of episodes or steering arrays at one speed;
:func:`draw_scenarios` draws one from a seed through a ``draw`` function (default
:func:`env_draw`: ``TruckRoll-v0`` reset at the speed, manoeuvre and amplitude as the env draws
them) and, while the env cannot draw them itself, shifts the onset by whole steps and flips the
direction (:func:`transform_episode`).

Run ``python -m agents.preview_bound --preview-s 0 0.5 1 2 inf --scenarios 15 --seed 0 --out DIR``
(15 draws and their mirror images: the 30-scenario table of ``docs/oracle.md``, about 25 minutes).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize
import scipy.sparse as sp

from agents.oracle import HIGHS_METHODS, RELIEF_MARGIN, TIE_BREAK
from truckroll_env import simulation as sim
from truckroll_env.manoeuvres import ONSET, ONSET_RANGE, nominal_shape
from truckroll_env.model import AXLE_STATE_NAMES, state_index
from truckroll_env.units import KMH

#: Steering (rad) and steering rate (rad/s) values closer than this count as equal: two scenarios
#: share a node while every observed value agrees to this tolerance.
EQUAL_TOL = 1e-12
#: The env's onset range (s): what :func:`draw_scenarios` re-times hand-made sets over.
ONSET_RANGE_S = ONSET_RANGE
#: The preview lengths of the value-of-preview table (s).
DEFAULT_PREVIEWS_S = (0.0, 0.5, 1.0, 2.0, math.inf)

_N = len(AXLE_STATE_NAMES)  # states of the antisymmetric model
_DP = tuple(state_index(("dP_f", "dP_r"), AXLE_STATE_NAMES).tolist())  # its pressures


# ----------------------------------------------------------------------------- scenario sets


@dataclass(frozen=True, eq=False)
class ScenarioSet:
    """Steering scenarios on one plant (one speed), as the env holds them over each step.

    :param plant: the discrete plant every scenario is driven on (the 14-state env plant).
    :param steering: ``(S, L)`` steering angle (rad) held over steps ``0 .. L-1``.
    :param steering_rate: ``(S, L)`` steering rate (rad/s) the ``"state"`` observation reports at
        each step, or None (then only the angles are observed).
    :param labels: one name per scenario.
    :param episodes: per scenario an :class:`~truckroll_env.simulation.Episode` with this steering
        (for :func:`agents.oracle.simulate_actions`), or None where built from a bare array.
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


# ----------------------------------------------------------------------------- the tree


def _refine(labels: np.ndarray, columns: np.ndarray) -> np.ndarray:
    """Split each group of ``labels`` by the values of ``columns`` ``(S, m)``; contiguous ids."""
    for c in columns.T:
        order = np.lexsort((c, labels))
        ls, cs = labels[order], c[order]
        new_group = np.concatenate([[True], (ls[1:] != ls[:-1]) | (np.diff(cs) > EQUAL_TOL)])
        labels = np.empty_like(labels)
        labels[order] = np.cumsum(new_group) - 1
    return labels


@dataclass(frozen=True, eq=False)
class ScenarioTree:
    """Non-anticipativity groups: ``node_of[s, k]`` is the node of scenario ``s`` at step ``k``.

    :param node_of: ``(S, N)`` global node index (nodes of step ``k`` are
        ``offsets[k] .. offsets[k+1]-1``).
    :param offsets: ``(N + 1,)`` first node of each step.
    :param parent: ``(M,)`` the node of step ``k - 1`` each node descends from (-1 at step 0).
    :param unseen: ``(M,)`` True where every value observed so far is zero (no steering yet).
    """

    node_of: np.ndarray
    offsets: np.ndarray
    parent: np.ndarray
    unseen: np.ndarray

    @property
    def n_nodes(self) -> int:
        """Number of nodes ``M``."""
        return int(self.offsets[-1])


def build_tree(
    steering: np.ndarray, preview_steps: int | None, steering_rate: np.ndarray | None = None
) -> ScenarioTree:
    """The scenario tree of ``(S, N)`` steering with ``preview_steps`` of preview (None: all).

    At step ``k`` a policy has seen the steering of steps ``0 .. min(k + P, N - 1)`` and, if
    ``steering_rate`` is given, the rates of steps ``0 .. k``; scenarios that agree on all of it
    (to :data:`EQUAL_TOL`) share a node. Steering past the horizon is left out: scenarios that
    agree on the whole horizon have the same cost, so splitting them cannot lower the bound.
    """
    S, N = steering.shape
    P = N if preview_steps is None else int(preview_steps)
    labels = np.zeros(S, dtype=np.int64)
    seen = np.zeros(S, dtype=bool)
    node_of = np.zeros((S, N), dtype=np.int64)
    offsets = np.zeros(N + 1, dtype=np.int64)
    parents: list[np.ndarray] = []
    unseen: list[np.ndarray] = []
    end = -1  # last steering step already observed
    for k in range(N):
        new_end = min(k + P, N - 1)
        cols = [steering[:, end + 1 : new_end + 1]]
        if steering_rate is not None:
            cols.append(steering_rate[:, k : k + 1])
        block = np.hstack(cols)
        labels = _refine(labels, block)
        seen |= np.any(np.abs(block) > EQUAL_TOL, axis=1)
        end = new_end
        n_k = int(labels.max()) + 1
        offsets[k + 1] = offsets[k] + n_k
        node_of[:, k] = offsets[k] + labels
        first = np.zeros(n_k, dtype=np.int64)
        first[labels] = np.arange(S)  # any member of each group
        parents.append(np.full(n_k, -1) if k == 0 else node_of[first, k - 1])
        unseen.append(~seen[first])
    return ScenarioTree(node_of, offsets, np.concatenate(parents), np.concatenate(unseen))


# ----------------------------------------------------------------------------- the LP


@dataclass(frozen=True, eq=False)
class PreviewBoundResult:
    """The optimum of :func:`preview_bound` (SI units).

    :param preview_s: the preview ``T`` (s; ``inf``: clairvoyant); ``preview_steps`` it in steps
        (None for ``inf``).
    :param mean_peak: the bound: the mean over the scenarios of ``peaks`` (-).
    :param peaks: ``(S,)`` each scenario's predicted ``max_k max(|R_f,k|, |R_r,k|)`` (-).
    :param actions: ``(S, N, 4)`` normalised env actions per scenario (equal where the tree says).
    :param R: ``(S, N + 1, 2)`` predicted ``R_f, R_r``; ``susp_roll`` the same for ``phi - phi_u``
        (rad); ``pressures`` ``(S, N + 1, 2)`` the reduced ``dP_f, dP_r`` (Pa).
    :param relax_relief: whether the relief was relaxed (free pressure reset).
    :param n_nodes: tree nodes; ``n_variables`` LP columns; ``n_equalities``, ``n_inequalities``.
    :param build_time: time to build the tree and the LP (s); ``solve_time`` of ``linprog`` (s).
    :param symmetry: ``"none"``, or ``"mirror"`` if only one direction was solved and mirrored.
    :param n_subtrees: independent LPs solved (scenarios apart from step 0 on share nothing);
        sizes and times are their sums.
    """

    preview_s: float
    preview_steps: int | None
    mean_peak: float
    peaks: np.ndarray
    actions: np.ndarray
    R: np.ndarray
    susp_roll: np.ndarray
    pressures: np.ndarray
    relax_relief: bool
    n_nodes: int
    n_variables: int
    n_equalities: int
    n_inequalities: int
    build_time: float
    solve_time: float
    status: int
    message: str
    symmetry: str
    n_subtrees: int

    @property
    def n_scenarios(self) -> int:
        """Number of scenarios."""
        return int(self.peaks.size)


def preview_steps_of(preview_s: float, dt: float) -> int | None:
    """Whole steps of a preview of ``preview_s`` seconds (None for ``inf``); ValueError if < 0."""
    try:
        T = float(preview_s)
    except (TypeError, ValueError):
        raise ValueError(f"preview_s must be a number of seconds >= 0 or inf, got {preview_s!r}") from None
    if math.isnan(T) or T < 0:
        raise ValueError(f"preview_s must be >= 0 s or inf, got {preview_s!r}")
    if math.isinf(T):
        return None
    steps = T / dt
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise ValueError(f"preview_s = {T} s is not a whole number of steps of dt = {dt} s")
    return int(round(steps))


def _scaled_plant(plant: sim.Plant, config: sim.EnvConfig) -> dict[str, np.ndarray]:
    """The antisymmetric plant in the scaled variables of :func:`agents.oracle.clairvoyant_bound`."""
    act, veh = config.actuator, plant.model.vehicle
    reduced = plant.model.antisymmetric()
    Ad, Bd1, Bd2 = reduced.discretize(config.dt)
    C, D1, D2 = reduced.output_matrix(["R_f", "R_r", "susp_roll_f", "susp_roll_r"])
    if np.any(D1) or np.any(D2):  # pragma: no cover - the LP reads outputs from the state
        raise RuntimeError("R and suspension roll must be functions of the state alone")
    lift_f, lift_r = veh.liftoff_axle_roll
    S = np.array(
        [sim.SCALE_BETA, sim.SCALE_YAW_RATE, sim.SCALE_ROLL, sim.SCALE_ROLL_RATE, lift_f, lift_r,
         act.P_s, act.K_v * act.i_max, act.P_s, act.K_v * act.i_max]
    )  # fmt: skip
    return {
        "S": S,
        "As": Ad * S[None, :] / S[:, None],
        "Bs": Bd2 * act.i_max / S[:, None],
        "ws": Bd1[:, 0] / S,
        "Cs": C * S[None, :],
        "C": C,
    }


def _mirror_pairs(steering: np.ndarray) -> np.ndarray | None:
    """``partner[s]``: the scenario whose steering is ``-steering[s]`` (None if some have none)."""
    S = steering.shape[0]
    partner = np.full(S, -1)
    for s in range(S):
        match = np.flatnonzero(np.all(np.abs(steering + steering[s]) <= EQUAL_TOL, axis=1))
        if match.size == 0:
            return None
        partner[s] = match[0]
    return partner


def _first_sign(values: np.ndarray) -> np.ndarray:
    """Per row, the sign of its first value beyond :data:`EQUAL_TOL` (0 if none)."""
    nonzero = np.abs(values) > EQUAL_TOL
    first = np.argmax(nonzero, axis=1)
    return np.where(nonzero.any(axis=1), np.sign(values[np.arange(values.shape[0]), first]), 0.0)


def preview_bound(
    scenarios: ScenarioSet,
    config: sim.EnvConfig,
    preview_s: float = 0.0,
    *,
    relax_relief: bool = False,
    travel_limit: bool = True,
    tie_break: float = TIE_BREAK,
    zero_until_seen: bool = False,
    use_mirror: bool = False,
    method: str = "highs-ipm",
) -> PreviewBoundResult:
    """The least mean peak ``max|R|`` over ``scenarios`` of any policy with ``preview_s`` of preview.

    One LP over the scenario tree (:func:`build_tree`), the env's limits from ``config`` as in
    :func:`agents.oracle.clairvoyant_bound` (whose scaling and tie-break it shares, so that at
    ``preview_s = inf`` it is exactly the mean of the per-scenario clairvoyant LPs).

    :param scenarios: the scenario set (one plant); its steering must cover the horizon.
    :param config: the env configuration (dt and limits) the scenarios were drawn with.
    :param preview_s: preview ``T`` (s), a whole number of steps, or ``math.inf``.
    :param relax_relief: let a free relief flow reset the pressures (within ``|dP| <= P_s``), as
        ``clairvoyant_bound(relax_relief=True)``: a bound valid for policies that open the relief
        valves too (see ``docs/oracle.md``).
    :param travel_limit: impose ``|phi - phi_u| <= susp_roll_max`` per axle.
    :param tie_break: weight of the scenario-weighted L1 norm of the normalised currents.
    :param zero_until_seen: force zero current at every node that has observed only zeros (no
        steering yet): the LP of the symmetry check.
    :param use_mirror: if the set holds the mirror image of every scenario, solve only one
        direction with ``zero_until_seen`` (a symmetric optimum exists, and it is zero on the nodes
        both directions share) and mirror it: the same optimum from a half-size LP.
    :param method: HiGHS solver of ``linprog`` (``"highs-ipm"``, ``"highs-ds"``, ``"highs"``).
    :raises ValueError: on a bad argument; ``RuntimeError`` if HiGHS finds no optimum.
    """
    if not isinstance(scenarios, ScenarioSet):
        raise ValueError(f"scenarios must be a ScenarioSet, got {scenarios!r}")
    if not isinstance(config, sim.EnvConfig):
        raise ValueError(f"config must be a truckroll_env.simulation.EnvConfig, got {config!r}")
    if not math.isclose(scenarios.dt, config.dt, rel_tol=1e-12):
        raise ValueError(
            f"the scenarios' dt = {scenarios.dt} s differs from config.dt = {config.dt} s"
        )
    if method not in HIGHS_METHODS:
        raise ValueError(f"unknown method {method!r}; valid: {', '.join(HIGHS_METHODS)}")
    if not (isinstance(tie_break, (int, float)) and math.isfinite(tie_break) and tie_break >= 0):
        raise ValueError(f"tie_break must be a finite number >= 0, got {tie_break!r}")
    P = preview_steps_of(preview_s, config.dt)
    steering, rates = scenarios.steering, scenarios.steering_rate
    S_all = steering.shape[0]
    if use_mirror:
        partner = _mirror_pairs(steering)
        if partner is None:
            raise ValueError("use_mirror needs the mirror image of every scenario in the set")
        direction = _first_sign(steering)
        if rates is not None and np.any(direction * _first_sign(rates) < 0):
            raise ValueError("use_mirror: a scenario's steering and rate start in opposite senses")
        keep = np.flatnonzero((direction > 0) | ((direction == 0) & (partner >= np.arange(S_all))))
        solved = _solve(steering[keep], None if rates is None else rates[keep], scenarios.plant,
                        config, P, relax_relief, travel_limit, tie_break, True, method)  # fmt: skip
        index = np.zeros(S_all, dtype=np.int64)
        sign = np.ones(S_all)
        index[keep] = np.arange(keep.size)
        for s in np.setdiff1d(np.arange(S_all), keep):
            index[s], sign[s] = index[partner[s]], -1.0
        arrays = {k: v[index] * (sign[:, None, None] if k != "peaks" else 1.0)
                  for k, v in solved["arrays"].items()}  # fmt: skip
        symmetry = "mirror"
    else:
        solved = _solve(steering, rates, scenarios.plant, config, P, relax_relief, travel_limit,
                        tie_break, zero_until_seen, method)  # fmt: skip
        arrays = solved["arrays"]
        symmetry = "none"
    return PreviewBoundResult(
        preview_s=math.inf if P is None else P * config.dt,
        preview_steps=P,
        mean_peak=float(arrays["peaks"].mean()),
        peaks=arrays["peaks"],
        actions=arrays["actions"],
        R=arrays["R"],
        susp_roll=arrays["susp_roll"],
        pressures=arrays["pressures"],
        relax_relief=bool(relax_relief),
        symmetry=symmetry,
        **solved["stats"],
    )


def _solve(
    steering: np.ndarray,
    rates: np.ndarray | None,
    plant: sim.Plant,
    config: sim.EnvConfig,
    P: int | None,
    relax_relief: bool,
    travel_limit: bool,
    tie_break: float,
    zero_until_seen: bool,
    method: str,
) -> dict[str, Any]:
    """Solve the tree LP, one LP per subtree: scenarios that differ at step 0 share no variable.

    At ``T = inf`` every scenario is its own subtree (the clairvoyant LPs one by one); with a short
    preview before every onset there is one. Splitting is exact (the objective is a weighted sum).
    """
    roots = build_tree(steering, P, rates).node_of[:, 0]
    if np.all(roots == roots[0]):
        return _solve_tree(steering, rates, plant, config, P, relax_relief, travel_limit,
                           tie_break, zero_until_seen, method)  # fmt: skip
    parts = []
    for root in np.unique(roots):
        members = np.flatnonzero(roots == root)
        sub_rates = None if rates is None else rates[members]
        parts.append((members, _solve_tree(steering[members], sub_rates, plant, config, P,
                                           relax_relief, travel_limit, tie_break,
                                           zero_until_seen, method)))  # fmt: skip
    arrays: dict[str, np.ndarray] = {}
    for key, value in parts[0][1]["arrays"].items():
        arrays[key] = np.zeros((steering.shape[0], *value.shape[1:]))
        for members, part in parts:
            arrays[key][members] = part["arrays"][key]
    stats = {key: sum(part["stats"][key] for _, part in parts) for key in
             ("n_nodes", "n_variables", "n_equalities", "n_inequalities", "build_time",
              "solve_time")}  # fmt: skip
    stats["status"] = 0
    stats["message"] = "; ".join(sorted({part["stats"]["message"] for _, part in parts}))
    stats["n_subtrees"] = len(parts)
    return {"arrays": arrays, "stats": stats}


def _solve_tree(
    steering: np.ndarray,
    rates: np.ndarray | None,
    plant: sim.Plant,
    config: sim.EnvConfig,
    P: int | None,
    relax_relief: bool,
    travel_limit: bool,
    tie_break: float,
    zero_until_seen: bool,
    method: str,
) -> dict[str, Any]:
    t0 = time.perf_counter()
    S_n, N = steering.shape
    n = _N
    tree = build_tree(steering, P, rates)
    M = tree.n_nodes
    m = _scaled_plant(plant, config)
    As, Bs, ws, Cs, Sc = m["As"], m["Bs"], m["ws"], m["Cs"], m["S"]
    act = config.actuator
    limit = config.vehicle.susp_roll_max if travel_limit else None

    # columns: xs (M n) | a+ (M 2) | a- (M 2) | m (M)
    ix, ip = 0, M * n
    im = ip + 2 * M
    iz = im + 2 * M
    ir = iz + M
    n_var = ir

    has_parent = tree.parent >= 0
    child = np.flatnonzero(has_parent)
    Pmat = sp.csr_matrix(
        (np.ones(child.size), (child, tree.parent[child])), shape=(M, M)
    )  # node -> its parent
    X = sp.eye(M * n, format="csr") - sp.kron(Pmat, sp.csr_matrix(As), format="csr")
    U = sp.kron(sp.eye(M), sp.csr_matrix(Bs), format="csr")
    A_eq = sp.hstack([X, -U, U, sp.csr_matrix((M * n, M))], format="csr")
    # steering of each node at its own step (equal within the node)
    step_of = np.repeat(np.arange(N), np.diff(tree.offsets))
    member = np.zeros(M, dtype=np.int64)
    member[tree.node_of.T.reshape(-1)] = np.tile(np.arange(S_n), N)
    w_node = steering[member, step_of]
    b_eq = (w_node[:, None] * ws[None, :]).reshape(-1)
    if relax_relief:
        # a free relief flow r in the pressure rows (dP_{k+1} = ... + r_k, |dP| <= P_s) makes
        # those rows say nothing: drop them (and r) rather than carry free columns, which stall
        # the interior-point solver (measured: status 4 on the 30-scenario library)
        kept = np.flatnonzero(~np.isin(np.arange(M * n) % n, _DP))
        A_eq, b_eq = A_eq[kept], b_eq[kept]

    # per node: +-R_{f,r}(xs) - m <= 0, +-s_{f,r}(xs) <= limit; per child: m_parent - m <= 0
    out_rows = Cs if limit is not None else Cs[:2]
    n_out = out_rows.shape[0]
    G = sp.kron(sp.eye(M), sp.csr_matrix(np.vstack([out_rows, -out_rows])), format="csr")
    z_col = np.zeros((2 * n_out, 1))
    z_col[[0, 1, n_out, n_out + 1], 0] = -1.0
    Z = sp.kron(sp.eye(M), sp.csr_matrix(z_col), format="csr")
    per_node = sp.hstack([G, sp.csr_matrix((G.shape[0], 4 * M)), Z])
    run = sp.csr_matrix(
        (np.r_[np.ones(child.size), -np.ones(child.size)],
         (np.r_[np.arange(child.size), np.arange(child.size)],
          np.r_[iz + tree.parent[child], iz + child])),
        shape=(child.size, n_var),
    )  # fmt: skip
    A_ub = sp.vstack([per_node, run], format="csr")
    b_row = np.zeros(2 * n_out)
    if limit is not None:
        b_row[[2, 3, n_out + 2, n_out + 3]] = limit * (1.0 - RELIEF_MARGIN)
    b_ub = np.r_[np.tile(b_row, M), np.zeros(child.size)]

    lower = np.full(n_var, -np.inf)
    upper = np.full(n_var, np.inf)
    relief = act.P_s * (1.0 - RELIEF_MARGIN)
    for j in _DP:
        lower[ix + j : ip : n] = -relief / Sc[j]
        upper[ix + j : ip : n] = relief / Sc[j]
    lower[ip:iz], upper[ip:iz] = 0.0, 1.0
    if zero_until_seen:
        for base in (ip, im):
            for c in range(2):
                upper[base + 2 * np.flatnonzero(tree.unseen) + c] = 0.0
    lower[iz:ir] = 0.0
    weight = np.bincount(tree.node_of.reshape(-1), minlength=M) / S_n  # scenarios per node / S
    cost = np.zeros(n_var)
    last = np.arange(tree.offsets[N - 1], M)
    cost[iz + last] = weight[last]
    cost[ip:iz] = 2.0 * tie_break * np.tile(np.repeat(weight, 2), 2)
    build_time = time.perf_counter() - t0

    t0 = time.perf_counter()
    res = scipy.optimize.linprog(
        cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
        bounds=np.column_stack([lower, upper]), method=method,
    )  # fmt: skip
    if res.status == 4 and method == "highs-ipm":
        # numerical trouble of the interior point (met on large relaxed-relief trees): simplex
        res = scipy.optimize.linprog(
            cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
            bounds=np.column_stack([lower, upper]), method="highs-ds",
        )  # fmt: skip
        res.message = f"highs-ipm failed (status 4), highs-ds: {res.message}"
    solve_time = time.perf_counter() - t0
    if res.status != 0 or res.x is None:
        raise RuntimeError(
            f"HiGHS found no optimum for the preview bound (status {res.status}: {res.message}) "
            f"on {S_n} scenarios at {plant.model.speed / KMH:.1f} km/h, preview "
            f"{'inf' if P is None else P} steps"
        )

    xs = res.x[ix:ip].reshape(M, n)
    a = res.x[ip:im].reshape(M, 2) - res.x[im:iz].reshape(M, 2)
    x_scn = np.zeros((S_n, N + 1, n))
    x_scn[:, 1:] = xs[tree.node_of] * Sc[None, None, :]
    out = x_scn @ m["C"].T  # (S, N+1, 4): R_f, R_r, s_f, s_r
    a_scn = np.clip(a[tree.node_of], -1.0, 1.0)
    actions = np.stack([-a_scn[..., 0], a_scn[..., 0], -a_scn[..., 1], a_scn[..., 1]], axis=-1)
    return {
        "arrays": {
            "peaks": np.abs(out[..., :2]).max(axis=(1, 2)),
            "actions": actions,
            "R": out[..., :2].copy(),
            "susp_roll": out[..., 2:].copy(),
            "pressures": x_scn[..., list(_DP)].copy(),
        },
        "stats": {
            "n_nodes": M,
            "n_variables": n_var,
            "n_equalities": A_eq.shape[0],
            "n_inequalities": A_ub.shape[0],
            "build_time": build_time,
            "solve_time": solve_time,
            "status": int(res.status),
            "message": str(res.message),
            "n_subtrees": 1,
        },
    }


# ----------------------------------------------------------------------------- table, figure, CLI


def value_of_preview(
    scenarios: ScenarioSet,
    config: sim.EnvConfig,
    previews_s: Sequence[float] = DEFAULT_PREVIEWS_S,
    **kwargs: Any,
) -> list[PreviewBoundResult]:
    """:func:`preview_bound` at each preview of ``previews_s`` (s), same keyword arguments."""
    return [preview_bound(scenarios, config, T, **kwargs) for T in previews_s]


def format_table(
    strict: Sequence[PreviewBoundResult], relaxed: Sequence[PreviewBoundResult] | None = None
) -> str:
    """The value-of-preview table (markdown), the relaxed-relief form beside the strict one.

    Sizes are the first form's; the ratio is to its ``T = inf`` row if it has one. Pass the
    relaxed results alone as ``strict`` to tabulate only them (the header says which).
    """
    clair = strict[-1].mean_peak if math.isinf(strict[-1].preview_s) else None
    first = "relaxed relief" if strict[0].relax_relief else "relief shut"
    rows = [
        f"| preview T (s) | bound, {first} | / clairvoyant | bound, relaxed relief | "
        "nodes | columns | rows (eq + ineq) | solve (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k, r in enumerate(strict):
        rel = relaxed[k] if relaxed else None
        ratio = f"{r.mean_peak / clair:.3f}" if clair else "-"
        solve = f"{r.solve_time:.1f}" + (f" + {rel.solve_time:.1f}" if rel else "")
        rows.append(
            f"| {'inf' if math.isinf(r.preview_s) else f'{r.preview_s:g}'} | {r.mean_peak:.4f} | "
            f"{ratio} | {f'{rel.mean_peak:.4f}' if rel else '-'} | {r.n_nodes} | "
            f"{r.n_variables} | {r.n_equalities} + {r.n_inequalities} | {solve} |"
        )
    return "\n".join(rows)


def plot_bounds(
    strict: Sequence[PreviewBoundResult],
    relaxed: Sequence[PreviewBoundResult] | None,
    path: Path,
    title: str = "",
) -> None:
    """The bound against the preview ``T`` (the ``inf`` point drawn at the right, labelled)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    finite = [r.preview_s for r in strict if math.isfinite(r.preview_s)]
    x_inf = (max(finite) if finite else 1.0) * 1.25 + 0.25
    xs = [x_inf if math.isinf(r.preview_s) else r.preview_s for r in strict]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(xs, [r.mean_peak for r in strict], "o-", label="relief valves shut")
    if relaxed:
        ax.plot(xs, [r.mean_peak for r in relaxed], "s--", label="relaxed relief (valid for all)")
    ax.set_xticks(xs, ["inf" if math.isinf(r.preview_s) else f"{r.preview_s:g}" for r in strict])
    ax.set_xlabel("preview T (s)")
    ax.set_ylabel("bound on the mean peak max|R| (-), lower is better")
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _parse_preview(text: str) -> float:
    if text.lower() in ("inf", "infinity"):
        return math.inf
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"preview must be seconds >= 0 or 'inf', got {text!r}") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"preview must be seconds >= 0 or 'inf', got {text!r}")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: the value-of-preview table and figure on a scenario set drawn at one speed."""
    parser = argparse.ArgumentParser(
        prog="python -m agents.preview_bound",
        description="The causal and preview bounds on a scenario set at one speed.",
    )
    parser.add_argument("--preview-s", type=_parse_preview, nargs="+",
                        default=list(DEFAULT_PREVIEWS_S), help="previews T (s), or inf")  # fmt: skip
    parser.add_argument("--scenarios", type=int, default=15,
                        help="scenarios drawn (the mirrored set holds twice as many)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--speed-kmh", type=float, default=80.0)
    parser.add_argument("--seconds", type=float, default=sim.EPISODE_SECONDS, help="horizon (s)")
    parser.add_argument("--dt", type=float, default=sim.DEFAULT_DT, help="control period (s)")
    parser.add_argument("--set", choices=("drawn", "mirrored", "library"), default="mirrored",
                        help="drawn: env draws, random onset and direction; mirrored: the same "
                        "plus every scenario's mirror image (solved by symmetry, half the LP); "
                        "library: 5 manoeuvres x onsets 1, 2, 3 s x both directions")  # fmt: skip
    parser.add_argument("--form", choices=("both", "strict", "relaxed"), default="both")
    parser.add_argument("--out", type=Path, default=None, help="directory for the figure")
    args = parser.parse_args(argv)
    try:
        config = sim.EnvConfig(dt=args.dt)
        if not (math.isfinite(args.seconds) and args.seconds > 0):
            raise ValueError(f"--seconds must be positive, got {args.seconds!r}")
        steps = int(round(args.seconds / config.dt))
        if args.set == "library":
            scenarios = library_scenarios(args.speed_kmh, steps, dt=config.dt)
        else:
            draw = env_draw(args.speed_kmh, dt=config.dt)
            scenarios = draw_scenarios(args.scenarios, args.seed, steps, draw,
                                       both_directions=args.set == "mirrored")  # fmt: skip
        use_mirror = args.set != "drawn"
        title = (f"{scenarios.n_scenarios} scenarios ({args.set}, seed {args.seed}) at "
                 f"{args.speed_kmh:g} km/h, {steps} steps of {config.dt:g} s")  # fmt: skip
        print(title, flush=True)
        t0 = time.perf_counter()
        forms = {"both": (False, True), "strict": (False,), "relaxed": (True,)}[args.form]
        results: dict[bool, list[PreviewBoundResult]] = {relax: [] for relax in forms}
        for T in args.preview_s:
            for relax in forms:
                r = preview_bound(scenarios, config, T, use_mirror=use_mirror, relax_relief=relax)
                results[relax].append(r)
                print(f"  T = {r.preview_s:g} s, {'relaxed' if relax else 'strict'} relief: "
                      f"{r.mean_peak:.4f} ({r.n_variables} columns, {r.n_equalities} + "
                      f"{r.n_inequalities} rows, solve {r.solve_time:.1f} s)", flush=True)  # fmt: skip
    except (ValueError, RuntimeError) as exc:
        parser.exit(2, f"error: {exc}\n")
    print(f"total {time.perf_counter() - t0:.0f} s")
    strict = results.get(False)
    relaxed = results.get(True)
    main_form = strict if strict is not None else relaxed
    assert main_form is not None
    print(format_table(main_form, relaxed if strict is not None else None))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        path = args.out / f"preview_bound_{args.speed_kmh:g}.png"
        plot_bounds(main_form, relaxed if strict is not None else None, path, title)
        print(f"figure: {path}")
        # the numbers, for `python -m agents.evaluate --scenario-set ... --bounds FILE`
        record = {
            "set": args.set, "scenarios": args.scenarios, "seed": args.seed,
            "speed_kmh": args.speed_kmh, "steps": steps, "dt": config.dt,
            "bounds": [
                {"preview_s": None if math.isinf(r.preview_s) else r.preview_s,
                 "relax_relief": r.relax_relief, "mean_peak": r.mean_peak,
                 "columns": r.n_variables, "rows": r.n_equalities + r.n_inequalities,
                 "solve_s": r.solve_time}
                for form in results.values() for r in form
            ],
        }  # fmt: skip
        json_path = args.out / f"preview_bound_{args.speed_kmh:g}.json"
        json_path.write_text(json.dumps(record, indent=2))
        print(f"numbers: {json_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = [
    "PreviewBoundResult",
    "ScenarioSet",
    "ScenarioTree",
    "build_tree",
    "draw_scenarios",
    "env_draw",
    "format_table",
    "library_scenarios",
    "plot_bounds",
    "preview_bound",
    "preview_steps_of",
    "scenario_set",
    "transform_episode",
    "value_of_preview",
]
