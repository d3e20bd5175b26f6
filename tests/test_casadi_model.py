"""The CasADi evaluation of the physics kernel equals the compiled kernel (same source)."""

from __future__ import annotations

import numpy as np
import pytest

from towfish_env.physics import casadi_model, dynamics
from towfish_env.physics.parameters import PAPER_Q, PAPER_R, ActuatorLimits, TowFishParams

VARIANTS = {"consistent": TowFishParams(), "as_printed": TowFishParams(as_printed=True)}
VARIANTS["biased"] = TowFishParams(  # the asymmetries' kernel terms, evaluated by CasADi too
    cg_offset_x=0.004, cg_offset_z=-0.005, net_weight=3.0, fin_zero_offset_deg=0.7, pitch_moment_bias=-0.002
)


def random_state(rng: np.random.Generator) -> np.ndarray:
    """A state off the rail stops, forward flow, pitch within ±40°."""
    return np.array(
        [
            rng.uniform(-2, 2),
            rng.uniform(-0.7, 0.7),
            rng.uniform(-1, 1),
            rng.uniform(-0.3, 0.3),
            rng.uniform(-0.5, 0.5),
            rng.uniform(-0.24, 0.24),
            rng.uniform(-0.5, 0.5),
        ]
    )


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_casadi_rhs_equals_compiled_rhs(variant):
    params = VARIANTS[variant]
    f = casadi_model.rhs_function(params)
    p = dynamics.pack_parameters(params)
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(200):
        x = random_state(rng)
        u = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-300, 300)])
        speed = rng.uniform(0.5, 3.0)
        fbar = params.tow_force(speed)
        ref = dynamics.rhs_compiled(x, speed, fbar, u[0], u[1], p, False)
        got = np.array(f(x, u, speed, fbar)).ravel()
        scale = np.maximum(np.abs(ref), 1e-12 * np.max(np.abs(ref)))
        worst = max(worst, float(np.max(np.abs(got - ref) / scale)))
    assert worst <= 1e-12


@pytest.mark.parametrize("variant", sorted(VARIANTS))
@pytest.mark.parametrize("speed", [0.5, 3.0])
def test_casadi_jacobians_equal_complex_step(variant, speed):
    params = VARIANTS[variant]
    rng = np.random.default_rng(5)
    for x, u in [(None, None), (random_state(rng), np.array([0.2, -80.0]))]:
        a_ref, b_ref = dynamics.linearize(params, speed, x, u)
        a_mat, b_mat = casadi_model.jacobians(params, speed, x, u)
        np.testing.assert_allclose(a_mat, a_ref, rtol=1e-11, atol=1e-11 * np.max(np.abs(a_ref)))
        np.testing.assert_allclose(b_mat, b_ref, rtol=1e-11, atol=1e-11 * np.max(np.abs(b_ref)))


@pytest.mark.parametrize(
    "limits",
    [ActuatorLimits(), ActuatorLimits(fin_servo_tau=0.1), ActuatorLimits(fin_rate_deg_s=None, rail_max=0.9)],
    ids=["default", "servo_lag", "no_rate_limit"],
)
def test_casadi_control_period_equals_step_batch(limits):
    """Fin update (rate limit, lag), RK4 sub-steps, kick and trapezoidal cost as the env's kernel."""
    params = TowFishParams()
    rng = np.random.default_rng(2)
    for speed in (0.5, 2.0):
        step = casadi_model.step_function(params, limits, speed)
        scale = dynamics.state_scale(params, speed)
        p = dynamics.pack_parameters(params, limits)
        for _ in range(20):
            x = random_state(rng) * 0.5
            delta, cmd = rng.uniform(-0.43, 0.43, 2)
            force, jump = rng.uniform(-200, 200), rng.normal(0, 0.2)
            states = x[None].copy()
            states[0, 2] += jump
            deltas, cost, hits = np.array([delta]), np.zeros(1), np.zeros(1)
            dynamics.step_batch(
                states, deltas, np.array([speed]), np.array([params.tow_force(speed)]), np.array([cmd]),
                np.array([force]), p, params.mass, 0.1, 5, np.array(PAPER_Q), np.array(PAPER_R), cost, hits,
            )  # fmt: skip
            assert hits[0] == 0.0
            xs_next, d_next, c, r1 = (np.array(v).ravel() for v in step(x * scale, delta, cmd, force, jump))
            np.testing.assert_allclose(xs_next / scale, states[0], rtol=1e-12, atol=1e-14)
            assert d_next[0] == pytest.approx(deltas[0], abs=1e-15)
            assert c[0] == pytest.approx(cost[0], rel=1e-12)
            assert r1[-1] == pytest.approx(states[0, 5], abs=1e-14)


@pytest.mark.parametrize("servo_tau", [0.0, 0.1], ids=["ramp", "servo_lag"])
def test_casadi_control_period_equals_step_batch_v1(servo_tau):
    """TowFish-v1's closed-form fin servo (the sub-step split where the rate limit stops binding),
    fin added mass, nose-aft cable and the kick's angular impulse, as the compiled kernel."""
    from towfish_env.envs.towfish_v1 import v1_limits, v1_params

    params, limits = v1_params(), v1_limits(fin_servo_tau=servo_tau)
    rng = np.random.default_rng(4)
    for speed in (0.5, 2.0):
        steps = {mode: casadi_model.step_function(params, limits, speed, fin_mode=mode) for mode in ("exact", "smooth")}
        scale = dynamics.state_scale(params, speed)
        p = dynamics.pack_parameters(params, limits)
        for _ in range(20):
            x = random_state(rng) * 0.5
            delta, cmd = rng.uniform(-0.43, 0.43, 2)
            force, jump = rng.uniform(-200, 200), rng.normal(0, 0.2)
            states = x[None].copy()
            dynamics.apply_kick(states[0], jump, p)
            deltas, cost, hits = np.array([delta]), np.zeros(1), np.zeros(1)
            dynamics.step_batch(
                states, deltas, np.array([speed]), np.array([params.tow_force(speed)]), np.array([cmd]),
                np.array([force]), p, params.mass, 0.1, 5, np.array(PAPER_Q), np.array(PAPER_R), cost, hits,
            )  # fmt: skip
            assert hits[0] == 0.0
            xs_next, d_next, c, r1 = (np.array(v).ravel() for v in steps["exact"](x * scale, delta, cmd, force, jump))
            np.testing.assert_allclose(xs_next / scale, states[0], rtol=1e-11, atol=1e-13)
            assert d_next[0] == pytest.approx(deltas[0], abs=1e-14)
            assert c[0] == pytest.approx(cost[0], rel=1e-11)
            assert r1[-1] == pytest.approx(states[0, 5], abs=1e-13)
            # the rounded clip stays within its corner radius of the env's servo
            _, d_s, c_s, _ = (np.array(v).ravel() for v in steps["smooth"](x * scale, delta, cmd, force, jump))
            assert abs(d_s[0] - deltas[0]) <= casadi_model.SMOOTHING * np.radians(60.0) * 0.02
            assert c_s[0] == pytest.approx(cost[0], rel=5e-3)
