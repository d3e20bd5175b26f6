"""Cold compile time and throughput of ``dynamics.step_batch``, for a source tree (default: this checkout).

    NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/bench_compile.py [--tree DIR]

An empty ``NUMBA_CACHE_DIR`` makes the compile cold; ``--tree`` points at another copy of the package
(e.g. one with ``kernel_jit_inline`` made a plain ``kernel_jit``) to compare the two in one session.
Prints the compile time (wall and CPU: on a shared machine the CPU time is the cost), then the first
step of a ``TowFish-v0`` env (the env kernel, which passes strided arrays to ``step_batch``), the
number of specializations of the physics compiled, steps/s at N = 256 (best of 5 x 200 calls) and the
load average.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--tree", type=Path, default=Path(__file__).resolve().parents[1], help="folder holding towfish_env"
    )
    args = parser.parse_args(argv)
    sys.path.insert(0, str(args.tree))
    from towfish_env.physics import dynamics
    from towfish_env.physics.parameters import ActuatorLimits, TowFishParams

    params = TowFishParams()
    p = dynamics.pack_parameters(params, ActuatorLimits())

    def run(n: int, reps: int) -> float:
        states = np.random.default_rng(0).normal(0.0, 0.05, (n, 7))
        vbar, fbar = np.full(n, 1.0), np.full(n, params.tow_force(1.0))
        deltas, cmd, u, cost, hits = np.zeros(n), np.full(n, 0.1), np.full(n, 10.0), np.zeros(n), np.zeros(n)
        start = time.perf_counter()
        for _ in range(reps):
            dynamics.step_batch(
                states, deltas, vbar, fbar, cmd, u, p, params.mass, 0.1, 5, np.ones(7), np.ones(2), cost, hits
            )
        return time.perf_counter() - start

    print(f"tree {dynamics.__file__}; load average {os.getloadavg()[0]:.2f}")
    start, cpu = time.perf_counter(), time.process_time()
    run(1, 1)
    print(
        f"first call (compile, or load from NUMBA_CACHE_DIR): {time.perf_counter() - start:.1f} s, "
        f"{time.process_time() - cpu:.1f} s CPU"
    )
    import gymnasium as gym

    import towfish_env  # noqa: F401  (registers TowFish-v0)

    start, cpu = time.perf_counter(), time.process_time()
    env = gym.make("TowFish-v0")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    print(f"then the first env step: {time.perf_counter() - start:.1f} s, {time.process_time() - cpu:.1f} s CPU")
    inner = getattr(dynamics, "_step_batch_strided", dynamics.step_batch)  # the physics (older trees: step_batch)
    print(f"physics specializations compiled: {len(inner.signatures)}")
    best = min(run(256, 200) for _ in range(5))
    print(f"N = 256: {256 * 200 / best:,.0f} steps/s; load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
