r"""The tow chain stepped with the fish: one RK4 over the fish's seven states, its along-track
position ξ and every free node of :mod:`towfish_env.sea.tow.chain`, coupled both ways.

The fish is TowFish-v1's (:func:`towfish_env.physics.dynamics._rhs_towed` with the nose node's force, the
fin servo and cost quadrature of :func:`towfish_env.sea.lumped_cable.period_lumped`); the stern's
prescribed motion is the cubic Hermite interpolant of the waves row (:mod:`towfish_env.sea.cable`),
whose amplitudes are the stern's heave (``stern_amplitudes``) instead of v1's depressor response.

Per-env data: a "tow block" at the tail of the env's waves row: header ``T_*``, the segment table
(S × S_WIDTH), the node table ((S+1) × N_WIDTH), then x, z, ẋ, ż of the free nodes 1..S−1.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import register_jitable

from towfish_env.physics import dynamics
from towfish_env.sea import cable, lumped_cable
from towfish_env.sea.tow import chain, implicit
from towfish_env.sea.tow.chain import N_WIDTH, S_WIDTH

T_NSEG = 0  # segments S
T_DEP = 1  # depressor node index
T_SX = 2  # stern's mean position x, z (m) in the fish frame
T_SZ = 3
T_TOP = 4  # tension at the stern at the end of the period (N)
T_DEPX = 5  # depressor's mean (static) position x, z (m)
T_DEPZ = 6
T_NOSE_T = 7  # nose segment's static tension (N)
T_SCHEME = 8  # SCHEME_RK4 or SCHEME_IMPLICIT
T_HEAD = 9
SCHEME_RK4 = 0.0
"""The chain and the fish in one explicit RK4 (sub-steps bounded by the stiffest segment)."""
SCHEME_IMPLICIT = 1.0
"""The fish by RK4, the chain by :func:`towfish_env.sea.tow.implicit.chain_implicit`, in each sub-step
(:func:`_split_step`)."""


def block_width(n_seg: int) -> int:
    """Columns of the tow block for S = ``n_seg`` segments."""
    return T_HEAD + n_seg * S_WIDTH + (n_seg + 1) * N_WIDTH + 4 * (n_seg - 1)


@register_jitable
def _views(tow):
    n = int(tow[T_NSEG])
    a = T_HEAD
    seg = tow[a : a + n * S_WIDTH].reshape(n, S_WIDTH)
    a += n * S_WIDTH
    node = tow[a : a + (n + 1) * N_WIDTH].reshape(n + 1, N_WIDTH)
    a += (n + 1) * N_WIDTH
    return n, seg, node, a


@register_jitable
def node_states(tow):
    """Index of x, z, ẋ, ż of the free nodes in a tow block (what a period changes, with T_TOP)."""
    return _views(tow)[3]


def write_block(tow: np.ndarray, seg: np.ndarray, node: np.ndarray, dep: int, scheme: float = SCHEME_RK4) -> None:
    """Header and tables of a tow block (node states left for :func:`reset_tow`)."""
    n = seg.shape[0]
    tow[:] = 0.0
    tow[T_NSEG] = n
    tow[T_DEP] = dep
    tow[T_SCHEME] = scheme
    a = T_HEAD
    tow[a : a + n * S_WIDTH] = seg.ravel()
    a += n * S_WIDTH
    tow[a : a + (n + 1) * N_WIDTH] = node.ravel()


@register_jitable
def _gather(y, tow, n, a, row, dep, p, vbar, px, pz, vx, vz):
    """All node positions and velocities: stern (prescribed, dep = its displacement), free nodes
    from y[8:], nose from the fish's state."""
    px[0] = tow[T_SX] + dep[0]
    pz[0] = tow[T_SZ] + dep[1]
    vx[0] = dep[2]
    vz[0] = dep[3]
    for i in range(1, n):
        s = 8 + 4 * (i - 1)
        px[i] = y[s]
        pz[i] = y[s + 1]
        vx[i] = y[s + 2]
        vz[i] = y[s + 3]
    px[n], pz[n], vx[n], vz[n] = lumped_cable._nose(y, p, vbar)


