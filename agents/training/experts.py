"""Expert demonstrations and labels: the LQR or the MPC run on suite scenarios (whole episodes) or
asked for its action on given states (DAgger's relabelling), on worker processes, cached on disk.

An expert is a policy spec of :mod:`towfish_agents.evaluation.specs` (``lqr``, ``lqr:fins``, ``mpc``,
``mpc:both``, ...) built for the scenario's parameters and limits, so it sees the limits the
episodes run with. An MPC step whose solve fails (IPOPT not converged, a non-finite plan: its
``failures`` counter moves) or an expert that raises marks that episode or state as failed: it is
reported and left out of the demonstrations with a count, never kept with the fallback's action.

Labels are expensive (the MPC: 10-20 ms per state on a loaded machine), so each finished unit of
work (one episode, one batch of states) is written to ``cache_dir`` atomically (a temporary file,
then ``os.replace``) under a key of everything the result depends on (expert spec and its
configuration digest, scenario settings, seed or the states' bytes): a second run with the same
inputs reads it back instead of solving again, and an interrupted run loses at most the units in
flight.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # annotations only: `towfish dataset --help` loads no env
    from towfish_agents.evaluation.scenarios import Scenario

EXPERTS = ("lqr", "mpc")
"""Expert families: a spec is ``<family>[:<actuators>[:<variant>]]`` as in ``towfish evaluate --policy``."""


def check_expert(spec: str) -> str:
    """The spec if it names an LQR or MPC expert, else a one-line ValueError."""
    family = str(spec).split(":", 1)[0]
    if family not in EXPERTS:
        raise ValueError(f"expert {spec!r}: must be one of {EXPERTS} (optionally ':<actuators>'), e.g. 'mpc:both'")
    from towfish_agents.evaluation.specs import resolve_policy

    resolve_policy(spec)  # the actuators and variant are checked here (one-line ValueError)
    return str(spec)


def build_expert(spec: str, scenario: Scenario) -> Any:
    """The expert ``spec`` designed on ``scenario``'s nominal parameters and its actuator limits."""
    from towfish_agents.evaluation.specs import resolve_policy

    return resolve_policy(check_expert(spec), params=scenario.params, limits=scenario.limits)


def expert_actuators(spec: str) -> str:
    parts = str(spec).split(":")
    return parts[1] if len(parts) > 1 else "both"


def _speeds(scenario: Scenario) -> tuple[float, ...]:
    """The scenario's speed, or the ends of the range it draws from (a training env's ``[lo, hi]`` or None)."""
    if scenario.speed is None:
        from towfish_env.physics.parameters import SPEED_RANGE

        return tuple(SPEED_RANGE)
    if isinstance(scenario.speed, tuple | list):
        return tuple(float(v) for v in scenario.speed)
    return (float(scenario.speed),)


def scenario_digest(scenario: Scenario) -> str:
    """:attr:`Scenario.digest`, also for a training env whose speed is a range or drawn (None)."""
    from towfish_agents.evaluation.scenarios import settings_digest

    return settings_digest(
        {
            "env_id": scenario.env_id,
            "speed": scenario.speed,
            "env_kwargs": dict(scenario.env_kwargs),
            "reset_options": dict(scenario.reset_options),
        }
    )


def expert_digest(spec: str, scenario: Scenario) -> str:
    """Configuration digest of the expert as built for ``scenario`` (what its labels depend on; the
    LQR gains at each end of a speed range)."""
    from towfish_agents.evaluation.runner import config_digest, controller_config

    expert = build_expert(spec, scenario)
    return config_digest({f"{v:g}": controller_config(spec, expert, v) for v in _speeds(scenario)})


@dataclasses.dataclass
class ExpertEpisode:
    """One episode of an expert on a scenario: observations (T+1, 9), actions (T, n_act), rewards,
    terminations and truncations (T,); ``error``: why the expert failed on it (None: it did not)."""

    seed: int
    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    error: str | None = None

    @property
    def cost(self) -> float:
        return -float(np.sum(self.rewards))


