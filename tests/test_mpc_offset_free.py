"""Offset-free MPC: the disturbance model is the asymmetries' own physics, the estimator finds them, the offset goes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from towfish_env.control.mpc import MPCPolicy
from towfish_env.control.mpc_offset_free import OffsetFreeMPCPolicy, detectable, disturbance_of
from towfish_env.control.transcription import N_NODE
from towfish_env.envs.towfish_v1 import v1_limits, v1_params
from towfish_env.physics import casadi_model, dynamics
from towfish_env.physics.parameters import ActuatorLimits, TowFishParams

BIAS = {"cg_offset_x": 0.004, "net_weight": 3.0}
"""Asymmetries the disturbance model represents exactly at every state (C_M0 scales with the local
dynamic pressure, so it is the constant moment only at the nominal flow)."""


def test_disturbance_inputs_are_the_kernels_asymmetry_terms():
    """A model with d = the asymmetries' moment and weight steps as the model built with them."""
    limits = ActuatorLimits()
    speed = 1.0
    biased = TowFishParams(**BIAS)
    f_d = casadi_model.step_function(TowFishParams(), limits, speed, fin_mode="smooth", offset_free=True)
    f_b = casadi_model.step_function(biased, limits, speed, fin_mode="smooth")
    dist = disturbance_of(biased, speed)
    # the independent numbers: the hull weight times the CG's arm; C_M0 q S l at the nominal speed
    assert dist[0] == pytest.approx(-biased.hull_weight * 0.004, rel=1e-12)
    assert dist[1] == 3.0
    cm0 = TowFishParams(pitch_moment_bias=0.002)
    q_sl = 0.5 * cm0.rho * speed**2 * cm0.body_area * cm0.length
    assert disturbance_of(cm0, speed)[0] == pytest.approx(0.002 * q_sl, rel=0.05)  # the kernel's viscous factor
    rng = np.random.default_rng(3)
    for _ in range(10):
        xs = rng.uniform(-0.3, 0.3, dynamics.N_STATE)
        delta, cmd, force = rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-150, 150)
        got = f_d(xs, delta, cmd, force, 0.0, dist, np.zeros(N_NODE + 1))
        ref = f_b(xs, delta, cmd, force, 0.0)
        for g, r in zip(got, ref, strict=True):  # the centred cost with a zero target is the env's cost
            np.testing.assert_allclose(np.array(g), np.array(r), rtol=1e-12, atol=1e-14)


def test_augmented_model_detectable_and_estimator_stable():
    pol = OffsetFreeMPCPolicy("both", v1_params(), v1_limits())
    step, gain = pol._filter(3.0)
    import casadi as ca

    s, a, d = ca.SX.sym("s", N_NODE), ca.SX.sym("a", 2), ca.SX.sym("d", 2)
    jac = ca.Function("j", [s, a, d], [ca.jacobian(step(s, a, d), s), ca.jacobian(step(s, a, d), d)])
    a_mat, b_dist = (np.array(m) for m in jac(np.zeros(N_NODE), np.zeros(2), np.zeros(2)))
    assert detectable(a_mat, b_dist)
    assert not detectable(a_mat, np.hstack([b_dist[:, :1], 2.0 * b_dist[:, :1]]))  # dependent channels
    a_aug = np.block([[a_mat, b_dist], [np.zeros((2, N_NODE)), np.eye(2)]])
    c_aug = np.hstack([np.eye(N_NODE), np.zeros((N_NODE, 2))])
    error_map = (np.eye(N_NODE + 2) - gain @ c_aug) @ a_aug  # estimation error e+ = (I − L C) A e
    assert np.max(np.abs(np.linalg.eigvals(error_map))) < 1.0


