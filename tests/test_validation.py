"""Every env argument and reset option is validated: a valid env or a ValueError, never another
exception, never a long wait; memory stays bounded over many randomised resets."""

from __future__ import annotations

import contextlib
import dataclasses
import re
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from truckroll_env.env import TruckRollEnv
from truckroll_env.params import ActuatorParams, VehicleParams
from truckroll_env.reward import RewardWeights
from truckroll_env.simulation import EnvConfig, RandomizationRanges
from truckroll_env.vector import TruckRollVectorEnv

#: anything a user might pass: numbers of every kind and size, bools, strings, None, sequences
ANYTHING = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(1e-14, 1e3).map(np.float32),
    st.floats(-1e3, 1e3).map(np.float64),
    st.integers(-5, 5).map(np.int64),
    st.text(max_size=6),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=3),
    st.tuples(st.floats(-1e20, 1e20), st.floats(-1e20, 1e20)),
    st.sampled_from(["dlc", "state", "sensors", "antisymmetric", "published", "NEXT_STEP"]),
)
#: values near the valid ranges, so that the fuzz reaches the envs that build
PLAUSIBLE: dict[str, st.SearchStrategy] = {
    "dt": st.floats(1e-12, 20.0) | st.sampled_from([0.001, 0.02, 0.1, 0.11, 2e-4]),
    "variant": st.sampled_from(["consistent", "published", "v2"]),
    "vehicle": st.sampled_from([VehicleParams(), VehicleParams(h=100.0), ActuatorParams()]),
    "actuator": st.sampled_from([ActuatorParams(), ActuatorParams.alleyne_hedrick(), 3]),
    "reward_weights": st.sampled_from([RewardWeights(), RewardWeights(violation=0.0), {}]),
    "action_mode": st.sampled_from(["independent", "antisymmetric", "common", 2]),
    "observation": st.sampled_from(["state", "sensors", "pixels", None]),
    "sensor_noise": st.floats(-1, 2) | st.just("0.1"),
    "manoeuvres": st.lists(st.sampled_from(["dlc", "slc", "step", "fishhook", "random", "loop"]),
                           max_size=3) | st.just(None) | st.just("dlc"),  # fmt: skip
    "speed_range_kmh": st.tuples(st.floats(0, 200), st.floats(0, 200)) | st.just((60, 1e20)),
    "target_peak_load_transfer": st.tuples(st.floats(-1, 3), st.floats(-1, 3)),
    "randomize": st.sampled_from([True, False, "no", np.bool_(True), 1]),
    "randomization": st.sampled_from([RandomizationRanges(), None, (0.8, 1.2)]),
    "terminate_on_travel_limit": st.sampled_from([True, False, "no", 0]),
    "steering_preview": st.floats(-1, 6) | st.sampled_from([0.0, 0.01, 0.1, 1.0, 5.0]),
    "vary_manoeuvres": st.sampled_from([True, False, "yes"]),
    "reward": st.sampled_from(["quadratic", "peak", "Peak", None]),
    "steering_history": st.floats(-1, 6) | st.sampled_from([0.0, 0.01, 0.1, 2.0, True]),
}
FIELDS = [f.name for f in dataclasses.fields(EnvConfig)]
OPTIONS: dict[str, st.SearchStrategy] = {
    "manoeuvre": st.sampled_from(["dlc", "slc", "step", "fishhook", "sine_dwell", "random", "x"]),
    "speed_kmh": st.floats(-10, 400) | st.just(1e20) | st.just(True),
    "amplitude_deg": st.floats(-1, 30) | st.just(1e6),
    "target_peak_load_transfer": st.floats(-1, 3),
    "onset_s": st.floats(-1, 5),
    "direction": st.sampled_from([1, -1, 0, 2, 1.0, "left"]),
    "shape": st.sampled_from([None, {"period": 2.0}, {"period": 9.0}, {"nope": 1}]),
}


def _either_valid_or_value_error(build, allowed_s: float = 1.0) -> None:
    start = time.perf_counter()
    with contextlib.suppress(ValueError):
        build()
    assert time.perf_counter() - start < allowed_s


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kwargs=st.fixed_dictionaries(
        {}, optional={name: PLAUSIBLE.get(name, ANYTHING) | ANYTHING for name in FIELDS}
    ),
    options=st.fixed_dictionaries({}, optional={k: v | ANYTHING for k, v in OPTIONS.items()}),
)
def test_any_argument_and_option_gives_an_env_or_a_value_error(kwargs, options) -> None:
    def build() -> None:
        env = TruckRollEnv(**kwargs)
        obs, _ = env.reset(seed=0, options=options)
        assert env.observation_space.contains(obs)
        obs, reward, *_ = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and 0.0 <= reward <= 1.0

    _either_valid_or_value_error(build)


