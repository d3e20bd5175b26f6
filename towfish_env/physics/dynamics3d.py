r"""6-DOF tow-fish dynamics: the longitudinal fish of TowFish-v1 with a rudder and a moving mass on two rails.

Frames and states
    Body frame at the centre of buoyancy (CB): 1 forward along the axis, 2 starboard, 3 down (Fossen's
    convention). Earth frame: x along the tow, y starboard, z down. Euler angles (φ, θ, ψ) zyx. State::

        x = [b3, θ, q, u − V̄, w, r_x, ṙ_x  |  y, φ, ψ, v, p, r, r_y, ṙ_y]
              (longitudinal, TowFish-v1's order) (lateral-directional)

    b3 depth (m, + down), y lateral offset of the CB from the depressor's track (m, + starboard),
    (u, v, w) and (p, q, r) body velocities relative to the water (m/s, rad/s), (r_x, r_y) the moving mass's
    position on its rails (m). Inputs ``u = [δS, u_x, δR, u_y]``: stern-plane angle (rad, + trailing edge
    down: nose down), longitudinal rail force (N), rudder angle (rad, + makes the tail go to port: nose to
    starboard, ψ increasing) and lateral rail force (N, + starboard).

Mechanics (derived from the kinetic energy, not from the longitudinal rows)
    Generalized velocity ν = (u, v, w, p, q, r, ṙ_x, ṙ_y). Kinetic energy of hull + fluid + point mass::

        T = ½ νᵀ D ν + ½ m̄ |v + Ω × r_m + (ṙ_x, ṙ_y, 0)|²,   r_m = (r_x, r_y, γ)

    D: the uniform hull (m − m̄, CG at the CB) with its inertias, Lamb's added mass of the spheroid
    (X, Y = Z, M = N, K = 0) and the fins' strip-theory added mass: ½ Z_f (w + (l/2) q)² for the planes,
    ½ Y_f (v − (l/2) r)² for the rudder, and the roll term ½ (Z_f s_p² + Y_f s_r²)/3 p² (fins rooted on
    the axis at x = −l/2). The equations are Kirchhoff's for the body and Lagrange's for the rails,
    with P = ∂T/∂v, Π = ∂T/∂Ω, p_r = ∂T/∂ṙ::

        Ṗ = P × Ω + F,   Π̇ = Π × Ω + P × v + τ,   ṗ_r − ∂T/∂r = Q_r

    i.e. M(r) ν̇ = [P × Ω; Π × Ω + P × v; ∂T/∂r] − Ṁ ν + τ_ext with M = ∂²T/∂ν² (Fossen's
    M ν̇ + C(ν) ν + D(ν) ν + g(η) = τ, the Coriolis and centripetal terms C(ν)ν of the body, the fluid and
    the moving mass all coming from the momenta). CasADi differentiates T symbolically (:func:`_model`);
    the energy test checks the result against an energy written out separately.

External forces (F, τ about the CB, Q_r on the rails)
    * gravity: neutral buoyancy, so only the point mass's weight m̄ g ẑ at r_m acts (ẑ = (−sθ, cθ sφ, cθ cφ)
      the earth's down axis in body axes): τ = r_m × m̄ g ẑ (the roll and pitch restoring moment of the
      CG below the CB, γ = 0.125 m), Q_r = m̄ g (ẑ_1, ẑ_2) (the mass slides to the low side);
    * rails: Q_x = u_x − k r_x − b ṙ_x, Q_y = u_y − k_y r_y − b_y ṙ_y (internal: no force on the hull);
    * cable: constant magnitude F̄ at the nose (l/2, 0, 0) toward the depressor's nominal position, L + l/2
      ahead of the CB's trim position on the track at the trim depth: the earth-frame direction
      (L + (l/2)(1 − cψ cθ), −y − (l/2) sψ cθ, −(b3 − (l/2) sθ)) (TowFish-v1's nose-aft geometry; reach L
      without ``cable_nose_aft``), rotated into body axes — its lateral component pulls the fish back to
      the track and yaws its nose toward the depressor;
    * hull: lift and drag of the total angle of attack α_t between the flow and the axis (a body of
      revolution: the force lies in the plane of the flow and the axis), the paper's coefficients:
      F = −½ρS[(C_D0 + ε C_Lα² α_t²) V (u, v, w) + C_Lα (α_t/sin α_t)(−(v² + w²), u v, u w)], no moment
      (the paper's T_body = 0: the Munk moment is in the added mass). With v = 0 it is the paper's 2-D
      form with α = atan2(w, u);
    * fins, each its own 2-D lifting surface at its spanwise centre of pressure (the paper's lift/drag
      with its fin angle): the planes (±y_cp, starboard and port, S_t/2 each) see the normal velocity
      w + (l/2) q (``tail_pitch_damping``) ± p y_cp (``fin_roll_damping``) and the angle δS; the rudder
      fins (upper z = −z_cp and lower z = +z_cp, S_r/2 each) see v − (l/2) r ∓ p z_cp and δR. Chordwise
      velocity u for all (the ∓ r y_cp of a plane's chordwise speed and each fin's spanwise flow are left
      out). In reversed flow (u < 0) a fin's angle is atan(normal/u), the angle to the stream arriving at its
      trailing edge (TowFish-v1 uses atan2 there, ±π): mirror symmetric, so a fin with no normal velocity makes
      no lift. The longitudinal model agrees with TowFish-v1 in forward flow.

Cross-current
    A uniform lateral current v_c (earth frame) adds v_c to ẏ and nothing else: the velocities are relative
    to the water, and a neutrally buoyant body (mass = displaced mass) is carried by a uniformly
    accelerating stream without a relative-velocity jump, so a current step only moves the depressor's
    track relative to the water. The depressor itself is held on the track.

Coefficients (all from :class:`~towfish_env.physics.dynamics3d_params.TowFish3DParams`; values in docs/towfish3d.md)
    * from its ``longitudinal`` TowFishParams (TowFish-v1's; sources in that class and docs/model.md): l (m), d (m),
      ρ (kg/m³), g (m/s²), m = ρ·volume and m̄ (kg), γ (m), k (N/m), b (N·s/m), L (m); Lamb's added mass X, Z (kg)
      and M (kg·m²) (Lamb §373); hull S = πd²/4 (m²), C_D0 (Hoerner 1965), C_Lα (1/rad, Hoerner 1985 / Prestero
      2001), ε (-); stern planes S_t (m²), C_Lα (1/rad, Helmbold), ε = 1/(π e AR), C_D0 (NACA 0012, Abbott & von
      Doenhoff), Z_f (kg, strip theory, Newman 1977 table 4.1);
    * its own: the hull's inertias (2/5) b² (m − m̄) and (a² + b²)/5 (m − m̄) (kg·m², uniform spheroid), Y = Z and
      N = M, K = 0 (body of revolution); the rudder's S_r (m²), C_Lα, ε, C_D0 (the planes' sources), Y_f (kg, the
      same strip theory); the fins' roll added inertia (Z_f s_p² + Y_f s_r²)/3 (kg·m², strips about the axis); the
      spanwise centres of pressure y_cp, z_cp (m, half span: a constant-chord fin's centroid); k_y (N/m), b_y
      (N·s/m) (the paper's rail).

Rail stops: resting on a stop and pushed outward, the constraint force holding the mass there is solved
(both rails at once if both are on stops; activity from the unconstrained acceleration); a mass past a stop
is put back and stopped by a perfectly plastic impact that keeps the body momenta (P, Π) (:func:`step`).
A held mass's acceleration is set to exactly 0 (its round-off would flip the stop test inside a sub-step).

Evaluation: a control period (:func:`step`, :func:`step_batch` for n envs) runs CasADi-generated C for one RK4
sub-step and the rail impacts inside a C loop over envs and sub-steps (:func:`period_batch`), compiled once into
:func:`cache_dir` and named by the SHA-256 of source, flags and CPU; without a C compiler, CasADi's interpreter
evaluates the same expressions (:func:`_period`), with a one-line warning.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import itertools
import math
import os
import platform
import shutil
import subprocess
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from towfish_env.physics.dynamics3d_params import TowFish3DLimits, TowFish3DParams

__all__ = [
    "INPUT_NAMES",
    "INPUT_UNITS",
    "LATERAL",
    "LONGITUDINAL",
    "N_INPUT",
    "N_STATE",
    "STATE_NAMES",
    "STATE_UNITS",
    "TowFish3DLimits",
    "TowFish3DParams",
    "casadi_rhs_function",
    "energy",
    "kick",
    "kick_batch",
    "linearize",
    "mass_matrix",
    "rhs",
    "simulate",
    "step",
]

STATE_NAMES = ("b3", "theta", "q", "du", "w", "rx", "rx_dot", "y", "phi", "psi", "v", "p", "r", "ry", "ry_dot")
STATE_UNITS = ("m", "rad", "rad/s", "m/s", "m/s", "m", "m/s", "m", "rad", "rad", "m/s", "rad/s", "rad/s", "m", "m/s")
INPUT_NAMES = ("delta_s", "u_x", "delta_r", "u_y")
INPUT_UNITS = ("rad", "N", "rad", "N")
N_STATE = 15
N_INPUT = 4
LONGITUDINAL = tuple(range(7))
"""State indices of the longitudinal block (TowFish-v1's state, same order)."""
LATERAL = tuple(range(7, 15))
"""State indices of the lateral-directional block."""
_NU = (3, 10, 4, 11, 2, 12, 6, 14)
"""State indices of ν = (u − V̄, v, w, p, q, r, ṙ_x, ṙ_y)."""


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _kinetic_energy(params: TowFish3DParams, nu, rx, ry):
    """T(ν, r) as a CasADi expression (the module docstring's formula)."""
    lon = params.longitudinal
    half_l = 0.5 * lon.length
    mh = params.hull_mass
    ixx, iyy, izz = params.hull_inertia
    xa, ya, za, ka, ma, na = params.hull_added_mass
    zf, yf = lon.fin_added_mass, params.rudder_added_mass
    u, v, w, p, q, r, rxd, ryd = (nu[i] for i in range(8))
    diag = (mh + xa) * u * u + (mh + ya) * v * v + (mh + za) * w * w
    diag += (ixx + ka + params.fin_roll_added_inertia) * p * p + (iyy + ma) * q * q + (izz + na) * r * r
    fins = zf * (w + half_l * q) ** 2 + yf * (v - half_l * r) ** 2
    omega = [p, q, r]
    vm = [a + b for a, b in zip([u, v, w], _cross(omega, [rx, ry, lon.gamma]), strict=True)]
    vm = [vm[0] + rxd, vm[1] + ryd, vm[2]]
    point = lon.moving_mass * (vm[0] * vm[0] + vm[1] * vm[1] + vm[2] * vm[2])
    return 0.5 * (diag + fins + point)


def _fin(ca, rho, area, cla, cd0, eps, u, normal, angle):
    """Chordwise and normal force (N) of a fin of ``area`` seeing chordwise ``u`` and normal velocity ``normal``."""
    speed2 = u * u + normal * normal
    speed = ca.sqrt(speed2 + 1e-300)
    # angle of attack: the paper's atan2 in forward flow; in reversed flow (u < 0) the angle to the stream arriving at
    # the trailing edge, atan(normal/u) = atan2(−normal, −u) in (−π/2, π/2), so zero normal velocity gives zero lift
    # (mirror symmetric); one atan2 for both cases (the exact same operation in forward flow)
    alpha = ca.atan2(ca.if_else(u < 0.0, -normal, normal), ca.fabs(u))
    cl = cla * (alpha + angle)
    qs = 0.5 * rho * speed2 * area
    drag = -(cd0 + eps * cl * cl) * qs
    lift = -cl * qs
    return (u * drag - normal * lift) / speed, (normal * drag + u * lift) / speed


def _hull_force(ca, lon, u, v, w):
    """Lift and drag of the hull at the total angle of attack (module docstring), body axes (N)."""
    cross2 = v * v + w * w
    speed2 = u * u + cross2 + 1e-300
    speed = ca.sqrt(speed2)
    s2 = cross2 / speed2  # sin² α_t
    cos_t = u / speed
    small = ca.logic_and(s2 < 1e-8, cos_t > 0.0)
    s2_safe = ca.if_else(s2 < 1e-8, 1e-8, s2)
    k_series = 1.0 + s2 / 6.0 + 3.0 * s2 * s2 / 40.0  # α_t / sin α_t = asin(σ)/σ, error O(σ⁶)
    k_exact = ca.atan2(ca.sqrt(s2_safe), cos_t) / ca.sqrt(s2_safe)
    k = ca.if_else(small, k_series, k_exact)
    alpha2 = k * k * s2
    half_rho_s = 0.5 * lon.rho * lon.body_area
    cla = lon.body_lift_slope
    drag = (lon.body_cd0 + lon.body_epsilon * cla * cla * alpha2) * speed
    f1 = -half_rho_s * (drag * u - cla * k * cross2)
    f2 = -half_rho_s * (drag * v + cla * k * u * v)
    f3 = -half_rho_s * (drag * w + cla * k * u * w)
    return [f1, f2, f3]


def _spd_solve(ca, a, b):
    """x = A⁻¹ b for the symmetric positive definite SX matrix A (n×n) and SX b (n×k): LDLᵀ factorization written out
    entry by entry, skipping the structural zeros of A (M(r) has 26 of 64): M(r) and one solve in 226 operations
    against 1079 for CasADi's symbolic QR (``ca.solve``); the same solution to round-off (M(r) is well conditioned,
    tests/test_towfish3d_fast.py)."""
    n = a.size1()
    lower = [[None] * n for _ in range(n)]
    diag = [None] * n
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            if lower[j][k] is not None:
                d = d - lower[j][k] * lower[j][k] * diag[k]
        diag[j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            terms = [k for k in range(j) if lower[i][k] is not None and lower[j][k] is not None]
            if s.is_zero() and not terms:
                continue
            for k in terms:
                s = s - lower[i][k] * lower[j][k] * diag[k]
            lower[i][j] = s / d
    cols = []
    for c in range(b.size2()):
        z = [b[i, c] for i in range(n)]
        for i in range(n):  # L z = b
            for k in range(i):
                if lower[i][k] is not None:
                    z[i] = z[i] - lower[i][k] * z[k]
        z = [z[i] / diag[i] for i in range(n)]
        for i in reversed(range(n)):  # Lᵀ x = D⁻¹ z
            for k in range(i + 1, n):
                if lower[k][i] is not None:
                    z[i] = z[i] - lower[k][i] * z[k]
        cols.append(ca.vertcat(*z))
    return ca.horzcat(*cols)


def _solver(ca, solver: str):
    """The linear solve of M(r): ``"ldl"`` (:func:`_spd_solve`, the default) or ``"qr"`` (CasADi's ``ca.solve``)."""
    if solver == "ldl":
        return lambda a, b: _spd_solve(ca, a, b)
    if solver == "qr":
        return ca.solve
    raise ValueError(f"solver must be 'ldl' or 'qr', got {solver!r}")


def _model(params: TowFish3DParams, solver: str = "ldl"):
    """The symbolic model: (x, u, speed, fbar, current, rail_max (2)) -> ẋ, constrained and free, and M(r)."""
    import casadi as ca

    solve = _solver(ca, solver)

    lon = params.longitudinal
    x = ca.SX.sym("x", N_STATE)
    uin = ca.SX.sym("u", N_INPUT)
    vbar = ca.SX.sym("speed")
    fbar = ca.SX.sym("fbar")
    current = ca.SX.sym("current")
    rail_max = ca.SX.sym("rail_max", 2)
    b3, theta, q, du, w, rx, rxd = (x[i] for i in LONGITUDINAL)
    y, phi, psi, v, p, r, ry, ryd = (x[i] for i in LATERAL)
    u = vbar + du
    delta_s, u_x, delta_r, u_y = (uin[i] for i in range(N_INPUT))

    nu_sym = ca.SX.sym("nu", 8)
    r_sym = ca.SX.sym("r", 2)
    t_expr = _kinetic_energy(params, nu_sym, r_sym[0], r_sym[1])
    mom_expr = ca.gradient(t_expr, nu_sym)
    mass_expr = ca.jacobian(mom_expr, nu_sym)
    mass_fn = ca.Function("mass_matrix", [r_sym], [mass_expr])
    dmom_dr = ca.Function("dmom_dr", [nu_sym, r_sym], [ca.jacobian(mom_expr, r_sym), ca.gradient(t_expr, r_sym)])
    nu = ca.vertcat(u, v, w, p, q, r, rxd, ryd)
    rr = ca.vertcat(rx, ry)
    mom = ca.mtimes(mass_fn(rr), nu)
    jac_r, dt_dr = dmom_dr(nu, rr)
    big_p = [mom[0], mom[1], mom[2]]
    big_pi = [mom[3], mom[4], mom[5]]
    lin = [u, v, w]
    ang = [p, q, r]

    sphi, cphi = ca.sin(phi), ca.cos(phi)
    sth, cth = ca.sin(theta), ca.cos(theta)
    spsi, cpsi = ca.sin(psi), ca.cos(psi)
    rot = ca.vertcat(
        ca.horzcat(cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth),
        ca.horzcat(spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi),
        ca.horzcat(-sth, cth * sphi, cth * cphi),
    )
    force = [0.0, 0.0, 0.0]
    torque = [0.0, 0.0, 0.0]

    def apply(f, at):
        for i in range(3):
            force[i] = force[i] + f[i]
        tq = _cross(at, f)
        for i in range(3):
            torque[i] = torque[i] + tq[i]

    # gravity on the point mass (neutral buoyancy: the hull's weight and the buoyancy cancel at the CB)
    zhat = [-sth, cth * sphi, cth * cphi]
    mg = lon.moving_mass * lon.gravity
    apply([mg * zhat[0], mg * zhat[1], mg * zhat[2]], [rx, ry, lon.gamma])
    apply([-mg * zhat[0], -mg * zhat[1], -mg * zhat[2]], [0.0, 0.0, 0.0])  # buoyancy m g less the hull's weight
    half_l = 0.5 * lon.length

    # cable at the nose, toward the depressor's nominal position
    if lon.include_cable:
        aft = half_l * (1.0 - cpsi * cth) if lon.cable_nose_aft else 0.0
        d_earth = ca.vertcat(lon.cable_length + aft, -y - half_l * spsi * cth, -(b3 - half_l * sth))
        d_body = ca.mtimes(rot.T, d_earth) * (fbar / ca.norm_2(d_earth))
        apply([d_body[0], d_body[1], d_body[2]], [half_l, 0.0, 0.0])

    if lon.include_viscous:
        apply(_hull_force(ca, lon, u, v, w), [0.0, 0.0, 0.0])
        pitch_rate = half_l * q if lon.tail_pitch_damping else 0.0
        yaw_rate = -half_l * r if lon.tail_pitch_damping else 0.0
        for side in (1.0, -1.0):  # stern planes: starboard, port
            yc = side * params.plane_station
            roll = p * yc if params.fin_roll_damping else 0.0
            f1, f3 = _fin(
                ca, lon.rho, 0.5 * lon.tail_area, lon.tail_lift_slope, lon.tail_cd0, lon.tail_epsilon,
                u, w + pitch_rate + roll, delta_s,
            )  # fmt: skip
            apply([f1, 0.0, f3], [-half_l, yc, 0.0])
        if params.rudder_count:
            for side in (-1.0, 1.0):  # rudder fins: upper (z < 0), lower
                zc = side * params.rudder_station
                roll = -p * zc if params.fin_roll_damping else 0.0
                f1, f2 = _fin(
                    ca, lon.rho, 0.5 * params.rudder_area, params.rudder_lift_slope, params.rudder_cd0_value,
                    params.rudder_epsilon, u, v + yaw_rate + roll, delta_r,
                )  # fmt: skip
                apply([f1, f2, 0.0], [-half_l, 0.0, zc])

    springs = 1.0 if lon.include_spring_damper else 0.0
    dampers = springs if params.include_rail_damping else 0.0
    q_x = u_x + mg * zhat[0] - springs * lon.spring_stiffness * rx - dampers * lon.spring_damping * rxd
    q_y = (
        u_y
        + mg * zhat[1]
        - springs * params.lateral_spring_stiffness * ry
        - dampers * params.lateral_spring_damping * ryd
    )
    # gravity on the rails is in q_x, q_y; the body's share of it was applied above
    pxo = _cross(big_p, ang)
    pio = _cross(big_pi, ang)
    pv = _cross(big_p, lin)
    gen = ca.vertcat(
        pxo[0] + force[0], pxo[1] + force[1], pxo[2] + force[2],
        pio[0] + pv[0] + torque[0], pio[1] + pv[1] + torque[1], pio[2] + pv[2] + torque[2],
        dt_dr[0] + q_x, dt_dr[1] + q_y,
    )  # fmt: skip
    rhs_vec = gen - ca.mtimes(jac_r, ca.vertcat(rxd, ryd))
    mass = mass_fn(rr)
    acc = solve(mass, rhs_vec)
    z = solve(mass, ca.SX.eye(8)[:, 6:8])  # columns of M⁻¹ of the two rail coordinates

    def pushing(pos, vel, a, limit):
        out = ca.logic_and(ca.logic_and(pos >= limit, vel >= 0.0), a > 0.0)
        return ca.logic_or(out, ca.logic_and(ca.logic_and(pos <= -limit, vel <= 0.0), a < 0.0))

    ax, ay = acc[6], acc[7]
    on_x = pushing(rx, rxd, ax, rail_max[0])
    on_y = pushing(ry, ryd, ay, rail_max[1])
    gxx, gxy, gyy = z[6, 0], z[7, 0], z[7, 1]
    det = gxx * gyy - gxy * gxy
    lam_x = ca.if_else(on_y, -(gyy * ax - gxy * ay) / det, -ax / gxx)
    lam_y = ca.if_else(on_x, -(gxx * ay - gxy * ax) / det, -ay / gyy)
    acc_c = acc + ca.if_else(on_x, lam_x, 0.0) * z[:, 0] + ca.if_else(on_y, lam_y, 0.0) * z[:, 1]
    # a held mass's acceleration is zero, exactly: its round-off would otherwise move it off the stop within the
    # sub-step (position just inside, or rate just negative) and flip the stop test of the next RK4 stage
    acc_c[6] = ca.if_else(on_x, 0.0, acc_c[6])
    acc_c[7] = ca.if_else(on_y, 0.0, acc_c[7])

    def xdot(a):
        tan_th = sth / cth
        return ca.vertcat(
            -u * sth + v * cth * sphi + w * cth * cphi,  # ḃ3
            q * cphi - r * sphi,  # θ̇
            a[4], a[0], a[2], rxd, a[6],
            rot[1, 0] * u + rot[1, 1] * v + rot[1, 2] * w + current,  # ẏ
            p + (q * sphi + r * cphi) * tan_th,  # φ̇
            (q * sphi + r * cphi) / cth,  # ψ̇
            a[1], a[3], a[5], ryd, a[7],
        )  # fmt: skip

    args = [x, uin, vbar, fbar, current, rail_max]
    names = ["x", "u", "speed", "fbar", "current", "rail_max"]
    free = ca.Function("rhs3d", args, [xdot(acc)], names, ["xdot"])
    constrained = ca.Function("rhs3d_rails", args, [xdot(acc_c)], names, ["xdot"])
    return free, constrained, mass_fn


@functools.lru_cache(maxsize=16)
def _functions(params: TowFish3DParams, solver: str = "ldl") -> dict[str, Any]:
    """The model's CasADi functions for ``params`` (built once per parameter set and ``solver``)."""
    import casadi as ca

    free, constrained, mass_fn = _model(params, solver)
    x = ca.SX.sym("x", N_STATE)
    uin = ca.SX.sym("u", N_INPUT)
    vbar, fbar, current = ca.SX.sym("speed"), ca.SX.sym("fbar"), ca.SX.sym("current")
    rail = ca.SX.sym("rail_max", 2)
    f = free(x, uin, vbar, fbar, current, rail)
    jac = ca.Function("jac3d", [x, uin, vbar, fbar], [ca.jacobian(f, x), ca.jacobian(f, uin)])
    # one RK4 sub-step of h with the fin and rudder angles given at its start, middle and end
    h = ca.SX.sym("h")
    ang = ca.SX.sym("angles", 2, 3)  # rows δS, δR; columns start, middle, end
    force = ca.SX.sym("force", 2)

    def uat(col):
        return ca.vertcat(ang[0, col], force[0], ang[1, col], force[1])

    k1 = constrained(x, uat(0), vbar, fbar, current, rail)
    k2 = constrained(x + 0.5 * h * k1, uat(1), vbar, fbar, current, rail)
    k3 = constrained(x + 0.5 * h * k2, uat(1), vbar, fbar, current, rail)
    k4 = constrained(x + h * k3, uat(2), vbar, fbar, current, rail)
    xn = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    substep = ca.Function("rk4_3d", [x, ang, force, vbar, fbar, current, rail, h], [xn])
    # RK4 on the free model under linear state feedback u = −K x (no limits, no stops): a whole run in one call
    gain = ca.SX.sym("gain", N_INPUT, N_STATE)

    def f_fb(xs):
        return free(xs, -ca.mtimes(gain, xs), vbar, fbar, current, rail)

    g1 = f_fb(x)
    g2 = f_fb(x + 0.5 * h * g1)
    g3 = f_fb(x + 0.5 * h * g2)
    g4 = f_fb(x + h * g3)
    rk4_fb = ca.Function(
        "rk4_fb", [x, gain, vbar, fbar, current, rail, h], [x + h / 6.0 * (g1 + 2.0 * g2 + 2.0 * g3 + g4)]
    )
    functions = {"free": free, "constrained": constrained, "mass": mass_fn, "jac": jac, "substep": substep}
    return {**functions, "rk4_fb": rk4_fb}


def _vector(name: str, value, size: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size != size:
        raise ValueError(f"{name} must have {size} entries, got {arr.size}")
    return arr


def rhs(
    params: TowFish3DParams, speed: float, x: np.ndarray, u: np.ndarray = (0.0,) * 4, current: float = 0.0
) -> np.ndarray:
    """ẋ = f(x, u) at nominal speed ``speed`` (m/s), F̄ = the trim's tow force, no rail stops, no limits."""
    fn = _functions(params)["free"]
    out = fn(_vector("x", x, N_STATE), _vector("u", u, N_INPUT), speed, params.tow_force(speed), current, [1e9, 1e9])
    return np.asarray(out, dtype=float).reshape(-1)


def linearize(
    params: TowFish3DParams, speed: float, x: np.ndarray | None = None, u: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """A = ∂f/∂x, B = ∂f/∂u (physical units) by CasADi's exact differentiation; default at the trim x = 0, u = 0."""
    x0 = np.zeros(N_STATE) if x is None else _vector("x", x, N_STATE)
    u0 = np.zeros(N_INPUT) if u is None else _vector("u", u, N_INPUT)
    a_mat, b_mat = _functions(params)["jac"](x0, u0, speed, params.tow_force(speed))
    return np.asarray(a_mat, dtype=float), np.asarray(b_mat, dtype=float)


def simulate(
    params: TowFish3DParams,
    speed: float,
    x0: np.ndarray,
    t_end: float,
    dt: float = 0.01,
    gain: np.ndarray | None = None,
    current: float = 0.0,
) -> np.ndarray:
    """States (n + 1, 15) every ``dt`` s to ``t_end`` under u = −K x (``gain`` K (4, 15); None = no input), RK4
    on the free model (no actuator limits, no rail stops: the paper's Section 3 setting)."""
    n = round(t_end / dt)
    if not 1 <= n <= 10_000_000:
        raise ValueError(f"t_end/dt must give 1 to 1e7 steps, got t_end={t_end!r}, dt={dt!r}")
    k = np.zeros((N_INPUT, N_STATE)) if gain is None else np.asarray(gain, dtype=float)
    if k.shape != (N_INPUT, N_STATE):
        raise ValueError(f"gain must have shape ({N_INPUT}, {N_STATE}), got {k.shape}")
    run = _functions(params)["rk4_fb"].mapaccum(n)
    xs = run(_vector("x0", x0, N_STATE), k, speed, params.tow_force(speed), current, [1e9, 1e9], dt)
    return np.vstack([np.asarray(x0, dtype=float).reshape(1, -1), np.asarray(xs, dtype=float).T])


def mass_matrix(params: TowFish3DParams, rx: float, ry: float) -> np.ndarray:
    """M(r) = ∂²T/∂ν² (8×8, ν = (u, v, w, p, q, r, ṙ_x, ṙ_y); kg, kg·m, kg·m²)."""
    return np.asarray(_functions(params)["mass"]([rx, ry]), dtype=float)


def casadi_rhs_function(params: TowFish3DParams, current: bool = False) -> Any:
    """CasADi Function f(x[15], u[4], speed) -> ẋ with F̄ = the trim's tow force (quadratic in speed), off the rail
    stops, no current; ``current``: f(x, u, speed, d[1]) with the lateral cross-current d (m/s)."""
    import casadi as ca

    free = _functions(params)["free"]
    x, uin, v = ca.SX.sym("x", N_STATE), ca.SX.sym("u", N_INPUT), ca.SX.sym("speed")
    d = ca.SX.sym("d", 1)
    fbar = params.tow_force(1.0) * v * v
    xdot = free(x, uin, v, fbar, d[0] if current else 0.0, [1e9, 1e9])
    if current:
        return ca.Function("towfish3d_rhs_d", [x, uin, v, d], [xdot], ["x", "u", "speed", "d"], ["xdot"])
    return ca.Function("towfish3d_rhs", [x, uin, v], [xdot], ["x", "u", "speed"], ["xdot"])


def energy(params: TowFish3DParams, x: np.ndarray, speed: float = 0.0) -> float:
    """Kinetic energy from M(r) plus the point mass's potential −m̄ g r_m·ẑ (+ the rail springs) (J)."""
    x = _vector("x", x, N_STATE)
    nu = x[list(_NU)].copy()
    nu[0] += speed
    lon = params.longitudinal
    theta, phi = x[1], x[8]
    zhat = np.array([-math.sin(theta), math.cos(theta) * math.sin(phi), math.cos(theta) * math.cos(phi)])
    r_m = np.array([x[5], x[13], lon.gamma])
    potential = -lon.moving_mass * lon.gravity * float(r_m @ zhat)
    if lon.include_spring_damper:
        potential += 0.5 * (lon.spring_stiffness * x[5] ** 2 + params.lateral_spring_stiffness * x[13] ** 2)
    return 0.5 * float(nu @ mass_matrix(params, x[5], x[13]) @ nu) + potential


def kick(params: TowFish3DParams, x: np.ndarray, roll_rate: float = 0.0, yaw_rate: float = 0.0) -> np.ndarray:
    """The state after an angular impulse about the body's 1 and 3 axes that jumps p by ``roll_rate`` and r by
    ``yaw_rate`` (rad/s): Δν = M⁻¹ (0, 0, 0, ΔΠ1, 0, ΔΠ3, 0, 0), linear and rail momenta unchanged."""
    x = _vector("x", x, N_STATE)
    return kick_batch(params, x[None], np.array([roll_rate], dtype=float), np.array([yaw_rate], dtype=float))[0]


def kick_batch(params: TowFish3DParams, x: np.ndarray, roll_rate: np.ndarray, yaw_rate: np.ndarray) -> np.ndarray:
    """:func:`kick` of the rows of ``x`` (n, 15) by ``roll_rate`` and ``yaw_rate`` (n,), one CasADi call for all
    the mass matrices."""
    x = np.array(x, dtype=float)
    n = x.shape[0]
    masses = np.asarray(_functions(params)["mass"](x[:, [5, 13]].T), dtype=float).reshape(8, n, 8).transpose(1, 0, 2)
    minv = np.linalg.inv(masses)
    sub = minv[:, [3, 5]][:, :, [3, 5]]
    impulse = np.linalg.solve(sub, np.stack([roll_rate, yaw_rate], axis=1)[:, :, None])
    x[:, list(_NU)] += (minv[:, :, [3, 5]] @ impulse)[:, :, 0]
    return x


def _ramp(delta0: float, cmd: float, rate: float, t: float) -> float:
    """Servo angle ``t`` s after a command: a ramp at the slew rate ``rate`` (rad/s) until it reaches ``cmd``."""
    move = cmd - delta0
    limit = rate * t
    return delta0 + (limit if move > limit else -limit if move < -limit else move)


def _impact(ca, mass_fn, solve, xs, rail, pos_i: int, nu_i: int):
    """The state after the mass on rail ``pos_i`` (5: r_x, 13: r_y; ``nu_i`` its index in ν) is put back on its stop
    and stopped by a perfectly plastic impact that keeps the momenta M(r) ν (body and the other rail)."""
    nu = ca.vertcat(*(xs[i] for i in _NU))
    mom = ca.mtimes(mass_fn(ca.vertcat(xs[5], xs[13])), nu)
    elems = [xs[i] for i in range(N_STATE)]
    elems[pos_i] = ca.sign(xs[pos_i]) * rail
    mass_new = mass_fn(ca.vertcat(elems[5], elems[13]))
    nu_new = solve(mass_new, mom)
    column = solve(mass_new, ca.SX.eye(8)[:, nu_i])
    nu_new = nu_new - nu_new[nu_i] / column[nu_i] * column
    for m, i in enumerate(_NU):
        elems[i] = nu_new[m]
    elems[_NU[nu_i]] = 0.0
    return ca.vertcat(*elems)


_RAILS = ((5, 6, 0), (13, 7, 1))
"""(state index of the position, index in ν of the rate, rail) of the longitudinal and the lateral rail."""
PERIOD_IN = (("x", N_STATE), ("applied", 2), ("cmd", 2), ("forces", 2), ("rates", 2), ("speed", 1), ("fbar", 1),
             ("current", 1), ("rail_max", 2), ("dt", 1))  # fmt: skip
"""The period function's inputs and sizes: one row of :func:`period_batch`'s input (29 numbers)."""
N_PERIOD_IN = sum(n for _, n in PERIOD_IN)
N_PERIOD_OUT = N_STATE + 2


@functools.lru_cache(maxsize=32)
def _period(params: TowFish3DParams, n_substeps: int, solver: str = "ldl") -> Any:
    """One control period as one CasADi function (one call per env step): servo ramps, ``n_substeps`` RK4 sub-steps,
    after each the rail stops: a mass past a stop is put back on it and stopped by a perfectly plastic impact that
    keeps the momenta M(r) ν (body and the other rail); a mass resting on a stop is held by the constraint force in
    the sub-step. (x, applied (2), cmd (2), forces (2), rates (2), speed, fbar, current, rail_max (2), dt) ->
    (x, hits (2)). The interpreted form of :func:`period_batch`'s compiled loop (same operations)."""
    import casadi as ca

    fns = _functions(params, solver)
    substep, mass_fn = fns["substep"], fns["mass"]
    solve = _solver(ca, solver)
    x = ca.SX.sym("x", N_STATE)
    applied, cmd, forces, rates, rail = (ca.SX.sym(n, 2) for n in ("applied", "cmd", "forces", "rates", "rail_max"))
    vbar, fbar, current, dt = ca.SX.sym("speed"), ca.SX.sym("fbar"), ca.SX.sym("current"), ca.SX.sym("dt")
    h = dt / n_substeps

    def ramp(i, t):
        limit = rates[i] * t
        return applied[i] + ca.fmin(ca.fmax(cmd[i] - applied[i], -limit), limit)

    xs = x
    hits = [ca.SX(0), ca.SX(0)]
    for j in range(n_substeps):
        t0 = j * h
        ang = ca.vertcat(*(ca.horzcat(ramp(i, t0), ramp(i, t0 + 0.5 * h), ramp(i, t0 + h)) for i in range(2)))
        xs = substep(xs, ang, forces, vbar, fbar, current, rail, h)
        for pos_i, nu_i, k in _RAILS:
            past = ca.fabs(xs[pos_i]) >= rail[k]
            xs = ca.if_else(past, _impact(ca, mass_fn, solve, xs, rail[k], pos_i, nu_i), xs)
            hits[k] = ca.logic_or(hits[k], past)
    return ca.Function(
        "period3d", [x, applied, cmd, forces, rates, vbar, fbar, current, rail, dt], [xs, ca.vertcat(*hits)]
    )


_C_LOOP = r"""
static casadi_real towfish3d_ramp(casadi_real a0, casadi_real cmd, casadi_real rate, casadi_real t) {
  casadi_real limit = rate * t, move = cmd - a0;
  return a0 + (move > limit ? limit : move < -limit ? -limit : move);
}

/* n control periods, one per row: in (n, 29) = x, applied, cmd, forces, rates, speed, fbar, current, rail_max, dt;
   out (n, 17) = x, hits. The loop of dynamics3d._period with the impacts evaluated only when a mass is past a stop. */
CASADI_SYMBOL_EXPORT int towfish3d_period_batch(int n, int n_sub, const casadi_real* in, casadi_real* out) {
  const casadi_real* arg[SZ_ARG]; casadi_real* res[SZ_RES]; casadi_int iw[SZ_IW + 1]; casadi_real w[SZ_W];
  casadi_real xs[15], xn[15], ang[6], rail1;
  int k, j, i, s, flag = 0;
  for (k = 0; k < n; ++k) {
    const casadi_real* a = in + 29 * (casadi_int)k;
    casadi_real* o = out + 17 * (casadi_int)k;
    casadi_real h = a[28] / n_sub;
    o[15] = 0.0; o[16] = 0.0;
    for (i = 0; i < 15; ++i) xs[i] = a[i];
    for (j = 0; j < n_sub; ++j) {
      casadi_real t0 = j * h;
      for (i = 0; i < 2; ++i) {
        ang[i] = towfish3d_ramp(a[15 + i], a[17 + i], a[21 + i], t0);
        ang[2 + i] = towfish3d_ramp(a[15 + i], a[17 + i], a[21 + i], t0 + 0.5 * h);
        ang[4 + i] = towfish3d_ramp(a[15 + i], a[17 + i], a[21 + i], t0 + h);
      }
      arg[0] = xs; arg[1] = ang; arg[2] = a + 19; arg[3] = a + 23; arg[4] = a + 24; arg[5] = a + 25;
      arg[6] = a + 26; arg[7] = &h; res[0] = xn;
      flag |= towfish3d_substep(arg, res, iw, w, 0);
      for (i = 0; i < 15; ++i) xs[i] = xn[i];
      for (s = 0; s < 2; ++s) {
        if (fabs(xs[s ? 13 : 5]) >= a[26 + s]) {
          rail1 = a[26 + s]; arg[0] = xs; arg[1] = &rail1; res[0] = xn;
          flag |= (s ? towfish3d_impact_y : towfish3d_impact_x)(arg, res, iw, w, 0);
          for (i = 0; i < 15; ++i) xs[i] = xn[i];
          o[15 + s] = 1.0;
        }
      }
    }
    for (i = 0; i < 15; ++i) o[i] = xs[i];
  }
  return flag;
}
"""
_COMPILER_FLAGS = ("-O3", "-fno-math-errno", "-fPIC", "-shared")
"""No fast-math: the same IEEE operations as the interpreter (``-fno-math-errno`` only drops errno, so sqrt inlines).
``-march=native`` is tried first (fused multiply-adds: about a quarter faster, round-off differences only), the
library then keyed by this machine's CPU as well."""


def _cpu_id() -> str:
    """This machine's architecture and CPU model and feature flags (what ``-march=native`` compiles for)."""
    text = platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as info:
            lines = [line for line in info if line.startswith(("model name", "flags", "Features"))]
        text += "".join(sorted(set(lines)))
    except OSError:
        text += platform.processor()
    return text


def cache_dir() -> Path:
    """Where the compiled period libraries are kept: ``towfish_env/physics/__pycache__/casadi`` (beside numba's
    caches), or ``$XDG_CACHE_HOME/towfish`` (``~/.cache/towfish``) when the package folder is read-only."""
    here = Path(__file__).resolve().parent / "__pycache__" / "casadi"
    try:
        here.mkdir(parents=True, exist_ok=True)
        if os.access(here, os.W_OK):
            return here
    except OSError:
        pass
    user = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "towfish"
    user.mkdir(parents=True, exist_ok=True)
    return user


def period_source(params: TowFish3DParams) -> str:
    """The C source of :func:`period_batch`: CasADi's code for one RK4 sub-step (``cse``) and the two rail impacts,
    and the loop over envs and sub-steps (``_C_LOOP``)."""
    import casadi as ca

    fns = _functions(params)
    sub = fns["substep"]
    substep = ca.Function("towfish3d_substep", sub.sx_in(), sub.call(sub.sx_in()), {"cse": True})
    x, rail = ca.SX.sym("x", N_STATE), ca.SX.sym("rail")
    solve = _solver(ca, "ldl")
    impacts = [
        ca.Function(f"towfish3d_impact_{name}", [x, rail], [_impact(ca, fns["mass"], solve, x, rail, pos_i, nu_i)],
                    {"cse": True})
        for name, (pos_i, nu_i, _) in zip("xy", _RAILS, strict=True)
    ]  # fmt: skip
    functions = [substep, *impacts]
    gen = ca.CodeGenerator("towfish3d_period.c", {"with_header": False, "with_mem": False})
    for f in functions:
        gen.add(f)
    sizes = {
        "SZ_ARG": max(f.sz_arg() for f in functions),
        "SZ_RES": max(f.sz_res() for f in functions),
        "SZ_IW": max(f.sz_iw() for f in functions),
        "SZ_W": max(f.sz_w() for f in functions),
    }
    defines = "".join(f"#define {k} {v}\n" for k, v in sizes.items())
    return gen.dump() + "\n" + defines + _C_LOOP


def _compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


@functools.lru_cache(maxsize=16)
def _compiled(params: TowFish3DParams) -> Any:
    """The compiled period loop for ``params`` (ctypes function), or None (with a one-line warning) when no C
    compiler is found or compiling fails. Compiled once into ``cache_dir()``, keyed by the source's SHA-256."""
    if os.environ.get("TOWFISH3D_COMPILE", "1") == "0":
        return None
    source = period_source(params)
    compiler = _compiler()
    key = hashlib.sha256((source + " ".join(_COMPILER_FLAGS) + _cpu_id()).encode()).hexdigest()[:20]
    folder = cache_dir()
    lib = folder / f"towfish3d_period_{key}.so"
    if not lib.exists():
        if compiler is None:
            warnings.warn(
                "TowFish3D: no C compiler (cc, gcc or $CC) found; stepping with CasADi's interpreter", stacklevel=3
            )
            return None
        stem = f"towfish3d_period_{key}.{os.getpid()}"  # this process's files: parallel builds do not collide
        src, tmp = folder / f"{stem}.c", folder / f"{stem}.so"
        src.write_text(source)
        for flags in ((*_COMPILER_FLAGS, "-march=native"), _COMPILER_FLAGS):
            done = subprocess.run([compiler, *flags, str(src), "-o", str(tmp), "-lm"], capture_output=True)
            if done.returncode == 0:
                break
        src.unlink(missing_ok=True)
        if done.returncode != 0:
            tail = done.stderr.decode(errors="replace").strip().splitlines()[-1:] or ["?"]
            warnings.warn(f"TowFish3D: compiling the period failed ({tail[0]}); stepping with CasADi's interpreter",
                          stacklevel=3)  # fmt: skip
            return None
        tmp.replace(lib)
    fn = ctypes.CDLL(str(lib)).towfish3d_period_batch
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p]
    return fn


def period_batch(params: TowFish3DParams, rows: np.ndarray, n_substeps: int = 5, compiled: bool = True) -> np.ndarray:
    """Control periods of many envs at once: ``rows`` (n, 29) as :data:`PERIOD_IN` -> (n, 17) (x, hits), by the
    compiled C loop (``compiled`` and a C compiler found) or by CasADi's interpreter (:func:`_period`, row by row).
    Both evaluate the same expressions (the compiled one with common subexpressions shared): equal to round-off."""
    rows = np.ascontiguousarray(rows, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != N_PERIOD_IN:
        raise ValueError(f"rows must have shape (n, {N_PERIOD_IN}), got {rows.shape}")
    fn = _compiled(params) if compiled else None
    out = np.empty((rows.shape[0], N_PERIOD_OUT))
    if fn is not None:
        fn(rows.shape[0], int(n_substeps), rows.ctypes.data, out.ctypes.data)
        return out
    period = _period(params, int(n_substeps))
    cuts = np.cumsum([0] + [n for _, n in PERIOD_IN])
    for k, row in enumerate(rows):
        x_out, hits = period(*(row[a:b] for a, b in itertools.pairwise(cuts)))
        out[k, :N_STATE] = np.asarray(x_out).reshape(-1)
        out[k, N_STATE:] = np.asarray(hits).reshape(-1)
    return out


def step(
    params: TowFish3DParams,
    limits: TowFish3DLimits,
    speed: float,
    x: np.ndarray,
    u: np.ndarray,
    applied: tuple[float, float] = (0.0, 0.0),
    dt: float = 0.1,
    n_substeps: int = 5,
    current: float = 0.0,
) -> tuple[np.ndarray, tuple[float, float], tuple[bool, bool]]:
    """One control period: the fin and rudder servos ramp from ``applied`` toward the commands u[0], u[2] at their
    slew rates (the ramp evaluated at each RK4 stage), the rail forces u[1], u[3] held; RK4 with the rail stops.

    ``u`` is already limited (angles and forces within their limits). Returns the state, the applied
    (δS, δR) at the end and whether each rail touched a stop."""
    x_new, end, hits = step_batch(
        params, limits, speed, _vector("x", x, N_STATE)[None], np.asarray(u, dtype=float).reshape(1, -1),
        np.asarray(applied, dtype=float).reshape(1, 2), dt, n_substeps, current,
    )  # fmt: skip
    return x_new[0], (float(end[0, 0]), float(end[0, 1])), (bool(hits[0, 0]), bool(hits[0, 1]))


def step_batch(
    params: TowFish3DParams,
    limits: TowFish3DLimits,
    speed: float | np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    applied: np.ndarray,
    dt: float = 0.1,
    n_substeps: int = 5,
    current: float | np.ndarray = 0.0,
    compiled: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`step` for n envs in one call: ``x`` (n, 15), ``u`` (n, 4), ``applied`` (n, 2), ``speed`` and
    ``current`` scalars or (n,). Returns the states (n, 15), the applied (δS, δR) (n, 2) and the stops hit (n, 2)."""
    lon = limits.longitudinal
    n = x.shape[0]
    rates = np.array([math.radians(lon.fin_rate_deg_s), math.radians(limits.rudder_rate_deg_s)])
    speed = np.broadcast_to(np.asarray(speed, dtype=float), (n,))
    rows = np.empty((n, N_PERIOD_IN))
    rows[:, :N_STATE] = x
    rows[:, 15:17] = applied
    rows[:, 17] = u[:, 0]
    rows[:, 18] = u[:, 2]
    rows[:, 19] = u[:, 1]
    rows[:, 20] = u[:, 3]
    rows[:, 21:23] = rates
    rows[:, 23] = speed
    rows[:, 24] = params.tow_force(speed)  # type: ignore[arg-type]  (elementwise)
    rows[:, 25] = current
    rows[:, 26] = float(lon.rail_max)
    rows[:, 27] = float(limits.lateral_rail_max)
    rows[:, 28] = dt
    out = period_batch(params, rows, n_substeps, compiled)
    move = rows[:, 17:19] - rows[:, 15:17]
    limit = rates * dt
    end = rows[:, 15:17] + np.where(move > limit, limit, np.where(move < -limit, -limit, move))
    return out[:, :N_STATE], end, out[:, N_STATE:] != 0.0
