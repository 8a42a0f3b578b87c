"""The torch rollouts: the numpy core's step to round-off (on and off the bump stops, relief
valves opening, both flow laws, every observation), and gradients equal to finite differences."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from truckroll_env.core import TruckBatch
from truckroll_env.differentiable import DifferentiableBatch, rollout_terms
from truckroll_env.simulation import EnvConfig, draw_episode

N = 5


def episodes(config: EnvConfig, seed: int = 100) -> list:
    return [draw_episode(config, np.random.default_rng(seed + i), None) for i in range(N)]


def pushes(steps: int) -> np.ndarray:
    """Currents from none to full, antisymmetric and changing side, with noise: the strongest
    trucks meet their stops and open their relief valves."""
    rng = np.random.default_rng(0)
    push = np.array([1.0, -1.0, 1.0, -1.0]) * np.linspace(0.0, 1.0, N)[:, None]
    return np.array([np.clip(push * np.sign(np.sin(k / 15)) + 0.3 * rng.uniform(-1, 1, (N, 4)),
                             -1, 1) for k in range(steps)])  # fmt: skip


@pytest.mark.parametrize("kwargs", [
    {},
    {"observation": "sensors", "sensor_noise": 0.05},
    {"steering_preview": 1.0, "steering_history": 0.5, "reward": "peak", "action_mode": "antisymmetric"},
    {"valve_flow": "orifice"},
])  # fmt: skip
def test_the_torch_step_is_the_core_step(kwargs: dict) -> None:
    """Same episodes, same actions: states, outputs, rewards and constraint costs equal to 1e-9
    of each state's range, observations to float32 round-off, the same steps with a relief
    valve open and on a stop."""
    config = EnvConfig(**kwargs)
    eps = episodes(config)
    core = TruckBatch(config, N)
    core.reset(rngs=[np.random.default_rng(7 + i) for i in range(N)], episodes=eps)
    batch = DifferentiableBatch(config, eps, rngs=[np.random.default_rng(7 + i) for i in range(N)])
    np.testing.assert_allclose(batch.reset().numpy(), core.observe(), atol=1e-6)
    # (i_f, i_r) = (i_fr, i_rr) under the antisymmetric layout
    actions = pushes(150)[:, :, [0, 1, 2, 3] if config.n_actions == 4 else [1, 3]]
    states, relief, contact = [], 0, 0
    for a in actions:
        ours = core.step(a)
        theirs = batch.step(torch.as_tensor(a))
        states.append((core.state.copy(), batch.state.numpy().copy()))
        for key in ("reward", "R_f", "R_r", "susp_roll_f", "a_y", "cost", "reward_cost"):
            np.testing.assert_allclose(theirs[key].numpy(), ours[key], rtol=1e-9, atol=1e-12)
        for key in ("relief_active", "travel_violation", "lift_off"):
            np.testing.assert_array_equal(theirs[key].numpy(), ours[key])
        np.testing.assert_allclose(theirs["F_act"].numpy(), ours["F_act"], rtol=1e-9, atol=1e-3)
        np.testing.assert_allclose(theirs["obs"].numpy().astype(np.float32), ours["obs"],
                                   rtol=1e-5, atol=1e-5)  # fmt: skip
        relief += int(ours["relief_active"].sum())
        contact += int(ours["travel_violation"].sum())
    ours_x, theirs_x = (np.array(s) for s in zip(*states, strict=True))
    scale = np.abs(ours_x).max(axis=(0, 1)) + 1e-30
    assert np.abs(ours_x - theirs_x).max(axis=(0, 1)).max() <= 1e-9 * scale.max()
    np.testing.assert_array_less(np.abs(ours_x - theirs_x).max(axis=(0, 1)) / scale, 1e-9)
    assert relief > 20 and (contact > 0 or kwargs.get("valve_flow") == "orifice")


def smooth_peak(terms: dict, tau: float = 0.02) -> torch.Tensor:
    """``tau logsumexp(|R| / tau)`` over both axles and all steps, averaged over the trucks."""
    R = torch.cat([terms["R_f"].abs(), terms["R_r"].abs()], 0)
    return (tau * torch.logsumexp(R / tau, 0)).mean()


def test_the_gradient_is_the_finite_difference() -> None:
    """d(smooth peak)/d(gains) of a linear state feedback through 150 steps of two lane
    changes (no valve opening, no stop touched: the plant linear throughout), along three random
    directions, equals the central finite difference to 1e-6."""
    config = EnvConfig(action_mode="antisymmetric")
    eps = [draw_episode(config, np.random.default_rng(s), {"manoeuvre": "dlc", "speed_kmh": 80,
                                                           "amplitude_deg": 1.5, "onset_s": 0.5})
           for s in (0, 1)]  # fmt: skip
    batch = DifferentiableBatch(config, eps)
    gains = torch.tensor([[0.0, 0.0], [0.0, 0.0], [-0.3, -0.2], [-0.1, -0.1], [0.2, 0.3]],
                         dtype=torch.float64)  # fmt: skip

    def loss(g: torch.Tensor) -> tuple[torch.Tensor, dict]:
        terms = rollout_terms(batch, lambda obs: 0.5 * torch.tanh(obs[:, [0, 1, 2, 3, 14]] @ g), 150)
        return smooth_peak(terms), terms

    g = gains.clone().requires_grad_(True)
    value, terms = loss(g)
    assert not terms["relief_active"].any() and not terms["travel_violation"].any()
    (grad,) = torch.autograd.grad(value, g)
    assert grad.abs().max() > 1e-3
    eps_fd = 1e-6
    for direction in torch.randn((3, *gains.shape), generator=torch.Generator().manual_seed(0),
                                 dtype=torch.float64):  # fmt: skip
        step = eps_fd * direction
        fd = (loss(gains + step)[0] - loss(gains - step)[0]) / (2 * eps_fd)
        torch.testing.assert_close((grad * direction).sum(), fd, rtol=1e-6, atol=1e-10)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_the_torch_step_runs_on_cuda_as_on_the_cpu() -> None:
    config = EnvConfig()
    eps = episodes(config)
    cpu = DifferentiableBatch(config, eps)
    gpu = DifferentiableBatch(config, eps, device="cuda")
    for a in pushes(100):
        x = cpu.step(torch.as_tensor(a))["R_f"]
        y = gpu.step(torch.as_tensor(a, device="cuda"))["R_f"]
        torch.testing.assert_close(y.cpu(), x, rtol=1e-9, atol=1e-12)


def test_bad_input_is_refused() -> None:
    config = EnvConfig()
    with pytest.raises(ValueError, match="episodes: give at least one Episode"):
        DifferentiableBatch(config, [])
    batch = DifferentiableBatch(config, episodes(config))
    with pytest.raises(ValueError, match=r"actions must have shape \(5, 4\), got \(5, 2\)"):
        batch.step(torch.zeros((N, 2)))
    bad = torch.zeros((N, 4))
    bad[3, 1] = float("nan")
    with pytest.raises(ValueError, match=r"actions must be finite; the rows of trucks \[3\] are not"):
        batch.step(bad)
