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
from towfish_env.sea.tow import chain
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
"""The fish by RK4, the chain by :func:`chain_implicit` in each sub-step (:func:`_split_step`)."""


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


# --- the linearly implicit chain step -------------------------------------------------------------
# Work rows of the implicit step (``wi``, S + 1 columns): the node states at the sub-step's start,
# the segments' directions, tensions, K_j and S_j = h² K_j + h C_j (xx, xz, zz), then the eliminated
# diagonal blocks' inverses G_i and right sides b'_i of the block-tridiagonal solve.
I_PX, I_PZ, I_VX, I_VZ = 0, 1, 2, 3
I_UX, I_UZ, I_T = 4, 5, 6
I_KXX, I_KXZ, I_KZZ = 7, 8, 9
I_SXX, I_SXZ, I_SZZ = 10, 11, 12
I_GXX, I_GXZ, I_GZZ = 13, 14, 15
I_BX, I_BZ = 16, 17
I_ROWS = 18


@register_jitable
def _segment(seg, j, ax, az, avx, avz, bx, bz, bvx, bvz):
    """Segment ``j`` from node a to node b: (tension, unit vector x, z, stretched length, dT_el/dL)."""
    dx = bx - ax
    dz = bz - az
    length = math.sqrt(dx * dx + dz * dz)
    ex = dx / length
    ez = dz / length
    l0 = seg[j, chain.S_L0]
    eps = length / l0 - 1.0
    if eps <= 0.0:
        return 0.0, ex, ez, length, 0.0
    if eps <= seg[j, chain.S_EPS_K]:
        t_el = seg[j, chain.S_EA_LOW] * eps
        k = seg[j, chain.S_EA_LOW] / l0
    else:
        t_el = seg[j, chain.S_T_K] + seg[j, chain.S_EA] * (eps - seg[j, chain.S_EPS_K])
        k = seg[j, chain.S_EA] / l0
    t = t_el + seg[j, chain.S_C] * ((bvx - avx) * ex + (bvz - avz) * ez)
    if t <= 0.0:
        return 0.0, ex, ez, length, 0.0
    return t, ex, ez, length, k


@register_jitable
def _nose_load(seg, node, n, vbar, qx, qz, qvx, qvz, nx, nz, nvx, nvz):
    """Force (x, z) on the fish's nose at (nx, nz) moving at (nvx, nvz) from node S−1 at (qx, qz)
    moving at (qvx, qvz): the last segment's tension, its half segment's weight and drag (as
    :func:`towfish_env.sea.tow.chain.chain_accelerations`' nose force); and that tension."""
    t, ex, ez, _, _ = _segment(seg, n - 1, qx, qz, qvx, qvz, nx, nz, nvx, nvz)
    wx = -vbar - nvx
    wz = -nvz
    wt = wx * ex + wz * ez
    wnx = wx - wt * ex
    wnz = wz - wt * ez
    kn = node[n, 3] * math.sqrt(wnx * wnx + wnz * wnz)
    kt = node[n, 4] * abs(wt)
    fx = kn * wnx + kt * wt * ex - t * ex
    fz = kn * wnz + kt * wt * ez - t * ez + node[n, chain.N_WEIGHT]
    kp = node[n, chain.N_K_PT]
    if kp != 0.0:
        w = math.sqrt(wx * wx + wz * wz)
        fx += kp * w * wx
        fz += kp * w * wz
    return fx, fz, t


@register_jitable
def _fish_rhs(y, tau, vbar, delta, u, p, seg, node, n, q, out):
    """d/dt of the fish's seven states and ξ (into out[0:8]) with node S−1 moving at constant velocity
    from q = (x, z, ẋ, ż) at the sub-step's start (``tau`` s after it)."""
    nx, nz, nvx, nvz = lumped_cable._nose(y, p, vbar)
    fnx, fnz, _ = _nose_load(seg, node, n, vbar, q[0] + tau * q[2], q[1] + tau * q[3], q[2], q[3], nx, nz, nvx, nvz)
    _fish_towed(y, fnx, fnz, vbar, delta, u, p, out)


