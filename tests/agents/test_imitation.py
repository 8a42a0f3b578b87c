"""Imitation (behaviour cloning, DAgger): the fit recovers a known linear expert, a DAgger round
labels the states the learner visits, bad settings are refused by name, and a run is an ordinary
PPO run folder whose policy is the network trained."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

import truckroll_env  # noqa: F401
from agents.controllers.lqr import SPEED_OBS_INDEX, LQRFeedforwardPolicy
from agents.learning.apg import ResidualActor, TorchLQRFeedforward
from agents.learning.checkpoint import CheckpointPolicy
from agents.learning.imitation import (
    Dataset,
    ImitationSettings,
    PlainActor,
    collect,
    fit,
    imitation_error,
    imitation_loss,
)
from agents.learning.training import RunSpec, train
from truckroll_env.differentiable import DifferentiableBatch
from truckroll_env.dynamics import StepTables
from truckroll_env.simulation import EnvConfig, draw_episode

SPEEDS = (78.0, 82.0)  # km/h: few designs to tabulate
KWARGS = {"action_mode": "antisymmetric", "speed_range_kmh": SPEEDS}


@pytest.fixture(scope="module")
def config() -> EnvConfig:
    return EnvConfig(**KWARGS)


@pytest.fixture(scope="module")
def tables(config: EnvConfig) -> StepTables:
    return StepTables(config)


@pytest.fixture(scope="module")
def expert() -> LQRFeedforwardPolicy:
    """A known linear expert (clipped): LQR-FF itself."""
    return LQRFeedforwardPolicy(gym.make("TruckRoll-v0", **KWARGS).unwrapped)


def episodes(config: EnvConfig, seed: int, n: int) -> list:
    rng = np.random.default_rng(seed)
    return [draw_episode(config, rng, {"onset_s": 0.5}) for _ in range(n)]


def plain_actor(seed: int, arch: list[int]) -> PlainActor:
    model = PPO("MlpPolicy", DummyVecEnv([lambda: gym.make("TruckRoll-v0", **KWARGS)]), seed=seed,
                policy_kwargs={"net_arch": {"pi": arch, "vf": arch}, "activation_fn": torch.nn.Tanh})  # fmt: skip
    return PlainActor(model)


def test_the_loss_is_the_error_after_the_current_limit() -> None:
    """Zero exactly where the limited action meets the label; an action past the limit is pulled
    back towards a label inside it (the plain clip would give it no gradient)."""
    label = torch.tensor([[1.0, -1.0], [0.5, 0.0]])
    raw = torch.tensor([[1.7, -3.0], [0.5, 0.0]], requires_grad=True)
    assert float(imitation_loss(raw, label).detach()) == 0.0
    past = torch.tensor([[1.5, 0.2]], requires_grad=True)
    loss = imitation_loss(past, torch.tensor([[0.5, 0.0]]))
    loss.backward()
    assert float(loss.detach()) == pytest.approx((1.0 + 0.04) / 2)
    assert past.grad[0, 0] > 0  # descends towards the label


def test_behaviour_cloning_recovers_a_linear_expert(config, tables, expert) -> None:
    """The plain network fitted to LQR-FF's labels on LQR-FF's own trajectories acts as LQR-FF on
    other episodes of the same distribution: its squared error there is under a tenth of the
    labels' variance (the untrained network's is about all of it). A tenth, not less: LQR-FF's
    gains on the scaled observation are 5 to 10 over a dozen strongly correlated inputs, an
    ill-conditioned regression that the few hundred Adam steps of a fast test only get near."""
    data = Dataset()
    data.add(collect(expert, None, config, episodes(config, 0, 5), tables, steps=200), 0, None)
    actor = plain_actor(0, [32])
    held_out = collect(expert, None, config, episodes(config, 1, 2), tables, steps=200)
    untrained = imitation_error(actor, held_out)
    settings = ImitationSettings(expert="lqr_ff", epochs=30, minibatch_size=128, learning_rate=5e-2,
                                 learning_rate_final=5e-3)  # fmt: skip
    fit(actor, data, settings, torch.Generator().manual_seed(0), actor.parameters)
    error = imitation_error(actor, held_out)
    assert untrained > 0.9 * held_out.labels.var()
    assert error < 0.1 * held_out.labels.var(), (error, held_out.labels.var())


def test_a_dagger_round_labels_the_learners_states(config, tables, expert) -> None:
    """With the learner driving (beta 0), the data set's observations are the learner's
    trajectory (here the valves closed), not the expert's, and its labels are the expert's
    actions there; with beta 1 they are the expert's trajectory; a mixture draws from its seed."""
    eps = episodes(config, 2, 2)

    def closed(obs: torch.Tensor) -> torch.Tensor:
        return torch.zeros(obs.shape[0], 2, dtype=obs.dtype)

    steps = 150
    learner = collect(expert, closed, config, eps, tables, beta=0.0, steps=steps)
    by_expert = collect(expert, None, config, eps, tables, steps=steps)
    batch = DifferentiableBatch(config, eps, tables=tables)
    visited = [batch.reset().numpy().copy()]
    with torch.no_grad():
        for _ in range(steps - 1):
            visited.append(batch.step(closed(torch.zeros(2, 1)), terms=False)["obs"].numpy().copy())
    rows = np.stack(visited)[learner.step, learner.episode]
    np.testing.assert_array_equal(learner.obs, rows)
    np.testing.assert_array_equal(learner.labels, expert.predict(learner.obs)[0].astype(float))
    assert learner.expert_share == 0.0 and by_expert.expert_share == 1.0
    ours, theirs = (r.obs[r.episode == 0] for r in (learner, by_expert))
    common = min(len(ours), len(theirs))
    assert np.abs(ours[:common] - theirs[:common]).max() > 0.05  # they part: the test could fail
    mixed = [collect(expert, closed, config, eps, tables, beta=0.5, steps=steps,
                     rng=np.random.default_rng(7)) for _ in range(2)]  # fmt: skip
    np.testing.assert_array_equal(mixed[0].obs, mixed[1].obs)
    assert 0.35 < mixed[0].expert_share < 0.65


