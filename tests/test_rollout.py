"""The one episode loop (towfish_agents.evaluation.rollout) and the metrics computed from its records."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import towfish_env  # noqa: F401  (registers TowFish-v0)
from towfish_agents.evaluation.metrics import episode_metrics, late_rms, pooled_flag_percent
from towfish_agents.evaluation.rollout import run_episodes
from towfish_agents.evaluation.specs import PassivePolicy
from towfish_env.control.lqr import LQRPolicy


def _plain_loop(env, policy, seed, options):
    """Reference: a bare gymnasium loop, no batching."""
    obs, info = env.reset(seed=seed, options=options)
    thetas, rewards, costs, fins = [info["theta_deg"]], [], [], []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.predict(obs)[0])
        thetas.append(info["theta_deg"])
        rewards.append(reward)
        costs.append(info["cost"])
        fins.append(info["fin_rate_limited"])
        if terminated or truncated:
            return np.array(thetas), rewards, costs, fins, terminated


def test_lockstep_sequential_and_a_plain_loop_agree():
    policy = LQRPolicy("both", variant="clipped")
    seeds, options = [3, 4, 5], {"initial_pitch_deg": 15.0}
    make = lambda: gym.make("TowFish-v0", speed=3.0)  # noqa: E731  (kicks on: the seeds matter)
    lockstep = run_episodes(policy, [make() for _ in seeds], seeds, options)
    sequential = run_episodes(policy, [make()], seeds, options, batched=False)
    two_lanes = run_episodes(policy, [make(), make()], seeds, options)
    for other in (sequential, two_lanes):
        np.testing.assert_array_equal(lockstep.cost, other.cost)
        np.testing.assert_array_equal(lockstep.traces["theta_deg"], other.traces["theta_deg"])
        np.testing.assert_array_equal(lockstep.steps, other.steps)
    for i, seed in enumerate(seeds):
        thetas, rewards, costs, fins, terminated = _plain_loop(make(), policy, seed, options)
        steps = int(lockstep.steps[i])
        assert steps == len(rewards) and bool(lockstep.failed[i]) == terminated
        np.testing.assert_array_equal(lockstep.traces["theta_deg"][i, : steps + 1], thetas)
        assert lockstep.cost[i] == pytest.approx(-sum(rewards), rel=1e-12)
        assert lockstep.raw_cost[i] == pytest.approx(sum(costs), rel=1e-12)
        assert np.all(np.isnan(lockstep.traces["theta_deg"][i, steps + 1 :]))
        assert np.nansum(lockstep.flags["fin_rate_limited"][i]) == sum(fins)


def test_a_none_seed_continues_the_env_stream_like_an_auto_resetting_vecenv():
    env = gym.make("TowFish-v0", speed=0.5)
    policy = LQRPolicy("both")
    batch = run_episodes(policy, [env], [10_000, None, None])
    returns, total = [], 0.0
    obs, _ = env.reset(seed=10_000)
    while len(returns) < 3:
        obs, reward, terminated, truncated, _ = env.step(policy.predict(obs)[0])
        total += reward
        if terminated or truncated:
            returns.append(total)
            total = 0.0
            obs, _ = env.reset()
    np.testing.assert_array_equal(-batch.cost, returns)
    assert len(set(returns)) == 3  # three different episodes, not one repeated


def test_metrics_from_the_record_of_the_passive_fish():
    # The passive fish at 3 m/s is stable open loop: it settles, with no fin motion at all.
    env = gym.make("TowFish-v0", speed=3.0, actuators="fins", kick_rate=0.0)
    batch = run_episodes(PassivePolicy("fins"), [env], [0], {"initial_pitch_deg": 15.0})
    (row,) = episode_metrics(batch, initial_pitch_deg=15.0, settling=True)
    assert row["peak_pitch_deg"] == pytest.approx(15.0) and row["rms_fin_deg"] == 0.0
    assert math.isfinite(row["settling_s"]) and 0.0 < row["settling_s"] < 60.0
    assert pooled_flag_percent(batch, "fin_saturated") == 0.0
    late = late_rms(batch, 0, 30.0)
    assert late is not None and late < 1.0
    assert late_rms(batch, 0, 100.0) is None  # the episode ends at 60 s: no late window


def test_bad_calls_are_clear_errors():
    env = gym.make("TowFish-v0")
    with pytest.raises(ValueError, match="at least one env"):
        run_episodes(LQRPolicy(), [], [0])
    with pytest.raises(ValueError, match="at least one seed"):
        run_episodes(LQRPolicy(), [env], [])
    with pytest.raises(ValueError, match="max_episode_steps"):
        run_episodes(LQRPolicy(), [env.unwrapped], [0])


class _FailingSolver:
    """An LQR that counts a failed "solve" on the steps its ``fail_when`` picks (an MPC's ``failures`` counter)."""

    def __init__(self, fail_when) -> None:
        self.lqr, self.fail_when, self.failures = LQRPolicy("both"), fail_when, 0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(obs)
        for row in obs.reshape(-1, obs.shape[-1]):
            self.failures += int(self.fail_when(row))
        return self.lqr.predict(obs, deterministic=deterministic)


def test_solver_failures_are_counted_per_episode_apart_from_terminated_episodes():
    """Three episodes on two lanes in lockstep: each failed solve is counted to the episode whose observation was
    solved for (the same counts as each episode run alone), the ``failures`` column stays the terminated
    episodes, and the table shows the solves beside it."""
    from towfish_agents.evaluation.metrics import summarize
    from towfish_agents.evaluation.reports import speed_table_md

    make = lambda: gym.make("TowFish-v0", speed=3.0, max_episode_steps=20, kick_rate=2.0)  # noqa: E731  (seeds differ)
    seeds, options = [1, 2, 3], {"initial_pitch_deg": 15.0}
    policy = _FailingSolver(lambda row: row[2] > 0.0)  # "fails" whenever the pitch rate is positive
    batch = run_episodes(policy, [make(), make()], seeds, options)
    alone = [int(run_episodes(policy, [make()], [s], options).solver_failures[0]) for s in seeds]
    assert batch.solver_failures is not None and batch.solver_failures.tolist() == alone
    assert len(set(alone)) > 1 and policy.failures == 2 * sum(alone)  # the seeds' kicks make the counts differ
    assert not batch.failed.any()
    eps = episode_metrics(batch)
    assert [e["solver_failures"] for e in eps] == [float(v) for v in alone]
    lqr = episode_metrics(run_episodes(LQRPolicy("both"), [make()], seeds[:1], options))
    assert math.isnan(lqr[0]["solver_failures"])  # no solver: nothing to count
    rows = summarize({(3.0, "pitch15", "mpc"): eps, (3.0, "pitch15", "lqr"): lqr})
    assert (rows[0]["failures"], rows[0]["solver_failures"], rows[0]["solves"]) == (0, sum(alone), 60)
    assert math.isnan(rows[1]["solver_failures"])
    for r in rows:
        r["scenario_settling"] = False
    table = speed_table_md(rows, 3.0)
    assert "| failures | solver failures |" in table
    assert f"| 0/3 | {sum(alone)}/60 |" in table and "| 0/1 | – |" in table


class _StatefulFailingSolver(_FailingSolver):
    """The same with SB3's recurrent signature (as the MPC with a disturbance estimate): its state counts steps."""

    stateful = True

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        action, _ = super().predict(obs, deterministic=deterministic)
        rows = np.asarray(obs).reshape(-1, np.asarray(obs).shape[-1]).shape[0]
        steps = np.zeros((rows, 1)) if state is None else np.asarray(state, float).reshape(rows, 1)
        steps = np.where(np.asarray(episode_start, bool).reshape(rows, 1), 0.0, steps) + 1.0
        return action, steps


def test_a_stateful_solver_policy_gets_its_failures_counted_per_episode_too():
    make = lambda: gym.make("TowFish-v0", speed=3.0, max_episode_steps=20, kick_rate=2.0)  # noqa: E731
    seeds, options = [1, 2, 3], {"initial_pitch_deg": 15.0}
    policy = _StatefulFailingSolver(lambda row: row[2] > 0.0)
    batch = run_episodes(policy, [make(), make()], seeds, options)
    alone = [int(run_episodes(policy, [make()], [s], options).solver_failures[0]) for s in seeds]
    assert batch.solver_failures.tolist() == alone and len(set(alone)) > 1
    reference = run_episodes(_FailingSolver(lambda row: row[2] > 0.0), [make(), make()], seeds, options)
    np.testing.assert_array_equal(batch.cost, reference.cost)  # the per-lane calls change no action
