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

import dataclasses
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from towfish_agents.common.config import ConfigError, PretrainConfig, TrainConfig
from towfish_agents.common.residual import base_controller, reach_at, residual_action, residual_scale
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

    def __init__(self, model: Any, vec_normalize: Any | None, base: Any | None = None, scale: Any = 1.0) -> None:
        self.model, self.vec_normalize, self.base = model, vec_normalize, base
        self.scale = residual_scale(scale, int(np.prod(model.action_space.shape)))

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        raw = np.asarray(obs, dtype=np.float32)
        x = raw if self.vec_normalize is None else self.vec_normalize.normalize_obs(raw)
        action, state = self.model.policy.predict(x, deterministic=True)
        if self.base is None:
            return action, state
        return residual_action(self.base.predict(raw)[0], action, self.scale, raw), state


def residual_targets(base: Any, observations: np.ndarray, actions: np.ndarray, scale: Any) -> np.ndarray:
    """The network outputs that make the residual policy take the expert's ``actions``:
    ``clip((a* − a_base(obs)) / scale, −1, 1)`` (clipped where the expert leaves the residual's reach);
    ``scale`` a number, one per action channel, or a speed-dependent reach (evaluated at each row's speed)."""
    observations = np.asarray(observations, dtype=np.float32)
    scale = reach_at(residual_scale(scale, np.shape(actions)[-1]), observations)
    base_actions = np.asarray(base.predict(observations)[0], dtype=np.float64)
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


def dagger_start(scenario: Scenario, seed: int, k: int, depth_m: float, pitch_deg: float) -> Scenario:
    """``scenario`` reset to a drawn initial state (``pretrain.dagger_initial``): for even ``k`` a depth
    offset b3 ~ U(−depth_m, depth_m), level; for odd ``k`` a pitch θ ~ U(−pitch_deg, pitch_deg) on
    depth; at rest otherwise. Drawn from ``seed`` alone, so the same seed starts the same episode."""
    u = float(np.random.default_rng([int(seed), 7]).uniform(-1.0, 1.0))
    state = [0.0] * 7
    if k % 2 == 0:
        state[0] = u * float(depth_m)
    else:
        state[1] = math.radians(u * float(pitch_deg))
    return dataclasses.replace(scenario, reset_options={**scenario.reset_options, "state": state})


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
    weights: np.ndarray | None = None,
    next_row: np.ndarray | None = None,
    smooth_weight: float = 0.0,
) -> list[float]:
    """Fit the model's policy to (normalized observation, expert action) pairs; mean loss per epoch.

    ``loss``: "nll" (−log π(a|s), PPO's Gaussian) or "mse" (the deterministic action). Only the
    actor's parameters move (PPO's value head gets no gradient from these losses).

    ``weights`` (mse only): one loss weight per row (mean 1), e.g. more weight at high speed.
    ``smooth_weight`` λ with ``next_row`` (mse only; the row of the next step of the same
    trajectory, −1 where there is none) adds λ · |(π(s') − π(s)) − (a*' − a*)|² over the rows that
    have one: the network's step-to-step change is fit to the expert's, so an error that flips sign
    from one step to the next (fin chatter) costs more than one that holds.
    """
    import torch

    if (weights is not None or smooth_weight > 0.0) and (
        loss != "mse" or not hasattr(model.policy, "evaluate_actions")
    ):
        raise ValueError("speed_weight and smooth_weight need loss 'mse' with PPO's policy")

    policy = model.policy
    sac = hasattr(policy, "actor") and not hasattr(policy, "evaluate_actions")
    if loss == "nll" and sac:
        raise ValueError("loss 'nll' needs PPO's Gaussian policy; use 'mse' (or 'auto') with SAC")
    params = list(policy.actor.parameters()) if sac else list(policy.parameters())
    optimizer = torch.optim.Adam(params, lr=learning_rate)
    obs_t = torch.as_tensor(observations, dtype=torch.float32, device=policy.device)
    act_t = torch.as_tensor(actions, dtype=torch.float32, device=policy.device)
    w_t = None if weights is None else torch.as_tensor(weights, dtype=torch.float32, device=policy.device)
    nxt_t = None if next_row is None else torch.as_tensor(next_row, dtype=torch.long, device=policy.device)
    if smooth_weight > 0.0 and nxt_t is None:
        raise ValueError("smooth_weight needs next_row (the trajectory order of the rows)")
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
            elif weights is None and smooth_weight == 0.0:
                pred = policy.get_distribution(obs_t[idx]).get_actions(deterministic=True)
                value = torch.mean((pred - act_t[idx]) ** 2)
            else:
                pred = policy.get_distribution(obs_t[idx]).get_actions(deterministic=True)
                err = torch.mean((pred - act_t[idx]) ** 2, dim=1)
                value = torch.mean(err if w_t is None else w_t[idx] * err)
                if smooth_weight > 0.0:
                    nxt = nxt_t[idx]
                    has = nxt >= 0
                    if bool(has.any()):
                        j, k = idx[has], nxt[has]
                        pred_next = policy.get_distribution(obs_t[k]).get_actions(deterministic=True)
                        step_err = (pred_next - pred[has]) - (act_t[k] - act_t[j])
                        value = value + smooth_weight * torch.mean(step_err**2)
            optimizer.zero_grad()
            value.backward()
            optimizer.step()
            total += float(value.detach()) * idx.numel()
        history.append(total / n)
    policy.set_training_mode(False)
    return history


