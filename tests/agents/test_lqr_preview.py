"""The preview LQR (``lqr_preview``): the Riccati gain of the plant with a steering delay line.

It reduces to the feedback LQR without steering and to LQR-FF when the previewed steering is the
oscillator's own prediction; it reads the preview as ``mpc_preview`` does.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import truckroll_env  # noqa: F401 (registers TruckRoll-v0)
from agents.controllers.lqr import DEFAULT_FF_MULTIPLIERS, LQRFeedforwardPolicy, LQRPolicy
from agents.controllers.lqr_preview import PREVIEW_TAILS, LQRPreviewPolicy, register_map
from agents.controllers.mpc import make_mpc
from agents.controllers.registry import make_baseline
from agents.evaluation.evaluate import evaluate
from agents.evaluation.suite import suite
from truckroll_env import simulation as sim
from truckroll_env.units import KMH

PREVIEW_DLC = {"manoeuvre": "dlc", "speed_kmh": 85.0, "target_peak_load_transfer": 0.9}


@pytest.fixture(scope="module")
def env() -> gym.Env:
    return gym.make("TruckRollPreview-v0")


@pytest.fixture(scope="module")
def policies(env: gym.Env) -> dict[str, LQRPreviewPolicy]:
    return {tail: LQRPreviewPolicy(env, tail=tail) for tail in PREVIEW_TAILS}


def _mid_manoeuvre_observation(env: gym.Env, steps: int = 90) -> np.ndarray:
    """An observation in a lane change at zero current: the truck rolled, steering ahead."""
    obs, _ = env.reset(seed=3, options=PREVIEW_DLC)
    for _ in range(steps):
        obs, *_ = env.step(np.zeros(4, np.float32))
    return obs.astype(np.float64)


@pytest.mark.parametrize("tail", PREVIEW_TAILS)
def test_zero_steering_ahead_is_the_feedback_lqr(env: gym.Env, policies: dict, tail: str) -> None:
    """No steering now or ahead: the action is the state-feedback LQR's of the same cost."""
    obs = _mid_manoeuvre_observation(env)
    obs[[14, 15]] = 0.0
    obs[len(sim.STATE_OBS_NAMES) :] = 0.0
    lqr = LQRPolicy(env, multipliers=DEFAULT_FF_MULTIPLIERS)
    u, u_lqr = policies[tail].act(obs[None]), lqr.act(obs[None])
    assert 1e-3 < np.abs(u_lqr).max() < 1.0  # a real action, not clipped
    np.testing.assert_allclose(u, u_lqr, rtol=0, atol=1e-9)
    # with the steering ahead the preview acts differently
    real = _mid_manoeuvre_observation(env)
    assert np.abs(policies[tail].act(real[None]) - lqr.act(real[None])).max() > 0.05


@pytest.mark.parametrize("tail", PREVIEW_TAILS)
@pytest.mark.parametrize("speed_kmh", [60.0, 100.0])
def test_gain_solves_the_augmented_riccati_equation(
    policies: dict, tail: str, speed_kmh: float
) -> None:
    """K and P solve the DARE of the augmented pair to round-off; its plant block is the LQR's."""
    design = policies[tail].design(speed_kmh * KMH)
    A, B, Q, R, K, P = (getattr(design.lqr, k) for k in "ABQRKP")
    assert A.shape == (10 + 50 + (2 if tail == "oscillator" else 1),) * 2
    S = R + B.T @ P @ B
    np.testing.assert_allclose(K, np.linalg.solve(S, B.T @ P @ A), rtol=1e-9,
                               atol=1e-12 * np.abs(K).max())  # fmt: skip
    residual = A.T @ P @ A - P - A.T @ P @ B @ np.linalg.solve(S, B.T @ P @ A) + Q
    assert np.abs(residual).max() < 1e-10 * np.abs(P).max()
    np.testing.assert_allclose(P, P.T, atol=1e-12 * np.abs(P).max())
    assert np.abs(design.closed_loop_poles).max() < 1.0
    # the steering states are autonomous: the plant block is the plain LQR's Riccati solution
    env = gym.make("TruckRollPreview-v0")
    plain = LQRPolicy(env, multipliers=DEFAULT_FF_MULTIPLIERS).design(speed_kmh * KMH)
    np.testing.assert_allclose(P[:10, :10], plain.P, rtol=1e-8, atol=1e-10 * np.abs(plain.P).max())
    np.testing.assert_allclose(design.K_z, plain.K, rtol=1e-8, atol=1e-10 * np.abs(plain.K).max())


