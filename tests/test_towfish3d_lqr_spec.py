"""The TowFish3D LQRs as policy specs (``lqr3d:...``): built by the registry, kept out of the TowFish suites, and
stabilizing the yaw start they are designed for in the env."""

from __future__ import annotations

import math

import numpy as np
import pytest

from towfish_agents.evaluation.specs import resolve_policy
from towfish_env.envs.towfish3d_v0 import TowFish3DEnv


def yaw_run(policy, actuators: str, speed: float = 0.5, steps: int = 600) -> tuple[float, float, float]:
    """(cost, |ψ| over the last 10 s (deg), peak |φ| (deg)) from a 15° yaw start, no kicks."""
    env = TowFish3DEnv(speed=speed, actuators=actuators, kick_rate=0.0)
    obs, _ = env.reset(seed=0, options={"initial_yaw_deg": 15.0, "initial_roll_deg": 0.0})
    cost, tail, roll = 0.0, 0.0, 0.0
    for k in range(steps):
        action = np.zeros(env.action_space.shape) if policy is None else policy.predict(obs)[0]
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
        cost += info["cost"]
        roll = max(roll, abs(info["roll_deg"]))
        if k >= steps - 100:
            tail = max(tail, abs(info["yaw_deg"]))
    return cost, tail, roll


@pytest.mark.parametrize("spec, actuators", [("lqr3d:lateral", "lateral"), ("lqr3d:all", "all")])
def test_lqr3d_spec_stabilizes_a_15_degree_yaw_start_at_half_a_metre_per_second(spec: str, actuators: str) -> None:
    policy = resolve_policy(spec)
    assert policy.actuators == actuators
    cost, tail, _ = yaw_run(policy, actuators)
    passive_cost, passive_tail, _ = yaw_run(None, actuators)
    assert tail < 0.3  # within 2 % of the 15° start over the last 10 s of 60
    assert cost < 0.5 * passive_cost and tail < passive_tail


def test_lqr3d_coupled_and_batched_predict() -> None:
    policy = resolve_policy("lqr3d:all:coupled")
    env = TowFish3DEnv(speed=1.0, kick_rate=0.0)
    obs = np.stack([env.reset(seed=s)[0] for s in range(3)])
    batch, _ = policy.predict(obs)
    assert batch.shape == (3, 4) and batch.dtype == np.float32
    assert np.array_equal(batch[1], policy.predict(obs[1])[0])
    assert np.any(batch != 0.0) and np.all(np.abs(batch) <= 1.0)
    assert not math.isclose(float(np.abs(policy.gain(1.0)[:2, 7:]).sum()), 0.0)  # coupled: lateral columns in δS, u_x


def test_lqr3d_specs_stay_out_of_the_towfish_suites_and_refuse_bad_fields() -> None:
    from towfish_agents.evaluation.runner import evaluate
    from towfish_agents.evaluation.scenarios import load_suite

    with pytest.raises(ValueError, match="actuators 'lateral' are not one of TowFish-v0's"):
        evaluate(["lqr3d:lateral"], [3.0], suite=load_suite("suite_v1"), progress=False)  # TowFish: fins, mass, both
    with pytest.raises(ValueError, match="actuators 'both' are not one of TowFish3D-v0's"):
        evaluate(["lqr:both"], [3.0], suite=load_suite("suite3d_v1"), progress=False)
    with pytest.raises(ValueError, match="lqr3d"):
        resolve_policy("lqr3d:fins")
    with pytest.raises(ValueError, match="coupled"):
        resolve_policy("lqr3d:lateral:coupled")
    from towfish_agents.evaluation.controllers import make_lqr3d
    from towfish_env.physics.parameters import TowFishParams

    with pytest.raises(ValueError, match="TowFish3D-v0 only"):
        make_lqr3d("lateral", params=TowFishParams())
