"""Physics checks of the 6-DOF tow-fish (towfish_env.physics.dynamics3d), each against something independent.

* the longitudinal rows against TowFish-v1's hand-derived, numba-compiled kernel (towfish_env.physics.dynamics);
* the decoupling of the linearization at the straight tow (mirror symmetry), and the exact Jacobian against
  central differences;
* energy in the conservative limit against an energy written out here from the body's parts (hull, Lamb's
  added mass, fin strips by quadrature, the point mass's velocity by cross product, scipy's rotation for the
  potential), not from the model's mass matrix;
* mirrored lateral initial conditions and inputs give mirrored trajectories;
* linear momentum through a rail-stop impact, the angular kicks, the argument checks.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from towfish_env.envs.towfish_v1 import v1_params
from towfish_env.physics import dynamics, dynamics3d
from towfish_env.physics.dynamics3d_params import LONGITUDINAL_V1, TowFish3DLimits, TowFish3DParams
from towfish_env.physics.parameters import ActuatorLimits, lamb_coefficients

LON, LAT = list(dynamics3d.LONGITUDINAL), list(dynamics3d.LATERAL)
SPEEDS = (0.5, 1.0, 3.0)


def conservative(springs: bool = True) -> TowFish3DParams:
    """No viscous forces, no cable, no dampers (springs optional): a conservative system."""
    lon = dataclasses.replace(
        LONGITUDINAL_V1, include_viscous=False, include_cable=False, include_spring_damper=springs
    )
    return TowFish3DParams(longitudinal=lon, include_rail_damping=False)


def test_default_longitudinal_physics_is_towfish_v1s() -> None:
    assert TowFish3DParams().longitudinal == v1_params()


@pytest.mark.parametrize("speed", SPEEDS)
def test_lateral_states_zero_reproduce_towfish_v1_rhs(speed: float) -> None:
    """Forward flow (u > 0), random longitudinal states and inputs, lateral ones zero. The rudder's zero-lift drag
    is the one longitudinal term the rudder adds (to the surge row and the trim's F̄), so it is off here."""
    params = TowFish3DParams(rudder_cd0=0.0)
    v1 = v1_params()
    rng = np.random.default_rng(int(speed * 10))
    worst = 0.0
    for _ in range(20):
        xl = rng.normal(size=7) * np.array([0.5, 0.3, 0.3, 0.0, 0.3 * speed, 0.1, 0.1])
        xl[3] = speed * rng.uniform(-0.7, 0.7)
        ul = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-200, 200)])
        x = np.zeros(15)
        x[LON] = xl
        f3 = dynamics3d.rhs(params, speed, x, [ul[0], ul[1], 0.0, 0.0])
        f1 = dynamics.rhs(v1, speed, xl, ul)
        worst = max(worst, float(np.max(np.abs(f3[LON] - f1))))
        assert np.all(f3[LAT] == 0.0)
    assert worst < 1e-10, worst


def test_rudder_drag_is_what_separates_the_default_fish_from_v1_in_surge() -> None:
    """With the rudder's drag on, only the surge row differs from TowFish-v1, by the rudder's drag change over m1."""
    params = TowFish3DParams()
    speed, du = 2.0, 0.3
    x = np.zeros(15)
    x[3] = du
    diff = dynamics3d.rhs(params, speed, x)[LON] - dynamics.rhs(v1_params(), speed, x[LON])
    lon = params.longitudinal
    drag_change = params.rudder_cd0_value * params.rudder_area * 0.5 * lon.rho * (speed**2 - (speed + du) ** 2)
    dnu = np.linalg.solve(dynamics3d.mass_matrix(params, 0.0, 0.0), [drag_change, 0, 0, 0, 0, 0, 0, 0])
    expected = np.zeros(7)
    expected[[3, 4, 2, 6]] = dnu[[0, 2, 4, 6]]  # u̇, ẇ, q̇, r̈_x: the surge force through the coupled inertia
    assert np.allclose(diff, expected, atol=1e-12), (diff, expected)


@pytest.mark.parametrize("speed", SPEEDS)
def test_straight_tow_is_an_equilibrium(speed: float) -> None:
    assert np.max(np.abs(dynamics3d.rhs(TowFish3DParams(), speed, np.zeros(15)))) < 1e-12


@pytest.mark.parametrize("speed", SPEEDS)
def test_linearization_at_trim_decouples_into_longitudinal_and_lateral_blocks(speed: float) -> None:
    a_mat, b_mat = dynamics3d.linearize(TowFish3DParams(), speed)
    assert np.max(np.abs(a_mat[np.ix_(LON, LAT)])) < 1e-12
    assert np.max(np.abs(a_mat[np.ix_(LAT, LON)])) < 1e-12
    assert np.max(np.abs(b_mat[np.ix_(LON, [2, 3])])) < 1e-12
    assert np.max(np.abs(b_mat[np.ix_(LAT, [0, 1])])) < 1e-12
    # the blocks are not trivially empty: the rudder and the lateral mass act on the lateral block
    assert np.linalg.matrix_rank(np.hstack([b_mat[np.ix_(LAT, [2, 3])], a_mat[np.ix_(LAT, LAT)]])) == 8


