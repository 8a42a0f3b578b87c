"""train.py on TruckRollTandem-v0: the batched adapter, the residual on the tandem LQR-FF, and the
trained policy evaluated on the tandem suite beside the baselines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from agents.evaluation import tandem
from agents.learning.checkpoint import CheckpointPolicy, numpy_actor
from agents.learning.training import RunSpec, make_vec_env, train
from truckroll_env.tandem.sb3 import TruckRollTandemSB3VecEnv

ENV_ID = "TruckRollTandem-v0"


@pytest.fixture(scope="module")
def tandem_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny PPO run of the tandem recipe (residual on LQR-FF), on a comfort weight of its own."""
    spec = RunSpec(algo="ppo", env_id=ENV_ID, n_timesteps=64, n_envs=2, seed=0,
                   log_folder=str(tmp_path_factory.mktemp("logs")), eval_freq=0,
                   hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
                   env_kwargs={"reward_weights": {"comfort": 0.05}}, final_evaluation=False,
                   verbose=0)  # fmt: skip
    return train(spec)


def test_the_batched_adapter_trains_the_tandem_truck() -> None:
    venv = make_vec_env(ENV_ID, 2, 0, {}, "batched", None)
    assert isinstance(venv.unwrapped, TruckRollTandemSB3VecEnv)
    assert venv.observation_space.shape == (44,) and venv.action_space.shape == (6,)


def test_a_zero_residual_on_lqr_ff_is_lqr_ff_on_the_suite(tandem_run: Path) -> None:
    policy = CheckpointPolicy(tandem_run)
    assert policy.env_id == ENV_ID and policy.base is not None
    with torch.no_grad():  # the residual network's output layer set to zero
        policy.model.policy.action_net.weight.zero_()
        policy.model.policy.action_net.bias.zero_()
    policy.fast_actor = numpy_actor(policy.model)
    case = tandem.select_cases(["dlc_80_B"])
    trained = tandem.evaluate_checkpoint(str(tandem_run), case)  # as trained: not LQR-FF exactly
    episode = tandem.run_case(tandem.make_env("lqr_ff"), policy, case[0])
    (reference,) = tandem.run_suite(case, ("lqr_ff",))
    # float32 actions (the residual's combination) against the baseline's float64: 1e-6
    assert episode["peak_R"] == pytest.approx(reference["peak_R"], abs=1e-6)
    assert episode["a_v"] == pytest.approx(reference["a_v"], abs=1e-6)
    assert episode["relief_steps"] == reference["relief_steps"]
    assert trained["comfort"] == 0.05 and trained["weights"] == "trained w_c=0.05"


def test_seed_groups_pool_the_seeds_of_one_configuration(tandem_run: Path) -> None:
    case = tandem.select_cases(["dlc_60_B", "dlc_80_B"])
    row = tandem.evaluate_checkpoint(str(tandem_run), case)
    twin = {**row, "policy": "twin", "episodes": [dict(e, peak_R=e["peak_R"] + 0.1)
                                                   for e in row["episodes"]]}  # fmt: skip
    (group,) = tandem.seed_groups([row, twin])
    assert group["seeds"] == 2
    assert group["peak_R"] == pytest.approx(row["peak_R"] + 0.05, abs=1e-12)
    lo, hi = group["peak_R_ci"]  # the percentile bootstrap of two seeds spans both
    assert lo == pytest.approx(row["peak_R"], abs=1e-12)
    assert hi == pytest.approx(row["peak_R"] + 0.1, abs=1e-12)
    assert np.isnan(tandem.seed_groups([row])[0]["a_v_ci"][0])  # one seed: no interval


def test_the_two_axle_suite_refuses_a_tandem_policy(tandem_run: Path) -> None:
    from agents.evaluation.evaluate import evaluate_paths

    with pytest.raises(ValueError, match="TruckRollTandem-v0, which has its own suite"):
        evaluate_paths([str(tandem_run)], baselines=())
