r"""Compiled env logic shared by :class:`~towfish_env.towfish.TowFishEnv` and the batched env.

Everything an env step does besides bookkeeping runs here, in one numba call: action clipping
and scaling, the pitch-rate kick, :func:`towfish_env.dynamics.step_batch` (the one physics
kernel), the observation, the finiteness and envelope checks, the reward and the info values.
The single env calls :func:`step_single` with one row; the batched env calls
:func:`step_vector` with N rows. Both run the same source, so a batch of N reproduces N single
envs to the last bit.

Per-env data lives in one float64 ``work`` array of shape (N, ``N_COLS``) (columns ``C_*``):
few arguments make the Python → numba call cheap, which is most of a single step's cost.
Constants live in one float64 ``cfg`` vector (offsets ``K_*``), built once by
:func:`pack_config`.

Random numbers of the batched env: each env owns a NumPy ``Generator`` (PCG64) seeded as
gymnasium seeds a single env. Its raw 64-bit outputs are prefetched into ``raw`` (N, B), and the
kernels below turn them into Poisson, normal and uniform draws with NumPy's own algorithms
(multiplication method for λ < 10, the 256-layer ziggurat with NumPy's tables, ``lo + (hi − lo)
u``), so each env consumes its stream exactly as ``TowFishEnv`` does through
``np_random.poisson`` / ``normal`` / ``uniform``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable

# NumPy's ziggurat tables, as vendored by numba for its own np.random.Generator support.
from numba.np.random._constants import fi_double, ki_double, wi_double, ziggurat_nor_inv_r, ziggurat_nor_r

from towfish_env import dynamics
from towfish_env.parameters import SPEED_HALF, SPEED_MID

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
N_COLS = 27

# ---- offsets into the config vector ----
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
K_KICK_ENLAM = K_KICK_LAM + 1  # exp(−λ)
K_KICK_STD = K_KICK_ENLAM + 1  # kick standard deviation (deg/s)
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
    # The same product and exp as TowFishEnv's `np_random.poisson(kick_rate * dt)` (NumPy: exp(−λ)).
    cfg[K_KICK_ON] = float(kick_rate > 0.0)
    cfg[K_KICK_LAM] = kick_rate * dt
    cfg[K_KICK_ENLAM] = math.exp(-(kick_rate * dt))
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


@register_jitable
def _advance(work, obs, actions, cfg, stepping):
    """One control period for the rows where ``stepping``; kicks must be in C_KICKS/C_JUMP.

    Returns −1, or the first row whose action is not finite (then nothing was changed).
    """
    n = work.shape[0]
    n_act = int(cfg[K_NACT])
    bad = _first_nonfinite_action(actions, stepping, n_act)
    if bad >= 0:
        return bad
    uses_fins = cfg[K_USES_FINS] != 0.0
    uses_mass = cfg[K_USES_MASS] != 0.0
    prev = np.empty((n, dynamics.N_STATE + 1))
    tmp = np.empty(N_OBS, dtype=np.float32)
    for e in range(n):
        if not stepping[e]:
            continue
        base = e * n_act
        cmd = 0.0
        force = 0.0
        if uses_fins:
            cmd = min(max(float(actions[base]), -1.0), 1.0) * cfg[K_FIN_MAX]
        if uses_mass:
            force = min(max(float(actions[base + n_act - 1]), -1.0), 1.0) * cfg[K_FORCE_MAX]
        work[e, C_DELTA_CMD] = cmd
        work[e, C_U_MBAR] = force
        if work[e, C_KICKS] > 0.0:
            work[e, 2] += work[e, C_JUMP]
        for i in range(dynamics.N_STATE):
            prev[e, i] = work[e, i]
        prev[e, 7] = work[e, C_DELTA]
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
def step_single(work, obs, action, cfg):
    """One step of a single env (row 0). Kicks were drawn by the caller into C_KICKS/C_JUMP.

    Returns −1, or 0 if the action is not finite (then nothing was changed).
    """
    stepping = np.ones(1, dtype=np.bool_)
    return _advance(work, obs, action, cfg, stepping)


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


# ---- NumPy's distributions on a prefetched raw PCG64 stream ----
# A read past the end of the buffer returns 0 (every loop below then ends) and the caller
# discards the row's draws: the cursor is only committed when it stayed inside the buffer.


@register_jitable
def _next_uint64(raw, e, c):
    if c < raw.shape[1]:
        return raw[e, c]
    return np.uint64(0)


@register_jitable
def _next_double(raw, e, c):
    """NumPy's next_double: the top 53 bits of one 64-bit output, times 2⁻⁵³."""
    return float(_next_uint64(raw, e, c) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@register_jitable
def _poisson_mult(raw, e, c, enlam):
    """NumPy's random_poisson for 0 < λ < 10 (multiplication method). Returns (k, cursor)."""
    k = 0
    prod = 1.0
    while True:
        prod *= _next_double(raw, e, c)
        c += 1
        if prod > enlam:
            k += 1
        else:
            return k, c


ZIGGURAT_K = np.ascontiguousarray(ki_double, dtype=np.uint64)
"""NumPy's ziggurat tables, passed to the kernels as arguments (parallel kernels cannot be cached
with large global arrays): ``ZIGGURAT_K`` = ki_double, ``ZIGGURAT_WF`` = [wi_double, fi_double]."""
ZIGGURAT_WF = np.ascontiguousarray(np.stack([wi_double, fi_double]), dtype=np.float64)


@register_jitable
def _standard_normal(raw, e, c, ki, wf):
    """NumPy's random_standard_normal (ziggurat). Returns (z, cursor)."""
    wi = wf[0]
    fi = wf[1]
    while True:
        r = _next_uint64(raw, e, c)
        c += 1
        idx = int(r & np.uint64(0xFF))
        r = r >> np.uint64(8)
        sign = r & np.uint64(1)
        rabs = (r >> np.uint64(1)) & np.uint64(0x000FFFFFFFFFFFFF)
        x = float(rabs) * wi[idx]
        if sign != np.uint64(0):
            x = -x
        if rabs < ki[idx]:
            return x, c
        if idx == 0:
            while True:
                xx = -ziggurat_nor_inv_r * math.log1p(-_next_double(raw, e, c))
                yy = -math.log1p(-_next_double(raw, e, c + 1))
                c += 2
                if yy + yy > xx * xx:
                    if ((rabs >> np.uint64(8)) & np.uint64(1)) != np.uint64(0):
                        return -(ziggurat_nor_r + xx), c
                    return ziggurat_nor_r + xx, c
        else:
            u = _next_double(raw, e, c)
            c += 1
            if (fi[idx - 1] - fi[idx]) * u + fi[idx] < math.exp(-0.5 * x * x):
                return x, c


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
def _draw_and_advance(work, obs, actions, cfg, raw, cursor, stepping, status, zk, zwf):
    """Body of :func:`step_vector` on a block of rows (the parallel version runs one per thread)."""
    n = work.shape[0]
    bad = _first_nonfinite_action(actions, stepping, int(cfg[K_NACT]))
    if bad >= 0:
        return -(bad + 1)
    kicks_on = cfg[K_KICK_ON] != 0.0
    lam = cfg[K_KICK_LAM]
    enlam = cfg[K_KICK_ENLAM]
    std = cfg[K_KICK_STD]
    go = stepping.copy()
    n_short = 0
    jumps = np.empty(16)
    for e in range(n):
        status[e] = 0
        if not stepping[e]:
            continue
        work[e, C_KICKS] = 0.0
        if not kicks_on:  # TowFishEnv draws nothing
            continue
        k = 0
        c = cursor[e]
        if lam != 0.0:  # NumPy's poisson(0) returns 0 without a draw
            k, c = _poisson_mult(raw, e, c, enlam)
        jump = 0.0
        if k > 0:
            if k > jumps.shape[0]:
                jumps = np.empty(k)
            for j in range(k):
                z, c = _standard_normal(raw, e, c, zk, zwf)
                jumps[j] = 0.0 + std * z  # NumPy's normal(loc, scale): loc + scale · z
            jump = _pairwise_sum(jumps, k) * DEG2RAD
        if c > raw.shape[1]:
            status[e] = 1
            go[e] = False
            n_short += 1
            continue
        cursor[e] = c
        work[e, C_KICKS] = k
        work[e, C_JUMP] = jump
    _advance(work, obs, actions, cfg, go)
    return n_short


@njit(cache=True)
def step_vector(work, obs, actions, cfg, raw, cursor, stepping, status, zk, zwf):
    """Draw the kicks from each row's stream, then one control period for rows ``stepping``.

    ``status[e]`` is set to 1 for a row whose stream buffer ran out (that row was left
    untouched: refill it and call again for those rows). Returns the number of such rows, or
    −(e + 1) if row e's action is not finite (then nothing was changed). ``zk``, ``zwf``:
    :data:`ZIGGURAT_K`, :data:`ZIGGURAT_WF`.
    """
    return _draw_and_advance(work, obs, actions, cfg, raw, cursor, stepping, status, zk, zwf)


@njit(cache=True, parallel=True)
def step_vector_parallel(work, obs, actions, cfg, raw, cursor, stepping, status, zk, zwf, n_blocks):
    """:func:`step_vector` with the rows split into ``n_blocks`` blocks run by numba's threads.

    Rows are independent, so the result is the same to the last bit for any thread count.
    """
    n = work.shape[0]
    n_act = int(cfg[K_NACT])
    for e in range(n):  # validate everything first: nothing may change on bad input
        if stepping[e]:
            for j in range(n_act):
                if not math.isfinite(actions[e * n_act + j]):
                    return -(e + 1)
    n_blocks = max(1, min(n_blocks, n))
    size = (n + n_blocks - 1) // n_blocks
    short = np.zeros(n_blocks, dtype=np.int64)
    for b in prange(n_blocks):
        lo = b * size
        hi = min(n, lo + size)
        if lo < hi:
            short[b] = _draw_and_advance(
                work[lo:hi],
                obs[lo:hi],
                actions[lo * n_act : hi * n_act],
                cfg,
                raw[lo:hi],
                cursor[lo:hi],
                stepping[lo:hi],
                status[lo:hi],
                zk,
                zwf,
            )
    return short.sum()
