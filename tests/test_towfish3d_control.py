"""Control of the 6-DOF model through the model interface: the gain-scheduled LQRs, the generic NLP's period against
the env's compiled period, the clairvoyant optimum J* and the MPC on TowFish3D-v0."""

from __future__ import annotations

import math

import numpy as np
import pytest

import towfish_env  # noqa: F401  (registers TowFish3D-v0)
from towfish_env.control.model_mpc import ModelProblem, ModelTranscription, period_function
from towfish_env.envs.towfish3d_v0 import TowFish3DEnv
from towfish_env.models.pitch import PITCH
from towfish_env.models.towfish3d import TOWFISH3D, LQR3DPolicy
from towfish_env.physics import dynamics3d

PARAMS, LIMITS = TOWFISH3D.default_params(), TOWFISH3D.default_limits()


# --- the gain schedule ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("actuators, coupled", [("lateral", False), ("all", False), ("all", True), ("rudder", False)])
def test_lqr3d_schedule_is_the_design_on_the_grid_and_close_between(actuators: str, coupled: bool) -> None:
    """On the grid the scheduled gain is the design there; between grid speeds within 0.2 % of the design at that
    speed (measured ≤ 0.04 %), and the scheduled loop is stable on the model's linearization there."""
    policy = LQR3DPolicy(actuators, coupled)
    for v in (0.5, 1.0, 2.3, 3.0):
        np.testing.assert_allclose(policy.gain(v), policy.design(v), rtol=1e-12, atol=1e-14)
    for v in (0.55, 1.75, 2.95):
        k, d = policy.gain(v), policy.design(v)
        assert np.linalg.norm(k - d) <= 2e-3 * np.linalg.norm(d)
        a_mat, b_mat = TOWFISH3D.linearize(PARAMS, v)
        assert np.max(np.linalg.eigvals(a_mat - b_mat @ k).real) < 0.0


def test_lqr3d_schedule_refuses_bad_grids_and_speeds_outside_it() -> None:
    with pytest.raises(ValueError, match="strictly increasing"):
        LQR3DPolicy("lateral", speeds=(1.0, 1.0))
    with pytest.raises(ValueError, match="speed range"):
        LQR3DPolicy("lateral", speeds=(0.4, 1.0))
    policy = LQR3DPolicy("lateral", speeds=(1.0, 2.0))
    with pytest.raises(ValueError, match=r"speed=0.5 is outside the scheduled range \[1.0, 2.0\]"):
        policy.gain(0.5)
    exact = LQR3DPolicy("lateral", speeds=None)  # the design at each observed speed
    np.testing.assert_array_equal(exact.gain(1.75), exact.design(1.75))


# --- the model hooks and the generic period -----------------------------------------------------------------------
def test_lqr3d_batch_action_is_predict_for_batches_at_one_speed_and_at_several() -> None:
    policy = LQR3DPolicy("all")
    rng = np.random.default_rng(3)
    obs = rng.uniform(-0.3, 0.3, (16, TOWFISH3D.n_obs)).astype(np.float32)
    obs[:, 17] = 0.6  # one speed: one gain product
    np.testing.assert_allclose(policy.batch_action(obs), policy.predict(obs)[0], rtol=0, atol=1e-6)
    obs[::2, 17] = -0.4  # two speeds: predict's per-row products
    np.testing.assert_array_equal(policy.batch_action(obs), policy.predict(obs)[0])


def test_model_hooks_of_the_6dof_model_and_the_defaults() -> None:
    rates = (LIMITS.longitudinal.fin_rate_deg_s, LIMITS.rudder_rate_deg_s)
    assert TOWFISH3D.servo_rates(LIMITS) == {0: math.radians(rates[0]), 2: math.radians(rates[1])}
    assert TOWFISH3D.stops(LIMITS) == {5: LIMITS.longitudinal.rail_max, 13: 0.1}
    assert PITCH.servo_rates(PITCH.default_limits()) == {} and PITCH.stops(PITCH.default_limits()) == {}
    f = TOWFISH3D.casadi_disturbed_rhs(PARAMS)
    rng = np.random.default_rng(3)
    x, u = 0.05 * rng.standard_normal(15), 0.1 * rng.standard_normal(4)
    base = np.asarray(f(x, u, 1.5, 0.0)).ravel()
    np.testing.assert_allclose(base, dynamics3d.rhs(PARAMS, 1.5, x, u), rtol=1e-13, atol=1e-13)
    step = np.asarray(f(x, u, 1.5, 0.3)).ravel() - base
    expected = np.zeros(15)
    expected[7] = 0.3  # the cross-current moves the track relative to the water: ẏ only (docs/towfish3d.md)
    np.testing.assert_allclose(step, expected, atol=1e-13)
    g = PITCH.casadi_disturbed_rhs(PITCH.default_params())
    np.testing.assert_array_equal(
        np.asarray(g([0.1, 0.0], [0.01], 1.0, [])),
        np.asarray(PITCH.casadi_rhs(PITCH.default_params())([0.1, 0.0], [0.01], 1.0)),
    )


