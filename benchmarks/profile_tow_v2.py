"""CPU time (``time.process_time``: the load's waiting not counted) of TowFishWaves-v2's pieces, one row
in a loop, hot cache: the 5- and 4-sub-step period, one sub-step, the fish's four RK4 stages.

    nice python benchmarks/profile_tow_v2.py [rounds]

Sea state 5 at 3 m/s, the default rig, the state after 300 zero-action steps of seed 0; min and median
over the rounds (default 5). The breakdown behind docs/waves.md's Throughput section; the ratio to
TowFish-v0 is benchmarks/bench_tow_v2.py's.
"""

from __future__ import annotations

import os
import sys
import time

import gymnasium as gym
import numpy as np
from numba import njit

import towfish_env  # noqa: F401
from towfish_env.envs.env_kernel import C_VBAR
from towfish_env.envs.waves_kernel import period_config
from towfish_env.sea.tow import implicit, system


@njit
def bench_period(work, tow, cfg, reps, nsub, row):
    p, q, r, dt, _, _ = period_config(cfg)
    x = work[0, 0:7].copy()
    _, _, _, a = system._views(tow)
    y0 = tow[a:].copy()
    x0 = x.copy()
    for _ in range(reps):
        tow[a:] = y0
        x[:] = x0
        system.period_tow(x, row, tow, 0.0, 0.0, work[0, C_VBAR], 0.0, p, dt, nsub, 1.0, q, r)
    return x[0]


@njit
def bench_split(work, row, tow, cfg, reps):
    p = period_config(cfg)[0]
    n, seg, node, a = system._views(tow)
    m = 8 + 4 * (n - 1)
    y = np.empty(m)
    system._pack(work[0, 0:7], row, tow, a, y)
    wi = np.empty((n + 1, implicit.I_COLS))
    k = np.empty((8, max(m, implicit.E_WIDTH)))
    y0 = y.copy()
    for _ in range(reps):
        y[:] = y0
        system._split_step(y, 0.0, 0.02, work[0, C_VBAR], 0.0, 0.0, 0.0, 0.0, p, row, tow, n, seg, node, wi, k)
    return y[10]


@njit
def bench_fish(work, row, tow, cfg, reps):
    p = period_config(cfg)[0]
    n, seg, node, a = system._views(tow)
    m = 8 + 4 * (n - 1)
    y = np.empty(m)
    system._pack(work[0, 0:7], row, tow, a, y)
    k = np.empty((8, m))
    q = y[8 + 4 * (n - 2) : 8 + 4 * (n - 1)].copy()
    acc = 0.0
    for _ in range(reps):
        for stage in range(4):
            system._fish_rhs(y, 0.01 * stage, work[0, C_VBAR], 0.0, 0.0, p, seg, node, n, q, k[stage])
        acc += k[0][1] + k[3][2]
    return acc


def cpu_us(fn, reps: int, *args) -> float:
    t0 = time.process_time()
    fn(*args)
    return (time.process_time() - t0) / reps * 1e6


def main() -> None:
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    env = gym.make("TowFishWaves-v2", sea_state=5, speed=3.0).unwrapped
    env.reset(seed=0)
    for _ in range(300):
        env.step(np.zeros(2, np.float32))
    row, base, w, cfg = env._waves[0], env._base, env._work, env._cfg
    tow = row[base:]
    reps = 20000
    scratch = row.copy()
    bench_period(w, scratch[base:], cfg, 5, 5, scratch)
    bench_split(w, row, tow, cfg, 5)
    bench_fish(w, row, tow, cfg, 5)
    res: dict[str, list[float]] = {"period, 5 sub-steps": [], "period, 4 sub-steps": [], "one sub-step": [],
                                   "fish's 4 RK4 stages": []}  # fmt: skip
    for _ in range(rounds):
        for nsub, key in ((5, "period, 5 sub-steps"), (4, "period, 4 sub-steps")):
            scratch = row.copy()
            res[key].append(cpu_us(bench_period, reps // 5, w, scratch[base:], cfg, reps // 5, nsub, scratch))
        res["one sub-step"].append(cpu_us(bench_split, reps, w, row, tow, cfg, reps))
        res["fish's 4 RK4 stages"].append(cpu_us(bench_fish, reps, w, row, tow, cfg, reps))
    print(f"load average {' / '.join(f'{v:.1f}' for v in os.getloadavg())}\n")
    print("| piece | CPU µs, min | median |\n|---|---:|---:|")
    for key, v in res.items():
        print(f"| {key} | {min(v):.2f} | {np.median(v):.2f} |")


if __name__ == "__main__":
    main()
