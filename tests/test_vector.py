"""The batched env: identical to N single envs, Gymnasium's vector API, the SB3 adapter."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
from tests.conftest import nominal
from truckroll_env.sb3 import TruckRollSB3VecEnv
from truckroll_env.vector import TruckRollVectorEnv

N = 6
DLC = nominal({"manoeuvre": "dlc", "speed_kmh": 80, "target_peak_load_transfer": 0.8})
STEPS = 100  # short episodes (steering starts at step 50), to cross several autoresets


def single_env_rollout(seed: int, actions: np.ndarray, **kwargs) -> tuple[np.ndarray, ...]:
    """Roll one single env with NEXT_STEP autoreset by hand, as the vector env does."""
    env = gym.make("TruckRoll-v0", max_episode_steps=STEPS, **kwargs)
    obs, _ = env.reset(seed=seed)
    observations, rewards, terms, truncs = [obs], [], [], []
    needs_reset = False
    for a in actions:
        if needs_reset:
            obs, _ = env.reset()
            reward, terminated, truncated = 0.0, False, False
        else:
            obs, reward, terminated, truncated, _ = env.step(a)
        needs_reset = terminated or truncated
        observations.append(obs)
        rewards.append(reward)
        terms.append(terminated)
        truncs.append(truncated)
    return np.array(observations), np.array(rewards), np.array(terms), np.array(truncs)


@pytest.mark.parametrize(
    ("observation", "preview", "valve_flow"),
    [("state", 0.0, "linear"), ("sensors", 0.0, "linear"), ("state", 0.6, "linear"),
     ("state", 0.0, "orifice")],
)  # fmt: skip
def test_batched_env_steps_exactly_as_n_single_envs(
    observation: str, preview: float, valve_flow: str
) -> None:
    kwargs = {"observation": observation, "randomize": True, "steering_preview": preview,
              "valve_flow": valve_flow}  # fmt: skip
    venv = gym.make_vec("TruckRoll-v0", num_envs=N, vectorization_mode="vector_entry_point",
                        max_episode_steps=STEPS, **kwargs)  # fmt: skip
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    rng = np.random.default_rng(0)
    # noisy currents, strong and antisymmetric for some trucks so that they lift off
    push = np.array([1.0, -1.0, 1.0, -1.0]) * np.linspace(0.0, 1.0, N)[:, None]
    actions = (push + 0.3 * rng.uniform(-1, 1, (3 * STEPS, N, 4))).astype(np.float32)
    obs, _ = venv.reset(seed=10)
    batched = [[obs], [], [], []]
    for a in actions:
        obs, reward, terminated, truncated, _ = venv.step(a)
        for store, value in zip(batched, (obs, reward, terminated, truncated), strict=True):
            store.append(value)
    b_obs, b_rew, b_term, b_trunc = (np.array(x) for x in batched)
    for i in range(N):
        s_obs, s_rew, s_term, s_trunc = single_env_rollout(10 + i, actions[:, i], **kwargs)
        np.testing.assert_allclose(b_obs[:, i], s_obs, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(b_rew[:, i], s_rew, rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(b_term[:, i], s_term)
        np.testing.assert_array_equal(b_trunc[:, i], s_trunc)
    # both kinds of episode end were crossed (under the orifice law the valves push less hard:
    # no wheel lifts; the linear cases cross both)
    assert b_trunc.any() and (b_term.any() or valve_flow == "orifice")


def test_vector_spaces_and_bad_input() -> None:
    venv = TruckRollVectorEnv(num_envs=4, action_mode="antisymmetric")
    assert venv.single_action_space.shape == (2,) and venv.action_space.shape == (4, 2)
    assert venv.observation_space.shape == (4, 17)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(4, 2\)"):
        venv.step(np.zeros((4, 4)))
    with pytest.raises(ValueError, match="action must be finite"):
        venv.step(np.full((4, 2), np.nan))
    for bad in (0, True, 2.0, 2**17):
        with pytest.raises(ValueError, match=r"num_envs must be an integer in \[1, 65536\]"):
            TruckRollVectorEnv(num_envs=bad)
    with pytest.raises(ValueError, match="unknown autoreset_mode 'sometimes'; valid: NEXT_STEP"):
        TruckRollVectorEnv(num_envs=2, autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="unknown autoreset_mode"):
        TruckRollVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.DISABLED)
    for name in ("NEXT_STEP", "SAME_STEP", "next_step", AutoresetMode.SAME_STEP.value):
        venv = TruckRollVectorEnv(num_envs=2, autoreset_mode=name)  # the names it lists work
        assert venv.metadata["autoreset_mode"] in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)


def test_same_step_autoreset_returns_the_final_observation() -> None:
    venv = TruckRollVectorEnv(
        num_envs=3, max_episode_steps=5, autoreset_mode=AutoresetMode.SAME_STEP
    )
    venv.reset(seed=0)
    for _ in range(4):
        _, _, _, truncated, infos = venv.step(np.zeros((3, 4)))
        assert not truncated.any() and "final_obs" not in infos
    obs, _, _, truncated, infos = venv.step(np.zeros((3, 4)))
    assert truncated.all() and infos["_final_obs"].all() and infos["_final_info"].all()
    assert np.all(obs[:, :14] == 0.0)  # already reset: straight running, zero state
    assert np.all(venv.step_count == 0) and not infos["_R_f"].any()
    # the final observation is the one a single env shows after its 5th step
    for i in range(3):
        env = gym.make("TruckRoll-v0")
        env.reset(seed=i)
        for _ in range(5):
            last, *_ = env.step(np.zeros(4, np.float32))
        np.testing.assert_array_equal(infos["final_obs"][i], last)


def test_next_step_restart_carries_no_stale_step_info() -> None:
    venv = TruckRollVectorEnv(num_envs=2, max_episode_steps=3)
    venv.reset(seed=0)
    for _ in range(3):
        _, _, _, truncated, infos = venv.step(np.zeros((2, 4)))
    assert truncated.all() and infos["_R_f"].all()
    _, rewards, terminated, truncated, infos = venv.step(np.zeros((2, 4)))  # the restart step
    assert not (terminated.any() or truncated.any()) and np.all(rewards == 0.0)
    assert not infos["_R_f"].any() and not infos["lift_off"].any() and np.all(infos["R_f"] == 0)


def test_time_limit_truncates_on_a_lift_off_step_as_timelimit_does() -> None:
    single = gym.make("TruckRoll-v0", action_mode="antisymmetric", max_episode_steps=25)
    venv = TruckRollVectorEnv(num_envs=1, max_episode_steps=25, action_mode="antisymmetric")
    single.reset(seed=0, options=DLC)
    venv.reset(seed=0, options=DLC)
    for _ in range(25):  # full current presses the body onto its stops: a wheel lifts on step 25
        _, _, s_term, s_trunc, _ = single.step(np.ones(2, np.float32))
        _, _, v_term, v_trunc, _ = venv.step(np.ones((1, 2), np.float32))
        assert (s_term, s_trunc) == (bool(v_term[0]), bool(v_trunc[0]))
    assert s_term and s_trunc


def test_sb3_adapter_matches_the_batched_env_and_reports_rollovers() -> None:
    sb3 = TruckRollSB3VecEnv(num_envs=4, max_episode_steps=STEPS)
    sb3.seed(3)
    obs = sb3.reset()
    venv = TruckRollVectorEnv(num_envs=4, max_episode_steps=STEPS, autoreset_mode="SameStep")
    ref, _ = venv.reset(seed=3)
    np.testing.assert_array_equal(obs, ref)
    rng = np.random.default_rng(1)
    finished = []
    push = np.array([1.0, -1.0, 1.0, -1.0]) * np.array([0.0, 0.3, 0.7, 1.0])[:, None]
    for _ in range(2 * STEPS):
        actions = (push + 0.2 * rng.uniform(-1, 1, (4, 4))).astype(np.float32)
        obs, rewards, dones, infos = sb3.step(actions)
        ref, ref_rewards, term, trunc, ref_infos = venv.step(actions)
        np.testing.assert_array_equal(obs, ref)
        np.testing.assert_allclose(rewards, ref_rewards, rtol=1e-6)
        for i in np.flatnonzero(dones):
            info = infos[i]
            np.testing.assert_array_equal(info["terminal_observation"], ref_infos["final_obs"][i])
            assert info["TimeLimit.truncated"] == bool(trunc[i] and not term[i])
            assert info["rollover"] == bool(term[i])
            assert (info["episode_peak_R"] >= 1.0) == info["rollover"]
            finished.append(info)
    assert any(f["rollover"] for f in finished)


def test_sb3_adapter_trains_with_an_sb3_algorithm() -> None:
    from stable_baselines3 import PPO

    venv = TruckRollSB3VecEnv(num_envs=8, action_mode="antisymmetric")
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps == 256
