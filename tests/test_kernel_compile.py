"""How the physics kernels are compiled: what the A/B benchmark (benchmarks/bench_ab.py) measured."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from towfish_env.physics import dynamics
from towfish_env.physics.parameters import ActuatorLimits, TowFishParams


def test_kernel_division_by_zero_gives_nan_not_an_exception():
    # NumPy's error model: no zero test before each division (the Python model raises
    # ZeroDivisionError here, from b3_nose / reach with a zero cable length and a zero nose depth).
    p = dynamics.pack_parameters(TowFishParams())
    p[dynamics.P_CABLE_L] = 0.0
    out = dynamics.rhs_compiled(np.zeros(dynamics.N_STATE), 1.0, 100.0, 0.0, 0.0, p, False)
    assert not np.all(np.isfinite(out))
    assert math.isnan(out[2])


def test_inlined_rhs_is_the_same_function_in_python():
    # The compiled rhs (inlined by numba) and the plain-Python source agree to the last bit.
    params = TowFishParams()
    p = dynamics.pack_parameters(params)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.normal(0.0, 0.2, dynamics.N_STATE)
        out = np.empty(dynamics.N_STATE)
        dynamics._rhs(x, 1.5, params.tow_force(1.5), 0.1, 5.0, p, out, True)
        np.testing.assert_array_equal(dynamics.rhs_compiled(x, 1.5, params.tow_force(1.5), 0.1, 5.0, p, True), out)


def test_control_period_driver_matches_a_hand_written_loop():
    # The shared driver with the constant-force sub-step against the loop written out here.
    params = TowFishParams()
    limits = ActuatorLimits(fin_rate_exact=True)
    p = dynamics.pack_parameters(params, limits)
    vbar, fbar, dt, n_sub = 1.5, params.tow_force(1.5), 0.1, 5
    q, r = np.ones(7), np.ones(2)
    force_scale = params.mass * vbar * vbar / params.length
    x0 = np.array([0.1, 0.05, 0.0, 0.0, 0.0, 0.01, 0.0])
    work = tuple(np.empty(7) for _ in range(5))
    x = x0.copy()
    delta, cost, hit, slack = dynamics._period_exact_fin(
        x, 0.0, 0.3, vbar, 2.0, p, dt, n_sub, force_scale, q, r, (fbar, *work)
    )
    # by hand (plain Python): the rate limit's switch splits its sub-step
    y = x0.copy()
    ts = dynamics.fin_switch_time(0.0, 0.3, p)
    grid = sorted({j * dt / n_sub for j in range(n_sub + 1)} | ({ts} if 0.0 < ts < dt else set()))
    integral = 0.0
    d0 = dynamics.fin_exact(0.0, 0.3, p, 0.0, ts)
    c_prev = dynamics._stage_cost(y, d0, 2.0, vbar, params.length, force_scale, q, r)
    for t_a, t_b in itertools.pairwise(grid):
        d = [dynamics.fin_exact(0.0, 0.3, p, t, ts) for t in (t_a, 0.5 * (t_a + t_b), t_b)]
        dynamics._rk4_substep_fin(y, vbar, fbar, *d, 2.0, p, t_b - t_a, *[np.empty(7) for _ in range(5)])
        dynamics._apply_rail_stop(y, p)
        c = dynamics._stage_cost(y, d[2], 2.0, vbar, params.length, force_scale, q, r)
        integral += 0.5 * (t_b - t_a) * (c_prev + c)
        c_prev = c
    np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)
    assert delta == pytest.approx(d[2], abs=1e-15)
    assert cost == pytest.approx(integral * vbar / params.length, rel=1e-12)
    assert hit == 0.0 and slack is False


def test_rk4_stages_share_one_inlined_rhs_call_site():
    # Each call site of the inlined rhs is a full copy for numba to type and LLVM to optimize:
    # four stages written out made the kernel's cold compile several times longer (docs/performance.md).
    import inspect

    source = inspect.getsource(dynamics._rk4_substep_fin)  # register_jitable keeps the Python function
    assert source.count("_rhs(") == 1


def test_contiguous_and_strided_arrays_share_one_compiled_physics():
    # The env passes strided columns of its work array, Python callers contiguous arrays: both go through
    # the one strided specialization of the physics, and give the same bits.
    params = TowFishParams()
    p = dynamics.pack_parameters(params, ActuatorLimits())
    n = 3
    start = np.random.default_rng(4).normal(0.0, 0.1, (n, dynamics.N_STATE))
    work = np.zeros((n, 20))  # strided columns, as the env kernel's
    work[:, : dynamics.N_STATE] = start
    cols = {"delta": 7, "vbar": 8, "fbar": 9, "cmd": 10, "u": 11, "cost": 12, "hit": 13}
    work[:, cols["vbar"]], work[:, cols["fbar"]] = 1.5, params.tow_force(1.5)
    work[:, cols["cmd"]], work[:, cols["u"]] = 0.2, 30.0
    c = {k: np.ascontiguousarray(work[:, i]) for k, i in cols.items()}
    states = start.copy()
    q, r = np.ones(dynamics.N_STATE), np.ones(dynamics.N_INPUT)
    dynamics.step_batch(
        states, c["delta"], c["vbar"], c["fbar"], c["cmd"], c["u"], p, params.mass, 0.1, 5, q, r, c["cost"], c["hit"]
    )
    compiled = set(dynamics._step_batch_strided.signatures)
    w = {k: work[:, i] for k, i in cols.items()}
    dynamics.step_batch(
        work[:, : dynamics.N_STATE], w["delta"], w["vbar"], w["fbar"], w["cmd"], w["u"], p, params.mass, 0.1, 5, q, r,
        w["cost"], w["hit"],
    )  # fmt: skip
    assert set(dynamics._step_batch_strided.signatures) == compiled
    assert all(sig[0].layout == "A" for sig in compiled)
    np.testing.assert_array_equal(work[:, : dynamics.N_STATE], states)
    np.testing.assert_array_equal(work[:, cols["cost"]], c["cost"])
    np.testing.assert_array_equal(work[:, cols["delta"]], c["delta"])
