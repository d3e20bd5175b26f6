"""µs per env step: TowFishWaves-v2 (batched N = 256 and single) against TowFish-v0 batched N = 256.

    nice python benchmarks/bench_tow_v2.py

Random actions in [-1, 1], sea state 5, 0.5 and 3 m/s; every env through
``gym.make_vec(..., vectorization_mode="vector_entry_point")`` (the single env through ``gym.make``).
The default integrator (``"implicit"``, 5 sub-steps) and the explicit reference (``"rk4"``, 100
sub-steps for the default rig) of the chain, and the single env with ``cable="moordyn"`` (MoorDyn
carrying the lines). Interleaved:
each round times every configuration once; best of ``--repeats`` rounds. ``--match TEXT`` times only
the configurations whose name holds TEXT (the ratio column is then to the first of them):

    nice python benchmarks/bench_tow_v2.py --match "single env" --repeats 5

Prints a Markdown table with the load average at the start and the end.
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np

import towfish_env  # noqa: F401

N = 256


def time_vec(env_id: str, seconds: float, n: int = N, **kw) -> float:
    env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (64, n, 2)).astype(np.float32)
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds or steps < 3:
        env.step(acts[steps % 64])
        steps += 1
    return (time.perf_counter() - t0) / (steps * n) * 1e6


def time_single(seconds: float, **kw) -> float:
    env = gym.make("TowFishWaves-v2", **kw)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds or steps < 3:
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        if term or trunc:
            env.reset()
        steps += 1
    us = (time.perf_counter() - t0) / steps * 1e6
    env.close()
    return us


CASES = {
    "TowFish-v0, batched N = 256": lambda s: time_vec("TowFish-v0", s),
    "TowFishWaves-v2 SS5 0.5 m/s, batched N = 256, implicit (5 sub-steps)": lambda s: time_vec(
        "TowFishWaves-v2", s, sea_state=5, speed=0.5
    ),
    "TowFishWaves-v2 SS5 3 m/s, batched N = 256, implicit (5 sub-steps)": lambda s: time_vec(
        "TowFishWaves-v2", s, sea_state=5, speed=3.0
    ),
    "TowFishWaves-v2 SS5 3 m/s, batched N = 256, implicit (4 sub-steps, the fewest stable)": lambda s: time_vec(
        "TowFishWaves-v2", s, sea_state=5, speed=3.0, n_substeps=4
    ),
    "TowFishWaves-v2 SS5 3 m/s, single env, implicit (5 sub-steps)": lambda s: time_single(s, sea_state=5, speed=3.0),
    "TowFishWaves-v2 SS5 3 m/s, single env, cable='moordyn' (10 coupling steps)": lambda s: time_single(
        s, sea_state=5, speed=3.0, cable="moordyn"
    ),
    "TowFishWaves-v2 SS5 3 m/s, batched N = 256, rk4 (100 sub-steps)": lambda s: time_vec(
        "TowFishWaves-v2", s, sea_state=5, speed=3.0, integrator="rk4"
    ),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--match", default="", help="time only the configurations whose name holds this text")
    args = ap.parse_args()
    cases = {name: run for name, run in CASES.items() if args.match in name}
    if not cases:
        raise SystemExit(f"--match={args.match!r} selects no configuration of {list(CASES)}")
    for run in cases.values():  # compile (or load from the cache) before timing
        run(0.05)
    load = os.getloadavg()
    best = dict.fromkeys(cases, np.inf)
    for _ in range(args.repeats):
        for name, run in cases.items():
            best[name] = min(best[name], run(args.seconds))
    end = os.getloadavg()
    print(f"load average at the start: {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}, at the end: "
          f"{end[0]:.1f} {end[1]:.1f} {end[2]:.1f} ({os.cpu_count()} cores)\n")  # fmt: skip
    first = next(iter(best))
    print(f"| config | µs per env step | / {first} |")
    print("|---|---:|---:|")
    for name, us in best.items():
        print(f"| {name} | {us:.1f} | {us / best[first]:.1f}× |")


if __name__ == "__main__":
    main()