def test_oscillator_steering_ahead_gives_lqr_ff_gain(env: gym.Env, policies: dict) -> None:
    """Filled with LQR-FF's own oscillator prediction, the register is LQR-FF's design state:
    the preview gain, restricted to it, is LQR-FF's gain (Bellman: the same problem)."""
    design = policies["oscillator"].design(85 * KMH)
    ff = LQRFeedforwardPolicy(env).design(85 * KMH)
    A_osc = design.lqr.A[-2:, -2:]  # the scaled oscillator step, LQR-FF's disturbance block
    np.testing.assert_allclose(A_osc, ff.A[10:, 10:], rtol=0, atol=1e-15)
    rows, d = [], np.eye(2)
    for _ in range(design.preview_steps):
        rows.append(d[0])
        d = A_osc @ d
    M = np.vstack([*rows, d])  # (w_0 .. w_49, delta(T), delta'(T)) from (delta, delta') now
    K_d = design.K[:, 10:] @ M
    np.testing.assert_allclose(design.K_z, ff.K[:, :10], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(K_d, ff.K[:, 10:], rtol=1e-8, atol=1e-10 * np.abs(ff.K).max())


def test_preview_is_read_as_mpc_preview_reads_it(env: gym.Env) -> None:
    """Linear interpolation from the current angle, then the last sample and the last secant."""
    obs = _mid_manoeuvre_observation(env)
    config = env.unwrapped.config
    v = obs[np.r_[14, 17:27]]
    register = register_map(config, "oscillator") @ v
    w, d_N = make_mpc(env, preview=True, horizon_s=1.0).predicted_steering(obs)
    np.testing.assert_allclose(register[:50], w, rtol=0, atol=1e-12)
    np.testing.assert_allclose(register[50:], d_N, rtol=0, atol=1e-12)
    # samples land on every 5th step; halfway between two samples is their mean
    np.testing.assert_array_equal(register[[0, 5, 45]], v[[0, 1, 9]])
    assert register[12] == pytest.approx(0.6 * v[2] + 0.4 * v[3], abs=1e-15)
    assert register_map(config, "decay") @ v == pytest.approx(np.r_[register[:50], v[-1]], abs=0)


def test_beats_lqr_ff_on_the_preview_track() -> None:
    """Measured: dlc_80 0.7240 against LQR-FF's 0.7362, sine_dwell_80 0.7389 against 0.7713
    (the evaluation gives lqr_preview its 1 s preview by itself), with the relief valves acting
    within the step (with the clip at the step's end: 0.6967 against 0.6977, 0.7042 against
    0.7590)."""
    cases = suite(["dlc_80", "sine_dwell_80"])
    peaks = {(r.policy, r.case): r.peak_R for r in evaluate(["lqr_ff", "lqr_preview"], cases)}
    expected = {("lqr_ff", "dlc_80"): 0.7362, ("lqr_preview", "dlc_80"): 0.7240,
                ("lqr_ff", "sine_dwell_80"): 0.7713, ("lqr_preview", "sine_dwell_80"): 0.7389}  # fmt: skip
    for key, value in expected.items():
        assert peaks[key] == pytest.approx(value, abs=1e-4), key
    for case in ("dlc_80", "sine_dwell_80"):
        assert peaks[("lqr_preview", case)] < peaks[("lqr_ff", case)]


def test_running_peak_entry_is_not_read() -> None:
    peaked = gym.make("TruckRollPreview-v0", reward="peak")
    policy, plain = LQRPreviewPolicy(peaked), LQRPreviewPolicy(gym.make("TruckRollPreview-v0"))
    obs = _mid_manoeuvre_observation(peaked)
    assert obs.shape == (28,) and policy.observation_dim == 28
    np.testing.assert_array_equal(policy.predict(obs)[0], plain.predict(obs[:27])[0])


def test_antisymmetric_action_mode(env: gym.Env, policies: dict) -> None:
    axle = gym.make("TruckRollPreview-v0", action_mode="antisymmetric")
    obs = _mid_manoeuvre_observation(env)
    u = LQRPreviewPolicy(axle).predict(obs)[0]
    assert u.shape == (2,)
    np.testing.assert_allclose(policies["oscillator"].predict(obs)[0], [-u[0], u[0], -u[1], u[1]])


def test_needs_a_preview() -> None:
    causal = gym.make("TruckRoll-v0")
    with pytest.raises(ValueError, match="steering_preview"):
        LQRPreviewPolicy(causal)
    with pytest.raises(ValueError, match="steering_preview"):
        make_baseline("lqr_preview", causal)
    with pytest.raises(ValueError, match="observation"):
        LQRPreviewPolicy(gym.make("TruckRollPreview-v0", observation="sensors"))


def test_wrong_observation_size_names_the_preview(env: gym.Env, policies: dict) -> None:
    obs, _ = gym.make("TruckRoll-v0").reset(seed=0)
    with pytest.raises(ValueError, match=r"steering_preview=1 s"):
        policies["oscillator"].predict(obs)
    with pytest.raises(ValueError, match="steering_preview"):
        policies["oscillator"].predict(np.zeros((3, 32)))
    with pytest.raises(ValueError, match="finite"):
        policies["oscillator"].predict(np.full(27, np.nan))


def test_bad_settings_rejected(env: gym.Env) -> None:
    with pytest.raises(ValueError, match="tail"):
        LQRPreviewPolicy(env, tail="held")
    with pytest.raises(ValueError, match="decay_s"):
        LQRPreviewPolicy(env, tail="decay", decay_s=0.0)
    with pytest.raises(ValueError, match="multipliers"):
        LQRPreviewPolicy(env, multipliers=(1, 3, 0.1))
