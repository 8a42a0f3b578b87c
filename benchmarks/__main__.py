"""TruckRoll's performance benchmarks: every comparison side by side in one process, as a ratio.

    OPENBLAS_NUM_THREADS=1 python -m benchmarks [--repeats 5] [--seconds 1.0] [--out FILE.json]

Each rate is the median of ``--repeats`` timed runs of about ``--seconds`` each, measured in this
process right after its reference, so that both see the same machine load:

* single env: ``gymnasium.make("TruckRoll-v0")`` with its defaults (wrappers, info and all)
  against ``gymnasium.make("CartPole-v1")``, random actions, every reset included;
* batched env at N = 4096, speeds drawn as in training, random actions and every reset included
  (full-range currents, which keep relief valves opening, and small ones, +-0.1, which seldom
  open them: the share of truck-steps with a relief valve open is printed beside), and at zero
  current without a time limit (only lift-offs end episodes: mostly stepping), against the
  product of the same N rows with one shared step matrix (the floor of any batched step);
* the batched TruckRollTandem-v0 at N = 256, small random currents, every reset (and its lead-in);
* the SB3 adapter against the raw batched env (N = 4096);
* SB3's PPO (training included) on the adapter with 16 and 256 trucks against PPO on a
  ``DummyVecEnv`` of 16 single envs;
* the differentiable rollouts (torch) of 128 episodes, forward and forward plus backward, on the
  CPU and, where one is present, on CUDA (the table says which device; a missing one is skipped);
* building and discretising the model for a new speed (ms);
* memory: the growth of this process over 10,000 randomised resets (MB).

Prints a markdown table and writes the numbers as JSON (default ``benchmarks/results.json``).
Where a batched step's time goes: ``python -m benchmarks.profile_relief``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import truckroll_env  # noqa: E402, F401  (registers TruckRoll-v0)

BATCH = 4096
#: untimed steps before a rate is measured: the step tables' relief modes are built on first use
#: (about 0.5 ms each, 16 per plant and contact mode), which a run of a few steps would time
WARMUP_SINGLE = 2000
WARMUP_BATCHED = 20
#: a batched rate times at least this many steps, whatever ``--seconds`` says
MIN_STEPS = 10


def _timed_steps(step: Callable[[int], Any], seconds: float,
                 after_warmup: Callable[[], Any] | None = None) -> tuple[int, float]:  # fmt: skip
    """``step(k)`` for ``WARMUP_BATCHED`` untimed steps (then ``after_warmup()``), then for at
    least ``seconds`` and ``MIN_STEPS`` steps: the steps timed and their time (s)."""
    for k in range(WARMUP_BATCHED):
        step(k)
    if after_warmup is not None:
        after_warmup()
    steps, start = 0, time.perf_counter()
    while steps < MIN_STEPS or time.perf_counter() - start < seconds:
        step(steps)
        steps += 1
    return steps, time.perf_counter() - start


def _median_rate(run: Callable[[float], float], repeats: int, seconds: float) -> float:
    return statistics.median(run(seconds) for _ in range(repeats))


def single_rate(env_id: str, seconds: float) -> float:
    """Steps per second of one env from ``gymnasium.make``, random actions, resets included."""
    env = gym.make(env_id)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(4096)]
    for action in actions[:WARMUP_SINGLE]:  # untimed: the relief modes of the plants met, built
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for action in actions[:512]:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        steps += 512
        actions = actions[512:] + actions[:512]
    return steps / (time.perf_counter() - start)


#: the share of truck-steps with a relief valve open in the last :func:`batched_rate` run
RELIEF_SHARE: dict[str, float] = {}


def batched_rate(seconds: float, with_resets: bool = True, amplitude: float = 1.0) -> float:
    """Truck-steps per second of the batched env (N = 4096), random actions (uniform within
    ``+-amplitude``) and every reset; ``with_resets=False``: zero current and no time limit, so
    that only lift-offs end episodes (about a third of them at zero current): mostly stepping.
    The share of truck-steps with a relief valve open is left in :data:`RELIEF_SHARE`."""
    from truckroll_env.vector import TruckRollVectorEnv

    venv = TruckRollVectorEnv(BATCH, max_episode_steps=None if not with_resets else "episode")
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    if with_resets:
        actions = rng.uniform(-amplitude, amplitude, (16, BATCH, 4)).astype(np.float32)
    else:
        actions = np.zeros((16, BATCH, 4), np.float32)
    relieved = [0, 0]  # truck-steps with a relief valve open, and all, while timed

    def step(k: int) -> None:
        opened = int(venv.step(actions[k % 16])[4]["relief_active"].sum())
        relieved[0], relieved[1] = relieved[0] + opened, relieved[1] + BATCH

    steps, elapsed = _timed_steps(step, seconds, after_warmup=lambda: relieved.__setitem__(
        slice(None), [0, 0]))  # fmt: skip
    RELIEF_SHARE[f"{with_resets}, {amplitude}"] = relieved[0] / relieved[1]
    return steps * BATCH / elapsed


def tandem_rate(seconds: float, n: int = 256) -> float:
    """Truck-steps per second of the batched TruckRollTandem-v0 (``n`` trucks, small random
    currents, every reset: each new episode's 10 s lead-in on its road included)."""
    from truckroll_env.tandem.vector import TruckRollTandemVectorEnv

    venv = TruckRollTandemVectorEnv(n)
    venv.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.1, 0.1, (16, n, 6)).astype(np.float32)
    steps, elapsed = _timed_steps(lambda k: venv.step(actions[k % 16]), seconds)
    return steps * n / elapsed