LABELS_FILE = "labels.npz"
"""The aggregated (state, expert action) pairs of a pretraining, in ``<run>/pretrained/`` (``labels_from:``)."""


class LabelSet:
    """Aggregated imitation data: raw observations, the expert's actions, and each row's trajectory
    and step (so consecutive rows of one trajectory can be paired for ``smooth_weight``)."""

    def __init__(self) -> None:
        self.obs: list[np.ndarray] = []
        self.act: list[np.ndarray] = []
        self.traj: list[np.ndarray] = []
        self.step: list[np.ndarray] = []
        self.n_traj = 0
        self._keys: set[str] = set()

    def add(self, obs: np.ndarray, act: np.ndarray, step: np.ndarray | None = None) -> bool:
        """One trajectory's rows (``step``: their step numbers; default 0, 1, ...). A trajectory
        already held (the same states and actions, e.g. a demonstration that ``labels_from`` brought
        in too) is not added twice: returns False."""
        from towfish_agents.training.experts import cache_key

        key = cache_key(np.asarray(obs, dtype=np.float32), np.asarray(act, dtype=np.float32))
        if key in self._keys:
            return False
        self._keys.add(key)
        n = int(obs.shape[0])
        self.obs.append(np.asarray(obs, dtype=np.float32))
        self.act.append(np.asarray(act, dtype=np.float32))
        self.traj.append(np.full(n, self.n_traj, dtype=np.int64))
        self.step.append(np.arange(n, dtype=np.int64) if step is None else np.asarray(step, dtype=np.int64))
        self.n_traj += 1
        return True

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return (
            np.concatenate(self.obs),
            np.concatenate(self.act),
            np.concatenate(self.traj),
            np.concatenate(self.step),
        )

    def next_row(self) -> np.ndarray:
        """Index of the row of the next step of the same trajectory, −1 where there is none."""
        _, _, traj, step = self.arrays()
        nxt = np.full(traj.shape[0], -1, dtype=np.int64)
        follows = (traj[1:] == traj[:-1]) & (step[1:] == step[:-1] + 1)
        nxt[:-1][follows] = np.arange(1, traj.shape[0])[follows]
        return nxt

    def save(self, path: Path, expert: str, env: dict[str, Any]) -> None:
        from towfish_agents.training.experts import write_atomic_npz

        obs, act, traj, step = self.arrays()
        meta = json.dumps({"expert": expert, "env": _label_env(env)}, sort_keys=True)
        write_atomic_npz(path, observations=obs, actions=act, trajectory=traj, step=step, meta=np.array(meta))

    def load(self, path: Path, expert: str, env: dict[str, Any]) -> int:
        """Add the trajectories of a saved ``labels.npz``; refused (one line) if its expert or env differ."""
        with np.load(path) as z:
            meta = json.loads(str(z["meta"]))
            if meta["expert"] != expert or meta["env"] != _label_env(env):
                raise ConfigError(
                    f"pretrain.labels_from: {path} holds labels of {meta['expert']} on {meta['env']}; "
                    f"this run's expert is {expert} on {_label_env(env)}"
                )
            obs, act, traj, step = z["observations"], z["actions"], z["trajectory"], z["step"]
        for t in np.unique(traj):
            rows = traj == t
            self.add(obs[rows], act[rows], step[rows])
        return int(obs.shape[0])


