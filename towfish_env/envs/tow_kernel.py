"""Compiled env steps of TowFishWaves-v2: :mod:`towfish_env.envs.waves_kernel`'s step with the tow of
:mod:`towfish_env.sea.tow.system` in place of the v1 cables (action handling, kicks, observation,
checks, reward and info columns are the env kernel's own code, shared by the single and batched env)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import register_jitable

from towfish_env.envs.env_kernel import (
    C_DELTA,
    C_DELTA_CMD,
    C_U_MBAR,
    C_VBAR,
    K_MASS,
    K_NACT,
    N_OBS,
    _apply_action,
    _begin_period,
    _checked_kicks,
)
from towfish_env.envs.waves_kernel import end_period, period_config
from towfish_env.physics import dynamics
from towfish_env.sea import cable, lumped_cable
from towfish_env.sea.tow import system


@register_jitable
def tow_base(row):
    """Index of the tow block in a waves row (after the wave amplitudes)."""
    return cable.W_HEAD + cable.W_PER * int(row[cable.W_NCOMP])


@register_jitable
def _all_finite(a):
    for v in a:
        if not math.isfinite(v):
            return False
    return True


@register_jitable
def _advance_tow(work, obs, actions, cfg, stepping, waves, base):
    bad, prev, tmp = _begin_period(work, actions, cfg, stepping)
    if bad >= 0:
        return bad
    p, q, r, dt, n_sub, length = period_config(cfg)
    tables = waves[0, base:]  # every row holds the env's rig: one copy of its tables stays in cache
    y, wi, stages = system.period_scratch(int(tables[system.T_NSEG]))
    first = system.node_states(tables)
    saved = np.empty(tables.shape[0] - first)
    for e in range(work.shape[0]):
        if not stepping[e]:
            continue
        _apply_action(work, e, actions, cfg, int(cfg[K_NACT]), prev)
        row = waves[e]
        tow = row[base:]
        xi_before = row[cable.W_XI]
        nodes = tow[first:]
        saved[:] = nodes
        top = tow[system.T_TOP]
        cable.advance_depressor(row, dt)  # the stern's motion (the row's amplitudes are the stern's)
        vbar = work[e, C_VBAR]
        force_scale = cfg[K_MASS] * vbar * vbar / length
        delta, cost, hit = system.period_tow_in(
            work[e, 0 : dynamics.N_STATE], row, tow, tables, work[e, C_DELTA], work[e, C_DELTA_CMD], vbar,
            work[e, C_U_MBAR], p, dt, n_sub, force_scale, q, r, y, wi, stages,
        )  # fmt: skip
        if not (_all_finite(nodes) and math.isfinite(tow[system.T_TOP])):
            work[e, 0] = math.nan  # a blown-up node: the fish's finiteness check restores the row
        if end_period(work, e, obs, prev, tmp, cfg, row, delta, cost, hit, xi_before):
            nodes[:] = saved
            tow[system.T_TOP] = top
    return -1


@njit(cache=True, error_model="numpy")
def step_tow_single(work, obs, action, cfg, waves, base):
    """One step of a single env (row 0); kicks drawn by the caller into C_KICKS/C_JUMP."""
    stepping = np.ones(1, dtype=np.bool_)
    return _advance_tow(work, obs, action, cfg, stepping, waves, base)


@njit(cache=True, error_model="numpy")
def step_tow_vector(work, obs, actions, cfg, rngs, stepping, waves, base):
    """Draw the kicks of rows ``stepping`` from ``rngs[e]``, then one control period for them."""
    bad = _checked_kicks(work, actions, cfg, rngs, stepping)
    if bad >= 0:
        return bad
    return _advance_tow(work, obs, actions, cfg, stepping, waves, base)


@njit(cache=True)
def reset_tow_rows(waves, work, cfg, rows, base):
    """Stern at its t = 0 state (amplitudes already written), the static shape (trimmed per row's
    speed and tow force by the caller) moved with it, ξ and the tension set."""
    p = cfg[: dynamics.N_PARAMS]
    for j in range(rows.shape[0]):
        e = rows[j]
        row = waves[e]
        row[cable.W_TIME] = 0.0
        cable.depressor_end(row)
        for i in range(4):
            row[cable.W_DEP0 + i] = row[cable.W_DEP1 + i]
        system.reset_tow(row, row[base:], work[e, : dynamics.N_STATE], p, work[e, C_VBAR])


def stern_amplitudes(omega: np.ndarray, amplitude: np.ndarray, phase: np.ndarray, speed: float, vessel) -> tuple:
    """Encounter frequencies and complex heave amplitudes (m, down) of the stern tow point for one
    sea (the v1 chain's tow-point motion, :func:`towfish_env.sea.waves.tow_point_rao`, before the depressor)."""
    from towfish_env.sea import waves

    we = waves.encounter_frequency(omega, speed)
    vertical = waves.tow_point_rao(omega, vessel, speed)[2]
    return we, amplitude * vertical * np.exp(1j * phase)


def write_stern(row: np.ndarray, we: np.ndarray, heave: np.ndarray, dt: float) -> None:
    """The stern's amplitude blocks (no surge) into a waves row, as v1's depressor blocks."""
    n = we.shape[0]
    b = cable.W_HEAD
    row[b : b + 2 * n] = 0.0
    row[b + 2 * n : b + 3 * n] = heave.real
    row[b + 3 * n : b + 4 * n] = heave.imag
    row[b + 4 * n : b + 5 * n] = np.cos(we * dt)
    row[b + 5 * n : b + 6 * n] = np.sin(we * dt)
    row[b + 6 * n : b + 7 * n] = we
    row[cable.W_NCOMP] = n


# ---- cable="moordyn": the fish stepped here, the lines by MoorDyn (towfish_env.sea.tow.reference) ----
# The period is :func:`towfish_env.sea.tow.system.period_tow`'s (fin, rail stops, cost quadrature per
# sub-step) with the nose force held over each sub-step, as MoorDyn returned it: the env's Python loop
# alternates one MoorDyn step and one :func:`held_substep`.
H_DELTA = 0  # fin angle (rad)
H_COST = 1  # stage cost at the sub-step's end
H_INTEGRAL = 2  # cost integral so far (s)
H_HIT = 3  # 1.0 once the mass touched a stop
H_SWITCH = 4  # the exact fin's switch time (s)
H_WIDTH = 5


@register_jitable
def _ends(y, row, tow, tau, p, vbar, out):
    """Stern (at ``tau`` s into the period) and nose: x, z, ẋ, ż of each into out[0:8]."""
    system._stern_state(row, tow, tau, out, 0)
    out[4], out[5], out[6], out[7] = lumped_cable._nose(y, p, vbar)


@njit(cache=True)
def begin_held_period(work, action, cfg, prev, row, y, acc, ends):
    """Row 0's action applied (the kicks already drawn), the stern advanced one period, y = (fish state,
    ξ), the fin's start into ``acc`` (:data:`H_DELTA`...), the ends' states at τ = 0 into ``ends``.
    Returns −1, or 0 if the action is not finite (then nothing changed)."""
    stepping = np.ones(1, dtype=np.bool_)
    bad, _, _ = _begin_period(work, action, cfg, stepping)
    if bad >= 0:
        return bad
    _apply_action(work, 0, action, cfg, int(cfg[K_NACT]), prev)
    p, q, r, dt, _, length = period_config(cfg)
    cable.advance_depressor(row, dt)
    for i in range(dynamics.N_STATE):
        y[i] = work[0, i]
    y[7] = row[cable.W_XI]
    delta0, cmd = work[0, C_DELTA], work[0, C_DELTA_CMD]
    vbar = work[0, C_VBAR]
    exact = p[dynamics.P_FIN_EXACT] != 0.0
    t_switch = dynamics.fin_switch_time(delta0, cmd, p) if exact else 0.0
    delta = dynamics.fin_exact(delta0, cmd, p, 0.0, t_switch) if exact else delta0
    acc[H_DELTA] = delta
    acc[H_COST] = dynamics._stage_cost(y, delta, work[0, C_U_MBAR], vbar, length, cfg[K_MASS] * vbar * vbar / length,
                                       q, r)  # fmt: skip
    acc[H_INTEGRAL] = 0.0
    acc[H_HIT] = 0.0
    acc[H_SWITCH] = t_switch
    _ends(y, row, row[tow_base(row) :], 0.0, p, vbar, ends)
    return -1


@njit(cache=True)
def held_substep(y, j, work, cfg, row, acc, fnx, fnz, ends):
    """Sub-step ``j`` of the period: the fish (and ξ) by RK4 under the nose force (fnx, fnz) (frame
    x, z) held, the fin, rail stops and cost as :func:`towfish_env.sea.tow.system.period_tow`; then
    the ends' states at the sub-step's end into ``ends``."""
    p, q, r, dt, n_sub, length = period_config(cfg)
    vbar = work[0, C_VBAR]
    delta0, cmd, u = work[0, C_DELTA], work[0, C_DELTA_CMD], work[0, C_U_MBAR]
    force_scale = cfg[K_MASS] * vbar * vbar / length
    exact = p[dynamics.P_FIN_EXACT] != 0.0
    t_switch = acc[H_SWITCH]
    h = dt / n_sub
    t = j * h
    t_end = (j + 1) * h
    delta = acc[H_DELTA]
    k = np.empty((5, 8))
    k1, k2, k3, k4, yt = k[0], k[1], k[2], k[3], k[4]
    while t < t_end:
        if exact:
            t_b = t_switch if t < t_switch < t_end else t_end
            d_a = dynamics.fin_exact(delta0, cmd, p, t, t_switch)
            d_m = dynamics.fin_exact(delta0, cmd, p, 0.5 * (t + t_b), t_switch)
            delta = dynamics.fin_exact(delta0, cmd, p, t_b, t_switch)
        else:
            t_b = t_end
            delta = dynamics._fin_update(delta, cmd, p, h)
            d_a = delta
            d_m = delta
        hh = t_b - t
        system._fish_towed(y, fnx, fnz, vbar, d_a, u, p, k1)
        for i in range(8):
            yt[i] = y[i] + 0.5 * hh * k1[i]
        system._fish_towed(yt, fnx, fnz, vbar, d_m, u, p, k2)
        for i in range(8):
            yt[i] = y[i] + 0.5 * hh * k2[i]
        system._fish_towed(yt, fnx, fnz, vbar, d_m, u, p, k3)
        for i in range(8):
            yt[i] = y[i] + hh * k3[i]
        system._fish_towed(yt, fnx, fnz, vbar, delta, u, p, k4)
        for i in range(8):
            y[i] += hh / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        if dynamics._apply_rail_stop(y, p):
            acc[H_HIT] = 1.0
        cost = dynamics._stage_cost(y, delta, u, vbar, length, force_scale, q, r)
        acc[H_INTEGRAL] += 0.5 * hh * (acc[H_COST] + cost)
        acc[H_COST] = cost
        t = t_b
    acc[H_DELTA] = delta
    _ends(y, row, row[tow_base(row) :], t_end, p, vbar, ends)


@njit(cache=True)
def end_held_period(work, obs, prev, cfg, row, y, acc, xi_before):
    """The period's fish state and ξ written back from y, then :func:`towfish_env.envs.waves_kernel.end_period`
    (observation, checks, reward): True where the state was not finite and was restored."""
    for i in range(dynamics.N_STATE):
        work[0, i] = y[i]
    row[cable.W_XI] = y[7]
    vbar = work[0, C_VBAR]
    length = cfg[dynamics.P_L]
    cost = acc[H_INTEGRAL] * vbar / length
    tmp = np.empty(N_OBS, dtype=np.float32)
    return end_period(work, 0, obs, prev, tmp, cfg, row, acc[H_DELTA], cost, acc[H_HIT], xi_before)
