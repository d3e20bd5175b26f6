r"""Longitudinal tow-fish dynamics: pure functions of arrays and floats, no gymnasium.

State ``x = [b3, θ, Ω2, v1 − V̄, v3, r1, ṙ1]`` (m, rad, rad/s, m/s, m/s, m, m/s) in body axes at
the centre of buoyancy (1 forward, 3 down, θ nose-up, b3 depth positive down). Inputs: the
applied stern-plane angle δS (rad) and the moving-mass actuator force u_m̄ (N).

Equations (Kirchhoff's equations for body + fluid + point mass, the İ·ẇ term moved right), with
generalized velocity w = (Ω2, v1, v3, ṙ1) and momentum p = 𝕀(r1) w::

    𝕀(r1) = [[J + m̄(γ² + r1²), m̄γ, −m̄ r1, m̄γ],
             [m̄γ,              m1,   0,    m̄ ],
             [−m̄ r1,           0,    m3,   0  ],
             [m̄γ,              m̄,    0,    m̄ ]]

    𝕀 ẇ = [ −m̄ r1 (2ṙ1 + v1) Ω2 + (m3 − m1) v1 v3 − m̄γ Ω2 v3 − m̄g(r1 cos θ + γ sin θ)
              + T_tail − ½ F̄ l sin β,
            −(m3 v3 − m̄ r1 Ω2) Ω2 + F1_body + F1_tail + F̄ cos β,
            (m1 v1 + 2 m̄ ṙ1) Ω2 + m̄γ Ω2² + F3_body + F3_tail + F̄ sin β,
            m̄ (r1 Ω2 − v3) Ω2 − m̄g sin θ + u_m̄ − k r1 − b ṙ1 ]

    ḃ3 = −v1 sin θ + v3 cos θ,   θ̇ = Ω2,   β = θ − atan(b3_nose / L),  b3_nose = b3 − ½ l sin θ.

TowFish-v1 adds (each a parameter, all zero/off in TowFish-v0): the stern planes' strip-theory
added mass Z_f at x = −l/2 (Z_f in m3, Z_f (l/2)² in J, c = Z_f l/2 in the (Ω2, v3) entries of 𝕀,
and Kirchhoff's c v1 Ω2 in the pitch row and −c Ω2² in the surge row); the cable reach
L + (l/2)(1 − cos θ) in β; kicks as angular impulses (:func:`apply_kick`); the fin angle
integrated exactly through the rate limit (:func:`fin_exact`, :func:`_period_exact_fin`);
asymmetries (``TowFishParams.has_bias``, skipped entirely when off): the hull weight W_h = (m − m̄)g
off the centre of buoyancy, −W_h (x_g cos θ + z_g sin θ) in the pitch row, a net weight ΔW at the
centre of buoyancy, (−ΔW sin θ, ΔW cos θ) in the surge and heave rows, a hydrodynamic moment
C_M0 ½ρV² S l, and the planes' zero offset δ0 added to δS in the tail's angle of attack. The
trims they need are computed in :mod:`towfish_env.physics.trim`.

The ``as_printed`` switch drops the three terms the paper's print omits (the m̄γ coupling in
𝕀 and its two Coriolis terms, gravity along the rail) and flips the cable-torque sign.

Kernels are written once as plain Python on floats (``register_jitable``): numba compiles them
for the simulation loops, and the same source runs in plain Python on complex numbers for the
complex-step Jacobians of :func:`linearize`. The single env and the batched env call the same
compiled :func:`step_batch`, so they share physics to the last bit.

The module runs to ~700 lines because the kernels, the control-period loop that calls them and
the packed-parameter layout they read are one unit: :mod:`towfish_env.physics.casadi_model` re-evaluates
them through this module's globals, and splitting them would make the kernels import each other.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit
from numba.extending import register_jitable

if TYPE_CHECKING:
    from towfish_env.physics.parameters import ActuatorLimits, TowFishParams


def kernel_jit(fn):
    """Register kernel helper ``fn`` (plain Python) to be compiled where njit code calls it.

    NumPy's error model: a float division by zero gives inf or nan (which the envs catch as a
    non-finite step) instead of raising ZeroDivisionError, so numba emits no zero test before
    each division. Wherever no divisor is zero the bits are the same; see docs/performance.md.
    """
    return register_jitable(error_model="numpy")(fn)


def kernel_jit_inline(fn):
    """:func:`kernel_jit`, inlined by numba into its caller (for a helper whose call would split a hot loop body)."""
    return register_jitable(error_model="numpy", inline="always")(fn)


STATE_NAMES = ("b3", "theta", "omega2", "dv1", "v3", "r1", "r1_dot")
STATE_UNITS = ("m", "rad", "rad/s", "m/s", "m/s", "m", "m/s")
INPUT_NAMES = ("delta_s", "u_mbar")
N_STATE = 7
N_INPUT = 2

# Indices into the packed parameter vector read by the kernels.
(
    P_L,
    P_CABLE_L,
    P_RHO,
    P_G,
    P_MBAR,
    P_GAMMA,
    P_M1,
    P_M3,
    P_J,
    P_K,
    P_B,
    P_S_BODY,
    P_CD0_BODY,
    P_CLA_BODY,
    P_EPS_BODY,
    P_S_TAIL,
    P_CD0_TAIL,
    P_CLA_TAIL,
    P_EPS_TAIL,
    P_VISCOUS,
    P_TAIL_DAMPING,
    P_SLIP_INERTIA,
    P_SLIP_RAIL_GRAVITY,
    P_CABLE_TORQUE_SIGN,
    P_RAIL_MAX,
    P_FIN_RATE,
    P_FIN_TAU,
    P_FIN_COUPLING,
    P_KICK_IMPULSE,
    P_NOSE_AFT,
    P_FIN_EXACT,
    P_BIAS_ON,
    P_HULL_MOMENT_X,
    P_HULL_MOMENT_Z,
    P_NET_WEIGHT,
    P_FIN_ZERO,
    P_CM0_VOLUME,
    N_PARAMS,
) = range(38)


def pack_parameters(params: TowFishParams, limits: ActuatorLimits | None = None) -> np.ndarray:
    """Pack derived physical parameters and the in-kernel limits into a float64 vector."""
    p = np.zeros(N_PARAMS)
    p[P_L] = params.length
    p[P_CABLE_L] = params.cable_length
    p[P_RHO] = params.rho
    p[P_G] = params.gravity
    p[P_MBAR] = params.moving_mass
    p[P_GAMMA] = params.gamma
    p[P_M1] = params.m1
    p[P_M3] = params.m3
    p[P_J] = params.pitch_inertia
    p[P_K] = params.spring_stiffness if params.include_spring_damper else 0.0
    p[P_B] = params.spring_damping if params.include_spring_damper else 0.0
    p[P_S_BODY] = params.body_area
    p[P_CD0_BODY] = params.body_cd0
    p[P_CLA_BODY] = params.body_lift_slope
    p[P_EPS_BODY] = params.body_epsilon
    p[P_S_TAIL] = params.tail_area
    p[P_CD0_TAIL] = params.tail_cd0
    p[P_CLA_TAIL] = params.tail_lift_slope
    p[P_EPS_TAIL] = params.tail_epsilon
    p[P_VISCOUS] = 1.0 if params.include_viscous else 0.0
    p[P_TAIL_DAMPING] = 1.0 if params.tail_pitch_damping else 0.0
    p[P_SLIP_INERTIA] = 0.0 if params.as_printed else 1.0
    p[P_SLIP_RAIL_GRAVITY] = 0.0 if params.as_printed else 1.0
    p[P_CABLE_TORQUE_SIGN] = 1.0 if params.as_printed else -1.0
    rail = None if limits is None else limits.rail_max
    rate = None if limits is None else limits.fin_rate_deg_s
    p[P_RAIL_MAX] = math.inf if rail is None else rail
    p[P_FIN_RATE] = math.inf if rate is None else math.radians(rate)
    p[P_FIN_TAU] = 0.0 if limits is None else limits.fin_servo_tau
    # TowFish-v1 physics; zeros leave every TowFish-v0 expression bit-for-bit (x + 0.0 = x).
    p[P_FIN_COUPLING] = params.fin_coupling
    p[P_KICK_IMPULSE] = 1.0 if params.kick_angular_impulse else 0.0
    p[P_NOSE_AFT] = 1.0 if params.cable_nose_aft else 0.0
    p[P_FIN_EXACT] = 1.0 if (limits is not None and limits.fin_rate_exact) else 0.0
    # Asymmetries (TowFishParams.has_bias); P_BIAS_ON = 0 skips their terms, so a symmetric fish
    # runs exactly the expressions it ran before they existed.
    p[P_BIAS_ON] = 1.0 if params.has_bias else 0.0
    p[P_HULL_MOMENT_X] = params.hull_weight * params.cg_offset_x
    p[P_HULL_MOMENT_Z] = params.hull_weight * params.cg_offset_z
    p[P_NET_WEIGHT] = params.net_weight
    p[P_FIN_ZERO] = math.radians(params.fin_zero_offset_deg)
    p[P_CM0_VOLUME] = params.pitch_moment_bias * params.body_area * params.length
    return p


# ----------------------------------------------------------------------------------------------
# Kernels (plain Python on floats or complex numbers; compiled by numba where called from njit)
# ----------------------------------------------------------------------------------------------


@kernel_jit
def _solve_spd4(a11, a12, a13, a14, a22, a23, a24, a33, a34, a44, b1, b2, b3, b4):
    """Solve a symmetric positive-definite 4×4 system by symmetric elimination.

    Returns the solution and the last column of the inverse (for rail-stop constraint forces).
    """
    l21 = a12 / a11
    l31 = a13 / a11
    l41 = a14 / a11
    a22 = a22 - l21 * a12
    a23 = a23 - l21 * a13
    a24 = a24 - l21 * a14
    a33 = a33 - l31 * a13
    a34 = a34 - l31 * a14
    a44 = a44 - l41 * a14
    b2 = b2 - l21 * b1
    b3 = b3 - l31 * b1
    b4 = b4 - l41 * b1
    l32 = a23 / a22
    l42 = a24 / a22
    a33 = a33 - l32 * a23
    a34 = a34 - l32 * a24
    a44 = a44 - l42 * a24
    b3 = b3 - l32 * b2
    b4 = b4 - l42 * b2
    l43 = a34 / a33
    a44 = a44 - l43 * a34
    b4 = b4 - l43 * b3
    x4 = b4 / a44
    x3 = (b3 - a34 * x4) / a33
    x2 = (b2 - a23 * x3 - a24 * x4) / a22
    x1 = (b1 - a12 * x2 - a13 * x3 - a14 * x4) / a11
    z4 = 1.0 / a44
    z3 = -a34 * z4 / a33
    z2 = (-a23 * z3 - a24 * z4) / a22
    z1 = (-a12 * z2 - a13 * z3 - a14 * z4) / a11
    return x1, x2, x3, x4, z1, z2, z3, z4


@kernel_jit
def _flow_angle(v1, v3, speed):
    """Angle of attack atan2(v3, v1) of the relative flow, for floats and complex numbers.

    Forward flow uses 2 atan(v3 / (speed + v1)) (complex-step safe). Reversed flow (v1 < 0)
    needs another form because speed + v1 vanishes there: atan(v3 / v1) ± π, which is π when
    towed straight backwards and keeps its derivative along v3 for the complex step.
    """
    if v1.real >= 0.0:
        return 2.0 * np.arctan(v3 / (speed + v1))
    if v3.real >= 0.0:
        return np.arctan(v3 / v1) + np.pi
    return np.arctan(v3 / v1) - np.pi


@kernel_jit_inline
def _rhs(x, vbar, fbar, delta_s, u_mbar, p, out, rail_constraint):
    """Write ẋ into ``out``. With ``rail_constraint`` a mass resting on a stop stays there.

    The constant-force cable: F̄ toward the nominal depressor position (module docstring); the
    rest of the model is :func:`_rhs_towed`, which an elastic cable calls with its own force.
    """
    b3 = x[0]
    theta = x[1]
    half_l = 0.5 * p[P_L]
    sin_t = np.sin(theta)
    cos_t = np.cos(theta)

    # Towing force toward the nominal depressor position, applied at the nose.
    b3_nose = b3 - half_l * sin_t
    reach = p[P_CABLE_L] + p[P_NOSE_AFT] * half_l * (1.0 - cos_t)  # horizontal nose-depressor distance
    beta = theta - np.arctan(b3_nose / reach)
    sin_b = np.sin(beta)
    f1_cable = fbar * np.cos(beta)
    f3_cable = fbar * sin_b
    torque_cable = p[P_CABLE_TORQUE_SIGN] * half_l * fbar * sin_b

    _rhs_towed(x, vbar, delta_s, u_mbar, p, out, rail_constraint, f1_cable, f3_cable, torque_cable)


@kernel_jit_inline
def _rhs_towed(x, vbar, delta_s, u_mbar, p, out, rail_constraint, f1_cable, f3_cable, torque_cable):
    """:func:`_rhs` with the cable's body-axis force (f1, f3) and pitch torque at the nose given."""
    theta = x[1]
    omega = x[2]
    v1 = vbar + x[3]
    v3 = x[4]
    r1 = x[5]
    r1dot = x[6]

    length = p[P_L]
    half_l = 0.5 * length
    mbar = p[P_MBAR]
    gam = p[P_GAMMA]
    m1 = p[P_M1]
    m3 = p[P_M3]
    grav = p[P_G]
    slip = p[P_SLIP_INERTIA]
    sin_t = np.sin(theta)
    cos_t = np.cos(theta)
    if p[P_BIAS_ON] != 0.0:  # fin zero offset: the planes sit δ0 from the angle the servo reports
        delta_s = delta_s + p[P_FIN_ZERO]

    # Viscous forces; the flow angle is defined for every direction of the relative flow.
    speed = np.sqrt(v1 * v1 + v3 * v3 + 1e-300)
    alpha = _flow_angle(v1, v3, speed)
    cos_a = v1 / speed
    sin_a = v3 / speed
    q_body = 0.5 * p[P_RHO] * speed * speed * p[P_VISCOUS]
    cl_body = p[P_CLA_BODY] * alpha
    drag = -(p[P_CD0_BODY] + p[P_EPS_BODY] * cl_body * cl_body) * q_body * p[P_S_BODY]
    lift = -cl_body * q_body * p[P_S_BODY]
    f1_visc = cos_a * drag - sin_a * lift
    f3_visc = sin_a * drag + cos_a * lift

    v3_tail = v3 + p[P_TAIL_DAMPING] * half_l * omega
    speed_t = np.sqrt(v1 * v1 + v3_tail * v3_tail + 1e-300)
    alpha_t = _flow_angle(v1, v3_tail, speed_t)
    cos_at = v1 / speed_t
    sin_at = v3_tail / speed_t
    q_tail = 0.5 * p[P_RHO] * speed_t * speed_t * p[P_VISCOUS]
    cl_tail = p[P_CLA_TAIL] * (alpha_t + delta_s)
    drag_t = -(p[P_CD0_TAIL] + p[P_EPS_TAIL] * cl_tail * cl_tail) * q_tail * p[P_S_TAIL]
    lift_t = -cl_tail * q_tail * p[P_S_TAIL]
    f1_tail = cos_at * drag_t - sin_at * lift_t
    f3_tail = sin_at * drag_t + cos_at * lift_t
    torque_tail = half_l * f3_tail  # tail at (−l/2, 0, 0): τ2 = −r1 F3

    torque_gravity = -mbar * grav * (r1 * cos_t + gam * sin_t)
    rail_force = -p[P_SLIP_RAIL_GRAVITY] * mbar * grav * sin_t + u_mbar - p[P_K] * r1 - p[P_B] * r1dot

    # The planes' added mass couples heave and pitch (entry c = Z_f l/2 of 𝕀): Kirchhoff's
    # v1 P3 and −Ω2 P3 terms gain c v1 Ω2 and −c Ω2² (appended, so c = 0 is bit-for-bit v0).
    c_fin = p[P_FIN_COUPLING]
    f_pitch = (
        -mbar * r1 * (2.0 * r1dot + v1) * omega
        + (m3 - m1) * v1 * v3
        - slip * mbar * gam * omega * v3
        + torque_gravity
        + torque_tail
        + torque_cable
    ) + c_fin * v1 * omega
    f_surge = -(m3 * v3 - mbar * r1 * omega) * omega + f1_visc + f1_tail + f1_cable - c_fin * omega * omega
    f_heave = (m1 * v1 + 2.0 * mbar * r1dot) * omega + slip * mbar * gam * omega * omega
    f_heave = f_heave + f3_visc + f3_tail + f3_cable
    f_rail = mbar * (r1 * omega - v3) * omega + rail_force
    if p[P_BIAS_ON] != 0.0:  # asymmetries: hull weight off the CB, net weight at the CB, C_M0 q S l
        f_pitch = f_pitch - p[P_HULL_MOMENT_X] * cos_t - p[P_HULL_MOMENT_Z] * sin_t + p[P_CM0_VOLUME] * q_body
        f_surge = f_surge - p[P_NET_WEIGHT] * sin_t
        f_heave = f_heave + p[P_NET_WEIGHT] * cos_t

    a11 = p[P_J] + mbar * (gam * gam + r1 * r1)
    dw1, dw2, dw3, dw4, z1, z2, z3, z4 = _solve_spd4(
        a11, slip * mbar * gam, -mbar * r1 + c_fin, mbar * gam, m1, 0.0, mbar, m3, 0.0, mbar,
        f_pitch, f_surge, f_heave, f_rail,
    )  # fmt: skip
    if rail_constraint:
        rail_max = p[P_RAIL_MAX]
        pushing_out = (r1 >= rail_max and r1dot >= 0.0 and dw4 > 0.0) or (
            r1 <= -rail_max and r1dot <= 0.0 and dw4 < 0.0
        )
        if pushing_out:
            lam = -dw4 / z4  # stop reaction: the generalized force that makes r̈1 = 0
            dw1 += lam * z1
            dw2 += lam * z2
            dw3 += lam * z3
            dw4 = 0.0

    out[0] = -v1 * sin_t + v3 * cos_t
    out[1] = omega
    out[2] = dw1
    out[3] = dw2
    out[4] = dw3
    out[5] = r1dot
    out[6] = dw4


