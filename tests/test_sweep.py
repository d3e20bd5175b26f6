"""Sweeps: the same results serially, on a local process pool and on a real Dask cluster (a
``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1), also when a worker is killed
mid-sweep; one-line errors for a scheduler that does not answer and a task that fails."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from towfish_agents.evaluation import sweep

DASK = Path(sys.executable).with_name("dask")


def lqr_episode(payload):
    """A short kicked LQR episode (the task of the sweeps below): its cost and state trace."""
    from towfish_env.control import optimum
    from towfish_env.control.lqr import LQRPolicy

    seed, pause = payload
    if seed < 0:
        raise ValueError(f"seed {seed} is not allowed")
    time.sleep(pause)  # long enough that a worker can be killed while tasks are in flight
    ep = optimum.Episode(speed=3.0, env_kwargs={"kick_rate": 1.0}, seed=seed, max_steps=40)
    ro = optimum.rollout(ep, LQRPolicy("both", "lowgain"))
    return ro.cost, ro.nodes


TASKS = [(f"seed{s}", (s, 0.25)) for s in range(30000, 30008)]


def same(a, b) -> bool:
    return len(a) == len(b) and all(x[0] == y[0] and np.array_equal(x[1], y[1]) for x, y in zip(a, b, strict=True))


@pytest.fixture(scope="module")
def serial():
    return sweep.run_tasks(lqr_episode, TASKS, workers=1)


def test_process_pool_equals_serial_and_streams_each_result_once(serial):
    seen = []
    out = sweep.run_tasks(lqr_episode, TASKS, workers=2, on_result=lambda k, v: seen.append(k))
    assert same(out, serial)
    assert sorted(seen) == sorted(k for k, _ in TASKS)


def test_failing_task_is_one_line_and_the_others_are_delivered():
    seen = []
    tasks = [("good", (30000, 0.0)), ("bad", (-1, 0.0)), ("good2", (30001, 0.0))]
    for workers in (1, 2):
        seen.clear()
        with pytest.raises(sweep.SweepError, match=r"task bad failed: ValueError: seed -1 is not allowed") as err:
            sweep.run_tasks(lqr_episode, tasks, workers=workers, on_result=lambda k, v: seen.append(k))
        assert "\n" not in str(err.value)
        assert "good" in seen or workers == 1  # serial stops at the failure; the pool finishes the rest
    assert sorted(seen) == ["good", "good2"]


def test_bad_workers_argument():
    with pytest.raises(ValueError, match="--workers must be an integer >= 1"):
        sweep.check_workers(0, None)
    with pytest.raises(ValueError, match="exclusive"):
        sweep.check_workers(2, "tcp://127.0.0.1:8786")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_scheduler_that_does_not_answer_is_one_line(monkeypatch):
    monkeypatch.setattr(sweep, "SCHEDULER_TIMEOUT_S", 2.0)
    addr = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.monotonic()
    with pytest.raises(sweep.SweepError, match=f"--scheduler {addr}: no Dask scheduler answered") as err:
        sweep.run_tasks(lqr_episode, TASKS[:1], scheduler=addr)
    assert "\n" not in str(err.value) and time.monotonic() - t0 < 30


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two single-threaded workers (no nanny: a killed worker stays dead)."""
    if not DASK.exists():
        pytest.fail(f"no dask CLI at {DASK}: install distributed")  # a failure, not a skip
    file = tmp_path / "scheduler.json"
    # the workers import the task function from this file, as they import towfish's from the package
    path = os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")])
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": path}
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(file)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)]  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while not file.exists():
            if time.monotonic() > deadline or procs[0].poll() is not None:
                pytest.fail("the dask scheduler did not start")
            time.sleep(0.2)
        import json

        for _ in range(50):  # the file may be seen before its content is complete
            try:
                addr = json.loads(file.read_text())["address"]
                break
            except (json.JSONDecodeError, KeyError):
                time.sleep(0.1)
        for name in ("w0", "w1"):
            procs.append(subprocess.Popen([str(DASK), "worker", addr, "--nthreads", "1", "--no-nanny",
                                           "--no-dashboard", "--name", name],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env))  # fmt: skip
        from distributed import Client

        with Client(addr, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield addr, procs
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


def test_dask_cluster_equals_serial_and_survives_a_killed_worker(cluster, serial, tmp_path):
    addr, procs = cluster
    assert same(sweep.run_tasks(lqr_episode, TASKS, scheduler=addr), serial)
    # the expert episodes of imitation learning and `towfish dataset` run on the same cluster
    from towfish_agents.evaluation.scenarios import load_suite
    from towfish_agents.training import experts

    (sc,) = load_suite().scenarios(3.0, episodes=1, only=["kicks"])
    jobs = [(sc, 11), (sc, 12)]
    here = experts.expert_episodes("lqr:both", jobs, max_steps=30)
    there = experts.expert_episodes("lqr:both", jobs, cache_dir=tmp_path, max_steps=30, scheduler=addr)
    for a, b in zip(here, there, strict=True):
        assert a.seed == b.seed and a.actions.shape == (30, 2)
        np.testing.assert_array_equal(a.actions, b.actions)
        np.testing.assert_array_equal(a.observations, b.observations)
    assert len(list(tmp_path.glob("episode-*.npz"))) == 2
    seen = []

    def on_result(key, value):
        seen.append(key)
        if len(seen) == 2:  # mid-sweep: kill worker w0 (tasks in flight on it are rerun on w1)
            os.kill(procs[1].pid, signal.SIGKILL)

    out = sweep.run_tasks(lqr_episode, TASKS, scheduler=addr, on_result=on_result)
    assert procs[1].poll() is not None  # it is dead
    assert same(out, serial)  # nothing lost, nothing different
    assert sorted(seen) == sorted(k for k, _ in TASKS)  # each delivered exactly once


def canon(episodes: dict) -> str:
    """Episodes as exact text (NaN equal to NaN, numpy scalars as Python ones)."""
    import json

    return json.dumps({repr(k): v for k, v in episodes.items()}, default=lambda o: o.item())


def test_evaluate_same_with_workers_and_resumes_from_its_stream(tmp_path, monkeypatch):
    from towfish_agents.evaluation import runner as evaluation

    kw = {"episodes": 2, "scenarios": ["pitch15", "kicks"], "progress": False}
    serial = evaluation.evaluate(["lqr", "passive"], [3.0], **kw)
    stream = tmp_path / evaluation.STREAM_DIR
    pooled = evaluation.evaluate(["lqr", "passive"], [3.0], workers=2, stream=stream, **kw)
    assert canon(pooled.episodes) == canon(serial.episodes)  # bit for bit, in the same order
    assert list(pooled.episodes) == list(serial.episodes)
    files = sorted(stream.glob("*.json"))
    assert len(files) == 4  # one per (scenario, policy), written as each finished
    files[0].unlink()  # an interrupted run: one result missing
    ran = []
    real = evaluation.run_scenario

    def counting(entry, sc):
        ran.append((sc.id, entry.label))
        return real(entry, sc)

    monkeypatch.setattr(evaluation, "run_scenario", counting)
    resumed = evaluation.evaluate(["lqr", "passive"], [3.0], stream=stream, **kw)
    assert len(ran) == 1  # only the missing one ran again
    assert canon(resumed.episodes) == canon(serial.episodes)


SLEEPER = """
import os, sys, time
from pathlib import Path

def sleep_task(folder):
    Path(folder, f"{os.getpid()}.pid").write_text("")
    time.sleep(120)
    return 0
"""

RUN_SLEEPERS = """
import sys
sys.path.insert(0, {folder!r})
import sleeper
from towfish_agents.evaluation import sweep

if __name__ == "__main__":
    sweep.run_tasks(sleeper.sleep_task, [(i, {folder!r}) for i in range(4)], workers=2)
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as fh:  # a zombie has exited already
        return fh.read().split(") ")[-1][0] != "Z"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_the_local_workers_with_the_sweep(tmp_path, signum):
    """SIGTERM (default action: die at once) or Ctrl-C during a local sweep stops its worker processes
    too, instead of leaving them running their tasks as orphans."""
    (tmp_path / "sleeper.py").write_text(SLEEPER)
    script = tmp_path / "run.py"
    script.write_text(RUN_SLEEPERS.format(folder=str(tmp_path)))
    log = tmp_path / "stderr.txt"  # a file, not a pipe: orphaned workers would hold a pipe open for minutes
    with log.open("w") as err:
        proc = subprocess.Popen([sys.executable, str(script)], stderr=err)
    try:
        deadline = time.monotonic() + 60.0
        while len(list(tmp_path.glob("*.pid"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        pids = [int(p.stem) for p in tmp_path.glob("*.pid")]
        assert len(pids) == 2, "the two workers did not start their tasks"
        proc.send_signal(signum)
        code = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    time.sleep(0.5)
    alive = [p for p in pids if _alive(p)]
    for pid in alive:  # a regression must not leave them running after the test
        os.kill(pid, signal.SIGKILL)
    expected = 143 if signum == signal.SIGTERM else -signal.SIGINT  # Python re-raises an unhandled Ctrl-C
    assert code == expected, log.read_text()[-2000:]
    assert alive == []
