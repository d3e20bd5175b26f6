r"""The tow's lumped-mass chain: stern → primary cable → depressor → secondary cable → fish's nose.

Compiled kernel pieces (numba ``register_jitable``), 2-D in the longitudinal plane of the frame
moving at the tow speed V̄ (x forward, z down; the water flows past at U = (−V̄, 0)). The
discretization is MoorDyn's (Hall & Goupee, Ocean Engineering 104, 2015; MoorDyn v2's Line.cpp and
Point.cpp), so the two can be compared node for node:

* Each line of N segments has N + 1 nodes; a node carries half of each adjacent segment: mass
  m = m' l/2 per half, displaced volume A l/2, drag and added mass on that length.
* Segment j joins node j to node j + 1, unit vector u_j, stretched length L_j, strain ε = L/l0 − 1.
  Tension T_j = max(0, T_el(ε) + c L̇_j) when ε > 0, else 0 (a rope cannot push; MoorDyn keeps the
  damping term when slack, we do not). T_el is bilinear: EA_low ε up to the knee tension, EA above
  (a rope's soft low-load response); c = BA / l0 with MoorDyn's BA = ζ l0 √(EA m').
* Node i: T_i u_i − T_{i−1} u_{i−1} + W_i + D_i = M_i a_i, with the weight in water W = (m − ρV) g
  (down), Morison drag on the water's velocity relative to the node w = U − v split on the node's
  tangent q: D = ½ρ d l C_dn |w_n| w_n + ½ρ π d l C_dt |w_t| w_t, and the mass matrix
  M = m I + ρV (C_an (I − q qᵀ) + C_at q qᵀ): added mass across the line only when C_at = 0.
  Interior nodes use q = unit(r_{i+1} − r_{i−1}), the ends of a line the end segment's direction.
* The depressor is a free point (MoorDyn ``Free``): its mass, isotropic added mass ρ V C_a, weight
  (M − ρV) g and quadratic drag ½ρ C_D A |w| w, plus the end halves of both lines, each with its own
  line's tangent. The secondary cable's tension acts on it: the coupling goes both ways.
* The stern (node 0) is moved by the sea (prescribed); the nose (last node) is the fish's: its
  position and velocity come from the fish's state, and its node's force (tension, weight and drag
  of its half segment; its 0.1 kg of half-segment mass is neglected) enters the fish's equations.
  Floats sit on secondary-cable nodes as extra point mass, buoyancy and drag.

Node table columns ``N_*`` (per half: the segment i − 1 side "left", i side "right"), segment table
columns ``S_*``. :func:`static_march` builds the calm towing shape from the nose: an exact equilibrium
of the discrete model (each node's balance solved by a fixed point on its tangent).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import register_jitable

from towfish_env.sea.tow.rig import GRAVITY, RHO, TowRig

# segment table
S_L0 = 0  # unstretched length l0 (m)
S_EA_LOW = 1  # EA below the knee (N)
S_EA = 2  # EA above the knee (N)
S_EPS_K = 3  # knee strain (-)
S_T_K = 4  # knee tension (N)
S_C = 5  # damping BA / l0 (N·s/m)
S_WIDTH = 6
# node table: per half h (0 left, 1 right), 5 columns from N_HALF + 5 h
N_HALF = 0  # m (kg), an = ρ V C_an (kg), at = ρ V C_at (kg), kn = ½ρ d l C_dn, kt = ½ρ π d l C_dt (N·s²/m²)
N_M_ISO = 10  # isotropic point mass + added mass (depressor, floats) (kg)
N_K_PT = 11  # ½ ρ C_D A of a point (N·s²/m²)
N_WEIGHT = 12  # weight in water, lines' halves and points (N, + down)
N_SPLIT = 13  # 1: each half uses its own segment's tangent (line ends, the depressor)
N_WIDTH = 14


def float_nodes(rig: TowRig) -> list[tuple[int, object]]:
    """(node index, Float) of each float: the secondary-cable node nearest its position."""
    n_seg = rig.primary.segments + rig.secondary.segments
    out = []
    if rig.secondary.sections:  # arc length of each secondary node from the nose
        arc = np.concatenate([[0.0], np.cumsum(rig.secondary.segment_lengths()[::-1])])
    for f in rig.floats:
        if rig.secondary.sections:
            k = n_seg - int(np.argmin(np.abs(arc - f.position)))
        else:
            k = n_seg - round(f.position / (rig.secondary.length / rig.secondary.segments))
        out.append((min(max(k, rig.primary.segments + 1), n_seg - 1), f))
    return out


def _pack_section(seg, node, j, line, l0, count, ba) -> int:
    """Rows of ``count`` segments of length l0 of ``line`` from segment ``j`` on; returns the next j."""
    for _ in range(count):
        seg[j] = (l0, line.soft_stiffness, line.axial_stiffness, line.knee_strain, line.knee_tension, ba / l0)
        half = 0.5 * l0
        vol = line.area * half
        col = (half * line.mass_per_length, RHO * vol * line.normal_added_mass_coefficient,
               RHO * vol * line.tangential_added_mass_coefficient,
               0.5 * RHO * line.diameter * half * line.normal_drag_coefficient,
               0.5 * RHO * math.pi * line.diameter * half * line.tangential_drag_coefficient)  # fmt: skip
        node[j, N_HALF + 5 : N_HALF + 10] = col  # right half of node j
        node[j + 1, N_HALF : N_HALF + 5] = col  # left half of node j + 1
        w = line.weight_per_length * half
        node[j, N_WEIGHT] += w
        node[j + 1, N_WEIGHT] += w
        j += 1
    return j


def pack(rig: TowRig) -> tuple[np.ndarray, np.ndarray, int]:
    """Segment table (S, S_WIDTH), node table (S + 1, N_WIDTH) and the depressor's node index."""
    lines = (rig.primary, rig.secondary)
    n_seg = rig.primary.segments + rig.secondary.segments
    seg = np.zeros((n_seg, S_WIDTH))
    node = np.zeros((n_seg + 1, N_WIDTH))
    j = 0
    for line in lines:
        for length, count in line.section_list():
            if j > 0:  # a line's or a section's first node: each half on its own segment's tangent
                node[j, N_SPLIT] = 1.0
            l0 = length / count
            ba = line.damping_ba() if not line.sections else line.damping_ba(l0)
            j = _pack_section(seg, node, j, line, l0, count, ba)
    dep = rig.primary.segments
    d = rig.depressor
    node[dep, N_M_ISO] = d.mass + d.added_mass
    node[dep, N_K_PT] = 0.5 * RHO * d.drag_area
    node[dep, N_WEIGHT] += d.weight
    node[0, N_SPLIT] = node[dep, N_SPLIT] = node[n_seg, N_SPLIT] = 1.0
    for k, f in float_nodes(rig):
        mass = RHO * f.volume - f.buoyancy / GRAVITY
        if mass < 0.0:
            raise ValueError(
                f"floats: buoyancy={f.buoyancy!r} N needs a volume of at least {f.buoyancy / (RHO * GRAVITY):.4g} m³ "
                f"(its mass ρV − B/g would be negative), got volume={f.volume!r}"
            )
        node[k, N_M_ISO] += mass + 0.5 * RHO * f.volume
        node[k, N_K_PT] += 0.5 * RHO * f.drag_area
        node[k, N_WEIGHT] -= f.buoyancy
        node[k, N_SPLIT] = 1.0  # as MoorDyn's free point joining two lines: each half its own tangent
    return seg, node, dep