def _failures(policy: Any) -> int:
    return int(getattr(policy, "failures", 0))


def run_expert_episode(spec: str, scenario: Scenario, seed: int, max_steps: int | None = None) -> ExpertEpisode:
    """One episode of the expert ``spec`` on ``scenario`` from ``env.reset(seed=seed)`` (in this process),
    cut (truncated) after ``max_steps`` steps if given."""
    expert = build_expert(spec, scenario)
    env = scenario.make_env(expert_actuators(spec))
    try:
        forget = getattr(expert, "reset_episodes", None)
        if callable(forget):
            forget()
        obs, _ = env.reset(seed=int(seed), options=scenario.reset_options)
        observations, actions, rewards, terms, truncs = [obs], [], [], [], []
        error = None
        while True:
            before = _failures(expert)
            try:
                action = np.asarray(expert.predict(obs, deterministic=True)[0], dtype=np.float32)
            except Exception as exc:  # a solver error: the episode is reported, not labelled
                error = f"step {len(actions)}: {type(exc).__name__}: {exc}"
                break
            if _failures(expert) > before or not np.all(np.isfinite(action)):
                error = f"step {len(actions)}: the expert's solve failed (it would apply its fallback's action)"
                break
            obs, reward, terminated, truncated, _ = env.step(action)
            observations.append(obs)
            actions.append(action)
            rewards.append(reward)
            truncated = truncated or (max_steps is not None and len(actions) >= max_steps)
            terms.append(terminated)
            truncs.append(truncated)
            if terminated or truncated:
                break
    finally:
        env.close()
    n_act = env.action_space.shape[0]
    return ExpertEpisode(
        int(seed),
        np.asarray(observations, dtype=np.float32),
        np.asarray(actions, dtype=np.float32).reshape(-1, n_act),
        np.asarray(rewards, dtype=np.float64),
        np.asarray(terms, dtype=bool),
        np.asarray(truncs, dtype=bool),
        error,
    )


