"""What PPO's discount does to the optimum on TowFish3D-v0: J of the LQRs designed for the discounted cost.

    python benchmarks/towfish3d_discount.py --speed 0.5 --gamma 0.99 --gamma 0.995 --gamma 0.999 \
        --scenario kicks3d --scenario kicks3d_strong --episodes 50

PPO maximizes Σ γᵏ r_k (γ per 0.1-s control period), not J = −Σ r_k. On the linearization the optimum of the
discounted cost is the LQR of the shifted plant: with e^{−α t}, α = −ln γ / dt, the discounted problem on (A, B)
is the undiscounted one on (A − α/2 I, B); in the model's nondimensional time (l/V̄) α̃ = α l / V̄, so the same γ
discounts a slow (0.5 m/s) fish's transients far more than a fast one's. :func:`discounted_lqr_gain` designs the
independent lateral and longitudinal LQRs (``lqr3d:all``'s structure and cost) that way at one speed; each row is
that controller, clipped as ``lqr3d:all``, on suite3d_v1's episodes (the first ``--episodes`` seeds of each
scenario, paired with ``lqr3d:all``): mean J, its ratio to ``lqr3d:all``'s with the paired BCa 95 % CI, and the
same pooled over the goal scenarios (as ``towfish evaluate``'s "goal (pooled)").

    python benchmarks/towfish3d_discount.py --speed 0.5 --gamma 0.99 --gamma 0.995 \
        --model-selection configs/ppo_residual_3d_sampling_linear.yaml

runs the designs on a 3-D training config's model-selection episodes instead (its eval env reseeded with
``eval_seed``, ``n_eval_episodes``, as the EvalCallback runs them): the ratio over the first half and over all.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from towfish_agents.evaluation.metrics import ratio_of_means_ci
from towfish_agents.evaluation.rollout import run_scenario
from towfish_agents.evaluation.scenarios import load_suite
from towfish_agents.evaluation.specs import Entry
from towfish_env.models.towfish3d import TOWFISH3D, LQR3DPolicy, _to_physical
from towfish_env.physics import dynamics3d

DT = 0.1  # TowFish3D-v0's control period (s)


def discounted_lqr(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, alpha: float) -> np.ndarray:
    """K minimizing ∫ e^{−α t} (x'Qx + u'Ru) dt for ẋ = A x + B u, u = −K x: the LQR of (A − α/2 I, B)."""
    import control

    k, _, _ = control.lqr(a - 0.5 * alpha * np.eye(a.shape[0]), b, q, r)
    return np.asarray(k)


def discount_rate_nd(gamma: float, speed: float, params=None) -> float:
    """α̃: γ per control period as e^{−α t}, α = −ln γ / dt, in the model's time unit l / V̄."""
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma must be in (0, 1], got {gamma!r}")
    params = TOWFISH3D.default_params() if params is None else params
    return -math.log(gamma) / DT * TOWFISH3D.time_scale(params, speed)


def discounted_lqr_gain(speed: float, gamma: float, params=None) -> np.ndarray:
    """K (4, 15): the lateral (rudder, lateral mass) and longitudinal (stern planes, mass) LQRs for Σ γᵏ c_k."""
    params = TOWFISH3D.default_params() if params is None else params
    alpha_nd = discount_rate_nd(gamma, speed, params)
    a_nd, b_nd = TOWFISH3D.nondimensional_linearization(params, speed)
    gain = np.zeros((4, 15))
    for states, inputs in ((list(dynamics3d.LATERAL), (2, 3)), (list(dynamics3d.LONGITUDINAL), (0, 1))):
        q = np.diag(np.asarray(TOWFISH3D.default_q)[states])
        r = np.diag(np.asarray(TOWFISH3D.default_r)[list(inputs)])
        k_nd = discounted_lqr(a_nd[np.ix_(states, states)], b_nd[np.ix_(states, list(inputs))], q, r, alpha_nd)
        gain += _to_physical(params, speed, k_nd, states, inputs)
    return gain


