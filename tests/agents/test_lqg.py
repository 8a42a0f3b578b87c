"""The LQG baseline: the Kalman gain is the dual Riccati one, the sensors model is the env's, the
estimate converges without noise, and with noise lqg_ff beats closed valves near LQR-FF.

Episodes use training-distribution manoeuvres (seeds < 10_000, speeds off the suite's grid).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg

import truckroll_env  # noqa: F401 (registers TruckRoll-v0)
from agents.controllers.lqg import MEASURED_INDEX, LQGFeedforwardPolicy, measurement_matrix
from agents.controllers.lqr import LQRFeedforwardPolicy
from agents.controllers.policy import ZeroCurrentPolicy
from agents.controllers.registry import make_baseline
from agents.evaluation.baselines.cases import rollout
from tests.conftest import nominal
from truckroll_env import simulation as sim
from truckroll_env.model import AXLE_MAP, AXLE_STATE_NAMES
from truckroll_env.units import KMH

DLC_85 = nominal({"manoeuvre": "dlc", "speed_kmh": 85.0, "target_peak_load_transfer": 0.9})


def sensors_env(noise: float) -> gym.Env:
    return gym.make("TruckRoll-v0", observation="sensors", sensor_noise=noise)


def scaled_design_state(env: gym.Env, obs: np.ndarray) -> np.ndarray:
    """The true scaled plant states (10) of the env now, and the observed steering angle."""
    config = env.unwrapped.config
    by_name = sim.state_scales(config)
    scales = np.array([by_name[name] for name in AXLE_STATE_NAMES])
    return AXLE_MAP.project(env.unwrapped.state) / scales


@pytest.mark.parametrize("speed_kmh", [10.0, 85.0, 150.0])
@pytest.mark.parametrize("noise", [0.0, 0.01, 0.1])
def test_kalman_gain_is_the_dual_riccati_solution(speed_kmh: float, noise: float) -> None:
    policy = LQGFeedforwardPolicy(sensors_env(noise))
    d = policy.design(speed_kmh * KMH)
    A, C, Qn, Rn = d.lqr.A, d.C, d.process_cov, d.measurement_cov
    P = scipy.linalg.solve_discrete_are(A.T, C.T, Qn, Rn)
    S = C @ P @ C.T + Rn
    np.testing.assert_allclose(d.P, P, rtol=1e-6, atol=1e-9 * np.abs(P).max())
    np.testing.assert_allclose(d.L, A @ P @ C.T @ np.linalg.inv(S), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(d.M, P @ C.T @ np.linalg.inv(S), rtol=1e-6, atol=1e-9)
    assert np.abs(np.linalg.eigvals(A - d.L @ C)).max() < 1.0
    # the noise is the env's, floored at 3e-3 (scaled units)
    assert Rn[0, 0] == pytest.approx(max(noise, 3e-3) ** 2, rel=1e-12)
    # and the gain is LQR-FF's
    lqr_ff = LQRFeedforwardPolicy(gym.make("TruckRoll-v0")).design(speed_kmh * KMH)
    np.testing.assert_allclose(d.lqr.K, lqr_ff.K, rtol=1e-12)


def test_measurement_matrix_is_the_sensors_observation() -> None:
    """Noise free, C z of the true state and steering is the observation, entry by entry."""
    env = sensors_env(0.0)
    obs, _ = env.reset(seed=4, options=nominal({"manoeuvre": "fishhook", "speed_kmh": 72.5,
                                                "target_peak_load_transfer": 0.5}))  # fmt: skip
    C = measurement_matrix(env.unwrapped.config, 72.5 * KMH)
    rng = np.random.default_rng(0)
    worst = 0.0
    for k in range(200):
        obs, *_ = env.step(rng.uniform(-0.3, 0.3, 2) @ AXLE_MAP.expansion.T)
        if k % 20 == 19:
            z = np.concatenate([scaled_design_state(env, obs), [obs[9], 0.0]])
            worst = max(worst, float(np.abs(C @ z - obs[MEASURED_INDEX]).max()))
    assert 0.0 < worst < 1e-5  # float32 observations; C's steering-rate column is zero
    assert np.all(C[:, -1] == 0.0) and np.all(C[:, 0][[1, 2, 3, 4, 5, 6, 7, 8, 9]] == 0.0)


@pytest.mark.parametrize("manoeuvre", ["dlc", "fishhook"])
def test_estimate_converges_without_noise(manoeuvre: str) -> None:
    """sensor_noise = 0, no relief valve opening (target 0.5): the estimate of the 10 plant
    states tracks the true state within 3e-3 (scaled) all along (measured 1.5e-3 and 2.1e-3) and
    within 1e-8 over the last 100 steps (measured 6e-10 and 1e-11)."""
    env = sensors_env(0.0)
    policy = LQGFeedforwardPolicy(env)
    options = nominal({"manoeuvre": manoeuvre, "speed_kmh": 85.0, "target_peak_load_transfer": 0.5})
    obs, _ = env.reset(seed=3, options=options)
    errors, peak = [], 0.0
    done = False
    while not done:
        truth = scaled_design_state(env, obs)
        action, _ = policy.predict(obs)
        errors.append(np.abs(policy.estimate[0, :10] - truth).max())
        obs, _, terminated, truncated, info = env.step(action)
        assert not info["relief_active"]
        peak = max(peak, np.abs(truth).max())
        done = terminated or truncated
    errors = np.array(errors)
    assert len(errors) > 400 and peak > 0.3  # a real manoeuvre
    assert errors.max() < 3e-3
    assert errors[-100:].max() < 1e-8


def test_with_noise_beats_zero_and_stays_near_lqr_ff() -> None:
    """Nominal 85 km/h DLC, sensor_noise 0.01, noise seeds 0-2: peak |R| 0.7145, 0.7069, 0.7085
    against closed valves' 0.900 and LQR-FF's 0.7596 on the noise-free full state (measured with
    the relief valves acting within the step; with the clip at the step's end they were 0.722,
    0.708, 0.711 against 0.715). LQR-FF now ends 0.05 above the noisy LQG: it pushes the
    pressures to the relief setting in 92 steps, the LQG, whose estimate lags, in 53-55, and a
    pressure held at the setting no longer pushes harder within the step."""
    env = sensors_env(0.01)
    peaks = [rollout(env, LQGFeedforwardPolicy(env), seed, DLC_85)["peak_load_transfer"]
             for seed in (0, 1, 2)]  # fmt: skip
    zero = rollout(env, ZeroCurrentPolicy(env), 0, DLC_85)["peak_load_transfer"]
    state_env = gym.make("TruckRoll-v0")
    lqr_ff = rollout(state_env, LQRFeedforwardPolicy(state_env), 0, DLC_85)["peak_load_transfer"]
    np.testing.assert_allclose(peaks, [0.7145, 0.7069, 0.7085], atol=2e-3)
    assert zero == pytest.approx(0.9, abs=1e-6) and lqr_ff == pytest.approx(0.7596, abs=1e-3)
    assert max(peaks) < zero - 0.15
    assert 0.0 < lqr_ff - np.mean(peaks) < 0.06


def test_batch_keeps_one_estimate_per_row_and_reset_zeroes_it() -> None:
    envs = [sensors_env(0.01) for _ in range(2)]
    options = [nominal({"manoeuvre": m, "speed_kmh": v, "target_peak_load_transfer": 0.8})
               for m, v in (("dlc", 65.0), ("fishhook", 95.0))]  # fmt: skip
    obs = np.array(
        [e.reset(seed=s, options=o)[0] for s, e, o in zip((1, 2), envs, options, strict=True)]
    )
    batched = LQGFeedforwardPolicy(envs[0])
    singles = [LQGFeedforwardPolicy(e) for e in envs]
    first = None
    for k in range(150):
        actions, state = batched.predict(obs, episode_start=np.full(2, k == 0))
        assert state is None and actions.shape == (2, 4)
        for row, policy in enumerate(singles):
            single, _ = policy.predict(obs[row])
            np.testing.assert_allclose(actions[row], single, rtol=1e-5, atol=1e-6)
        if k == 0:
            first = actions.copy()
        obs = np.array([e.step(a)[0] for e, a in zip(envs, actions, strict=True)])
    assert np.abs(actions).max() > 1e-2  # a real action
    with pytest.raises(ValueError, match="reset"):
        batched.predict(obs[:1])
    # reset(): a fresh start, the same first action as a new policy on the first observation
    obs0 = np.array(
        [e.reset(seed=s, options=o)[0] for s, e, o in zip((1, 2), envs, options, strict=True)]
    )
    batched.reset()
    again, _ = batched.predict(obs0)
    np.testing.assert_allclose(again, first, rtol=1e-6, atol=1e-7)
    # episode_start for one row: that row alone restarts
    batched.predict(obs)
    batched.predict(obs0, episode_start=np.array([True, False]))
    assert batched.estimate is not None
    np.testing.assert_allclose(batched.estimate[0], _first_estimate(envs[0], obs0[0]), rtol=1e-9)
    assert np.abs(batched.estimate[1] - _first_estimate(envs[1], obs0[1])).max() > 1e-3


def _first_estimate(env: gym.Env, obs: np.ndarray) -> np.ndarray:
    policy = LQGFeedforwardPolicy(env)
    policy.predict(obs)
    assert policy.estimate is not None
    return policy.estimate[0]


def test_baseline_registered() -> None:
    env = sensors_env(0.01)
    assert isinstance(make_baseline("lqg_ff", env), LQGFeedforwardPolicy)


def test_bad_inputs_raise() -> None:
    with pytest.raises(ValueError, match="observation='state'.*not supported"):
        LQGFeedforwardPolicy(gym.make("TruckRoll-v0"))
    env = sensors_env(0.01)
    for name in ("plant_process_std", "steering_process_std"):
        for bad in (0.0, -1e-3, float("nan"), float("inf"), "0.1", True):
            with pytest.raises(ValueError, match=name):
                LQGFeedforwardPolicy(env, **{name: bad})
    with pytest.raises(ValueError, match="multipliers"):
        LQGFeedforwardPolicy(env, multipliers=(1.0, 3.0, 0.1))
    with pytest.raises(ValueError, match="oscillator"):
        LQGFeedforwardPolicy(env, oscillator=0.6)
    with pytest.raises(ValueError, match="weights"):
        LQGFeedforwardPolicy(env, weights={})
    with pytest.raises(ValueError, match="gym.Env|TruckRoll env"):
        LQGFeedforwardPolicy(object())
    policy = LQGFeedforwardPolicy(env)
    with pytest.raises(ValueError, match=r"shape \(11,\)"):
        policy.predict(np.zeros(17))
    with pytest.raises(ValueError, match="finite"):
        policy.predict(np.full(11, np.nan))
    with pytest.raises(ValueError, match="below the model's 1 m/s"):
        policy.design(0.1)