def test_estimator_finds_the_cg_offsets_moment():
    """Open loop (fixed actions) on the compiled kernel of a biased TowFish-v1: d̂ converges to the
    CG offset's moment −W_h x_g (the model's moment channel carries the same cos θ as the hull's
    weight) with the fish pitched 9°, and a net weight near 0 (after 15 s: within 1 % and 0.2 N, still converging)."""
    speed = 3.0
    pol = OffsetFreeMPCPolicy("both", v1_params(), v1_limits())
    biased, limits = v1_params(cg_offset_x=0.004), v1_limits()
    p = dynamics.pack_parameters(biased, limits)
    scale = dynamics.state_scale(biased, speed)
    states, deltas = np.zeros((1, dynamics.N_STATE)), np.zeros(1)
    action = np.array([0.02, -0.3])
    cmd, force = action[0] * np.radians(limits.fin_max_deg), action[1] * limits.force_max

    def observe():
        obs = np.zeros(9, dtype=np.float32)
        obs[:7] = states[0] * scale
        obs[7] = deltas[0] / np.radians(limits.fin_max_deg)
        obs[8] = (speed - 1.75) / 1.25
        return obs

    row = pol._estimate(observe(), np.zeros(pol.state_size), True)
    cost, hits = np.zeros(1), np.zeros(1)
    for _ in range(150):
        row[N_NODE + 2 :] = action
        dynamics.step_batch(
            states, deltas, np.array([speed]), np.array([biased.tow_force(speed)]), np.array([cmd]),
            np.array([force]), p, biased.mass, 0.1, 5, np.ones(7), np.ones(2), cost, hits,
        )  # fmt: skip
        row = pol._estimate(observe(), row, False)
    theta = states[0, 1]
    assert abs(theta) > 0.1  # the fish pitched: the moment's cos θ is tested too
    assert row[N_NODE] == pytest.approx(-biased.hull_weight * 0.004, rel=1e-2)
    assert abs(row[N_NODE + 1]) < 0.2  # N, against the documented ±4 N


def test_equivalent_disturbance_is_the_asymmetrys_force_and_moment():
    """The least-squares (M_d, Z_d) of a plant: a CG offset's −W_h x_g exactly; a fin zero offset δ0 the
    planes' lift −C_Lα q S_t δ0 (thin-airfoil slope, q at the tow speed) and its moment at the tail, l/2
    behind the CB, with a small part (the planes' drag change) the two channels do not span."""
    pol = OffsetFreeMPCPolicy("both", v1_params(), v1_limits())
    cg = v1_params(cg_offset_x=0.004)
    d, rest = pol.equivalent_disturbance(cg, 3.0)
    np.testing.assert_allclose(d, [-cg.hull_weight * 0.004, 0.0], rtol=1e-6, atol=1e-8)
    assert rest < 1e-10
    fin = v1_params(fin_zero_offset_deg=1.0)
    for speed in (0.5, 3.0):
        d, rest = pol.equivalent_disturbance(fin, speed)
        lift = fin.tail_lift_slope * 0.5 * fin.rho * speed**2 * fin.tail_area * math.radians(1.0)
        assert d[1] == pytest.approx(-lift, rel=1e-3)
        assert d[0] == pytest.approx(0.5 * fin.length * d[1], rel=1e-3)
        assert 1e-4 < rest < 1e-2  # measured 2.9e-3 (0.5 m/s), 4.7e-3 (3 m/s)


def test_initial_disturbance_starts_every_episode():
    pol = OffsetFreeMPCPolicy("both", v1_params(), v1_limits(), initial_disturbance=(-8.4, 4.0))
    obs = np.zeros(9, dtype=np.float32)
    row = pol._estimate(obs, np.zeros(pol.state_size), True)
    np.testing.assert_array_equal(row[N_NODE : N_NODE + 2], [-8.4, 4.0])
    default = OffsetFreeMPCPolicy("both", v1_params(), v1_limits())._estimate(obs, np.zeros(pol.state_size), True)
    np.testing.assert_array_equal(default[N_NODE : N_NODE + 2], [0.0, 0.0])
    for bad in ((1.0,), (1.0, float("nan")), (1.0, 2.0, 3.0)):
        with pytest.raises(ValueError, match="initial_disturbance"):
            OffsetFreeMPCPolicy("both", initial_disturbance=bad)


def _slowest_error_mode_s(pol: OffsetFreeMPCPolicy, speed: float) -> float:
    """Time constant (s) of the slowest mode of the estimation error e+ = (I − L C) A_aug e."""
    import casadi as ca

    step, gain = pol._filter(speed)
    s, a, d = ca.SX.sym("s", N_NODE), ca.SX.sym("a", 2), ca.SX.sym("d", 2)
    jac = ca.Function("j", [s, a, d], [ca.jacobian(step(s, a, d), s), ca.jacobian(step(s, a, d), d)])
    a_mat, b_dist = (np.array(m) for m in jac(np.zeros(N_NODE), np.zeros(2), np.zeros(2)))
    a_aug = np.block([[a_mat, b_dist], [np.zeros((2, N_NODE)), np.eye(2)]])
    c_aug = np.hstack([np.eye(N_NODE), np.zeros((N_NODE, 2))])
    rho = np.max(np.abs(np.linalg.eigvals((np.eye(N_NODE + 2) - gain @ c_aug) @ a_aug)))
    return -0.1 / math.log(rho)