def test_a_banked_fish_couples_the_blocks() -> None:
    """The decoupling test can fail: away from the symmetric trim (banked 10°) the blocks couple."""
    x = np.zeros(15)
    x[8] = math.radians(10.0)
    a_mat, _ = dynamics3d.linearize(TowFish3DParams(), 2.0, x=x)
    assert np.max(np.abs(a_mat[np.ix_(LON, LAT)])) > 1e-2


def test_longitudinal_block_equals_towfish_v1_linearization() -> None:
    a3, b3 = dynamics3d.linearize(TowFish3DParams(rudder_cd0=0.0), 3.0)
    a1, b1 = dynamics.linearize(v1_params(), 3.0)
    assert np.allclose(a3[np.ix_(LON, LON)], a1, rtol=1e-9, atol=1e-9)
    assert np.allclose(b3[np.ix_(LON, [0, 1])], b1, rtol=1e-9, atol=1e-9)


def test_jacobian_agrees_with_central_differences_off_trim() -> None:
    params = TowFish3DParams()
    rng = np.random.default_rng(3)
    x = rng.normal(size=15) * 0.1
    u = np.array([0.1, 20.0, -0.1, 10.0])
    a_mat, b_mat = dynamics3d.linearize(params, 1.5, x=x, u=u)
    h = 1e-6
    fd = np.column_stack(
        [
            (dynamics3d.rhs(params, 1.5, x + h * e, u) - dynamics3d.rhs(params, 1.5, x - h * e, u)) / (2 * h)
            for e in np.eye(15)
        ]
    )
    assert np.allclose(a_mat, fd, rtol=1e-6, atol=1e-6)
    fdu = np.column_stack(
        [
            (dynamics3d.rhs(params, 1.5, x, u + h * e) - dynamics3d.rhs(params, 1.5, x, u - h * e)) / (2 * h)
            for e in np.eye(4)
        ]
    )
    assert np.allclose(b_mat, fdu, rtol=1e-6, atol=1e-6)


def independent_energy(params: TowFish3DParams, x: np.ndarray) -> float:
    """Kinetic energy of each part plus the potentials, written out from the geometry (not from M(r))."""
    lon = params.longitudinal
    m, mbar, a, b, half_l = lon.mass, lon.moving_mass, lon.length / 2, lon.diameter / 2, lon.length / 2
    _b3, theta, q, u, w, rx, rxd, _y, phi, psi, v, p, r, ry, ryd = x
    lin, omega = np.array([u, v, w]), np.array([p, q, r])
    hull = 0.5 * (m - mbar) * lin @ lin + 0.5 * (m - mbar) * (
        0.4 * b * b * p * p + (a * a + b * b) / 5 * (q * q + r * r)
    )
    k1, k2, kr = lamb_coefficients(lon.fineness)
    fluid = 0.5 * (k1 * m * u * u + k2 * m * (v * v + w * w) + kr * m * (a * a + b * b) / 5 * (q * q + r * r))
    nodes, weights = np.polynomial.legendre.leggauss(8)
    factor = lon.fin_added_mass_factor * lon.rho * math.pi
    s_p = lon.tail_aspect_ratio * lon.tail_chord
    s_r = params.rudder_ar * params.rudder_chord_m
    for span, chord, normal in (
        (s_p, lon.tail_chord, lambda s: w + half_l * q + p * s),
        (s_r, params.rudder_chord_m, lambda s: v - half_l * r - p * s),
    ):
        # fins from −span to +span through the axis (starboard/port planes, upper/lower rudder fins)
        strips = span * nodes
        fluid += 0.5 * factor * (chord / 2) ** 2 * span * float(np.sum(weights * normal(strips) ** 2))
    r_m = np.array([rx, ry, lon.gamma])
    v_m = lin + np.cross(omega, r_m) + np.array([rxd, ryd, 0.0])
    point = 0.5 * mbar * v_m @ v_m
    to_earth = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
    height = -(to_earth @ r_m)[2]  # above the CB (earth z is down)
    potential = mbar * lon.gravity * height
    potential += 0.5 * (lon.spring_stiffness * rx * rx + params.lateral_spring_stiffness * ry * ry)
    return float(hull + fluid + point + potential)


def test_model_energy_equals_the_independent_energy() -> None:
    params = conservative()
    rng = np.random.default_rng(5)
    for _ in range(5):
        x = rng.normal(size=15) * 0.3
        assert independent_energy(params, x) == pytest.approx(dynamics3d.energy(params, x), rel=1e-12)


