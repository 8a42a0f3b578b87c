"""Analytic policy gradients: the torch base is LQR-FF, the residual is odd (mirror-symmetric,
nothing at rest), a gradient step descends, and a run is an ordinary PPO run folder."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

import truckroll_env  # noqa: F401
from agents.controllers.lqr import SPEED_OBS_INDEX
from agents.learning.apg import (
    APGSettings,
    ResidualActor,
    TorchLQRFeedforward,
    episode_loss,
    inside_the_physics,
    run_episodes,
)
from agents.learning.checkpoint import CheckpointPolicy, load_for_training
from agents.learning.training import RunSpec, train
from truckroll_env.dynamics import StepTables
from truckroll_env.simulation import EnvConfig, draw_episode

KWARGS = {"action_mode": "antisymmetric"}


SPEEDS = (78.0, 82.0)  # km/h: the designs tabulated here (nine grid points)


def observations(n: int, seed: int = 0) -> np.ndarray:
    """Scaled observations of trucks in motion at speeds on the env's 0.5 km/h grid in SPEEDS."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(scale=0.5, size=(n, 17))
    obs[:, SPEED_OBS_INDEX] = rng.integers(156, 165, n) * 0.5 / 100.0  # speed / 100 km/h
    return obs


@pytest.fixture(scope="module")
def env():
    return gym.make("TruckRoll-v0", **KWARGS).unwrapped


@pytest.fixture(scope="module")
def actor(env) -> ResidualActor:
    model = PPO("MlpPolicy", DummyVecEnv([lambda: gym.make("TruckRoll-v0", **KWARGS)]), seed=0,
                policy_kwargs={"net_arch": {"pi": [16, 16], "vf": [16, 16]},
                               "activation_fn": torch.nn.Tanh})  # fmt: skip
    actor = ResidualActor(model, TorchLQRFeedforward(env, SPEEDS), scale=2.0)
    with torch.no_grad():  # a residual large enough to matter
        torch.nn.init.normal_(model.policy.action_net.weight, std=0.5)
    return actor


def test_the_torch_base_is_lqr_ff(env) -> None:
    obs = observations(64)
    base = TorchLQRFeedforward(env, SPEEDS)
    ours = base(torch.as_tensor(obs)).numpy()
    theirs = base.numpy_policy.act(obs)
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12)
    assert np.abs(theirs).max() == 1.0 and 0 < np.abs(theirs).min() < 1  # saturated and not
    with pytest.raises(ValueError, match="outside the tabulated designs"):
        slow = obs.copy()
        slow[:, SPEED_OBS_INDEX] = 0.6  # 60 km/h
        base(torch.as_tensor(slow))


def test_the_residual_is_odd_and_nothing_at_rest(actor: ResidualActor) -> None:
    """Mirror the truck (every state and the steering change sign, the speed does not): the
    residual changes sign; at rest (only the speed nonzero) it is exactly zero, whatever the
    weights; so is the base there, so the policy cannot lean the body before a manoeuvre."""
    obs = torch.as_tensor(observations(32, seed=1))
    mirrored = -obs
    mirrored[:, SPEED_OBS_INDEX] = obs[:, SPEED_OBS_INDEX]
    r = actor.residual(obs)
    assert r.abs().max() > 0.1
    torch.testing.assert_close(actor.residual(mirrored), -r, rtol=0, atol=1e-6)
    torch.testing.assert_close(actor(mirrored), -actor(obs), rtol=0, atol=1e-6)
    rest = torch.zeros_like(obs)
    rest[:, SPEED_OBS_INDEX] = obs[:, SPEED_OBS_INDEX]
    assert torch.all(actor(rest) == 0)


def test_inside_the_physics_forgives_only_the_episodes_that_roll_over() -> None:
    def result(peaks: list[float], relief: list[int], contact: list[int]) -> dict:
        return {"episode_peak": torch.tensor(peaks, dtype=torch.float64),
                "relief_steps": torch.tensor(relief), "contact_steps": torch.tensor(contact)}  # fmt: skip

    assert inside_the_physics(result([0.7, 0.8], [0, 0], [0, 0]))
    assert inside_the_physics(result([0.7, 1.002], [0, 2], [0, 5]))  # the lost truck's last steps
    assert not inside_the_physics(result([0.7, 0.999], [0, 1], [0, 0]))
    assert not inside_the_physics(result([0.7, 1.002], [0, 0], [3, 0]))


def test_a_gradient_step_descends(env) -> None:
    """A small step against the exact gradient of the batch loss lowers it (the gradient of two
    lane changes, 4 s each, through every step of the simulator)."""
    model = PPO("MlpPolicy", DummyVecEnv([lambda: gym.make("TruckRoll-v0", **KWARGS)]), seed=1,
                policy_kwargs={"net_arch": {"pi": [16], "vf": [16]}, "activation_fn": torch.nn.Tanh})  # fmt: skip
    actor = ResidualActor(model, TorchLQRFeedforward(env, SPEEDS), scale=2.0)
    config = EnvConfig(**KWARGS)
    options = {"manoeuvre": "dlc", "speed_kmh": 80, "onset_s": 0.5}
    episodes = [draw_episode(config, np.random.default_rng(s), options) for s in (3, 4)]
    tables, settings = StepTables(config), APGSettings()

    def loss() -> torch.Tensor:
        terms = run_episodes(actor, config, episodes, tables, grad=True, steps=200)
        return episode_loss(terms, config, settings, 0.02)[0]

    value = loss()
    grads = torch.autograd.grad(value, actor.parameters)
    norm = torch.sqrt(sum((g * g).sum() for g in grads))
    assert norm > 0
    with torch.no_grad():
        for p, g in zip(actor.parameters, grads, strict=True):
            p -= 1e-3 * g / norm
    after = loss()
    with torch.no_grad():
        for p, g in zip(actor.parameters, grads, strict=True):
            p += 1e-3 * g / norm
    assert float(after) < float(value)