@register_jitable(inline="always")
def tension_el(eps, s):
    """Elastic tension T_el(ε) of the bilinear curve (N) of segment row ``s``."""
    if eps <= 0.0:
        return 0.0
    if eps <= s[S_EPS_K]:
        return s[S_EA_LOW] * eps
    return s[S_T_K] + s[S_EA] * (eps - s[S_EPS_K])


@register_jitable
def strain_of(t, s):
    """Inverse of :func:`tension_el` for T ≥ 0."""
    if t <= s[S_T_K]:
        return t / s[S_EA_LOW]
    return s[S_EPS_K] + (t - s[S_T_K]) / s[S_EA]


@register_jitable
def elastic_energy(eps, s):
    """∫ T_el dL of segment row ``s`` stretched to strain ε (J)."""
    if eps <= 0.0:
        return 0.0
    l0 = s[S_L0]
    ek = s[S_EPS_K]
    if eps <= ek:
        return l0 * 0.5 * s[S_EA_LOW] * eps * eps
    d = eps - ek
    return l0 * (0.5 * s[S_EA_LOW] * ek * ek + s[S_T_K] * d + 0.5 * s[S_EA] * d * d)


@register_jitable(inline="always")
def _half(node, i, h, qx, qz, wx, wz, acc):
    """Drag of half ``h`` of node ``i`` on the relative water velocity w, tangent q; its mass matrix
    into acc[2:5] (xx, xz, zz), the drag into acc[0:2]."""
    c = N_HALF + 5 * h
    m = node[i, c]
    if m == 0.0 and node[i, c + 3] == 0.0:
        return
    wt = wx * qx + wz * qz
    wnx = wx - wt * qx
    wnz = wz - wt * qz
    wn = math.sqrt(wnx * wnx + wnz * wnz)
    kn = node[i, c + 3] * wn
    kt = node[i, c + 4] * abs(wt)
    acc[0] += kn * wnx + kt * wt * qx
    acc[1] += kn * wnz + kt * wt * qz
    an = node[i, c + 1]
    at = node[i, c + 2]
    acc[2] += m + an * (1.0 - qx * qx) + at * qx * qx
    acc[3] += (at - an) * qx * qz
    acc[4] += m + an * (1.0 - qz * qz) + at * qz * qz


