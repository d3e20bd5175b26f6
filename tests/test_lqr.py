"""LQR design, gain schedule, saturation-aware variant and the SB3-shaped policy."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import control
import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg

import towfish_env  # noqa: F401
from towfish_env.control import lqr
from towfish_env.control.lqr import LQRPolicy
from towfish_env.physics import dynamics
from towfish_env.physics.parameters import ActuatorLimits, TowFishParams
from towfish_env.physics.simulate import linear_state_feedback, simulate

PARAMS = TowFishParams()


def test_paper_weights_are_the_env_reward_weights():
    env = gym.make("TowFish-v0").unwrapped
    np.testing.assert_array_equal(env.q_diag, lqr.PAPER_Q)
    np.testing.assert_array_equal(env.r_diag, lqr.PAPER_R)


@pytest.mark.parametrize("module", ["lqr", "lqr_design", "lqr_lowgain", "lqr_schedule"])
def test_lqr_modules_import_no_gymnasium_or_sb3(module):
    tree = ast.parse((Path(lqr.__file__).parent / f"{module}.py").read_text())
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert not {m.split(".")[0] for m in imported} & {"gymnasium", "gym", "stable_baselines3", "torch"}
    # Only the physics below: no env module (towfish, vector, env_kernel) and nothing from agents.
    assert not {m for m in imported if m.startswith("towfish_env.")} - {
        "towfish_env.physics.dynamics",
        "towfish_env.models",
        "towfish_env.physics.parameters",
        "towfish_env.control.lqr_design",
        "towfish_env.control.lqr_lowgain",
        "towfish_env.control.lqr_schedule",
    }


@pytest.mark.parametrize("speed", [0.5, 1.3, 3.0])
@pytest.mark.parametrize("actuators", ["fins", "mass", "both"])
def test_gain_matches_scipy_care_and_riccati_residual(speed, actuators):
    k = lqr.lqr_gain(PARAMS, speed, actuators)
    np.testing.assert_allclose(k, lqr.care_gain(PARAMS, speed, actuators), rtol=1e-6, atol=1e-9)
    # Independent of both solvers: S solves ÃᵀS + SÃ − S B̃ R⁻¹ B̃ᵀ S + Q = 0 and K̃ = R⁻¹B̃ᵀS.
    d = lqr.lqr_design(PARAMS, speed, actuators)
    a_nd, b_nd = dynamics.nondimensional_linearization(PARAMS, speed)
    b = b_nd[:, list(lqr.ACTUATOR_INPUTS[actuators])]
    s = d.riccati
    residual = a_nd.T @ s + s @ a_nd - s @ b @ np.linalg.solve(d.r, b.T @ s) + d.q
    assert np.max(np.abs(residual)) < 1e-6 * np.max(np.abs(s))
    np.testing.assert_allclose(d.gain_nd, np.linalg.solve(d.r, b.T @ s), rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("speed", [0.5, 3.0])
def test_physical_gain_gives_the_design_poles(speed):
    """K converted to physical units closes the physical linearization with the designed poles."""
    a_mat, b_mat = dynamics.linearize(PARAMS, speed)
    d = lqr.lqr_design(PARAMS, speed, "both")
    poles = np.linalg.eigvals(a_mat - b_mat @ d.gain)
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(d.poles), rtol=1e-6)
    assert np.max(poles.real) < 0


def test_sign_convention_nose_up_pitch_commands_nose_down_fin():
    k = lqr.lqr_gain(PARAMS, 2.0, "fins")
    x = np.zeros(7)
    x[1] = math.radians(5)
    assert -(k @ x)[0] > 0  # positive δS pitches the nose down


def test_nonlinear_cost_matches_riccati_prediction_for_small_pitch():
    """½ x̃0ᵀ S x̃0 is the optimal cost (3): the nonlinear model must reproduce it for a 1° release."""
    for speed in (0.5, 3.0):
        d = lqr.lqr_design(PARAMS, speed, "both")
        x0 = lqr.design_state(PARAMS, 1.0)
        traj = simulate(PARAMS, speed, linear_state_feedback(d.gain, (0, 1)), x0, 60.0, dt=0.005, n_substeps=1)
        x0_nd = dynamics.to_nondimensional(PARAMS, speed, x0)
        predicted = 0.5 * x0_nd @ d.riccati @ x0_nd
        assert traj.total_cost == pytest.approx(predicted, rel=0.02)


def test_riccati_failure_is_a_clear_error():
    with pytest.raises(lqr.RiccatiError, match="no stabilizing solution"):
        lqr.solve_lqr(np.eye(2), np.zeros((2, 1)), np.eye(2), np.eye(1), "unstable, no input")
    with pytest.raises(lqr.RiccatiError, match="positive definite"):
        lqr.lqr_design(PARAMS, 1.0, "fins", r=(-1.0, 1.0))
    with pytest.raises(ValueError, match="actuators='wings'"):
        lqr.lqr_gain(PARAMS, 1.0, "wings")
    with pytest.raises(ValueError, match=r"speed=5\.0"):
        lqr.lqr_gain(PARAMS, 5.0, "both")
    with pytest.raises(ValueError, match="q must be 7"):
        lqr.lqr_gain(PARAMS, 1.0, "both", q=(1.0, 2.0))


@pytest.mark.parametrize("actuators", ["fins", "mass", "both"])
def test_gain_schedule_interpolates_close_to_direct_and_stabilizes(actuators):
    schedule = lqr.GainSchedule(PARAMS, actuators)
    for speed in (0.73, 1.37, 2.61):  # off the 0.1 m/s grid
        direct = lqr.lqr_gain(PARAMS, speed, actuators)
        interp = schedule(speed)
        rel = np.max(np.abs(interp - direct), axis=1) / np.max(np.abs(direct), axis=1)
        assert np.all(rel < 2e-3), rel
        a_mat, b_mat = dynamics.linearize(PARAMS, speed)
        b = b_mat[:, list(lqr.ACTUATOR_INPUTS[actuators])]
        assert np.max(np.linalg.eigvals(a_mat - b @ interp).real) < 0
    batch = schedule(np.array([0.73, 2.61]))
    np.testing.assert_allclose(batch[1], schedule(2.61))
    with pytest.raises(ValueError, match="outside the scheduled range"):
        schedule(3.2)


def test_continuous_gain_is_unstable_at_the_env_rate_and_sampled_design_fixes_it():
    """A finding that shapes the policy: at 3 m/s the paper's gain held for 0.1 s is unstable."""
    speed, dt = 3.0, 0.1
    a_mat, b_mat = dynamics.linearize(PARAMS, speed)
    sysd = control.c2d(control.ss(a_mat, b_mat[:, :1], np.eye(7), 0), dt)
    k_cont = lqr.lqr_gain(PARAMS, speed, "fins")
    assert np.max(np.abs(np.linalg.eigvals(sysd.A - sysd.B @ k_cont))) > 1.0
    k_samp = lqr.lqr_gain(PARAMS, speed, "fins", dt=dt)
    assert np.max(np.abs(np.linalg.eigvals(sysd.A - sysd.B @ k_samp))) < 1.0
    # As the period shrinks the sampled-data design tends to the continuous one.
    np.testing.assert_allclose(lqr.lqr_gain(PARAMS, speed, "fins", dt=1e-3), k_cont, rtol=2e-2, atol=1e-3)


