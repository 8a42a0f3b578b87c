"""Checkpoints cannot run code: malicious statistics, zip fields, tensors and replay buffers are
refused (the marker file their pickles would create never appears); the old pickled formats load
only when trusted; resuming a run folder continues exactly from its latest save."""

from __future__ import annotations

import base64
import io
import json
import pickle
import re
import shutil
import zipfile
from pathlib import Path

import cloudpickle
import numpy as np
import pytest
import torch
from stable_baselines3.common.save_util import json_to_data
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from agents.evaluation.__main__ import main as evaluate_main
from agents.learning import training
from agents.learning.checkpoint import CheckpointPolicy, load_for_training
from agents.learning.formats import load_stats, model_timesteps
from agents.learning.run_folder import (
    latest_save,
    legacy_replay_buffer_path,
    legacy_vecnormalize_path,
    replay_buffer_path,
    save_model,
    vecnormalize_path,
)
from agents.learning.training import RunSpec, train

TINY = {"learning_starts": 50, "buffer_size": 2000, "batch_size": 16,
        "policy_kwargs": "dict(net_arch=[16])"}  # fmt: skip
FINAL = "TruckRoll-v0.zip"


class Marker:
    """A pickle payload: unpickling it calls ``open(path, "w")``, which creates the marker."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self) -> tuple:
        return (open, (self.path, "w"))


def spec(folder: Path, **overrides) -> RunSpec:
    kwargs = dict(algo="sac", n_timesteps=300, seed=0, log_folder=str(folder), eval_freq=0,
                  hyperparams=dict(TINY), final_evaluation=False, verbose=0)  # fmt: skip
    kwargs.update(overrides)
    return RunSpec(**kwargs)


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny SAC run (residual on LQR-FF, normalised observations), saved in the new formats."""
    return train(spec(tmp_path_factory.mktemp("logs")))


@pytest.fixture()
def copy(run: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(run, tmp_path / "copy" / run.name))


def rewrite_zip(src: Path, dst: Path, data: dict | None = None, files: dict | None = None) -> None:
    with zipfile.ZipFile(src) as zin:
        entries = {i.filename: zin.read(i.filename) for i in zin.infolist()}
    if data is not None:
        entries["data"] = json.dumps(data).encode()
    entries.update(files or {})
    dst.unlink(missing_ok=True)
    with zipfile.ZipFile(dst, "w") as zout:
        for name, content in entries.items():
            zout.writestr(name, content)


def zip_data(path: Path) -> dict:
    with zipfile.ZipFile(path) as z:
        return json.loads(z.read("data"))


def serialized_payload(marker: Path) -> dict:
    return {":type:": "<class 'object'>",
            ":serialized:": base64.b64encode(cloudpickle.dumps(Marker(marker))).decode()}  # fmt: skip


def assert_no_new_run(folder: Path) -> None:
    assert not (folder / "sac").exists() or not any((folder / "sac").iterdir())


def test_the_run_saves_numbers_only(run: Path) -> None:
    # the one pickle is rl_zoo3's copy of the statistics, for its enjoy; our tools read the .npz
    assert [p.relative_to(run) for p in run.rglob("*.pkl")] == [Path("TruckRoll-v0/vecnormalize.pkl")]
    with np.load(vecnormalize_path(run / FINAL), allow_pickle=False) as data:
        assert data["obs_rms_mean"].shape == (17,) and bool(data["norm_obs"])
        assert not bool(data["norm_reward"]) and float(data["clip_obs"]) == 10.0
    stats = load_stats(vecnormalize_path(run / FINAL))
    assert stats.obs_count == pytest.approx(300 + 2 + 1e-4)  # 300 steps, 2 resets, SB3's epsilon
    with np.load(replay_buffer_path(run / FINAL), allow_pickle=False) as data:
        # 300 transitions from 2 envs: 150 rows of the 1000-row ring
        assert data["observations"].shape == (150, 2, 17) and int(data["pos"]) == 150
        assert not bool(data["full"]) and int(data["buffer_size"]) == 1000


