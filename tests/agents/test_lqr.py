"""The LQR baselines: the gain is the Riccati one, the design cost is the env's, the loop is stable.

Episodes here use training-distribution manoeuvres (seeds < 10_000, speeds off the suite's grid).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg

import truckroll_env  # noqa: F401 (registers TruckRoll-v0)
from agents.controllers.lqr import (
    PROJECTION_10,
    LQRFeedforwardPolicy,
    LQRMultipliers,
    LQRPolicy,
    SteeringOscillator,
    design_system,
)
from agents.controllers.policy import ZeroCurrentPolicy
from agents.evaluation.baselines.cases import (
    TRAINING_DLC_SPEEDS_KMH,
    TRAINING_SEED_LIMIT,
    rollout,
    training_cases,
)
from agents.evaluation.suite import EVAL_SUITE
from tests.conftest import nominal
from truckroll_env import simulation as sim
from truckroll_env.model import TruckModel
from truckroll_env.reward import stage_cost
from truckroll_env.units import KMH

POLICIES = (LQRPolicy, LQRFeedforwardPolicy)
DLC_85 = nominal({"manoeuvre": "dlc", "speed_kmh": 85.0, "target_peak_load_transfer": 0.9})


@pytest.fixture(scope="module")
def env() -> gym.Env:
    return gym.make("TruckRoll-v0")


@pytest.fixture(scope="module")
def policies(env: gym.Env) -> dict[type, LQRPolicy]:
    return {cls: cls(env) for cls in POLICIES}


@pytest.mark.parametrize("cls", POLICIES)
@pytest.mark.parametrize("speed_kmh", [10.0, 85.0, 150.0])
def test_gain_is_the_riccati_gain(policies: dict, cls: type, speed_kmh: float) -> None:
    design = policies[cls].design(speed_kmh * KMH)
    A, B, Q, R = design.A, design.B, design.Q, design.R
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(design.K, K, rtol=1e-7, atol=1e-9 * np.abs(K).max())
    np.testing.assert_allclose(design.P, P, rtol=1e-7, atol=1e-9 * np.abs(P).max())


def test_design_cost_is_the_env_stage_cost(env: gym.Env) -> None:
    """With unit multipliers, z'Qz + u'Ru is the env's cost (no violation) of the same state."""
    config = env.unwrapped.config
    speed = 85 * KMH
    _, _, Q, R = design_system(config, speed, LQRMultipliers(1.0, 1.0, 1.0))
    plant = sim.build_plant(speed, config.vehicle, config.actuator, config.variant, config.dt)
    rng = np.random.default_rng(0)
    scales = sim.observation_scales(config)
    for _ in range(5):
        # an antisymmetric state (left = -right), which the 10-state model represents exactly
        z = rng.standard_normal(10) * 0.3
        x14 = np.linalg.pinv(PROJECTION_10) @ z * scales[:14]
        u = rng.uniform(-1, 1, 2)
        assert np.allclose(PROJECTION_10 @ (x14 / scales[:14]), z)
        currents = np.array([-u[0], u[0], -u[1], u[1]])
        out = plant.C @ x14
        terms = stage_cost(out[0:2], out[2:4], currents, config.vehicle.susp_roll_max,
                           config.reward_weights)  # fmt: skip
        expected = terms["cost"] - terms["cost_violation"]
        assert z @ Q @ z + u @ R @ u == pytest.approx(float(expected), rel=1e-9)


@pytest.mark.parametrize("cls", POLICIES)
def test_closed_loop_stable_at_every_speed(policies: dict, cls: type) -> None:
    policy = policies[cls]
    worst = 0.0
    for speed_kmh in np.arange(10.0, 150.0 + 1e-9, 5.0):
        poles = policy.design(speed_kmh * KMH).closed_loop_poles
        worst = max(worst, float(np.abs(poles).max()))
        # the closed loop really is A - B K (not just what dlqr reported)
        d = policy.design(speed_kmh * KMH)
        assert np.abs(np.linalg.eigvals(d.A - d.B @ d.K)).max() < 1.0
    assert worst < 1.0


