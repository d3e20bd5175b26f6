"""benchmarks/towfish3d_discount.py: the LQR of the discounted cost PPO optimizes on TowFish3D-v0."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from towfish_env.models.towfish3d import TOWFISH3D, LQR3DPolicy
from towfish_env.physics import dynamics3d

ROOT = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location("towfish3d_discount", ROOT / "benchmarks" / "towfish3d_discount.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _discounted_cost(a, b, q, r, k, alpha, x0) -> float:
    """∫ e^{−α t} x'(Q + K'RK)x dt along ẋ = (A − BK) x from x0, from the Lyapunov equation (not the Riccati one)."""
    closed = a - b @ k - 0.5 * alpha * np.eye(a.shape[0])
    p = scipy.linalg.solve_continuous_lyapunov(closed.T, -(q + k.T @ r @ k))
    return float(x0 @ p @ x0)


def test_gamma_one_is_the_lqr3d_all_design():
    bench = _bench()
    for speed in (0.5, 3.0):
        np.testing.assert_allclose(
            bench.discounted_lqr_gain(speed, 1.0), LQR3DPolicy("all", speeds=None).design(speed), rtol=1e-9, atol=1e-12
        )


def test_discounted_gain_is_stationary_for_the_discounted_cost_only():
    """On the 0.5 m/s lateral block: the cost gradient in K vanishes at the discounted design for its own discount,
    not at the undiscounted LQR (and vice versa)."""
    bench = _bench()
    params = TOWFISH3D.default_params()
    a_nd, b_nd = TOWFISH3D.nondimensional_linearization(params, 0.5)
    lat, inputs = list(dynamics3d.LATERAL), [2, 3]
    a, b = a_nd[np.ix_(lat, lat)], b_nd[np.ix_(lat, inputs)]
    q, r = np.diag(np.asarray(TOWFISH3D.default_q)[lat]), np.diag(np.asarray(TOWFISH3D.default_r)[inputs])
    alpha = bench.discount_rate_nd(0.99, 0.5, params)
    assert alpha == pytest.approx(-np.log(0.99) / 0.1 * 2.0 / 0.5)  # the 2-m fish's time unit l / V at 0.5 m/s
    x0 = np.random.default_rng(0).normal(size=len(lat))

    def gradient_norm(k, alpha_cost):
        grad = np.zeros_like(k)
        for idx in np.ndindex(k.shape):
            dk = np.zeros_like(k)
            dk[idx] = 1e-6 * max(1.0, abs(k[idx]))
            plus = _discounted_cost(a, b, q, r, k + dk, alpha_cost, x0)
            minus = _discounted_cost(a, b, q, r, k - dk, alpha_cost, x0)
            grad[idx] = (plus - minus) / (2 * dk[idx])
        return np.linalg.norm(grad)

    k_disc, k_lqr = bench.discounted_lqr(a, b, q, r, alpha), bench.discounted_lqr(a, b, q, r, 0.0)
    assert not np.allclose(k_disc, k_lqr, rtol=1e-3)
    assert gradient_norm(k_disc, alpha) < 1e-4 * gradient_norm(k_lqr, alpha)
    assert gradient_norm(k_lqr, 0.0) < 1e-4 * gradient_norm(k_disc, 0.0)
    # and each is the lower cost under its own discount
    assert _discounted_cost(a, b, q, r, k_disc, alpha, x0) < _discounted_cost(a, b, q, r, k_lqr, alpha, x0)
    assert _discounted_cost(a, b, q, r, k_lqr, 0.0, x0) < _discounted_cost(a, b, q, r, k_disc, 0.0, x0)


def test_bad_gamma_is_one_clear_error():
    with pytest.raises(ValueError, match=r"gamma must be in \(0, 1\], got 1.5"):
        _bench().discount_rate_nd(1.5, 0.5)
