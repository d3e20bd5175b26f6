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
def test_from_its_steady_state_the_rotated_economic_mpc_holds_it_and_the_trim_terminal_mpc_leaves_it() -> None:
    """From the economic steady state under a known 0.1 m/s current (rudder and lateral mass, 5 periods, 2 RK4
    sub-steps, the env problem): with the terminal cost about it and its multiplier (``economic="rotated"``: the
    rotated stage cost is stationary there) the plan holds it and commands the steady action; with the terminal
    cost about the trim (which the current makes unreachable) the plan leaves it."""
    from towfish_env.control.mpc import MPCConfig

    cfg = MPCConfig(horizon=5, substep_budget=None, n_substeps=2, model_substeps=2, step_time_units=0.0,
                    max_cpu_time=60.0, tol=1e-10)  # fmt: skip
    known = np.full((50, 1), CURRENT)
    m = TOWFISH3D
    out = {}
    for economic in (False, "rotated"):
        mpc = ModelMPCPolicy(m, "lateral", config=cfg, known_disturbances=known, economic=economic)
        tr, _ = mpc._transcription(SPEED)
        st = SteadyStateSolver(tr.ramp_step, tr.problem)(np.array([CURRENT]))
        assert st.success
        tx = m.state_scale(mpc.params, SPEED)
        applied = np.zeros(m.n_input)
        applied[2] = st.node[m.n_state]  # the rudder: the lateral set's one servo
        action = mpc.act(st.node[: m.n_state] / tx, SPEED, applied)
        out[economic] = (action, np.max(np.abs(mpc._plans[SPEED][0] - st.node)), st)
    action, drift, st = out["rotated"]
    assert drift < 1e-5
    np.testing.assert_allclose(action, st.action, atol=1e-5)
    assert out[False][1] > 100 * max(drift, 1e-6)


def test_period_weights_scale_each_period_and_the_terminal_cost() -> None:
    """``period_weights``: the objective is Σ w_k cost_k + w_N · terminal, the unweighted one at w = 1 (a random
    decision vector of a 3-period lateral problem with a terminal cost)."""
    import casadi as ca

    from towfish_env.control.model_mpc import ModelTranscription

    m = TOWFISH3D
    n, nn = 3, 15 + 1
    s_mat = np.eye(nn)
    kw = dict(dt=0.1, n_substeps=1, terminal=tuple(s_mat.ravel().tolist()))
    base = ModelProblem(m, m.default_params(), m.default_limits(), SPEED, n, "lateral", **kw)
    plain = ModelTranscription(base)
    weighted = ModelTranscription(ModelProblem(m, m.default_params(), m.default_limits(), SPEED, n, "lateral",
                                               period_weights=True, **kw))  # fmt: skip
    rng = np.random.default_rng(0)
    w = rng.normal(scale=0.01, size=plain.w.numel())
    node0 = rng.normal(scale=0.01, size=nn)
    f_plain = float(ca.Function("f", [plain.w, plain.par], [plain.objective])(w, plain.parameters(node0)))
    f_w = ca.Function("f", [weighted.w, weighted.par], [weighted.objective])
    costs = np.array(plain._cost_fn(w, plain.parameters(node0))).ravel()
    terminal = f_plain - costs.sum()
    assert terminal > 0.0
    assert float(f_w(w, weighted.parameters(node0))) == pytest.approx(f_plain, rel=1e-12)
    weights = np.array([1.0, 0.5, 1e-6, 0.0])
    expected = costs @ weights[:n] + 0.0 * terminal
    assert float(f_w(w, weighted.parameters(node0, weights=weights))) == pytest.approx(expected, rel=1e-10)
    with pytest.raises(ValueError, match="period_weights"):
        plain.parameters(node0, weights=weights)
