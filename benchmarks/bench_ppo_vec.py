"""PPO training throughput: N single envs (DummyVecEnv) vs the batched env, at the same n_envs.

    python benchmarks/bench_ppo_vec.py           # prints the table
    python benchmarks/bench_ppo_vec.py --write   # also updates benchmarks/results/ppo_vec.{md,csv}
    python benchmarks/bench_ppo_vec.py --env TowFish3D-v0 --n-envs 4   # the 6-DOF env (TowFish3DSB3VecEnv); prints

Both sides are built as ``towfish train`` builds them: ``make_vec_env`` (a ``Monitor`` per
``gym.make`` env, ``DummyVecEnv``) against :class:`towfish_agents.common.vec_env.TowFishSB3VecEnv` with
``monitor=True``. PPO uses SB3's defaults with ``n_steps = 2048 / n_envs`` (one 2048-step rollout
per update, 10 epochs of minibatch 64), one torch thread, CPU. The time spent inside the env's
``step_wait`` is measured separately to show how much of training the env costs.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

import towfish_env  # noqa: F401  (registers TowFish-v0)

RESULTS = Path(__file__).resolve().parent / "results"


class EnvTimer(VecEnvWrapper):
    """Accumulates the wall time spent stepping the wrapped VecEnv."""

    def __init__(self, venv) -> None:
        super().__init__(venv)
        self.seconds = 0.0
        self.steps = 0

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        start = time.perf_counter()
        out = self.venv.step_wait()
        self.seconds += time.perf_counter() - start
        self.steps += self.num_envs
        return out


def make_env(kind: str, n_envs: int, seed: int, env_id: str = "TowFish-v0"):
    if kind == "DummyVecEnv of gym.make":
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.vec_env import DummyVecEnv

        return make_vec_env(env_id, n_envs=n_envs, seed=seed, vec_env_cls=DummyVecEnv)
    from towfish_agents.common.vec_env import TowFish3DSB3VecEnv, TowFishSB3VecEnv

    venv = (TowFish3DSB3VecEnv if env_id == "TowFish3D-v0" else TowFishSB3VecEnv)(n_envs, monitor=True)
    venv.seed(seed)
    return venv


def run(kind: str, n_envs: int, timesteps: int, env_id: str = "TowFish-v0") -> dict:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = EnvTimer(make_env(kind, n_envs, seed=0, env_id=env_id))
    model = PPO("MlpPolicy", env, n_steps=2048 // n_envs, seed=0, device="cpu")
    start = time.perf_counter()
    model.learn(total_timesteps=timesteps)
    wall = time.perf_counter() - start
    env.close()
    return {
        "steps_per_s": model.num_timesteps / wall,
        "env_steps_per_s": env.steps / env.seconds,
        "env_share": env.seconds / wall,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-envs", type=int, nargs="+", default=[4, 16, 64])
    parser.add_argument("--timesteps", type=int, default=8192, help="PPO steps per run (4 updates)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument(
        "--write", action="store_true", help="update the committed files in benchmarks/results/ (default: only print)"
    )
    parser.add_argument("--results-dir", type=Path, default=RESULTS, help="where --write puts the files")
    parser.add_argument("--env", choices=("TowFish-v0", "TowFish3D-v0"), default="TowFish-v0")
    args = parser.parse_args()
    if args.write and args.env != "TowFish-v0":
        parser.error("--write updates the TowFish-v0 table; the TowFish3D-v0 comparison only prints")
    from bench_step import load_average, machine, publish

    load_start = load_average()

    kinds = [
        "DummyVecEnv of gym.make",
        "TowFish3DSB3VecEnv (batched)" if args.env == "TowFish3D-v0" else "TowFishSB3VecEnv (batched)",
    ]
    for kind in kinds:  # load the compiled kernels (numba cache) outside the timings
        warm = make_env(kind, 2, seed=0, env_id=args.env)
        warm.reset()
        warm.step(np.zeros((2, warm.action_space.shape[0]), dtype=np.float32))
        warm.close()
    rows = []
    for n in args.n_envs:
        results = {k: [] for k in kinds}
        for _ in range(args.repeats):
            for kind in kinds:  # interleaved, so both see the same load
                results[kind].append(run(kind, n, args.timesteps, args.env))
        for kind in kinds:
            best = max(results[kind], key=lambda r: r["steps_per_s"])
            rows.append({"n_envs": n, "env": kind, **best, "all": [r["steps_per_s"] for r in results[kind]]})
            print(
                f"n_envs={n:3d} {kind:28s} PPO {best['steps_per_s']:7,.0f} steps/s "
                f"(env {best['env_share']:.0%} of the time, {best['env_steps_per_s']:,.0f} env steps/s)"
            )

    def get(kind: str, n: int) -> dict:
        return next(r for r in rows if r["env"] == kind and r["n_envs"] == n)

    lines = [
        "# PPO training steps per second",
        "",
        f"Machine: {machine()}; load average (1/5/15 min) {load_start} at the start, {load_average()} at the end.  ",
        f"Command: `python benchmarks/bench_ppo_vec.py --timesteps {args.timesteps} --write` (SB3 PPO defaults, "
        f"n_steps = 2048 / n_envs, 1 torch thread; best of {args.repeats} interleaved runs).",
        "",
        "| n_envs | PPO steps/s, DummyVecEnv | PPO steps/s, batched | speed-up | env share of training time "
        "(Dummy → batched) |",
        "|---:|---:|---:|---:|---|",
    ]
    for n in args.n_envs:
        d, b = get(kinds[0], n), get(kinds[1], n)
        lines.append(
            f"| {n} | {d['steps_per_s']:,.0f} | {b['steps_per_s']:,.0f} | {b['steps_per_s'] / d['steps_per_s']:.2f}× "
            f"| {d['env_share']:.0%} → {b['env_share']:.0%} |"
        )
    lines.append("")
    text = "\n".join(lines)
    table = [["n_envs", "env", "ppo_steps_per_s", "env_share", "env_steps_per_s", "all_runs"]]
    table += [
        [r["n_envs"], r["env"], f"{r['steps_per_s']:.0f}", f"{r['env_share']:.3f}",
         f"{r['env_steps_per_s']:.0f}", " ".join(f"{x:.0f}" for x in r["all"])]
        for r in rows
    ]  # fmt: skip
    publish(args, text, {"ppo_vec.md": text, "ppo_vec.csv": table})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
