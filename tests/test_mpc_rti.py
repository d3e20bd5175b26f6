"""Real-time MPC (warm-started SQP on the IPOPT MPC's NLP): the same J, inside the same limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from towfish_env.control import optimum
from towfish_env.control.mpc import MPCConfig, MPCPolicy
from towfish_env.control.mpc_rti import RTIConfig, RTIMPCPolicy
from towfish_env.physics.parameters import ActuatorLimits, TowFishParams

LIMITS = {"fin_max_deg": 25.0, "fin_rate_deg_s": 60.0, "rail_max": 0.25, "force_max": 200.0}


def test_rti_problem_is_the_ipopt_mpcs():
    """One source: the RTI builds the very ProblemSpec the IPOPT MPC solves."""
    rti, ipopt = RTIMPCPolicy(), MPCPolicy()
    for speed in (0.5, 3.0):
        assert rti.problem_spec(speed) == ipopt.problem_spec(speed)
    assert rti.config == MPCConfig() and rti.name == "mpc:both:rti"


def test_bad_config_is_one_line():
    with pytest.raises(ValueError, match="qp_solver"):
        RTIConfig(qp_solver="gurobi")
    with pytest.raises(ValueError, match="max_sqp"):
        RTIConfig(max_sqp=0)
    with pytest.raises(ValueError, match="cold_start"):
        RTIConfig(cold_start="lqr")
    with pytest.raises(TypeError, match="RTIConfig"):
        RTIMPCPolicy(config=MPCConfig())
    with pytest.raises(ValueError, match="actuators"):
        RTIMPCPolicy(actuators="wings")


@pytest.mark.slow
@pytest.mark.parametrize(
    ("speed", "kicks", "options", "seed"),
    [
        (3.0, 0.0, {"initial_pitch_deg": 15.0}, 20000),
        (3.0, 0.0, {"initial_pitch_deg": 5.0}, 24000),  # near trim: fin commands chattered without the LM term
        (0.5, 0.1, {"initial_pitch_deg": 15.0}, 22001),
    ],
    ids=["pitch15_3ms", "pitch5_3ms", "pitch15_kicks_0.5ms"],
)
def test_rti_matches_ipopt_j_within_one_percent(speed, kicks, options, seed):
    ep = optimum.Episode(
        speed=speed, env_kwargs={**LIMITS, "kick_rate": kicks, "kick_std_deg_s": 10.0}, reset_options=options,
        seed=seed, max_steps=40,
    )  # fmt: skip
    rti = RTIMPCPolicy()
    ro_rti = optimum.rollout(ep, rti)
    ro_ipopt = optimum.rollout(ep, MPCPolicy())
    assert rti.failures == 0 and not ro_rti.terminated and ro_rti.rail_hits == 0
    assert sum(rti.cold_steps) == 1  # one IPOPT solve at the episode's start, RTI after it
    assert ro_rti.cost <= 1.01 * ro_ipopt.cost
    assert ro_rti.cost >= 0.98 * ro_ipopt.cost  # same problem: not better by more than solver noise
    r1 = ro_rti.nodes[:, 5] * TowFishParams().length
    assert np.max(np.abs(r1)) <= ActuatorLimits().rail_max * (1 - rti.config.rail_margin) + 1e-3
    assert np.max(np.abs(np.diff(ro_rti.nodes[:, 7]))) <= math.radians(60.0) * 0.1 + 1e-6


def test_rti_steps_an_episode_from_its_warm_starts():
    """A short 0.5 m/s episode (the smaller horizon problem): the IPOPT cold start, then real-time
    iterations from the shifted plan (the path an evaluation takes: act -> warm guess -> pack ->
    solve); actions finite and in range, no failure, the plan matched at every warm step. Refuses
    an offset-free disturbance."""
    import gymnasium as gym

    policy = RTIMPCPolicy("both")
    env = gym.make("TowFish-v0", speed=0.5, actuators="both", initial_pitch_deg=10.0, **LIMITS)
    obs, _ = env.reset(seed=0)
    for _ in range(4):
        action = policy.predict(obs)[0]
        assert action.shape == (2,) and np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
        obs, *_ = env.step(action)
    env.close()
    assert policy.failures == 0 and policy.cold_steps == [True, False, False, False]
    with pytest.raises(ValueError, match="dist must be None"):
        policy.problem(0.5).solve(np.zeros(8), np.zeros(policy.problem(0.5).tr.w.numel()), dist=np.zeros(2))
