r"""Compiled steps of the waves task: :mod:`towfish_env.envs.env_kernel`'s step with the moving depressor
and the secondary cable of :mod:`towfish_env.sea.cable` in place of the constant-force physics call.

Everything else is the env kernel's own code (action scaling and clipping, kicks drawn from each
row's Generator, observation, envelope and finiteness checks, reward, info columns), so the
single env (:func:`step_waves_single`, one row) and the batched env (:func:`step_waves_vector`)
share it to the last bit. Per-row wave and cable data live in the ``waves`` array (columns
``cable.W_*``). :func:`fill_sea_rows` is :func:`towfish_env.sea.waves.carry_rows` compiled, writing a
drawn sea's depressor amplitudes straight into those rows (the NumPy chain stays the reference:
``tests/test_waves_kernel.py`` holds the two together).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import register_jitable

from towfish_env.envs.env_kernel import (
    C_COST,
    C_DELTA,
    C_DELTA_CMD,
    C_HIT,
    C_NONFINITE,
    C_U_MBAR,
    C_VBAR,
    K_DT,
    K_MASS,
    K_NACT,
    K_NSUB,
    K_Q,
    K_R,
    _apply_action,
    _begin_period,
    _checked_kicks,
    _finish_row,
    _pairwise_sum,
)
from towfish_env.physics import dynamics
from towfish_env.sea import cable, lumped_cable, waves

MAX_LINK_STRETCH = 10.0
"""A lumped-cable link longer than this times its unstretched length (900 % strain: far beyond any
rope, and beyond the snaps of the cable's own dynamics, ~1 % at the default EA) is a numerical
blow-up, treated as a non-finite state."""


@register_jitable
def _lumped_blown_up(w, row, b, p, vbar):
    """True if a node of the lumped cable is not finite or a link is longer than MAX_LINK_STRETCH l0:
    explicit RK4 out of its stability region (a node whipped far faster than the cable's checked
    rates), whose state would otherwise overflow to inf and NaN within a period or stay finite
    and absurd."""
    n = int(row[b + lumped_cable.L_NSEG])
    limit = MAX_LINK_STRETCH * row[b + lumped_cable.L_L0]
    y = np.empty(8)
    for i in range(dynamics.N_STATE):
        y[i] = w[i]
    y[7] = row[cable.W_XI]
    nx, nz, _, _ = lumped_cable._nose(y, p, vbar)
    ax = row[b + lumped_cable.L_DEPX] + row[cable.W_DEP1]
    az = row[b + lumped_cable.L_DEPX + 1] + row[cable.W_DEP1 + 1]
    for j in range(n):
        if j == n - 1:
            bx, bz = nx, nz
        else:
            s = b + lumped_cable.L_HEAD + lumped_cable.L_PER * j
            if not (math.isfinite(row[s + 2]) and math.isfinite(row[s + 3])):
                return True
            bx, bz = row[s], row[s + 1]
        if not math.hypot(bx - ax, bz - az) <= limit:  # NaN and inf included
            return True
        ax, az = bx, bz
    return False


@register_jitable
def period_config(cfg):
    """(p, q, r, dt, n_substeps, length) of the env config vector, the waves steps' constants."""
    # (numba caches dynamics.N_PARAMS as a constant keyed on this file: edit it when N_PARAMS changes)
    p = cfg[: dynamics.N_PARAMS]
    return (p, cfg[K_Q : K_Q + dynamics.N_STATE], cfg[K_R : K_R + dynamics.N_INPUT], cfg[K_DT], int(cfg[K_NSUB]),
            p[dynamics.P_L])  # fmt: skip


@register_jitable
def end_period(work, e, obs, prev, tmp, cfg, row, delta, cost, hit, xi_before):
    """Row ``e``'s fin angle, cost and stop flag written, then observed and checked; True where the
    state was not finite and was restored (then so are ξ and the tension; the caller restores its
    cable's nodes)."""
    work[e, C_DELTA] = delta
    work[e, C_COST] = cost
    work[e, C_HIT] = hit
    _finish_row(work, e, obs, prev, tmp, cfg)
    if work[e, C_NONFINITE] == 0.0:
        return False
    row[cable.W_XI] = xi_before
    row[cable.W_TENSION] = 0.0
    return True


@register_jitable
def _advance_waves(work, obs, actions, cfg, stepping, waves, scratch):
    """One control period for the rows where ``stepping``; −1, or the first row with a bad action."""
    bad, prev, tmp = _begin_period(work, actions, cfg, stepping)
    if bad >= 0:
        return bad
    p, q, r, dt, n_sub, length = period_config(cfg)
    for e in range(work.shape[0]):
        if not stepping[e]:
            continue
        _apply_action(work, e, actions, cfg, int(cfg[K_NACT]), prev)
        row = waves[e]
        xi_before = row[cable.W_XI]
        cable.advance_depressor(row, dt)
        vbar = work[e, C_VBAR]
        force_scale = cfg[K_MASS] * vbar * vbar / length
        cmd = work[e, C_DELTA_CMD]
        force = work[e, C_U_MBAR]
        if row[cable.W_CONSTANT] == cable.MODEL_LUMPED:
            b = lumped_cable.base_of(row)
            nodes = row[b + lumped_cable.L_HEAD :].copy()
            delta, cost, hit = lumped_cable.period_lumped(
                work[e, 0 : dynamics.N_STATE], row, work[e, C_DELTA], cmd, vbar, force, p, dt, n_sub,
                force_scale, q, r, scratch,
            )  # fmt: skip
            if _lumped_blown_up(work[e], row, b, p, vbar):
                work[e, 0] = math.nan  # a blown-up cable: the fish's finiteness check restores the row
        else:
            nodes = row[:0].copy()
            delta, cost, hit = cable.period_cable(
                work[e, 0 : dynamics.N_STATE], row, work[e, C_DELTA], cmd, vbar, force, p, dt, n_sub,
                force_scale, q, r, scratch,
            )  # fmt: skip
        if end_period(work, e, obs, prev, tmp, cfg, row, delta, cost, hit, xi_before):
            if nodes.shape[0] > 0:
                row[lumped_cable.base_of(row) + lumped_cable.L_HEAD :] = nodes
    return -1


@njit(cache=True)
def step_waves_single(work, obs, action, cfg, waves, scratch):
    """One step of a single env (row 0); kicks drawn by the caller into C_KICKS/C_JUMP."""
    stepping = np.ones(1, dtype=np.bool_)
    return _advance_waves(work, obs, action, cfg, stepping, waves, scratch)


@njit(cache=True)
def step_waves_vector(work, obs, actions, cfg, rngs, stepping, waves, scratch):
    """Draw the kicks of rows ``stepping`` from ``rngs[e]``, then one control period for them."""
    bad = _checked_kicks(work, actions, cfg, rngs, stepping)
    if bad >= 0:
        return bad
    return _advance_waves(work, obs, actions, cfg, stepping, waves, scratch)


@njit(cache=True)
def reset_waves_rows(waves, work, cfg, rows):
    """Put the depressor of rows ``rows`` at its t = 0 state (the amplitudes already written) and
    the fish along-track where the cable has its trim length L: the trim tension F̄ for any
    initial pitch and depth. The tension of that state goes into W_TENSION (info, observation)."""
    p = cfg[: dynamics.N_PARAMS]
    half_l = 0.5 * cfg[dynamics.P_L]
    reach = cfg[dynamics.P_CABLE_L]
    for j in range(rows.shape[0]):
        e = rows[j]
        row = waves[e]
        row[cable.W_TIME] = 0.0
        cable.depressor_end(row)
        for i in range(4):
            row[cable.W_DEP0 + i] = row[cable.W_DEP1 + i]
        if row[cable.W_CONSTANT] == cable.MODEL_LUMPED:
            x = work[e, : dynamics.N_STATE]
            n = int(row[lumped_cable.base_of(row) + lumped_cable.L_NSEG])
            links = np.empty((n, 3))
            tension = lumped_cable.reset_row(row, x, p, work[e, C_VBAR], row[cable.W_FBAR], np.empty(4), links)
            row[cable.W_TENSION] = tension
            row[cable.W_SLACK] = 1.0 if tension <= 0.0 else 0.0
            continue
        theta = work[e, 1]
        dz = row[cable.W_DEP1 + 1] - (work[e, 0] - half_l * np.sin(theta))
        along = np.sqrt(max(reach * reach - dz * dz, 0.0))
        row[cable.W_XI] = half_l + reach + row[cable.W_DEP1] - half_l * np.cos(theta) - along
        dep = row[cable.W_DEP1 : cable.W_DEP1 + 4]
        result = cable.cable_force(work[e, : dynamics.N_STATE], row[cable.W_XI], work[e, C_VBAR], dep, row, p)
        row[cable.W_TENSION] = result[3]
        row[cable.W_SLACK] = 1.0 if result[5] else 0.0


# ---- the transfer chain of towfish_env.sea.waves, compiled ------------------------------------------
# Each expression mirrors carry_rows / tow_point_rao / depressor_response term by term (complex
# arithmetic written out as NumPy does it), so the two agree to rounding (1e-13 relative, tested).

CHAIN = ("length", "beam", "draught", "block_coefficient", "tow_point_aft")
CABLE = ("length", "axial_stiffness", "depressor_mass", "depressor_added_mass", "depressor_weight",
         "depressor_drag_area")  # fmt: skip


def pack_chain(vessel, primary_cable) -> np.ndarray:
    """The ship's and the primary cable's parameters as the float64 vector of :func:`fill_sea_rows`."""
    return np.array([getattr(vessel, f) for f in CHAIN] + [getattr(primary_cable, f) for f in CABLE])


@register_jitable
def _div(ar, ai, br, bi):
    """(ar + i ai) / (br + i bi) by NumPy's scaled algorithm."""
    if abs(br) >= abs(bi):
        rat = bi / br
        scl = 1.0 / (br + bi * rat)
        return (ar + ai * rat) * scl, (ai - ar * rat) * scl
    rat = br / bi
    scl = 1.0 / (bi + br * rat)
    return (ar * rat + ai) * scl, (ai * rat - ar) * scl


@register_jitable
def _vertical_rao(w0, v, chain):
    """|vertical tow-point motion| per metre of wave at wave frequency ``w0`` (tow_point_rao)."""
    g = waves.GRAVITY
    length = chain[0]
    w = max(w0, 1e-6)
    k = w * w / g
    fn = v / math.sqrt(g * length)
    alpha = 1.0 + fn * math.sqrt(k * length)
    we = w + w * w * v / g
    b = chain[3] * chain[1]
    t = chain[2]
    a = 2.0 * math.sin(we * we * b / (2.0 * g)) * math.exp(-(we * we) * t / g)
    q = a * a / (k * b * alpha**3.0)
    f = math.sqrt((1.0 - k * t) * (1.0 - k * t) + q * q)
    kappa = math.exp(-k * t)
    e1 = 1.0 - 2.0 * k * t * (alpha * alpha)
    e2 = a * a / (k * b * (alpha * alpha))
    eta = 1.0 / math.sqrt(e1 * e1 + e2 * e2)
    kl = k * length
    s_half = math.sin(kl / 2.0)
    heave = abs(eta * kappa * f * 2.0 * s_half / kl)
    pitch = abs(eta * kappa * f * 24.0 * (s_half - kl / 2.0 * math.cos(kl / 2.0)) / (kl * kl * length))
    tp = chain[4] * pitch
    return math.sqrt(heave * heave + tp * tp)


@register_jitable
def _response(we, mass, along_k, across_k, damping, sin_p, cos_p):
    """Complex (surge, heave) of the depressor per metre of tow-point motion (depressor_response)."""
    inertia = mass * we * we
    dw = damping * we
    ar, ai = _div(along_k, 0.0, along_k - inertia, dw)
    ar, ai = ar * -sin_p, ai * -sin_p
    cr, ci = _div(across_k, 0.0, across_k - inertia, dw)
    cr, ci = cr * cos_p, ci * cos_p
    return ar * cos_p + cr * sin_p, ai * cos_p + ci * sin_p, -ar * sin_p + cr * cos_p, -ai * sin_p + ci * cos_p


@njit(cache=True)
def fill_sea_rows(waves_rows, rows, omega, amplitude, phase, speeds, fish_drags, chain, dt):
    """Carry the drawn seas (rows of ``omega``, ``phase``) to the depressor at each row's speed and
    fish drag, and write the amplitude blocks and W_NCOMP into ``waves_rows[rows[j]]``."""
    n = omega.shape[1]
    rho = waves.RHO
    lp, ea, mass = chain[5], chain[6], chain[7] + chain[8]
    weight, area = chain[9], chain[10]
    tow_r = np.empty(n)
    tow_i = np.empty(n)
    we = np.empty(n)
    wgt = np.empty(n)
    terms = np.empty(n)
    for j in range(rows.shape[0]):
        v = speeds[j]
        for i in range(n):
            w = omega[j, i]
            we[i] = w + w * w * v / waves.GRAVITY
            mag = amplitude[i] * _vertical_rao(w, v, chain)
            tow_r[i] = mag * math.cos(phase[j, i])
            tow_i[i] = mag * math.sin(phase[j, i])
            u = we[i] * math.hypot(tow_r[i], tow_i[i])
            wgt[i] = 0.5 * (u * u)
        drag = 0.5 * rho * area * (v * v) + fish_drags[j]
        psi = math.atan2(weight, drag)
        sin_p, cos_p = math.sin(psi), math.cos(psi)
        across_k = math.hypot(weight, drag) / lp
        along_k = ea / lp
        sigma = 0.0
        for _ in range(20):  # stochastic linearization, as carry_rows
            damping = 0.5 * rho * area * (v + math.sqrt(8.0 / math.pi) * sigma)
            for i in range(n):
                sr, si, hr, hi = _response(we[i], mass, along_k, across_k, damping, sin_p, cos_p)
                terms[i] = wgt[i] * (sr * sr + si * si + hr * hr + hi * hi)
            new = math.sqrt(_pairwise_sum(terms, n))
            done = not abs(new - sigma) > 1e-4 * new
            if done:
                break
            sigma = new
        row = waves_rows[rows[j]]
        b = cable.W_HEAD
        for i in range(n):
            sr, si, hr, hi = _response(we[i], mass, along_k, across_k, damping, sin_p, cos_p)
            row[b + i] = tow_r[i] * sr - tow_i[i] * si
            row[b + n + i] = tow_r[i] * si + tow_i[i] * sr
            row[b + 2 * n + i] = tow_r[i] * hr - tow_i[i] * hi
            row[b + 3 * n + i] = tow_r[i] * hi + tow_i[i] * hr
            row[b + 4 * n + i] = math.cos(we[i] * dt)
            row[b + 5 * n + i] = math.sin(we[i] * dt)
            row[b + 6 * n + i] = we[i]
        row[cable.W_NCOMP] = n