@kernel_jit
def _apply_rail_stop(x, p):
    """Put a mass that passed a stop back on it, then stop it with a perfectly plastic impact.

    Both are internal to the vehicle: the body-axis momenta (P1, P3, Π2) are kept, so the
    system's linear impulse is conserved, and the impact along the rail removes kinetic energy
    ½ ṙ1² / (𝕀⁻¹)₄₄, never creates it. Returns True if the mass is on (or was past) a stop.
    """
    rail_max = p[P_RAIL_MAX]
    r_old = x[5]
    if -rail_max < r_old < rail_max:
        return False
    if r_old == rail_max or r_old == -rail_max:
        return True  # resting on the stop, held there by the constraint force in _rhs
    mbar = p[P_MBAR]
    gam = p[P_GAMMA]
    c12 = p[P_SLIP_INERTIA] * mbar * gam
    c14 = mbar * gam
    omega, v1, v3, r1dot = x[2], x[3], x[4], x[6]  # deviation dv1 is fine: the v1 column of 𝕀 is free of r1
    c_fin = p[P_FIN_COUPLING]
    p_pitch = (p[P_J] + mbar * (gam * gam + r_old * r_old)) * omega + c12 * v1 - mbar * r_old * v3 + c14 * r1dot
    p_pitch = p_pitch + c_fin * v3
    p_surge = c12 * omega + p[P_M1] * v1 + mbar * r1dot
    p_heave = -mbar * r_old * omega + p[P_M3] * v3 + c_fin * omega
    p_rail = c14 * omega + mbar * v1 + mbar * r1dot
    r_new = rail_max if r_old > 0.0 else -rail_max
    w1, w2, w3, w4, z1, z2, z3, z4 = _solve_spd4(
        p[P_J] + mbar * (gam * gam + r_new * r_new), c12, -mbar * r_new + c_fin, c14,
        p[P_M1], 0.0, mbar, p[P_M3], 0.0, mbar,
        p_pitch, p_surge, p_heave, p_rail,
    )  # fmt: skip
    if w4 * r_new > 0.0:  # still moving outward: impact impulse along the rail
        impulse = -w4 / z4
        w1 += impulse * z1
        w2 += impulse * z2
        w3 += impulse * z3
        w4 = 0.0
    x[2] = w1
    x[3] = w2
    x[4] = w3
    x[5] = r_new
    x[6] = w4
    return True