def test_van_loan_discretization_matches_expm():
    a_nd, b_nd = dynamics.nondimensional_linearization(PARAMS, 1.0)
    ad, bd, qd, rd, nd = lqr.van_loan(a_nd, b_nd, np.diag(lqr.PAPER_Q), np.diag(lqr.PAPER_R), 0.05)
    big = scipy.linalg.expm(np.block([[a_nd, b_nd], [np.zeros((2, 9))]]) * 0.05)
    np.testing.assert_allclose(ad, big[:7, :7], atol=1e-12)
    np.testing.assert_allclose(bd, big[:7, 7:], atol=1e-12)
    assert np.all(np.linalg.eigvalsh(np.block([[qd, nd], [nd.T, rd]])) > -1e-10)


@pytest.mark.parametrize("speed", [0.5, 3.0])
def test_lowgain_design_keeps_the_linear_response_inside_the_limits(speed):
    limits = ActuatorLimits()
    r, rate_w = lqr.saturation_aware_weights(PARAMS, speed, "both", limits, dt=0.1)
    assert rate_w is not None and np.all(r >= np.array(lqr.PAPER_R))
    d = lqr.lqr_design(PARAMS, speed, "both", r=r, dt=0.1, fin_rate_weight=rate_w)
    peaks = lqr.linear_peaks(PARAMS, d, lqr.design_state(PARAMS, 15.0))
    assert peaks["fin"] <= math.radians(limits.fin_max_deg)
    assert peaks["fin_rate"] <= math.radians(limits.fin_rate_deg_s)
    assert peaks["force"] <= limits.force_max
    assert peaks["rail"] <= limits.rail_max
    # ... and the unconstrained design does not: the tuning is doing something.
    free = lqr.linear_peaks(PARAMS, lqr.lqr_design(PARAMS, speed, "both", dt=0.1), lqr.design_state(PARAMS, 15.0))
    assert free["fin"] > math.radians(limits.fin_max_deg) or free["force"] > limits.force_max


# ----------------------------------------------------------------------------------------------
# The policy
# ----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def clipped_both():
    return LQRPolicy(actuators="both", variant="clipped")


