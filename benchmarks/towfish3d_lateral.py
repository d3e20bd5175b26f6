"""The 6-DOF tow-fish's lateral-directional dynamics: open-loop modes and the lateral LQR's responses.

    python benchmarks/towfish3d_lateral.py --eigen   # modes at 0.5 and 3 m/s, passive stability finding
    python benchmarks/towfish3d_lateral.py --lqr     # 15° yaw and 10° roll starts, with and without the lateral mass
    python benchmarks/towfish3d_lateral.py --slew    # the clipped 3 m/s yaw loop: angle limit vs slew-rate limit
    python benchmarks/towfish3d_lateral.py --step-time  # µs per env step, single and N = 256, vs TowFish-v1

Both print markdown tables (the numbers of docs/towfish3d.md). The LQR part designs, with python-control on the
nondimensional lateral block (``control.lqr``), an independent lateral regulator for the rudder alone and for
rudder + lateral mass, and the coupled full-state LQR on all 15 states and 4 inputs; it simulates the nonlinear
6-DOF model without actuator limits (the paper's Section 3 setting) and with the env's limits (fin and rudder
±25°, 60°/s, rail stops, 200 N).
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from towfish_env.models.towfish3d import TOWFISH3D, coupled_lqr, lateral_eigen, lateral_lqr
from towfish_env.physics import dynamics3d

SPEEDS = (0.5, 3.0)


def print_eigen() -> None:
    params = TOWFISH3D.default_params()
    print("Lateral-directional modes at the straight-tow trim (default TowFish3DParams), slowest first:")
    for speed in SPEEDS:
        modes = lateral_eigen(params, speed)
        print(f"\nV̄ = {speed} m/s\n\n| eigenvalue (1/s) | damping ratio | dominant state |\n|---|---|---|")
        for m in modes:
            lam = m["eigenvalue"]
            if lam.imag < 0:
                continue  # printed with its conjugate
            text = f"{lam.real:.4g} ± {lam.imag:.4g}j" if lam.imag else f"{lam.real:.4g}"
            print(f"| {text} | {m['damping']:.3f} | {m['dominant']} |")
        worst = max(m["eigenvalue"].real for m in modes)
        verdict = "passively stable: every lateral mode decays" if worst < 0 else "NOT passively stable"
        print(f"\nslowest real part {worst:.4g} /s: {verdict}")


DESIGNS = {
    "rudder (lateral LQR)": ("lateral", (2,)),
    "rudder + lateral mass (lateral LQR)": ("lateral", (2, 3)),
    "all four (coupled full-state LQR)": ("coupled", (0, 1, 2, 3)),
    "passive": ("passive", ()),
}
STARTS = {"15° yaw": {"yaw_deg": 15.0}, "10° roll": {"roll_deg": 10.0}}
T_END = 60.0


def gain_for(kind: str, speed: float, inputs: tuple[int, ...]) -> np.ndarray:
    if kind == "lateral":
        return lateral_lqr(speed, inputs)
    if kind == "coupled":
        return coupled_lqr(speed, inputs)
    return np.zeros((4, 15))


def response(speed: float, gain: np.ndarray, x0: np.ndarray, limited: bool, dt: float = 0.1) -> dict[str, float]:
    """J (the model's cost, nondimensional), settling of the disturbed angle, peaks; unlimited: RK4 at 10 ms on the
    free model with u = −K x; limited: the env's step (servos, clipping, stops) with u = −K x every 0.1 s."""
    params, limits = TOWFISH3D.default_params(), TOWFISH3D.default_limits()
    if limited:
        xs, us = [x0], []
        x, applied = x0.copy(), (0.0, 0.0)
        high = TOWFISH3D.input_limits(limits)
        for _ in range(round(T_END / dt)):
            u = np.clip(-gain @ x, -high, high)
            x = TOWFISH3D.step(params, limits, speed, x, u, dt=dt, applied=applied)
            applied = TOWFISH3D.last_applied
            us.append([applied[0], u[1], applied[1], u[3]])
            xs.append(x)
        xs, us = np.array(xs), np.array([*us, us[-1]])
        step = dt
    else:
        step = 0.01
        xs = dynamics3d.simulate(params, speed, x0, T_END, step, gain)
        us = -xs @ gain.T
    tx, tu = TOWFISH3D.state_scale(params, speed), TOWFISH3D.input_scale(params, speed)
    q, r = np.asarray(TOWFISH3D.default_q), np.asarray(TOWFISH3D.default_r)
    xt, ut = xs * tx, us * tu
    stage = 0.5 * (np.sum(q * xt * xt, axis=1) + np.sum(r * ut * ut, axis=1))
    cost = float(np.sum(0.5 * (stage[1:] + stage[:-1])) * step / TOWFISH3D.time_scale(params, speed))
    angle = 9 if x0[9] != 0 else 8
    big = np.nonzero(np.abs(xs[:, angle]) > 0.02 * abs(x0[angle]))[0]
    settle = (big[-1] + 1) * step if big.size else 0.0
    return {
        "J": cost,
        "settle": settle if settle < T_END else math.inf,
        "rudder": math.degrees(float(np.max(np.abs(us[:, 2])))),
        "force": float(np.max(np.abs(us[:, 3]))),
        "ry": float(np.max(np.abs(xs[:, 13]))),
        "other": math.degrees(float(np.max(np.abs(xs[:, 8 if angle == 9 else 9])))),
    }


def print_lqr() -> None:
    print("Lateral LQR responses, 60 s, nonlinear 6-DOF model (J: the model's nondimensional cost, Q = 1000 on")
    print("depth, pitch, y, roll, heading, R = 100 per fin angle, 1 per rail force; settling: the disturbed")
    print("angle within 2 % of its start for good)")
    for limited in (False, True):
        title = "env limits (±25°, 60°/s servos, 200 N, rail stops; u every 0.1 s)" if limited else "no limits"
        print(f"\n### {title}\n")
        head = "| V̄ (m/s) | start | design | J | settling (s) | peak δR (°) | peak u_y (N) | peak r_y (m) |"
        print(head + " peak other angle (°) |")
        print("|---:|---|---|---:|---:|---:|---:|---:|---:|")
        for speed in SPEEDS:
            for start, angles in STARTS.items():
                x0 = TOWFISH3D.attitude_state(**angles)
                for name, (kind, inputs) in DESIGNS.items():
                    m = response(speed, gain_for(kind, speed, inputs), x0, limited)
                    print(
                        f"| {speed:g} | {start} | {name} | {m['J']:.3f} | {m['settle']:.1f} | {m['rudder']:.1f} "
                        f"| {m['force']:.1f} | {m['ry']:.3f} | {m['other']:.2f} |"
                    )


def print_slew() -> None:
    """Which limit makes the clipped rudder-only yaw LQR cycle at 3 m/s: the heading amplitude over the last 10 s."""
    from towfish_env.physics.dynamics3d_params import TowFish3DLimits

    params = TOWFISH3D.default_params()
    gain = lateral_lqr(3.0, (2,))
    print("| rudder limit (°) | rudder slew limit (°/s) | heading amplitude, last 10 s of 60 (°) |\n|---:|---:|---:|")
    for max_deg, rate in ((25.0, 60.0), (25.0, 1e4), (89.0, 60.0), (89.0, 1e4)):
        limits = TowFish3DLimits(rudder_max_deg=max_deg, rudder_rate_deg_s=rate)
        high = TOWFISH3D.input_limits(limits)
        x, applied, tail = TOWFISH3D.attitude_state(yaw_deg=15.0), (0.0, 0.0), []
        for k in range(600):
            x = TOWFISH3D.step(params, limits, 3.0, x, np.clip(-gain @ x, -high, high), applied=applied)
            applied = TOWFISH3D.last_applied
            if k >= 500:
                tail.append(abs(x[9]))
        print(f"| {max_deg:g} | {rate:g} | {math.degrees(max(tail)):.3g} |")


def print_step_time(rounds: int = 11, steps: int = 200, num_envs: int = 256, vector_steps: int = 20) -> None:
    """µs per env step of TowFish3D-v0 and TowFish-v1 (zero action, speed 1 m/s), single envs and the natively
    batched vector envs at ``num_envs``, all four interleaved round by round; median of the rounds."""
    import os
    import time

    import gymnasium as gym

    import towfish_env  # noqa: F401  (registers the envs)

    names = ("TowFish3D-v0", "TowFish-v1")
    cases: dict[str, tuple[Any, int, int]] = {}
    for name in names:
        cases[f"{name} single"] = (gym.make(name, speed=1.0).unwrapped, 1, steps)
    for name in names:
        vec = gym.make_vec(name, num_envs=num_envs, vectorization_mode="vector_entry_point", speed=1.0)
        cases[f"{name} N={num_envs}"] = (vec, num_envs, vector_steps)
    for env, _n, _k in cases.values():
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape))  # compile / build once
    template = cases[f"TowFish3D-v0 N={num_envs}"][0].unwrapped.template
    rows = np.zeros((num_envs, dynamics3d.N_PERIOD_IN))
    rows[:, :15] = TOWFISH3D.attitude_state(yaw_deg=15.0, roll_deg=10.0)
    rows[:, 21:23] = 1.0  # servo rates (rad/s)
    rows[:, 23], rows[:, 24] = 1.0, template.params.tow_force(1.0)
    rows[:, 26:28], rows[:, 28] = (0.25, 0.1), 0.1
    periods = {  # the physics alone: the compiled loop on N rows, CasADi's interpreter on one
        f"TowFish3D period alone, compiled, N={num_envs}": (rows, True, vector_steps, num_envs),
        "TowFish3D period alone, CasADi interpreter, 1 row": (rows[:1], False, 10, 1),
    }
    for r, compiled, _k, _n in periods.values():
        dynamics3d.period_batch(template.params, r, 5, compiled)  # build once
    times: dict[str, list[float]] = {case: [] for case in (*cases, *periods)}
    load = [os.getloadavg()[0]]
    for _ in range(rounds):
        for case, (env, n, k) in cases.items():
            env.reset(seed=0)
            action = np.zeros(env.action_space.shape)
            start = time.perf_counter()
            for _ in range(k):
                env.step(action)
            times[case].append((time.perf_counter() - start) / (k * n) * 1e6)
        for case, (r, compiled, k, n) in periods.items():
            start = time.perf_counter()
            for _ in range(k):
                dynamics3d.period_batch(template.params, r, 5, compiled)
            times[case].append((time.perf_counter() - start) / (k * n) * 1e6)
        load.append(os.getloadavg()[0])
    print(
        f"load average (1 min) {min(load):.2f} to {max(load):.2f}; {rounds} interleaved rounds, median µs per env step"
    )
    print("\n| case | µs per env step | rounds |\n|---|---:|---|")
    for case, t in times.items():
        print(f"| {case} | {np.median(t):.2f} | {', '.join(f'{v:.2f}' for v in t)} |")
    print()
    for label in ("single", f"N={num_envs}"):
        pairs = np.array(times[f"TowFish3D-v0 {label}"]) / np.array(times[f"TowFish-v1 {label}"])
        print(
            f"TowFish3D-v0 / TowFish-v1, {label}: {np.median(pairs):.2f}x (median of the rounds' ratios; "
            f"rounds {', '.join(f'{v:.2f}' for v in pairs)})"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--eigen", action="store_true", help="open-loop lateral-directional modes")
    parser.add_argument("--lqr", action="store_true", help="the lateral LQR's responses to a yaw and a roll start")
    parser.add_argument("--slew", action="store_true", help="the 3 m/s yaw limit cycle: angle vs slew-rate limit")
    parser.add_argument("--step-time", action="store_true", help="µs per env step, single and N=256, vs TowFish-v1")
    args = parser.parse_args()
    if args.eigen:
        print_eigen()
    if args.lqr:
        print_lqr()
    if args.slew:
        print_slew()
    if args.step_time:
        print_step_time()
    if not (args.eigen or args.lqr or args.slew or args.step_time):
        parser.print_help()


if __name__ == "__main__":
    main()