@kernel_jit_inline
def _rk4_substep(x, vbar, fbar, delta_s, u_mbar, p, dt, k1, k2, k3, k4, xt):
    """RK4 sub-step of ``dt`` with the applied fin angle ``delta_s`` held (TowFish-v0's sub-step)."""
    _rk4_substep_fin(x, vbar, fbar, delta_s, delta_s, delta_s, u_mbar, p, dt, k1, k2, k3, k4, xt)


@kernel_jit
def _fin_update(delta, delta_cmd, p, dt):
    """Stern-plane servo: optional first-order lag, then the slew-rate limit."""
    tau = p[P_FIN_TAU]
    if tau > 0.0:
        target = delta_cmd + (delta - delta_cmd) * math.exp(-dt / tau)
    else:
        target = delta_cmd
    max_move = p[P_FIN_RATE] * dt
    move = target - delta
    if move > max_move:
        move = max_move
    elif move < -max_move:
        move = -max_move
    return delta + move


@kernel_jit_inline
def _rk4_substep_fin(x, vbar, fbar, delta_a, delta_m, delta_b, u_mbar, p, dt, k1, k2, k3, k4, xt):
    """RK4 sub-step with the applied fin angle a function of time: its values at the start,
    middle and end of the sub-step (4th order when δ(t) is smooth inside it).

    The four stages are one loop around one call of the rhs: inlined, the rhs is the bulk of the
    compiled code, and four call sites made numba type and LLVM optimize it four times over (minutes
    of cold compile per kernel; docs/performance.md). Same arithmetic in the same order as the four
    stages written out, so the same bits."""
    for i in range(N_STATE):
        xt[i] = x[i]
    for stage in range(4):
        if stage == 0:
            k, delta = k1, delta_a
        elif stage == 1:
            k, delta = k2, delta_m
        elif stage == 2:
            k, delta = k3, delta_m
        else:
            k, delta = k4, delta_b
        _rhs(xt, vbar, fbar, delta, u_mbar, p, k, True)
        if stage < 3:
            c = dt if stage == 2 else 0.5 * dt
            for i in range(N_STATE):
                xt[i] = x[i] + c * k[i]
    for i in range(N_STATE):
        x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@kernel_jit
