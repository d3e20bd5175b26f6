"""Pure RL from scratch: ARS on a plain linear policy a = clip(W obs_n, -1, 1) on TowFish-v0, from W = 0.

No controller is inside the policy and none is imitated: θ starts at zero action and Augmented Random Search
(:mod:`towfish_agents.training.ars`) climbs the undiscounted return (−J) with common random numbers. The LQR
(``lqr:both:lowgain``, the suite's default) runs beside θ on every batch only to log J(θ) / J(LQR).

    nice python -u studies/ars_linear_scratch.py --speed 3 --out runs/ars_linear_search

Episodes are the PPO config's (``--config``, default ``configs/ppo_search_tuned.yaml`` at 3 m/s and
``configs/ppo_sampling_tuned.yaml`` at 0.5 m/s: its ``env:`` section, random initial pitch U(±15°) and kicks
0.1/s N(0, 10 deg/s)); every iteration runs ``--episodes`` of them and as many from rest (``initial_pitch_deg``
0, the same kicks), fresh seeds from 100 000 (disjoint from PPO's training seeds < 10 000, its validation
stream at 10 000 and suite_v1's >= 20 000).

* Training return: a failure is absorbing (it keeps paying its last step's reward to the end of the episode;
  ``--no-absorbing-failure``: the env's return). From θ = 0 the env's return rewards crashing early: the failure
  penalty (1000) is less than the ~11 000 zero action pays from 15° at 3 m/s.
* The policy has no bias and ignores the speed entry (constant at one speed): a = clip(W obs_n, -1, 1), zero at
  trim; W (2 × 8 entries) starts at 0.
* ARS climbs ``--objective`` (default ``log_cost``: minus the batch mean of log J per episode).
* Observation statistics: μ = 0 and σ² the mean square over 32 episodes of uniformly random actions (seeds
  300 000–300 031, action generator seed 0; :func:`towfish_agents.training.ars.random_action_stats` with
  ``about_zero``: obs_n is 0 at trim, where the raw error is), fixed for the whole run and written into
  ``<out>/template``.
* After every iteration θ is saved as the run's best_model.zip (``towfish evaluate --policy <out>`` loads it).

    python -u studies/ars_linear_scratch.py --speed 3 --out runs/ars_linear_search --select 10 --select-episodes 60

then runs every 10th checkpoint (and the last) and the LQR on ``--select-episodes`` episodes of each set from
seed 200 000 (paired), writes ``selection.csv`` (mean J ratio to the LQR per checkpoint) and saves the checkpoint
of the lowest ratio as best_model.zip.

``--env TowFish3D-v0`` (all four inputs; the reference is the env's LQR, ``lqr3d:all``) does the same on the 6-DOF
fish. Its episodes (``SETS_3D``) are the env: section of ``configs/ppo_3d_search.yaml`` at 3 m/s or
``configs/ppo_residual_3d_sampling.yaml`` at 0.5 m/s (kicks3d from the straight tow) in three sets: a random
start (heading U(±10°), roll U(±5°), the analogue of the random pitch start) with kicks3d's kicks, and from the
straight tow kicks3d_strong-like (0.2/s, N(0, 20 deg/s)) and kicks3d-like (0.1/s, N(0, 10 deg/s)) kicks. The
observation statistics come from the first set's episodes; the policy has no bias and ignores the speed entry.

    nice python -u studies/ars_linear_scratch.py --env TowFish3D-v0 --speed 3 --out runs/ars_linear_3d_search
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from towfish_agents.training.ars import (
    LinearPolicyRollout,
    add_ars_arguments,
    ars_config,
    random_action_stats,
    read_template,
    save_run,
    train_ars,
    write_template,
)

SEED_START = 100_000
SELECTION_SEED = 200_000  # model selection's episodes: disjoint from training (100 000 + episodes per iteration)
STATS_SEED, STATS_EPISODES = 300_000, 32
SPEED_OBS = 8  # TowFish-v0's observation: (V̄ − 1.75) / 1.25
CONFIGS = {0.5: "configs/ppo_sampling_tuned.yaml", 3.0: "configs/ppo_search_tuned.yaml"}
SETS = {
    "config": {},  # the PPO config's episodes: initial pitch U(±initial_pitch_deg), kicks
    "rest": {"initial_pitch_deg": 0.0},  # the same kicks from rest
}
"""Episode set -> reset options."""
SPEED_OBS_3D = 17  # TowFish3D-v0's observation: (V̄ − 1.75) / 1.25
CONFIGS_3D = {0.5: "configs/ppo_residual_3d_sampling.yaml", 3.0: "configs/ppo_3d_search.yaml"}
_STRAIGHT = {"initial_yaw_deg": 0.0, "initial_roll_deg": 0.0}
SETS_3D = {
    "attitude": {  # random start: heading U(±10°), roll U(±5°) (suite3d_v1's yaw10_roll5_kicks3d, drawn), kicks3d
        "env_kwargs": {"initial_yaw_deg": 10.0, "initial_roll_deg": 5.0, "kick_rate": 0.1, "kick_std_deg_s": 10.0},
        "reset_options": {},
    },
    "kicks3d_strong": {"env_kwargs": {"kick_rate": 0.2, "kick_std_deg_s": 20.0}, "reset_options": _STRAIGHT},
    "kicks3d": {"env_kwargs": {"kick_rate": 0.1, "kick_std_deg_s": 10.0}, "reset_options": _STRAIGHT},
}
"""TowFish3D-v0's episode sets -> the config's env_kwargs they override and their reset options."""


def episode_sets(env_id: str, env_kwargs: dict) -> list[tuple[dict, dict]]:
    """(env_kwargs, reset options) of every training episode set; the first one's episodes give the statistics."""
    if env_id == "TowFish-v0":
        return [(dict(env_kwargs), options) for options in SETS.values()]
    return [({**env_kwargs, **s["env_kwargs"]}, dict(s["reset_options"])) for s in SETS_3D.values()]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="TowFish-v0", choices=["TowFish-v0", "TowFish3D-v0"])
    p.add_argument("--speed", type=float, required=True, choices=sorted(CONFIGS))
    p.add_argument("--config", help="the PPO config whose env section sets the episodes (default: by env and speed)")
    p.add_argument("--out", required=True)
    p.add_argument("--episodes", type=int, default=8, help="episodes per set per iteration")
    add_ars_arguments(p, step=0.02, iterations=400, max_wall_s=1800.0)
    p.add_argument("--objective", choices=["return", "log_cost"], default="log_cost", help="ARSConfig.objective")
    p.add_argument(
        "--absorbing-failure",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="train on returns where a failure keeps paying its last step's reward to the end (LinearPolicyRollout)",
    )
    args = p.parse_args(argv)

    from towfish_agents.common.config import read_yaml

    three_d = args.env == "TowFish3D-v0"
    config_path = Path(args.config or (CONFIGS_3D if three_d else CONFIGS)[args.speed])
    config = read_yaml(config_path)
    if config.get("env_id", "TowFish-v0") != args.env:
        raise ValueError(f"{config_path}: env_id is {config.get('env_id', 'TowFish-v0')!r}, not --env {args.env!r}")
    env_kwargs = dict(config["env_kwargs" if three_d else "env"])
    if float(env_kwargs["speed"]) != args.speed:
        raise ValueError(f"{config_path}: env speed is {env_kwargs['speed']}, not --speed {args.speed}")
    sets = episode_sets(args.env, env_kwargs)
    import torch

    torch.set_num_threads(1)
    out = Path(args.out)
    template = out / "template"
    if not (template / "best_model.zip").is_file():
        stats_kwargs, stats_options = sets[0]
        stats_seeds = [STATS_SEED + i for i in range(STATS_EPISODES)]
        mean, var = random_action_stats(
            args.env, stats_kwargs, stats_seeds, stats_options, action_seed=0, about_zero=True
        )
        header = (
            "# A plain linear policy (no controller in it) trained from θ = 0 by ARS (studies/ars_linear_scratch.py);\n"
            f"# observation statistics (about zero) of {STATS_EPISODES} random-action episodes (seeds {STATS_SEED}+), "
            f"episodes of {config_path}.\n"
        )
        write_template(template, args.env, env_kwargs, mean, var, header=header)
    model, mean, std, clip = read_template(template)
    rollouts = [
        (
            LinearPolicyRollout(
                kwargs,
                mean,
                std,
                clip,
                env_id=args.env,
                reset_options=options,
                absorbing_failure=args.absorbing_failure,
            ),
            args.episodes,
        )
        for kwargs, options in sets
    ]
    n_act, n_obs = model.policy.action_net.weight.shape
    cfg = ars_config(args, objective=args.objective)
    extra = {
        **vars(args),
        "config": str(config_path),
        "env_kwargs": env_kwargs,
        "sets": SETS_3D if three_d else SETS,
        "seed_start": SEED_START,
        "stats": {"seed": STATS_SEED, "episodes": STATS_EPISODES, "action_seed": 0, "about_zero": True},
    }
    if args.select:
        select(rollouts, model, template, out, args.select, args.select_episodes, extra)
        return 0

    def on_iteration(i: int, theta: np.ndarray) -> None:
        save_run(model, theta, template, out, {**extra, "iteration": i})

    trainable = np.ones((n_act, n_obs + 1), dtype=bool)
    trainable[:, -1] = False  # no bias: a = clip(W obs_n), zero at trim (obs is the error from trim, μ = 0)
    trainable[:, SPEED_OBS_3D if three_d else SPEED_OBS] = False  # the speed is constant in a one-speed env: a bias
    train_ars(rollouts, np.zeros((n_act, n_obs + 1)), cfg, SEED_START, out, on_iteration, trainable)
    return 0


