"""The 6-DOF tow-fish's lateral-directional dynamics: open-loop modes and the lateral LQR's responses.

    python benchmarks/towfish3d_lateral.py --eigen   # modes at 0.5 and 3 m/s, passive stability finding
    python benchmarks/towfish3d_lateral.py --lqr     # 15° yaw and 10° roll starts, with and without the lateral mass

Both print markdown tables (the numbers of docs/towfish3d.md). The LQR part designs, with python-control on the
nondimensional lateral block (``control.lqr``), an independent lateral regulator for the rudder alone and for
rudder + lateral mass, and the coupled full-state LQR on all 15 states and 4 inputs; it simulates the nonlinear
6-DOF model without actuator limits (the paper's Section 3 setting) and with the env's limits (fin and rudder
±25°, 60°/s, rail stops, 200 N).
"""

from __future__ import annotations

import argparse

import numpy as np

from towfish_env.models.towfish3d import TOWFISH3D, lateral_eigen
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


def lateral_lqr(speed: float, inputs: tuple[int, ...]) -> np.ndarray:
    """The independent lateral LQR: u = −K x on the lateral block only, K (4, 15) with zero longitudinal columns."""
    import control

    params = TOWFISH3D.default_params()
    a_nd, b_nd = TOWFISH3D.nondimensional_linearization(params, speed)
    lat = list(dynamics3d.LATERAL)
    q = np.diag(np.asarray(TOWFISH3D.default_q)[lat])
    r = np.diag(np.asarray(TOWFISH3D.default_r)[list(inputs)])
    k_nd, _, _ = control.lqr(a_nd[np.ix_(lat, lat)], b_nd[np.ix_(lat, list(inputs))], q, r)
    return _to_physical(params, speed, k_nd, lat, inputs)


def coupled_lqr(speed: float, inputs: tuple[int, ...]) -> np.ndarray:
    """The coupled full-state LQR on all 15 states and ``inputs`` (the longitudinal ones too)."""
    import control

    params = TOWFISH3D.default_params()
    a_nd, b_nd = TOWFISH3D.nondimensional_linearization(params, speed)
    k_nd, _, _ = control.lqr(
        a_nd,
        b_nd[:, list(inputs)],
        np.diag(TOWFISH3D.default_q),
        np.diag(np.asarray(TOWFISH3D.default_r)[list(inputs)]),
    )
    return _to_physical(params, speed, k_nd, list(range(15)), inputs)


def _to_physical(params, speed: float, k_nd: np.ndarray, states: list[int], inputs: tuple[int, ...]) -> np.ndarray:
    tx = TOWFISH3D.state_scale(params, speed)
    tu = TOWFISH3D.input_scale(params, speed)
    gain = np.zeros((4, 15))
    gain[np.ix_(list(inputs), states)] = k_nd * tx[states][None, :] / tu[list(inputs)][:, None]
    return gain


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--eigen", action="store_true", help="open-loop lateral-directional modes")
    args = parser.parse_args()
    if args.eigen:
        print_eigen()
    else:
        parser.print_help()


if __name__ == "__main__":
    main()