def fin_switch_time(delta0, delta_cmd, p):
    """Time (s) into a control period at which the slew-rate limit stops binding.

    The servo δ̇ = clip((δ_cmd − δ)/τ, −R, R) ramps at R while |δ_cmd − δ| > R τ, then (τ > 0)
    approaches the command exponentially; 0 if it never ramps.
    """
    rate = p[P_FIN_RATE]
    if not rate < math.inf:
        return 0.0
    t = (abs(delta_cmd - delta0) - rate * p[P_FIN_TAU]) / rate
    return t if t > 0.0 else 0.0


@kernel_jit
def fin_exact(delta0, delta_cmd, p, t, t_switch):
    """Applied fin angle ``t`` s into a period from ``delta0``: the servo ODE solved in closed form
    (ramp before ``t_switch`` from :func:`fin_switch_time`, then lag or hold; right limit at 0)."""
    err = delta_cmd - delta0
    sign = 1.0 if err >= 0.0 else -1.0
    if t < t_switch:
        return delta0 + sign * p[P_FIN_RATE] * t
    tau = p[P_FIN_TAU]
    if tau > 0.0:
        left = err - sign * p[P_FIN_RATE] * t_switch if t_switch > 0.0 else err
        return delta_cmd - left * math.exp(-(t - t_switch) / tau)
    return delta_cmd