@register_jitable
def _fish_towed(y, fnx, fnz, vbar, delta, u, p, out):
    """d/dt of the fish's seven states and ξ into out[0:8] under the nose force (fnx, fnz) (frame x, z)."""
    theta = y[1]
    ct = math.cos(theta)
    st = math.sin(theta)
    f1 = fnx * ct - fnz * st
    f3 = fnx * st + fnz * ct
    dynamics._rhs_towed(y, vbar, delta, u, p, out, True, f1, f3, -0.5 * p[dynamics.P_L] * f3)
    out[7] = (vbar + y[3]) * ct + y[4] * st - vbar


@register_jitable
def rhs(y, tau, vbar, delta, u, p, row, tow, w, out):
    """d/dt of y = (7 fish states, ξ, free nodes' x, z, ẋ, ż) at ``tau`` s into the period.

    ``w`` holds work vectors (rows: px, pz, vx, vz, ax, az of S + 1; ux, uz, len, T of S; dep, acc).
    Returns (load at the nose |F| (the force on the fish: the last segment's tension plus its half
    segment's weight and drag, what a load cell at the tow point reads), the last segment's tension,
    stern tension)."""
    n, seg, node, a = _views(tow)
    px, pz, vx, vz, ax, az = w[0], w[1], w[2], w[3], w[4], w[5]
    ux, uz, seg_len, tens = w[6], w[7], w[8], w[9]
    dep = w[10]
    acc = w[11]
    cable._hermite(row, tau, dep)
    _gather(y, tow, n, a, row, dep, p, vbar, px, pz, vx, vz)
    fnx, fnz, _ = chain.chain_accelerations(px, pz, vx, vz, seg, node, vbar, ux, uz, seg_len, tens, ax, az, acc)
    for i in range(1, n):
        s = 8 + 4 * (i - 1)
        out[s] = vx[i]
        out[s + 1] = vz[i]
        out[s + 2] = ax[i]
        out[s + 3] = az[i]
    _fish_towed(y, fnx, fnz, vbar, delta, u, p, out)
    return math.sqrt(fnx * fnx + fnz * fnz), tens[n - 1], tens[0]


@register_jitable
def _rk4(y, tau, h, vbar, d_a, d_m, d_b, u, p, row, tow, w, k):
    m = y.shape[0]
    k1, k2, k3, k4, yt = k[0], k[1], k[2], k[3], k[4]
    rhs(y, tau, vbar, d_a, u, p, row, tow, w, k1)
    for i in range(m):
        yt[i] = y[i] + 0.5 * h * k1[i]
    rhs(yt, tau + 0.5 * h, vbar, d_m, u, p, row, tow, w, k2)
    for i in range(m):
        yt[i] = y[i] + 0.5 * h * k2[i]
    rhs(yt, tau + 0.5 * h, vbar, d_m, u, p, row, tow, w, k3)
    for i in range(m):
        yt[i] = y[i] + h * k3[i]
    rhs(yt, tau + h, vbar, d_b, u, p, row, tow, w, k4)
    for i in range(m):
        y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@register_jitable
def _fish_rhs(y, tau, vbar, delta, u, p, seg, node, n, q, out):
    """d/dt of the fish's seven states and ξ (into out[0:8]) with node S−1 moving at constant velocity
    from q = (x, z, ẋ, ż) at the sub-step's start (``tau`` s after it): the nose's state
    (:func:`towfish_env.sea.lumped_cable._nose`) and :func:`_fish_towed` on one cos θ, sin θ."""
    half_l = 0.5 * p[dynamics.P_L]
    ct = math.cos(y[1])
    st = math.sin(y[1])
    v1 = vbar + y[3]
    v3n = y[4] - half_l * y[2]
    fnx, fnz, _ = implicit.nose_load(
        seg, node, n, vbar, q[0] + tau * q[2], q[1] + tau * q[3], q[2], q[3],
        y[7] + half_l * ct, y[0] - half_l * st, v1 * ct + v3n * st - vbar, -v1 * st + v3n * ct,
    )  # fmt: skip
    f1 = fnx * ct - fnz * st
    f3 = fnx * st + fnz * ct
    dynamics._rhs_towed(y, vbar, delta, u, p, out, True, f1, f3, -0.5 * p[dynamics.P_L] * f3)
    out[7] = (vbar + y[3]) * ct + y[4] * st - vbar


