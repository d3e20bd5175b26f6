"""The 6-DOF MPC's first action in the linear range against the LQRs at one speed, and MPC / LQR episodes.

    nice python -u benchmarks/towfish3d_mpc_gain.py --first-action --speed 0.5 [--path-hold RHO] [--env-problem]
    nice python -u benchmarks/towfish3d_mpc_gain.py --episode --speed 0.5 --steps 150 [--terminal env]
        [--path-hold RHO] [--env-problem] [--horizon N] [--substeps N] [--tol TOL --max-iter N --cpu S]

``--first-action``: from small single-state offsets at the trim, the MPC's first command (``mpc3d:all``) against
−K x of ``lqr3d:all`` (continuous-time design), of the sampled-data design (Van Loan, the MPC's terminal cost) and
of the DARE of the env's own per-period cost (:func:`env_dare`: the linearized env period, cost on the end state
and the end-of-period applied inputs). ``--episode``: J of the MPC (and, without options, of the LQR) on ``--case``,
with J + ½ sᵀ P s (the linear cost-to-go after the episode's end). Results: docs/towfish3d.md, "MPC against the LQR
at 0.5 m/s".
"""

from __future__ import annotations

import argparse
import time

import control
import numpy as np

from towfish_env.control.model_mpc import ModelProblem
from towfish_env.control.model_mpc.nlp import period_function
from towfish_env.control.mpc3d import mpc3d_policy
from towfish_env.models.towfish3d import TOWFISH3D, LQR3DPolicy

OFFSETS = {"psi": 0.5, "phi": 0.5, "theta": 0.5}


def env_dare(speed: float, actuators: str = "all", n_substeps: int = 5, params=None, limits=None):
    """(K on the node [x̃, δ] in env actions, P) of the DARE of the env's per-period cost, linearized at the trim."""
    import casadi as ca

    params = TOWFISH3D.default_params() if params is None else params
    limits = TOWFISH3D.default_limits() if limits is None else limits
    prob = ModelProblem(TOWFISH3D, params, limits, speed, 1, actuators, dt=0.1, n_substeps=n_substeps)
    f = period_function(prob, 0.1, n_substeps)
    s, a = ca.SX.sym("s", prob.n_node), ca.SX.sym("a", prob.n_act)
    d = np.zeros(TOWFISH3D.disturbances.size)
    nxt, cost = f(s, a, d)[:2]
    z = ca.vertcat(s, a)
    lin = ca.Function("lin", [z], [ca.jacobian(nxt, s), ca.jacobian(nxt, a), ca.hessian(cost, z)[0]])
    a_d, b_d, h = (np.array(v) for v in lin(np.zeros(prob.n_node + prob.n_act)))
    n = prob.n_node
    k, p, _ = control.dlqr(a_d, b_d, h[:n, :n], h[n:, n:], h[:n, n:])
    return np.asarray(k), np.asarray(p), prob


def first_action(speed: float, path_hold: float | None = None, env_problem: bool = False) -> None:
    from towfish_env.control.model_mpc import ModelMPCPolicy
    from towfish_env.control.mpc3d import PATH_HOLD, mpc3d_config

    params, limits = TOWFISH3D.default_params(), TOWFISH3D.default_limits()
    mpc = mpc3d_policy("all")
    if env_problem or path_hold is not None:
        mpc = ModelMPCPolicy(
            TOWFISH3D, "all", params=params, config=mpc3d_config(3.0, params), servo_path=not env_problem,
            config_at=lambda v: mpc3d_config(v, params),
            path_hold=0.0 if env_problem else PATH_HOLD if path_hold is None else path_hold,
        )  # fmt: skip
    lqr = LQR3DPolicy("all")
    names = list(TOWFISH3D.state.names)
    k_env, _, prob = env_dare(speed)
    k_env1, _, _ = env_dare(speed, n_substeps=1)
    from towfish_env.control.lqr_design import lqr_design

    sd = lqr_design(params, speed, "all", dt=0.1, model=TOWFISH3D)
    high = TOWFISH3D.input_limits(limits)
    cols = list(TOWFISH3D.check_actuators("all"))
    tx = TOWFISH3D.state_scale(params, speed)
    print("inputs:", [TOWFISH3D.inputs.names[c] for c in cols])
    for name, deg in OFFSETS.items():
        x = np.zeros(TOWFISH3D.n_state)
        x[names.index(name)] = np.radians(deg)
        t0 = time.process_time()
        a_mpc = mpc.act(x, speed, np.zeros(TOWFISH3D.n_input))
        mpc.reset_episodes()
        cpu = time.process_time() - t0
        a_lqr = -(lqr.gain(speed) @ x)[cols] / high[cols]
        a_sd = -(sd.gain @ x) / high[cols]
        node = prob.node(x, np.zeros(TOWFISH3D.n_input))
        a_env = -(k_env @ node)
        a_env1 = -(k_env1 @ node)
        print(f"{name} {deg}°  (CPU {cpu:.1f} s; servo_path {mpc.servo_path}, path_hold {mpc.path_hold})")
        for label, v in (
            ("mpc", a_mpc), ("lqr3d (continuous)", a_lqr), ("sampled-data (Van Loan)", a_sd),
            ("DARE env cost, 5 sub", a_env), ("DARE env cost, 1 sub", a_env1),
        ):  # fmt: skip
            print(f"  {label:26s}", np.array2string(np.asarray(v), precision=4, suppress_small=True))
    del tx