def test_the_payload_is_live_and_sb3_would_run_it(tmp_path: Path) -> None:
    """The test payloads do run code when unpickled the way SB3 and pickle do by default."""
    marker = tmp_path / "ran"
    pickle.loads(pickle.dumps(Marker(marker)))
    assert marker.exists()
    marker.unlink()
    json_to_data(json.dumps({"lr_schedule": serialized_payload(marker)}))
    assert marker.exists()


def test_malicious_statistics_pickle_is_refused(copy: Path, tmp_path: Path, capsys) -> None:
    marker = tmp_path / "ran"
    for model in ("best_model.zip", FINAL):
        vecnormalize_path(copy / model).unlink()
        legacy_vecnormalize_path(copy / model).write_bytes(pickle.dumps(Marker(marker)))
    expected = "holds the normalisation statistics as a pickle, which can run arbitrary code"
    with pytest.raises(ValueError, match=f"{expected}.*Pass --trust-checkpoint"):
        CheckpointPolicy(copy)
    assert evaluate_main([str(copy), "--cases", "dlc_80", "--baselines", "zero"]) == 2
    assert expected in capsys.readouterr().err
    logs = tmp_path / "resumed"
    with pytest.raises(ValueError, match=expected):
        train(spec(logs, trained_agent=str(copy)))
    assert not marker.exists()
    assert_no_new_run(logs)


def test_malicious_zip_field_is_never_unpickled(copy: Path, tmp_path: Path, capsys) -> None:
    marker = tmp_path / "ran"
    reference = CheckpointPolicy(copy)
    # a payload in a field that is rebuilt: ignored, and the model is the same
    data = zip_data(copy / "best_model.zip")
    data["lr_schedule"] = serialized_payload(marker)
    data["env"] = serialized_payload(marker)  # SB3 would gym.make or use a saved env: never
    data["observation_space"][":serialized:"] = serialized_payload(marker)[":serialized:"]
    rewrite_zip(copy / "best_model.zip", copy / "best_model.zip", data)
    policy = CheckpointPolicy(copy)
    env = training.gym.make("TruckRoll-v0", action_mode="antisymmetric")
    obs = np.stack([env.reset(seed=seed)[0] for seed in range(8)])
    obs = obs + np.random.default_rng(0).normal(scale=0.1, size=obs.shape) * (np.arange(17) < 14)
    np.testing.assert_array_equal(policy.predict(obs)[0], reference.predict(obs)[0])
    assert policy.model.env is None
    # a payload in a field no SB3 model has: refused by name
    data["evil"] = serialized_payload(marker)
    for model in ("best_model.zip", FINAL):
        rewrite_zip(copy / model, copy / model, data)
    expected = "cannot rebuild its serialized field(s) evil without unpickling them"
    with pytest.raises(ValueError, match=re.escape(expected) + ".*--trust-checkpoint"):
        CheckpointPolicy(copy)
    assert evaluate_main([str(copy), "--cases", "dlc_80", "--baselines", "zero"]) == 2
    assert expected in capsys.readouterr().err
    logs = tmp_path / "resumed"
    with pytest.raises(ValueError, match=r"serialized field\(s\) evil"):
        train(spec(logs, trained_agent=str(copy)))
    assert not marker.exists()
    assert_no_new_run(logs)


def test_config_policy_kwargs_are_read_without_eval(copy: Path, tmp_path: Path) -> None:
    """A config.yml travels with the checkpoint: its ``policy_kwargs`` string is parsed, not
    evaluated (an ``eval`` that offers ``th`` would run ``th.load`` of any pickle)."""
    marker, payload = tmp_path / "ran", tmp_path / "payload.pt"
    payload.write_bytes(pickle.dumps(Marker(marker)))
    config = (copy / "config.yml").read_text()
    evil = f"dict(net_arch=th.load('{payload}', weights_only=False))"
    (copy / "config.yml").write_text(config.replace("dict(net_arch=[16])", evil))
    with pytest.raises(ValueError, match=r"cannot read policy_kwargs .*th\.load"):
        CheckpointPolicy(copy)
    assert not marker.exists()