@pytest.mark.parametrize(("field", "value"), [("beta", 1.5), ("expert", "oracle"),
                                              ("net_arch", [0]), ("dagger_iterations", -1),
                                              ("epochs", 0), ("learning_rate", float("nan"))])  # fmt: skip
def test_bad_settings_are_refused_by_name(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"{field} must .* got {value!r}".replace("[", r"\[")
                       .replace("]", r"\]")):  # fmt: skip
        ImitationSettings(**{field: value})


def test_bad_runs_are_refused_before_a_folder(tmp_path: Path) -> None:
    base = {"algo": "bc", "n_timesteps": 625, "log_folder": str(tmp_path), "verbose": 0,
            "final_evaluation": False, "env_kwargs": {"speed_range_kmh": SPEEDS}}  # fmt: skip
    with pytest.raises(ValueError, match="dagger_iterations must be 0 for bc .* got 2"):
        train(RunSpec(**base, hyperparams={"dagger_iterations": 2}))
    with pytest.raises(ValueError, match=r"dagger_iterations must be >= 1 for dagger \(.*\), got 0"):
        train(RunSpec(**{**base, "algo": "dagger"}, hyperparams={"dagger_iterations": 0}))
    with pytest.raises(ValueError, match="expert 'mpc_preview' reads the steering preview"):
        train(RunSpec(**base, hyperparams={"expert": "mpc_preview"}))
    assert not any(tmp_path.rglob("config.yml"))


def _weights(path: Path) -> list[torch.Tensor]:
    return [p.detach().clone() for p in PPO.load(path, device="cpu").policy.parameters()]


def test_a_dagger_run_of_the_mpc_is_a_ppo_run_folder(tmp_path: Path) -> None:
    """``train.py --algo dagger`` (the MPC the expert, the residual on LQR-FF): the run folder
    loads as any checkpoint and its action is the residual network's (float32 round-off), the
    validation log holds one entry per round."""
    spec = RunSpec(algo="dagger", n_timesteps=1250, seed=0, log_folder=str(tmp_path),
                   eval_freq=1, eval_episodes=1, final_evaluation=False, verbose=0,
                   env_kwargs={"speed_range_kmh": SPEEDS},
                   hyperparams={"dagger_iterations": 1, "batch_episodes": 1, "epochs": 2,
                                "net_arch": [8]})  # fmt: skip
    run = train(spec)
    policy = CheckpointPolicy(run, env_kwargs={"speed_range_kmh": SPEEDS})
    assert policy.description == "DAGGER, residual on LQR-FF, causal, seed 0"
    with np.load(run / "evaluations.npz") as log:
        assert log["results"].shape == (2, 1) and np.isfinite(log["imitation_mse"]).all()
    env = gym.make("TruckRoll-v0", **KWARGS).unwrapped
    actor = ResidualActor.__new__(ResidualActor)  # the trained actor, not re-initialised
    actor.model = PPO.load(run / "best_model.zip", device="cpu")
    actor.base, actor.scale = TorchLQRFeedforward(env, SPEEDS), 2.0
    obs = collect(LQRFeedforwardPolicy(env), None, EnvConfig(**KWARGS),
                  episodes(EnvConfig(**KWARGS), 3, 1), StepTables(EnvConfig(**KWARGS)),
                  steps=100).obs.astype(np.float32)  # fmt: skip
    with torch.no_grad():
        expected = actor(torch.as_tensor(obs, dtype=torch.float64)).numpy()
    np.testing.assert_allclose(policy.predict(obs)[0], expected, atol=1e-5)
    assert np.abs(expected - policy.base.predict(obs)[0]).max() > 0  # the residual acts


def test_a_plain_bc_run_is_its_network_and_repeats(tmp_path: Path) -> None:
    """``--algo bc`` with ``residual:None``: the saved policy is ``clip(net)``, nothing added;
    the same seed gives the same weights."""
    runs = [train(RunSpec(algo="bc", n_timesteps=625, seed=3, log_folder=str(tmp_path),
                          eval_freq=0, final_evaluation=False, verbose=0,
                          env_kwargs={"speed_range_kmh": SPEEDS},
                          hyperparams={"expert": "lqr_ff", "residual": None, "epochs": 3,
                                       "net_arch": [8]}))
            for _ in range(2)]  # fmt: skip
    for a, b in zip(_weights(runs[0] / "best_model.zip"), _weights(runs[1] / "best_model.zip"),
                    strict=True):  # fmt: skip
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    policy = CheckpointPolicy(runs[0], env_kwargs={"speed_range_kmh": SPEEDS})
    assert policy.base is None
    actor = PlainActor(PPO.load(runs[0] / "best_model.zip", device="cpu"))
    obs = np.random.default_rng(0).normal(scale=0.3, size=(16, 17)).astype(np.float32)
    obs[:, SPEED_OBS_INDEX] = 0.8  # 80 km/h
    with torch.no_grad():
        expected = actor(torch.as_tensor(obs, dtype=torch.float64)).numpy()
    np.testing.assert_allclose(policy.predict(obs)[0], expected, atol=1e-6)
