"""train.py and its run folder, resuming, Ctrl-C, and checkpoints evaluated as policies."""

from __future__ import annotations

import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

from agents.evaluation.__main__ import main as evaluate_main
from agents.learning import training
from agents.learning.checkpoint import CheckpointPolicy
from agents.learning.formats import load_replay_buffer, load_stats, model_timesteps
from agents.learning.hyperparams import load_hyperparams, parse_key_values, policy_kwargs_from
from agents.learning.run_folder import next_run_folder, replay_buffer_path, vecnormalize_path
from agents.learning.training import RunSpec, train

TINY = {"learning_starts": 100, "buffer_size": 5000, "batch_size": 32}


def tiny_spec(folder: Path, **overrides) -> RunSpec:
    kwargs = dict(algo="sac", n_timesteps=1400, seed=0, log_folder=str(folder), eval_freq=700,
                  eval_episodes=1, hyperparams=dict(TINY), final_evaluation=False, verbose=0)  # fmt: skip
    kwargs.update(overrides)
    return RunSpec(**kwargs)


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One tiny SAC run (residual on LQR-FF, antisymmetric actions, normalised observations);
    700 steps per truck, so that every truck ends a 625-step episode."""
    return train(tiny_spec(tmp_path_factory.mktemp("logs"), save_freq=700))


def test_key_value_parsing_follows_rl_zoo3() -> None:
    parsed = parse_key_values(["learning_rate:0.001", "policy:'MlpPolicy'", "randomize:True",
                               "net:[64, 64]", "name:sac"], "--hyperparams")  # fmt: skip
    assert parsed == {"learning_rate": 0.001, "policy": "MlpPolicy", "randomize": True,
                      "net": [64, 64], "name": "sac"}  # fmt: skip
    with pytest.raises(ValueError, match="--env-kwargs expects key:value pairs, got 'randomize'"):
        parse_key_values(["randomize"], "--env-kwargs")


def test_hyperparameters_come_from_the_env_block_then_default() -> None:
    sac = load_hyperparams("sac", "TruckRoll-v0", overrides={"learning_rate": 0.01})
    assert sac["residual"] == {"base": "lqr_ff", "scale": 0.3} and sac["learning_rate"] == 0.01
    assert load_hyperparams("sac", "Pendulum-v1")["n_timesteps"] == 100_000  # the default block
    with pytest.raises(ValueError, match="hyperparameter file 'nope.yml' not found"):
        load_hyperparams("sac", "TruckRoll-v0", conf_file="nope.yml")
    with pytest.raises(ValueError, match="unknown algo 'dqn'; valid: sac, td3, ppo, a2c, ddpg"):
        RunSpec(algo="dqn")
    with pytest.raises(ValueError, match="cannot read policy_kwargs"):
        policy_kwargs_from("dict(net_arch=open('x'))")
    assert policy_kwargs_from("dict(net_arch=[64, 64])") == {"net_arch": [64, 64]}


def test_run_folders_are_numbered(tmp_path: Path) -> None:
    first = next_run_folder(tmp_path, "sac", "TruckRoll-v0")
    (tmp_path / "sac" / "TruckRoll-v0_7").mkdir()
    assert first.name == "TruckRoll-v0_1"
    assert next_run_folder(tmp_path, "sac", "TruckRoll-v0").name == "TruckRoll-v0_8"


def test_run_folder_holds_models_statistics_config_and_logs(trained_run: Path) -> None:
    for name in ("TruckRoll-v0.zip", "best_model.zip", "config.yml", "evaluations.npz"):
        assert (trained_run / name).is_file(), name
    for model in ("TruckRoll-v0.zip", "best_model.zip", "checkpoints/step_700.zip",
                  "checkpoints/step_1400.zip"):  # fmt: skip
        assert (trained_run / model).is_file(), model
        assert vecnormalize_path(trained_run / model).is_file(), model
    assert replay_buffer_path(trained_run / "TruckRoll-v0.zip").is_file()
    config = yaml.safe_load((trained_run / "config.yml").read_text())
    assert config["args"]["algo"] == "sac" and config["n_timesteps"] == 1400
    assert config["hyperparams"]["learning_starts"] == 100
    assert config["env_kwargs"] == {"action_mode": "antisymmetric"}
    evaluations = np.load(trained_run / "evaluations.npz")
    assert list(evaluations["timesteps"]) == [700, 1400]
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = sorted((trained_run / "tb").rglob("events.out.tfevents.*"))
    assert events
    tags = set()
    for event in events:
        acc = EventAccumulator(str(event))
        acc.Reload()
        tags |= set(acc.Tags()["scalars"])
    assert {"rollover/episode_peak_R", "rollover/rate"} <= tags


def test_checkpoint_policy_acts_as_the_training_stack(trained_run: Path) -> None:
    """The evaluation's policy (raw obs -> normalise -> model -> residual) is the training one."""
    from stable_baselines3.common.vec_env import VecNormalize

    policy = CheckpointPolicy(trained_run)
    venv = training.make_vec_env("TruckRoll-v0", 1, 123, {"action_mode": "antisymmetric"},
                                 "dummy", {"base": "lqr_ff", "scale": 0.3})  # fmt: skip
    venv = VecNormalize(venv, training=False, norm_reward=False)
    load_stats(vecnormalize_path(trained_run / "best_model.zip")).apply(venv)
    obs = venv.reset()
    env = gym.make("TruckRoll-v0", action_mode="antisymmetric")
    raw, _ = env.reset(seed=123)
    acting = 0
    for _ in range(300):
        model_action, _ = policy.model.predict(obs, deterministic=True)
        obs, _, dones, infos = venv.step(model_action)
        raw, _, terminated, truncated, info = env.step(policy.predict(raw)[0])
        np.testing.assert_allclose(info["currents"], infos[0]["currents"], rtol=1e-5, atol=1e-9)
        acting += np.abs(info["currents"]).max() > 1e-4  # amperes: the controller is acting
        assert dones[0] == (terminated or truncated)
        if dones[0]:
            break
    assert acting > 50


