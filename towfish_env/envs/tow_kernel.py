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
    _apply_action,
    _begin_period,
    _checked_kicks,
)
from towfish_env.envs.waves_kernel import end_period, period_config
from towfish_env.physics import dynamics
from towfish_env.sea import cable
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