@settings(max_examples=60, deadline=None)
@given(
    num_envs=ANYTHING | st.integers(0, 2_000) | st.sampled_from([65_536, 70_000, 10**9]),
    max_episode_steps=ANYTHING | st.integers(-2, 700),
    autoreset_mode=ANYTHING | st.sampled_from(["NEXT_STEP", "SAME_STEP", "DISABLED", "NextStep"]),
)
def test_any_batched_argument_gives_an_env_or_a_value_error(
    num_envs, max_episode_steps, autoreset_mode
) -> None:
    def build() -> None:
        venv = TruckRollVectorEnv(num_envs, max_episode_steps=max_episode_steps,
                                  autoreset_mode=autoreset_mode)  # fmt: skip
        venv.reset(seed=0)
        venv.step(venv.action_space.sample())

    # a second, plus each truck's own reset (an episode to draw: well under a millisecond)
    n = num_envs if isinstance(num_envs, int) and 0 < num_envs <= 2_000 else 0
    _either_valid_or_value_error(build, allowed_s=1.0 + 2e-3 * n)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 11}, r"dt must be a positive number of seconds in \[0.001, 0.1\], got 11"),
        ({"dt": 1e-12}, r"dt must be a positive number of seconds in \[0.001, 0.1\]"),
        ({"dt": True}, "dt must be a positive number of seconds"),
        ({"speed_range_kmh": (60, 1e20)}, r"speed_range_kmh must be a \(low, high\) pair inside \[10, 150\]"),
        ({"terminate_on_travel_limit": "no"}, "terminate_on_travel_limit must be True or False, got 'no'"),
        ({"randomize": "no"}, "randomize must be True or False, got 'no'"),
        ({"sensor_noise": "0.1"}, "sensor_noise must be finite and >= 0"),
        ({"manoeuvres": None}, "manoeuvres must be a non-empty sequence of names, got None"),
        ({"steering_preview": 0.01}, r"steering_preview must be 0 \(off\) or a number of seconds in \[0.1, 5\]"),
        ({"vehicle": VehicleParams(h=100.0)}, "vehicle is statically roll-unstable"),
    ],
)  # fmt: skip
def test_bad_arguments_name_the_argument_the_value_and_the_range(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        TruckRollEnv(**kwargs)


def test_ranges_inside_their_limits_are_drawn_from() -> None:
    """A valid range is accepted and used: 40 drawn road adhesions fill (0.6, 0.7) and no more."""
    env = TruckRollEnv(randomize=True, randomization=RandomizationRanges(road_adhesion=(0.6, 0.7)))
    mus = []
    for seed in range(40):
        env.reset(seed=seed)
        mus.append(env.episode.plant.model.vehicle.mu)
    assert 0.6 <= min(mus) < 0.62 and 0.68 < max(mus) <= 0.7


def test_numpy_numbers_are_numbers_and_bools_are_not() -> None:
    env = TruckRollEnv(dt=np.float32(0.02), sensor_noise=np.float64(0.01))
    assert env.dt == pytest.approx(0.02, rel=1e-7)
    for bad in ({"sensor_noise": True}, {"steering_preview": True}):
        with pytest.raises(ValueError, match="must be"):
            TruckRollEnv(**bad)
    with pytest.raises(ValueError, match=r"road_adhesion must be a \(low, high\) pair inside"):
        RandomizationRanges(road_adhesion=(5, 6))


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"speed_kmh": 1e20}, "option speed_kmh must be a number of at least 10 and at most 150 km/h"),
        ({"speed_kmh": 300}, "option speed_kmh must be a number of at least 10 and at most 150 km/h"),
        ({"amplitude_deg": 1e6}, "option amplitude_deg must be a positive number of at most 20 deg"),
        ({"amplitude_deg": True}, "option amplitude_deg must be a positive number"),
        ({"amplitude_deg": 2.0, "target_peak_load_transfer": 0.8}, "both set the amplitude"),
        ({"onset_s": 4.0}, r"option onset_s must be a number in \[0, 3\], got 4.0"),
        ({"direction": 0}, "option direction must be \\+1 or -1"),
        ({"shape": {"period": 2.0}}, "option shape needs the option manoeuvre"),
        ({"manoeuvre": "slc", "shape": {"period": 9.0}}, r"SlcShape.period must be a number in"),
        ({"manoeuvre": "slc", "shape": {"hold": 1.0}}, "option shape for slc"),
    ],
)  # fmt: skip
def test_bad_reset_options_name_the_option_the_value_and_the_range(options, match) -> None:
    with pytest.raises(ValueError, match=match):
        TruckRollEnv().reset(seed=0, options=options)


def test_every_argument_is_in_the_docstring_table_and_nothing_else() -> None:
    doc = TruckRollEnv.__doc__ or ""
    table = doc[doc.index("## Arguments") : doc.index("## Version History")]
    documented = re.findall(r"^\s*\| ``(\w+)`` \|", table, flags=re.MULTILINE)
    assert documented == ["render_mode", *FIELDS]


def test_memory_stays_bounded_over_ten_thousand_randomised_resets() -> None:
    """The plant and calibration caches are bounded and keep no plant alive past them."""

    def rss_mb() -> float:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * 4096 / 1e6

    env = TruckRollEnv(randomize=True)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    before = rss_mb()
    for seed in range(10_000):
        env.reset(seed=seed)
        if seed % 500 == 0:
            env.step(env.action_space.sample())
    growth = rss_mb() - before
    assert growth < 50.0, growth  # measured: about 14 MB, most of it the 256-plant cache