def test_resume_continues_the_step_count(trained_run: Path, tmp_path: Path) -> None:
    resumed = train(tiny_spec(tmp_path, n_timesteps=200, eval_freq=0,
                              trained_agent=str(trained_run / "TruckRoll-v0.zip")))  # fmt: skip
    from stable_baselines3 import SAC

    model = SAC.load(resumed / "TruckRoll-v0.zip")
    assert model.num_timesteps == 1400 + 200
    assert model.learning_starts == TINY["learning_starts"] and model.seed == 0
    # the replay buffer came along: 1600 transitions from 2 envs fill 800 slots
    load_replay_buffer(model.replay_buffer, replay_buffer_path(resumed / "TruckRoll-v0.zip"))
    assert model.replay_buffer.size() == 800
    with pytest.raises(ValueError, match="is a sac model, not td3"):
        train(tiny_spec(tmp_path, algo="td3", trained_agent=str(trained_run)))


def test_ctrl_c_saves_the_model(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def interrupt(self) -> bool:
        if self.num_timesteps >= 300:
            raise KeyboardInterrupt
        return True

    monkeypatch.setattr(training.RolloverMetrics, "_on_step", interrupt)
    run = train(tiny_spec(tmp_path, eval_freq=0))
    from stable_baselines3 import SAC

    assert SAC.load(run / "TruckRoll-v0.zip").num_timesteps == 300
    assert vecnormalize_path(run / "TruckRoll-v0.zip").is_file()


def test_bad_checkpoints_give_clear_errors(trained_run: Path, tmp_path: Path, capsys) -> None:
    with pytest.raises(ValueError, match="checkpoint '.*missing' not found"):
        CheckpointPolicy(tmp_path / "missing")
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(b"not a zip at all")
    with pytest.raises(ValueError, match="is not a readable SB3 model"):
        CheckpointPolicy(corrupt)
    # a model without its run's config meets the default env: 2 actions against 4
    lone = tmp_path / "lone"
    lone.mkdir()
    shutil.copy(trained_run / "best_model.zip", lone / "model.zip")
    with pytest.raises(ValueError, match=r"action_space has shape \(2,\), the env's \(4,\)"):
        CheckpointPolicy(lone / "model.zip")
    with pytest.raises(ValueError, match="trained with dt=0.02, the evaluation runs dt=0.05"):
        CheckpointPolicy(trained_run, env_kwargs={"dt": 0.05})
    # the same setting written another way (a tuple against YAML's list, an int) is accepted
    CheckpointPolicy(trained_run, env_kwargs={"speed_range_kmh": (60, 100), "dt": 0.02})
    assert evaluate_main([str(tmp_path / "missing"), "--cases", "dlc_80"]) == 2
    assert "error: checkpoint" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("algo", "overrides"),
    [
        ("sac", ["learning_starts:50", "batch_size:32"]),
        ("td3", ["learning_starts:50", "batch_size:32"]),
        ("ddpg", ["learning_starts:50", "batch_size:32"]),
        ("ppo", ["n_steps:16", "batch_size:64", "n_epochs:1"]),
        ("a2c", ["n_steps:8"]),
        ("tqc", ["learning_starts:50", "batch_size:32"]),
        ("crossq", ["learning_starts:50", "batch_size:32"]),
    ],
)
def test_train_cli_runs_every_algorithm(algo: str, overrides: list, tmp_path: Path) -> None:
    from train import main as train_main

    code = train_main(["--algo", algo, "-n", "300", "-f", str(tmp_path), "--eval-freq", "150",
                       "--eval-episodes", "1", "--no-final-evaluation", "--verbose", "0",
                       "--hyperparams", *overrides])  # fmt: skip
    assert code == 0
    run = tmp_path / algo / "TruckRoll-v0_1"
    config = yaml.safe_load((run / "config.yml").read_text())
    assert config["args"]["algo"] == algo and config["hyperparams"]["residual"]["base"] == "lqr_ff"
    assert vecnormalize_path(run / "best_model.zip").is_file()
    if algo == "sac":  # and the evaluation reads its output
        assert evaluate_main([str(run), "--cases", "dlc_80", "--baselines", "zero"]) == 0
    # every algorithm's pickled zip fields are rebuilt: it loads as a policy and resumes
    policy = CheckpointPolicy(run)
    obs, _ = gym.make("TruckRoll-v0", action_mode="antisymmetric").reset(seed=1)
    assert policy.predict(obs)[0].shape == (2,)
    before = model_timesteps(run / "TruckRoll-v0.zip")
    code = train_main(["--algo", algo, "-i", str(run), "-n", "100", "-f", str(tmp_path),
                       "--eval-freq", "0", "--no-final-evaluation", "--verbose", "0",
                       "--hyperparams", *overrides])  # fmt: skip
    assert code == 0
    after = model_timesteps(tmp_path / algo / "TruckRoll-v0_2" / "TruckRoll-v0.zip")
    if algo in ("sac", "td3", "ddpg", "tqc", "crossq"):
        assert after == before + 100
    else:  # on-policy: whole rollouts of n_steps x n_envs
        assert after > before


