"""rl_zoo3 both ways: it trains with our yml files, replays train.py runs, and its runs evaluate
with our loader (statistics from its pickle only when trusted)."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType

import gymnasium as gym
import numpy as np
import pytest
import yaml
from stable_baselines3.common.vec_env import VecNormalize

from agents.controllers.registry import make_baseline
from agents.learning.checkpoint import CheckpointPolicy
from agents.learning.formats import load_stats, read_zoo_yaml
from agents.learning.hyperparams import (
    RESIDUAL_WRAPPER,
    env_wrapper_from_residual,
    load_hyperparams,
    residual_from_env_wrapper,
)
from agents.learning.residual import WRAPPER_PATH, ResidualWrapper, combine
from agents.learning.run_folder import resolve
from agents.learning.training import RunSpec, train

# found, not imported: importing rl_zoo3 replaces Gymnasium's TimeLimit for the whole process
pytestmark = pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None,
                                reason="rl_zoo3 is not installed (the test extra)")  # fmt: skip

ROOT = Path(__file__).resolve().parents[2]
ENV = "TruckRoll-v0"
#: rl_zoo3's CLI in a subprocess, from the repository root (it imports agents.residual by path)
ZOO_ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}


@contextmanager
def zoo_utils() -> Iterator[ModuleType]:
    """``rl_zoo3.utils``, with Gymnasium's ``TimeLimit`` (which rl_zoo3 patches on import: no
    truncation on a terminal step) put back afterwards, so that later tests see Gymnasium's."""
    import gymnasium.envs.registration as registration
    import gymnasium.wrappers as wrappers
    import gymnasium.wrappers.common as common

    saved = [(m, getattr(m, "TimeLimit", None)) for m in (wrappers, common, registration)]
    try:
        import rl_zoo3.utils

        yield rl_zoo3.utils
    finally:
        for module, cls in saved:
            if cls is not None:
                module.TimeLimit = cls
            elif hasattr(module, "TimeLimit"):
                delattr(module, "TimeLimit")


def test_importing_rl_zoo3_here_leaves_gymnasium_as_it_was() -> None:
    original = gym.wrappers.TimeLimit
    with zoo_utils():
        pass
    assert gym.wrappers.TimeLimit is original
    assert gym.wrappers.common.TimeLimit is original
    assert not hasattr(gym.envs.registration, "TimeLimit")