def test_disturbance_modes_are_the_stable_oscillator(policies: dict, env: gym.Env) -> None:
    """The uncontrollable steering modes are exp(s dt) of the damped oscillator: |.| < 1."""
    policy = policies[LQRFeedforwardPolicy]
    osc = policy.oscillator
    design = policy.design(85 * KMH)
    expected = np.exp(np.linalg.eigvals(osc.continuous()) * env.unwrapped.config.dt)
    sub = np.linalg.eigvals(design.A[-2:, -2:])
    np.testing.assert_allclose(np.sort_complex(sub), np.sort_complex(expected), rtol=1e-12)
    w = 2 * np.pi * osc.frequency_hz
    assert np.abs(expected).max() == pytest.approx(np.exp(-osc.damping * w * 0.02), rel=1e-12)
    assert np.abs(expected).max() < 1.0
    with pytest.raises(ValueError, match="damping"):
        SteeringOscillator(0.4, 0.0)


@pytest.mark.parametrize("cls", POLICIES)
def test_gains_cached_per_speed_grid_point(env: gym.Env, cls: type) -> None:
    policy = cls(env)
    first = policy.design(85 * KMH)
    assert policy.design(85 * KMH) is first
    assert policy.design(85.1 * KMH) is first  # nearest 0.5 km/h grid point
    assert policy.design(85.5 * KMH) is not first
    obs, _ = env.reset(seed=1, options={"speed_kmh": 85.0})
    policy.predict(obs)
    assert policy.design(85 * KMH) is first and len(policy._designs) == 2


@pytest.mark.parametrize("cls", POLICIES)
def test_predict_single_and_batched(env: gym.Env, policies: dict, cls: type) -> None:
    policy = policies[cls]
    observations = []
    for seed, speed in ((1, 65.0), (2, 95.0), (3, 65.0)):
        options = nominal({"manoeuvre": "dlc", "speed_kmh": speed, "target_peak_load_transfer": 0.8})
        obs, _ = env.reset(seed=seed, options=options)
        for _ in range(120):  # into the manoeuvre, so that the state is not zero
            obs, *_ = env.step(env.action_space.sample() * 0)
        observations.append(obs)
    batch = np.array(observations)
    actions, state = policy.predict(batch, state=None, episode_start=np.ones(3, bool),
                                    deterministic=True)  # fmt: skip
    assert state is None and actions.shape == (3, 4) and actions.dtype == np.float32
    assert np.abs(actions).max() > 1e-3  # a real action, not zero
    for k, obs in enumerate(observations):
        single, state = policy.predict(obs)
        assert state is None and single.shape == (4,)
        np.testing.assert_allclose(single, actions[k], rtol=1e-6, atol=1e-7)
    # antisymmetric by construction: left = -right on each axle
    np.testing.assert_allclose(actions[:, 0], -actions[:, 1])
    np.testing.assert_allclose(actions[:, 2], -actions[:, 3])


@pytest.mark.parametrize("cls", POLICIES)
def test_actions_respect_the_current_limit(env: gym.Env, policies: dict, cls: type) -> None:
    rng = np.random.default_rng(0)
    obs = rng.uniform(-10, 10, (64, 17)).astype(np.float32)
    obs[:, 16] = rng.uniform(0.6, 1.0, 64)  # 60-100 km/h
    for policy in (policies[cls], cls(env, multipliers=LQRMultipliers(1.0, 1.0, 1.0))):
        actions, _ = policy.predict(obs)
        assert np.all(np.abs(actions) <= 1.0)
    # the env's own weights give a gain large enough to saturate: the limit is applied
    assert np.any(np.abs(actions) == 1.0)
    raw = -(policy._design_states(obs.astype(float)) @ policy.design(0.8 * 27.78).K.T)
    assert np.abs(raw).max() > 1.0