def test_train_cli_rejects_bad_arguments(tmp_path: Path, capsys) -> None:
    from train import main as train_main

    assert train_main(["--algo", "ppo", "-n", "10", "-f", str(tmp_path), "--verbose", "0",
                       "--hyperparams", "learning_starts:5"]) == 2  # fmt: skip
    assert "bad hyperparameter for ppo" in capsys.readouterr().err
    assert train_main(["--env-kwargs", "randomize", "-f", str(tmp_path)]) == 2
    assert "--env-kwargs expects key:value pairs" in capsys.readouterr().err


def test_resumed_run_carries_the_normalisation_statistics(trained_run: Path, tmp_path: Path):
    def count(path: Path) -> float:
        return load_stats(vecnormalize_path(path)).obs_count

    before = count(trained_run / "TruckRoll-v0.zip")
    resumed = train(tiny_spec(tmp_path, n_timesteps=100, eval_freq=0,
                              trained_agent=str(trained_run / "TruckRoll-v0.zip")))  # fmt: skip
    # the statistics went on from the saved ones: 100 more observations, plus the 2 of the reset
    assert before == pytest.approx(1400 + 2, abs=0.01)
    assert count(resumed / "TruckRoll-v0.zip") == pytest.approx(before + 100 + 2, abs=0.01)
