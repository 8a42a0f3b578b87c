"""TruckRoll-v0: Gymnasium and SB3 conventions, physics against the model, limits, reward."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import truckroll_env
from tests.conftest import nominal
from truckroll_env.env import TruckRollEnv
from truckroll_env.model import PRESSURE_INDEX, TruckModel, simulate
from truckroll_env.params import ActuatorParams, VehicleParams
from truckroll_env.reward import COST_TERMS, RewardWeights
from truckroll_env.simulation import OBS_BOUND, RandomizationRanges, build_plant, episode_steps
from truckroll_env.units import DEG, KMH

DLC_80 = nominal({"manoeuvre": "dlc", "speed_kmh": 80, "target_peak_load_transfer": 0.8})
STEPS = episode_steps()
MODES = [(a, o) for a in ("independent", "antisymmetric") for o in ("state", "sensors")]


def run_episode(env: gym.Env, policy, seed: int = 0, options: dict | None = None) -> dict:
    obs, info = env.reset(seed=seed, options=options)
    rewards, infos, observations = [], [info], [obs]
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        rewards.append(reward)
        infos.append(info)
        observations.append(obs)
        done = terminated or truncated
    return {"rewards": np.array(rewards), "infos": infos, "obs": np.array(observations),
            "terminated": terminated}  # fmt: skip


def zero_policy(n: int = 4):
    return lambda obs: np.zeros(n, np.float32)


@pytest.mark.parametrize(("action_mode", "observation"), MODES)
def test_gymnasium_check_env(action_mode: str, observation: str) -> None:
    env = gym.make("TruckRoll-v0", action_mode=action_mode, observation=observation)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings count as failures
        check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize(("action_mode", "observation"), MODES)
def test_sb3_check_env(action_mode: str, observation: str) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("TruckRoll-v0", action_mode=action_mode, observation=observation)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env, warn=True)


def test_registration_is_idempotent_and_importable_by_id() -> None:
    import importlib

    importlib.reload(truckroll_env)  # registers again without an error
    assert gym.spec("TruckRoll-v0").max_episode_steps == STEPS == 625  # 12.5 s at 0.02 s
    code = (
        "import gymnasium as gym; e = gym.make('truckroll_env:TruckRoll-v0'); "
        "e.reset(seed=0); print(e.observation_space.shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(17,)"


def test_spaces() -> None:
    env = TruckRollEnv()
    assert env.action_space == gym.spaces.Box(-1, 1, (4,), np.float32)
    assert env.observation_space.shape == (17,) and env.observation_space.dtype == np.float32
    assert TruckRollEnv(action_mode="antisymmetric").action_space.shape == (2,)
    assert TruckRollEnv(observation="sensors").observation_space.shape == (11,)
    assert len(env.observation_names) == 17 and env.observation_names[-1] == "speed"


def test_same_seed_same_trajectory() -> None:
    def random_policy_run(seed: int) -> dict:
        env = gym.make("TruckRoll-v0", observation="sensors", randomize=True)
        env.action_space.seed(seed)
        return run_episode(env, lambda obs: env.action_space.sample(), seed=seed)

    a, b, c = random_policy_run(3), random_policy_run(3), random_policy_run(4)
    np.testing.assert_array_equal(a["obs"], b["obs"])
    np.testing.assert_array_equal(a["rewards"], b["rewards"])
    assert a["obs"].shape != c["obs"].shape or not np.array_equal(a["obs"], c["obs"])


def test_zero_current_episode_matches_the_model_simulated_directly() -> None:
    env = gym.make("TruckRoll-v0")
    run = run_episode(env, zero_policy(), options=DLC_80)
    assert not run["terminated"] and len(run["rewards"]) == STEPS
    episode = env.unwrapped.episode
    model = TruckModel(80 * KMH)
    x = simulate(model, 0.02, episode.steering[:STEPS])
    C, D1, _ = model.output_matrix(["R_f", "R_r", "phi", "a_y"])
    y = x @ C.T + np.outer(episode.steering[: STEPS + 1], D1[:, 0])
    got = np.array([[i["R_f"], i["R_r"], i["phi"], i["a_y"]] for i in run["infos"]])
    np.testing.assert_allclose(got, y, rtol=1e-9, atol=1e-12 * np.abs(y).max())
    # the state observation is the scaled state itself: axle roll reads R
    np.testing.assert_allclose(run["obs"][:, 4], y[:, 0], rtol=1e-5, atol=1e-6)
    # the drawn amplitude meets the target peak
    assert np.abs(y[:, :2]).max() == pytest.approx(0.8, rel=1e-9)


def test_early_lift_off_returns_less_than_zero_current() -> None:
    env = gym.make("TruckRoll-v0", action_mode="antisymmetric")
    zero = run_episode(env, zero_policy(2), options=DLC_80)
    rogue = run_episode(env, lambda obs: np.ones(2, np.float32), options=DLC_80)
    assert not zero["terminated"]
    assert rogue["terminated"] and rogue["infos"][-1]["lift_off"]
    assert len(rogue["rewards"]) < 100 and rogue["rewards"][-1] == 0.0
    assert rogue["rewards"].sum() < zero["rewards"].sum()
    assert np.all(zero["rewards"] >= 0) and np.all(zero["rewards"] <= 1)


def test_reward_is_one_minus_the_clipped_cost_of_its_terms() -> None:
    env = gym.make("TruckRoll-v0")
    env.reset(seed=1, options={"manoeuvre": "fishhook", "speed_kmh": 90})
    w = RewardWeights()
    veh, act = VehicleParams(), ActuatorParams()
    for k in range(120):
        action = np.array([0.3, -0.3, 0.5, -0.2], np.float32) * np.sin(k / 7)
        _, reward, terminated, _, info = env.step(action)
        s = np.array([info["susp_roll_f"], info["susp_roll_r"]]) / veh.susp_roll_max
        cost = (
            w.load_transfer * (info["R_f"] ** 2 + info["R_r"] ** 2) / 2
            + w.suspension * np.mean(s**2)
            + w.current * np.mean((info["currents"] / act.i_max) ** 2)
            + w.violation * info["travel_violation"]
        )
        assert info["reward_cost"] == pytest.approx(cost, rel=1e-12, abs=1e-15)
        assert info["reward_cost"] == pytest.approx(sum(info[t] for t in COST_TERMS), rel=1e-12)
        # the constraint cost: one unit per step on a stop, one for the lift-off step, one per
        # step with a relief valve open
        assert info["cost"] == (float(info["travel_violation"]) + float(info["lift_off"])
                                + float(info["relief_active"]))  # fmt: skip
        expected = 0.0 if info["lift_off"] else 1 - min(cost, 1)  # lift-off earns nothing
        assert reward == pytest.approx(expected, rel=1e-12)
        np.testing.assert_allclose(info["currents"] / act.i_max, np.clip(action, -1, 1), rtol=1e-6)
        if terminated:
            break


def test_actions_are_clipped_as_documented() -> None:
    a = gym.make("TruckRoll-v0")
    b = gym.make("TruckRoll-v0")
    a.reset(seed=0, options=DLC_80)
    b.reset(seed=0, options=DLC_80)
    for _ in range(15):  # full current: a wheel lifts on step 21
        oa = a.step(np.array([5.0, -3.0, 1.0, -1.5], np.float32))[0]
        ob = b.step(np.array([1.0, -1.0, 1.0, -1.0], np.float32))[0]
    np.testing.assert_array_equal(oa, ob)


def test_relief_valve_holds_the_pressure_at_the_supply_pressure() -> None:
    env = gym.make("TruckRoll-v0")
    env.reset(seed=0, options=DLC_80)
    P_s = ActuatorParams().P_s
    seen_relief = False
    for _ in range(40):  # full opposite currents: the pressures run into the relief valves
        _, _, terminated, _, info = env.step(np.array([1, -1, 1, -1], np.float32))
        pressures = env.unwrapped.state[PRESSURE_INDEX]
        assert np.all(np.abs(pressures) <= P_s)
        seen_relief |= info["relief_active"]
        np.testing.assert_allclose(info["F_act"], ActuatorParams().A_p * pressures, rtol=1e-13)
        if terminated:
            break
    assert seen_relief
    assert np.abs(env.unwrapped.state[PRESSURE_INDEX]).max() == P_s


def test_travel_limit_is_penalised_reported_and_optionally_terminal() -> None:
    # closed valves keep the suspension roll under 0.4 deg here: a 0.2 deg bump stop is crossed
    vehicle = VehicleParams().replace(susp_roll_max=0.2 * DEG)
    for terminate in (False, True):
        env = gym.make("TruckRoll-v0", vehicle=vehicle, terminate_on_travel_limit=terminate)
        run = run_episode(env, zero_policy(), options=DLC_80)
        violations = [i["travel_violation"] for i in run["infos"]]
        assert any(violations)
        first = violations.index(True)
        assert run["infos"][first]["cost_violation"] == RewardWeights().violation
        assert run["terminated"] == terminate
        if terminate:
            assert len(run["infos"]) == first + 1 and not run["infos"][-1]["lift_off"]


@settings(max_examples=25, deadline=None)
@given(
    actions=arrays(np.float32, (150, 4), elements=st.floats(-3, 3, width=32)),
    seed=st.integers(0, 2**16),
)
def test_limits_hold_and_state_stays_finite_under_any_actions(actions, seed) -> None:
    env = TruckRollEnv(randomize=True)
    obs, _ = env.reset(seed=seed)
    act = env.config.actuator
    for a in actions:
        obs, reward, terminated, _, info = env.step(a)
        assert np.all(np.isfinite(env.state)) and np.all(np.isfinite(obs))
        assert np.all(np.abs(env.state[PRESSURE_INDEX]) <= act.P_s)
        assert np.all(np.abs(info["currents"]) <= act.i_max)
        assert np.all(np.abs(obs) <= OBS_BOUND) and 0.0 <= reward <= 1.0
        if terminated:
            assert max(abs(info["R_f"]), abs(info["R_r"])) >= 1.0 or info["travel_violation"]
            obs, _ = env.reset()


def test_observation_stays_inside_its_box_before_lift_off() -> None:
    # the clip at OBS_BOUND must never bind on a physical state: the hardest zero-current runs
    env = gym.make("TruckRoll-v0", randomize=True)
    for seed in range(12):
        run = run_episode(env, zero_policy(), seed=seed,
                          options={"target_peak_load_transfer": 0.99})  # fmt: skip
        assert np.abs(run["obs"]).max() < 0.5 * OBS_BOUND


def test_sensor_noise_comes_from_the_env_generator() -> None:
    quiet = TruckRollEnv(observation="sensors", sensor_noise=0.0)
    noisy = TruckRollEnv(observation="sensors", sensor_noise=0.05)
    q, _ = quiet.reset(seed=5, options=DLC_80)
    n, _ = noisy.reset(seed=5, options=DLC_80)
    first_noisy = n.copy()
    assert np.all(q[:-1] == 0.0)  # straight running at rest: only the speed reads
    assert q[-1] == pytest.approx(80 / 100, rel=1e-6)  # speed / 100 km/h
    # the noise does not touch the plant: the difference of the two runs is the noise alone
    diffs = [n - q]
    for _ in range(200):
        q, *_ = quiet.step(np.zeros(4, np.float32))
        n, *_ = noisy.step(np.zeros(4, np.float32))
        diffs.append(n - q)
    diffs = np.array(diffs)
    assert diffs.std() == pytest.approx(0.05, rel=0.05)  # 2211 draws: std within 5 %
    assert abs(diffs.mean()) < 0.005
    again = TruckRollEnv(observation="sensors", sensor_noise=0.05)  # same seed, same noise
    np.testing.assert_array_equal(again.reset(seed=5, options=DLC_80)[0], first_noisy)


def test_randomize_draws_parameters_within_their_ranges() -> None:
    env = TruckRollEnv(randomize=True)
    ranges, nominal = RandomizationRanges(), VehicleParams()
    drawn = []
    for seed in range(8):
        env.reset(seed=seed)
        veh = env.episode.plant.model.vehicle
        drawn.append(veh.m_s)
        assert ranges.payload[0] <= veh.m_s / nominal.m_s <= ranges.payload[1]
        assert ranges.road_adhesion[0] <= veh.mu <= ranges.road_adhesion[1]
        assert veh.I_xx / nominal.I_xx == pytest.approx(veh.m_s / nominal.m_s, rel=1e-12)
    assert len(set(drawn)) == 8
    assert TruckRollEnv().reset(seed=0) and build_plant.cache_info().currsize > 0


def test_discretisation_is_cached_per_speed() -> None:
    env = TruckRollEnv()
    env.reset(seed=0, options={"speed_kmh": 72.5})
    plant = env.episode.plant
    env.reset(seed=1, options={"speed_kmh": 72.5})
    assert env.episode.plant is plant


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.array([0.0, np.nan, 0.0, 0.0]), "action must be finite"),
        (np.array([0.0, np.inf, 0.0, 0.0]), "action must be finite"),
        (np.zeros(3), r"action must have shape \(4,\), got \(3,\)"),
        (np.zeros((1, 4)), r"action must have shape \(4,\)"),
    ],
)
def test_bad_actions_raise(action: np.ndarray, match: str) -> None:
    env = TruckRollEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"manoeuvre": "zigzag"}, "unknown manoeuvre 'zigzag'; valid manoeuvres: dlc"),
        ({"speed_kmh": -5}, "speed_kmh must be a number of at least"),
        ({"speed_kmh": "fast"}, "speed_kmh must be a number"),
        ({"amplitude_deg": 0}, "amplitude_deg must be a positive number"),
        ({"amplitud_deg": 2}, "unknown reset option 'amplitud_deg'; valid options: manoeuvre"),
    ],
)
def test_bad_reset_options_raise(options: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        TruckRollEnv().reset(seed=0, options=options)


@pytest.mark.parametrize("observation", ["state", "sensors"])
def test_peak_reward_charges_sum_to_the_weighted_episode_peak(observation: str) -> None:
    """reward="peak": each step pays w_p times the rise of the running peak, outside the clip, so
    the charges of an episode add up to w_p times its peak; the running peak is observed last."""
    w = RewardWeights()
    options = {"manoeuvre": "dlc", "speed_kmh": 80, "target_peak_load_transfer": 0.9}
    quadratic = gym.make("TruckRoll-v0", observation=observation, sensor_noise=0.0)
    env = gym.make("TruckRoll-v0", observation=observation, sensor_noise=0.0, reward="peak")
    obs_q, _ = quadratic.reset(seed=2, options=options)
    obs, _ = env.reset(seed=2, options=options)
    assert env.observation_space.shape[0] == quadratic.observation_space.shape[0] + 1
    assert env.unwrapped.observation_names[-1] == "peak_R_so_far" and obs[-1] == 0.0
    np.testing.assert_array_equal(obs[:-1], obs_q)
    charged, peak, rng = 0.0, 0.0, np.random.default_rng(0)
    for _ in range(400):
        action = rng.uniform(-0.4, 0.4, 4).astype(np.float32)
        obs, reward, terminated, _, info = env.step(action)
        obs_q, reward_q, _, _, info_q = quadratic.step(action)
        rise = max(abs(info["R_f"]), abs(info["R_r"]), peak) - peak
        peak += rise
        assert info["cost_peak"] == pytest.approx(w.peak * rise, rel=1e-12, abs=1e-15)
        assert reward == pytest.approx(reward_q - w.peak * rise, rel=1e-12, abs=1e-12)
        assert info["reward_cost"] == pytest.approx(info_q["reward_cost"] + info["cost_peak"])
        assert info_q["cost_peak"] == 0.0
        assert obs[-1] == pytest.approx(peak, rel=1e-6)
        charged += info["cost_peak"]
        if terminated:
            break
    assert charged == pytest.approx(w.peak * info["episode_peak_R"], rel=1e-12)
    assert 0.3 < info["episode_peak_R"] < 1.0


@pytest.mark.parametrize("observation", ["state", "sensors"])
def test_steering_history_shows_the_steering_observed_before(observation: str) -> None:
    """steering_history=T: the angle of the last T/0.1 instants, 0.1 s apart, after the preview
    samples, exactly what the observation showed then (0 before the start); batched = single."""
    from truckroll_env.vector import TruckRollVectorEnv

    kwargs = {"observation": observation, "sensor_noise": 0.0, "steering_preview": 0.5}
    env = gym.make("TruckRoll-v0", steering_history=1.0, **kwargs)
    venv = TruckRollVectorEnv(2, steering_history=1.0, **kwargs)
    names = env.unwrapped.observation_names
    now, first = names.index("delta_f"), names.index("delta_f_0.10s_ago")
    assert names[first - 1] == "delta_f_in_0.50s" and names[-1] == "delta_f_1.00s_ago"
    options = {"manoeuvre": "dlc", "speed_kmh": 80, "onset_s": 0.5}
    obs, _ = env.reset(seed=0, options=options)
    batched, _ = venv.reset(seed=[9, 0], options=options)
    assert not obs[first:].any()
    seen = [obs[now]]
    for _ in range(150):
        obs, *_ = env.step(np.zeros(4, np.float32))
        batched, *_ = venv.step(np.zeros((2, 4), np.float32))
        seen.append(obs[now])
    expected = [seen[-1 - 5 * j] for j in range(1, 11)]  # 0.1 s = 5 steps of 0.02 s
    np.testing.assert_array_equal(obs[first:], np.array(expected, np.float32))
    assert np.abs(obs[first:]).max() > 0.1
    np.testing.assert_allclose(batched[1], obs, rtol=1e-6, atol=1e-7)


def test_batched_peak_reward_equals_the_single_env() -> None:
    from truckroll_env.vector import TruckRollVectorEnv

    venv = TruckRollVectorEnv(3, reward="peak")
    options = {"target_peak_load_transfer": 0.7}
    obs, _ = venv.reset(seed=[5, 6, 7], options=options)
    env = gym.make("TruckRoll-v0", reward="peak")
    single, _ = env.reset(seed=6, options=options)
    np.testing.assert_array_equal(obs[1], single)
    actions = np.tile(np.array([0.1, -0.1, 0.1, -0.1], np.float32), (3, 1))
    for _ in range(400):
        obs, rewards, *_ = venv.step(actions)
        single, reward, *_ = env.step(actions[1])
        assert rewards[1] == pytest.approx(reward, rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(obs[1], single, rtol=1e-6, atol=1e-7)
    assert obs[1, -1] > 0.2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"action_mode": "common"}, "unknown action_mode 'common'; valid: independent"),
        ({"observation": "pixels"}, "unknown observation 'pixels'; valid: state, sensors"),
        ({"reward": "peak_R"}, "unknown reward 'peak_R'; valid: quadratic, peak"),
        ({"steering_history": 0.05}, r"steering_history must be 0 \(off\) or a number of seconds"),
        ({"steering_history": float("nan")}, "steering_history must be 0"),
        ({"dt": 0.0}, "dt must be a positive number"),
        ({"variant": "v2"}, "unknown variant 'v2'"),
        ({"manoeuvres": ["dlc", "loop"]}, "unknown manoeuvre 'loop'"),
        ({"speed_range_kmh": (100, 60)}, "speed_range_kmh must satisfy low <= high"),
        ({"render_mode": "ascii"}, "unknown render_mode 'ascii'"),
        ({"sensor_noise": -0.1}, "sensor_noise must be finite and >= 0"),
        ({"vehicle": ActuatorParams()}, "vehicle must be a VehicleParams"),
    ],
)
def test_bad_arguments_raise(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        TruckRollEnv(**kwargs)


def test_published_variant_is_available_and_unstable_at_zero_current() -> None:
    env = gym.make("TruckRoll-v0", variant="published")
    pub = run_episode(env, zero_policy(), options=DLC_80)
    # diverges within 0.3 s of the steering onset at t = 1 s (step 50; measured: step 65)
    assert pub["terminated"] and len(pub["rewards"]) < 70
    assert np.all(np.isfinite(pub["obs"]))
    # its manoeuvres are calibrated on the consistent model: the same amplitude as there
    consistent = gym.make("TruckRoll-v0")
    consistent.reset(seed=0, options=DLC_80)
    amplitude = consistent.unwrapped.episode.manoeuvre.amplitude
    assert pub["infos"][0]["amplitude_deg"] == pytest.approx(amplitude / DEG, rel=1e-14)
    with pytest.raises(gym.error.ResetNeeded, match="episode has ended"):
        env.unwrapped.step(np.zeros(4))


def test_step_before_reset_raises() -> None:
    with pytest.raises(gym.error.ResetNeeded):
        TruckRollEnv().step(np.zeros(4))


def test_randomization_refuses_a_truck_that_would_fall_over() -> None:
    # at twice the payload and 1.5 times a 2.5 m CG height, m_s g h = 919 kN m/rad exceeds the
    # roll stiffness of suspension and tyres in series (about 890 kN m/rad): it tips over at rest,
    # so the env refuses the ranges at construction, before any draw
    tall = VehicleParams().replace(h=2.5)
    TruckRollEnv(vehicle=tall)  # the nominal tall truck stands
    ranges = RandomizationRanges(payload=(1.0, 2.0), cg_height=(1.0, 1.5))
    with pytest.raises(ValueError, match="randomization can draw a statically roll-unstable"):
        TruckRollEnv(randomize=True, vehicle=tall, randomization=ranges)
    with pytest.raises(ValueError, match="vehicle is statically roll-unstable"):
        TruckRollEnv(vehicle=VehicleParams(h=100.0))


def test_steering_preview_shows_the_future_steering() -> None:
    env = gym.make("TruckRoll-v0", steering_preview=1.0, max_episode_steps=520)
    assert env.observation_space.shape == (27,)
    assert env.unwrapped.observation_names[17] == "delta_f_in_0.10s"
    obs, _ = env.reset(seed=0, options={"manoeuvre": "random", "speed_kmh": 80})
    maneuvre = env.unwrapped.episode.manoeuvre
    for k in range(1, 511):  # past the precomputed horizon too
        obs, *_ = env.step(np.zeros(4, np.float32))
        future = maneuvre.steering(0.02 * k + 0.1 * np.arange(1, 11))
        np.testing.assert_allclose(obs[17:] * 0.1, future, rtol=1e-6, atol=1e-9)
    # the preview adds entries, it moves none: the state part is the same as without it
    plain = gym.make("TruckRoll-v0")
    p_obs, _ = plain.reset(seed=0, options={"manoeuvre": "random", "speed_kmh": 80})
    q_obs, _ = env.reset(seed=0, options={"manoeuvre": "random", "speed_kmh": 80})
    np.testing.assert_array_equal(p_obs, q_obs[:17])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make("TruckRoll-v0", steering_preview=0.5, observation="sensors").unwrapped,
                  skip_render_check=True)  # fmt: skip


@pytest.mark.parametrize("preview", [-0.1, 5.5, float("nan"), "1s"])
def test_bad_steering_preview_is_rejected(preview: object) -> None:
    with pytest.raises(ValueError, match=r"steering_preview must be 0 \(off\) or a number of seconds in"):
        TruckRollEnv(steering_preview=preview)  # type: ignore[arg-type]


def test_the_env_package_imports_no_controller() -> None:
    """``import truckroll_env`` (and its envs, the core and the SB3 adapter) pulls in no module of
    ``agents``: the physics and the env stand alone."""
    code = (
        "import sys, truckroll_env, truckroll_env.env, truckroll_env.vector, truckroll_env.core, "
        "truckroll_env.sb3, truckroll_env.ride; "
        "print(sorted(m for m in sys.modules if m == 'agents' or m.startswith('agents.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_constraint_cost_counts_stop_contact_and_lift_off_apart_from_the_reward() -> None:
    """info["cost"] is the per-step constraint cost of safety-gymnasium's convention: weighted
    bump-stop contact, lift-off and relief-valve opening; the reward's own cost is
    info["reward_cost"]."""
    weights = RewardWeights(stop_contact_cost=0.5, lift_off_cost=3.0, relief_cost=0.25)
    env = gym.make("TruckRoll-v0", reward_weights=weights, action_mode="antisymmetric")
    env.reset(seed=0, options=DLC_80)
    costs, contact, relief, lifted = [], 0, 0, False
    for _ in range(400):  # full current presses the body onto its stops, then lifts a wheel
        _, _, terminated, _, info = env.step(np.ones(2, np.float32))
        costs.append(info["cost"])
        contact += int(info["travel_violation"])
        relief += int(info["relief_active"])
        if terminated:
            lifted = info["lift_off"]
            break
    assert lifted and contact > 0 and relief > 0
    assert sum(costs) == pytest.approx(0.5 * contact + 3.0 + 0.25 * relief, rel=1e-12)
    from truckroll_env.vector import TruckRollVectorEnv

    venv = TruckRollVectorEnv(2, reward_weights=weights)
    venv.reset(seed=0)
    _, _, _, _, infos = venv.step(np.zeros((2, 4), np.float32))
    assert infos["cost"].shape == (2,) and "reward_cost" in infos