def control_period(substep):
    """The control-period loop of every fish model that is not TowFish-v0's: ``substep`` compiled in.

    ``substep(x, tau, h, vbar, d_a, d_m, d_b, u, p, ctx)`` advances the state vector ``x`` (the
    fish's seven states first, then whatever else the model integrates) by one RK4 sub-step of
    ``h`` s from ``tau`` s into the period, the applied fin angle being ``d_a``, ``d_m``, ``d_b`` at
    its start, middle and end; ``ctx`` is the model's own data; it returns True if the cable was
    slack at a stage. The fin follows the servo per sub-step (TowFish-v0's update) or, with
    ``fin_rate_exact``, exactly (:func:`fin_exact`; the sub-step holding the rate limit's switching
    instant is split there, so δ(t) is smooth inside every sub-step and RK4 keeps its 4th order).

    The returned ``period(x, delta0, delta_cmd, vbar, u, p, dt, n_substeps, force_scale, q_diag,
    r_diag, ctx)`` gives (applied fin angle at the end, nondimensional cost (trapezoidal rule on the
    sub-steps), stop hit, slack at any stage).
    """

    @kernel_jit
    def period(x, delta0, delta_cmd, vbar, u, p, dt, n_substeps, force_scale, q_diag, r_diag, ctx):
        length = p[P_L]
        h = dt / n_substeps
        exact = p[P_FIN_EXACT] != 0.0
        t_switch = fin_switch_time(delta0, delta_cmd, p) if exact else 0.0
        delta = fin_exact(delta0, delta_cmd, p, 0.0, t_switch) if exact else delta0
        cost_prev = _stage_cost(x, delta, u, vbar, length, force_scale, q_diag, r_diag)
        integral = 0.0
        hit = 0.0
        slack_any = False
        t = 0.0
        for j in range(n_substeps):
            t_end = (j + 1) * h
            while t < t_end:
                if exact:
                    t_b = t_switch if t < t_switch < t_end else t_end
                    d_a = fin_exact(delta0, delta_cmd, p, t, t_switch)
                    d_m = fin_exact(delta0, delta_cmd, p, 0.5 * (t + t_b), t_switch)
                    delta = fin_exact(delta0, delta_cmd, p, t_b, t_switch)
                else:
                    t_b = t_end
                    delta = _fin_update(delta, delta_cmd, p, h)
                    d_a = delta
                    d_m = delta
                slack_any = substep(x, t, t_b - t, vbar, d_a, d_m, delta, u, p, ctx) or slack_any
                if _apply_rail_stop(x, p):
                    hit = 1.0
                cost = _stage_cost(x, delta, u, vbar, length, force_scale, q_diag, r_diag)
                integral += 0.5 * (t_b - t) * (cost_prev + cost)
                cost_prev = cost
                t = t_b
        return delta, integral * vbar / length, hit, slack_any

    return period


