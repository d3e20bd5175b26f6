"""DAgger fine-tuning of a shipped MPC-imitation residual, with the MPC's labels aimed at 3 m/s and kicks.

The staged pretrainings of ``configs/ppo_residual_dagger_mpc_hs*.yaml`` fit a network from scratch on
every label aggregated so far. This study starts instead from a shipped network (default
``pretrained:ppo_residual_dagger_mpc_hs``) and keeps its VecNormalize statistics, so the network's
function is unchanged before the first update. Each round:

1. the current network (the residual policy, LQR + 0.6 · network) runs episodes drawn from a mix
   aimed at the goals' misses: ``kicks`` from rest at V ~ U(2.5, 3) m/s, ±15° starts with kicks at
   U(2.5, 3), ±15° starts and kicks from rest at U(0.5, 1), and the depth / pitch starts of
   ``pretrain.dagger_initial`` at U(1, 3);
2. the MPC labels every visited state (on worker processes, cached on disk); the aggregated labels
   are written to ``<out>/labels.npz`` after every round (the ``labels.npz`` format of
   ``pretrain.labels_from``, reusable with ``--labels-from``);
3. the network is fit (warm, from its current weights) to the residual targets
   ``clip((a_MPC − a_LQR) / 0.6, −1, 1)`` on all aggregated labels, loss weight ∝ V (as hs3), the
   smoothness term λ of ``pretrain.smooth_weight``, plus an anchor: on states of the start network's
   own episodes at V ~ U(0.5, 3) (no MPC solve), the squared difference to the start network's
   action with weight ``--anchor-weight`` per row: a behaviour-cloning regulariser towards the start
   policy (the KL of two Gaussians of equal fixed spread is the squared mean difference), standing
   in for the earlier stages' labels where the new ones are few.

``--scale`` changes the residual's reach: a number or one per channel rescales the output layer so the start
network takes the same actions; a speed-dependent reach (``0.5=1.0,0.5;3=1.2,2.0``, ``residual.scale`` as a
mapping) cannot be matched by one layer, so the anchor's targets are the start network's residual converted to
the new reach at each anchor state's speed, and the fit moves the network there.

The result is a run folder (``<out>/final_model.zip``, ``vecnormalize.pkl``, ``config.yaml``,
``dagger_finetune.json``) that ``towfish evaluate --policy <out>@final`` loads like any pretraining.
Command (docs/training.md, "DAgger fine-tuning at 3 m/s"):
``nice python -u studies/dagger_finetune.py --out runs/dft --rounds 3 > runs/dft.log 2>&1 &``.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import pickle
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

CONFIG = "configs/ppo_residual_dagger_mpc_hs3.yaml"
"""The training config of the start network: its env settings, residual and network."""
SPEC = "mpc:both"
SEED_BASE = 9000
"""Seeds of the fine-tuning episodes (below PRETRAIN_SEED_END, above the hs stages' 5000–8015)."""

# (name, speed range m/s, reset options or "grid" for pretrain.dagger_initial's starts, steps)
MIX_GOALS: tuple[tuple[str, tuple[float, float], Any, int], ...] = (
    ("kicks_hi", (2.5, 3.0), {"initial_pitch_deg": 0.0}, 400),
    ("kicks_hi", (2.5, 3.0), {"initial_pitch_deg": 0.0}, 400),
    ("kicks_hi", (2.5, 3.0), {"initial_pitch_deg": 0.0}, 400),
    ("pitch15_hi", (2.5, 3.0), {"initial_pitch_deg": 15.0}, 300),
    ("pitch15_hi", (2.5, 3.0), {"initial_pitch_deg": 15.0}, 300),
    ("pitch15_lo", (0.5, 1.0), {"initial_pitch_deg": 15.0}, 300),
    ("kicks_lo", (0.5, 1.0), {"initial_pitch_deg": 0.0}, 300),
    ("grid", (1.0, 3.0), "grid", 300),
)
MIX_KICKS: tuple[tuple[str, tuple[float, float], Any, int], ...] = (
    ("kicks_hi", (2.75, 3.0), {"initial_pitch_deg": 0.0}, 600),
    ("kicks_hi", (2.75, 3.0), {"initial_pitch_deg": 0.0}, 600),
    ("kicks_hi", (2.75, 3.0), {"initial_pitch_deg": 0.0}, 600),
    ("kicks_hi", (2.75, 3.0), {"initial_pitch_deg": 0.0}, 600),
    ("pitch15_hi", (2.5, 3.0), {"initial_pitch_deg": 15.0}, 300),
    ("kicks_lo", (0.5, 1.0), {"initial_pitch_deg": 0.0}, 300),
    ("grid", (1.0, 3.0), "grid", 300),
)
BIG_KICKS = {"kick_rate": 0.1, "kick_std_deg_s": 20.0}
"""Env overrides of the big-kick episodes: twice the suite's kick spread, so the rare large kicks (peak
pitch 5–7° at 3 m/s, where a network's recovery can run away) are labelled often. The MPC's label
does not depend on the disturbance settings (it is designed on the nominal parameters and limits)."""
MIX_BIG: tuple[tuple[str, tuple[float, float], Any, int], ...] = (
    ("bigkicks_hi", (2.75, 3.0), {"initial_pitch_deg": 0.0, "env": BIG_KICKS}, 400),
    ("bigkicks_hi", (2.75, 3.0), {"initial_pitch_deg": 0.0, "env": BIG_KICKS}, 400),
    ("bigkicks_hi", (2.75, 3.0), {"initial_pitch_deg": 0.0, "env": BIG_KICKS}, 400),
    ("kicks_hi", (2.75, 3.0), {"initial_pitch_deg": 0.0}, 400),
    ("pitch15_hi", (2.5, 3.0), {"initial_pitch_deg": 15.0}, 300),
    ("grid", (0.5, 3.0), "grid", 300),
    ("grid", (0.5, 3.0), "grid", 300),
    ("grid", (0.5, 3.0), "grid", 300),
)
MIX_BOTH: tuple[tuple[str, tuple[float, float], Any, int], ...] = (
    ("bigkicks_hi", (2.75, 3.0), {"initial_pitch_deg": 0.0, "env": BIG_KICKS}, 400),
    ("bigkicks_hi", (2.75, 3.0), {"initial_pitch_deg": 0.0, "env": BIG_KICKS}, 400),
    ("kicks_hi", (2.75, 3.0), {"initial_pitch_deg": 0.0}, 400),
    ("pitch15_lo", (0.5, 1.0), {"initial_pitch_deg": 15.0}, 300),
    ("pitch15_lo", (0.5, 1.0), {"initial_pitch_deg": 15.0}, 300),
    ("kicks_lo", (0.5, 1.0), {"initial_pitch_deg": 0.0}, 300),
    ("kicks_lo", (0.5, 1.0), {"initial_pitch_deg": 0.0}, 300),
    ("grid", (0.5, 3.0), "grid", 300),
)
MIX_GRID: tuple[tuple[str, tuple[float, float], Any, int], ...] = (
    ("grid", (1.5, 3.0), "grid", 300),
    ("grid", (1.5, 3.0), "grid", 300),
    ("grid", (1.5, 3.0), "grid", 300),
    ("grid", (1.5, 3.0), "grid", 300),
    ("grid", (1.5, 3.0), "grid", 300),
    ("grid", (0.5, 1.5), "grid", 300),
    ("bigkicks_hi", (2.75, 3.0), {"initial_pitch_deg": 0.0, "env": BIG_KICKS}, 300),
    ("pitch15_lo", (0.5, 1.0), {"initial_pitch_deg": 15.0}, 300),
)
MIXES = {"goals": MIX_GOALS, "kicks": MIX_KICKS, "big": MIX_BIG, "both": MIX_BOTH, "grid": MIX_GRID}
"""``--mix``: goals (the first run's); kicks (most labels on kicks from rest at 2.75–3 m/s); big (kicks at
2.75–3 m/s, three with the kick spread doubled, three grid starts at 0.5–3 m/s); both (big kicks at 3 m/s,
half the episodes at 0.5–1 m/s); grid (six of eight episodes from depth / pitch starts, five at 1.5–3 m/s)."""


def load_start(run_dir: Path) -> tuple[Any, Any]:
    """The SB3 model and the VecNormalize (without its venv) of a run or shipped agent folder."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    model = PPO.load(run_dir / "final_model.zip", device="cpu", custom_objects=custom)
    with open(run_dir / "vecnormalize.pkl", "rb") as f:
        vec_normalize = pickle.load(f)
    return model, vec_normalize


def save_run(model: Any, stats: Path, folder: Path, config: dict[str, Any]) -> None:
    """``folder`` as a run folder: the model, the start network's (unchanged) statistics stamped as its
    pair, and the config."""
    from towfish_agents.common.run_folder import atomic_path, stamp_pair

    folder.mkdir(parents=True, exist_ok=True)
    with atomic_path(folder / "vecnormalize.pkl") as stats_tmp, atomic_path(folder / "final_model.zip") as model_tmp:
        shutil.copyfile(stats, stats_tmp)
        model.save(model_tmp)
        stamp_pair(model_tmp, stats_tmp)
    header = (
        f"# {CONFIG} with the residual scale of this network; its weights come from\n"
        "# studies/dagger_finetune.py (docs/training.md), so the config's own pretrain: section is left out.\n"
    )
    kept = {k: v for k, v in config.items() if k != "pretrain"}
    (folder / "config.yaml").write_text(header + yaml.safe_dump(kept, sort_keys=False))


def rescale_output(policy: Any, factor: Any) -> None:
    """Multiply the policy's action mean layer by ``factor`` (a number, or one per action channel): with the
    residual scale divided by the same factor, the residual policy takes the same actions (wherever the
    network's output was inside ±1 before and is inside ±1 after)."""
    import torch

    with torch.no_grad():
        f = torch.as_tensor(np.broadcast_to(np.asarray(factor, dtype=np.float32), policy.action_net.bias.shape).copy())
        policy.action_net.weight.mul_(f[:, None])
        policy.action_net.bias.mul_(f)


def scale_arg(text: str) -> float | list[float] | dict[float, float | list[float]]:
    """``--scale``: a number (every action channel), comma-separated, one per channel (``0.8,2.0``: fins, mass
    force), or a speed-dependent reach as ``speed=reach`` knots separated by ``;`` (``0.5=1.0,0.5;3=1.2,2.0``)."""
    if "=" in text:
        knots: dict[float, float | list[float]] = {}
        for part in text.split(";"):
            speed, sep, reach = part.partition("=")
            try:
                v = float(speed)
            except ValueError:
                raise argparse.ArgumentTypeError(f"knot speed must be a number, got {speed!r} in {text!r}") from None
            if not sep or v in knots:
                raise argparse.ArgumentTypeError(f"knots must be distinct speed=reach pairs, got {text!r}")
            knots[v] = scale_arg(reach)
        return knots
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number or comma-separated numbers, got {text!r}") from None
    if not all(v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"every entry must be > 0, got {text!r}")
    return values[0] if len(values) == 1 else values


def anchor_targets(outputs: np.ndarray, obs: np.ndarray, start_scale: Any, scale: Any) -> np.ndarray:
    """Network outputs at reach ``scale`` that give the residual ``start_scale · outputs`` of the start network
    on raw observations ``obs`` (each row at its own speed for a speed-dependent reach), clipped to ±1."""
    from towfish_agents.common.residual import reach_at

    factor = np.asarray(reach_at(start_scale, obs), dtype=np.float64) / reach_at(scale, obs)
    return np.clip(np.asarray(outputs, dtype=np.float64) * factor, -1.0, 1.0).astype(np.float32)


def network_actions(policy: Any, obs_norm: np.ndarray) -> np.ndarray:
    """The deterministic (mean) action of an SB3 PPO policy on normalized observations, clipped to ±1."""
    import torch

    with torch.no_grad():
        x = torch.as_tensor(obs_norm, dtype=torch.float32)
        a = policy.get_distribution(x).get_actions(deterministic=True).numpy()
    return np.clip(a, -1.0, 1.0).astype(np.float32)


def episode_scenarios(scenario: Any, rnd: int, mix=MIX_GOALS) -> list[tuple[str, Any, int, int]]:
    """(kind, scenario, seed, steps) of round ``rnd``'s episodes."""
    from towfish_agents.training.imitation import dagger_start

    out = []
    for k, (kind, speed, reset, steps) in enumerate(mix):
        seed = SEED_BASE + rnd * 8 + k
        sc = dataclasses.replace(scenario, speed=tuple(speed))
        if reset == "grid":
            sc = dagger_start(sc, seed, rnd + sum(m[2] == "grid" for m in mix[:k]), 1.0, 20.0)
        else:
            reset = dict(reset)
            sc = dataclasses.replace(sc, env_kwargs={**sc.env_kwargs, **reset.pop("env", {})}, reset_options=reset)
        out.append((kind, sc, seed, steps))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--start", default="agents/pretrained/ppo_residual_dagger_mpc_hs")
    parser.add_argument("--out", required=True)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument(
        "--scale",
        type=scale_arg,
        default=None,
        help="new residual scale, a number or one per action channel as 0.8,2.0 (the output layer rescaled to keep "
        "the actions)",
    )
    parser.add_argument("--mix", choices=sorted(MIXES), default="goals")
    parser.add_argument("--first-round", type=int, default=0, help="round number of the first round (its seeds)")
    parser.add_argument("--labels-from", action="append", default=[], help="labels.npz to start the MPC set with")
    parser.add_argument("--anchor-from", default=None, help="anchor.npz of an earlier run from the same start")
    parser.add_argument("--anchor-episodes", type=int, default=24)
    parser.add_argument("--anchor-weight", type=float, default=0.3)
    parser.add_argument("--epochs", type=int, default=15)
    parser.add_argument("--learning-rate", type=float, default=3e-4)
    parser.add_argument("--speed-weight", type=float, default=1.0)
    parser.add_argument("--smooth-weight", type=float, default=1.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--copy-labels-to", default=None, help="folder to copy labels.npz into after every round")
    args = parser.parse_args(argv)

    from towfish_agents.common.config import load_config
    from towfish_agents.common.residual import SpeedScale, base_controller, residual_scale
    from towfish_agents.training.experts import expert_labels
    from towfish_agents.training.imitation import (
        LabelSet,
        NetworkPolicy,
        dagger_start,
        fit_policy,
        residual_targets,
        run_network_episode,
        speed_weights,
        training_scenario,
    )

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = load_config(CONFIG)
    env_settings = cfg.env_kwargs()
    scenario = training_scenario(cfg)
    base = base_controller(env_settings, cfg.residual.controller, cfg.residual.variant)
    model, vec_normalize = load_start(Path(args.start))
    n_actions = int(np.prod(model.action_space.shape))
    start_scale = residual_scale(
        yaml.safe_load((Path(args.start) / "config.yaml").read_text())["residual"]["scale"], n_actions
    )
    scale = start_scale if args.scale is None else residual_scale(args.scale, n_actions)
    by_speed = isinstance(scale, SpeedScale)
    if isinstance(start_scale, SpeedScale) and scale != start_scale:
        raise SystemExit("--scale: the start network has a speed-dependent reach; keep it (leave --scale out)")
    if by_speed:  # no output layer keeps the actions at every speed: the fit moves the network to the new reach
        reach = scale.to_config()
    else:
        rescale_output(model.policy, start_scale / scale)
        reach = scale if np.ndim(scale) == 0 else [float(v) for v in scale]
    config = cfg.to_yaml_dict()
    config["residual"] = {**config["residual"], "scale": reach}
    start_policy = copy.deepcopy(model.policy)
    norm = vec_normalize.normalize_obs
    cache = out / "expert_cache"
    t0 = time.perf_counter()

    def log(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:7.1f} s] {msg}", flush=True)

    data = LabelSet()
    for path in args.labels_from:
        log(f"labels_from {path}: {data.load(Path(path), SPEC, env_settings)} labels")

    # Anchor states: the start network's own episodes over the whole speed range (no MPC solve),
    # kept in <out>/anchor.npz (reused by a later run from the same start with --anchor-from).
    anchor, anchor_tag = LabelSet(), f"anchor:{Path(args.start).resolve().name}"
    if args.anchor_from:
        log(f"anchor_from {args.anchor_from}: {anchor.load(Path(args.anchor_from), anchor_tag, env_settings)} states")
    else:
        start_net = NetworkPolicy(model, vec_normalize, base, start_scale if by_speed else scale)
        for k in range(args.anchor_episodes):
            sc = dataclasses.replace(scenario, speed=(0.5, 3.0))
            if k % 3 == 2:
                sc = dagger_start(sc, 9800 + k, k, 1.0, 20.0)
            elif k % 3 == 1:
                sc = dataclasses.replace(sc, reset_options={"initial_pitch_deg": 0.0})
            e = run_network_episode(start_net, sc, 9800 + k, 300)
            anchor.add(e.observations[:-1], network_actions(start_policy, norm(e.observations[:-1])))
        anchor.save(out / "anchor.npz", anchor_tag, env_settings)
        log(f"anchor: {sum(o.shape[0] for o in anchor.obs)} states of the start network")

    def fit(seed: int) -> list[float]:
        obs, act, _, _ = data.arrays()
        a_obs, a_act, _, _ = anchor.arrays()
        all_obs = np.concatenate([obs, a_obs])
        if by_speed:  # the anchor holds the start network's outputs at its own reach: the same residual at the new one
            a_act = anchor_targets(a_act, a_obs, start_scale, scale)
        all_tgt = np.concatenate([residual_targets(base, obs, act, scale), a_act])
        w = np.concatenate(
            [speed_weights(obs, args.speed_weight), np.full(a_obs.shape[0], args.anchor_weight, dtype=np.float32)]
        )
        nxt_mpc, nxt_anchor = data.next_row(), anchor.next_row()
        nxt = np.concatenate([nxt_mpc, np.where(nxt_anchor >= 0, nxt_anchor + obs.shape[0], -1)])
        return fit_policy(
            model,
            norm(all_obs),
            all_tgt,
            "mse",
            args.epochs,
            256,
            args.learning_rate,
            seed,
            weights=w / w.mean(),
            next_row=nxt,
            smooth_weight=args.smooth_weight,
        )

    report: dict[str, Any] = {"start": args.start, "args": vars(args), "rounds": []}
    network = NetworkPolicy(model, vec_normalize, base, scale)
    for rnd in range(args.first_round, args.first_round + args.rounds):
        jobs = episode_scenarios(scenario, rnd, MIXES[args.mix])
        episodes = [(kind, sc, run_network_episode(network, sc, seed, steps)) for kind, sc, seed, steps in jobs]
        costs: dict[str, list[float]] = {}
        for kind, _, e in episodes:
            costs.setdefault(kind, []).append(float(e.cost))
        log(f"round {rnd + 1}: network J by kind " + ", ".join(f"{k} {np.mean(v):.3f}" for k, v in costs.items()))
        labels = expert_labels(SPEC, [(sc, e.observations[:-1]) for _, sc, e in episodes], args.workers, cache)
        excluded = 0
        for (_, _, e), (a, bad) in zip(episodes, labels, strict=True):
            data.add(e.observations[:-1][~bad], a[~bad], np.flatnonzero(~bad))
            excluded += int(bad.sum())
        data.save(out / "labels.npz", SPEC, env_settings)
        if args.copy_labels_to:
            Path(args.copy_labels_to).mkdir(parents=True, exist_ok=True)
            shutil.copy2(out / "labels.npz", Path(args.copy_labels_to) / f"{out.name}_labels.npz")
        n_labels = int(data.arrays()[0].shape[0])
        log(f"round {rnd + 1}: {n_labels} MPC labels ({excluded} states excluded)")
        history = fit(1000 + rnd)
        log(f"round {rnd + 1}: fit loss {history[0]:.5f} -> {history[-1]:.5f}")
        report["rounds"].append(
            {
                "round": rnd + 1,
                "network_J_by_kind": {k: float(np.mean(v)) for k, v in costs.items()},
                "mpc_labels": n_labels,
                "states_excluded": excluded,
                "loss": history,
            }
        )
        for folder in (out, out / f"round{rnd + 1}"):
            save_run(model, Path(args.start) / "vecnormalize.pkl", folder, config)
        (out / "dagger_finetune.json").write_text(json.dumps(report, indent=1) + "\n")
    if args.rounds == 0:  # fit only, on --labels-from
        history = fit(1000)
        n_labels = int(data.arrays()[0].shape[0])
        log(f"fit on {n_labels} MPC labels: loss {history[0]:.5f} -> {history[-1]:.5f}")
        report["fit_only"] = {"mpc_labels": n_labels, "loss": history}
        save_run(model, Path(args.start) / "vecnormalize.pkl", out, config)
        (out / "dagger_finetune.json").write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