@register_jitable
def _stern_state(row, tow, tau, out, o):
    """The stern's x, z, ẋ, ż at ``tau`` s into the period into out[o : o + 4]."""
    for a in range(2):
        j = cable.W_POLY + 4 * a
        c1 = row[j + 1]
        c2 = row[j + 2]
        c3 = row[j + 3]
        out[o + a] = tow[T_SX + a] + row[j] + tau * (c1 + tau * (c2 + tau * c3))
        out[o + 2 + a] = c1 + tau * (2.0 * c2 + 3.0 * tau * c3)


@register_jitable
def _split_step(y, tau, h, vbar, d_a, d_m, d_b, u, p, row, tow, n, seg, node, wi, k):
    """One sub-step of the partitioned scheme: the fish (and ξ) by RK4 on the nose load with node S−1
    moving at its start velocity, then the chain by :func:`towfish_env.sea.tow.implicit.chain_implicit`
    between the stern's and the fish's nose's new states. k: RK4 stages, then q and the ends' states."""
    k1, k2, k3, k4, yt, q, ends = k[0], k[1], k[2], k[3], k[4], k[5], k[6]
    _stern_state(row, tow, tau, ends, implicit.E_STERN0)
    e = implicit.E_NOSE0
    ends[e], ends[e + 1], ends[e + 2], ends[e + 3] = lumped_cable._nose(y, p, vbar)
    s = 8 + 4 * (n - 2)
    for c in range(4):
        q[c] = y[s + c]
    _fish_rhs(y, 0.0, vbar, d_a, u, p, seg, node, n, q, k1)
    for i in range(8):
        yt[i] = y[i] + 0.5 * h * k1[i]
    _fish_rhs(yt, 0.5 * h, vbar, d_m, u, p, seg, node, n, q, k2)
    for i in range(8):
        yt[i] = y[i] + 0.5 * h * k2[i]
    _fish_rhs(yt, 0.5 * h, vbar, d_m, u, p, seg, node, n, q, k3)
    for i in range(8):
        yt[i] = y[i] + h * k3[i]
    _fish_rhs(yt, h, vbar, d_b, u, p, seg, node, n, q, k4)
    for i in range(8):
        y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    _stern_state(row, tow, tau + h, ends, implicit.E_STERN1)
    e = implicit.E_NOSE1
    ends[e], ends[e + 1], ends[e + 2], ends[e + 3] = lumped_cable._nose(y, p, vbar)
    implicit.chain_implicit(y, h, vbar, n, seg, node, ends, wi)


@register_jitable
def _readout(y, tau, vbar, p, row, tow, n, seg, node, out):
    """(nose load |F|, last segment's tension, stern segment's tension) of state y at ``tau``."""
    _stern_state(row, tow, tau, out, 0)
    nx, nz, nvx, nvz = lumped_cable._nose(y, p, vbar)
    s = 8 + 4 * (n - 2)
    fx, fz, last = implicit.nose_load(seg, node, n, vbar, y[s], y[s + 1], y[s + 2], y[s + 3], nx, nz, nvx, nvz)
    top = implicit.segment_state(seg, 0, out[0], out[1], out[2], out[3], y[8], y[9], y[10], y[11])[0]
    return math.sqrt(fx * fx + fz * fz), last, top


@register_jitable
def work_arrays(n):
    """(work vectors of :func:`rhs`, RK4 stage vectors) for S = ``n`` segments."""
    m = 8 + 4 * (n - 1)
    return np.zeros((12, n + 1)), np.zeros((8, max(m, 8)))


@register_jitable
def _pack(x, row, tow, a, y):
    for i in range(dynamics.N_STATE):
        y[i] = x[i]
    y[7] = row[cable.W_XI]
    for i in range(8, y.shape[0]):
        y[i] = tow[a + i - 8]


@register_jitable
def _unpack(y, x, row, tow, a):
    for i in range(dynamics.N_STATE):
        x[i] = y[i]
    row[cable.W_XI] = y[7]
    for i in range(8, y.shape[0]):
        tow[a + i - 8] = y[i]


@register_jitable
def period_scratch(n):
    """(y, implicit work rows, stage vectors) of :func:`period_tow_in` for S = ``n`` segments: one
    allocation for a batch of rows (with ``integrator="implicit"`` every entry is written before it is read)."""
    m = 8 + 4 * (n - 1)
    return np.empty(m), np.empty((n + 1, implicit.I_COLS)), np.empty((8, max(m, implicit.E_WIDTH)))