def test_policy_contract(clipped_both):
    pol = clipped_both
    assert set(LQRPolicy.variants) == {"clipped", "lowgain"} and lqr.DEFAULT_VARIANT in LQRPolicy.variants
    assert pol.name == "lqr:both:clipped"
    env = gym.make("TowFish-v0", speed=1.2, actuators="both", kick_rate=0.0)
    obs, _ = env.reset(seed=0, options={"initial_pitch_deg": 3.0})
    action, state = pol.predict(obs, state=None, episode_start=None, deterministic=True)
    assert state is None and action.shape == (2,) and action.dtype == np.float32
    assert env.action_space.contains(action)
    # Unclipped for a small pitch: the action is −K(V̄) x scaled by the limits.
    x = obs[:7].astype(float) / dynamics.state_scale(PARAMS, 1.2)
    k = lqr.lqr_gain(PARAMS, 1.2, "both", dt=0.1)
    expected = -(k @ x) / np.array([math.radians(25.0), 200.0])
    np.testing.assert_allclose(action, np.clip(expected, -1, 1), rtol=2e-3, atol=2e-4)
    batch = np.stack([obs, obs * np.array([1, 2, 1, 1, 1, 1, 1, 1, 0], dtype=np.float32)])
    actions, _ = pol.predict(batch)
    assert actions.shape == (2, 2) and actions.dtype == np.float32
    np.testing.assert_allclose(actions[0], action)
    np.testing.assert_allclose(actions[1], pol.predict(batch[1])[0])
    with pytest.raises(ValueError, match=r"shape \(9,\)"):
        pol.predict(np.zeros(7))


def test_policy_from_spec():
    assert LQRPolicy.from_spec("lqr").name == f"lqr:both:{lqr.DEFAULT_VARIANT}"
    assert LQRPolicy.from_spec("lqr:fins:clipped").name == "lqr:fins:clipped"
    with pytest.raises(ValueError, match="variant='fast'"):
        LQRPolicy.from_spec("lqr:both:fast")
    with pytest.raises(ValueError, match="actuators='wings'"):
        LQRPolicy(actuators="wings")


def _episode(policy, speed, actuators, **env_kwargs):
    env = gym.make("TowFish-v0", speed=speed, actuators=actuators, kick_rate=0.0, **env_kwargs)
    obs, _ = env.reset(seed=0, options={"initial_pitch_deg": 15.0})
    cost = 0.0
    while True:
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        cost += info["cost"]
        if terminated or truncated:
            return cost, terminated, info


def test_saturation_aware_baseline_regulates_where_clipped_lqr_fails():
    """Under the env's limits at 3 m/s the clipped LQR falls into a fin rate-limit oscillation;
    the default (lowgain) design regulates with a cost close to the unconstrained paper case."""
    clipped = _episode(LQRPolicy("fins", "clipped"), 3.0, "fins")
    lowgain = _episode(LQRPolicy("fins", "lowgain"), 3.0, "fins")
    assert clipped[0] > 1000.0
    assert not lowgain[1] and lowgain[0] < 50.0 and abs(lowgain[2]["theta_deg"]) < 0.1
    # Without the rate limit the clipped LQR is fine: the rate limit is the culprit.
    no_rate = _episode(LQRPolicy("fins", "clipped"), 3.0, "fins", fin_rate_deg_s=None)
    assert not no_rate[1] and no_rate[0] < 50.0


def test_lowgain_policy_batches_over_speeds():
    pol = LQRPolicy(actuators="both", variant="lowgain")
    assert pol.schedule.fin_state
    obs = np.zeros((3, 9), dtype=np.float32)
    obs[:, 1] = 0.1
    obs[:, 7] = 0.2
    obs[:, 8] = [-1.0, 0.1, 1.0]
    actions, _ = pol.predict(obs)
    assert actions.shape == (3, 2) and np.all(np.abs(actions) <= 1)
    for i in range(3):
        np.testing.assert_allclose(actions[i], pol.predict(obs[i])[0], rtol=1e-6)


def test_remembered_gains_and_scales_are_the_computed_ones_bit_for_bit():
    """The one-call memo of the gain schedule and of the model's speed scales returns what a fresh
    computation does, for repeated, alternating and batched speeds, and copies (a caller's write
    does not reach the next call)."""
    from towfish_env.control.lqr_schedule import GainSchedule

    sched, fresh = GainSchedule(actuators="both"), GainSchedule(actuators="both")
    for v in (3.0, 3.0, 0.5, 3.0, np.array([0.5, 3.0, 1.2]), np.array([0.5, 3.0, 1.2]), 1.2):
        got = sched(v)
        fresh._memo = None
        want = fresh(v)
        assert got.shape == want.shape and np.array_equal(got, want)
        got[...] = np.nan  # a caller scribbling on its copy
    assert np.all(np.isfinite(sched(1.2)))
    model = sched.model
    tx, _tu = model.scales_over_speeds(sched.params, np.array([0.5, 3.0]))
    tx[...] = 0.0
    tx2, tu2 = model.scales_over_speeds(sched.params, np.array([0.5, 3.0]))
    assert np.array_equal(tx2[1], model.state_scale(sched.params, 3.0))
    assert np.array_equal(tu2[0], model.input_scale(sched.params, 0.5))