def test_a_run_is_a_ppo_run_folder(tmp_path: Path) -> None:
    """``train.py --algo apg``'s run folder loads as any checkpoint: its policy is the torch
    policy it trained (to float32 round-off), it is fine-tuned by ``--algo ppo -i RUN``, and its
    validation log and config say what it is."""
    plant = {"speed_range_kmh": SPEEDS}  # few designs to tabulate
    spec = RunSpec(algo="apg", n_timesteps=1250, seed=0, log_folder=str(tmp_path),
                   eval_freq=1250, eval_episodes=2, final_evaluation=False, verbose=0,
                   hyperparams={"batch_episodes": 2, "net_arch": [8]}, env_kwargs=plant)  # fmt: skip
    run = train(spec)
    policy = CheckpointPolicy(run, env_kwargs=plant)
    assert policy.description == "APG, residual on LQR-FF, causal, seed 0"
    with np.load(run / "evaluations.npz") as log:
        assert log["timesteps"].tolist() == [1250] and log["results"].shape == (1, 1)
    obs = observations(16, seed=2).astype(np.float32)
    env = gym.make("TruckRoll-v0", **KWARGS).unwrapped
    model = PPO.load(run / "best_model.zip", device="cpu")
    actor = ResidualActor.__new__(ResidualActor)  # the trained actor, without re-initialising it
    actor.model, actor.base, actor.scale = model, TorchLQRFeedforward(env, SPEEDS), 2.0
    with torch.no_grad():
        expected = actor(torch.as_tensor(obs, dtype=torch.float64)).numpy()
    np.testing.assert_allclose(policy.predict(obs)[0], expected, atol=1e-5)
    venv = DummyVecEnv([lambda: gym.make("TruckRoll-v0", **KWARGS)])
    from agents.learning.residual import ResidualVecEnv

    resumed = load_for_training(run, "ppo", ResidualVecEnv(venv, policy.base, 2.0), "cpu", None)
    assert resumed.model.num_timesteps == 1250
    with pytest.raises(ValueError, match="is a ppo model, not sac"):
        load_for_training(run, "sac", venv, "cpu", None)


def test_a_batch_with_a_non_finite_gradient_is_dropped(tmp_path: Path, monkeypatch, capsys) -> None:
    import agents.learning.apg as apg

    def nan_loss(terms, config, settings, tau):
        loss, parts = episode_loss(terms, config, settings, tau)
        return loss * float("nan"), parts

    monkeypatch.setattr(apg, "episode_loss", nan_loss)
    plant = {"speed_range_kmh": SPEEDS}
    spec = RunSpec(algo="apg", n_timesteps=2500, seed=0, log_folder=str(tmp_path), eval_freq=0,
                   final_evaluation=False, verbose=0,
                   hyperparams={"batch_episodes": 2, "net_arch": [8]}, env_kwargs=plant)  # fmt: skip
    run = train(spec)
    assert capsys.readouterr().err.count("is not finite; skipped") == 2
    weights = PPO.load(run / "best_model.zip", device="cpu").policy.action_net.weight
    assert bool(torch.isfinite(weights).all())  # never stepped: the initial, finite weights


def test_ppo_fine_tunes_an_apg_run_on_its_own_stack(tmp_path: Path) -> None:
    """``train.py --algo ppo -i APG_RUN``: the new run keeps the APG policy's residual (LQR-FF,
    scale 2), its raw observations and its action layout, whatever ppo.yml says; with
    ``actor_warmup_steps`` covering the budget only the critic learns: the policy is unchanged."""
    plant = {"speed_range_kmh": SPEEDS}
    apg = train(RunSpec(algo="apg", n_timesteps=1250, seed=0, log_folder=str(tmp_path),
                        eval_freq=0, final_evaluation=False, verbose=0, env_kwargs=plant,
                        hyperparams={"batch_episodes": 2, "net_arch": [8]}))  # fmt: skip
    tuned = train(RunSpec(algo="ppo", trained_agent=str(apg), n_timesteps=64, n_envs=2, seed=0,
                          log_folder=str(tmp_path), eval_freq=0, final_evaluation=False,
                          verbose=0, env_kwargs=plant,
                          hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 2,
                                       "actor_warmup_steps": 10_000}))  # fmt: skip
    before, after = CheckpointPolicy(apg, env_kwargs=plant), CheckpointPolicy(tuned, env_kwargs=plant)
    for key in ("residual", "normalize"):
        assert after.files.config["hyperparams"][key] == before.files.config["hyperparams"][key]
    assert after.files.config["env_kwargs"]["action_mode"] == "antisymmetric"
    obs = observations(16, seed=3).astype(np.float32)
    np.testing.assert_array_equal(after.predict(obs)[0], before.predict(obs)[0])
    critic_before = before.model.policy.value_net.weight.detach().clone()
    assert not torch.equal(after.model.policy.value_net.weight, critic_before)