class DiscountedLQR3D(LQR3DPolicy):
    """``lqr3d:all`` with :func:`discounted_lqr_gain` designed at the observed speed (γ = 1: the same design)."""

    def __init__(self, gamma: float) -> None:
        super().__init__("all", speeds=None)
        self.gamma = float(gamma)
        self.name = f"lqr3d:all, designed for gamma={gamma:g}"

    def design(self, speed: float) -> np.ndarray:
        return discounted_lqr_gain(speed, self.gamma, self.params)


def _cell(j: np.ndarray, j_ref: np.ndarray) -> str:
    """Mean J and its paired ratio to the reference's with the BCa 95 % CI (as `towfish evaluate`)."""
    ratio, lo, hi = ratio_of_means_ci(j, j_ref)
    return f"{j.mean():.3f} ({ratio:.4f} [{lo:.4f}, {hi:.4f}])"


def model_selection_ratios(config: str, gammas: list[float]) -> None:
    """Print each design's mean-J ratio to ``lqr3d:all`` on ``config``'s model-selection episodes."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    from towfish_agents.common.config import load_config

    cfg = load_config(config)
    env_id, kwargs = cfg.training_env()
    costs = {}
    for label, policy in [("lqr3d:all", LQR3DPolicy("all"))] + [(f"gamma={g:g}", DiscountedLQR3D(g)) for g in gammas]:
        venv = make_vec_env(env_id, n_envs=1, seed=cfg.eval_seed, env_kwargs=kwargs)
        venv.seed(cfg.eval_seed)
        rewards, _ = evaluate_policy(policy, venv, n_eval_episodes=cfg.n_eval_episodes, return_episode_rewards=True)
        venv.close()
        costs[label] = -np.asarray(rewards)
        n, half = len(costs[label]), len(costs[label]) // 2
        ratio = {k: costs[label][:k].mean() / costs["lqr3d:all"][:k].mean() for k in (half, n)}
        print(f"{config}: {label}: mean J {costs[label].mean():.4f}; ratio to lqr3d:all over the first {half} "
              f"episodes {ratio[half]:.4f}, over all {n} {ratio[n]:.4f}", flush=True)  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed", type=float, action="append")
    parser.add_argument("--gamma", type=float, action="append", required=True)
    parser.add_argument("--scenario", action="append", help="suite3d_v1 scenario ids (default: the goal's)")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--model-selection", metavar="CONFIG", help="a 3-D training config's selection episodes")
    args = parser.parse_args(argv)
    if args.model_selection:
        model_selection_ratios(args.model_selection, args.gamma)
        return 0
    if not args.speed:
        parser.error("give --speed (or --model-selection CONFIG)")
    suite = load_suite("suite3d_v1")
    only = args.scenario or list(suite.goal_scenarios)
    policies = [("lqr3d:all", LQR3DPolicy("all"))] + [(f"gamma={g:g}", DiscountedLQR3D(g)) for g in args.gamma]
    print("| V̄ (m/s) | design | " + " | ".join(f"{s} J (ratio)" for s in only) + " | goal (pooled) |")
    print("|---:|---|" + "---:|" * (len(only) + 1))
    for speed in args.speed:
        scenarios = suite.scenarios(speed, episodes=args.episodes, only=only)
        costs = {}
        for label, policy in policies:
            entry = Entry(spec=label, label=label, kind="baseline", actuators="all", policy=policy)
            costs[label] = {sc.id: run_scenario(entry, sc).cost for sc in scenarios}
        base = costs["lqr3d:all"]
        goal = [sc.id for sc in scenarios if sc.id in suite.goal_scenarios]
        for label, _ in policies:
            cells = [_cell(costs[label][s], base[s]) for s in only]
            pooled = _cell(*(np.concatenate([c[s] for s in goal]) for c in (costs[label], base))) if goal else "–"
            print(f"| {speed:g} | {label} | " + " | ".join(cells) + f" | {pooled} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
