"""The shipped policies (``pretrained/<track>/``): small, safely loaded, and their suite figures
what the README reports, inside the physics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agents.evaluation.evaluate import evaluate, summarise
from agents.evaluation.suite import EVAL_SUITE
from agents.learning.checkpoint import CheckpointPolicy, numpy_actor

PRETRAINED = Path(__file__).resolve().parents[2] / "pretrained"
#: per track: the suite's mean peak abs(R) of its shipped policy (README, "Results")
SUITE_MEAN_PEAK = {"causal": 0.68259870}
#: the float32 network's actions differ between CPUs' BLAS kernels in their last bits, which moves
#: the suite figure by about 5e-9 (measured on two machines): far below any difference of policies
FIGURE_TOLERANCE = 1e-7


def test_the_shipped_policies_are_small() -> None:
    files = [p for p in PRETRAINED.rglob("*") if p.is_file()]
    assert {p.parent.name for p in files if p.name == "best_model.zip"} >= set(SUITE_MEAN_PEAK)
    assert sum(p.stat().st_size for p in files) < 1_000_000


@pytest.mark.parametrize("track", sorted(SUITE_MEAN_PEAK))
def test_a_shipped_policy_scores_its_figure_inside_the_physics(track: str) -> None:
    policy = CheckpointPolicy(PRETRAINED / track)  # no pickle: the safe loader's default
    results = evaluate([policy], EVAL_SUITE, policy.env_kwargs)
    (row,) = summarise(results)
    assert row["mean_peak_R"] == pytest.approx(SUITE_MEAN_PEAK[track], abs=FIGURE_TOLERANCE)
    # inside the physics: no relief valve opens, no bump stop is touched, nothing before onset
    assert row["relief_steps"] == 0 and row["violation_episodes"] == 0
    assert max(r.lean_before_onset_deg for r in results) == 0.0
    assert np.isfinite(row["rms_current_rate_mA_s"])


def test_a_shipped_policy_transfers_to_the_orifice_valve_but_not_to_another_plant() -> None:
    policy = CheckpointPolicy(PRETRAINED / "causal", env_kwargs={"valve_flow": "orifice"})
    assert policy.env_kwargs["valve_flow"] == "orifice"  # a transfer test of the valve model
    with pytest.raises(ValueError, match="trained with dt=0.02, the evaluation runs dt=0.05"):
        CheckpointPolicy(PRETRAINED / "causal", env_kwargs={"dt": 0.05})


@pytest.mark.parametrize("activation", ["tanh", "relu"])
def test_the_numpy_actor_is_sb3s_deterministic_predict(activation: str) -> None:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO, SAC

    env = gym.make("TruckRoll-v0", action_mode="antisymmetric")
    kwargs = {"net_arch": [32, 32],
              "activation_fn": torch.nn.Tanh if activation == "tanh" else torch.nn.ReLU}  # fmt: skip
    model = PPO("MlpPolicy", env, seed=3, policy_kwargs=kwargs)
    with torch.no_grad():  # biases and a large output, so that the action box clips some entries
        for p in model.policy.parameters():
            p.normal_(std=0.7)
    obs = np.random.default_rng(0).normal(size=(64, env.observation_space.shape[0]))
    obs = obs.astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    actor = numpy_actor(model)
    assert actor is not None
    got = actor(obs)
    # float32 both ways, summed in different orders (numpy's and torch's kernels): weights of 0.7
    # over 32 inputs put the last bits of a pre-activation of a few units at about 3e-6
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-5)
    assert (np.abs(expected) == 1.0).any() and (np.abs(expected) < 1.0).any()
    assert numpy_actor(SAC("MlpPolicy", env, seed=0)) is None  # squashed: SB3's own predict