@register_jitable(inline="always")
def _half_terms(m, an, at, kn, kt, qx, qz, wx, wz):
    """Drag (fx, fz), mass matrix (Mxx, Mxz, Mzz) and −∂drag/∂v (Jxx, Jxz, Jzz) of a node half (or two
    halves on one tangent, their coefficients summed: mass m, added masses an, at, drag kn, kt) on
    tangent q in the relative water velocity w. In 2-D w_n = (w·n) n, so −∂D/∂v = 2 k_n |w_n| n nᵀ +
    2 k_t |w_t| q qᵀ."""
    wt = wx * qx + wz * qz
    wnx = wx - wt * qx
    wnz = wz - wt * qz
    dn = kn * math.sqrt(wnx * wnx + wnz * wnz)
    dt = kt * abs(wt)
    jn = 2.0 * dn
    jt = 2.0 * dt
    return (
        dn * wnx + dt * wt * qx, dn * wnz + dt * wt * qz,
        m + an * (1.0 - qx * qx) + at * qx * qx, (at - an) * qx * qz, m + an * (1.0 - qz * qz) + at * qz * qz,
        jn * qz * qz + jt * qx * qx, (jt - jn) * qx * qz, jn * qx * qx + jt * qz * qz,
    )  # fmt: skip


@register_jitable
def _end_terms(wi, j, nb, end1, e, h, bx, bz):
    """b += h K_j Δx + h C_j Δv of the prescribed node ``nb`` (its end state at end1[e : e + 4])."""
    h2 = h * h
    dx = end1[e] - wi[I_PX, nb]
    dz = end1[e + 1] - wi[I_PZ, nb]
    ex = end1[e + 2] - wi[I_VX, nb]
    ez = end1[e + 3] - wi[I_VZ, nb]
    cxx = wi[I_SXX, j] - h2 * wi[I_KXX, j]
    cxz = wi[I_SXZ, j] - h2 * wi[I_KXZ, j]
    czz = wi[I_SZZ, j] - h2 * wi[I_KZZ, j]
    bx += h * (wi[I_KXX, j] * dx + wi[I_KXZ, j] * dz) + cxx * ex + cxz * ez
    bz += h * (wi[I_KXZ, j] * dx + wi[I_KZZ, j] * dz) + cxz * ex + czz * ez
    return bx, bz


