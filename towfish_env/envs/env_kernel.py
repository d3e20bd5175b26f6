r"""Compiled env logic shared by :class:`~towfish_env.envs.towfish_v0.TowFishEnv` and the batched env.

Everything an env step does besides bookkeeping runs here, in one numba call: action clipping
and scaling, the pitch-rate kick, :func:`towfish_env.physics.dynamics.step_batch` (the one physics
kernel), the observation, the finiteness and envelope checks, the reward and the info values.
The single env calls :func:`step_single` with one row; the batched env calls
:func:`step_vector` with N rows. Both run the same source, so a batch of N reproduces N single
envs to the last bit.

Per-env data lives in one float64 ``work`` array of shape (N, ``N_COLS``) (columns ``C_*``):
few arguments make the Python → numba call cheap, which is most of a single step's cost.
Constants live in one float64 ``cfg`` vector (offsets ``K_*``), built once by
:func:`pack_config`.

Random numbers: every env owns a NumPy ``Generator``, seeded by gymnasium (the vector env seeds
env i as a single env reset with ``seed + i``). The single env draws its pitch-rate kicks with
``np_random.poisson`` / ``normal(size=k).sum()``; the batched kernels take the N generators in
a numba typed list and call the same methods through numba, which produces NumPy's numbers and
advances the Python generators themselves. The kicks' sum is taken in NumPy's pairwise order,
so a row consumes and combines its stream exactly as a single env does.

:data:`INFO_COLUMNS` maps the info keys to work columns; the rest of the Python side (the info
dict, reset options) is :mod:`towfish_env.envs.env_contract`. The module runs to ~490 lines because
the column layout, its packer and the kernels that read it are one contract; NumPy's pairwise
sum (~80 lines) is here because the kernels' bit-identity with the single env needs it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable
from numba.typed import List

from towfish_env.physics import dynamics
from towfish_env.physics.parameters import SPEED_HALF, SPEED_MID

DEG2RAD = math.pi / 180.0  # the constant of CPython's math.radians
RAD2DEG = 180.0 / math.pi  # and of math.degrees
N_OBS = 9

# ---- columns of the per-env work array ----
C_DELTA = 7  # applied fin angle δS (rad); columns 0-6 are the state x
C_VBAR = 8  # nominal speed V̄ (m/s)
C_FBAR = 9  # trim towing force F̄ (N)
C_DELTA_CMD = 10  # fin command (rad)
C_U_MBAR = 11  # moving-mass force (N)
C_COST = 12  # raw cost of the period from step_batch
C_HIT = 13  # 1.0 where the mass touched a stop
C_JUMP = 14  # pitch-rate kick ΔΩ2 (rad/s) to add before the step
C_KICKS = 15  # number of kicks this step
C_SPEED_OBS = 16  # (V̄ − 1.75) / 1.25
C_REWARD = 17
C_TERMINATED = 18
C_NONFINITE = 19  # 1.0 when the step produced a non-finite state (the state was restored)
C_RATE_LIMITED = 20
C_INFO_COST = 21  # cost reported in info (0 after a non-finite step)
C_THETA_DEG = 22
C_DELTA_DEG = 23
C_DELTA_CMD_DEG = 24
C_FIN_SAT = 25
C_FORCE_SAT = 26
C_CONSTRAINT = 27  # constraint cost: the number of limits hit this step (fin angle, fin rate, force, rail stop)
N_COLS = 28


# info key -> (work column, type): the keys and types of an env's info
INFO_COLUMNS: dict[str, tuple[int, type]] = {
    "speed": (C_VBAR, float),
    "theta_deg": (C_THETA_DEG, float),
    "depth_m": (0, float),
    "r1_m": (5, float),
    "delta_s_deg": (C_DELTA_DEG, float),
    "delta_s_cmd_deg": (C_DELTA_CMD_DEG, float),
    "u_mbar_N": (C_U_MBAR, float),
    "fin_saturated": (C_FIN_SAT, bool),
    "fin_rate_limited": (C_RATE_LIMITED, bool),
    "force_saturated": (C_FORCE_SAT, bool),
    "rail_stop": (C_HIT, bool),
    "constraint_cost": (C_CONSTRAINT, float),
    "cost": (C_INFO_COST, float),
    "kicks": (C_KICKS, int),
}

# ---- offsets into the config vector ----
# numba's cache captures these as constants and keys on this file: edit it when dynamics.N_PARAMS changes.
K_MASS = dynamics.N_PARAMS
K_DT = K_MASS + 1
K_NSUB = K_DT + 1
K_Q = K_NSUB + 1
K_R = K_Q + dynamics.N_STATE
K_FIN_MAX = K_R + dynamics.N_INPUT
K_FORCE_MAX = K_FIN_MAX + 1
K_USES_FINS = K_FORCE_MAX + 1
K_USES_MASS = K_USES_FINS + 1
K_NACT = K_USES_MASS + 1
K_HIGH = K_NACT + 1
K_PENALTY = K_HIGH + N_OBS
K_KICK_ON = K_PENALTY + 1  # 1.0 if kick_rate > 0 (TowFishEnv then draws every step)
K_KICK_LAM = K_KICK_ON + 1  # λ = kick_rate · dt
K_KICK_STD = K_KICK_LAM + 1  # kick standard deviation (deg/s)
N_CFG = K_KICK_STD + 1


def pack_config(
    kernel_params: np.ndarray,
    mass: float,
    dt: float,
    n_substeps: int,
    q_diag: np.ndarray,
    r_diag: np.ndarray,
    fin_max: float,
    force_max: float,
    uses_fins: bool,
    uses_mass: bool,
    n_act: int,
    obs_high: np.ndarray,
    failure_penalty: float,
    kick_rate: float,
    kick_std_deg_s: float,
) -> np.ndarray:
    """Pack everything the env kernels read into one float64 vector (offsets ``K_*``)."""
    cfg = np.zeros(N_CFG)
    cfg[: dynamics.N_PARAMS] = kernel_params
    cfg[K_MASS] = mass
    cfg[K_DT] = dt
    cfg[K_NSUB] = n_substeps
    cfg[K_Q : K_Q + dynamics.N_STATE] = q_diag
    cfg[K_R : K_R + dynamics.N_INPUT] = r_diag
    cfg[K_FIN_MAX] = fin_max
    cfg[K_FORCE_MAX] = force_max
    cfg[K_USES_FINS] = float(uses_fins)
    cfg[K_USES_MASS] = float(uses_mass)
    cfg[K_NACT] = n_act
    cfg[K_HIGH : K_HIGH + N_OBS] = np.asarray(obs_high, dtype=np.float32)  # float32 bounds, held exactly
    cfg[K_PENALTY] = failure_penalty
    # The same product as TowFish-v0's `np_random.poisson(kick_rate * dt)`.
    cfg[K_KICK_ON] = float(kick_rate > 0.0)
    cfg[K_KICK_LAM] = kick_rate * dt
    cfg[K_KICK_STD] = kick_std_deg_s
    return cfg


# ----------------------------------------------------------------------------------------------
# Shared per-row pieces
# ----------------------------------------------------------------------------------------------


@register_jitable
def _info_columns(work, e, cfg):
    """Degrees and saturation flags reported in ``info``."""
    work[e, C_THETA_DEG] = work[e, 1] * RAD2DEG
    work[e, C_DELTA_DEG] = work[e, C_DELTA] * RAD2DEG
    work[e, C_DELTA_CMD_DEG] = work[e, C_DELTA_CMD] * RAD2DEG
    work[e, C_FIN_SAT] = 1.0 if abs(work[e, C_DELTA]) >= cfg[K_FIN_MAX] * (1.0 - 1e-9) else 0.0
    work[e, C_FORCE_SAT] = 1.0 if abs(work[e, C_U_MBAR]) >= cfg[K_FORCE_MAX] * (1.0 - 1e-9) else 0.0
    work[e, C_CONSTRAINT] = work[e, C_FIN_SAT] + work[e, C_RATE_LIMITED] + work[e, C_FORCE_SAT] + work[e, C_HIT]


@register_jitable
def _observe(work, e, cfg, out):
    """Observation of row ``e`` into the float32 vector ``out`` (x̃ = T_x x, as state_scale)."""
    length = cfg[dynamics.P_L]
    v = work[e, C_VBAR]
    out[0] = work[e, 0] * (1.0 / length)
    out[1] = work[e, 1]
    out[2] = work[e, 2] * (length / v)
    out[3] = work[e, 3] * (1.0 / v)
    out[4] = work[e, 4] * (1.0 / v)
    out[5] = work[e, 5] * (1.0 / length)
    out[6] = work[e, 6] * (1.0 / v)
    out[7] = work[e, C_DELTA] / cfg[K_FIN_MAX]
    out[8] = work[e, C_SPEED_OBS]


@register_jitable
def _finish_row(work, e, obs, prev, tmp, cfg):
    """After the physics: observation, failure checks, reward, info columns of row ``e``."""
    _observe(work, e, cfg, tmp)
    cost = work[e, C_COST]
    finite = math.isfinite(cost)
    outside = False
    for i in range(N_OBS):
        if not math.isfinite(tmp[i]):
            finite = False
        elif abs(tmp[i]) > cfg[K_HIGH + i]:
            outside = True
    terminated = (not finite) or outside
    if finite:
        for i in range(N_OBS):
            obs[e, i] = tmp[i]
    else:
        # Restore the state before the step and keep the last observation.
        for i in range(dynamics.N_STATE):
            work[e, i] = prev[e, i]
        cost = 0.0
    if terminated:
        for i in range(N_OBS):
            high = cfg[K_HIGH + i]
            obs[e, i] = min(max(obs[e, i], -high), high)
        reward = -cost - cfg[K_PENALTY]
    else:
        reward = -cost
    delta = work[e, C_DELTA]
    cmd = work[e, C_DELTA_CMD]
    work[e, C_RATE_LIMITED] = 1.0 if (abs(delta - cmd) > 1e-12 and abs(prev[e, 7] - cmd) > 1e-12) else 0.0
    work[e, C_REWARD] = reward
    work[e, C_TERMINATED] = 1.0 if terminated else 0.0
    work[e, C_NONFINITE] = 0.0 if finite else 1.0
    work[e, C_INFO_COST] = cost
    _info_columns(work, e, cfg)


@register_jitable
def _first_nonfinite_action(actions, stepping, n_act):
    """The first stepping row whose action has a NaN or inf, or −1."""
    for e in range(stepping.shape[0]):
        if stepping[e]:
            for j in range(n_act):
                if not math.isfinite(actions[e * n_act + j]):
                    return e
    return -1


@njit(cache=True)
def first_nonfinite_action(actions, stepping, n_act):
    """The kernels' action check, callable before anything is reset: the first row of ``stepping``
    whose action has a NaN or inf, or −1."""
    return _first_nonfinite_action(actions, stepping, n_act)


@register_jitable(inline="always")  # inlined as the loop body it replaced: no per-row call
def _apply_action(work, e, actions, cfg, n_act, prev):
    """Row ``e``'s action clipped to [−1, 1] and scaled into C_DELTA_CMD/C_U_MBAR, its kick
    applied, and the state it steps from saved in ``prev[e]`` (restored after a non-finite step)."""
    base = e * n_act
    cmd = 0.0
    force = 0.0
    if cfg[K_USES_FINS] != 0.0:
        cmd = min(max(float(actions[base]), -1.0), 1.0) * cfg[K_FIN_MAX]
    if cfg[K_USES_MASS] != 0.0:
        force = min(max(float(actions[base + n_act - 1]), -1.0), 1.0) * cfg[K_FORCE_MAX]
    work[e, C_DELTA_CMD] = cmd
    work[e, C_U_MBAR] = force
    if work[e, C_KICKS] > 0.0:
        dynamics.apply_kick(work[e], work[e, C_JUMP], cfg)  # cfg starts with the physics parameters
    for i in range(dynamics.N_STATE):
        prev[e, i] = work[e, i]
    prev[e, 7] = work[e, C_DELTA]


@register_jitable
def _begin_period(work, actions, cfg, stepping):
    """The start of every compiled control period: (−1, or the first row whose action is not finite,
    the rows' previous states, an observation's scratch). Nothing is changed."""
    bad = _first_nonfinite_action(actions, stepping, int(cfg[K_NACT]))
    return bad, np.empty((work.shape[0], dynamics.N_STATE + 1)), np.empty(N_OBS, dtype=np.float32)


@register_jitable
def _checked_kicks(work, actions, cfg, rngs, stepping):
    """The batched steps' start: −1 after drawing the kicks of rows ``stepping`` from ``rngs[e]``, or
    the first row whose action is not finite (then nothing was drawn)."""
    bad = _first_nonfinite_action(actions, stepping, int(cfg[K_NACT]))
    if bad < 0:
        _draw_kicks(work, cfg, rngs, stepping, 0, work.shape[0], np.empty(16))
    return bad


@register_jitable
def _advance(work, obs, actions, cfg, stepping):
    """One control period for the rows where ``stepping``; kicks must be in C_KICKS/C_JUMP.

    Returns −1, or the first row whose action is not finite (then nothing was changed).
    """
    n = work.shape[0]
    bad, prev, tmp = _begin_period(work, actions, cfg, stepping)
    if bad >= 0:
        return bad
    for e in range(n):
        if stepping[e]:
            _apply_action(work, e, actions, cfg, int(cfg[K_NACT]), prev)
    # The physics, called on each run of consecutive stepping rows.
    n_sub = int(cfg[K_NSUB])
    p = cfg[: dynamics.N_PARAMS]
    q = cfg[K_Q : K_Q + dynamics.N_STATE]
    r = cfg[K_R : K_R + dynamics.N_INPUT]
    lo = 0
    while lo < n:
        if not stepping[lo]:
            lo += 1
            continue
        hi = lo + 1
        while hi < n and stepping[hi]:
            hi += 1
        dynamics.step_batch(
            work[lo:hi, 0 : dynamics.N_STATE],
            work[lo:hi, C_DELTA],
            work[lo:hi, C_VBAR],
            work[lo:hi, C_FBAR],
            work[lo:hi, C_DELTA_CMD],
            work[lo:hi, C_U_MBAR],
            p,
            cfg[K_MASS],
            cfg[K_DT],
            n_sub,
            q,
            r,
            work[lo:hi, C_COST],
            work[lo:hi, C_HIT],
        )
        lo = hi
    for e in range(n):
        if stepping[e]:
            _finish_row(work, e, obs, prev, tmp, cfg)
    return -1


# ----------------------------------------------------------------------------------------------
# Entry points
# ----------------------------------------------------------------------------------------------


@njit(cache=True)
def reset_rows(work, obs, cfg, rows, speeds, fbars, states):
    """Put rows ``rows`` at rest at ``speeds`` (tow forces ``fbars``) in ``states`` (len(rows), 7)."""
    tmp = np.empty(N_OBS, dtype=np.float32)
    for j in range(rows.shape[0]):
        e = rows[j]
        for i in range(N_COLS):
            work[e, i] = 0.0
        for i in range(dynamics.N_STATE):
            work[e, i] = states[j, i]
        speed = speeds[j]
        work[e, C_VBAR] = speed
        work[e, C_FBAR] = fbars[j]
        work[e, C_SPEED_OBS] = (speed - SPEED_MID) / SPEED_HALF
        _observe(work, e, cfg, tmp)
        for i in range(N_OBS):
            obs[e, i] = tmp[i]
        _info_columns(work, e, cfg)


# ---- the pitch-rate kicks, drawn from each row's Generator ----


@njit(cache=True)
def _new_rng_list(rng):
    out = List()
    out.append(rng)
    return out


@njit(cache=True)
def _append_rng(rngs, rng):
    rngs.append(rng)


@njit(cache=True)
def set_rng(rngs, e, rng):
    """Make ``rng`` the Generator of row ``e`` of a list from :func:`rng_list`."""
    rngs[e] = rng


def rng_list(generators: list[np.random.Generator]) -> Any:
    """The numba typed list of ``generators`` the kernels draw from (built by cached compiled
    code: the typed list's own Python methods would be compiled anew in every process)."""
    rngs = _new_rng_list(generators[0])
    for rng in generators[1:]:
        _append_rng(rngs, rng)
    return rngs


@register_jitable
def _pairwise_block(a, lo, n):
    """NumPy's pairwise summation of a[lo:lo+n] for n <= 128 (one block)."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    m = n - n % 8
    for i in range(8, m, 8):
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for i in range(lo + m, lo + n):
        res += a[i]
    return res


@register_jitable
def _pairwise_half(n):
    h = n // 2
    return h - h % 8


@register_jitable
def _pairwise_sum(a, n):
    """``a[:n].sum()`` in NumPy's order: blocks of <= 128 split in halves, as its recursion.

    Written as a loop with an explicit stack: numba's on-disk cache does not support recursion.
    """
    if n <= 128:
        return _pairwise_block(a, 0, n)
    los = np.zeros(64, dtype=np.int64)
    ns = np.zeros(64, dtype=np.int64)
    waiting_right = np.zeros(64, dtype=np.bool_)
    left = np.zeros(64)
    depth = 0
    ns[0] = n
    while True:
        if ns[depth] > 128:  # descend into the left half
            h = _pairwise_half(ns[depth])
            waiting_right[depth] = False
            los[depth + 1] = los[depth]
            ns[depth + 1] = h
            depth += 1
            continue
        val = _pairwise_block(a, los[depth], ns[depth])
        while True:  # hand the value up until a parent still needs its right half
            if depth == 0:
                return val
            depth -= 1
            if not waiting_right[depth]:
                left[depth] = val
                waiting_right[depth] = True
                h = _pairwise_half(ns[depth])
                los[depth + 1] = los[depth] + h
                ns[depth + 1] = ns[depth] - h
                depth += 1
                break
            val = left[depth] + val


@njit(cache=True)
def pairwise_sum(a):
    """``a.sum()`` of a 1-D float64 array with NumPy's summation order (bit-identical)."""
    return _pairwise_sum(a, a.shape[0])


@register_jitable
def _draw_kicks(work, cfg, rngs, stepping, lo, hi, jumps):
    """Kicks of rows [lo, hi) that step, into C_KICKS/C_JUMP, as ``TowFishEnv.step`` draws them:
    ``k = poisson(kick_rate · dt)``, then ``radians(normal(0, std, size=k).sum())``."""
    if cfg[K_KICK_ON] == 0.0:  # TowFish-v0 draws nothing then
        return jumps
    lam = cfg[K_KICK_LAM]
    std = cfg[K_KICK_STD]
    for e in range(lo, hi):
        if not stepping[e]:
            continue
        rng = rngs[e]
        k = rng.poisson(lam)
        work[e, C_KICKS] = k
        if k > 0:
            if k > jumps.shape[0]:
                jumps = np.empty(k)
            for j in range(k):
                jumps[j] = rng.normal(0.0, std)
            work[e, C_JUMP] = _pairwise_sum(jumps, k) * DEG2RAD
    return jumps


@njit(cache=True)
def step_single(work, obs, action, cfg):
    """One step of a single env (row 0). Kicks were drawn by the caller into C_KICKS/C_JUMP.

    The single env draws them in Python with the same Generator methods: handing a generator
    to numba costs more per call (≈ 1.4 µs to unbox) than the draw itself.
    Returns −1, or 0 if the action is not finite (then nothing was changed).
    """
    stepping = np.ones(1, dtype=np.bool_)
    return _advance(work, obs, action, cfg, stepping)


@njit(cache=True)
def step_vector(work, obs, actions, cfg, rngs, stepping):
    """Draw the kicks of rows ``stepping`` from ``rngs[e]``, then one control period for them.

    Returns −1, or e if row e's action is not finite (then nothing was changed or drawn).
    """
    bad = _checked_kicks(work, actions, cfg, rngs, stepping)
    if bad >= 0:
        return bad
    return _advance(work, obs, actions, cfg, stepping)


@njit(cache=True, parallel=True)
def step_vector_parallel(work, obs, actions, cfg, rngs, stepping, n_blocks):
    """:func:`step_vector` with the rows split into ``n_blocks`` blocks run by numba's threads.

    Rows and their generators are independent, so the result is the same to the last bit for
    any thread count.
    """
    n = work.shape[0]
    n_act = int(cfg[K_NACT])
    bad = _first_nonfinite_action(actions, stepping, n_act)  # nothing may change on bad input
    if bad >= 0:
        return bad
    n_blocks = max(1, min(n_blocks, n))
    size = (n + n_blocks - 1) // n_blocks
    for b in prange(n_blocks):
        lo = b * size
        hi = min(n, lo + size)
        if lo < hi:
            _draw_kicks(work, cfg, rngs, stepping, lo, hi, np.empty(16))
            _advance(work[lo:hi], obs[lo:hi], actions[lo * n_act : hi * n_act], cfg, stepping[lo:hi])
    return -1