def test_energy_is_conserved_in_the_conservative_limit() -> None:
    """No drag, no cable, no dampers, no control; all six body velocities and both rails moving. RK4 at 2 ms for 10 s:
    the drift of the independent energy is < 2e-7 of it and falls ~16x when the step halves (4th order)."""
    params = conservative()
    x0 = np.zeros(15)
    x0[[1, 2, 3, 4, 5, 6]] = [0.2, 0.1, 1.0, 0.1, 0.05, 0.02]
    x0[[8, 9, 10, 11, 12, 13, 14]] = [0.3, 0.1, 0.1, 0.2, 0.1, 0.03, 0.01]
    e0 = independent_energy(params, x0)
    drifts = []
    for dt in (0.004, 0.002):
        xs = dynamics3d.simulate(params, 0.0, x0, 10.0, dt)
        drifts.append(max(abs(independent_energy(params, xi) - e0) for xi in xs[::25]) / e0)
    assert drifts[1] < 2e-7, drifts
    assert drifts[0] / drifts[1] > 6.0, drifts  # the integrator's error, not a model's


def mirror(x: np.ndarray) -> np.ndarray:
    out = np.array(x, dtype=float)
    out[..., LAT] *= -1.0
    return out


def test_mirrored_lateral_initial_conditions_give_mirrored_trajectories() -> None:
    params = TowFish3DParams()
    x0 = np.zeros(15)
    x0[[1, 3, 4]] = [0.1, 0.2, 0.05]
    x0[LAT] = [0.5, 0.2, 0.3, 0.1, 0.1, -0.1, 0.05, 0.02]
    a = dynamics3d.simulate(params, 1.0, x0, 20.0, 0.01)
    b = dynamics3d.simulate(params, 1.0, mirror(x0), 20.0, 0.01)
    assert np.max(np.abs(a - mirror(b))) < 1e-9
    assert np.max(np.abs(a[:, LAT])) > 0.1  # a real lateral motion was mirrored
    # through the env's step too: servos, mirrored rudder and lateral force, a rail stop
    limits = TowFish3DLimits()
    xa, xb = x0.copy(), mirror(x0)
    fa, fb = (0.0, 0.0), (0.0, 0.0)
    for k in range(20):
        cmd = np.array([0.1, 50.0, 0.3 * math.sin(k), 200.0])
        xa, fa, _ = dynamics3d.step(params, limits, 1.0, xa, cmd, fa)
        xb, fb, _ = dynamics3d.step(params, limits, 1.0, xb, cmd * [1, 1, -1, -1], fb)
    assert np.max(np.abs(xa - mirror(xb))) < 1e-9
    assert fa[0] == fb[0] and fa[1] == -fb[1]


def earth_momentum(params: TowFish3DParams, x: np.ndarray) -> np.ndarray:
    """Linear momentum of body + fluid + point mass in earth axes."""
    nu = x[[3, 10, 4, 11, 2, 12, 6, 14]]
    mom = dynamics3d.mass_matrix(params, x[5], x[13]) @ nu
    return Rotation.from_euler("ZYX", [x[9], x[1], x[8]]).as_matrix() @ mom[:3]


def test_rail_stop_impact_keeps_linear_momentum_and_removes_energy() -> None:
    """Conservative fish (no springs: nothing holds the mass), lateral mass thrown at its stop."""
    params = conservative(springs=False)
    limits = TowFish3DLimits(longitudinal=ActuatorLimits(rail_max=0.9))
    x = np.zeros(15)
    x[[3, 13, 14]] = [0.5, 0.09, 0.5]
    p0, e0 = earth_momentum(params, x), dynamics3d.energy(params, x)
    x1, _, hits = dynamics3d.step(params, limits, 0.0, x, np.zeros(4), dt=0.1, n_substeps=20)
    assert hits[1] and abs(x1[13]) <= limits.lateral_rail_max
    assert np.allclose(earth_momentum(params, x1), p0, rtol=1e-9, atol=1e-6)  # RK4 truncation only
    assert dynamics3d.energy(params, x1) < e0 - 1.0


def test_kicks_jump_the_rates_and_keep_the_linear_and_rail_momenta() -> None:
    params = TowFish3DParams()
    x = np.zeros(15)
    x[[5, 13]] = [0.1, 0.05]
    k = dynamics3d.kick(params, x, roll_rate=0.2, yaw_rate=-0.1)
    assert k[11] == pytest.approx(0.2) and k[12] == pytest.approx(-0.1)
    idx = [3, 10, 4, 11, 2, 12, 6, 14]
    mass = dynamics3d.mass_matrix(params, 0.1, 0.05)
    dmom = mass @ (k[idx] - x[idx])
    assert np.allclose(dmom[[0, 1, 2, 4, 6, 7]], 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"rudder_count": 1}, "rudder_count"),
        ({"fin_span_station": 2.0}, "fin_span_station"),
        ({"rudder_cd0": -1.0}, "rudder_cd0"),
    ],
)
def test_bad_parameters_name_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        TowFish3DParams(**kwargs)


def test_bad_limits_and_vectors_name_the_field() -> None:
    with pytest.raises(ValueError, match="lateral_rail_max"):
        TowFish3DLimits(lateral_rail_max=0.5)
    with pytest.raises(ValueError, match="x must have 15"):
        dynamics3d.rhs(TowFish3DParams(), 1.0, np.zeros(7))