def select(rollouts, model, template: Path, out: Path, every: int, episodes: int, extra: dict) -> None:
    """Paired model selection of the checkpoints on held-out episodes; the best is saved as best_model.zip."""
    iters = sorted(int(p.stem.split("_")[1]) for p in (out / "checkpoints").glob("theta_*.npy"))
    chosen = sorted({i for i in iters if (i + 1) % every == 0} | {iters[-1]})
    thetas = np.stack([np.load(out / "checkpoints" / f"theta_{i}.npy") for i in chosen])
    thetas = thetas.astype(np.float32).astype(np.float64)  # as the saved run (float32 weights) replays them
    seeds = [SELECTION_SEED + j for j in range(episodes)]
    for rollout, _ in rollouts:
        rollout.absorbing_failure = False  # selection on the env's own J, the evaluated metric
    # rows: the checkpoints, then the LQR; columns: every set's episodes
    j = np.concatenate([-rollout.returns(thetas, seeds, reference=True) for rollout, _ in rollouts], axis=1)
    ratio = j.mean(axis=1) / j[-1].mean()
    with open(out / "selection.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["iteration", "mean_j", "j_ratio_to_lqr"])
        w.writerow(["lqr", j[-1].mean(), 1.0])
        for i, jm, r in zip(chosen, j[:-1].mean(axis=1), ratio[:-1], strict=True):
            w.writerow([i, jm, r])
            print(f"iteration {i}: J {jm:.4f}, ratio to the LQR {r:.5f}", flush=True)
    best = int(np.argmin(ratio[:-1]))
    print(json.dumps({"selected": chosen[best], "ratio": float(ratio[best])}), flush=True)
    save_run(model, thetas[best], template, out, {**extra, "iteration": chosen[best], "selection_ratio": ratio[best]})


if __name__ == "__main__":
    sys.exit(main())
