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

# Work columns of the implicit step (``wi``, S + 1 rows, one per node, contiguous): S_i = h² K_i + h C_i
# of segment i (xx, xz, zz), the eliminated diagonal blocks' inverses G_i and right sides b'_i of the
# block-tridiagonal solve, kept for the back substitution.
I_SXX, I_SXZ, I_SZZ = 0, 1, 2
I_GXX, I_GXZ, I_GZZ = 3, 4, 5
I_BX, I_BZ = 6, 7
I_COLS = 8
# ``ends`` of :func:`chain_implicit`: the stern's x, z, ẋ, ż at the sub-step's start and end, then the nose's
E_STERN0, E_STERN1, E_NOSE0, E_NOSE1 = 0, 4, 8, 12
E_WIDTH = 16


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
def _segment_terms(seg, j, ax, az, avx, avz, bx, bz, bvx, bvz, h, h2):
    """Segment ``j`` from node a to node b linearized at the step's start: (tension, unit vector x, z,
    K_j = k u uᵀ + (T/L)(I − u uᵀ) as xx, xz, zz, S_j = h² K_j + h C_j as xx, xz, zz)."""
    dx = bx - ax
    dz = bz - az
    length = math.sqrt(dx * dx + dz * dz)
    inv_length = 1.0 / length
    ex = dx * inv_length
    ez = dz * inv_length
    inv_l0 = 1.0 / seg[j, chain.S_L0]
    eps = length * inv_l0 - 1.0
    t = 0.0
    k = 0.0
    if eps > 0.0:
        if eps <= seg[j, chain.S_EPS_K]:
            t = seg[j, chain.S_EA_LOW] * eps
            k = seg[j, chain.S_EA_LOW] * inv_l0
        else:
            t = seg[j, chain.S_T_K] + seg[j, chain.S_EA] * (eps - seg[j, chain.S_EPS_K])
            k = seg[j, chain.S_EA] * inv_l0
        t += seg[j, chain.S_C] * ((bvx - avx) * ex + (bvz - avz) * ez)
        if t <= 0.0:
            t = 0.0
            k = 0.0
    g = t * inv_length
    c = seg[j, chain.S_C] if t > 0.0 else 0.0
    kxx = g + (k - g) * ex * ex
    kxz = (k - g) * ex * ez
    kzz = g + (k - g) * ez * ez
    return (t, ex, ez, kxx, kxz, kzz,
            h2 * kxx + h * c * ex * ex, h2 * kxz + h * c * ex * ez, h2 * kzz + h * c * ez * ez)  # fmt: skip


