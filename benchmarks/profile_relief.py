"""Where a batched step's time goes (N = 4096, after warm-up), under full-range and small random
currents: the relief valves' event search, the grouped product, resets, the observation.

    OPENBLAS_NUM_THREADS=1 python -m benchmarks.profile_relief [--steps 30]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from truckroll_env.vector import TruckRollVectorEnv  # noqa: E402

BATCH = 4096
WARMUP = 40  # untimed: every plant's relief modes built


def profile(amplitude: float, steps: int) -> dict[str, float]:
    """The step's time (ms) by part, its rate and the relief share, under random currents
    uniform within ``+-amplitude``."""
    venv = TruckRollVectorEnv(BATCH)
    venv.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-amplitude, amplitude, (16, BATCH, 4))
    for k in range(WARMUP):
        venv.step(actions[k % 16].astype(np.float32))
    profiler, relieved = cProfile.Profile(), 0
    start = time.perf_counter()
    profiler.enable()
    for k in range(steps):
        relieved += int(venv.step(actions[k % 16].astype(np.float32))[4]["relief_active"].sum())
    profiler.disable()
    wall = time.perf_counter() - start
    stats = pstats.Stats(profiler).stats  # type: ignore[attr-defined]

    def cumulative(function: str, module: str = "") -> float:
        return sum(v[3] for k, v in stats.items() if k[2] == function and k[0].endswith(module))

    parts = {"relief search": cumulative("finish_step"),
             "grouped product": cumulative("_product", "core.py"),
             "resets": cumulative("_restart"), "observation": cumulative("_observe_step")}  # fmt: skip
    return {"rate": steps * BATCH / wall, "step_ms": 1e3 * wall / steps,
            "relief_share": relieved / (steps * BATCH),
            **{name: 1e3 * t / steps for name, t in parts.items()}}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.profile_relief",
                                     description=__doc__.splitlines()[0])  # fmt: skip
    parser.add_argument("--steps", type=int, default=30, help="profiled steps per case")
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error("--steps must be positive")
    print("| currents | relief share | step | relief search | grouped product | resets | observation |")
    print("|---|--:|--:|--:|--:|--:|--:|")
    for label, amplitude in (("random, full range", 1.0), ("random, +-0.1", 0.1)):
        r = profile(amplitude, args.steps)
        cells = [f"{r[k]:.1f} ms ({100 * r[k] / r['step_ms']:.0f} %)"
                 for k in ("relief search", "grouped product", "resets", "observation")]  # fmt: skip
        print(f"| {label} | {100 * r['relief_share']:.1f} % | {r['step_ms']:.1f} ms | "
              + " | ".join(cells) + f" |  ({r['rate']:,.0f} truck-steps/s profiled)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