def _label_env(env: dict[str, Any]) -> dict[str, Any]:
    """What an expert's label depends on besides the state: the env's settings without the speed
    (the speed is in the observation)."""
    return json.loads(json.dumps({k: v for k, v in env.items() if k != "speed"}, sort_keys=True, default=str))


def speed_weights(observations: np.ndarray, power: float) -> np.ndarray:
    """Loss weights ∝ (V / V_mid)^power, mean 1, from the speed in the observation (index 8:
    (V − V_mid) / V_half over the speed range)."""
    from towfish_env.physics.parameters import SPEED_RANGE

    lo, hi = SPEED_RANGE
    speed = 0.5 * (lo + hi) + 0.5 * (hi - lo) * np.asarray(observations, dtype=np.float64)[:, 8]
    w = (np.clip(speed, lo, hi) / (0.5 * (lo + hi))) ** float(power)
    return (w / w.mean()).astype(np.float32)


def pretrain(model: Any, venv: Any, cfg: TrainConfig, run_dir: Path, log: Any = print) -> dict[str, Any]:
    """Behaviour cloning (+ DAgger) of ``cfg.pretrain``'s expert into ``model.policy``; sets the
    VecNormalize observation statistics of ``venv`` (if it normalizes observations). Returns the report."""
    from stable_baselines3.common.vec_env import VecNormalize

    from towfish_agents.common.callbacks import save_model_and_stats
    from towfish_agents.common.run_folder import write_text_atomic

    p: PretrainConfig = cfg.pretrain
    spec = p.expert_spec(cfg.env.actuators)
    scenario = training_scenario(cfg)
    rollout_scenario = (
        scenario if p.dagger_speed is None else dataclasses.replace(scenario, speed=tuple(p.dagger_speed))
    )
    cache = Path(p.cache_dir) if p.cache_dir is not None else run_dir / "expert_cache"
    loss = p.loss if p.loss != "auto" else ("nll" if cfg.algo == "ppo" else "mse")
    vec_normalize = venv if isinstance(venv, VecNormalize) and venv.norm_obs else None
    out = run_dir / PRETRAINED_DIR
    env_settings = cfg.env_kwargs()
    t0 = time.perf_counter()
    report: dict[str, Any] = {"expert": spec, "method": p.method, "loss": loss, "rounds": []}

    data = LabelSet()
    prior = {str(path): data.load(Path(path), spec, env_settings) for path in p.labels_from}
    seeds = list(range(p.seed_start, p.seed_start + p.demo_episodes))
    demos = expert_episodes(spec, [(scenario, s) for s in seeds], p.workers, cache, p.episode_steps, p.scheduler)
    failed = [{"seed": e.seed, "error": e.error} for e in demos if e.error is not None]
    demos = [e for e in demos if e.error is None]
    if not demos:
        raise ConfigError(f"pretrain: the expert {spec} failed on all {len(seeds)} demonstration episodes")
    demo_repeats = sum(not data.add(e.observations[:-1], e.actions) for e in demos)
    if vec_normalize is not None:
        fit_obs_statistics(vec_normalize, np.concatenate([e.observations for e in demos]))
    norm = vec_normalize.normalize_obs if vec_normalize is not None else (lambda x: x)
    base = None
    if cfg.residual is not None:
        base = base_controller(env_settings, cfg.residual.controller, cfg.residual.variant)
        report["residual_scale"] = cfg.residual.scale

    def targets(o: np.ndarray, a: np.ndarray) -> np.ndarray:
        return a if base is None else residual_targets(base, o, a, cfg.residual.scale)

    def fit(seed: int) -> tuple[list[float], int]:
        obs, act, _, _ = data.arrays()
        extra: dict[str, Any] = {}
        if p.speed_weight:
            extra["weights"] = speed_weights(obs, p.speed_weight)
        if p.smooth_weight:
            extra.update(next_row=data.next_row(), smooth_weight=float(p.smooth_weight))
        history = fit_policy(
            model, norm(obs), targets(obs, act), loss, p.epochs, p.batch_size, p.learning_rate, seed, **extra
        )
        data.save(out / LABELS_FILE, spec, env_settings)
        return history, int(obs.shape[0])

    out.mkdir(parents=True, exist_ok=True)
    history, n_labels = fit(cfg.seed)
    report.update(
        labels_from=prior,
        demo_episodes_already_in_labels_from=demo_repeats,
        demo_episodes=len(demos),
        demo_excluded=len(failed),
        demo_failures=failed,
        demo_labels=int(sum(e.actions.shape[0] for e in demos)),
        expert_J_mean=float(np.mean([e.cost for e in demos])),
        bc_loss=history,
    )
    log(f"pretrain: BC on {n_labels} labels of {spec} ({len(failed)} episodes excluded), loss {history[-1]:.4f}")

    rounds = p.dagger_iterations if p.method == "dagger" else 0
    rng = np.random.default_rng(cfg.seed)
    network = NetworkPolicy(model, vec_normalize, base, 1.0 if base is None else cfg.residual.scale)
    next_seed = p.seed_start + p.demo_episodes if p.dagger_seed_start is None else p.dagger_seed_start
    for r in range(rounds):
        beta = p.beta * p.beta_decay**r
        seeds = list(range(next_seed, next_seed + p.dagger_episodes))
        next_seed += p.dagger_episodes
        by_expert = [s for s in seeds if rng.random() < beta]
        starts = {s: rollout_scenario for s in seeds}
        if p.dagger_initial is not None:
            d = p.dagger_initial
            starts = {s: dagger_start(rollout_scenario, s, k, d.depth_m, d.pitch_deg) for k, s in enumerate(seeds)}
        mine = [run_network_episode(network, starts[s], s, p.episode_steps) for s in seeds if s not in by_expert]
        labels = expert_labels(
            spec,
            [(starts[e.seed], e.observations[:-1]) for e in mine],
            p.workers,
            cache,
            p.scheduler,
        )
        excluded = 0
        for e, (a, bad) in zip(mine, labels, strict=True):
            data.add(e.observations[:-1][~bad], a[~bad], np.flatnonzero(~bad))
            excluded += int(bad.sum())
        expert_eps = expert_episodes(
            spec, [(starts[s], s) for s in by_expert], p.workers, cache, p.episode_steps, p.scheduler
        )
        for e in expert_eps:
            if e.error is None:
                data.add(e.observations[:-1], e.actions)
        history, n_labels = fit(cfg.seed + r + 1)
        row = {
            "round": r + 1,
            "beta": beta,
            "network_episodes": len(mine),
            "expert_episodes": len(by_expert),
            "expert_episodes_excluded": sum(e.error is not None for e in expert_eps),
            "labels_total": n_labels,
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
    write_text_atomic(out / "config.yaml", yaml.safe_dump(cfg.to_yaml_dict(), sort_keys=False))
    save_model_and_stats(model, out / "final_model.zip", out / "vecnormalize.pkl")
    write_text_atomic(out / "pretrain.json", json.dumps(report, indent=1, default=float) + "\n")
    return report


__all__ = [
    "LABELS_FILE",
    "PRETRAINED_DIR",
    "LabelSet",
    "NetworkPolicy",
    "dagger_start",
    "fit_obs_statistics",
    "fit_policy",
    "pretrain",
    "residual_targets",
    "run_network_episode",
    "speed_weights",
    "training_scenario",
]
