"""The 6-DOF tow-fish's lateral-directional dynamics: open-loop modes and the lateral LQR's responses.

    python benchmarks/towfish3d_lateral.py --eigen   # modes at 0.5 and 3 m/s, passive stability finding
    python benchmarks/towfish3d_lateral.py --lqr     # 15° yaw and 10° roll starts, with and without the lateral mass
    python benchmarks/towfish3d_lateral.py --slew    # the clipped 3 m/s yaw loop: angle limit vs slew-rate limit
    python benchmarks/towfish3d_lateral.py --step-time  # µs per single-env step, TowFish3D-v0 vs TowFish-v1

Both print markdown tables (the numbers of docs/towfish3d.md). The LQR part designs, with python-control on the
nondimensional lateral block (``control.lqr``), an independent lateral regulator for the rudder alone and for
rudder + lateral mass, and the coupled full-state LQR on all 15 states and 4 inputs; it simulates the nonlinear
6-DOF model without actuator limits (the paper's Section 3 setting) and with the env's limits (fin and rudder
±25°, 60°/s, rail stops, 200 N).
"""

from __future__ import annotations

import argparse
import math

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


def print_step_time(rounds: int = 5, steps: int = 200) -> None:
    """µs per env step of TowFish3D-v0 and TowFish-v1 (single envs, zero action), interleaved rounds, median."""
    import os
    import time

    import gymnasium as gym

    import towfish_env  # noqa: F401  (registers the envs)

    envs = {name: gym.make(name, speed=1.0).unwrapped for name in ("TowFish3D-v0", "TowFish-v1")}
    times: dict[str, list[float]] = {name: [] for name in envs}
    for env in envs.values():
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape))  # compile / build once
    for _ in range(rounds):
        for name, env in envs.items():
            env.reset(seed=0)
            action = np.zeros(env.action_space.shape)
            start = time.perf_counter()
            for _ in range(steps):
                env.step(action)
            times[name].append((time.perf_counter() - start) / steps * 1e6)
    print(f"load average {os.getloadavg()[0]:.2f}; {rounds} interleaved rounds of {steps} steps, median")
    for name, t in times.items():
        print(f"{name}: {np.median(t):.0f} µs per step (rounds: {', '.join(f'{v:.0f}' for v in t)})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--eigen", action="store_true", help="open-loop lateral-directional modes")
    parser.add_argument("--lqr", action="store_true", help="the lateral LQR's responses to a yaw and a roll start")
    parser.add_argument("--slew", action="store_true", help="the 3 m/s yaw limit cycle: angle vs slew-rate limit")
    parser.add_argument("--step-time", action="store_true", help="µs per single-env step vs TowFish-v1")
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
