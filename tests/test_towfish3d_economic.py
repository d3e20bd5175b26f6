"""The 6-DOF MPC's economic terminal cost under a cross-current: the steady state it is about
(:class:`towfish_env.control.model_mpc.SteadyStateSolver`) against the env's compiled period, and the MPC that holds
it against the one whose terminal cost is about the trim (docs/towfish3d.md)."""

from __future__ import annotations

import numpy as np
import pytest

from towfish_env.control.model_mpc import ModelMPCPolicy, ModelProblem, SteadyStateSolver, period_function
from towfish_env.models.towfish3d import TOWFISH3D
from towfish_env.physics import dynamics3d

SPEED, CURRENT = 3.0, 0.1


def _steady(actuators: str = "all", n_substeps: int = 5):
    m = TOWFISH3D
    params, limits = m.default_params(), m.default_limits()
    problem = ModelProblem(m, params, limits, SPEED, 1, actuators, dt=0.1, n_substeps=n_substeps)
    return problem, SteadyStateSolver(period_function(problem, 0.1, n_substeps), problem)


def test_the_economic_steady_state_under_a_current_is_an_equilibrium_of_the_env_period() -> None:
    """The steady state under 0.1 m/s, held in the env's compiled period (dynamics3d.step_batch: generated C, not
    the CasADi graph the solver saw) for 2 s, stays put; its cost per period is the env's −reward there; at no
    current it is the trim at zero cost; under the current it is a crab into it (heading to port, −ψ: the current
    flows to starboard) that costs more than nothing and less than holding the trim's heading."""
    m = TOWFISH3D
    problem, solve = _steady()
    params, limits = problem.params, problem.limits
    zero = solve(np.zeros(1))
    assert zero.success and np.max(np.abs(zero.node)) < 1e-9 and abs(zero.cost) < 1e-12
    st = solve(np.array([CURRENT]))
    assert st.success
    tx = m.state_scale(params, SPEED)
    x = st.node[: m.n_state] / tx
    applied = np.array([st.node[m.n_state], st.node[m.n_state + 1]])
    u = st.action * m.action_scale(limits, "all")
    psi = x[dynamics3d.STATE_NAMES.index("psi")]
    assert np.radians(-5.0) < psi < np.radians(-0.5)
    xs = x.copy()
    for _ in range(20):
        out, app, hits = dynamics3d.step_batch(params, limits, SPEED, xs[None], u[None], applied[None], 0.1, 5, CURRENT)
        xs, applied = out[0], app[0]
        assert not np.any(hits)
    np.testing.assert_allclose(xs * tx, st.node[: m.n_state], atol=1e-7)
    env_cost = 0.5 * 0.1 / m.time_scale(params, SPEED) * (
        np.sum(m.default_q * (xs * tx) ** 2) + np.sum(m.default_r * (np.array([app[0, 0], u[1], app[0, 1], u[3]])
                                                                      * m.input_scale(params, SPEED)) ** 2)
    )  # fmt: skip
    assert env_cost == pytest.approx(st.cost, rel=1e-6)
    assert st.cost > 0.0


def test_a_terminal_target_needs_a_terminal_weight_and_a_target_problem() -> None:
    m = TOWFISH3D
    with pytest.raises(ValueError, match="terminal_target"):
        ModelProblem(m, m.default_params(), m.default_limits(), SPEED, 2, "lateral", terminal_target=True)


@pytest.mark.slow
def test_from_the_steady_state_the_economic_mpc_holds_it_and_the_trim_terminal_mpc_leaves_it() -> None:
    """From the economic steady state under a known 0.1 m/s current (rudder and lateral mass, 5 periods, 2 RK4
    sub-steps, the env problem): the MPC with the economic terminal cost plans to stay there (its cost-to-go is
    stationary at it) and commands the steady action; with the terminal cost about the trim it plans away from it
    (toward the trim it cannot hold), the behaviour the economic target removes."""
    from towfish_env.control.mpc import MPCConfig

    cfg = MPCConfig(horizon=5, substep_budget=None, n_substeps=2, model_substeps=2, step_time_units=0.0,
                    max_cpu_time=60.0, tol=1e-10)  # fmt: skip
    known = np.full((50, 1), CURRENT)
    plans = {}
    for economic in (False, True):
        mpc = ModelMPCPolicy(TOWFISH3D, "lateral", config=cfg, known_disturbances=known, economic=economic)
        tr, _ = mpc._transcription(SPEED)
        st = SteadyStateSolver(tr.ramp_step, tr.problem)(np.array([CURRENT]))
        assert st.success
        m = TOWFISH3D
        tx = m.state_scale(mpc.params, SPEED)
        applied = np.zeros(m.n_input)
        applied[2] = st.node[m.n_state]  # the rudder: the lateral set's one servo
        action = mpc.act(st.node[: m.n_state] / tx, SPEED, applied)
        nodes = mpc._plans[SPEED][0]
        plans[economic] = (action, np.max(np.abs(nodes - st.node)), st)
    action, drift, st = plans[True]
    assert drift < 1e-5
    np.testing.assert_allclose(action, st.action, atol=1e-5)
    _, drift_trim, _ = plans[False]
    assert drift_trim > 100 * max(drift, 1e-6)


def test_the_current_economic_spec_is_the_estimating_mpc_with_the_economic_terminal_cost() -> None:
    from towfish_agents.evaluation.controllers import make_mpc3d
    from towfish_agents.evaluation.specs import resolve_policy

    policy = resolve_policy("mpc3d:all:current-economic")
    assert policy.name == "mpc3d:all:current-economic" and policy.economic and policy.estimate_disturbances
    assert policy.problem(3.0).terminal_target
    plain = resolve_policy("mpc3d:all:current")
    assert not plain.economic and not plain.problem(3.0).terminal_target and plain.name == "mpc3d:all:current"
    with pytest.raises(ValueError, match="current-economic"):
        make_mpc3d("all", "economic")
