"""The RTI linearization's size and CPU with and without CasADi's common-subexpression elimination.

    python benchmarks/bench_rti_cse.py [--speed 3]

Builds the real-time MPC's linearization function (:class:`towfish_env.control.mpc_rti.RTIProblem`)
at one speed, rebuilds it with ``{"cse": True}``, and prints the instruction counts, the time to build
the CSE'd function, the CPU per evaluation of each (thread time, mean of 200) and their largest
output difference. Prints the load average beside the timings.
"""

from __future__ import annotations

import argparse
import os
import time

import casadi as ca
import numpy as np

from towfish_env.control.mpc_rti import RTIMPCPolicy, RTIProblem


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=3.0)
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()}")
    pol = RTIMPCPolicy("both")
    lin = RTIProblem(pol.problem_spec(args.speed), pol.rti).linearize
    w = np.linspace(0.0, 0.01, lin.size1_in(0))
    par = np.linspace(0.0, 0.01, lin.size1_in(1))

    def cpu_ms(f: ca.Function, n: int = 200) -> float:
        f(w, par)
        c = time.thread_time()
        for _ in range(n):
            f(w, par)
        return (time.thread_time() - c) / n * 1e3

    t = time.perf_counter()
    wi, pi = ca.SX.sym("w", lin.size1_in(0)), ca.SX.sym("p", lin.size1_in(1))
    cse = ca.Function("towfish_rti_lin_cse", [wi, pi], lin.call([wi, pi]), {"cse": True})
    build = time.perf_counter() - t
    diff = max(float(ca.mmax(ca.fabs(a - b))) for a, b in zip(lin(w, par), cse(w, par), strict=True))
    print(f"plain: {lin.n_instructions()} instructions, {cpu_ms(lin):.2f} ms CPU per evaluation")
    print(f"cse:   {cse.n_instructions()} instructions, {cpu_ms(cse):.2f} ms CPU, built in {build:.1f} s")
    print(f"largest output difference {diff:.3g}; load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
