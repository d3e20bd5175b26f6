"""How often TowFish3D-v0's actuator limits act on suite3d_v1 episodes, per policy: the limits the env's info
flags do not report (the rudder and stern-plane slew rate, the rail forces) beside the rudder's angle limit.

    python benchmarks/towfish3d_limits.py --policy lqr3d:all --policy pretrained:ppo_residual_3d_search \
        --speed 3 --scenario kicks3d_strong --episodes 10

Prints one markdown row per (scenario, policy): the share of control steps with the rudder moving at its slew
limit (|Δδ_R| within 1 % of rate · dt), at its angle limit, the lateral and longitudinal rail forces at their
limit (|u| within 0.1 % of force_max), and the mean J of those episodes (the first seeds of the scenario).

    python benchmarks/towfish3d_limits.py --model-selection configs/ppo_residual_3d_search.yaml

prints the LQRs' mean return on a 3-D training config's model-selection episodes (its eval env reseeded with
``eval_seed``, ``n_eval_episodes``, as the EvalCallback runs them): the "LQR, same episodes" of the training
table in docs/towfish3d.md.
"""

from __future__ import annotations

import argparse

import numpy as np

from towfish_agents.evaluation.rollout import run_scenario
from towfish_agents.evaluation.scenarios import load_suite
from towfish_agents.evaluation.specs import make_entry


def limit_shares(batch, limits) -> dict[str, float]:
    """% of the steps of ``batch`` (a TowFish3D-v0 EpisodeBatch) at each limit."""
    rate_step = limits.rudder_rate_deg_s * batch.dt
    lon = limits.longitudinal
    dr = np.abs(np.diff(batch.traces["delta_r_deg"], axis=1))
    steps = np.isfinite(dr)
    share = {
        "rudder_rate": dr >= 0.99 * rate_step,
        "rudder_angle": np.abs(batch.traces["delta_r_deg"][:, 1:]) >= 0.999 * limits.rudder_max_deg,
        "u_y": np.abs(batch.traces["u_y_N"][:, 1:]) >= 0.999 * limits.lateral_force_max,
        "u_x": np.abs(batch.traces["u_mbar_N"][:, 1:]) >= 0.999 * lon.force_max,
    }
    return {k: 100.0 * float(np.sum(v & steps)) / float(np.sum(steps)) for k, v in share.items()}


def model_selection_returns(config: str) -> None:
    """Print the mean return of lqr3d (decoupled and coupled) on ``config``'s model-selection episodes."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    from towfish_agents.common.config import load_config
    from towfish_env.models.towfish3d import LQR3DPolicy

    cfg = load_config(config)
    env_id, kwargs = cfg.training_env()
    for coupled in (False, True):
        venv = make_vec_env(env_id, n_envs=1, seed=cfg.eval_seed, env_kwargs=kwargs)
        venv.seed(cfg.eval_seed)
        policy = LQR3DPolicy(kwargs.get("actuators", "all"), coupled=coupled)
        mean, std = evaluate_policy(policy, venv, n_eval_episodes=cfg.n_eval_episodes)
        print(f"{config}: {policy.name} {mean:.3f} ± {std:.3f} over {cfg.n_eval_episodes} episodes")
        venv.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", action="append")
    parser.add_argument("--speed", type=float, action="append")
    parser.add_argument("--scenario", action="append")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--model-selection", metavar="CONFIG", action="append", default=[])
    args = parser.parse_args(argv)
    for config in args.model_selection:
        model_selection_returns(config)
    if args.model_selection and not args.policy:
        return 0
    if not (args.policy and args.speed and args.scenario):
        parser.error("give --policy, --speed and --scenario (or --model-selection CONFIG)")
    suite = load_suite("suite3d_v1")
    entries = [make_entry(p) for p in args.policy]
    print("| V̄ (m/s) | scenario | policy | n | rudder rate-limited % | rudder at ±25° % | u_y at 200 N % "
          "| u_x at 200 N % | mean J |")  # fmt: skip
    print("|---:|---|---|---:|---:|---:|---:|---:|---:|")
    for speed in args.speed:
        for sc in suite.scenarios(speed, episodes=args.episodes, only=args.scenario):
            for entry in entries:
                batch = run_scenario(entry, sc)
                s = limit_shares(batch, sc.limits)
                print(
                    f"| {speed:g} | {sc.id} | `{entry.label}` | {batch.seeds.size} | {s['rudder_rate']:.1f} "
                    f"| {s['rudder_angle']:.1f} | {s['u_y']:.1f} | {s['u_x']:.1f} | {batch.cost.mean():.3f} |"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