def label_states(spec: str, scenario: Scenario, observations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The expert's action on each row of ``observations`` (in order, so the MPC warm-starts along a
    trajectory) and a bool mask of the rows it failed on (their actions are NaN)."""
    expert = build_expert(spec, scenario)
    forget = getattr(expert, "reset_episodes", None)
    if callable(forget):
        forget()
    obs = np.asarray(observations, dtype=np.float32)
    n_act = 2 if expert_actuators(spec) == "both" else 1
    actions = np.full((obs.shape[0], n_act), np.nan, dtype=np.float32)
    failed = np.zeros(obs.shape[0], dtype=bool)
    for i, o in enumerate(obs):
        before = _failures(expert)
        try:
            a = np.asarray(expert.predict(o, deterministic=True)[0], dtype=np.float32).reshape(n_act)
        except Exception:
            failed[i] = True
            continue
        if _failures(expert) > before or not np.all(np.isfinite(a)):
            failed[i] = True
            continue
        actions[i] = a
    return actions, failed


# ---- the disk cache -------------------------------------------------------------------------------


def cache_key(*parts: Any) -> str:
    """SHA-256 (24 hex digits) of the parts (arrays by dtype, shape and bytes; the rest by repr)."""
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, np.ndarray):
            h.update(f"{p.dtype}{p.shape}".encode())
            h.update(np.ascontiguousarray(p).tobytes())
        else:
            h.update(repr(p).encode())
        h.update(b"\0")
    return h.hexdigest()[:24]


def write_atomic_npz(path: Path, **arrays: np.ndarray) -> None:
    """``np.savez`` into ``path`` through a temporary file in the same folder and ``os.replace``:
    a reader never sees half a file, an interrupted write leaves none."""
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".npz")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(buf.getvalue())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _episode_cached(
    spec: str, scenario: Scenario, seed: int, cache_dir: str | None, max_steps: int | None = None
) -> ExpertEpisode:
    if cache_dir is None:
        return run_expert_episode(spec, scenario, seed, max_steps)
    key = cache_key("episode", spec, expert_digest(spec, scenario), scenario_digest(scenario), int(seed), max_steps)
    path = Path(cache_dir) / f"episode-{key}.npz"
    if path.is_file():
        with np.load(path) as z:
            error = str(z["error"]) or None
            return ExpertEpisode(
                int(seed), z["observations"], z["actions"], z["rewards"], z["terminations"], z["truncations"], error
            )
    ep = run_expert_episode(spec, scenario, seed, max_steps)
    write_atomic_npz(
        path,
        observations=ep.observations,
        actions=ep.actions,
        rewards=ep.rewards,
        terminations=ep.terminations,
        truncations=ep.truncations,
        error=np.array(ep.error or ""),
    )
    return ep


def _labels_cached(
    spec: str, scenario: Scenario, observations: np.ndarray, cache_dir: str | None
) -> tuple[np.ndarray, np.ndarray]:
    if cache_dir is None:
        return label_states(spec, scenario, observations)
    obs = np.asarray(observations, dtype=np.float32)
    key = cache_key("labels", spec, expert_digest(spec, scenario), scenario_digest(scenario), obs)
    path = Path(cache_dir) / f"labels-{key}.npz"
    if path.is_file():
        with np.load(path) as z:
            return z["actions"], z["failed"]
    actions, failed = label_states(spec, scenario, obs)
    write_atomic_npz(path, actions=actions, failed=failed)
    return actions, failed


def _episode_task(payload: tuple) -> ExpertEpisode:
    return _episode_cached(*payload)


def _labels_task(payload: tuple) -> tuple[np.ndarray, np.ndarray]:
    return _labels_cached(*payload)


def _sweep(fn, payloads: list[tuple], workers: int, scheduler: str | None, what: str) -> list[Any]:
    """``fn`` over ``payloads`` on the sweep engine (in order; one-line error naming the task)."""
    from towfish_agents.evaluation.sweep import SweepError, run_tasks

    try:
        return run_tasks(fn, list(enumerate(payloads)), workers=workers, scheduler=scheduler)
    except SweepError as exc:
        raise SweepError(f"expert {what}: {exc}") from exc.__cause__


def expert_episodes(
    spec: str,
    jobs: Sequence[tuple[Scenario, int]],
    workers: int = 1,
    cache_dir: str | Path | None = None,
    max_steps: int | None = None,
    scheduler: str | None = None,
) -> list[ExpertEpisode]:
    """The expert's episode for every (scenario, seed) of ``jobs``, in that order, on ``workers``
    processes (1: in this one) or a Dask ``scheduler``'s workers
    (:func:`towfish_agents.evaluation.sweep.run_tasks`), each cached in ``cache_dir`` (None: no
    cache; with a scheduler the workers must see that folder), cut at ``max_steps``."""
    check_expert(spec)
    cache = None if cache_dir is None else str(cache_dir)
    payloads = [(spec, sc, int(seed), cache, max_steps) for sc, seed in jobs]
    return _sweep(_episode_task, payloads, workers, scheduler, "episodes")


def expert_labels(
    spec: str,
    batches: Sequence[tuple[Scenario, np.ndarray]],
    workers: int = 1,
    cache_dir: str | Path | None = None,
    scheduler: str | None = None,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """(actions, failed mask) of the expert on each (scenario, observations) batch (one visited
    trajectory each), on ``workers`` processes or a Dask ``scheduler``, each batch cached in ``cache_dir``."""
    check_expert(spec)
    cache = None if cache_dir is None else str(cache_dir)
    payloads = [(spec, sc, np.asarray(obs, dtype=np.float32), cache) for sc, obs in batches]
    return _sweep(_labels_task, payloads, workers, scheduler, "labels")


__all__ = [
    "EXPERTS",
    "ExpertEpisode",
    "build_expert",
    "cache_key",
    "check_expert",
    "expert_actuators",
    "expert_digest",
    "expert_episodes",
    "expert_labels",
    "label_states",
    "run_expert_episode",
    "scenario_digest",
    "write_atomic_npz",
]
