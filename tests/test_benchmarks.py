"""The benchmark scripts print by default and write benchmarks/results/ only with --write."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

# Small settings: the point is which files are written, not the numbers.
CASES = {
    "bench_step": (["--steps", "200", "--repeats", "1", "--no-warmup"], {"step.md", "step.json"}),
    "bench_vector": (
        ["--sizes", "2", "--seconds", "0.01", "--repeats", "1", "--configs", "batched"],
        {"vector.md", "vector.csv", "vector.png"},
    ),
    "bench_training": (["wall-times", "{empty}"], {"training_wall_times.md"}),
    "bench_inference": (["--policy", "pretrained:ppo_multispeed", "--steps", "3", "--repeats", "1"], {"inference.md"}),
    "bench_waves": (["--sizes", "2", "--seconds", "0.01", "--repeats", "1"], {"waves.md", "waves.csv"}),
}


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


def _run(script: str, args: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / f"{script}.py"), *args],
        capture_output=True, text=True, timeout=900, env=env, cwd=ROOT,  # a cold numba cache compiles for minutes
    )  # fmt: skip


SLOW = {"bench_inference"}  # builds and solves the MPC: minutes on the loaded machine


@pytest.mark.parametrize("script", [pytest.param(s, marks=pytest.mark.slow) if s in SLOW else s for s in sorted(CASES)])
def test_benchmark_writes_results_only_with_the_flag(script, tmp_path):
    args, files = CASES[script]
    empty = tmp_path / "no_runs"
    empty.mkdir()
    args = [a.replace("{empty}", str(empty)) for a in args]
    committed = _digest(RESULTS)
    out = tmp_path / "results"
    proc = _run(script, [*args, "--results-dir", str(out)])
    assert proc.returncode == 0, proc.stderr
    assert "not written" in proc.stdout and not out.exists()
    assert _digest(RESULTS) == committed
    proc = _run(script, [*args, "--write", "--results-dir", str(out)])
    assert proc.returncode == 0, proc.stderr
    assert {p.name for p in out.iterdir()} == files
    assert _digest(RESULTS) == committed


def _bench_ab():
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_ab", ROOT / "benchmarks" / "bench_ab.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bench_step_times_the_physics_on_writable_arrays():
    """A read-only array is a separate numba type: passing the env's read-only Q/R weights made the
    benchmark compile the whole physics a second time (~20 s of its cold-cache test run)."""
    import gymnasium as gym
    import numpy as np

    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import bench_step
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    env = gym.make("TowFish-v0").unwrapped
    env.reset(seed=1)
    assert not env.q_diag.flags.writeable  # the env's weights are frozen (the case the benchmark must copy)
    arrays = [a for a in bench_step.raw_physics_arguments(env) if isinstance(a, np.ndarray)]
    assert len(arrays) == 11 and all(a.flags.writeable for a in arrays)
    assert not any(np.shares_memory(a, env.state) for a in arrays)  # timing never moves the env


def test_bench_ab_refuses_to_write_above_one_load_per_core(monkeypatch, tmp_path, capsys):
    bench_ab = _bench_ab()
    cores = os.cpu_count() or 1
    assert bench_ab.write_refusal(cores + 0.5) is not None
    assert bench_ab.write_refusal(float("nan")) is not None
    assert bench_ab.write_refusal(cores - 0.5) is None
    monkeypatch.setattr(os, "getloadavg", lambda: (cores + 1.0, 0.0, 0.0))
    out = tmp_path / "results"
    monkeypatch.setattr(sys, "argv", ["bench_ab.py", "--write", "--results-dir", str(out)])
    assert bench_ab.main() == 2
    assert "--write refused" in capsys.readouterr().out
    assert not out.exists()


def test_bench_ab_takes_a_source_directory_as_it_is():
    bench_ab = _bench_ab()
    root, label = bench_ab.resolve_tree(str(ROOT))
    assert root == ROOT and label.startswith("working tree")