def shared_product_rate(seconds: float) -> float:
    """Truck-rows per second of ``z @ M`` with one shared step matrix: the floor of a step."""
    from truckroll_env.core import TruckBatch, step_matrix
    from truckroll_env.simulation import EnvConfig

    core = TruckBatch(EnvConfig(), 1)
    core.reset(rngs=[np.random.default_rng(0)])
    plant = core.episodes[0].plant
    M = step_matrix(plant, core.config)
    z = np.random.default_rng(0).standard_normal((BATCH, M.shape[0]))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        z @ M
        steps += 1
    return steps * BATCH / (time.perf_counter() - start)


def sb3_adapter_rate(seconds: float) -> float:
    from truckroll_env.sb3 import TruckRollSB3VecEnv

    venv = TruckRollSB3VecEnv(BATCH)
    venv.seed(0)
    venv.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, (16, BATCH, 4)).astype(np.float32)
    steps, elapsed = _timed_steps(lambda k: venv.step(actions[k % 16]), seconds)
    return steps * BATCH / elapsed


def ppo_rate(kind: str, n_envs: int, timesteps: int) -> float:
    """Timesteps per second of SB3's PPO learning (rollouts and updates) on TruckRoll-v0."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from truckroll_env.sb3 import TruckRollSB3VecEnv

    torch.set_num_threads(1)
    if kind == "adapter":
        venv: Any = TruckRollSB3VecEnv(n_envs)
    else:
        venv = DummyVecEnv([lambda: gym.make("TruckRoll-v0") for _ in range(n_envs)])
    n_steps = max(64, 4096 // n_envs)
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=min(4096, n_steps * n_envs),
                n_epochs=1, seed=0, device="cpu", verbose=0)  # fmt: skip
    model.learn(n_steps * n_envs)  # warm-up
    start = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    return timesteps / (time.perf_counter() - start)


def torch_rollout_rates(device: str, episodes: int = 128, steps: int = 125) -> tuple[float, float]:
    """Truck-steps per second of the differentiable rollouts (:mod:`truckroll_env.differentiable`)
    of ``episodes`` episodes drawn as the env draws them, under a small linear state feedback (no
    relief valve opens, no stop is met), as the learner runs them (no reward terms): forward alone,
    and forward plus backward (the gradient of
    the batch's mean peak with respect to the feedback's gains)."""
    import torch

    from truckroll_env.differentiable import DifferentiableBatch
    from truckroll_env.simulation import EnvConfig, draw_episode

    torch.set_num_threads(1)
    config = EnvConfig(action_mode="antisymmetric")
    rng = np.random.default_rng(0)
    batch = DifferentiableBatch(config, [draw_episode(config, rng, None) for _ in range(episodes)],
                                device=device)  # fmt: skip
    gains = torch.zeros((17, 2), dtype=torch.float64, device=device, requires_grad=True)

    def rollout(grad: bool) -> float:
        start = time.perf_counter()
        with torch.set_grad_enabled(grad):
            obs = batch.reset()
            peak = torch.zeros(episodes, dtype=torch.float64, device=device)
            for _ in range(steps):
                info = batch.step(0.1 * torch.tanh(obs @ gains), terms=False)
                obs = info["obs"]
                peak = torch.maximum(peak, info["R_f"].abs())
            if grad:
                peak.mean().backward()
        return episodes * steps / (time.perf_counter() - start)

    rollout(False)  # warm-up: the step tables
    return rollout(False), rollout(True)


def model_build_ms(repeats: int) -> float:
    """Milliseconds to build and discretise the model (with its plant outputs) for a new speed."""
    from truckroll_env.params import ActuatorParams, VehicleParams
    from truckroll_env.simulation import build_plant

    vehicle, actuator = VehicleParams(), ActuatorParams()
    times = []
    for k in range(max(repeats, 5) * 20):
        start = time.perf_counter()
        build_plant(20.0 + 1e-3 * k + 1e-7 * time.perf_counter(), vehicle, actuator,
                    "consistent", 0.02)  # fmt: skip
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def memory_growth_mb(resets: int = 10_000) -> float:
    def rss_mb() -> float:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6

    env = gym.make("TruckRoll-v0", randomize=True)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    before = rss_mb()
    for seed in range(resets):
        env.reset(seed=seed)
    return rss_mb() - before


def machine() -> dict[str, Any]:
    import stable_baselines3
    import torch

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return {
        "cpu": cpu, "cores": os.cpu_count(), "python": sys.version.split()[0],
        "numpy": np.__version__, "gymnasium": gym.__version__,
        "stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per rate (median)")
    parser.add_argument("--seconds", type=float, default=1.0, help="length of one timed run (s)")
    parser.add_argument("--ppo-steps", type=int, default=32_768, help="PPO timesteps per run")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results.json")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.seconds <= 0 or args.ppo_steps < 1:
        parser.error("--repeats, --seconds and --ppo-steps must be positive")
    r, s = args.repeats, args.seconds
    rows: list[tuple[str, float, str, float | None, str]] = []

    def log(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    log("single env vs CartPole-v1 ...")
    cart = _median_rate(lambda t: single_rate("CartPole-v1", t), r, s)
    truck = _median_rate(lambda t: single_rate("TruckRoll-v0", t), r, s)
    rows.append(("single env, gym.make defaults", truck, "steps/s", truck / cart,
                 f"CartPole-v1 {cart:,.0f} steps/s"))  # fmt: skip
    log("batched env vs the shared-matrix product ...")
    shared = _median_rate(shared_product_rate, r, s)
    batched = _median_rate(lambda t: batched_rate(t, with_resets=True), r, s)
    stepping = _median_rate(lambda t: batched_rate(t, with_resets=False), r, s)
    small = _median_rate(lambda t: batched_rate(t, with_resets=True, amplitude=0.1), r, s)
    share = RELIEF_SHARE
    rows.append((f"batched env, N = {BATCH}, random actions, resets", batched, "truck-steps/s",
                 batched / shared, f"shared-matrix product {shared:,.0f} rows/s; relief valve "
                 f"open in {100 * share['True, 1.0']:.0f} % of truck-steps"))  # fmt: skip
    rows.append((f"batched env, N = {BATCH}, small random actions (+-0.1), resets", small,
                 "truck-steps/s", small / shared, f"same product; relief in "
                 f"{100 * share['True, 0.1']:.1f} %"))  # fmt: skip
    rows.append((f"batched env, N = {BATCH}, zero current (fewer episode ends)", stepping,
                 "truck-steps/s", stepping / shared, "same product"))  # fmt: skip
    log("batched TruckRollTandem-v0 ...")
    tandem = _median_rate(tandem_rate, r, s)
    rows.append(("batched TruckRollTandem-v0, N = 256, small random actions, resets", tandem,
                 "truck-steps/s", tandem / shared, "two-axle shared-matrix product"))  # fmt: skip
    log("SB3 adapter vs the batched env ...")
    adapter = _median_rate(sb3_adapter_rate, r, s)
    raw = _median_rate(lambda t: batched_rate(t, with_resets=True), r, s)
    rows.append((f"SB3 adapter, N = {BATCH}", adapter, "truck-steps/s", adapter / raw,
                 f"raw batched env {raw:,.0f}"))  # fmt: skip
    log("PPO on the adapter vs on a DummyVecEnv ...")
    dummy = statistics.median(ppo_rate("dummy", 16, args.ppo_steps // 4) for _ in range(r))
    for n in (16, 256):
        rate = statistics.median(ppo_rate("adapter", n, args.ppo_steps) for _ in range(r))
        rows.append((f"SB3 PPO on the adapter, {n} trucks", rate, "timesteps/s", rate / dummy,
                     f"PPO on DummyVecEnv of 16 envs {dummy:,.0f}"))  # fmt: skip
    import torch

    devices = ["cpu", *(["cuda"] if torch.cuda.is_available() else [])]
    for device in devices:  # what the machine lacks is skipped, and said so
        log(f"differentiable rollouts on {device} ...")
        runs = [torch_rollout_rates(device) for _ in range(r)]
        forward = statistics.median(f for f, _ in runs)
        backward = statistics.median(b for _, b in runs)
        rows.append((f"torch rollouts, 128 episodes, forward ({device})", forward, "truck-steps/s",
                     forward / shared, "shared-matrix product"))  # fmt: skip
        rows.append((f"torch rollouts, 128 episodes, forward + backward ({device})", backward,
                     "truck-steps/s", backward / forward, "forward alone"))  # fmt: skip
    if "cuda" not in devices:
        log("no CUDA device: the torch rollouts ran on the CPU only")
    log("model build, memory ...")
    build = model_build_ms(r)
    rows.append(("build and discretise a model, new speed", build, "ms", None, "target < 1 ms"))
    growth = memory_growth_mb()
    rows.append(("memory over 10,000 randomised resets", growth, "MB", None, "target < 50 MB"))

    info = machine()
    print(f"Machine: {info['cpu']}, {info['cores']} cores; Python {info['python']}, numpy "
          f"{info['numpy']}, torch {info['torch']}; OPENBLAS_NUM_THREADS="
          f"{info['OPENBLAS_NUM_THREADS']}; median of {r} runs\n")  # fmt: skip
    print("| benchmark | measured | unit | ratio | reference |")
    print("|---|---|---|---|---|")
    for name, value, unit, ratio, ref in rows:
        number = f"{value:,.0f}" if value >= 100 else f"{value:.3g}"
        print(f"| {name} | {number} | {unit} | {'-' if ratio is None else f'{ratio:.2f}x'} | {ref} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({
        "machine": info, "repeats": r, "seconds": s,
        "rows": [{"benchmark": n, "value": v, "unit": u, "ratio": q, "reference": ref}
                 for n, v, u, q, ref in rows],
    }, indent=2))  # fmt: skip
    log(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
