"""RunFolder: where each file of a run folder lies (the layout older runs and rl_zoo3 read), and
that it writes them whole and in safe formats."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from agents.learning.run_folder import RunFolder, model_label, replay_buffer_path, vecnormalize_path


def test_the_layout_is_the_one_older_runs_and_rl_zoo3_read(tmp_path: Path) -> None:
    run = RunFolder(tmp_path / "TruckRoll-v0_3")
    root = tmp_path / "TruckRoll-v0_3"
    assert run.config_path == root / "config.yml"
    assert run.best_model == root / "best_model.zip"
    assert run.final_model("TruckRoll-v0") == root / "TruckRoll-v0.zip"
    assert run.checkpoint(4096) == root / "checkpoints" / "step_4096.zip"
    assert run.zoo_folder("TruckRollPreview-v0") == root / "TruckRollPreview-v0"
    assert (run.tensorboard, run.evaluation, run.evaluation_log) == (root / "tb", root / "evaluation", root)
    final = run.final_model("TruckRoll-v0")
    assert vecnormalize_path(final) == root / "TruckRoll-v0_vecnormalize.npz"
    assert replay_buffer_path(run.checkpoint(8)) == root / "checkpoints" / "step_8_replay_buffer.npz"
    assert [model_label(p.name) for p in (run.best_model, final)] == ["best_model", "TruckRoll-v0"]


def test_create_claims_the_next_number(tmp_path: Path) -> None:
    (tmp_path / "ppo" / "TruckRoll-v0_7").mkdir(parents=True)
    first = RunFolder.create(tmp_path, "ppo", "TruckRoll-v0")
    second = RunFolder.create(tmp_path, "ppo", "TruckRoll-v0")
    assert (first.path.name, second.path.name) == ("TruckRoll-v0_8", "TruckRoll-v0_9")
    assert first.path.is_dir() and not first.has_config()


def test_its_files_are_written_whole_in_safe_yaml_and_json(tmp_path: Path) -> None:
    run = RunFolder(tmp_path)
    run.write_config({"args": {"algo": "sac", "seed": 3}, "n_envs": 2, "hyperparams": {"gamma": 0.99},
                      "env_kwargs": {}, "path": tmp_path / "x", "pair": (1, 2)})  # fmt: skip
    assert run.has_config()
    config = run.read_config()
    # the keys in their order, paths and tuples as YAML's plain kinds
    assert list(config) == ["args", "n_envs", "hyperparams", "env_kwargs", "path", "pair"]
    assert config["path"] == str(tmp_path / "x") and config["pair"] == [1, 2]
    run.write_sweep_trial({"study": "s", "trial": 0, "state": "COMPLETE"})
    assert json.loads((tmp_path / "sweep_trial.json").read_text())["state"] == "COMPLETE"
    # nothing half-written is left beside them
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config.yml", "sweep_trial.json"]
    # read back with the safe loader only: a Python tag is refused, not run
    run.config_path.write_text("args: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(ValueError, match="cannot read"):
        run.read_config()
