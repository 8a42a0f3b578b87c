"""Zero current, the passive truck and the baseline factory."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import scipy.signal

import truckroll_env  # noqa: F401 (registers TruckRoll-v0)
from agents.controllers.lqr import LQRFeedforwardPolicy, LQRPolicy
from agents.controllers.passive import PASSIVE_OUTPUTS, simulate_passive
from agents.controllers.policy import ZeroCurrentPolicy
from agents.controllers.registry import BASELINES, make_baseline
from agents.evaluation.baselines.cases import rollout
from tests.conftest import nominal
from truckroll_env.manoeuvres import make_manoeuvre
from truckroll_env.model import TruckModel
from truckroll_env.simulation import episode_steps
from truckroll_env.units import DEG, KMH

DT = 0.02


@pytest.fixture(scope="module")
def env() -> gym.Env:
    return gym.make("TruckRoll-v0")


def test_zero_current_policy_shapes(env: gym.Env) -> None:
    policy = ZeroCurrentPolicy(env)
    obs, _ = env.reset(seed=0)
    action, state = policy.predict(obs, state=None, episode_start=None, deterministic=True)
    assert state is None and action.shape == (4,) and not action.any()
    batch, _ = policy.predict(np.stack([obs] * 3))
    assert batch.shape == (3, 4) and not batch.any()
    two = ZeroCurrentPolicy(
        (env.observation_space, gym.spaces.Box(-1, 1, (2,), np.float32))
    ).predict(obs)[0]
    assert two.shape == (2,)
    with pytest.raises(ValueError, match=r"shape \(17,\)"):
        policy.predict(obs[:5])
    with pytest.raises(ValueError, match="finite"):
        policy.predict(np.full(17, np.nan))
    with pytest.raises(ValueError, match="action_space"):
        ZeroCurrentPolicy(42)


def test_rollout_of_zero_current_meets_the_env_calibration(env: gym.Env) -> None:
    """The env sets the amplitude so that zero current peaks at the target |R| (no relief here)."""
    run = rollout(env, ZeroCurrentPolicy(env), 3, {"manoeuvre": "slc", "speed_kmh": 72.5,
                                                   "target_peak_load_transfer": 0.8})  # fmt: skip
    # any onset, direction and shape: the calibration holds for the drawn ones exactly
    assert run["peak_load_transfer"] == pytest.approx(0.8, rel=1e-9)
    assert run["steps"] == episode_steps() and not run["lift_off"]


def test_passive_equals_the_six_state_model_simulated_directly() -> None:
    speed = 77.5 * KMH
    manoeuvre = make_manoeuvre("fishhook", 1.0 * DEG, speed)
    run = simulate_passive(manoeuvre, DT, 500)
    model = TruckModel.passive(speed)
    C, D1, _ = model.output_matrix(PASSIVE_OUTPUTS)
    # an independent zero-order hold (scipy.signal) and an independent stepping loop
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((model.A, model.B1, C, D1), DT, method="zoh")
    t = np.arange(501) * DT
    w = manoeuvre.steering(t)
    x = np.zeros(6)
    y = np.zeros((501, len(PASSIVE_OUTPUTS)))
    for k in range(501):
        y[k] = Cd @ x + Dd[:, 0] * w[k]
        x = Ad @ x + Bd[:, 0] * w[k]
    assert not run["lift_off"] and run["steps"] == 500
    np.testing.assert_allclose(run["t"], t)
    np.testing.assert_allclose(run["delta_f"], w)
    for k, name in enumerate(PASSIVE_OUTPUTS):
        scale = np.abs(y[:, k]).max()
        np.testing.assert_allclose(run[name], y[:, k], rtol=0, atol=1e-9 * scale)
    assert run["peak_load_transfer"] == pytest.approx(np.abs(y[:, :2]).max(), rel=1e-9)


def test_passive_stops_at_lift_off() -> None:
    manoeuvre = make_manoeuvre("step", 4.0 * DEG, 90 * KMH)
    run = simulate_passive(manoeuvre, DT, 500)
    peak = np.maximum(np.abs(run["R_f"]), np.abs(run["R_r"]))
    assert run["lift_off"] and run["steps"] < 500
    assert peak[-1] >= 1.0 and np.all(peak[:-1] < 1.0)
    assert run["lift_off_time"] == pytest.approx(run["t"][-1])
    assert len(run["phi"]) == run["steps"] + 1


def test_passive_peaks_above_closed_valves(env: gym.Env) -> None:
    """Closed valves are a stiff hydraulic anti-roll bar (2e7 N m/rad per axle, leaking with
    0.225 s): they stiffen the transient roll, so the passive truck transfers more load. Measured on
    DLCs calibrated to a zero-current peak of 0.7: passive 0.870 at 65 km/h, 0.851 at 85 km/h."""
    for speed, passive_peak in ((65.0, 0.870), (85.0, 0.851)):
        options = nominal({"manoeuvre": "dlc", "speed_kmh": speed,
                           "target_peak_load_transfer": 0.7})  # fmt: skip
        zero = rollout(env, ZeroCurrentPolicy(env), 0, options)
        run = simulate_passive(env.unwrapped.episode.manoeuvre, DT, 500)
        assert zero["peak_load_transfer"] == pytest.approx(0.7, rel=1e-6)
        assert run["peak_load_transfer"] == pytest.approx(passive_peak, abs=1e-3)
        assert run["peak_load_transfer"] > 1.2 * zero["peak_load_transfer"]


def test_passive_bad_inputs() -> None:
    manoeuvre = make_manoeuvre("dlc", 0.02, 20.0)
    with pytest.raises(ValueError, match="steps"):
        simulate_passive(manoeuvre, DT, 0)
    with pytest.raises(ValueError, match="dt"):
        simulate_passive(manoeuvre, -1.0, 10)
    with pytest.raises(ValueError, match="variant"):
        simulate_passive(manoeuvre, DT, 10, variant="nope")
    with pytest.raises(ValueError, match="Manoeuvre"):
        simulate_passive("dlc", DT, 10)  # type: ignore[arg-type]


def test_make_baseline(env: gym.Env) -> None:
    assert isinstance(make_baseline("zero", env), ZeroCurrentPolicy)
    assert type(make_baseline("lqr", env)) is LQRPolicy
    assert type(make_baseline("lqr_ff", env)) is LQRFeedforwardPolicy
    with pytest.raises(
        ValueError, match="unknown baseline 'pid'; valid baselines: zero, lqr, lqr_ff"
    ):
        make_baseline("pid", env)
    assert set(BASELINES) == {"zero", "lqr", "lqr_ff", "lqg_ff", "mpc", "mpc_preview", "lqr_preview"}


@pytest.mark.parametrize("name", ["lqr_ff", "mpc"])
def test_baselines_read_the_peak_reward_observation_as_the_default_one(name: str) -> None:
    """reward="peak" appends the running peak to the observation; the model-based baselines
    ignore it and act exactly as on the default env (the same episode, the same currents)."""
    options = nominal({"manoeuvre": "dlc", "speed_kmh": 80})
    actions = []
    for reward in ("quadratic", "peak"):
        env = gym.make("TruckRoll-v0", reward=reward)
        policy = make_baseline(name, env.unwrapped)
        obs, _ = env.reset(seed=0, options=options)
        run = []
        for _ in range(120):
            action, _ = policy.predict(obs)
            obs, *_ = env.step(action)
            run.append(action)
        actions.append(np.array(run))
    assert np.abs(actions[0]).max() > 0.05
    np.testing.assert_array_equal(actions[0], actions[1])