def episode_j(
    speed: float,
    steps: int,
    horizon: int | None,
    substeps: int | None,
    max_iter: int | None,
    cpu: float | None,
    tol: float | None,
    label: str = "yaw15_roll10_pitch15",
    terminal: str = "vanloan",
    path_hold: float | None = None,
    env_problem: bool = False,
) -> None:
    import dataclasses
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from towfish3d_optimum import episode

    from towfish_env.control.model_mpc import ModelMPCPolicy
    from towfish_env.control.mpc3d import PATH_HOLD, mpc3d_config
    from towfish_env.control.optimum import model_rollout

    params = TOWFISH3D.default_params()

    def config_at(v: float):
        cfg = mpc3d_config(v, params)
        changes = {}
        if substeps is not None:
            changes.update(n_substeps=substeps, model_substeps=substeps)
        if horizon is not None:
            changes["horizon"] = horizon
        if max_iter is not None:
            changes["max_iter"] = max_iter
        if cpu is not None:
            changes["max_cpu_time"] = cpu
        if tol is not None:
            changes["tol"] = tol
        return dataclasses.replace(cfg, **changes)

    ep = episode(label, speed, steps)
    _, p_env, _ = env_dare(speed)

    def tail(node: np.ndarray) -> float:
        """The linear cost-to-go after the episode's end, ½ sᵀ P s (P of :func:`env_dare`)."""
        return 0.5 * float(node @ p_env @ node)

    if (
        horizon is None
        and substeps is None
        and max_iter is None
        and cpu is None
        and tol is None
        and terminal == "vanloan"
        and path_hold is None
        and not env_problem
    ):
        lqr = model_rollout(ep, LQR3DPolicy("all"))
        print(f"lqr3d:all J {-lqr.rewards.sum():.4f}, J + tail {-lqr.rewards.sum() + tail(lqr.nodes[-1]):.4f}")
    cfg = config_at(speed)
    mpc = ModelMPCPolicy(
        TOWFISH3D, "all", params=params, config=mpc3d_config(3.0, params), servo_path=not env_problem,
        config_at=config_at, path_hold=0.0 if env_problem else PATH_HOLD if path_hold is None else path_hold,
    )  # fmt: skip
    if terminal == "env":
        base = mpc.problem

        def problem(v: float):
            _, p_env, _ = env_dare(v, n_substeps=5)
            return dataclasses.replace(base(v), terminal=tuple(p_env.ravel().tolist()))

        mpc.problem = problem
    mpc.reset_stats()
    t0 = time.process_time()
    roll = model_rollout(ep, mpc)
    its = np.array(mpc.iterations)
    summary = (
        f"mpc horizon {cfg.horizon} substeps {cfg.n_substeps} max_iter {cfg.max_iter} cpu cap {cfg.max_cpu_time} "
        f"tol {cfg.tol} terminal {terminal} path_hold {mpc.path_hold} servo_path {mpc.servo_path}: "
        f"J {-roll.rewards.sum():.4f}"
    )
    print(
        f"{summary}, J + tail {-roll.rewards.sum() + tail(roll.nodes[-1]):.4f}, failures {mpc.failures}, solves at "
        f"max_iter {int(np.sum(its >= cfg.max_iter))}/{len(its)}, iterations median {np.median(its):.0f} max "
        f"{its.max()}, CPU {time.process_time() - t0:.0f} s"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--first-action", action="store_true")
    ap.add_argument("--speed", type=float, default=0.5)
    ap.add_argument("--episode", action="store_true")
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--case", default="yaw15_roll10_pitch15")
    ap.add_argument("--horizon", type=int)
    ap.add_argument("--substeps", type=int)
    ap.add_argument("--max-iter", type=int)
    ap.add_argument("--cpu", type=float)
    ap.add_argument("--tol", type=float)
    ap.add_argument("--terminal", choices=("vanloan", "env"), default="vanloan")
    ap.add_argument("--path-hold", type=float)
    ap.add_argument("--env-problem", action="store_true", help="the env problem (servo ramp) instead of the relaxation")
    a = ap.parse_args()
    if a.episode:
        episode_j(
            a.speed,
            a.steps,
            a.horizon,
            a.substeps,
            a.max_iter,
            a.cpu,
            a.tol,
            a.case,
            a.terminal,
            a.path_hold,
            a.env_problem,
        )
    if a.first_action:
        first_action(a.speed, a.path_hold, a.env_problem)


if __name__ == "__main__":
    main()