@kernel_jit
def _substep_constant_force(x, tau, h, vbar, d_a, d_m, d_b, u, p, ctx):
    """:func:`control_period`'s sub-step for the constant-force cable; ``ctx`` = (F̄, k1, k2, k3, k4, xt)."""
    fbar, k1, k2, k3, k4, xt = ctx
    _rk4_substep_fin(x, vbar, fbar, d_a, d_m, d_b, u, p, h, k1, k2, k3, k4, xt)
    return False


_period_exact_fin = control_period(_substep_constant_force)
"""One control period on the constant-force cable with ``fin_rate_exact`` (TowFish-v1)."""


@kernel_jit
def apply_kick(x, jump, p):
    """Add a pitch kick whose pitch-rate jump is ``jump`` (rad/s) to the state row ``x`` in place.

    TowFish-v0: Ω2 += jump alone. With ``kick_angular_impulse``: a torque impulse ΔΠ2 on the hull,
    Δw = 𝕀⁻¹ (ΔΠ2, 0, 0, 0) with ΔΠ2 = jump / (𝕀⁻¹)₁₁, so Ω2 jumps by ``jump`` and the linear and
    rail momenta are unchanged.
    """
    if p[P_KICK_IMPULSE] == 0.0:
        x[2] += jump
        return
    mbar = p[P_MBAR]
    gam = p[P_GAMMA]
    r1 = x[5]
    z1, z2, z3, z4, _, _, _, _ = _solve_spd4(
        p[P_J] + mbar * (gam * gam + r1 * r1), p[P_SLIP_INERTIA] * mbar * gam, -mbar * r1 + p[P_FIN_COUPLING],
        mbar * gam, p[P_M1], 0.0, mbar, p[P_M3], 0.0, mbar, 1.0, 0.0, 0.0, 0.0,
    )  # fmt: skip
    impulse = jump / z1
    x[2] += jump
    x[3] += impulse * z2
    x[4] += impulse * z3
    x[6] += impulse * z4


