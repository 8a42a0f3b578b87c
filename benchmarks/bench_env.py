"""Step rates of TruckRoll-v0: the single env, the batched env and the SB3 adapter.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_env.py [--num-envs 1024] [--seconds 3]

Rates count truck-steps per second (a batched step of N trucks counts N), with random actions
and every reset (new manoeuvre, new speed) included.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import truckroll_env  # noqa: F401  (registers TruckRoll-v0)
from truckroll_env.sb3 import TruckRollSB3VecEnv


def rate_single(seconds: float) -> float:
    env = gym.make("TruckRoll-v0")
    env.reset(seed=0)
    env.action_space.seed(0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        steps += 1
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def _rate(step, num_envs: int, seconds: float) -> float:
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.3, 0.3, (64, num_envs, 4)).astype(np.float32)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        step(actions[steps % 64])
        steps += 1
    return steps * num_envs / (time.perf_counter() - start)


def rate_batched(num_envs: int, seconds: float) -> float:
    venv = gym.make_vec("TruckRoll-v0", num_envs=num_envs, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    return _rate(venv.step, num_envs, seconds)


def rate_sb3(num_envs: int, seconds: float) -> float:
    venv = TruckRollSB3VecEnv(num_envs=num_envs)
    venv.seed(0)
    venv.reset()
    return _rate(venv.step, num_envs, seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    print(f"single env:               {rate_single(args.seconds):12,.0f} steps/s")
    print(
        f"batched env, N = {args.num_envs:5d}:  {rate_batched(args.num_envs, args.seconds):12,.0f} steps/s"
    )
    print(
        f"SB3 adapter, N = {args.num_envs:5d}:  {rate_sb3(args.num_envs, args.seconds):12,.0f} steps/s"
    )


if __name__ == "__main__":
    main()