def zoo(module: str, *args: str) -> subprocess.CompletedProcess[str]:
    done = subprocess.run(
        [sys.executable, "-m", f"rl_zoo3.{module}", "--algo", "sac", "--env", ENV,
         "--gym-packages", "truckroll_env", *args],
        cwd=ROOT, env=ZOO_ENV, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return done


@pytest.fixture(scope="module")
def zoo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """rl_zoo3's train on hyperparams/sac.yml, 300 steps (2 trucks), no evaluation."""
    logs = tmp_path_factory.mktemp("zoo_logs")
    zoo("train", "-conf", "hyperparams/sac.yml", "-n", "300", "-f", str(logs), "--eval-freq",
        "-1", "--seed", "0")  # fmt: skip
    return logs / "sac" / f"{ENV}_1"


@pytest.fixture(scope="module")
def our_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """train.py's tiny SAC run (residual on LQR-FF, normalised observations): 650 steps on each
    of 2 trucks, so that each ends one 625-step episode; no gradient step (fast)."""
    logs = tmp_path_factory.mktemp("our_logs")
    spec = RunSpec(algo="sac", n_timesteps=1300, seed=0, log_folder=str(logs), eval_freq=0,
                   final_evaluation=False, verbose=0,
                   hyperparams={"learning_starts": 5000, "buffer_size": 2000})  # fmt: skip
    return train(spec)


def test_yml_residual_is_an_env_wrapper_that_train_py_reads_back() -> None:
    raw = yaml.safe_load((ROOT / "hyperparams" / "sac.yml").read_text())[ENV]
    assert "residual" not in raw  # rl_zoo3 would hand it to SAC.__init__
    assert raw["env_wrapper"] == [{WRAPPER_PATH: {"base": "lqr_ff", "scale": 0.3}}]
    assert WRAPPER_PATH == RESIDUAL_WRAPPER
    for algo in ("sac", "td3", "ppo", "a2c", "ddpg", "tqc", "crossq"):
        params = load_hyperparams(algo, ENV)
        assert params["residual"] == {"base": "lqr_ff", "scale": 0.3}, algo
        assert "env_wrapper" not in params
    assert env_wrapper_from_residual(load_hyperparams("sac", ENV))["env_wrapper"] == (
        raw["env_wrapper"]
    )
    # --hyperparams replaces the residual in either form, never silently ignored
    assert load_hyperparams("sac", ENV, overrides={"residual": {"base": "lqr", "scale": 0.5}})[
        "residual"] == {"base": "lqr", "scale": 0.5}  # fmt: skip
    assert load_hyperparams("sac", ENV, overrides={"env_wrapper": [{WRAPPER_PATH: {"scale": 1}}]})[
        "residual"] == {"base": "lqr_ff", "scale": 1}  # fmt: skip
    assert "residual" not in load_hyperparams("sac", ENV, overrides={"env_wrapper": None})
    with pytest.raises(ValueError, match="only agents.residual.ResidualWrapper is supported, "
                                         "got 'rl_zoo3.wrappers.TimeFeatureWrapper'"):  # fmt: skip
        residual_from_env_wrapper({"env_wrapper": "rl_zoo3.wrappers.TimeFeatureWrapper"})
    with pytest.raises(ValueError, match="not both"):
        residual_from_env_wrapper({"env_wrapper": [{WRAPPER_PATH: {}}], "residual": {"scale": 1}})


def test_the_wrappers_dotted_path_is_the_stable_one_every_run_folder_names() -> None:
    """rl_zoo3 imports the wrapper by the path the ymls and every run folder's
    ``<env_id>/config.yml`` hold, old ones included: it stays ``agents.residual.ResidualWrapper``
    and is the learning package's wrapper."""
    import importlib

    module, _, name = WRAPPER_PATH.rpartition(".")
    assert WRAPPER_PATH == "agents.residual.ResidualWrapper"
    assert getattr(importlib.import_module(module), name) is ResidualWrapper


def test_residual_wrapper_builds_its_base_from_a_name() -> None:
    """A zero residual is LQR-FF exactly; a residual of 1 adds ``scale`` (then clips)."""
    env = ResidualWrapper(gym.make(ENV, action_mode="antisymmetric"), base="lqr_ff", scale=0.3)
    reference = make_baseline("lqr_ff", gym.make(ENV, action_mode="antisymmetric").unwrapped)
    obs, _ = env.reset(seed=3)
    reference.reset()
    for step in range(40):
        expected, _ = reference.predict(obs)
        residual = np.ones(2) if step % 2 else np.zeros(2)
        obs, _, _, _, info = env.step(residual)
        np.testing.assert_array_equal(info["base_action"], expected)
    assert np.abs(expected).max() > 0.01  # the base acts: the comparison is not of zeros
    with pytest.raises(ValueError, match="unknown baseline 'pid'"):
        ResidualWrapper(gym.make(ENV), base="pid")


def test_zoo_run_evaluates_with_our_loader_only_when_trusted(zoo_run: Path) -> None:
    settings = zoo_run / ENV
    assert read_zoo_yaml(settings / "args.yml")["algo"] == "sac"  # its OrderedDict, read safely
    files = resolve(zoo_run)
    assert files.model == zoo_run / f"{ENV}.zip"  # the model its statistics belong to
    assert files.config["hyperparams"]["residual"] == {"base": "lqr_ff", "scale": 0.3}
    assert files.config["env_kwargs"] == {"action_mode": "antisymmetric"}
    with pytest.raises(ValueError, match="rl_zoo3 run: its normalisation statistics .* are a "
                                         "pickle.*--trust-checkpoint"):  # fmt: skip
        CheckpointPolicy(zoo_run)
    with pytest.warns(UserWarning, match="reading the pickle"):
        policy = CheckpointPolicy(zoo_run, trusted=True)
    saved = VecNormalize.load(str(settings / "vecnormalize.pkl"), venv=_dummy_venv())
    np.testing.assert_array_equal(policy.stats.obs_mean, saved.obs_rms.mean)
    assert policy.stats.obs_count == saved.obs_rms.count > 300  # 300 steps on 2 trucks (+ resets)
    # raw obs -> its statistics -> its model -> + LQR-FF: what rl_zoo3's wrapper stack applies
    env = gym.make(ENV, action_mode="antisymmetric")
    obs, _ = env.reset(seed=1)
    policy.reset()
    base = make_baseline("lqr_ff", env.unwrapped)
    norm = np.clip((obs - saved.obs_rms.mean) / np.sqrt(saved.obs_rms.var + saved.epsilon),
                   -saved.clip_obs, saved.clip_obs).astype(np.float32)  # fmt: skip
    residual, _ = policy.model.predict(norm, deterministic=True)
    np.testing.assert_allclose(policy.act(obs), combine(base.predict(obs)[0], residual, 0.3),
                               rtol=0, atol=1e-6)  # fmt: skip


def _dummy_venv():
    from stable_baselines3.common.vec_env import DummyVecEnv

    return DummyVecEnv([lambda: gym.make(ENV, action_mode="antisymmetric")])


def test_train_py_run_carries_what_zoo_enjoy_reads(our_run: Path) -> None:
    settings = our_run / ENV
    config = yaml.safe_load((settings / "config.yml").read_text())  # safe YAML, no Python tags
    assert config["env_wrapper"] == [{WRAPPER_PATH: {"base": "lqr_ff", "scale": 0.3}}]
    assert config["env_kwargs"] == {"action_mode": "antisymmetric"} and config["n_timesteps"] == 1300
    args = yaml.safe_load((settings / "args.yml").read_text())
    assert args["env"] == ENV and args["env_kwargs"] == {"action_mode": "antisymmetric"}
    # rl_zoo3's pickle holds the very statistics of our numbers-only file
    pickled = VecNormalize.load(str(settings / "vecnormalize.pkl"), venv=_dummy_venv())
    ours = load_stats(our_run / f"{ENV}_vecnormalize.npz")
    np.testing.assert_array_equal(pickled.obs_rms.mean, ours.obs_mean)
    np.testing.assert_array_equal(pickled.obs_rms.var, ours.obs_var)
    assert resolve(our_run).config["args"]["algo"] == "sac"  # our config.yml still wins
    done = zoo("enjoy", "-f", str(our_run.parent.parent), "--exp-id", "1", "-n", "50",
               "--no-render", "--deterministic")  # fmt: skip
    assert "Loading running average" in done.stdout


def test_train_py_run_logs_episodes_as_zoo_plots_read_them(our_run: Path) -> None:
    import csv
    import json

    # SB3's monitor format (what rl_zoo3's plot_train reads, through pandas): a JSON header line
    header, *rows = (our_run / "0.monitor.csv").read_text().splitlines()
    assert json.loads(header.removeprefix("#"))["env_id"] == ENV
    episodes = list(csv.DictReader(rows))
    assert [int(e["l"]) for e in episodes] == [625, 625]  # each truck's one whole episode
    assert all(np.isfinite(float(e["r"])) and float(e["r"]) > 0 for e in episodes)


def test_zoo_enjoy_stack_acts_as_our_policy(our_run: Path) -> None:
    """rl_zoo3's test env on a train.py run (its wrapper, its statistics pickle, the model) applies
    the very currents our safe loader computes from the raw observation."""
    from stable_baselines3 import SAC

    with zoo_utils() as utils:
        hyperparams, stats_path = utils.get_saved_hyperparams(str(our_run / ENV), test_mode=True)
        env_kwargs = yaml.safe_load((our_run / ENV / "args.yml").read_text())["env_kwargs"]
        hyperparams.pop("env_kwargs")
        venv = utils.create_test_env(ENV, n_envs=1, stats_path=stats_path, seed=4,
                                     should_render=False, hyperparams=hyperparams,
                                     env_kwargs=env_kwargs)  # fmt: skip
    assert isinstance(venv, VecNormalize) and not venv.training
    model = SAC.load(our_run / f"{ENV}.zip", device="cpu")  # this test's own file: trusted
    policy = CheckpointPolicy(our_run)
    obs = venv.reset()
    policy.reset()
    residuals = []
    for _ in range(30):
        expected = policy.act(venv.get_original_obs()[0])
        action, _ = model.predict(obs, deterministic=True)
        obs, _, dones, infos = venv.step(action)
        assert not dones[0]
        np.testing.assert_allclose(combine(infos[0]["base_action"], action[0], 0.3), expected,
                                   rtol=0, atol=1e-6)  # fmt: skip
        residuals.append(np.abs(action).max())
    assert max(residuals) > 0.01  # the model's residual is in the comparison, not only the base
    venv.close()