@register_jitable
def chain_implicit(y, h, vbar, n, seg, node, end1, wi):
    """Advance the free nodes in y[8:] by ``h`` with a linearly implicit Euler step: the segments'
    tension (axial stiffness, geometric stiffness T/L and damping) and the nodes' drag linearized at
    the step's start, x' = x + h v', one block-tridiagonal (2×2 blocks) solve along the chain.

    The start states of all nodes are in wi[I_PX..I_VZ] (stern and nose included); ``end1`` holds the
    stern's and the nose's states at the step's end (x0, z0, ẋ0, ż0, xS, zS, ẋS, żS). Per free node i:
    (M_i + S_{i−1} + S_i + h J_i) Δv_i − S_{i−1} Δv_{i−1} − S_i Δv_{i+1} = h F_i + h² Σ_k ∂F_i/∂x_k v_k,
    S_j = h² K_j + h C_j, K_j = k_j u uᵀ + (T_j/L_j)(I − u uᵀ), C_j = c_j u uᵀ, J_i = −∂D_i/∂v; a
    prescribed neighbour k adds h K Δx_k + h C Δv_k instead of h² K v_k. Mass matrix, tangents and
    drag as :func:`towfish_env.sea.tow.chain.node_loads` at the step's start."""
    h2 = h * h
    for j in range(n):
        t, ex, ez, length, k = _segment(
            seg, j, wi[I_PX, j], wi[I_PZ, j], wi[I_VX, j], wi[I_VZ, j],
            wi[I_PX, j + 1], wi[I_PZ, j + 1], wi[I_VX, j + 1], wi[I_VZ, j + 1],
        )  # fmt: skip
        wi[I_UX, j] = ex
        wi[I_UZ, j] = ez
        wi[I_T, j] = t
        g = t / length
        c = seg[j, chain.S_C] if t > 0.0 else 0.0
        kxx = g + (k - g) * ex * ex
        kxz = (k - g) * ex * ez
        kzz = g + (k - g) * ez * ez
        wi[I_KXX, j] = kxx
        wi[I_KXZ, j] = kxz
        wi[I_KZZ, j] = kzz
        wi[I_SXX, j] = h2 * kxx + h * c * ex * ex
        wi[I_SXZ, j] = h2 * kxz + h * c * ex * ez
        wi[I_SZZ, j] = h2 * kzz + h * c * ez * ez
    for i in range(1, n):
        a = i - 1
        vxi = wi[I_VX, i]
        vzi = wi[I_VZ, i]
        wx = -vbar - vxi
        wz = -vzi
        if node[i, chain.N_SPLIT] != 0.0:  # each half on its own segment's direction
            fx, fz, mxx, mxz, mzz, jxx, jxz, jzz = _half_terms(
                node[i, 0], node[i, 1], node[i, 2], node[i, 3], node[i, 4], wi[I_UX, a], wi[I_UZ, a], wx, wz
            )
            f2x, f2z, m2xx, m2xz, m2zz, j2xx, j2xz, j2zz = _half_terms(
                node[i, 5], node[i, 6], node[i, 7], node[i, 8], node[i, 9], wi[I_UX, i], wi[I_UZ, i], wx, wz
            )
            fx += f2x
            fz += f2z
            mxx += m2xx
            mxz += m2xz
            mzz += m2zz
            jxx += j2xx
            jxz += j2xz
            jzz += j2zz
        else:  # both halves on the tangent of the two neighbours
            qx = wi[I_PX, i + 1] - wi[I_PX, a]
            qz = wi[I_PZ, i + 1] - wi[I_PZ, a]
            qn = math.sqrt(qx * qx + qz * qz)
            fx, fz, mxx, mxz, mzz, jxx, jxz, jzz = _half_terms(
                node[i, 0] + node[i, 5], node[i, 1] + node[i, 6], node[i, 2] + node[i, 7], node[i, 3] + node[i, 8],
                node[i, 4] + node[i, 9], qx / qn, qz / qn, wx, wz,
            )  # fmt: skip
        kp = node[i, chain.N_K_PT]
        if kp != 0.0:
            w = math.sqrt(wx * wx + wz * wz)
            fx += kp * w * wx
            fz += kp * w * wz
            if w > 0.0:
                jxx += kp * (w + wx * wx / w)
                jxz += kp * wx * wz / w
                jzz += kp * (w + wz * wz / w)
        mi = node[i, chain.N_M_ISO]
        fx += wi[I_T, i] * wi[I_UX, i] - wi[I_T, a] * wi[I_UX, a]
        fz += wi[I_T, i] * wi[I_UZ, i] - wi[I_T, a] * wi[I_UZ, a] + node[i, chain.N_WEIGHT]
        axx = mxx + mi + wi[I_SXX, a] + wi[I_SXX, i] + h * jxx
        axz = mxz + wi[I_SXZ, a] + wi[I_SXZ, i] + h * jxz
        azz = mzz + mi + wi[I_SZZ, a] + wi[I_SZZ, i] + h * jzz
        kxx = wi[I_KXX, a] + wi[I_KXX, i]
        kxz = wi[I_KXZ, a] + wi[I_KXZ, i]
        kzz = wi[I_KZZ, a] + wi[I_KZZ, i]
        bx = h * fx - h2 * (kxx * vxi + kxz * vzi)
        bz = h * fz - h2 * (kxz * vxi + kzz * vzi)
        if i == 1:  # the stern: h K Δx + h C Δv, h C = S − h² K
            bx, bz = _end_terms(wi, a, 0, end1, 0, h, bx, bz)
        else:
            bx += h2 * (wi[I_KXX, a] * wi[I_VX, a] + wi[I_KXZ, a] * wi[I_VZ, a])
            bz += h2 * (wi[I_KXZ, a] * wi[I_VX, a] + wi[I_KZZ, a] * wi[I_VZ, a])
        if i == n - 1:  # the nose
            bx, bz = _end_terms(wi, i, n, end1, 4, h, bx, bz)
        else:
            bx += h2 * (wi[I_KXX, i] * wi[I_VX, i + 1] + wi[I_KXZ, i] * wi[I_VZ, i + 1])
            bz += h2 * (wi[I_KXZ, i] * wi[I_VX, i + 1] + wi[I_KZZ, i] * wi[I_VZ, i + 1])
        if i > 1:  # eliminate node i − 1: A −= S G S, b += S G b'
            sxx = wi[I_SXX, a]
            sxz = wi[I_SXZ, a]
            szz = wi[I_SZZ, a]
            gxx = wi[I_GXX, a]
            gxz = wi[I_GXZ, a]
            gzz = wi[I_GZZ, a]
            pxx = sxx * gxx + sxz * gxz
            pxz = sxx * gxz + sxz * gzz
            pzx = sxz * gxx + szz * gxz
            pzz = sxz * gxz + szz * gzz
            axx -= pxx * sxx + pxz * sxz
            axz -= pxx * sxz + pxz * szz
            azz -= pzx * sxz + pzz * szz
            bx += pxx * wi[I_BX, a] + pxz * wi[I_BZ, a]
            bz += pzx * wi[I_BX, a] + pzz * wi[I_BZ, a]
        det = axx * azz - axz * axz
        wi[I_GXX, i] = azz / det
        wi[I_GXZ, i] = -axz / det
        wi[I_GZZ, i] = axx / det
        wi[I_BX, i] = bx
        wi[I_BZ, i] = bz
    # back substitution: Δv_i = G_i (b'_i + S_i Δv_{i+1})
    dvx = 0.0
    dvz = 0.0
    for i in range(n - 1, 0, -1):
        bx = wi[I_BX, i]
        bz = wi[I_BZ, i]
        if i < n - 1:
            bx += wi[I_SXX, i] * dvx + wi[I_SXZ, i] * dvz
            bz += wi[I_SXZ, i] * dvx + wi[I_SZZ, i] * dvz
        dvx = wi[I_GXX, i] * bx + wi[I_GXZ, i] * bz
        dvz = wi[I_GXZ, i] * bx + wi[I_GZZ, i] * bz
        s = 8 + 4 * (i - 1)
        nvx = wi[I_VX, i] + dvx
        nvz = wi[I_VZ, i] + dvz
        y[s] = wi[I_PX, i] + h * nvx
        y[s + 1] = wi[I_PZ, i] + h * nvz
        y[s + 2] = nvx
        y[s + 3] = nvz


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
    moving at its start velocity, then the chain by :func:`chain_implicit` between the stern's and
    the fish's nose's new states. k: RK4 stages, then q, the ends' states and the node scratch."""
    k1, k2, k3, k4, yt, q, end1 = k[0], k[1], k[2], k[3], k[4], k[5], k[6]
    _stern_state(row, tow, tau, end1, 0)
    wi[I_PX, 0] = end1[0]
    wi[I_PZ, 0] = end1[1]
    wi[I_VX, 0] = end1[2]
    wi[I_VZ, 0] = end1[3]
    for i in range(1, n):
        s = 8 + 4 * (i - 1)
        wi[I_PX, i] = y[s]
        wi[I_PZ, i] = y[s + 1]
        wi[I_VX, i] = y[s + 2]
        wi[I_VZ, i] = y[s + 3]
    wi[I_PX, n], wi[I_PZ, n], wi[I_VX, n], wi[I_VZ, n] = lumped_cable._nose(y, p, vbar)
    for c in range(4):
        q[c] = wi[c, n - 1]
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
    _stern_state(row, tow, tau + h, end1, 0)
    end1[4], end1[5], end1[6], end1[7] = lumped_cable._nose(y, p, vbar)
    chain_implicit(y, h, vbar, n, seg, node, end1, wi)


