"""The two-stage tow chain (towfish_env.sea.tow) and TowFishWaves-v2: statics against an independent
solution, energy budget with drag, dissipation, calm-sea equilibrium, bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from towfish_env.sea.tow import chain, reference
from towfish_env.sea.tow import rig as R

SPEEDS_FBAR = ((0.5, 1.95), (3.0, 70.0))


def _march(rg, vbar, fbar, nose=(1.0, 0.0)):
    seg, node, dep = chain.pack(rg)
    n = seg.shape[0]
    px, pz, tens = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n)
    res = chain.static_march(seg, node, vbar, fbar, nose[0], nose[1], px, pz, tens)
    return seg, node, dep, px, pz, tens, res


@pytest.mark.parametrize("preset", ["neutral", "lazy"])
@pytest.mark.parametrize(("vbar", "fbar"), SPEEDS_FBAR)
def test_static_shape_matches_the_continuous_catenary_with_drag(preset, vbar, fbar) -> None:
    """Discrete nodes' balance vs the continuous elastic cable ODE (SciPy DOP853): depressor and
    stern within 1 % of the total cable length (goal), in fact within 0.05 %."""
    rg = R.RIGS[preset]()
    _seg, _node, dep, px, pz, _tens, res = _march(rg, vbar, fbar)
    assert res < 1e-12
    ref = reference.continuous_shape(rg, vbar, fbar, (1.0, 0.0))
    total = rg.primary.length + rg.secondary.length
    for k, key in ((dep, "depressor"), (0, "stern")):
        err = np.hypot(px[k] - ref[key][0], pz[k] - ref[key][1])
        assert err < 5e-4 * total, (key, err)
    # and the discretization error falls with the segment count (not a coincidence of one grid)
    coarse = rg.with_segments(primary=4, secondary=6)
    _, _, _dc, cx, cz, *_ = _march(coarse, vbar, fbar)
    err_coarse = np.hypot(cx[0] - ref["stern"][0], cz[0] - ref["stern"][1])
    err_fine = np.hypot(px[0] - ref["stern"][0], pz[0] - ref["stern"][1])
    assert err_fine < err_coarse


def test_static_shape_is_an_equilibrium_of_the_dynamic_chain() -> None:
    """The marched shape has zero node accelerations in the dynamic model and the nose force is (F̄, 0)."""
    for preset in ("neutral", "lazy", "floated"):
        rg = R.RIGS[preset]()
        for vbar, fbar in SPEEDS_FBAR:
            seg, node, _dep, px, pz, _tens, _ = _march(rg, vbar, fbar)
            n = seg.shape[0]
            ax, az = np.zeros(n + 1), np.zeros(n + 1)
            fx, fz = chain.chain_rhs_free(px, pz, np.zeros(n + 1), np.zeros(n + 1), seg, node, vbar, ax, az)
            assert np.abs(ax[1:n]).max() < 1e-7 and np.abs(az[1:n]).max() < 1e-7
            assert fx == pytest.approx(fbar, rel=1e-9) and abs(fz) < 1e-9 * max(fbar, 1.0)


def _lossless_added_mass(rg):
    """The rig with no added mass on the lines (orientation-dependent mass matrices have no energy function)."""
    lines = {
        k: dataclasses.replace(getattr(rg, k), normal_added_mass_coefficient=0.0) for k in ("primary", "secondary")
    }
    return dataclasses.replace(rg, **lines)


def _rk4_chain(seg, node, vbar, px, pz, vx, vz, stern, t0, h):
    """One RK4 step of the free nodes with the stern prescribed by stern(t) -> (x, z, vx, vz), nose fixed."""
    n = seg.shape[0]

    def f(t, qx, qz, ux, uz):
        sx, sz, svx, svz = stern(t)
        qx, qz, ux, uz = qx.copy(), qz.copy(), ux.copy(), uz.copy()
        qx[0], qz[0], ux[0], uz[0] = sx, sz, svx, svz
        ax, az = np.zeros(n + 1), np.zeros(n + 1)
        chain.chain_rhs_free(qx, qz, ux, uz, seg, node, vbar, ax, az)
        return ux, uz, ax, az

    k1 = f(t0, px, pz, vx, vz)
    s2 = [a + 0.5 * h * b for a, b in zip((px, pz, vx, vz), k1, strict=True)]
    k2 = f(t0 + 0.5 * h, *s2)
    s3 = [a + 0.5 * h * b for a, b in zip((px, pz, vx, vz), k2, strict=True)]
    k3 = f(t0 + 0.5 * h, *s3)
    s4 = [a + h * b for a, b in zip((px, pz, vx, vz), k3, strict=True)]
    k4 = f(t0 + h, *s4)
    out = [
        a + h / 6.0 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip((px, pz, vx, vz), k1, k2, k3, k4, strict=True)
    ]
    sx, sz, svx, svz = stern(t0 + h)
    out[0][0], out[1][0], out[2][0], out[3][0] = sx, sz, svx, svz
    out[2][-1] = out[3][-1] = 0.0
    out[0][-1], out[1][-1] = px[-1], pz[-1]
    return out


@pytest.mark.parametrize("vbar", [0.5, 3.0])
def test_energy_budget_closes_with_drag_and_damping_on(vbar) -> None:
    """Stern heaving 1 m at 0.6 rad/s, nose held: in the water's frame the chain's kinetic + elastic
    + gravity energy changes by the ends' work minus the drag and damping dissipation, within 1 % of
    the dissipated energy over 12 s; both dissipation rates are ≥ 0 at every step."""
    rg = _lossless_added_mass(R.lazy_rig().with_segments(primary=4, secondary=6))
    fbar = 1.95 if vbar == 0.5 else 70.0
    seg, node, _dep, px, pz, _tens, _ = _march(rg, vbar, fbar)
    n = seg.shape[0]
    vx, vz = np.zeros(n + 1), np.zeros(n + 1)
    s0 = (px[0], pz[0])
    w = 0.6

    def stern(t):
        return s0[0], s0[1] + np.sin(w * t), 0.0, w * np.cos(w * t)

    h = 1e-3
    steps = int(12.0 / h)
    budget = [chain.chain_budget(px, pz, vx, vz, seg, node, vbar)]
    e0 = sum(budget[0][:3])
    work = dissipated = 0.0
    for k in range(steps):
        px, pz, vx, vz = _rk4_chain(seg, node, vbar, px, pz, vx, vz, stern, k * h, h)
        b = chain.chain_budget(px, pz, vx, vz, seg, node, vbar)
        assert b[3] >= 0.0 and b[4] >= 0.0
        prev = budget[-1]
        work += 0.5 * h * (prev[5] + b[5])
        dissipated += 0.5 * h * (prev[3] + prev[4] + b[3] + b[4])
        budget.append(b)
    e1 = sum(budget[-1][:3])
    assert dissipated > 1.0  # the drag does real work here: the test is not of a lossless system
    assert abs((e1 - e0) - (work - dissipated)) < 0.01 * dissipated, (e1 - e0, work, dissipated)


def test_drag_dissipates_at_random_states() -> None:
    """Random node positions and velocities (taut and slack): drag and damping dissipation ≥ 0."""
    rng = np.random.default_rng(0)
    rg = R.lazy_rig()
    for vbar, fbar in SPEEDS_FBAR:
        seg, node, _dep, px, pz, _tens, _ = _march(rg, vbar, fbar)
        n = seg.shape[0]
        for _ in range(500):
            qx = px + rng.normal(0, 0.3, n + 1)
            qz = pz + rng.normal(0, 0.3, n + 1)
            ux, uz = rng.normal(0, 2.0, n + 1), rng.normal(0, 2.0, n + 1)
            b = chain.chain_budget(qx, qz, ux, uz, seg, node, vbar)
            assert b[3] >= 0.0 and b[4] >= 0.0


def test_bilinear_rope_curve_and_its_energy() -> None:
    """T_el is continuous at the knee, its slope EA/100 below and EA above, the energy its integral."""
    line = R.secondary_cable()
    seg, _, _ = chain.pack(R.TowRig(secondary=line))
    s = seg[-1]
    ek = line.knee_strain
    assert chain.tension_el(ek, s) == pytest.approx(line.knee_tension)
    assert (chain.tension_el(ek * 0.5, s)) == pytest.approx(0.5 * line.knee_tension)
    assert chain.tension_el(ek + 1e-3, s) - line.knee_tension == pytest.approx(line.axial_stiffness * 1e-3)
    eps = np.linspace(0, 3 * ek, 3001)
    t = np.array([chain.tension_el(e, s) for e in eps])
    integral = np.trapezoid(t, eps) * s[chain.S_L0]
    assert chain.elastic_energy(eps[-1], s) == pytest.approx(integral, rel=1e-5)
    assert chain.strain_of(chain.tension_el(2 * ek, s), s) == pytest.approx(2 * ek)


def test_bad_rigs_name_the_field() -> None:
    with pytest.raises(ValueError, match="depressor weight in water"):
        R.Depressor(mass=10.0, volume=0.02)
    with pytest.raises(ValueError, match="segments"):
        R.secondary_cable(segments=1)
    with pytest.raises(ValueError, match="segments"):
        R.secondary_cable(segments=10_000)
    with pytest.raises(ValueError, match="length"):
        R.Line(length=-5.0, segments=4, diameter=0.01, mass_per_length=0.1, axial_stiffness=1e5)
    with pytest.raises(ValueError, match="floats: position"):
        R.TowRig(floats=(R.Float(position=80.0, buoyancy=5.0, volume=0.01),))
    with pytest.raises(ValueError, match="floats: buoyancy"):
        chain.pack(R.TowRig(floats=(R.Float(position=10.0, buoyancy=50.0, volume=0.0),)))
    with pytest.raises(ValueError, match="rig="):
        R.rig_arg("taut")
    with pytest.raises(ValueError, match="sections: lengths sum to 40 m"):
        dataclasses.replace(R.secondary_cable(), sections=((30.0, 10), (10.0, 10)))
    with pytest.raises(ValueError, match="sections: segments sum to 19"):
        dataclasses.replace(R.secondary_cable(), segments=20, sections=((35.0, 9), (15.0, 10)))
    with pytest.raises(ValueError, match=r"sections\[1\] segments"):
        dataclasses.replace(R.secondary_cable(), segments=20, sections=((35.0, 20), (15.0, 0)))
    with pytest.raises(TypeError, match="sections must be a tuple"):
        dataclasses.replace(R.secondary_cable(), sections=[(50.0, 20)])


def test_graded_lines_pack_their_sections() -> None:
    """A graded line's segment and node tables follow its sections: segment lengths l0 per section,
    each node's mass the halves of its two segments (m' l0/2 each side), the joint of two sections a
    split node, the float on the node nearest its position (the joint of the default secondary), the
    total mass and weight those of the whole cables; refined(2) halves every segment."""
    rg = R.floated_rig()
    seg, node, dep = chain.pack(rg)
    assert dep == 18 and seg.shape[0] == 18 + 28
    expect = [30 / 8] * 8 + [12.0] * 10 + [35 / 16] * 16 + [1.25] * 12
    np.testing.assert_allclose(seg[:, chain.S_L0], expect, rtol=1e-15)
    mp, ms = rg.primary.mass_per_length, rg.secondary.mass_per_length
    assert node[8, 0] == pytest.approx(mp * 30 / 16) and node[8, 5] == pytest.approx(mp * 6.0)
    assert node[8, chain.N_SPLIT] == 1.0 and node[7, chain.N_SPLIT] == 0.0 and node[9, chain.N_SPLIT] == 0.0
    ((k, _f),) = chain.float_nodes(rg)
    assert k == 18 + 16 and node[k, chain.N_SPLIT] == 1.0
    assert node[:, 0].sum() + node[:, 5].sum() == pytest.approx(150 * mp + 50 * ms, rel=1e-12)
    weight = rg.primary.weight_per_length * 150 + rg.secondary.weight_per_length * 50 + rg.depressor.weight - 10.0
    assert node[:, chain.N_WEIGHT].sum() == pytest.approx(weight, rel=1e-12)
    fine = rg.refined(2, 2)
    assert fine.primary.sections == ((30.0, 16), (120.0, 20)) and fine.secondary.segments == 56
    np.testing.assert_allclose(chain.pack(fine)[0][:, chain.S_L0], np.repeat(expect, 2) / 2, rtol=1e-15)
    # damping c = BA / l0 = ζ √(EA m') on every segment, whatever its length (MoorDyn's −ζ input)
    np.testing.assert_allclose(seg[:18, chain.S_C], 0.5 * np.sqrt(4.5e6 * mp), rtol=1e-12)
    # a uniform mesh written as sections packs to the same bits
    uniform = rg.with_segments(secondary=20)
    as_sections = dataclasses.replace(uniform, secondary=dataclasses.replace(uniform.secondary, sections=((50.0, 20),)))
    for a, b in zip(chain.pack(uniform)[:2], chain.pack(as_sections)[:2], strict=True):
        np.testing.assert_array_equal(a, b)