@pytest.mark.parametrize("speed", [0.5, 3.0])
def test_generic_period_reproduces_the_env_step_and_its_reward(speed: float) -> None:
    """The NLP's period built from casadi_rhs + the servo hook (exact clip) equals TowFish3D-v0's step (the compiled
    C period loop, a separate code path) over a random off-stop episode, its cost equals −reward, and the default
    rounded servo stays within its corner radius (1e-3 rad) in the fin angles and 1e-4 in x̃ per period."""
    env = TowFish3DEnv(speed=speed, actuators="all", kick_rate=0.0, current=0.05)
    env.reset(seed=1, options={"initial_yaw_deg": 8.0, "initial_roll_deg": -6.0})
    problem = ModelProblem(TOWFISH3D, PARAMS, LIMITS, speed, 1, "all", servo_smoothing=0.0)
    exact = period_function(problem, 0.1, 5)
    rounded = period_function(ModelProblem(TOWFISH3D, PARAMS, LIMITS, speed, 1, "all"), 0.1, 5)
    rng = np.random.default_rng(7)
    node = problem.node(env._x, np.zeros(4))
    for _ in range(30):
        a = rng.uniform(-1.0, 1.0, 4) * np.array([1.0, 0.3, 1.0, 0.3])  # the fins saturate their rate, rails stay off
        _, reward, terminated, _, info = env.step(a)
        assert not terminated and not info["rail_stop"] and not info["lateral_rail_stop"]
        s_next, cost, _, _ = exact(node, a, [0.05])
        want = problem.node(
            env._x, np.array([math.radians(info["delta_s_deg"]), 0, math.radians(info["delta_r_deg"]), 0])
        )
        np.testing.assert_allclose(np.asarray(s_next).ravel(), want, rtol=1e-9, atol=1e-11)
        assert float(cost) == pytest.approx(-reward, rel=1e-9)
        off = np.abs(np.asarray(rounded(node, a, [0.05])[0]).ravel() - want)
        assert np.max(off[15:]) < 1e-3 and np.max(off[:15]) < 1e-4
        node = want


def test_every_env_servo_ramp_is_feasible_for_the_relaxation_at_the_same_cost() -> None:
    """The relaxation's defining property (J_relax ≤ the env problem): a ramp episode of the env problem (exact
    clip), packed as servo paths, satisfies every relaxation constraint (defects, servo moves ≤ δ̇max h/2, angle
    bounds) and costs the same, and unpacking it gives back the commands where the ramp reaches them."""
    from dataclasses import replace

    ramp = ModelProblem(TOWFISH3D, PARAMS, LIMITS, 3.0, 6, "all", servo_smoothing=0.0)
    exact = ModelTranscription(ramp, {"ipopt.max_iter": 0})
    free = ModelTranscription(replace(ramp, servo_path=True), {"ipopt.max_iter": 0})
    rng = np.random.default_rng(5)
    acts = rng.uniform(-1.0, 1.0, (6, 4)) * np.array([1.0, 0.2, 1.0, 0.2])
    node0 = ramp.node(TOWFISH3D.attitude_state(10.0, 5.0, 3.0), np.zeros(4))
    nodes = exact.rollout(node0, acts)
    w_exact, w_free = exact.pack(nodes, acts), free.pack(nodes, acts)
    par = free.parameters(node0)
    assert max(free.violations(w_free, par).values()) < 1e-12
    assert np.all(w_free >= free.lbw) and np.all(w_free <= free.ubw)
    costs = (np.sum(np.asarray(tr._cost_fn(w, par))) for tr, w in ((exact, w_exact), (free, w_free)))
    assert next(costs) == pytest.approx(next(costs), rel=1e-12)
    back = free.unpack(w_free, node0)[1]
    reached = np.abs(nodes[1:, 15:] - acts[:, [0, 2]] * math.radians(25.0)) < 1e-12
    np.testing.assert_allclose(back[:, [0, 2]][reached], acts[:, [0, 2]][reached], atol=1e-12)
    np.testing.assert_array_equal(back[:, [1, 3]], acts[:, [1, 3]])