@register_jitable
def period_tow(x, row, tow, delta0, delta_cmd, vbar, u, p, dt, n_substeps, force_scale, q_diag, r_diag):
    """One control period of the fish on the tow; the stern's motion must already be advanced.
    The fin and the cost as :func:`towfish_env.sea.lumped_cable.period_lumped`. Returns (fin angle,
    nondimensional cost, stop hit); writes the nose load, the stern tension and the slack flag
    (the nose segment slack at the period's end)."""
    y, w, k = period_scratch(int(tow[T_NSEG]))
    return period_tow_in(x, row, tow, tow, delta0, delta_cmd, vbar, u, p, dt, n_substeps, force_scale, q_diag, r_diag,
                         y, w, k)  # fmt: skip


@register_jitable
def period_tow_in(x, row, tow, tables, delta0, delta_cmd, vbar, u, p, dt, n_substeps, force_scale, q_diag, r_diag,
                  y, w, k):  # fmt: skip
    """:func:`period_tow` with the segment and node tables read from the tow block ``tables`` (any
    row's block of the same rig: a batch reads one copy) and the scratch of :func:`period_scratch`."""
    n, _, _, a = _views(tow)
    _, seg, node, _ = _views(tables)
    use_implicit = tow[T_SCHEME] == SCHEME_IMPLICIT
    if not use_implicit:
        w, k = work_arrays(n)
    wi = w
    _pack(x, row, tow, a, y)
    length = p[dynamics.P_L]
    h = dt / n_substeps
    exact = p[dynamics.P_FIN_EXACT] != 0.0
    t_switch = dynamics.fin_switch_time(delta0, delta_cmd, p) if exact else 0.0
    delta = dynamics.fin_exact(delta0, delta_cmd, p, 0.0, t_switch) if exact else delta0
    cost_prev = dynamics._stage_cost(y, delta, u, vbar, length, force_scale, q_diag, r_diag)
    integral = 0.0
    hit = 0.0
    t = 0.0
    for j in range(n_substeps):
        t_end = (j + 1) * h
        while t < t_end:
            if exact:
                t_b = t_switch if t < t_switch < t_end else t_end
                d_a = dynamics.fin_exact(delta0, delta_cmd, p, t, t_switch)
                d_m = dynamics.fin_exact(delta0, delta_cmd, p, 0.5 * (t + t_b), t_switch)
                delta = dynamics.fin_exact(delta0, delta_cmd, p, t_b, t_switch)
            else:
                t_b = t_end
                delta = dynamics._fin_update(delta, delta_cmd, p, h)
                d_a = delta
                d_m = delta
            if use_implicit:
                _split_step(y, t, t_b - t, vbar, d_a, d_m, delta, u, p, row, tow, n, seg, node, wi, k)
            else:
                _rk4(y, t, t_b - t, vbar, d_a, d_m, delta, u, p, row, tow, w, k)
            if dynamics._apply_rail_stop(y, p):
                hit = 1.0
            cost = dynamics._stage_cost(y, delta, u, vbar, length, force_scale, q_diag, r_diag)
            integral += 0.5 * (t_b - t) * (cost_prev + cost)
            cost_prev = cost
            t = t_b
    if use_implicit:
        load, last, top = _readout(y, dt, vbar, p, row, tow, n, seg, node, k[0])
    else:
        load, last, top = rhs(y, dt, vbar, delta, u, p, row, tow, w, k[0])
    _unpack(y, x, row, tow, a)
    row[cable.W_TENSION] = load
    row[cable.W_SLACK] = 1.0 if last <= 0.0 else 0.0
    tow[T_TOP] = top
    return delta, integral * vbar / length, hit


@njit(cache=True)
def trim_block(tow, p, vbar, fbar):
    """The static towing shape with the trimmed fish's nose at (l/2, 0) pulled by F̄: stern and
    depressor mean positions into the header, node states at rest. Returns the march's residual."""
    n, seg, node, a = _views(tow)
    px = np.zeros(n + 1)
    pz = np.zeros(n + 1)
    tens = np.zeros(n)
    res = chain.static_march(seg, node, vbar, fbar, 0.5 * p[dynamics.P_L], 0.0, px, pz, tens)
    tow[T_SX] = px[0]
    tow[T_SZ] = pz[0]
    dep = int(tow[T_DEP])
    tow[T_DEPX] = px[dep]
    tow[T_DEPZ] = pz[dep]
    tow[T_NOSE_T] = tens[n - 1]
    tow[T_TOP] = tens[0]
    for i in range(1, n):
        s = a + 4 * (i - 1)
        tow[s] = px[i]
        tow[s + 1] = pz[i]
        tow[s + 2] = 0.0
        tow[s + 3] = 0.0
    return res


