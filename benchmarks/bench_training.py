"""Training throughput (env steps/s) of PPO and SAC on this machine, and wall times of full runs.

    python benchmarks/bench_training.py throughput                  # prints the table
    python benchmarks/bench_training.py throughput --write          # -> benchmarks/results/training_throughput.md
    python benchmarks/bench_training.py throughput --configs sac_search sbx_sac_search   # SB3 vs SBX (extra sbx)
    python benchmarks/bench_training.py wall-times runs/ --write    # -> benchmarks/results/training_wall_times.md

``throughput`` times ``model.learn`` with each full config's hyperparameters (no evaluation, no
checkpoints) for a fixed number of steps after a warm-up, with 1 and 2 torch threads (``--threads``; an SBX config
once: JAX's XLA thread pool is set per process). The configs are timed in rounds (each config once
per round, ``--repeats`` rounds), so A and B see the same load; a row is the best of its rounds.
``wall-times`` collects ``summary.json`` / ``evaluations.npz`` of finished runs (``towfish train``
writes them) and, when ``towfish_env.control.lqr`` exists, the LQR's mean return on the same evaluation
episodes for a sanity check. Not a test: numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
from bench_step import load_average, publish

from towfish_agents.common.algos import OFF_POLICY, is_sbx

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


DEFAULT_CONFIGS = ["ppo_sampling", "sac_sampling", "sac_search_n4"]


def replay_ratio(cfg) -> float | None:
    """Gradient steps per env step of an off-policy config (None for PPO): gradient_steps / (train_freq · n_envs)."""
    if cfg.algo not in OFF_POLICY:
        return None
    gradient_steps = cfg.train_freq * cfg.n_envs if cfg.gradient_steps == -1 else cfg.gradient_steps
    return gradient_steps / (cfg.train_freq * cfg.n_envs)


def measure(config: Path, steps: int, threads: int, repeats: int) -> dict:
    """Steps/s of ``model.learn`` for ``steps`` steps with the config's hyperparameters (best of ``repeats``)."""
    import torch

    from towfish_agents.common.config import load_config
    from towfish_agents.training.train import algo_class, make_train_env, normalize_env, sb3_kwargs

    torch.set_num_threads(threads)
    cfg = load_config(config)
    kwargs = sb3_kwargs(cfg)
    if cfg.algo in OFF_POLICY:
        kwargs["learning_starts"] = 100  # time the gradient-step regime, not the random warm-up
    venv = normalize_env(make_train_env(cfg, seed=cfg.seed), cfg)
    model = algo_class(cfg.algo)(cfg.policy, venv, seed=cfg.seed, device="cpu", verbose=0, **kwargs)
    warmup = cfg.n_steps * cfg.n_envs if cfg.algo == "ppo" else 300  # compile (JAX), allocate, fill
    model.learn(warmup)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.learn(steps, reset_num_timesteps=False)
        rates.append(steps / (time.perf_counter() - t0))
    venv.close()
    return {
        "config": config.stem,
        "algo": cfg.algo,
        "threads": "XLA" if is_sbx(cfg.algo) else threads,
        "n_envs": cfg.n_envs,
        "replay_ratio": replay_ratio(cfg),
        "steps": steps,
        "steps_per_s": max(rates),
    }


def throughput(args: argparse.Namespace) -> None:
    from towfish_agents.common.config import load_config

    plan = []
    for name in args.configs:
        steps = 3 * 4096 if name.startswith("ppo") else 2000
        sbx = is_sbx(load_config(ROOT / "configs" / f"{name}.yaml").algo)  # a missing extra: one-line error here
        plan += [(name, steps, threads) for threads in ((1,) if sbx else args.threads)]
    rounds: dict[tuple, list[dict]] = {}
    for round_ in range(args.repeats):  # interleaved: every config once per round
        for name, steps, threads in plan:
            row = measure(ROOT / "configs" / f"{name}.yaml", steps, threads, 1)
            print(
                f"round {round_ + 1}: {row['config']:<22} threads={row['threads']}: {row['steps_per_s']:8.0f} steps/s"
            )
            rounds.setdefault((name, threads), []).append(row)
    rows = []
    for runs in rounds.values():
        best = max(runs, key=lambda r: r["steps_per_s"])
        rows.append({**best, "all_steps_per_s": [r["steps_per_s"] for r in runs]})
    command = "python benchmarks/bench_training.py throughput"
    if args.configs != DEFAULT_CONFIGS:
        command += " --configs " + " ".join(args.configs)
    if args.threads != [1, 2]:
        command += " --threads " + " ".join(map(str, args.threads))
    if args.repeats != 2:
        command += f" --repeats {args.repeats}"
    lines = [
        "# Training throughput (env steps/s)",
        "",
        f"`{command}` on {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, load average before/after {args._load0} / {load_average()} "
        "(the machine is shared: other jobs run too). `model.learn` only: no evaluation, no checkpoints; "
        f"the configs timed in {args.repeats} interleaved rounds, best of the rounds (all rounds in brackets). "
        "*replay ratio*: gradient steps per env step. SBX configs run JAX's XLA thread pool (its default).",
        "",
        "| config | algo | n_envs | replay ratio | torch threads | steps timed | steps/s (rounds) |",
        "|---|---|---|---|---|---|---|",
    ]
    ratio = lambda r: "–" if r["replay_ratio"] is None else f"{r['replay_ratio']:g}"  # noqa: E731
    lines += [
        f"| {r['config']} | {r['algo'].upper()} | {r['n_envs']} | {ratio(r)} | {r['threads']} | {r['steps']} "
        f"| {r['steps_per_s']:.0f} ({', '.join(f'{v:.0f}' for v in r['all_steps_per_s'])}) |"
        for r in rows
    ]
    text = "\n".join(lines) + "\n"
    publish(args, text, {"training_throughput.md": text, "training_throughput.json": json.dumps(rows, indent=2) + "\n"})


