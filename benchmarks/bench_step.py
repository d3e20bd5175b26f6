"""µs per env step: TowFish-v0 vs gymnasium's Pendulum-v1 in the same run, plus the raw kernels.

    python benchmarks/bench_step.py                    # prints the table
    python benchmarks/bench_step.py --write            # also updates benchmarks/results/step.md and step.json
    python benchmarks/bench_step.py --write --profile  # and a pyinstrument profile of TowFish-v0 steps

Both envs are made with ``gym.make`` (so both carry the same wrappers: PassiveEnvChecker,
OrderEnforcing, TimeLimit), stepped with the same pre-drawn random actions in [-1, 1] and reset
when an episode ends (resets included, as in training). The two are timed in alternation,
``--repeats`` times, so both see the same machine load; the table reports the median.
JIT warm-up is measured in fresh subprocesses with an empty and then a filled numba cache.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import towfish_env  # noqa: F401  (registers TowFish-v0)
from towfish_env.envs import env_kernel
from towfish_env.physics import dynamics

RESULTS = Path(__file__).resolve().parent / "results"


def machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    import numba

    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}, "
        f"numba {numba.__version__}, gymnasium {gym.__version__}"
    )


def load_average() -> str:
    """The 1/5/15-minute load averages, e.g. "3.10 / 2.95 / 2.40" ("n/a" where the OS has none)."""
    try:
        return " / ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def publish(args: argparse.Namespace, text: str, files: dict[str, str | list[list]]) -> bool:
    """Print ``text``; with ``args.write`` also write ``files`` (name -> text, or CSV rows) into ``args.results_dir``.

    The one place the benchmarks decide to write: the committed benchmarks/results/ change only
    with ``--write``. Returns whether it wrote.
    """
    print(text)
    if not args.write:
        print("(not written; --write updates benchmarks/results/)")
        return False
    args.results_dir.mkdir(parents=True, exist_ok=True)
    for name, content in files.items():
        if isinstance(content, str):
            (args.results_dir / name).write_text(content)
        else:
            with open(args.results_dir / name, "w", newline="") as f:
                csv.writer(f).writerows(content)
    print(f"wrote {', '.join(files)} in {args.results_dir}")
    return True


def time_env(env: gym.Env, actions: np.ndarray) -> float:
    """µs per step over ``actions``, resetting at episode ends."""
    step, reset = env.step, env.reset
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = step(a)
        if terminated or truncated:
            reset()
    return (time.perf_counter() - start) / len(actions) * 1e6


def time_call(fn, n: int) -> float:
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - start) / n * 1e6


def raw_physics_arguments(env) -> tuple:
    """``dynamics.step_batch``'s arguments for one row in the live TowFish-v0 ``env``'s state, as
    writable arrays: the env keeps its Q/R weights read-only, and a read-only array is a separate
    numba type that would compile the whole physics a second time (~20 s cold) for this benchmark
    instead of using the build every other Python caller shares."""
    return (
        env.state[None, :].copy(), np.zeros(1), np.array([env.speed]), np.array([env.params.tow_force(env.speed)]),
        np.zeros(1), np.zeros(1), dynamics.pack_parameters(env.params, env.limits), env.params.mass, env.dt,
        env.n_substeps, np.array(env.q_diag), np.array(env.r_diag), np.zeros(1), np.zeros(1),
    )  # fmt: skip


WARMUP_SCRIPT = r"""
import json, time
t0 = time.perf_counter()
import gymnasium as gym
import numpy as np
import towfish_env
t1 = time.perf_counter()
env = gym.make("TowFish-v0")
env.reset(seed=0)
t2 = time.perf_counter()
env.step(np.zeros(2, dtype=np.float32))
t3 = time.perf_counter()
env.step(np.zeros(2))
t4 = time.perf_counter()
venv = gym.make_vec("TowFish-v0", num_envs=4, vectorization_mode="vector_entry_point")
venv.reset(seed=0)
venv.step(np.zeros((4, 2), dtype=np.float32))
t5 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "make_reset_s": t2 - t1, "first_step_f32_s": t3 - t2,
                  "first_step_f64_s": t4 - t3, "vector_first_step_s": t5 - t4}))
