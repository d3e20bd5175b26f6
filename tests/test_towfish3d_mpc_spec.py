"""The 6-DOF MPC as a policy spec (``mpc3d[:<actuators>]``): built by the registry with the benchmark's settings,
kept out of the TowFish suites, bad fields refused, and (slow) the benchmark's MPC episode to 1e-6."""

from __future__ import annotations

import math

import numpy as np
import pytest

from towfish_agents.evaluation.controllers import kind_of, lookup, make_mpc3d
from towfish_agents.evaluation.specs import resolve_policy
from towfish_env.control.model_mpc import ModelMPCPolicy
from towfish_env.control.mpc3d import ENV_PROBLEM_BELOW, mpc3d_config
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
        assert problem.servo_path == (speed >= ENV_PROBLEM_BELOW)  # the env problem at low speed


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


def _short_mpc(**kwargs) -> ModelMPCPolicy:
    """A 5-period MPC on the rudder and the lateral mass at 3 m/s (cheap to build and solve)."""
    from towfish_env.control.mpc import MPCConfig

    cfg = MPCConfig(horizon=5, substep_budget=None, n_substeps=2, model_substeps=2, step_time_units=0.0,
                    max_cpu_time=60.0)  # fmt: skip
    return ModelMPCPolicy(TOWFISH3D, "lateral", config=cfg, **kwargs)


@pytest.mark.slow
def test_the_relaxed_mpc_commands_the_rudder_its_env_problem_would() -> None:
    """From a 2 cm track offset at 3 m/s (a small signal: the servo's rate limit does not bind in the env) the MPC
    on the servo-path relaxation commands the rudder the MPC on the env problem (the servo ramp itself) does, to
    10 %, with its paths held to the ramp (``path_hold``); with free paths it swung the rudder inside the first
    period and commanded a fraction of it."""
    from towfish_env.control.mpc3d import PATH_HOLD

    speed = 3.0
    xt = np.zeros(15)
    xt[7] = 0.01  # y / l
    x = xt / TOWFISH3D.state_scale(TOWFISH3D.default_params(), speed)
    env_problem = _short_mpc(servo_path=False).act(x, speed)
    held = _short_mpc(servo_path=True, path_hold=PATH_HOLD).act(x, speed)
    free = _short_mpc(servo_path=True).act(x, speed)
    assert abs(env_problem[0]) > 0.01  # the rudder acts
    assert abs(held[0] - env_problem[0]) <= 0.1 * abs(env_problem[0])
    assert abs(held[1] - env_problem[1]) <= 0.1 * abs(env_problem[1])
    assert abs(free[0]) < 0.5 * abs(env_problem[0])  # the defect the hold removes


def test_path_hold_is_refused_off_the_relaxation_or_negative() -> None:
    from towfish_env.control.model_mpc import ModelProblem

    base = (TOWFISH3D, TOWFISH3D.default_params(), TOWFISH3D.default_limits(), 3.0, 5, "lateral")
    with pytest.raises(ValueError, match="path_hold needs servo_path"):
        ModelProblem(*base, path_hold=1.0)
    with pytest.raises(ValueError, match="path_hold must be a finite number >= 0"):
        ModelProblem(*base, servo_path=True, path_hold=-1.0)
    assert ModelProblem(*base, servo_path=True, path_hold=100.0).path_hold == 100.0


@pytest.mark.slow
def test_the_mpc_estimates_the_cross_current_from_its_prediction_errors() -> None:
    """In TowFish3D-v0 with a 0.1 m/s cross-current from 0.3 s, the estimate is 0 before the current (the model
    predicts the env's period) and the env's current (its info, to 2 %) from the period after it switched on; the
    recurrent state carries it as the policy's own memory does."""
    import gymnasium as gym

    import towfish_env  # noqa: F401

    policy = _short_mpc(servo_path=True, path_hold=100.0, estimate_disturbances=True)
    assert policy.stateful
    env = gym.make("TowFish3D-v0", speed=3.0, actuators="lateral", kick_rate=0.0, current=0.1, current_time=0.3)
    obs, _ = env.reset(seed=0, options={"initial_yaw_deg": 5.0, "initial_roll_deg": 0.0})
    policy.reset_episodes()
    currents, state = [], None
    for _ in range(6):
        action, state = policy.predict(obs, state=state)
        obs, _, _, _, info = env.step(action)
        currents.append(info["current_m_s"])
    est = np.array(policy.estimates).ravel()
    # the estimate at step k is of the period before it: the current the env applied over period k - 1 (to the
    # model's prediction error without a current: ~1e-4 m/s, the rounded servo clip and 2 RK4 sub-steps, not 5)
    assert est[0] == 0.0
    np.testing.assert_allclose(est[:4], [0.0, 0.0, 0.0, 0.0], atol=5e-4)
    np.testing.assert_allclose(est[4:], currents[3:5], atol=2e-3)
    assert min(currents[3:5]) == 0.1
    # the state is each row's memory: the same state gives the same estimate though the policy's own memory moved
    # on with the first call; a row without memory (NaN) starts at 0, beside one with it
    policy.predict(obs, state=state)
    policy.predict(obs, state=state)
    assert policy.estimates[-1].tolist() == policy.estimates[-2].tolist()
    assert abs(policy.estimates[-1][0] - 0.1) < 2e-3
    _, states = policy.predict(np.stack([obs, obs]), state=np.stack([np.full_like(state, np.nan), state]))
    assert policy.estimates[-2].tolist() == [0.0] and abs(policy.estimates[-1][0] - 0.1) < 2e-3
    assert states.shape == (2, policy.state_size) and np.all(np.isfinite(states))
    # a new episode forgets the estimate
    policy.predict(obs, state=state, episode_start=np.array([True]))
    assert policy.estimates[-1].tolist() == [0.0]


def test_known_disturbances_are_checked_and_exclude_the_estimate() -> None:
    with pytest.raises(ValueError, match=r"known_disturbances must be a finite \(n, 1\) array"):
        ModelMPCPolicy(TOWFISH3D, "lateral", servo_path=True, known_disturbances=np.zeros((5, 2)))
    with pytest.raises(ValueError, match="known_disturbances must be a finite"):
        ModelMPCPolicy(TOWFISH3D, "lateral", servo_path=True, known_disturbances=np.full((5, 1), np.nan))
    with pytest.raises(ValueError, match="exclude each other"):
        ModelMPCPolicy(TOWFISH3D, "lateral", known_disturbances=np.zeros((5, 1)), estimate_disturbances=True)
    policy = ModelMPCPolicy(TOWFISH3D, "lateral", known_disturbances=np.zeros((5, 1)))
    assert policy.known_disturbances.shape == (5, 1) and not policy.stateful