@pytest.mark.parametrize("cls", POLICIES)
def test_antisymmetric_action_mode(cls: type) -> None:
    env4 = gym.make("TruckRoll-v0")
    env2 = gym.make("TruckRoll-v0", action_mode="antisymmetric")
    obs, _ = env4.reset(seed=0, options=DLC_85)
    for _ in range(100):
        obs, *_ = env4.step(np.zeros(4))
    a4, _ = cls(env4).predict(obs)
    a2, _ = cls(env2).predict(obs)
    assert a2.shape == (2,)
    np.testing.assert_allclose(a4, [-a2[0], a2[0], -a2[1], a2[1]])


def test_feedforward_beats_zero_current_on_training_dlc(env: gym.Env, policies: dict) -> None:
    """DLC at 85 km/h (not a suite speed), zero-current peak 0.90: measured FF peak 0.715 (-21 %),
    inside the suspension-travel limit (the setting that ignores the limit reached 0.552)."""
    zero = rollout(env, ZeroCurrentPolicy(env), 0, DLC_85)
    ff = rollout(env, policies[LQRFeedforwardPolicy], 0, DLC_85)
    assert zero["peak_load_transfer"] == pytest.approx(0.9, abs=0.01)  # the env's calibration
    assert not ff["lift_off"]
    assert ff["peak_load_transfer"] < 0.85 * zero["peak_load_transfer"]
    assert ff["travel_violations"] == 0


def test_training_cases_avoid_the_suite() -> None:
    cases = training_cases(40)
    assert all(seed < TRAINING_SEED_LIMIT for seed, _ in cases)
    suite_speeds = {c.speed_kmh for c in EVAL_SUITE if c.speed_kmh is not None}
    assert not suite_speeds & set(TRAINING_DLC_SPEEDS_KMH)
    with pytest.raises(ValueError, match="episodes"):
        training_cases(TRAINING_SEED_LIMIT + 1)


def test_sensors_observation_rejected() -> None:
    env = gym.make("TruckRoll-v0", observation="sensors")
    for cls in POLICIES:
        with pytest.raises(ValueError, match="observation='sensors'.*no observer"):
            cls(env)


@pytest.mark.parametrize("cls", POLICIES)
def test_bad_observations_rejected(policies: dict, cls: type) -> None:
    policy = policies[cls]
    good = np.zeros(17, np.float32)
    good[16] = 0.8
    with pytest.raises(ValueError, match=r"shape \(17,\) or \(n, 17\)"):
        policy.predict(good[:11])
    with pytest.raises(ValueError, match=r"shape"):
        policy.predict(np.zeros((2, 3, 17)))
    bad = good.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        policy.predict(bad)
    zero_speed = good.copy()
    zero_speed[16] = 0.0
    with pytest.raises(ValueError, match="speed"):
        policy.predict(zero_speed)


def test_bad_settings_rejected(env: gym.Env) -> None:
    with pytest.raises(ValueError, match="current"):
        LQRMultipliers(current=0.0)
    with pytest.raises(ValueError, match="multipliers"):
        LQRPolicy(env, multipliers=(1, 1, 1))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="TruckRoll env"):
        LQRPolicy(object())


def test_published_variant_is_stabilised() -> None:
    """The published variant diverges at zero current; the LQR (state feedback) stabilises it."""
    env = gym.make("TruckRoll-v0", variant="published")
    model = TruckModel(85 * KMH, variant="published")
    assert model.eigenvalues()[0].real > 0
    assert np.abs(LQRPolicy(env).design(85 * KMH).closed_loop_poles).max() < 1.0


def test_lqr_reads_only_the_state_part_of_a_previewed_observation() -> None:
    previewed = gym.make("TruckRoll-v0", steering_preview=1.0)
    plain = gym.make("TruckRoll-v0")
    from agents.controllers.lqr import LQRFeedforwardPolicy

    with_preview, without = LQRFeedforwardPolicy(previewed), LQRFeedforwardPolicy(plain)
    obs, _ = previewed.reset(seed=0, options={"manoeuvre": "dlc", "speed_kmh": 80})
    for _ in range(80):
        obs, *_ = previewed.step(np.zeros(4, np.float32))
    assert obs.shape == (27,) and np.abs(obs[17:]).max() > 0.1
    np.testing.assert_array_equal(with_preview.predict(obs)[0], without.predict(obs[:17])[0])