"""


def warmup_times() -> dict[str, dict[str, float]]:
    """JIT cost in fresh interpreters: empty numba cache (compile) then filled cache (load)."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("cold cache (compile)", "warm cache (load)"):
            proc = subprocess.run(
                [sys.executable, "-c", WARMUP_SCRIPT], env=env, capture_output=True, text=True, check=True
            )
            out[label] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="steps per timing")
    parser.add_argument("--repeats", type=int, default=5, help="alternating timings per env")
    parser.add_argument("--profile", action="store_true", help="write a pyinstrument profile of TowFish-v0")
    parser.add_argument("--no-warmup", action="store_true", help="skip the JIT warm-up subprocesses")
    parser.add_argument(
        "--write", action="store_true", help="update the committed files in benchmarks/results/ (default: only print)"
    )
    parser.add_argument("--results-dir", type=Path, default=RESULTS, help="where --write puts the files")
    args = parser.parse_args()
    load_start = load_average()

    towfish = gym.make("TowFish-v0")
    pendulum = gym.make("Pendulum-v1")
    rng = np.random.default_rng(0)
    acts_t = rng.uniform(-1, 1, size=(args.steps, 2)).astype(np.float32)
    acts_p = (2.0 * rng.uniform(-1, 1, size=(args.steps, 1))).astype(np.float32)
    towfish.reset(seed=0)
    pendulum.reset(seed=0)
    time_env(towfish, acts_t[:1000])  # warm up (JIT load, caches)
    time_env(pendulum, acts_p[:1000])

    raw = {"TowFish-v0 (gym.make)": [], "Pendulum-v1 (gym.make)": [], "TowFish-v0 (unwrapped)": []}
    raw["Pendulum-v1 (unwrapped)"] = []
    for _ in range(args.repeats):
        raw["TowFish-v0 (gym.make)"].append(time_env(towfish, acts_t))
        raw["Pendulum-v1 (gym.make)"].append(time_env(pendulum, acts_p))
        raw["TowFish-v0 (unwrapped)"].append(time_env(towfish.unwrapped, acts_t))
        raw["Pendulum-v1 (unwrapped)"].append(time_env(pendulum.unwrapped, acts_p))

    # The compiled pieces alone, on the state of a live env, through public API only: the env's
    # kernel constants, its parameters, and a work row of our own reset like the env's.
    env = towfish.unwrapped
    env.reset(seed=1)
    cfg = env.kernel_config
    w = np.zeros((1, env_kernel.N_COLS))
    o = np.zeros((1, env_kernel.N_OBS), dtype=np.float32)
    vbar, fbar = np.array([env.speed]), np.array([env.params.tow_force(env.speed)])
    env_kernel.reset_rows(w, o, cfg, np.zeros(1, dtype=np.int64), vbar, fbar, env.state[None, :])
    a = np.zeros(2, dtype=np.float32)
    state, delta, vbar, fbar, cmd, force, packed, mass, dt, n_substeps, q_diag, r_diag, cost, hits = (
        raw_physics_arguments(env)
    )

    def physics():
        dynamics.step_batch(
            state, delta, vbar, fbar, cmd, force, packed, mass, dt, n_substeps, q_diag, r_diag, cost, hits
        )  # fmt: skip

    def kernel():
        env_kernel.step_single(w, o, a, cfg)

    physics(), kernel()  # load the compiled specializations before timing
    n_raw = args.steps * 2
    raw["raw physics: dynamics.step_batch, N=1"] = [time_call(physics, n_raw) for _ in range(args.repeats)]
    raw["env kernel: env_kernel.step_single"] = [time_call(kernel, n_raw) for _ in range(args.repeats)]

    med = {k: statistics.median(v) for k, v in raw.items()}
    ratio = med["TowFish-v0 (gym.make)"] / med["Pendulum-v1 (gym.make)"]
    warm = {} if args.no_warmup else warmup_times()

    lines = [
        "# µs per env step",
        "",
        f"Machine: {machine()}; load average (1/5/15 min) {load_start} at the start, {load_average()} at the end.  ",
        f"Command: `python benchmarks/bench_step.py --steps {args.steps} --repeats {args.repeats} --write`; "
        f"median of {args.repeats} alternating timings of {args.steps} steps (random actions, resets included).",
        "",
        "| what | µs/step (median) | all timings |",
        "|---|---:|---|",
    ]
    for k, v in raw.items():
        lines.append(f"| {k} | {med[k]:.2f} | {', '.join(f'{x:.2f}' for x in v)} |")
    lines += ["", f"**TowFish-v0 / Pendulum-v1 (both via gym.make): {ratio:.2f}×** (goal ≤ 1.5×).", ""]
    if warm:
        lines += [
            "JIT warm-up in a fresh interpreter (seconds; `NUMBA_CACHE_DIR` empty, then filled):",
            "",
            "| cache | import towfish_env | make + reset | first step (float32) | first step (float64) "
            "| first batched step |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for label, t in warm.items():
            lines.append(
                f"| {label} | {t['import_s']:.2f} | {t['make_reset_s']:.2f} | {t['first_step_f32_s']:.2f} "
                f"| {t['first_step_f64_s']:.2f} | {t['vector_first_step_s']:.2f} |"
            )
        lines.append("")
    record = json.dumps({"machine": machine(), "timings_us": raw, "warmup_s": warm}, indent=1)
    publish(args, "\n".join(lines), {"step.md": "\n".join(lines), "step.json": record})

    if args.profile:
        from pyinstrument import Profiler

        profiler = Profiler(interval=1e-4)
        with profiler:
            time_env(towfish, np.tile(acts_t, (5, 1)))
        if args.write:
            (args.results_dir / "step_profile.txt").write_text(profiler.output_text(unicode=True, show_all=False))
            print(f"profile: {args.results_dir / 'step_profile.txt'}")
        else:
            print(profiler.output_text(unicode=True, show_all=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