def _mean_return(policy, cfg, n_episodes: int) -> float:
    """Mean return of ``policy`` on the run's evaluation episodes (the EvalCallback's: same seed, same sequence)."""
    import gymnasium as gym

    import towfish_env  # noqa: F401
    from towfish_agents.evaluation.rollout import run_episodes

    env = gym.make("TowFish-v0", **cfg.env_kwargs())
    # One env, seeded once: later episodes continue its random stream, as in the EvalCallback.
    batch = run_episodes(policy, [env], [cfg.eval_seed] + [None] * (n_episodes - 1))
    env.close()
    return float(np.mean(-batch.cost))


def _lqr_return(cfg, n_episodes: int) -> float | None:
    """The default LQR (saturation-aware `lowgain`) on the same episodes, or None without towfish_env.control.lqr."""
    try:
        from towfish_env.control.lqr import LQRPolicy
    except ImportError:
        return None
    return _mean_return(LQRPolicy(actuators=cfg.env.actuators), cfg, n_episodes)


def _agent_return(run_dir: Path, cfg, n_episodes: int) -> float:
    """The run's best model on the same episodes, through ``load_trained`` (checks the saved stats)."""
    from towfish_agents.common.trained import load_trained

    return _mean_return(load_trained(run_dir, which="best"), cfg, n_episodes)


def wall_times(args: argparse.Namespace) -> None:
    from towfish_agents.common.config import load_config

    rows = []
    for run_dir in sorted(p.parent for p in Path(args.runs).glob("*/summary.json")):
        summary = json.loads((run_dir / "summary.json").read_text())
        if not summary.get("finished") or not (run_dir / "config.yaml").exists():
            continue
        cfg = load_config(run_dir / "config.yaml")
        evaluations = np.load(run_dir / "evaluations.npz")
        means = evaluations["results"].mean(axis=1)
        steps = summary["num_timesteps"]
        wall = summary["wall_time_s"]
        rows.append(
            {
                "run": run_dir.name,
                "algo": cfg.algo,
                "speed": cfg.env_kwargs().get("speed"),
                "n_timesteps": steps,
                "wall_time_min": wall / 60,
                "steps_per_s": steps / wall,
                "final_eval": float(means[-1]),
                "best_eval": float(means.max()),
                "best_at": int(evaluations["timesteps"][int(np.argmax(means))]),
                "agent_check": _agent_return(run_dir, cfg, cfg.n_eval_episodes),
                "lqr": _lqr_return(cfg, cfg.n_eval_episodes),
                "n_eval_episodes": cfg.n_eval_episodes,
            }
        )
        print(rows[-1])
    fmt = lambda v: "n/a" if v is None else f"{v:.1f}"  # noqa: E731
    lines = [
        "# Full training runs: wall time and evaluation return",
        "",
        "`towfish train configs/<name>.yaml --output runs/<name>` one run at a time on the shared 2-core "
        "machine (other engineers' jobs ran alongside), then "
        f"`python benchmarks/bench_training.py wall-times {args.runs}`.",
        "Returns are −J on the run's fixed evaluation episodes (`eval_seed`, `n_eval_episodes`; random "
        "initial pitch in ±15°, pitch kicks on): *final eval* is the last EvalCallback evaluation, *best eval* "
        "the best one (`best_model.zip`), *best model re-run* re-plays those episodes through "
        "`towfish_agents.common.trained.load_trained`, *LQR* is `towfish_env.control.lqr.LQRPolicy` "
        "(default variant, `lowgain`) "
        "on the same episodes. "
        "Higher (closer to 0) is better.",
        "",
        "| run | algo | speed (m/s) | timesteps | wall time (min) | steps/s | final eval | best eval (at step) "
        "| best model re-run | LQR |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['run']} | {r['algo'].upper()} | {r['speed']} | {r['n_timesteps']} | {r['wall_time_min']:.1f} "
            f"| {r['steps_per_s']:.0f} | {r['final_eval']:.1f} | {r['best_eval']:.1f} ({r['best_at']}) "
            f"| {r['agent_check']:.1f} | {fmt(r['lqr'])} |"
        )
    text = "\n".join(lines) + "\n"
    publish(args, text, {"training_wall_times.md": text})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("throughput", help="steps/s of PPO and SAC with the full configs' hyperparameters")
    p.add_argument("--repeats", type=int, default=2, help="interleaved rounds (each config once per round)")
    p.add_argument(
        "--configs",
        nargs="+",
        default=DEFAULT_CONFIGS,
        help="config names in configs/ (PPO configs time 3 x 4096 steps, SAC/SBX configs 2000)",
    )
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="torch threads of the SB3 configs")
    w = sub.add_parser("wall-times", help="table of finished runs (summary.json + evaluations.npz)")
    w.add_argument("runs", nargs="?", default=str(ROOT / "runs"))
    for sp in (p, w):
        sp.add_argument(
            "--write", action="store_true", help="update the committed file in benchmarks/results/ (default: print)"
        )
        sp.add_argument("--results-dir", type=Path, default=RESULTS, help="where --write puts the file")
    args = parser.parse_args()
    args._load0 = load_average()
    throughput(args) if args.what == "throughput" else wall_times(args)


if __name__ == "__main__":
    main()