def test_fast_estimator_spec_learns_the_disturbance_within_a_second():
    """``mpc:both:offset-free-economic:fast``: the estimation error's slowest mode at 3 m/s falls from
    9.3 s (default tuning) to ≤ 0.5 s (measured 0.10 s); the default spec keeps the default tuning."""
    from towfish_agents.evaluation.specs import resolve_policy
    from towfish_env.control.mpc_offset_free import ESTIMATORS, EstimatorConfig

    params, limits = v1_params(), v1_limits()
    fast = resolve_policy("mpc:both:offset-free-economic:fast", params, limits)
    default = resolve_policy("mpc:both:offset-free-economic", params, limits)
    assert fast.estimator == ESTIMATORS["fast"] and default.estimator == EstimatorConfig()
    assert fast.target_cost == default.target_cost == "economic"
    assert fast.name == "mpc:both:offset-free-economic:fast"
    assert _slowest_error_mode_s(default, 3.0) > 5.0  # measured 9.3 s
    assert _slowest_error_mode_s(fast, 3.0) <= 0.5
    assert resolve_policy("mpc:both:offset-free:fast", params, limits).target_cost == "outputs"
    for bad in ("mpc:both:offset-free:slow", "mpc:both:rti:fast", "mpc:both::fast"):
        with pytest.raises(ValueError, match="estimator"):
            resolve_policy(bad, params, limits)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="target_weight"):
        OffsetFreeMPCPolicy("both", target_weight=0.0)
    pol = OffsetFreeMPCPolicy("both")
    with pytest.raises(ValueError, match="state must hold"):
        pol.predict(np.zeros(9, dtype=np.float32), state=np.zeros(3))
    from towfish_agents.evaluation.controllers import make_mpc

    assert isinstance(make_mpc("fins", "offset-free"), OffsetFreeMPCPolicy)
    with pytest.raises(ValueError, match="offset-free"):
        make_mpc("both", "offset_free")


@pytest.mark.slow
def test_plain_mpc_keeps_an_offset_offset_free_removes_it():
    """Under a 4 mm CG offset the MPC (cost (3) centred at 0, no disturbance model) holds the fish
    off trim; the offset-free MPC ends within 0.05° and 1 cm of θ = b3 = 0."""
    from towfish_agents.paper.trim_study import run_episode

    params, limits = v1_params(), v1_limits()
    ends = {}
    for name, pol in (
        ("plain", MPCPolicy("both", params, limits)),
        ("free", OffsetFreeMPCPolicy("both", params, limits)),
    ):
        tr = run_episode(pol, 1.0, "both", steps=300, pitch_deg=5.0, cg_offset_x=0.004)
        ends[name] = (abs(tr["theta_deg"][-1]), abs(tr["depth_m"][-1]))
    assert ends["plain"][0] > 0.2 and ends["plain"][1] > 0.02  # measured 0.435°, 3.6 cm
    assert ends["free"][0] <= 0.05 and ends["free"][1] <= 0.01
    assert math.isfinite(ends["free"][0])


def test_offset_free_diagnosis_refuses_what_it_cannot_judge(tmp_path):
    """The diagnosis reads J* only from a cache: a missing episode, an unknown variant or a malformed
    pair is a one-line error before any closed loop runs."""
    import json

    from towfish_agents.paper.trim_study import _pair, offset_free_diagnosis

    cache = tmp_path / "cache.json"
    cache.write_text(json.dumps({}))
    with pytest.raises(ValueError, match=r"no J\* of cg_x at 0.5 m/s"):
        offset_free_diagnosis((("cg_x", 0.5),), str(cache), ("oracle",))
    with pytest.raises(ValueError, match="variants"):
        offset_free_diagnosis((("cg_x", 0.5),), str(cache), ("psychic",))
    # the shipped cache's J* is found under `towfish optimum`'s key (no variant: no closed loop runs)
    from pathlib import Path

    shipped = Path(__file__).resolve().parents[1] / "docs/results/suite_v5_bias/optimum_cache.json"
    row = offset_free_diagnosis((("fin_zero", 3.0),), str(shipped), ())[-1]
    assert row.startswith("| fin_zero | 3.0 | 3.779 | -113.82, -113.82,")
    assert _pair("fin_zero:3") == ("fin_zero", 3.0)
    with pytest.raises(ValueError, match="scenario:speed"):
        _pair("fin_zero")
