"""The one episode loop: run a policy on TowFish envs and record every step (cost, traces, flags).

Every consumer (``towfish evaluate``, the paper figures' limits table, ``towfish demo``, the
training benchmark's re-runs) calls :func:`run_episodes`; metrics are computed afterwards from the
:class:`EpisodeBatch` it returns (:mod:`towfish_agents.evaluation.metrics`).

Episodes are spread over the given envs ("lanes", as SB3's ``evaluate_policy`` spreads them over
a VecEnv): each step, one ``predict`` on the observations of all lanes still running (if the
policy maps batches row by row; checked, not assumed). One env per episode runs them in lockstep;
one env for all episodes runs them one after the other on that env, and a seed of ``None``
continues the env's random stream, as an auto-resetting VecEnv does.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from towfish_agents.evaluation.scenarios import Scenario
from towfish_agents.evaluation.specs import Entry

TRACE_KEYS = ("theta_deg", "depth_m", "delta_s_deg", "u_mbar_N", "r1_m")
"""Info keys recorded at reset and after every step: (n_episodes, T + 1) arrays."""
FLAG_KEYS = ("fin_saturated", "fin_rate_limited", "force_saturated", "rail_stop")
"""Boolean info keys recorded after every step: (n_episodes, T) arrays of 0/1."""
TRACE_KEYS_3D = ("y_m", "roll_deg", "yaw_deg", "delta_r_deg", "u_y_N", "ry_m")
"""TowFish3D-v0's lateral-directional info keys, recorded beside :data:`TRACE_KEYS`."""
FLAG_KEYS_3D = ("fin_saturated", "rail_stop", "rudder_saturated", "lateral_rail_stop")
"""TowFish3D-v0's boolean info keys (it reports no fin-rate or force flags: those columns stay NaN)."""
INFO_ALIASES_3D = {"u_mbar_N": "u_x_N", "r1_m": "rx_m"}
"""Trace key -> TowFish3D-v0's info key for the same quantity: the longitudinal mass's force and position
(TowFish-v0's u_m̄ and r₁, on the longitudinal rail)."""


def recorded_keys(env: gym.Env) -> tuple[tuple[str, ...], tuple[str, ...], dict[str, str], float]:
    """(trace keys, flag keys, trace key -> info key, control period in s) of the episodes on ``env``."""
    spec = getattr(env, "spec", None)
    if spec is not None and spec.id == "TowFish3D-v0":
        from towfish_env.envs.towfish3d_v0 import DT

        return (*TRACE_KEYS, *TRACE_KEYS_3D), FLAG_KEYS_3D, INFO_ALIASES_3D, DT
    return TRACE_KEYS, FLAG_KEYS, {}, float(env.unwrapped.dt)


@dataclasses.dataclass
class EpisodeBatch:
    """Every episode of one policy on one setting (arrays over episodes, traces over steps).

    After an episode's end (``steps``) its traces and flags are NaN.
    """

    label: str
    seeds: np.ndarray
    cost: np.ndarray
    """J = −(sum of rewards): the paper's cost (3) plus the env's failure penalty."""
    raw_cost: np.ndarray
    """Sum of ``info["cost"]``: the cost (3) alone, without the failure penalty."""
    steps: np.ndarray
    failed: np.ndarray
    """The episode terminated (left the safe envelope), rather than being truncated at the horizon."""
    traces: dict[str, np.ndarray]
    flags: dict[str, np.ndarray]
    dt: float
    scenario: Scenario | None = None
    solver_failures: np.ndarray | None = None
    """Per episode, the steps whose solve failed, for a policy that counts them (an MPC's ``failures``: IPOPT did
    not converge and a fallback action was applied); None for a policy without a solver."""

    @property
    def time(self) -> np.ndarray:
        return np.arange(self.traces["theta_deg"].shape[1]) * self.dt