@kernel_jit
def _stage_cost(x, delta, u_mbar, vbar, length, force_scale, q_diag, r_diag):
    """Integrand ½ x̃ᵀQx̃ + ½ ũᵀRũ of the paper's cost (3), nondimensional, diagonal Q and R."""
    xs0 = x[0] / length
    xs1 = x[1]
    xs2 = x[2] * length / vbar
    xs3 = x[3] / vbar
    xs4 = x[4] / vbar
    xs5 = x[5] / length
    xs6 = x[6] / vbar
    us1 = u_mbar / force_scale
    return 0.5 * (
        q_diag[0] * xs0 * xs0
        + q_diag[1] * xs1 * xs1
        + q_diag[2] * xs2 * xs2
        + q_diag[3] * xs3 * xs3
        + q_diag[4] * xs4 * xs4
        + q_diag[5] * xs5 * xs5
        + q_diag[6] * xs6 * xs6
        + r_diag[0] * delta * delta
        + r_diag[1] * us1 * us1
    )


@njit(cache=True, error_model="numpy")
def step_batch(states, deltas, vbars, fbars, delta_cmds, u_mbars, p, mass, dt, n_substeps, q_diag, r_diag, cost, hits):
    """Advance N tow-fish by one control period ``dt`` with ``n_substeps`` RK4 sub-steps.

    In place: ``states`` (N, 7), ``deltas`` (N,) applied fin angles. Writes the nondimensional
    cost of the period (trapezoidal rule on the sub-steps) into ``cost`` (N,) and 1.0 into
    ``hits`` (N,) where the moving mass touched a stop. ``u_mbars`` are applied forces (N).

    The work is :func:`_step_batch_strided` on strided views of the arrays: the layout the env
    kernels pass (columns of their work array), so contiguous arrays from Python (simulate, the
    models, the benchmarks) reuse that one compilation of the inlined physics instead of
    compiling it a second time for their layout; this wrapper is all that is compiled per layout.
    """
    _step_batch_strided(
        states[:, 0:N_STATE], deltas[::1], vbars[::1], fbars[::1], delta_cmds[::1], u_mbars[::1], p, float(mass),
        float(dt), int(n_substeps), q_diag, r_diag, cost[::1], hits[::1],
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def _step_batch_strided(
    states, deltas, vbars, fbars, delta_cmds, u_mbars, p, mass, dt, n_substeps, q_diag, r_diag, cost, hits
):
    """:func:`step_batch`'s loop (strided arrays; the CasADi model re-evaluates it symbolically)."""
    n = states.shape[0]
    h = dt / n_substeps
    length = p[P_L]
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    xt = np.empty(N_STATE)
    for e in range(n):
        x = states[e]
        vbar = vbars[e]
        fbar = fbars[e]
        u = u_mbars[e]
        force_scale = mass * vbar * vbar / length
        dt_nd = h * vbar / length
        delta = deltas[e]
        if p[P_FIN_EXACT] != 0.0:
            deltas[e], cost[e], hits[e], _ = _period_exact_fin(
                x, delta, delta_cmds[e], vbar, u, p, dt, n_substeps, force_scale, q_diag, r_diag,
                (fbar, k1, k2, k3, k4, xt),
            )  # fmt: skip
            continue
        running = 0.5 * _stage_cost(x, delta, u, vbar, length, force_scale, q_diag, r_diag)
        hit = 0.0
        for _ in range(n_substeps):
            delta = _fin_update(delta, delta_cmds[e], p, h)
            _rk4_substep(x, vbar, fbar, delta, u, p, h, k1, k2, k3, k4, xt)
            if _apply_rail_stop(x, p):
                hit = 1.0
            running += _stage_cost(x, delta, u, vbar, length, force_scale, q_diag, r_diag)
        running -= 0.5 * _stage_cost(x, delta, u, vbar, length, force_scale, q_diag, r_diag)
        deltas[e] = delta
        cost[e] = running * dt_nd
        hits[e] = hit


@njit(cache=True, error_model="numpy")
def rhs_compiled(x, vbar, fbar, delta_s, u_mbar, p, rail_constraint):
    """Compiled ẋ = f(x, u) for one state (for scipy's solve_ivp and tests)."""
    out = np.empty(N_STATE)
    _rhs(x, vbar, fbar, delta_s, u_mbar, p, out, rail_constraint)
    return out


# ----------------------------------------------------------------------------------------------
# Friendly functions on TowFishParams
# ----------------------------------------------------------------------------------------------


def rhs(params: TowFishParams, speed: float, x: np.ndarray, u: np.ndarray = (0.0, 0.0)) -> np.ndarray:
    """ẋ = f(x, u) at nominal speed ``speed`` (m/s), u = (δS rad, u_m̄ N), no actuator limits."""
    p = pack_parameters(params)
    x = np.asarray(x, dtype=float)
    return rhs_compiled(x, float(speed), params.tow_force(speed), float(u[0]), float(u[1]), p, False)


class Trim(NamedTuple):
    """Equilibrium at a nominal speed: state, input and the towing force that holds it."""

    speed: float
    tow_force: float
    state: np.ndarray
    input: np.ndarray
    residual: float


def trim(params: TowFishParams, speed: float) -> Trim:
    """Trim at ``speed``: x = 0, u = 0 with F̄ = zero-lift drag; ``residual`` = max |ẋ|."""
    x0 = np.zeros(N_STATE)
    u0 = np.zeros(N_INPUT)
    residual = float(np.max(np.abs(rhs(params, speed, x0, u0))))
    return Trim(float(speed), params.tow_force(speed), x0, u0, residual)


def linearize(
    params: TowFishParams, speed: float, x: np.ndarray | None = None, u: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians A = ∂f/∂x, B = ∂f/∂u (physical units) at (x, u), default the trim (0, 0).

    Complex-step differentiation of the kernel itself: exact to round-off, no step-size choice.
    """
    p = pack_parameters(params)
    fbar = params.tow_force(speed)
    x0 = np.zeros(N_STATE) if x is None else np.asarray(x, dtype=float)
    u0 = np.zeros(N_INPUT) if u is None else np.asarray(u, dtype=float)
    h = 1e-30
    out = np.empty(N_STATE, dtype=complex)
    a_mat = np.empty((N_STATE, N_STATE))
    b_mat = np.empty((N_STATE, N_INPUT))
    for j in range(N_STATE):
        xc = x0.astype(complex)
        xc[j] += 1j * h
        _rhs(xc, speed, fbar, complex(u0[0]), complex(u0[1]), p, out, False)
        a_mat[:, j] = out.imag / h
    for j in range(N_INPUT):
        uc = u0.astype(complex)
        uc[j] += 1j * h
        _rhs(x0.astype(complex), speed, fbar, uc[0], uc[1], p, out, False)
        b_mat[:, j] = out.imag / h
    return a_mat, b_mat


# --- nondimensionalization (mass m, length l, time l/V̄), as in the paper's cost (3) ---


def state_scale(params: TowFishParams, speed: float) -> np.ndarray:
    """Diagonal of T_x with x̃ = T_x x: [1/l, 1, l/V̄, 1/V̄, 1/V̄, 1/l, 1/V̄]."""
    length = params.length
    return np.array([1 / length, 1.0, length / speed, 1 / speed, 1 / speed, 1 / length, 1 / speed])


def input_scale(params: TowFishParams, speed: float) -> np.ndarray:
    """Diagonal of T_u with ũ = T_u u: [1, l / (m V̄²)] (force scale m V̄² / l)."""
    return np.array([1.0, params.length / (params.mass * speed**2)])


def time_scale(params: TowFishParams, speed: float) -> float:
    """Time unit l / V̄ (s)."""
    return params.length / speed


def to_nondimensional(params: TowFishParams, speed: float, x: np.ndarray, u: np.ndarray | None = None):
    """x̃ (and ũ if ``u`` is given) from physical x, u."""
    xt = np.asarray(x) * state_scale(params, speed)
    if u is None:
        return xt
    return xt, np.asarray(u) * input_scale(params, speed)


def to_dimensional(params: TowFishParams, speed: float, x_nd: np.ndarray, u_nd: np.ndarray | None = None):
    """Physical x (and u) from x̃ (and ũ)."""
    x = np.asarray(x_nd) / state_scale(params, speed)
    if u_nd is None:
        return x
    return x, np.asarray(u_nd) / input_scale(params, speed)


def nondimensional_linearization(params: TowFishParams, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Ã, B̃ of dx̃/dt̃ = Ã x̃ + B̃ ũ at trim, t̃ = t V̄ / l."""
    a_mat, b_mat = linearize(params, speed)
    tx = state_scale(params, speed)
    tu = input_scale(params, speed)
    ts = time_scale(params, speed)
    a_nd = ts * (tx[:, None] * a_mat / tx[None, :])
    b_nd = ts * (tx[:, None] * b_mat / tu[None, :])
    return a_nd, b_nd


def energy(params: TowFishParams, x: np.ndarray, speed: float = 0.0) -> float:
    """Kinetic energy of body + fluid + point mass plus the point mass's potential energy (J).

    Neutral buoyancy: only the point mass's offset from the centre of buoyancy stores potential
    energy, U = m̄ g (r1 sin θ − γ cos θ); with the rail spring on, it adds ½ k r1².
    """
    _, theta, omega, dv1, v3, r1, r1dot = (float(v) for v in x)
    v1 = speed + dv1
    mbar, gam = params.moving_mass, params.gamma
    c12 = 0.0 if params.as_printed else mbar * gam
    c13 = -mbar * r1 + params.fin_coupling
    inertia = np.array(
        [
            [params.pitch_inertia + mbar * (gam**2 + r1**2), c12, c13, mbar * gam],
            [c12, params.m1, 0.0, mbar],
            [c13, 0.0, params.m3, 0.0],
            [mbar * gam, mbar, 0.0, mbar],
        ]
    )
    w = np.array([omega, v1, v3, r1dot])
    potential = mbar * params.gravity * (r1 * math.sin(theta) - gam * math.cos(theta))
    if params.include_spring_damper:
        potential += 0.5 * params.spring_stiffness * r1 * r1
    return 0.5 * float(w @ inertia @ w) + potential