@register_jitable(inline="always")
def node_loads(i, px, pz, vx, vz, ux, uz, seg_len, node, vbar, acc):
    """Drag, weight-free mass matrix of node ``i`` (acc: fx, fz, Mxx, Mxz, Mzz), from the segment
    directions ``ux, uz`` and the node velocities; the water flows at (−V̄, 0)."""
    for k in range(5):
        acc[k] = 0.0
    n_seg = ux.shape[0]
    wx = -vbar - vx[i]
    wz = -vz[i]
    if node[i, N_SPLIT] != 0.0:
        if i > 0:
            _half(node, i, 0, ux[i - 1], uz[i - 1], wx, wz, acc)
        if i < n_seg:
            _half(node, i, 1, ux[i], uz[i], wx, wz, acc)
    else:
        qx = px[i + 1] - px[i - 1]
        qz = pz[i + 1] - pz[i - 1]
        qn = math.sqrt(qx * qx + qz * qz)
        qx /= qn
        qz /= qn
        _half(node, i, 0, qx, qz, wx, wz, acc)
        _half(node, i, 1, qx, qz, wx, wz, acc)
    kp = node[i, N_K_PT]
    if kp != 0.0:
        w = math.sqrt(wx * wx + wz * wz)
        acc[0] += kp * w * wx
        acc[1] += kp * w * wz
    mi = node[i, N_M_ISO]
    acc[2] += mi
    acc[4] += mi


@register_jitable(inline="always")
def segment_tensions(px, pz, vx, vz, seg, ux, uz, seg_len, tens):
    """Directions, stretched lengths and tensions of all segments; returns the number slack."""
    slack = 0
    for j in range(seg.shape[0]):
        dx = px[j + 1] - px[j]
        dz = pz[j + 1] - pz[j]
        length = math.sqrt(dx * dx + dz * dz)
        ex = dx / length
        ez = dz / length
        ux[j] = ex
        uz[j] = ez
        seg_len[j] = length
        eps = length / seg[j, S_L0] - 1.0
        t = 0.0
        if eps > 0.0:
            rate = (vx[j + 1] - vx[j]) * ex + (vz[j + 1] - vz[j]) * ez
            t = max(tension_el(eps, seg[j]) + seg[j, S_C] * rate, 0.0)
        if t <= 0.0:
            slack += 1
        tens[j] = t
    return slack


@register_jitable
def chain_accelerations(px, pz, vx, vz, seg, node, vbar, ux, uz, seg_len, tens, ax, az, acc):
    """Accelerations of the free nodes 1..S−1 into ax, az; returns (nose force x, z, slack segments).

    The nose force is its node's Fnet: tension of the last segment plus its half segment's weight and
    drag (MoorDyn's force on a coupled point)."""
    slack = segment_tensions(px, pz, vx, vz, seg, ux, uz, seg_len, tens)
    n_seg = seg.shape[0]
    fnx = 0.0
    fnz = 0.0
    for i in range(1, n_seg + 1):
        node_loads(i, px, pz, vx, vz, ux, uz, seg_len, node, vbar, acc)
        fx = acc[0] - tens[i - 1] * ux[i - 1]
        fz = acc[1] - tens[i - 1] * uz[i - 1] + node[i, N_WEIGHT]
        if i == n_seg:
            fnx = fx
            fnz = fz
            break
        fx += tens[i] * ux[i]
        fz += tens[i] * uz[i]
        mxx = acc[2]
        mxz = acc[3]
        mzz = acc[4]
        det = mxx * mzz - mxz * mxz
        ax[i] = (mzz * fx - mxz * fz) / det
        az[i] = (mxx * fz - mxz * fx) / det
    return fnx, fnz, slack


@njit(cache=True)
def _place_segment(i, gx, gz, seg, ux, uz, tens, seg_len, px, pz):
    """Segment i − 1 carries the force (gx, gz) that holds node i: its direction, tension, stretched length,
    and node i − 1's position one stretched length back along it."""
    t = math.sqrt(gx * gx + gz * gz)
    ux[i - 1] = gx / t
    uz[i - 1] = gz / t
    tens[i - 1] = t
    seg_len[i - 1] = seg[i - 1, S_L0] * (1.0 + strain_of(t, seg[i - 1]))
    px[i - 1] = px[i] - seg_len[i - 1] * ux[i - 1]
    pz[i - 1] = pz[i] - seg_len[i - 1] * uz[i - 1]


