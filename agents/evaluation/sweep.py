"""Map independent tasks (episodes, J* solves) over local processes or a Dask cluster.

:func:`run_tasks` runs ``fn(payload)`` for every ``(key, payload)``:

* ``workers=1`` (and no scheduler): in this process, one after the other (what a serial run is);
* ``workers=N``: a local :class:`concurrent.futures.ProcessPoolExecutor` of N spawned processes;
* ``scheduler="tcp://host:8786"``: the workers of a running Dask distributed scheduler
  (``dask scheduler`` + ``dask worker``, or a SLURM cluster through dask-jobqueue; see
  docs/performance.md). They must import this package and see the files the payloads name.

Deterministic: a task's result depends only on its payload (``fn`` must be a module-level
function building everything it needs from the payload), and :func:`run_tasks` returns the
results in the order of ``tasks`` whatever the number of workers or the order they finish in.
Results are handed to ``on_result(key, result)`` in this process as each task finishes (the
caller's cache write: one writer, so nothing is written twice or torn), so an interrupted sweep
keeps every finished task. A Dask worker that dies mid-task has its task rerun on another worker
by the scheduler (the result is delivered once). A task that raises, a pool worker that dies, or a
scheduler that does not answer is a one-line :class:`SweepError`; the finished results have been
delivered before it is raised.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import uuid
from collections.abc import Callable, Hashable, Sequence
from typing import Any

SCHEDULER_TIMEOUT_S = 10.0
"""Seconds to wait for a scheduler to answer before the sweep is refused."""


class SweepError(RuntimeError):
    """A sweep that could not finish: the message is one line naming the task or the scheduler."""


def check_workers(workers: int | None, scheduler: str | None, flag: str = "--workers") -> int:
    """The number of local workers (ValueError, one line, unless a positive int); 1 if None."""
    if workers is None:
        return 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"{flag} must be an integer >= 1, got {workers!r}")
    if scheduler is not None and workers != 1:
        raise ValueError(f"{flag} {workers} and --scheduler are exclusive: the cluster's workers run the tasks")
    return workers


def _one_line(exc: BaseException) -> str:
    text = " ".join(part.strip() for part in str(exc).splitlines() if part.strip())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def run_tasks(
    fn: Callable[[Any], Any],
    tasks: Sequence[tuple[Hashable, Any]],
    workers: int | None = 1,
    scheduler: str | None = None,
    on_result: Callable[[Hashable, Any], None] | None = None,
    progress: Callable[[Hashable], None] | None = None,
) -> list[Any]:
    """``[fn(payload) for key, payload in tasks]``, computed by ``workers`` processes or a scheduler.

    ``on_result(key, result)`` and ``progress(key)`` run in this process as each task finishes.
    Raises :class:`SweepError` (after delivering every finished result) if a task fails.
    """
    workers = check_workers(workers, scheduler)
    keys = [k for k, _ in tasks]
    if len(set(keys)) != len(keys):
        raise ValueError("run_tasks: task keys must be unique")
    results: dict[Hashable, Any] = {}

    def deliver(key: Hashable, value: Any) -> None:
        results[key] = value
        if on_result is not None:
            on_result(key, value)
        if progress is not None:
            progress(key)

    if not tasks:
        return []
    if scheduler is not None:
        _run_dask(fn, tasks, scheduler, deliver)
    elif workers == 1:
        for key, payload in tasks:
            try:
                value = fn(payload)
            except Exception as exc:
                raise SweepError(f"task {key} failed: {_one_line(exc)}") from exc
            deliver(key, value)
    else:
        _run_pool(fn, tasks, workers, deliver)
    return [results[k] for k in keys]


def _run_pool(fn, tasks, workers: int, deliver) -> None:
    ctx = multiprocessing.get_context("spawn")  # no forked copies of solver/BLAS threads
    failed: list[str] = []
    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    restore = _exit_on_sigterm()
    try:
        futures = {pool.submit(fn, payload): key for key, payload in tasks}
        for fut in cf.as_completed(futures):
            key = futures[fut]
            try:
                value = fut.result()
            except cf.process.BrokenProcessPool as exc:
                raise SweepError(
                    f"a local worker process died (task {key} and those still running are not done; "
                    f"rerun to resume): {_one_line(exc)}"
                ) from exc
            except Exception as exc:
                failed.append(f"task {key} failed: {_one_line(exc)}")
                continue
            deliver(key, value)
    except BaseException:
        _terminate(pool)  # Ctrl-C, SIGTERM or an error: the running tasks' results will not be kept
        raise
    else:
        pool.shutdown(wait=True)
    finally:
        restore()
    if failed:
        raise SweepError(f"{len(failed)} of {len(tasks)} tasks failed; first: {failed[0]}")


def _terminate(pool: cf.ProcessPoolExecutor) -> None:
    """Stop a pool now: pending tasks cancelled, the worker processes terminated and joined (shutdown
    alone waits for the running tasks, minutes of MPC solves, and a parent killed meanwhile leaves
    them running as orphans)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=5.0)
        if proc.is_alive():
            proc.kill()
            proc.join(timeout=5.0)


def _exit_on_sigterm() -> Callable[[], None]:
    """While a pool runs, SIGTERM (whose default kills this process at once, leaving the workers)
    raises SystemExit(143) so the pool is stopped first; a handler already installed (the training's
    checkpoint-on-signal) is kept. Returns the function that puts the previous handler back."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.getsignal(signal.SIGTERM)
    if previous is not signal.SIG_DFL:
        return lambda: None

    def handler(signum, frame):
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, handler)
    return lambda: signal.signal(signal.SIGTERM, previous)


def _run_dask(fn, tasks, scheduler: str, deliver) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - dask is a core dependency
        raise SweepError(f"--scheduler needs dask.distributed: {exc}") from None
    try:
        client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(
            f"--scheduler {scheduler}: no Dask scheduler answered within {SCHEDULER_TIMEOUT_S:g} s ({_one_line(exc)})"
        ) from None
    failed: list[str] = []
    try:
        futures, run = {}, uuid.uuid4().hex[:8]
        for key, payload in tasks:
            fut = client.submit(fn, payload, key=f"towfish-{run}-{_key_text(key)}", pure=False)
            futures[fut] = key
        for fut in as_completed(list(futures), loop=client.loop):
            key = futures[fut]
            if fut.status == "error":
                exc = fut.exception()
                failed.append(f"task {key} failed: {_one_line(exc)}")
                continue
            try:
                value = fut.result()
            except Exception as exc:  # a task whose workers all died (KilledWorker), a lost connection
                failed.append(f"task {key} failed: {_one_line(exc)}")
                continue
            deliver(key, value)
    finally:
        client.close()
    if failed:
        raise SweepError(f"{len(failed)} of {len(tasks)} tasks failed; first: {failed[0]}")


def _key_text(key: Hashable) -> str:
    import hashlib

    return hashlib.sha256(repr(key).encode()).hexdigest()[:16]


__all__ = ["SCHEDULER_TIMEOUT_S", "SweepError", "check_workers", "run_tasks"]
