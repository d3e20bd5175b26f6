"""Why the 6-DOF MPC lost to the LQR on the 3 m/s cross-current step: its relaxed servo paths, with and without the
hold to the env's ramp (docs/towfish3d.md, "The MPC and J* through the model interface").

    nice python -u benchmarks/towfish3d_mpc_servo_hold.py --first-action      # one solve per variant, ~15 s CPU each
    nice python -u benchmarks/towfish3d_mpc_servo_hold.py --solver-checks
    nice python -u benchmarks/towfish3d_mpc_servo_hold.py --sweep 0 1 10 100  # 3-s episodes, ~20 s CPU per run

``--solver-checks``: the same first action of the free-path MPC with IPOPT's ``tol`` 1e-8 instead of 1e-5, and
warm-started from its plan at the trim instead of cold (the LQR's): neither is what made its command small.
``--first-action``: from a 2 cm track offset at 3 m/s (a small signal: the servo's rate limit never binds in the env)
the MPC's first command and its plan's first-period rudder path, on the env problem (the servo ramp), on the
relaxation with free paths (ρ = 0) and held (ρ > 0), and the sampled-data LQR's. ``--sweep``: J of the MPC with each
hold ρ (and ``env`` for the env problem) on the grid's 3-s attitude start and cross-current step at 3 m/s.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from towfish_env.control.lqr_design import lqr_design
from towfish_env.control.model_mpc import ModelMPCPolicy
from towfish_env.control.mpc3d import mpc3d_config
from towfish_env.control.optimum import model_rollout
from towfish_env.models.towfish3d import TOWFISH3D

sys.path.insert(0, str(Path(__file__).resolve().parent))
import towfish3d_optimum as grid  # the grid's episodes


def policy(speed: float, hold: float | None) -> ModelMPCPolicy:
    """The grid's MPC at ``speed``; ``hold`` None: on the env problem (no relaxation)."""
    return ModelMPCPolicy(
        TOWFISH3D, "all", config=mpc3d_config(speed), servo_path=hold is not None, path_hold=hold or 0.0
    )


def first_action(speed: float, holds: list[float]) -> None:
    params, limits = TOWFISH3D.default_params(), TOWFISH3D.default_limits()
    xt = np.zeros(15)
    xt[7] = 0.01  # y / l: 2 cm
    x = xt / TOWFISH3D.state_scale(params, speed)
    design = lqr_design(params, speed, "all", dt=0.1, model=TOWFISH3D)
    lqr = -(design.gain @ xt) / TOWFISH3D.action_scale(limits, "all")
    print(f"sampled-data LQR: actions {np.round(lqr, 5)}")
    for hold in [None, *holds]:
        mpc = policy(speed, hold)
        t0 = time.process_time()
        a = mpc.act(x, speed)
        line = f"{'env problem' if hold is None else f'relaxation, hold {hold:g}'}: actions {np.round(a, 5)}"
        if hold is not None:  # the plan's rudder path over the first period (deg), from the solution kept
            tr, _ = mpc._transcription(speed)
            nodes, acts, _, _ = mpc._plans[speed]
            sol = tr.solve(tr.problem.node(x, np.zeros(4)), tr.pack(nodes, acts))
            n, half = tr.problem.n_steps, 2 * tr.problem.n_substeps
            paths = sol.w[tr.n_nodes_w + tr.n_acts_w :].reshape(n, tr.problem.n_path)
            line += f", first-period rudder path {np.round(np.degrees(paths[0, half:]), 3)} deg"
        print(f"{line} ({time.process_time() - t0:.0f} s CPU)", flush=True)


def solver_checks(speed: float) -> None:
    import dataclasses

    xt = np.zeros(15)
    xt[7] = 0.01
    x = xt / TOWFISH3D.state_scale(TOWFISH3D.default_params(), speed)
    cfg = mpc3d_config(speed)
    for label, c in (
        ("tol 1e-5", cfg),
        ("tol 1e-8", dataclasses.replace(cfg, tol=1e-8, max_iter=500, max_cpu_time=1e3)),
    ):
        mpc = ModelMPCPolicy(TOWFISH3D, "all", config=c, servo_path=True)
        cold = mpc.act(x, speed)
        mpc.reset_episodes()
        mpc.act(np.zeros(15), speed)
        warm = mpc.act(x, speed)
        print(f"free paths, {label}: cold {np.round(cold, 5)} ({mpc.iterations[0]} it), warm from the trim plan "
              f"{np.round(warm, 5)} ({mpc.iterations[-1]} it)", flush=True)  # fmt: skip


def sweep(speed: float, holds: list[str]) -> None:
    for case in ("yaw15_roll10_pitch15", "current0.1"):
        for hold in holds:
            mpc = policy(speed, None if hold == "env" else float(hold))
            t0 = time.process_time()
            ro = model_rollout(grid.episode(case, speed, 30), mpc)
            print(f"{case} {speed} m/s hold {hold}: J {ro.cost:.6g}, solve failures {mpc.failures}/30 "
                  f"({time.process_time() - t0:.0f} s CPU)", flush=True)  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--speed", type=float, default=3.0)
    parser.add_argument("--first-action", action="store_true")
    parser.add_argument("--solver-checks", action="store_true")
    parser.add_argument("--holds", type=float, nargs="+", default=[0.0, 10.0, 100.0, 1000.0])
    parser.add_argument("--sweep", nargs="+", metavar="HOLD", help="holds to run (numbers, or 'env')")
    args = parser.parse_args()
    if not (math.isfinite(args.speed) and 0.5 <= args.speed <= 3.0):
        raise SystemExit(f"--speed must be in [0.5, 3] m/s, got {args.speed}")
    if args.first_action:
        first_action(args.speed, args.holds)
    if args.solver_checks:
        solver_checks(args.speed)
    if args.sweep:
        sweep(args.speed, args.sweep)
    if not (args.first_action or args.solver_checks or args.sweep):
        parser.print_help()


if __name__ == "__main__":
    main()
