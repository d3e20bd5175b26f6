"""Expert-guided initialization of an SB3 policy: behaviour cloning, then DAgger (the ``pretrain:`` section).

The expert (the LQR or the MPC, :mod:`towfish_agents.training.experts`) runs ``demo_episodes`` episodes in
the training env (TowFish-v0 with the config's ``env:`` arguments, seeds from ``seed_start``);
the VecNormalize observation statistics are set to the mean and variance of those states, and the
policy network the RL algorithm will train (the same ``MlpPolicy`` as every shipped agent) is fit
to the expert's actions on them:

- PPO (``loss: nll``): maximize log π(a*|s) of the expert action under the policy's Gaussian
  (``policy.evaluate_actions``), which fits the mean and shrinks the standard deviation together;
- SAC or ``loss: mse``: squared error between the deterministic action (the mean; SAC's squashed
  mean) and a*.

DAgger (Ross et al. 2011) then corrects the compounding error of cloning: each round runs
``dagger_episodes`` episodes of the β-mixture π_i = β_i π* + (1 − β_i) π̂_i, mixed per episode
(an episode is the expert's with probability β_i = ``beta`` · ``beta_decay``^i, else the network's,
so no expert solve sits inside the network's rollout loop), asks the expert for its action on every
state the network visited (on worker processes, cached on disk), aggregates and refits. A state or
episode the expert failed on is left out and counted, never labelled with a fallback's action.

The `imitation` package implements the same algorithms but pins gymnasium 0.29 and SB3 2.2, older
than this project's; this module is the small loop on SB3's policy API instead.

Written into ``<run>/pretrained/``: ``final_model.zip`` + ``vecnormalize.pkl`` (the imitation policy
before any RL: ``towfish evaluate --policy <run>/pretrained@final``), ``config.yaml`` and
``pretrain.json`` (labels, exclusions, losses, the network's J per DAgger round).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from towfish_agents.common.config import ConfigError, PretrainConfig, TrainConfig
from towfish_agents.common.residual import base_controller, residual_action
from towfish_agents.evaluation.scenarios import Scenario
from towfish_agents.training.experts import ExpertEpisode, expert_episodes, expert_labels

PRETRAINED_DIR = "pretrained"
"""Subfolder of a run holding the imitation policy (a run folder of its own for ``towfish evaluate``)."""


def training_scenario(cfg: TrainConfig) -> Scenario:
    """The training env of ``cfg`` as a :class:`Scenario` (speed fixed, a range or None: drawn per episode)."""
    kwargs = cfg.env_kwargs()
    speed = kwargs.pop("speed", None)
    actuators = kwargs.pop("actuators", "both")
    return Scenario(
        id="train",
        description=f"training env of the config ({cfg.algo})",
        speed=speed,
        reset_options={},
        env_kwargs=kwargs,
        seeds=(),
        settling=False,
        actuators=(actuators,),
        controllers=("lqr", "learned"),
    )


class NetworkPolicy:
    """An SB3 model's policy on raw observations through its VecNormalize statistics (deterministic);
    with a ``base`` controller, the residual policy ``clip(a_base + scale · a_net, −1, 1)``."""

    def __init__(self, model: Any, vec_normalize: Any | None, base: Any | None = None, scale: float = 1.0) -> None:
        self.model, self.vec_normalize, self.base, self.scale = model, vec_normalize, base, float(scale)

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        raw = np.asarray(obs, dtype=np.float32)
        x = raw if self.vec_normalize is None else self.vec_normalize.normalize_obs(raw)
        action, state = self.model.policy.predict(x, deterministic=True)
        if self.base is None:
            return action, state
        return residual_action(self.base.predict(raw)[0], action, self.scale), state


def residual_targets(base: Any, observations: np.ndarray, actions: np.ndarray, scale: float) -> np.ndarray:
    """The network outputs that make the residual policy take the expert's ``actions``:
    ``clip((a* − a_base(obs)) / scale, −1, 1)`` (clipped where the expert leaves the residual's reach)."""
    base_actions = np.asarray(base.predict(np.asarray(observations, dtype=np.float32))[0], dtype=np.float64)
    return np.clip((np.asarray(actions, dtype=np.float64) - base_actions) / scale, -1.0, 1.0).astype(np.float32)


def run_network_episode(policy: NetworkPolicy, scenario: Scenario, seed: int, max_steps: int | None) -> ExpertEpisode:
    """One episode of the network in the raw training env (the expert's loop, with the network)."""
    env = scenario.make_env(scenario.actuators[0])
    try:
        obs, _ = env.reset(seed=int(seed), options=scenario.reset_options)
        observations, actions, rewards, terms, truncs = [obs], [], [], [], []
        while True:
            a = np.asarray(policy.predict(obs)[0], dtype=np.float32).reshape(env.action_space.shape)
            obs, reward, terminated, truncated, _ = env.step(a)
            truncated = truncated or (max_steps is not None and len(actions) + 1 >= max_steps)
            observations.append(obs)
            actions.append(a)
            rewards.append(reward)
            terms.append(terminated)
            truncs.append(truncated)
            if terminated or truncated:
                break
    finally:
        env.close()
    return ExpertEpisode(
        int(seed),
        np.asarray(observations, dtype=np.float32),
        np.asarray(actions, dtype=np.float32),
        np.asarray(rewards),
        np.asarray(terms),
        np.asarray(truncs),
    )


def fit_obs_statistics(vec_normalize: Any, observations: np.ndarray, reach: float = 0.5) -> None:
    """Set VecNormalize's observation mean, variance and count from the demonstration states.

    The variance is raised where needed so that every demonstration state lands within ``reach`` ·
    ``clip_obs`` of the mean: the initial 15° is one state per episode among hundreds near trim,
    and with the plain variance it would be clipped (at 3 m/s, to a tenth of its size), so the
    network would never see the states where the expert works hardest.
    """
    rms = vec_normalize.obs_rms
    mean = observations.mean(axis=0).astype(np.float64)
    spread = np.max(np.abs(observations - mean), axis=0) / (reach * float(vec_normalize.clip_obs))
    rms.mean = mean
    rms.var = np.maximum(observations.var(axis=0).astype(np.float64), spread**2)
    rms.count = float(observations.shape[0])


def fit_policy(
    model: Any,
    observations: np.ndarray,
    actions: np.ndarray,
    loss: str,
    epochs: int,
    batch_size: int,
    learning_rate: float,
    seed: int,
) -> list[float]:
    """Fit the model's policy to (normalized observation, expert action) pairs; mean loss per epoch.

    ``loss``: "nll" (−log π(a|s), PPO's Gaussian) or "mse" (the deterministic action). Only the
    actor's parameters move (PPO's value head gets no gradient from these losses).
    """
    import torch

    policy = model.policy
    sac = hasattr(policy, "actor") and not hasattr(policy, "evaluate_actions")
    if loss == "nll" and sac:
        raise ValueError("loss 'nll' needs PPO's Gaussian policy; use 'mse' (or 'auto') with SAC")
    params = list(policy.actor.parameters()) if sac else list(policy.parameters())
    optimizer = torch.optim.Adam(params, lr=learning_rate)
    obs_t = torch.as_tensor(observations, dtype=torch.float32, device=policy.device)
    act_t = torch.as_tensor(actions, dtype=torch.float32, device=policy.device)
    rng = np.random.default_rng(seed)
    policy.set_training_mode(True)
    history = []
    n = obs_t.shape[0]
    for _ in range(epochs):
        perm = torch.as_tensor(rng.permutation(n), device=policy.device)
        total = 0.0
        for start in range(0, n, batch_size):
            idx = perm[start : start + batch_size]
            if sac:
                pred = policy.actor(obs_t[idx], deterministic=True)
                value = torch.mean((pred - act_t[idx]) ** 2)
            elif loss == "nll":
                if getattr(policy, "use_sde", False):
                    policy.reset_noise(idx.numel())
                _, log_prob, _ = policy.evaluate_actions(obs_t[idx], act_t[idx])
                value = -log_prob.mean()
            else:
                pred = policy.get_distribution(obs_t[idx]).get_actions(deterministic=True)
                value = torch.mean((pred - act_t[idx]) ** 2)
            optimizer.zero_grad()
            value.backward()
            optimizer.step()
            total += float(value.detach()) * idx.numel()
        history.append(total / n)
    policy.set_training_mode(False)
    return history


def _pairs(episodes: list[ExpertEpisode]) -> tuple[np.ndarray, np.ndarray]:
    obs = np.concatenate([e.observations[:-1] for e in episodes])
    act = np.concatenate([e.actions for e in episodes])
    return obs, act


def pretrain(model: Any, venv: Any, cfg: TrainConfig, run_dir: Path, log: Any = print) -> dict[str, Any]:
    """Behaviour cloning (+ DAgger) of ``cfg.pretrain``'s expert into ``model.policy``; sets the
    VecNormalize observation statistics of ``venv`` (if it normalizes observations). Returns the report."""
    from stable_baselines3.common.vec_env import VecNormalize

    from towfish_agents.common.callbacks import save_model_and_stats
    from towfish_agents.common.run_folder import write_text_atomic

    p: PretrainConfig = cfg.pretrain
    spec = p.expert_spec(cfg.env.actuators)
    scenario = training_scenario(cfg)
    cache = Path(p.cache_dir) if p.cache_dir is not None else run_dir / "expert_cache"
    loss = p.loss if p.loss != "auto" else ("nll" if cfg.algo == "ppo" else "mse")
    vec_normalize = venv if isinstance(venv, VecNormalize) and venv.norm_obs else None
    t0 = time.perf_counter()
    report: dict[str, Any] = {"expert": spec, "method": p.method, "loss": loss, "rounds": []}

    seeds = list(range(p.seed_start, p.seed_start + p.demo_episodes))
    demos = expert_episodes(spec, [(scenario, s) for s in seeds], p.workers, cache, p.episode_steps, p.scheduler)
    failed = [{"seed": e.seed, "error": e.error} for e in demos if e.error is not None]
    demos = [e for e in demos if e.error is None]
    if not demos:
        raise ConfigError(f"pretrain: the expert {spec} failed on all {len(seeds)} demonstration episodes")
    obs, act = _pairs(demos)
    if vec_normalize is not None:
        fit_obs_statistics(vec_normalize, np.concatenate([e.observations for e in demos]))
    norm = vec_normalize.normalize_obs if vec_normalize is not None else (lambda x: x)
    base = None
    if cfg.residual is not None:
        base = base_controller(cfg.env_kwargs(), cfg.residual.controller, cfg.residual.variant)
        report["residual_scale"] = float(cfg.residual.scale)

    def targets(o: np.ndarray, a: np.ndarray) -> np.ndarray:
        return a if base is None else residual_targets(base, o, a, float(cfg.residual.scale))

    history = fit_policy(model, norm(obs), targets(obs, act), loss, p.epochs, p.batch_size, p.learning_rate, cfg.seed)
    report.update(
        demo_episodes=len(demos),
        demo_excluded=len(failed),
        demo_failures=failed,
        demo_labels=int(obs.shape[0]),
        expert_J_mean=float(np.mean([e.cost for e in demos])),
        bc_loss=history,
    )
    log(f"pretrain: BC on {obs.shape[0]} labels of {spec} ({len(failed)} episodes excluded), loss {history[-1]:.4f}")

    rounds = p.dagger_iterations if p.method == "dagger" else 0
    rng = np.random.default_rng(cfg.seed)
    network = NetworkPolicy(model, vec_normalize, base, 1.0 if base is None else float(cfg.residual.scale))
    next_seed = p.seed_start + p.demo_episodes
    for r in range(rounds):
        beta = p.beta * p.beta_decay**r
        seeds = list(range(next_seed, next_seed + p.dagger_episodes))
        next_seed += p.dagger_episodes
        by_expert = [s for s in seeds if rng.random() < beta]
        mine = [run_network_episode(network, scenario, s, p.episode_steps) for s in seeds if s not in by_expert]
        labels = expert_labels(spec, [(scenario, e.observations[:-1]) for e in mine], p.workers, cache, p.scheduler)
        new_obs, new_act, excluded = [], [], 0
        for e, (a, bad) in zip(mine, labels, strict=True):
            new_obs.append(e.observations[:-1][~bad])
            new_act.append(a[~bad])
            excluded += int(bad.sum())
        expert_eps = expert_episodes(
            spec, [(scenario, s) for s in by_expert], p.workers, cache, p.episode_steps, p.scheduler
        )
        for e in expert_eps:
            if e.error is None:
                new_obs.append(e.observations[:-1])
                new_act.append(e.actions)
        obs = np.concatenate([obs, *new_obs])
        act = np.concatenate([act, *new_act])
        history = fit_policy(
            model, norm(obs), targets(obs, act), loss, p.epochs, p.batch_size, p.learning_rate, cfg.seed + r + 1
        )
        row = {
            "round": r + 1,
            "beta": beta,
            "network_episodes": len(mine),
            "expert_episodes": len(by_expert),
            "expert_episodes_excluded": sum(e.error is not None for e in expert_eps),
            "labels_total": int(obs.shape[0]),
            "states_excluded": excluded,
            "network_J_mean": float(np.mean([e.cost for e in mine])) if mine else math.nan,
            "loss": history[-1],
        }
        report["rounds"].append(row)
        log(
            f"pretrain: DAgger round {r + 1}/{rounds} (β {beta:.2f}): {row['labels_total']} labels, "
            f"{excluded} states excluded, network J {row['network_J_mean']:.3f}, loss {history[-1]:.4f}"
        )
    report["wall_time_s"] = time.perf_counter() - t0
    out = run_dir / PRETRAINED_DIR
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "config.yaml", yaml.safe_dump(cfg.to_yaml_dict(), sort_keys=False))
    save_model_and_stats(model, out / "final_model.zip", out / "vecnormalize.pkl")
    write_text_atomic(out / "pretrain.json", json.dumps(report, indent=1, default=float) + "\n")
    return report


__all__ = [
    "PRETRAINED_DIR",
    "NetworkPolicy",
    "fit_obs_statistics",
    "fit_policy",
    "pretrain",
    "residual_targets",
    "run_network_episode",
    "training_scenario",
]