@register_jitable
def reset_tow(row, tow, x, p, vbar):
    """At a reset (the stern's t = 0 state in W_DEP1, the block trimmed): the nodes moved with the
    stern's displacement, ξ so the nose segment keeps its static length for the fish's initial pitch
    and depth, the nose tension into W_TENSION."""
    n, seg, _node, a = _views(tow)
    for i in range(1, n):
        s = a + 4 * (i - 1)
        tow[s] += row[cable.W_DEP1]
        tow[s + 1] += row[cable.W_DEP1 + 1]
        tow[s + 2] = row[cable.W_DEP1 + 2]
        tow[s + 3] = row[cable.W_DEP1 + 3]
    half_l = 0.5 * p[dynamics.P_L]
    last = a + 4 * (n - 2)
    span = seg[n - 1, chain.S_L0] * (1.0 + chain.strain_of(tow[T_NOSE_T], seg[n - 1]))
    theta = x[1]
    nose_z = x[0] - half_l * math.sin(theta)
    dz = nose_z - tow[last + 1]
    along = math.sqrt(max(span * span - dz * dz, 0.0))  # the nose trails the last node, as in the static shape
    row[cable.W_XI] = tow[last] - along - half_l * math.cos(theta)
    m = 8 + 4 * (n - 1)
    y = np.empty(m)
    _pack(x, row, tow, a, y)
    w, k = work_arrays(n)
    saved = np.empty(8)
    for i in range(8):
        saved[i] = row[cable.W_POLY + i]
    for c in range(2):  # evaluate at the stern's t = 0 state: a constant-velocity cubic
        row[cable.W_POLY + 4 * c] = row[cable.W_DEP1 + c]
        row[cable.W_POLY + 4 * c + 1] = row[cable.W_DEP1 + 2 + c]
        row[cable.W_POLY + 4 * c + 2] = 0.0
        row[cable.W_POLY + 4 * c + 3] = 0.0
    load, last, top = rhs(y, 0.0, vbar, 0.0, 0.0, p, row, tow, w, k[0])
    for i in range(8):
        row[cable.W_POLY + i] = saved[i]
    row[cable.W_TENSION] = load
    row[cable.W_SLACK] = 1.0 if last <= 0.0 else 0.0
    tow[T_TOP] = top
    return load


def fastest_rate(seg: np.ndarray, node: np.ndarray, speed: float) -> float:
    """Largest |λ| (1/s) of the chain's fast dynamics: each segment's axial mode on its lighter end
    node (EA of the working range, damping c: m λ² + 4cλ + 4k = 0, a node between two equal
    segments) and each node's linearized cross-flow drag rate 2 k_n |w| / m at relative speed
    ``speed`` (the tow speed plus the waves' orbital and stern velocities)."""
    n = seg.shape[0]
    tang = node[:, 0] + node[:, 2] + node[:, 5] + node[:, 7] + node[:, chain.N_M_ISO]
    norm = node[:, 0] + node[:, 1] + node[:, 5] + node[:, 6] + node[:, chain.N_M_ISO]
    rate = 0.0
    for j in range(n):
        cands = [tang[i] for i in (j, j + 1) if 0 < i < n]
        if not cands:
            continue
        m = min(cands)
        k = seg[j, chain.S_EA] / seg[j, chain.S_L0]
        c = seg[j, chain.S_C]
        disc = 4.0 * c * c - 4.0 * k * m
        axial = 2.0 * math.sqrt(k / m) if disc < 0.0 else (2.0 * c + math.sqrt(disc)) / m
        rate = max(rate, axial)
    for i in range(1, n):
        kn = node[i, 3] + node[i, 8]
        kt = node[i, 4] + node[i, 9] + node[i, chain.N_K_PT]
        rate = max(rate, 2.0 * (kn + kt) * speed / norm[i])
    return rate
