"""Time :class:`truckroll_env.render.TruckRenderer.frame`: prints the mean ms per frame.

Usage: ``python benchmarks/bench_render.py [--frames 200] [--width 640] [--height 400]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

from truckroll_env.render import TruckRenderer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=400)
    args = parser.parse_args()

    renderer = TruckRenderer(args.width, args.height)
    deg = math.pi / 180

    def inputs(k: int) -> dict:
        s = math.sin(0.05 * k)
        return dict(
            phi=3 * deg * s,
            phi_uf=deg * s,
            phi_ur=0.8 * deg * s,
            forces=[40e3 * s, -40e3 * s, 70e3 * s, -70e3 * s],
            force_max=63e3,
            load_transfer=[0.6 * s, 1.1 * s],
            steering=4 * deg * s,
            time=0.01 * k,
            speed=60 / 3.6,
            manoeuvre="fishhook",
            susp_roll_max=2 * deg,
        )

    for k in range(10):  # warm-up
        renderer.frame(**inputs(k))
    times = []
    for k in range(args.frames):
        kwargs = inputs(k)
        t0 = time.perf_counter()
        renderer.frame(**kwargs)
        times.append(time.perf_counter() - t0)
    ms = [1e3 * t for t in times]
    print(
        f"{args.width}x{args.height}, {args.frames} frames: mean {statistics.mean(ms):.2f} ms/frame"
        f" (median {statistics.median(ms):.2f}, max {max(ms):.2f})"
    )


if __name__ == "__main__":
    main()