def test_malicious_tensors_are_refused_by_weights_only(copy: Path, tmp_path: Path) -> None:
    """SB3 2.9.2 reads every ``.pth`` with ``torch.load(..., weights_only=True)``."""
    marker = tmp_path / "ran"
    buffer = io.BytesIO()
    torch.save({"weights": Marker(marker)}, buffer)
    rewrite_zip(copy / "best_model.zip", copy / "best_model.zip",
                files={"policy.pth": buffer.getvalue()})  # fmt: skip
    with pytest.raises(ValueError, match="UnpicklingError: Weights only load failed"):
        CheckpointPolicy(copy)
    assert not marker.exists()


def test_malicious_replay_buffer_pickle_is_refused(copy: Path, tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    replay_buffer_path(copy / FINAL).unlink()
    legacy_replay_buffer_path(copy / FINAL).write_bytes(pickle.dumps(Marker(marker)))
    logs = tmp_path / "resumed"
    with pytest.raises(ValueError, match="holds the replay buffer as a pickle.*--trust-checkpoint"):
        train(spec(logs, trained_agent=str(copy)))
    assert not marker.exists()
    assert_no_new_run(logs)
    # an .npz that hides objects (which only pickle can load) is refused as well
    np.savez(replay_buffer_path(copy / FINAL), observations=np.array([Marker(marker)]))
    with pytest.raises(ValueError, match="Object arrays cannot be loaded when allow_pickle=False"):
        train(spec(logs, trained_agent=str(copy)))
    assert not marker.exists()


def test_trusted_old_pickled_formats_still_load(copy: Path) -> None:
    """A real SB3 ``VecNormalize.save`` and ``save_replay_buffer`` pickle, read with the opt-in."""
    stats = load_stats(vecnormalize_path(copy / FINAL))
    old = VecNormalize(DummyVecEnv([lambda: training.gym.make("TruckRoll-v0")]), norm_reward=False)
    stats.apply(old)
    for model in ("best_model.zip", FINAL):
        old.save(str(legacy_vecnormalize_path(copy / model)))
        vecnormalize_path(copy / model).unlink()
    venv = training.normalise(training.make_vec_env(
        "TruckRoll-v0", 2, 0, {"action_mode": "antisymmetric"}, "batched",
        {"base": "lqr_ff", "scale": 0.3}), True, 0.99, training=True)  # fmt: skip
    with pytest.warns(UserWarning, match="reading the pickle .*_vecnormalize.pkl"):
        resumed = load_for_training(copy, "sac", venv, "cpu", None, trusted=True)
    transitions = resumed.buffer_transitions
    resumed.model.save_replay_buffer(legacy_replay_buffer_path(copy / FINAL))
    replay_buffer_path(copy / FINAL).unlink()

    with pytest.raises(ValueError, match="as a pickle"):
        CheckpointPolicy(copy)
    with pytest.warns(UserWarning, match="a pickle can run arbitrary code"):
        policy = CheckpointPolicy(copy, trusted=True)
    np.testing.assert_array_equal(policy.stats.obs_mean, stats.obs_mean)
    assert policy.stats.obs_count == stats.obs_count
    with pytest.raises(ValueError, match="holds the normalisation statistics as a pickle"):
        load_for_training(copy, "sac", venv, "cpu", None)
    with pytest.warns(UserWarning, match="a pickle can run arbitrary code"):
        resumed = load_for_training(copy, "sac", venv, "cpu", None, trusted=True)
    assert resumed.buffer_transitions == transitions == 300
    assert resumed.buffer_file == legacy_replay_buffer_path(copy / FINAL)
    np.testing.assert_array_equal(venv.obs_rms.mean, stats.obs_mean)
    venv.close()


def test_a_normalised_run_without_statistics_and_a_bad_config_are_errors(copy: Path) -> None:
    vecnormalize_path(copy / "best_model.zip").unlink()
    with pytest.raises(
        ValueError,
        match="trained with normalised observations but its "
        "statistics best_model_vecnormalize.npz are missing",
    ):
        CheckpointPolicy(copy)
    (copy / "config.yml").write_text("- just\n- a list\n")
    with pytest.raises(ValueError, match="config.yml must hold a mapping .key: value., got a list"):
        CheckpointPolicy(copy)
    (copy / "config.yml").write_text("hyperparams: 3\n")
    with pytest.raises(ValueError, match="'hyperparams' must be a mapping, got 3"):
        CheckpointPolicy(copy)


def test_a_bad_resume_fails_before_the_run_folder(run: Path, tmp_path: Path) -> None:
    logs = tmp_path / "resumed"
    with pytest.raises(ValueError, match="bad hyperparameter for sac: .*no_such_key"):
        train(spec(logs, trained_agent=str(run), hyperparams={**TINY, "no_such_key": 1}))
    with pytest.raises(ValueError, match="is a sac model, not td3"):
        train(spec(logs, algo="td3", trained_agent=str(run)))
    with pytest.raises(
        ValueError,
        match="replay buffer of 1000 x 2 envs, the resumed model's is "
        "1000 x 1 .keep buffer_size and --n-envs of the run.",
    ):
        train(spec(logs, trained_agent=str(run), n_envs=1, hyperparams={**TINY,
                   "buffer_size": 1000}))  # fmt: skip
    assert not logs.exists()


def test_resume_continues_exactly_from_the_latest_save(tmp_path: Path, monkeypatch, capsys):
    """Interrupted at 250 steps (checkpoints at 100 and 200, best model at an evaluation): the
    resume loads the final model, its buffer and its statistics, and says so. The buffer holds
    248 transitions: the step the interrupt arrives in is counted but not yet stored."""
    metrics_step = training.RolloverMetrics._on_step

    def interrupt(self) -> bool:
        if self.num_timesteps >= 250:
            raise KeyboardInterrupt
        return metrics_step(self)

    monkeypatch.setattr(training.RolloverMetrics, "_on_step", interrupt)
    run = train(spec(tmp_path, n_timesteps=1000, eval_freq=100, eval_episodes=1, save_freq=100))
    monkeypatch.undo()
    assert model_timesteps(run / FINAL) == 250 and model_timesteps(run / "best_model.zip") < 250
    # only the newest checkpoint keeps a replay buffer
    assert replay_buffer_path(run / "checkpoints/step_200.zip").is_file()
    assert not replay_buffer_path(run / "checkpoints/step_100.zip").exists()
    assert latest_save(run).model == run / FINAL

    saved = load_stats(vecnormalize_path(run / FINAL))
    venv = training.normalise(training.make_vec_env(
        "TruckRoll-v0", 2, 0, {"action_mode": "antisymmetric"}, "batched",
        {"base": "lqr_ff", "scale": 0.3}), True, 0.99, training=True)  # fmt: skip
    resumed = load_for_training(run, "sac", venv, "cpu", None)
    assert resumed.model.num_timesteps == 250
    assert resumed.model.replay_buffer.size() == 124 and resumed.buffer_transitions == 248
    with np.load(replay_buffer_path(run / FINAL)) as data:
        assert int(data["pos"]) == 124
        np.testing.assert_array_equal(resumed.model.replay_buffer.observations[:124],
                                      data["observations"])  # fmt: skip
    np.testing.assert_array_equal(venv.obs_rms.mean, saved.obs_mean)
    np.testing.assert_array_equal(venv.obs_rms.var, saved.obs_var)
    assert venv.obs_rms.count == saved.obs_count
    assert resumed.summary() == (f"resuming from {run / FINAL} at 250 steps; replay buffer 248 "
                                 f"transitions ({FINAL[:-4]}_replay_buffer.npz); statistics "
                                 f"{FINAL[:-4]}_vecnormalize.npz")  # fmt: skip
    venv.close()
    # killed before the final save: the newest checkpoint, not the best model
    (run / FINAL).unlink()
    (run / "checkpoints/step_300.zip").write_bytes(b"PK\x03\x04 cut short")  # killed mid-save
    with pytest.warns(UserWarning, match=r"step_300\.zip' is not a readable SB3 model"):
        assert latest_save(run).model == run / "checkpoints/step_200.zip"
    # and through train(): 100 more steps on top of the 200, one line saying what was loaded
    capsys.readouterr()
    with pytest.warns(UserWarning, match="step_300.zip"):
        resumed_run = train(spec(tmp_path, n_timesteps=100, trained_agent=str(run)))
    assert model_timesteps(resumed_run / FINAL) == 300
    out = capsys.readouterr().out
    assert (
        f"resuming from {run / 'checkpoints/step_200.zip'} at 200 steps; replay buffer "
        "198 transitions (step_200_replay_buffer.npz)" in out
    )


def test_a_save_cut_short_keeps_the_old_model_and_resume_falls_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    """Every save goes to a temporary file renamed over the old one: a save interrupted while
    writing its tensors leaves the previous zip byte for byte and no stray file. A truncated zip
    in place of the newest save (a kill with a version that wrote in place) is skipped by ``-i``
    with a warning that names it, and the run resumes from the newest readable save."""
    run = train(spec(tmp_path, n_timesteps=200, save_freq=100))
    final = run / FINAL
    before = final.read_bytes()
    model = CheckpointPolicy(run).model
    real_save = torch.save

    def cut_short(obj, f, *args, **kwargs):  # writes part of the tensors, then the kill arrives
        f.write(b"\x00" * 100)
        raise KeyboardInterrupt

    monkeypatch.setattr(torch, "save", cut_short)
    with pytest.raises(KeyboardInterrupt):
        save_model(model, final)
    monkeypatch.setattr(torch, "save", real_save)
    assert final.read_bytes() == before
    assert sorted(p.name for p in run.iterdir() if p.name.endswith(".tmp")) == []
    assert model_timesteps(final) == 200

    final.write_bytes(before[: len(before) // 2])  # the newest save, truncated midway
    with pytest.warns(UserWarning, match=rf"{re.escape(repr(str(final)))} is not a readable SB3 model"):
        assert latest_save(run).model == run / "checkpoints/step_200.zip"
    capsys.readouterr()
    with pytest.warns(UserWarning, match="resuming from the newest readable save"):
        resumed = train(spec(tmp_path, n_timesteps=100, trained_agent=str(run)))
    assert model_timesteps(resumed / FINAL) == 300
    assert f"resuming from {run / 'checkpoints/step_200.zip'} at 200 steps" in capsys.readouterr().out


def test_a_run_folder_gives_its_best_or_its_final_model(copy: Path) -> None:
    """``--model best`` (the default) reads ``best_model.zip``, ``--model final`` the model saved
    at the end of training; a folder without a final model, or another choice, is an error."""
    from agents.learning.run_folder import resolve

    assert CheckpointPolicy(copy).files.model == copy / "best_model.zip"
    assert CheckpointPolicy(copy, model="final").files.model == copy / FINAL
    with pytest.raises(ValueError, match="unknown model 'last'; valid: best, final"):
        resolve(copy, "last")
    (copy / FINAL).unlink()
    with pytest.raises(ValueError, match=r"holds no final model \(TruckRoll-v0\.zip\)"):
        resolve(copy, "final")
    assert evaluate_main([str(copy), "--model", "final", "--cases", "dlc_60"]) == 2
