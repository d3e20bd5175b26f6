r"""The linearly implicit step of the tow chain (:mod:`towfish_env.sea.tow.chain`'s nodes), used by
:func:`towfish_env.sea.tow.system.period_tow` with ``integrator="implicit"``.

Per sub-step h every segment's tension is linearized at the step's start (axial stiffness of the
working branch, geometric stiffness T/L, damping), every node's drag by its Jacobian, and the free
nodes' velocity increments solve one block-tridiagonal system (symmetric 2×2 blocks) along the chain;
then x' = x + h v' (:func:`chain_implicit`). The matrix is symmetric positive definite for any h, so
neither the axial modes nor the drag bound the step.
"""

from __future__ import annotations

import math

from numba.extending import register_jitable

from towfish_env.sea.tow import chain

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
def segment_state(seg, j, ax, az, avx, avz, bx, bz, bvx, bvz):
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
def nose_load(seg, node, n, vbar, qx, qz, qvx, qvz, nx, nz, nvx, nvz):
    """Force (x, z) on the fish's nose at (nx, nz) moving at (nvx, nvz) from node S−1 at (qx, qz)
    moving at (qvx, qvz): the last segment's tension, its half segment's weight and drag (as
    :func:`towfish_env.sea.tow.chain.chain_accelerations`' nose force); and that tension."""
    t, ex, ez, _, _ = segment_state(seg, n - 1, qx, qz, qvx, qvz, nx, nz, nvx, nvz)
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
        t, ex, ez, length, k = segment_state(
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