def test_disturbance_schedule_is_the_current_the_env_applies() -> None:
    env = TowFish3DEnv(speed=1.0, kick_rate=0.0, current=0.2, current_time=0.3)
    env.reset(seed=0)
    schedule = env.disturbance_schedule(8)
    seen = []
    for _ in range(8):
        seen.append(env._current_now())
        env.step(np.zeros(4))
    np.testing.assert_array_equal(schedule[:, 0], seen)
    assert seen[:3] == [0.0] * 3 and seen[3] == 0.2


# --- J* and the MPC on short episodes --------------------------------------------------------------------------------
@pytest.mark.slow
def test_optimum_on_a_short_3d_episode_is_below_the_lqr_and_replays() -> None:
    """(~40 s) J* of a 3 m/s yaw + roll start over 1.5 s: the NLP from the decoupled LQR's episode, replayed in the
    env within 0.5 % of its objective, below the LQR's J (a check that can fail: a stalled solve stays at the
    LQR); the structure of benchmarks/towfish3d_optimum.py's cases, small."""
    from towfish_env.control.optimum import Episode, model_rollout, solve_model_episode

    ep = Episode(speed=3.0, actuators="all", env_kwargs={"kick_rate": 0.0}, max_steps=15, env_id="TowFish3D-v0",
                 reset_options={"initial_yaw_deg": 15.0, "initial_roll_deg": 10.0})  # fmt: skip
    lqr = model_rollout(ep, LQR3DPolicy("all"))
    opt = solve_model_episode(ep, {"lqr": lqr.actions}, {"ipopt.max_iter": 100}, n_substeps=2)
    assert opt.j_star < 0.98 * lqr.cost
    assert math.isnan(opt.j_nlp) or opt.j_star == pytest.approx(opt.j_nlp, rel=5e-3)  # nan: the projected relaxation
    assert opt.j_relax <= opt.j_star  # the bracket: the relaxation's minimum below the achieved env trajectory
    again = model_rollout(ep, actions=opt.actions)
    assert again.cost == opt.j_star and not again.terminated and again.stop_hits == 0


def test_optimum_refuses_random_kicks() -> None:
    from towfish_env.control.optimum import Episode, model_problem

    with pytest.raises(ValueError, match=r"kick_rate=0\.1"):
        model_problem(Episode(speed=1.0, env_id="TowFish3D-v0", actuators="all", max_steps=5))


def test_model_problem_refuses_bad_fields() -> None:
    with pytest.raises(ValueError, match="n_steps must be an integer"):
        ModelProblem(TOWFISH3D, PARAMS, LIMITS, 1.0, 0, "all")
    with pytest.raises(ValueError, match="actuators='fins' is not allowed"):
        ModelProblem(TOWFISH3D, PARAMS, LIMITS, 1.0, 5, "fins")
    with pytest.raises(ValueError, match="terminal must hold"):
        ModelProblem(TOWFISH3D, PARAMS, LIMITS, 1.0, 5, "all", terminal=(1.0,))
    with pytest.raises(ValueError, match="hessian"):
        ModelTranscription(
            ModelProblem(PITCH, PITCH.default_params(), PITCH.default_limits(), 1.0, 2, "fins"), hessian="bfgs"
        )


@pytest.mark.slow
def test_mpc_on_the_6dof_model_beats_the_lqr_on_a_short_yaw_roll_start() -> None:
    """The MPC through the model interface (the servo-path relaxation, 15 periods, Riccati terminal cost) on 2 s of a
    3 m/s yaw + roll start: no solver failure, below the decoupled LQR's J. ~1 min."""
    from towfish_env.control.model_mpc import ModelMPCPolicy
    from towfish_env.control.mpc import MPCConfig
    from towfish_env.control.optimum import Episode, model_rollout

    ep = Episode(speed=3.0, actuators="all", env_kwargs={"kick_rate": 0.0}, max_steps=20, env_id="TowFish3D-v0",
                 reset_options={"initial_yaw_deg": 15.0, "initial_roll_deg": 10.0})  # fmt: skip
    cfg = MPCConfig(
        horizon=15,
        substep_budget=None,
        n_substeps=2,
        model_substeps=2,
        step_time_units=0.0,
        max_cpu_time=60.0,
        max_iter=300,  # the defaults (2 CPU s, 60 iterations) cut the first solves of the transient short
    )
    mpc = ModelMPCPolicy(TOWFISH3D, "all", config=cfg, servo_path=True)
    ro = model_rollout(ep, mpc)
    assert mpc.failures == 0 and not ro.terminated and ro.stop_hits == 0, mpc.failure_status
    assert ro.cost < model_rollout(ep, LQR3DPolicy("all")).cost