@njit(cache=True)
def static_march(seg, node, vbar, fbar, nose_x, nose_z, px, pz, tens):
    """The calm towing shape at V̄ with the fish's nose at (nose_x, nose_z) pulled forward by F̄:
    node positions into px, pz, segment tensions into tens, marched from the nose to the stern.

    Each node's balance T_{i−1} u_{i−1} = T_i u_i + W_i + D_i(q_i) depends on u_{i−1} through the
    tangent q_i, solved by a relaxed fixed point to 1e-13. Returns the largest residual of the
    fixed points (≤ 1e-12 when converged)."""
    n_seg = seg.shape[0]
    acc = np.zeros(5)
    ux = np.zeros(n_seg)
    uz = np.zeros(n_seg)
    seg_len = np.zeros(n_seg)
    vx = np.zeros(n_seg + 1)
    vz = np.zeros(n_seg + 1)
    px[n_seg] = nose_x
    pz[n_seg] = nose_z
    worst = 0.0
    for i in range(n_seg, 0, -1):
        # the force g = T_{i−1} u_{i−1} that holds node i, as a fixed point on u_{i−1}
        if i == n_seg:
            bx = -fbar
            bz = node[i, N_WEIGHT]
        else:
            bx = tens[i] * ux[i]
            bz = tens[i] * uz[i] + node[i, N_WEIGHT]
        gx = bx - 1e-3 * fbar if i == n_seg else bx
        gz = bz
        if gx == 0.0 and gz == 0.0:
            gx = -1e-9
        res = 1.0
        for it in range(2000):
            _place_segment(i, gx, gz, seg, ux, uz, tens, seg_len, px, pz)
            node_loads(i, px, pz, vx, vz, ux, uz, seg_len, node, vbar, acc)
            nx = bx + acc[0]
            nz = bz + acc[1]
            res = abs(nx - gx) + abs(nz - gz)
            relax = 1.0 if it < 50 else 0.5
            gx += relax * (nx - gx)
            gz += relax * (nz - gz)
            if res <= 1e-13 * (abs(nx) + abs(nz)):
                break
        _place_segment(i, gx, gz, seg, ux, uz, tens, seg_len, px, pz)
        worst = max(worst, res / max(abs(gx) + abs(gz), 1e-300))
    return worst


@njit(cache=True)
def chain_rhs_free(px, pz, vx, vz, seg, node, vbar, ax, az):
    """Accelerations of the free nodes for given positions and velocities of all nodes (the ends
    prescribed); returns (nose force x, z). For tests and the reference comparisons."""
    n_seg = seg.shape[0]
    ux = np.empty(n_seg)
    uz = np.empty(n_seg)
    seg_len = np.empty(n_seg)
    tens = np.empty(n_seg)
    acc = np.empty(5)
    fx, fz, _ = chain_accelerations(px, pz, vx, vz, seg, node, vbar, ux, uz, seg_len, tens, ax, az, acc)
    return fx, fz


@njit(cache=True)
def chain_budget(px, pz, vx, vz, seg, node, vbar):
    """Energy terms of the chain's free nodes in the water's frame (constant mass matrices only:
    C_an = C_at = 0 on the lines): (kinetic, elastic, gravity potential, drag dissipation ≥ 0,
    damping dissipation ≥ 0, power of the two prescribed ends on the chain), J and W."""
    n_seg = seg.shape[0]
    ux = np.empty(n_seg)
    uz = np.empty(n_seg)
    seg_len = np.empty(n_seg)
    tens = np.empty(n_seg)
    acc = np.empty(5)
    segment_tensions(px, pz, vx, vz, seg, ux, uz, seg_len, tens)
    kinetic = 0.0
    gravity = 0.0
    drag = 0.0
    for i in range(1, n_seg):
        node_loads(i, px, pz, vx, vz, ux, uz, seg_len, node, vbar, acc)
        rx = vx[i] + vbar
        rz = vz[i]
        kinetic += 0.5 * acc[2] * rx * rx + 0.5 * acc[4] * rz * rz + acc[3] * rx * rz
        gravity -= node[i, N_WEIGHT] * pz[i]
        drag -= acc[0] * rx + acc[1] * rz
    elastic = 0.0
    damping = 0.0
    for j in range(n_seg):
        eps = seg_len[j] / seg[j, S_L0] - 1.0
        elastic += elastic_energy(eps, seg[j])
        rate = (vx[j + 1] - vx[j]) * ux[j] + (vz[j + 1] - vz[j]) * uz[j]
        if eps > 0.0:
            damping += (tens[j] - tension_el(eps, seg[j])) * rate
    # the ends: the stern's segment pulls it with T_0 u_0, the nose's with −T u
    ends = -tens[0] * (ux[0] * (vx[0] + vbar) + uz[0] * vz[0])
    ends += tens[n_seg - 1] * (ux[n_seg - 1] * (vx[n_seg] + vbar) + uz[n_seg - 1] * vz[n_seg])
    return kinetic, elastic, gravity, drag, damping, ends
