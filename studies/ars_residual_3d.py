"""ARS on the linear residual of lqr3d:all at 0.5 m/s (TowFish3D-v0), undiscounted return, common random numbers.

    nice python -u studies/ars_residual_3d.py --template <linear PPO run> --out runs/ars_residual_3d_sampling

Starts from θ = 0 (the LQR) with the template run's observation statistics and residual scale; every iteration
runs ``--episodes`` kicks3d_strong-like (0.2/s, N(0, 20 deg/s)) and as many kicks3d-like (0.1/s, N(0, 10 deg/s))
episodes, from the straight tow, seeds from 100 000 (disjoint from training, model selection and suite3d_v1).
After every iteration θ is saved as the run's best_model.zip (loadable by ``towfish evaluate --policy``).

    python -u studies/ars_residual_3d.py --template <run> --out <run> --select 10 --select-episodes 60

then runs every 10th checkpoint (and the last) and θ = 0 on ``--select-episodes`` episodes of each scenario from
seed 200 000 (paired), writes ``selection.csv`` (mean J ratio to the LQR per checkpoint) and saves the checkpoint
of the lowest ratio as best_model.zip.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from towfish_agents.training.ars import (
    LinearResidualRollout,
    add_ars_arguments,
    ars_config,
    read_template,
    save_run,
    train_ars,
)

SEED_START = 100_000
SELECTION_SEED = 200_000  # model selection's episodes: disjoint from training (100 000 + 24 per iteration)
SCENARIOS = {
    "kicks3d_strong": {"kick_rate": 0.2, "kick_std_deg_s": 20.0},
    "kicks3d": {"kick_rate": 0.1, "kick_std_deg_s": 10.0},
}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--template", required=True, help="a linear-residual PPO run (net_arch pi: []) at 0.5 m/s")
    p.add_argument("--out", required=True)
    p.add_argument("--episodes", type=int, default=16, help="episodes per scenario per iteration")
    add_ars_arguments(p, step=0.01, iterations=150, max_wall_s=900.0)
    args = p.parse_args(argv)

    import torch

    torch.set_num_threads(1)
    from towfish_agents.common.config import read_yaml

    template = Path(args.template)
    config = read_yaml(template / "config.yaml")
    env_kwargs = {k: v for k, v in config["env_kwargs"].items() if k not in ("kick_rate", "kick_std_deg_s")}
    scale = float(config["residual"]["scale"])
    model, mean, std, clip = read_template(template)
    rollouts = [
        (LinearResidualRollout({**env_kwargs, **kicks}, mean, std, clip, scale), args.episodes)
        for kicks in SCENARIOS.values()
    ]
    n_act, n_obs = model.policy.action_net.weight.shape
    cfg = ars_config(args)
    out = Path(args.out)
    extra = {"template": str(template), "env_kwargs": env_kwargs, "scenarios": SCENARIOS, "seed_start": SEED_START}
    extra.update(vars(args))

    if args.select:
        select(rollouts, model, template, out, args.select, args.select_episodes, extra)
        return 0

    def on_iteration(i: int, theta: np.ndarray) -> None:
        save_run(model, theta, template, out, {**extra, "iteration": i})

    train_ars(rollouts, np.zeros((n_act, n_obs + 1)), cfg, SEED_START, out, on_iteration)
    return 0


def select(rollouts, model, template: Path, out: Path, every: int, episodes: int, extra: dict) -> None:
    """Paired model selection of the checkpoints on held-out episodes; the best is saved as best_model.zip."""
    import csv

    iters = sorted(int(p.stem.split("_")[1]) for p in (out / "checkpoints").glob("theta_*.npy"))
    chosen = sorted({i for i in iters if (i + 1) % every == 0} | {iters[-1]})
    thetas = np.stack(
        [np.zeros_like(np.load(out / "checkpoints" / f"theta_{iters[0]}.npy"))]
        + [np.load(out / "checkpoints" / f"theta_{i}.npy") for i in chosen]
    )
    seeds = [SELECTION_SEED + j for j in range(episodes)]
    j = np.concatenate([-rollout.returns(thetas, seeds) for rollout, _ in rollouts], axis=1)  # (K, 2 * episodes)
    ratio = j.mean(axis=1) / j[0].mean()
    with open(out / "selection.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["iteration", "mean_j", "j_ratio_to_lqr"])
        w.writerow(["lqr", j[0].mean(), 1.0])
        for i, jm, r in zip(chosen, j[1:].mean(axis=1), ratio[1:], strict=True):
            w.writerow([i, jm, r])
            print(f"iteration {i}: J {jm:.4f}, ratio to the LQR {r:.5f}", flush=True)
    best = int(np.argmin(ratio[1:]))
    print(f"selected iteration {chosen[best]} (ratio {ratio[1 + best]:.5f})", flush=True)
    save_run(
        model, thetas[1 + best], template, out, {**extra, "iteration": chosen[best], "selection_ratio": ratio[1 + best]}
    )


if __name__ == "__main__":
    sys.exit(main())
