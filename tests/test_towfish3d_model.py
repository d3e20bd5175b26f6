"""The 6-DOF tow-fish on the model interface: registration, codec, the CasADi form, the generic LQR, the modes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from towfish_env.control.lqr_design import lqr_design
from towfish_env.models import TOWFISH3D, get_model, model_for_env
from towfish_env.models.towfish3d import lateral_eigen, lateral_lqr
from towfish_env.physics import dynamics3d
from towfish_env.physics.dynamics3d_params import TowFish3DLimits

LAT = list(dynamics3d.LATERAL)
LON = list(dynamics3d.LONGITUDINAL)


def test_registered_by_name_and_env() -> None:
    assert get_model("towfish3d") is TOWFISH3D
    assert model_for_env("TowFish3D-v0") is TOWFISH3D
    assert TOWFISH3D.n_state == 15 and TOWFISH3D.n_input == 4 and TOWFISH3D.n_obs == 18


def test_observation_round_trip() -> None:
    params, limits = TOWFISH3D.default_params(), TOWFISH3D.default_limits()
    rng = np.random.default_rng(0)
    x = rng.normal(size=15) * 0.1
    applied = np.array([0.2, 0.0, -0.3, 0.0])
    obs = TOWFISH3D.encode_obs(params, limits, 2.0, x, applied)
    dec = TOWFISH3D.decode_obs(params, limits, obs)
    assert np.allclose(dec.x[0], x, rtol=1e-6, atol=1e-7)
    assert dec.speed[0] == pytest.approx(2.0, rel=1e-6)
    assert dec.applied[0, 0] == pytest.approx(0.2, rel=1e-6) and dec.applied[0, 2] == pytest.approx(-0.3, rel=1e-6)


def test_casadi_rhs_is_the_model_rhs() -> None:
    params = TOWFISH3D.default_params()
    f = TOWFISH3D.casadi_rhs(params)
    x = np.random.default_rng(1).normal(size=15) * 0.1
    u = np.array([0.1, 30.0, -0.1, 20.0])
    assert np.allclose(np.asarray(f(x, u, 1.7)).ravel(), TOWFISH3D.rhs(params, 1.7, x, u), rtol=1e-12, atol=1e-12)


def test_full_state_lqr_gain_is_block_diagonal() -> None:
    """The coupled LQR on all 15 states and 4 inputs equals the two independent designs: exact decoupling."""
    design = lqr_design(TOWFISH3D.default_params(), 3.0, "all", model=TOWFISH3D)
    k = design.gain
    assert np.max(np.abs(k[np.ix_([0, 1], LAT)])) < 1e-8 * np.max(np.abs(k))
    assert np.max(np.abs(k[np.ix_([2, 3], LON)])) < 1e-8 * np.max(np.abs(k))
    assert np.all(design.poles.real < 0)


def test_step_clips_inputs_and_keeps_the_rail_on_its_stops() -> None:
    """200 N (the clipped 1e4 N) against the 5 kN/m spring would hold the mass at 0.04 m: a 0.02 m stop stops it."""
    params, limits = TOWFISH3D.default_params(), TowFish3DLimits(lateral_rail_max=0.02)
    x = np.zeros(15)
    applied = (0.0, 0.0)
    for _ in range(30):
        x = TOWFISH3D.step(params, limits, 1.0, x, [1.0, 0.0, 1.0, 1e4], applied=applied)
        applied = TOWFISH3D.last_applied
        assert abs(x[13]) <= limits.lateral_rail_max
    assert applied[1] == pytest.approx(math.radians(limits.rudder_max_deg))
    assert TOWFISH3D.last_hits[1]


@pytest.mark.parametrize("speed", [0.5, 3.0])
def test_towed_fish_is_passively_stable_laterally(speed: float) -> None:
    """docs/towfish3d.md's finding: every lateral-directional mode decays at both speeds (slowest pinned)."""
    modes = lateral_eigen(TOWFISH3D.default_params(), speed)
    slowest = max(m["eigenvalue"].real for m in modes)
    assert slowest < 0
    assert slowest == pytest.approx({0.5: -0.00845, 3.0: -0.01664}[speed], rel=2e-3)


def roll_cost(speed: float, inputs: tuple[int, ...]) -> float:
    """J of the lateral LQR from a 10° roll start, 60 s on the nonlinear model without limits."""
    params = TOWFISH3D.default_params()
    gain = lateral_lqr(speed, inputs)
    xs = dynamics3d.simulate(params, speed, TOWFISH3D.attitude_state(roll_deg=10.0), 60.0, 0.02, gain)
    xt = xs * TOWFISH3D.state_scale(params, speed)
    ut = -(xs @ gain.T) * TOWFISH3D.input_scale(params, speed)
    stage = 0.5 * (xt**2 @ np.asarray(TOWFISH3D.default_q) + ut**2 @ np.asarray(TOWFISH3D.default_r))
    return float(np.sum(0.5 * (stage[1:] + stage[:-1])) * 0.02 / TOWFISH3D.time_scale(params, speed))


def test_the_rudder_has_no_roll_authority_the_lateral_mass_has() -> None:
    """Upper and lower rudder fins cancel in roll: at trim δR moves no roll acceleration, u_y does."""
    _, b_mat = TOWFISH3D.linearize(TOWFISH3D.default_params(), 1.0)
    assert abs(b_mat[11, 2]) < 1e-12 * np.max(np.abs(b_mat[:, 2]))
    assert abs(b_mat[11, 3]) > 1e-3


@pytest.mark.parametrize("speed, most", [(0.5, 0.3), (3.0, 0.05)])
def test_lateral_mass_cuts_the_roll_cost(speed: float, most: float) -> None:
    """docs/towfish3d.md: from a 10° roll start the lateral LQR with the mass costs < 30 % (0.5 m/s) and < 5 % (3 m/s)
    of the rudder-only LQR (which is the passive fish: the rudder cannot roll it)."""
    assert roll_cost(speed, (2, 3)) < most * roll_cost(speed, (2,))


@pytest.mark.slow
def test_generic_mpc_runs_on_the_6dof_model() -> None:
    """The generic MPC through casadi_rhs alone (no hand-copied model): a 15° starboard heading error gets full
    port rudder (δR < 0 turns the nose to port). ~30 s to build the NLP."""
    from towfish_env.control.model_mpc import ModelMPCPolicy

    params, limits = TOWFISH3D.default_params(), TOWFISH3D.default_limits()
    obs = TOWFISH3D.encode_obs(params, limits, 1.0, TOWFISH3D.attitude_state(yaw_deg=15.0), np.zeros(4))
    action, _ = ModelMPCPolicy(TOWFISH3D, actuators="lateral", horizon=10).predict(obs)
    assert np.all(np.isfinite(action)) and action.shape == (2,)
    assert action[0] < -0.9