def predicts_batches(policy: Any, n_act: int, n_obs: int = 9) -> bool:
    """Whether ``predict`` maps a batch (n, n_obs) row by row (probed on 3 rows, not assumed)."""
    rng = np.random.default_rng(0)
    probe = (0.05 * rng.standard_normal((3, n_obs))).astype(np.float32)
    try:
        batch = np.asarray(policy.predict(probe, deterministic=True)[0])
    except Exception:
        return False
    if batch.shape != (3, n_act):
        return False
    single = np.stack([np.asarray(policy.predict(o, deterministic=True)[0]).reshape(n_act) for o in probe])
    return bool(np.allclose(batch, single, atol=1e-5))


def run_episodes(
    policy: Any,
    envs: Sequence[gym.Env],
    seeds: Sequence[int | None],
    reset_options: dict[str, Any] | None = None,
    label: str = "",
    batched: bool | None = None,
    scenario: Scenario | None = None,
    extra_traces: Sequence[str] = (),
) -> EpisodeBatch:
    """Run ``len(seeds)`` episodes of ``policy`` (SB3's ``predict``, deterministic) on ``envs``.

    Episode ``i`` runs on env ``i % len(envs)`` after ``env.reset(seed=seeds[i],
    options=reset_options)``; every env must have a ``max_episode_steps`` (the trace length).
    ``batched``: whether ``predict`` takes a batch (None: probe with :func:`predicts_batches`).
    ``extra_traces``: further numeric info keys to record beside :data:`TRACE_KEYS` (e.g. the
    waves env's ``tension_N``). The envs are not closed.
    """
    if not envs:
        raise ValueError("run_episodes needs at least one env")
    n, lanes = len(seeds), len(envs)
    if n < 1:
        raise ValueError("run_episodes needs at least one seed")
    n_act = envs[0].action_space.shape[0]
    horizon = envs[0].spec.max_episode_steps if envs[0].spec is not None else None
    if horizon is None:
        raise ValueError("the envs need a max_episode_steps (gym.make sets it for TowFish-v0)")
    counter = solver_failure_count(policy)
    if counter is not None:  # one predict per lane, so that each failed solve is counted to its episode
        batched = False
    if batched is None:
        batched = predicts_batches(policy, n_act, envs[0].observation_space.shape[0])
    env_warning = getattr(policy, "env_warning", None)  # a trained agent: is this its env?
    why = env_warning(envs[0]) if callable(env_warning) else None
    if why:
        warnings.warn(f"{why}: its results here are outside what it learnt", stacklevel=2)
    # A stateful policy (the LQI's integrators): SB3's recurrent predict, state per lane, reset at episode start.
    stateful = bool(getattr(policy, "stateful", False))
    lane_state: np.ndarray | None = None
    fresh = np.ones(lanes, dtype=bool)
    forget = getattr(policy, "reset_episodes", None)
    if callable(forget):  # a stateful policy (the MPC's warm starts): nothing carries over from earlier episodes
        forget()
    base_keys, flag_keys, info_key, dt = recorded_keys(envs[0])
    trace_keys = (*base_keys, *extra_traces)
    source = [(k, info_key.get(k, k)) for k in trace_keys]
    traces = {k: np.full((n, horizon + 1), np.nan) for k in trace_keys}
    flags = {k: np.full((n, horizon), np.nan) for k in flag_keys}
    cost, raw_cost = np.zeros(n), np.zeros(n)
    steps = np.zeros(n, dtype=int)
    failed = np.zeros(n, dtype=bool)
    solver_failures = None if counter is None else np.zeros(n, dtype=int)
    obs = np.empty((lanes, envs[0].observation_space.shape[0]), dtype=np.float32)
    episode = np.full(lanes, -1)  # the episode each lane runs; -1: idle
    t = np.zeros(lanes, dtype=int)

    def start(lane: int, i: int) -> None:
        seed = seeds[i]
        obs[lane], info = envs[lane].reset(seed=None if seed is None else int(seed), options=reset_options)
        for k, name in source:
            traces[k][i, 0] = info[name]
        episode[lane], t[lane] = i, 0
        fresh[lane] = True

    for lane in range(min(lanes, n)):
        start(lane, lane)
    while True:
        idx = np.flatnonzero(episode >= 0)
        if idx.size == 0:
            break
        if stateful:
            state_in = None if lane_state is None else lane_state[idx]
            if solver_failures is None:
                act, state_out = policy.predict(obs[idx], state=state_in, episode_start=fresh[idx], deterministic=True)
            else:  # one lane at a time, so that each failed solve is counted to its episode
                act, state_out = [], []
                for r, j in enumerate(idx):
                    before = solver_failure_count(policy)
                    one = None if state_in is None else state_in[r : r + 1]
                    a_j, s_j = policy.predict(
                        obs[j : j + 1], state=one, episode_start=fresh[j : j + 1], deterministic=True
                    )
                    solver_failures[episode[j]] += solver_failure_count(policy) - before
                    act.append(np.asarray(a_j).reshape(n_act))
                    state_out.append(np.asarray(s_j, dtype=float).reshape(-1))
            state_out = np.asarray(state_out, dtype=float).reshape(idx.size, -1)
            if lane_state is None:
                lane_state = np.zeros((lanes, state_out.shape[1]))
            lane_state[idx] = state_out
            fresh[idx] = False
            actions = np.asarray(act).reshape(idx.size, n_act)
        elif batched:
            actions = np.asarray(policy.predict(obs[idx], deterministic=True)[0]).reshape(idx.size, n_act)
        else:
            rows = []
            for j in idx:
                before = solver_failure_count(policy)
                rows.append(np.asarray(policy.predict(obs[j], deterministic=True)[0]).reshape(n_act))
                if solver_failures is not None:
                    solver_failures[episode[j]] += solver_failure_count(policy) - before
            actions = np.stack(rows)
        for a, lane in zip(actions, idx, strict=True):
            i, k = episode[lane], t[lane]
            obs[lane], reward, terminated, truncated, info = envs[lane].step(a)
            cost[i] -= reward
            raw_cost[i] += info["cost"]
            for key, name in source:
                traces[key][i, k + 1] = info[name]
            for key in flag_keys:
                flags[key][i, k] = float(info[key])
            t[lane] = k + 1
            if terminated or truncated:
                steps[i], failed[i] = k + 1, terminated
                episode[lane] = -1
                if i + lanes < n:
                    start(lane, i + lanes)
    seed_array = np.array([-1 if s is None else int(s) for s in seeds])
    return EpisodeBatch(label, seed_array, cost, raw_cost, steps, failed, traces, flags, dt, scenario, solver_failures)


def solver_failure_count(policy: Any) -> int | None:
    """The policy's running count of failed solves (an MPC's ``failures``), or None if it keeps none."""
    count = getattr(policy, "failures", None)
    return count if isinstance(count, int) and not isinstance(count, bool) else None


def run_scenario(entry: Entry, scenario: Scenario) -> EpisodeBatch:
    """All of ``scenario``'s episodes with an evaluation :class:`Entry`, in lockstep (one env
    per seed, one batched predict per step)."""
    policy = entry.for_scenario(scenario)
    envs = [scenario.make_env(entry.actuators) for _ in scenario.seeds]
    try:
        if entry.batched is None:
            entry.batched = predicts_batches(policy, envs[0].action_space.shape[0], envs[0].observation_space.shape[0])
        return run_episodes(policy, envs, scenario.seeds, scenario.reset_options, entry.label, entry.batched, scenario)
    finally:
        for env in envs:
            env.close()


__all__ = [
    "FLAG_KEYS",
    "FLAG_KEYS_3D",
    "TRACE_KEYS",
    "TRACE_KEYS_3D",
    "EpisodeBatch",
    "predicts_batches",
    "recorded_keys",
    "run_episodes",
    "run_scenario",
]