@register_jitable
def _readout(y, tau, vbar, p, row, tow, n, seg, node, out):
    """(nose load |F|, last segment's tension, stern segment's tension) of state y at ``tau``."""
    _stern_state(row, tow, tau, out, 0)
    nx, nz, nvx, nvz = lumped_cable._nose(y, p, vbar)
    s = 8 + 4 * (n - 2)
    fx, fz, last = _nose_load(seg, node, n, vbar, y[s], y[s + 1], y[s + 2], y[s + 3], nx, nz, nvx, nvz)
    top = _segment(seg, 0, out[0], out[1], out[2], out[3], y[8], y[9], y[10], y[11])[0]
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
def period_tow(x, row, tow, delta0, delta_cmd, vbar, u, p, dt, n_substeps, force_scale, q_diag, r_diag):
    """One control period of the fish on the tow; the stern's motion must already be advanced.
    The fin and the cost as :func:`towfish_env.sea.lumped_cable.period_lumped`. Returns (fin angle,
    nondimensional cost, stop hit); writes the nose load, the stern tension and the slack flag
    (the nose segment slack at the period's end)."""
    n, seg, node, a = _views(tow)
    m = 8 + 4 * (n - 1)
    y = np.empty(m)
    implicit = tow[T_SCHEME] == SCHEME_IMPLICIT
    if implicit:  # every entry is written before it is read
        w = np.empty((I_ROWS, n + 1))
        k = np.empty((8, max(m, 8)))
    else:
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
            if implicit:
                _split_step(y, t, t_b - t, vbar, d_a, d_m, delta, u, p, row, tow, n, seg, node, wi, k)
            else:
                _rk4(y, t, t_b - t, vbar, d_a, d_m, delta, u, p, row, tow, w, k)
            if dynamics._apply_rail_stop(y, p):
                hit = 1.0
            cost = dynamics._stage_cost(y, delta, u, vbar, length, force_scale, q_diag, r_diag)
            integral += 0.5 * (t_b - t) * (cost_prev + cost)
            cost_prev = cost
            t = t_b
    if implicit:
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
