"""The 6-DOF MPC as a policy spec (``mpc3d[:<actuators>]``): built by the registry with the benchmark's settings,
kept out of the TowFish suites, bad fields refused, and (slow) the benchmark's MPC episode to 1e-6."""

from __future__ import annotations

import math

import numpy as np
import pytest

from towfish_agents.evaluation.controllers import kind_of, lookup, make_mpc3d
from towfish_agents.evaluation.specs import resolve_policy
from towfish_env.control.model_mpc import ModelMPCPolicy
from towfish_env.control.mpc3d import mpc3d_config
from towfish_env.models.towfish3d import TOWFISH3D


def test_mpc3d_spec_resolves_with_the_benchmark_settings() -> None:
    policy = resolve_policy("mpc3d")
    assert isinstance(policy, ModelMPCPolicy) and policy.model is TOWFISH3D
    assert policy.actuators == "all" and policy.servo_path and policy.name == "mpc3d:all"
    assert kind_of("mpc3d:lateral") == "mpc"
    entry, args = lookup("mpc3d:lateral")
    lateral = entry.build("mpc3d:lateral", args)
    assert lateral.actuators == "lateral" and entry.make_label("mpc3d:lateral", lateral) == "mpc3d:lateral"
    # the benchmark's horizon rule at each speed: 15 periods with 2 RK4 sub-steps at 3 m/s, 40 of 1 at 0.5 m/s
    for speed, horizon, n_sub in ((3.0, 15, 2), (0.5, 40, 1)):
        cfg = policy.config_for(speed)
        assert cfg == mpc3d_config(speed)
        assert (cfg.horizon, cfg.n_substeps, cfg.model_substeps) == (horizon, n_sub, n_sub)
        problem = policy.problem(speed)
        assert (problem.n_steps, problem.n_substeps, problem.dt, problem.first_dt) == (horizon, n_sub, 0.1, None)
        assert problem.servo_path


def test_mpc3d_refuses_bad_fields_and_the_towfish_suites() -> None:
    from towfish_agents.evaluation.runner import evaluate
    from towfish_agents.evaluation.scenarios import load_suite
    from towfish_env.physics.parameters import TowFishParams

    with pytest.raises(ValueError, match="mpc3d"):
        resolve_policy("mpc3d:fins")
    with pytest.raises(ValueError, match="mpc3d"):
        resolve_policy("mpc3d:all:rti")  # too many fields
    with pytest.raises(ValueError, match="actuators 'fins' not in"):
        make_mpc3d("fins")
    with pytest.raises(ValueError, match="TowFish3D-v0 only"):
        make_mpc3d("all", params=TowFishParams())
    with pytest.raises(ValueError, match="actuators 'all' are not one of TowFish-v0's"):
        evaluate(["mpc3d"], [3.0], suite=load_suite("suite_v1"), progress=False)


def test_model_mpc_reset_stats_zeroes_the_solve_counts() -> None:
    policy = resolve_policy("mpc3d")
    policy.failures, policy.failure_status[:] = 2, ["Maximum_CpuTime_Exceeded"] * 2
    policy.solve_times.append(1.0), policy.solve_cpu.append(1.0), policy.iterations.append(3)
    policy.reset_stats()
    assert policy.failures == 0 and not (policy.failure_status or policy.solve_times or policy.solve_cpu)
    assert not policy.iterations


@pytest.mark.slow
def test_mpc3d_spec_reproduces_the_benchmark_mpc_episode() -> None:
    """The spec's policy and ``benchmarks/towfish3d_optimum.py``'s MPC on the same 3 m/s yaw-start case, 5 steps."""
    import importlib.util
    from pathlib import Path

    from towfish_env.control.optimum import model_rollout

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "towfish3d_optimum.py"
    spec = importlib.util.spec_from_file_location("towfish3d_optimum", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    ep = bench.episode("yaw15", 3.0, 5)
    ref = model_rollout(ep, bench.controller("mpc", 3.0))
    policy = resolve_policy("mpc3d:all")
    ro = model_rollout(ep, policy)
    assert math.isfinite(ref.cost) and ref.cost > 0.0
    assert abs(ro.cost - ref.cost) <= 1e-6 * ref.cost
    np.testing.assert_allclose(ro.actions, ref.actions, atol=1e-6)
    assert len(policy.solve_times) == 5 and policy.failures == len(policy.failure_status)


def test_small_multiples_of_a_towfish3d_scenario_draw_the_longitudinal_limits(tmp_path) -> None:
    """The every-controller grid of a TowFish3D-v0 scenario (its limits are TowFish3DLimits) is drawn."""
    from towfish_agents.evaluation.plots import plot_small_multiples
    from towfish_agents.evaluation.runner import evaluate

    ev = evaluate(["lqr3d:all", "lqr3d:all:coupled"], [3.0], suite="suite3d_v1", episodes=1, scenarios=["kicks3d"],
                  progress=False, auto_reference=False)  # fmt: skip
    path = plot_small_multiples(list(ev.batches.values()), tmp_path / "grid.png")
    assert path.stat().st_size > 0