@register_jitable
def chain_implicit(y, h, vbar, n, seg, node, ends, wi):
    """Advance the free nodes in y[8:] by ``h`` with a linearly implicit Euler step: the segments'
    tension (axial stiffness, geometric stiffness T/L and damping) and the nodes' drag linearized at
    the step's start, x' = x + h v', one block-tridiagonal (2×2 blocks) solve along the chain.

    y[8:] holds the free nodes' start states (overwritten with the new ones), ``ends`` the stern's and
    the nose's states at the step's start and end (columns ``E_*``). Per free node i:
    (M_i + S_{i−1} + S_i + h J_i) Δv_i − S_{i−1} Δv_{i−1} − S_i Δv_{i+1} = h F_i + h² Σ_k ∂F_i/∂x_k v_k,
    S_j = h² K_j + h C_j, K_j = k_j u uᵀ + (T_j/L_j)(I − u uᵀ), C_j = c_j u uᵀ, J_i = −∂D_i/∂v; a
    prescribed neighbour k adds h K Δx_k + h C Δv_k instead of h² K v_k. Mass matrix, tangents and
    drag as :func:`towfish_env.sea.tow.chain.node_loads` at the step's start. One pass from the stern
    assembles each node with its right segment and eliminates it (block Thomas); the back
    substitution from the nose writes the new states."""
    h2 = h * h
    # node a = i − 1 (the stern first), node i, and segment a between them, carried along the pass
    pax, paz, vax, vaz = ends[E_STERN0], ends[E_STERN0 + 1], ends[E_STERN0 + 2], ends[E_STERN0 + 3]
    pix, piz, vix, viz = y[8], y[9], y[10], y[11]
    ta, uxa, uza, kaxx, kaxz, kazz, saxx, saxz, sazz = _segment_terms(
        seg, 0, pax, paz, vax, vaz, pix, piz, vix, viz, h, h2
    )
    gaxx = 0.0
    gaxz = 0.0
    gazz = 0.0
    bax = 0.0
    baz = 0.0
    for i in range(1, n):
        if i + 1 < n:
            s = 8 + 4 * i
            pbx, pbz, vbx, vbz = y[s], y[s + 1], y[s + 2], y[s + 3]
        else:
            pbx, pbz, vbx, vbz = ends[E_NOSE0], ends[E_NOSE0 + 1], ends[E_NOSE0 + 2], ends[E_NOSE0 + 3]
        ti, uxi, uzi, kixx, kixz, kizz, sixx, sixz, sizz = _segment_terms(
            seg, i, pix, piz, vix, viz, pbx, pbz, vbx, vbz, h, h2
        )
        wx = -vbar - vix
        wz = -viz
        if node[i, chain.N_SPLIT] != 0.0:  # each half on its own segment's direction
            fx, fz, mxx, mxz, mzz, jxx, jxz, jzz = _half_terms(
                node[i, 0], node[i, 1], node[i, 2], node[i, 3], node[i, 4], uxa, uza, wx, wz
            )
            f2x, f2z, m2xx, m2xz, m2zz, j2xx, j2xz, j2zz = _half_terms(
                node[i, 5], node[i, 6], node[i, 7], node[i, 8], node[i, 9], uxi, uzi, wx, wz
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
            qx = pbx - pax
            qz = pbz - paz
            inv_qn = 1.0 / math.sqrt(qx * qx + qz * qz)
            fx, fz, mxx, mxz, mzz, jxx, jxz, jzz = _half_terms(
                node[i, 0] + node[i, 5], node[i, 1] + node[i, 6], node[i, 2] + node[i, 7], node[i, 3] + node[i, 8],
                node[i, 4] + node[i, 9], qx * inv_qn, qz * inv_qn, wx, wz,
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
        fx += ti * uxi - ta * uxa
        fz += ti * uzi - ta * uza + node[i, chain.N_WEIGHT]
        axx = mxx + mi + saxx + sixx + h * jxx
        axz = mxz + saxz + sixz + h * jxz
        azz = mzz + mi + sazz + sizz + h * jzz
        kxx = kaxx + kixx
        kxz = kaxz + kixz
        kzz = kazz + kizz
        bx = h * fx - h2 * (kxx * vix + kxz * viz)
        bz = h * fz - h2 * (kxz * vix + kzz * viz)
        if i == 1:  # the stern: h K Δx + h C Δv, h C = S − h² K
            e = E_STERN1
            dx = ends[e] - pax
            dz = ends[e + 1] - paz
            ex = ends[e + 2] - vax
            ez = ends[e + 3] - vaz
            cxx = saxx - h2 * kaxx
            cxz = saxz - h2 * kaxz
            czz = sazz - h2 * kazz
            bx += h * (kaxx * dx + kaxz * dz) + cxx * ex + cxz * ez
            bz += h * (kaxz * dx + kazz * dz) + cxz * ex + czz * ez
        else:
            bx += h2 * (kaxx * vax + kaxz * vaz)
            bz += h2 * (kaxz * vax + kazz * vaz)
        if i == n - 1:  # the nose
            e = E_NOSE1
            dx = ends[e] - pbx
            dz = ends[e + 1] - pbz
            ex = ends[e + 2] - vbx
            ez = ends[e + 3] - vbz
            cxx = sixx - h2 * kixx
            cxz = sixz - h2 * kixz
            czz = sizz - h2 * kizz
            bx += h * (kixx * dx + kixz * dz) + cxx * ex + cxz * ez
            bz += h * (kixz * dx + kizz * dz) + cxz * ex + czz * ez
        else:
            bx += h2 * (kixx * vbx + kixz * vbz)
            bz += h2 * (kixz * vbx + kizz * vbz)
        if i > 1:  # eliminate node i − 1: A −= S G S, b += S G b'
            pxx = saxx * gaxx + saxz * gaxz
            pxz = saxx * gaxz + saxz * gazz
            pzx = saxz * gaxx + sazz * gaxz
            pzz = saxz * gaxz + sazz * gazz
            axx -= pxx * saxx + pxz * saxz
            axz -= pxx * saxz + pxz * sazz
            azz -= pzx * saxz + pzz * sazz
            bx += pxx * bax + pxz * baz
            bz += pzx * bax + pzz * baz
        inv_det = 1.0 / (axx * azz - axz * axz)
        gaxx = azz * inv_det
        gaxz = -axz * inv_det
        gazz = axx * inv_det
        bax = bx
        baz = bz
        r = wi[i]
        r[I_SXX] = sixx
        r[I_SXZ] = sixz
        r[I_SZZ] = sizz
        r[I_GXX] = gaxx
        r[I_GXZ] = gaxz
        r[I_GZZ] = gazz
        r[I_BX] = bx
        r[I_BZ] = bz
        # shift: node i becomes node a, segment i segment a
        pax, paz, vax, vaz = pix, piz, vix, viz
        pix, piz, vix, viz = pbx, pbz, vbx, vbz
        ta, uxa, uza, kaxx, kaxz, kazz, saxx, saxz, sazz = ti, uxi, uzi, kixx, kixz, kizz, sixx, sixz, sizz
    # back substitution: Δv_i = G_i (b'_i + S_i Δv_{i+1})
    dvx = 0.0
    dvz = 0.0
    for i in range(n - 1, 0, -1):
        r = wi[i]
        bx = r[I_BX]
        bz = r[I_BZ]
        if i < n - 1:
            bx += r[I_SXX] * dvx + r[I_SXZ] * dvz
            bz += r[I_SXZ] * dvx + r[I_SZZ] * dvz
        dvx = r[I_GXX] * bx + r[I_GXZ] * bz
        dvz = r[I_GXZ] * bx + r[I_GZZ] * bz
        s = 8 + 4 * (i - 1)
        nvx = y[s + 2] + dvx
        nvz = y[s + 3] + dvz
        y[s] = y[s] + h * nvx
        y[s + 1] = y[s + 1] + h * nvz
        y[s + 2] = nvx
        y[s + 3] = nvz
