"""Augmented Random Search (Mania, Guy & Recht 2018) for linear policies on the tow-fish envs.

Two policies, both the one a PPO run with ``net_arch: {pi: []}`` replays
(:func:`towfish_agents.common.trained.load_trained`), obs_n = clip((obs - μ) / σ, -c, c), θ = [W | b]
(n_act × (n_obs + 1)):

* **a linear residual on a controller** (``residual: {controller: lqr3d | lqr}``,
  :class:`towfish_agents.common.residual.ResidualVecEnv`), θ = 0 is the controller exactly:

      a = clip(a_base(obs) + scale * clip(θ [obs_n; 1], -1, 1), -1, 1)

* **a plain linear policy** (no controller in it; from θ = 0, i.e. zero action, this is model-free RL from
  scratch):

      a = clip(θ [obs_n; 1], -1, 1)

The observation statistics (μ, σ, c) are fixed: a template run's VecNormalize pickle (:func:`read_template`),
or for a policy from scratch the statistics of seeded rollouts of uniformly random actions
(:func:`random_action_stats`) written into a template run by :func:`write_template`.

One ARS iteration (V1-t of the paper, fixed normalization): draw ``n_directions`` δ_k ~ N(0, I), evaluate
θ ± ν δ_k on the *same* batch of seeded episodes (common random numbers: the kicks of an episode are drawn from
its own generator independently of the actions, so the + and − rollouts of a seed see identical kicks), keep
the ``top_b`` directions of largest max(R+, R−) and step

    θ ← θ + α / (b σ_R) Σ_k (R+_k − R−_k) δ_k

where R is the mean undiscounted episode return (−J) over the batch and σ_R the standard deviation of the 2b
kept returns. Each batch also runs θ and a reference controller (the LQR: θ = 0 of a residual, the env's
default LQR for a policy from scratch) on the same episodes, so every iteration logs the ratio J(θ) / J(LQR)
on fresh, paired episodes.

:func:`save_run` writes θ into the template's PPO zip (``action_net``) beside the template's VecNormalize
pickle and config, the layout ``towfish evaluate --policy runs/<run>`` loads.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "ARSConfig",
    "LinearPolicyRollout",
    "LinearResidualRollout",
    "add_ars_arguments",
    "ars_config",
    "ars_update",
    "random_action_stats",
    "read_template",
    "save_run",
    "template_config",
    "train_ars",
    "write_template",
]


def ars_update(
    theta: np.ndarray,
    deltas: np.ndarray,
    r_plus: np.ndarray,
    r_minus: np.ndarray,
    step_size: float,
    top_b: int,
) -> np.ndarray:
    """θ + α / (b σ_R) Σ_{k in top b} (R+_k − R−_k) δ_k (returns are maximized).

    :param deltas: (n, *theta.shape) directions; ``r_plus``, ``r_minus`` (n,) returns of θ ± ν δ_k.
    The top ``top_b`` directions are those of largest max(R+_k, R−_k); σ_R is the standard deviation of
    their 2b returns (1 when it is 0: every return equal, no step).
    """
    r_plus, r_minus = np.asarray(r_plus, dtype=float), np.asarray(r_minus, dtype=float)
    n = deltas.shape[0]
    if r_plus.shape != (n,) or r_minus.shape != (n,):
        raise ValueError(f"r_plus and r_minus must have shape ({n},), got {r_plus.shape} and {r_minus.shape}")
    if not 1 <= top_b <= n:
        raise ValueError(f"top_b must be in [1, {n}] (the number of directions), got {top_b!r}")
    if not step_size > 0:
        raise ValueError(f"step_size must be > 0, got {step_size!r}")
    order = np.argsort(-np.maximum(r_plus, r_minus), kind="stable")[:top_b]
    kept = np.concatenate([r_plus[order], r_minus[order]])
    sigma = float(np.std(kept)) or 1.0
    step = np.tensordot(r_plus[order] - r_minus[order], deltas[order], axes=1)
    return theta + step_size / (top_b * sigma) * step


class LinearPolicyRollout:
    """Mean returns of linear policies θ (K, n_act, n_obs + 1) on seeded episodes of ``env_id``, batched.

    :param env_kwargs: the env's keyword arguments (speed, actuators, kicks, ...), one episode set.
    :param obs_mean, obs_std, clip_obs: the fixed observation normalization.
    :param env_id: ``"TowFish-v0"`` or ``"TowFish3D-v0"`` (a natively batched env: ``gym.make_vec``).
    :param base: None (the plain linear policy) or the residual's controller (``"lqr"`` on TowFish-v0,
        ``"lqr3d"`` on TowFish3D-v0; :func:`towfish_agents.common.residual.base_controller`), with ``variant``.
    :param scale: the residual's authority (``residual.scale``; unused without a base).
    :param reset_options: ``env.reset(options=...)`` of every episode.
    :param absorbing_failure: a terminated episode (a physical failure) keeps paying the reward of its last step
        before the failure for every step it did not run, as if the failure state were absorbing. Without it a
        policy can cut an expensive episode short: the failure penalty (1000) is less than what a poor but
        surviving policy pays over 600 steps (zero action from 15° at 3 m/s: J ≈ 11 000), and ARS from zero
        then learns to crash within a second. A training objective only; evaluation reports the env's J.

    ``reference`` is the controller the log compares θ with: the base (θ = 0) for a residual, else the env's
    default LQR (``lqr`` or ``lqr3d``, as ``towfish evaluate --policy lqr`` builds it).
    """

    def __init__(
        self,
        env_kwargs: dict[str, Any],
        obs_mean: np.ndarray,
        obs_std: np.ndarray,
        clip_obs: float,
        env_id: str = "TowFish-v0",
        base: str | None = None,
        variant: str | None = None,
        scale: float = 1.0,
        reset_options: dict[str, Any] | None = None,
        absorbing_failure: bool = False,
    ) -> None:
        from towfish_agents.common.residual import base_controller

        if env_id not in _ENV_CONTROLLER:
            raise ValueError(f"env_id must be one of {sorted(_ENV_CONTROLLER)}, got {env_id!r}")
        self.env_id = env_id
        self.env_kwargs = dict(env_kwargs)
        self.reset_options = dict(reset_options or {})
        self.absorbing_failure = bool(absorbing_failure)
        self.mean = np.asarray(obs_mean, dtype=np.float64)
        self.std = np.asarray(obs_std, dtype=np.float64)
        self.clip = float(clip_obs)
        self.scale = float(scale)
        self.base = None if base is None else base_controller(self.env_kwargs, base, variant, env_id)
        self.reference = self.base or base_controller(self.env_kwargs, _ENV_CONTROLLER[env_id], None, env_id)
        self._envs: dict[int, Any] = {}

    def _env(self, n: int):
        if n not in self._envs:
            import gymnasium as gym

            import towfish_env  # noqa: F401  (registers the envs)

            self._envs[n] = gym.make_vec(
                self.env_id, num_envs=n, vectorization_mode="vector_entry_point", **self.env_kwargs
            )
        return self._envs[n]

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()

    def controller_action(self, controller: Any, obs: np.ndarray) -> np.ndarray:
        """A controller's action for a batch of raw observations (TowFish3D-v0's LQR: its batch_action, one gain
        product when the rows share a speed)."""
        if self.env_id != "TowFish3D-v0":
            return controller.predict(obs)[0]
        return controller.batch_action(obs)

    def base_action(self, obs: np.ndarray) -> np.ndarray:
        """The residual's controller's action for a batch of raw observations."""
        return self.controller_action(self.base, obs)

    def network_action(self, thetas: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """clip(θ_k [obs_n; 1], -1, 1) for obs (K, M, n_obs): (K, M, n_act)."""
        x = np.asarray(obs, dtype=np.float32).astype(np.float64)
        x = np.clip((x - self.mean) / self.std, -self.clip, self.clip)
        a = np.einsum("kij,kmj->kmi", thetas[:, :, :-1], x) + thetas[:, None, :, -1]
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    def returns(
        self, thetas: np.ndarray, seeds: Sequence[int], max_steps: int | None = None, reference: bool = False
    ) -> np.ndarray:
        """Undiscounted returns (K, M): policy k on the episode reset with ``seeds[m]`` (every k sees it);
        ``max_steps`` cuts the episodes short (None: the env's 600 steps). ``reference``: one more row,
        the reference controller on the same episodes (in the same batch)."""
        from towfish_agents.common.residual import residual_action

        thetas = np.asarray(thetas, dtype=np.float64)
        k, m = thetas.shape[0], len(seeds)
        rows = (k + int(reference)) * m
        env = self._env(rows)
        obs, _ = env.reset(seed=[int(s) for _ in range(rows // m) for s in seeds], options=self.reset_options or None)
        total = np.zeros(rows)
        alive = np.ones(rows, dtype=bool)
        last = np.zeros(rows)  # the reward of the last step (absorbing_failure)
        action = np.zeros((rows, *env.single_action_space.shape), dtype=np.float32)
        n_steps = env.max_episode_steps if max_steps is None else max_steps
        for t in range(n_steps):
            net = self.network_action(thetas, obs[: k * m].reshape(k, m, -1)).reshape(k * m, -1)
            if self.base is not None:
                base = self.base_action(obs)  # every row: the reference rows' action is the base's (θ = 0)
                action[: k * m] = residual_action(base[: k * m], net, self.scale)
                action[k * m :] = base[k * m :]
            else:
                action[: k * m] = net
                if reference:
                    action[k * m :] = self.controller_action(self.reference, obs[k * m :])
            obs, reward, terminated, truncated, _ = env.step(action)
            total += np.where(alive, reward, 0.0)
            if self.absorbing_failure:
                failed = alive & terminated
                total[failed] += (n_steps - t - 1) * last[failed]
                last = np.where(alive, reward, last)
            alive &= ~(terminated | truncated)
            if not alive.any():
                break
        return total.reshape(rows // m, m)


class LinearResidualRollout(LinearPolicyRollout):
    """:class:`LinearPolicyRollout` of a linear residual on TowFish3D-v0's LQR (``lqr3d``, all actuators)."""

    def __init__(
        self,
        env_kwargs: dict[str, Any],
        obs_mean: np.ndarray,
        obs_std: np.ndarray,
        clip_obs: float,
        scale: float,
        reset_options: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(env_kwargs, obs_mean, obs_std, clip_obs, "TowFish3D-v0", "lqr3d", None, scale, reset_options)


_ENV_CONTROLLER = {"TowFish-v0": "lqr", "TowFish3D-v0": "lqr3d"}
"""The env's LQR (:func:`towfish_agents.common.residual.base_controller`'s name): the from-scratch reference."""


@dataclass
class ARSConfig:
    """ARS hyperparameters: directions per iteration, kept directions, step α, exploration ν, iterations."""

    n_directions: int = 16
    top_b: int = 8
    step_size: float = 0.01
    noise: float = 0.03
    iterations: int = 100
    seed: int = 0
    max_wall_s: float | None = None
    objective: str = "return"
    """What ARS climbs: ``"return"`` (the mean episode return −J, the paper's) or ``"log_cost"`` (minus the mean
    over the batch of log J per episode: every episode's relative change counts alike, so one failing
    episode's J of thousands does not drown the others; the log still reports the mean J)."""


def add_ars_arguments(parser: argparse.ArgumentParser, step: float, iterations: int, max_wall_s: float) -> None:
    """The ARS study scripts' shared options: :class:`ARSConfig`'s fields, the seed and the model selection
    (``--select`` every N-th checkpoint, ``--select-episodes``); ``step``, ``iterations`` and ``max_wall_s`` are
    the script's defaults."""
    parser.add_argument("--directions", type=int, default=16)
    parser.add_argument("--top", type=int, default=8)
    parser.add_argument("--step", type=float, default=step)
    parser.add_argument("--noise", type=float, default=0.03)
    parser.add_argument("--iterations", type=int, default=iterations)
    parser.add_argument("--max-wall-s", type=float, default=max_wall_s)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--select", type=int, default=0, help="model selection on every N-th checkpoint (0: train)")
    parser.add_argument("--select-episodes", type=int, default=60)


def ars_config(args: argparse.Namespace, **fields: Any) -> ARSConfig:
    """The :class:`ARSConfig` of options added by :func:`add_ars_arguments` (``fields``: the others, e.g. objective)."""
    return ARSConfig(
        n_directions=args.directions,
        top_b=args.top,
        step_size=args.step,
        noise=args.noise,
        iterations=args.iterations,
        seed=args.seed,
        max_wall_s=args.max_wall_s,
        **fields,
    )


def train_ars(
    rollouts: Sequence[tuple[LinearPolicyRollout, int]],
    theta0: np.ndarray,
    cfg: ARSConfig,
    seed_start: int,
    out_dir: Path,
    on_iteration: Callable[[int, np.ndarray], None] | None = None,
    trainable: np.ndarray | None = None,
) -> np.ndarray:
    """Run ARS from ``theta0``; ``rollouts``: (episode set, episodes per iteration) pairs, the batch.

    An episode set has ``returns(thetas, seeds)`` (K, M); one with a ``reference`` controller
    (:class:`LinearPolicyRollout`) adds that controller's row with ``reference=True``, else θ = 0 is the reference.

    Iteration i uses seeds ``seed_start + i * M_s + [0, M_s)`` of each set (fresh episodes every iteration).
    Writes ``ars_log.csv`` (per iteration: mean return of θ and of the LQR on that batch, their J ratio, the
    ± returns' spread, wall time) and ``theta.npy`` + ``checkpoints/theta_<i>.npy`` after every iteration;
    resumes from the newest checkpoint in ``out_dir``. ``on_iteration(i, θ)`` runs after each save.
    ``trainable``: a boolean mask of θ's shape; the other entries keep their ``theta0`` values (their directions
    are zeroed), e.g. a policy without bias, zero at trim.
    """
    if cfg.objective not in ("return", "log_cost"):
        raise ValueError(f"objective must be 'return' or 'log_cost', got {cfg.objective!r}")
    out_dir = Path(out_dir)
    ckpt = out_dir / "checkpoints"
    ckpt.mkdir(parents=True, exist_ok=True)
    theta = np.array(theta0, dtype=np.float64)
    mask = np.ones(theta.shape) if trainable is None else np.asarray(trainable, dtype=bool).astype(np.float64)
    if mask.shape != theta.shape:
        raise ValueError(f"trainable must have theta's shape {theta.shape}, got {mask.shape}")
    start = 0
    done = sorted(int(p.stem.split("_")[1]) for p in ckpt.glob("theta_*.npy"))
    if done:
        start = done[-1] + 1
        theta = np.load(ckpt / f"theta_{done[-1]}.npy")
    log_path = out_dir / "ars_log.csv"
    fields = ["iteration", "return_theta", "return_lqr", "j_ratio", "r_spread", "theta_norm", "wall_s"]
    new_log = not log_path.is_file()
    t0 = time.monotonic()
    with open(log_path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        if new_log:
            writer.writeheader()
        for i in range(start, cfg.iterations):
            rng = np.random.default_rng([cfg.seed, i])
            deltas = rng.standard_normal((cfg.n_directions, *theta.shape)) * mask
            plus, minus = theta[None] + cfg.noise * deltas, theta[None] - cfg.noise * deltas
            thetas = np.concatenate([plus, minus, theta[None]])
            per_set = []
            for rollout, m in rollouts:
                seeds = [seed_start + i * m + j for j in range(m)]
                if getattr(rollout, "reference", None) is not None:  # it runs its reference controller itself
                    per_set.append(rollout.returns(thetas, seeds, reference=True))
                else:  # θ = 0 is the reference
                    per_set.append(rollout.returns(np.concatenate([thetas, np.zeros_like(theta)[None]]), seeds))
            pooled = np.concatenate(per_set, axis=1)
            r = pooled.mean(axis=1)  # mean return per policy over the pooled batch
            if cfg.objective == "log_cost":
                pooled = -np.log(np.maximum(-pooled, 1e-12))
            n = cfg.n_directions
            r_plus, r_minus = pooled[:n].mean(axis=1), pooled[n : 2 * n].mean(axis=1)
            theta = ars_update(theta, deltas, r_plus, r_minus, cfg.step_size, cfg.top_b)
            np.save(ckpt / f"theta_{i}.npy", theta)
            np.save(out_dir / "theta.npy", theta)
            row = {
                "iteration": i,
                "return_theta": r[2 * n],
                "return_lqr": r[2 * n + 1],
                "j_ratio": r[2 * n] / r[2 * n + 1],
                "r_spread": float(np.std(r_plus - r_minus)),  # of the objective
                "theta_norm": float(np.linalg.norm(theta)),
                "wall_s": time.monotonic() - t0,
            }
            writer.writerow(row)
            f.flush()
            print(json.dumps({k: round(v, 6) if isinstance(v, float) else v for k, v in row.items()}), flush=True)
            if on_iteration is not None:
                on_iteration(i, theta)
            if cfg.max_wall_s is not None and time.monotonic() - t0 > cfg.max_wall_s:
                break
    return theta


def read_template(template_dir: Path) -> tuple[Any, np.ndarray, np.ndarray, float]:
    """(PPO model, μ, σ, clip) of a linear-residual PPO run's best checkpoint (``net_arch: {pi: []}``)."""
    from stable_baselines3 import PPO

    from towfish_agents.common.trained import _read_obs_stats

    custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    model = PPO.load(Path(template_dir) / "best_model.zip", device="cpu", custom_objects=custom)
    if model.policy.mlp_extractor.policy_net.__len__() != 0:
        raise ValueError(f"{template_dir}: the policy has hidden layers; ARS needs net_arch pi: [] (linear)")
    mean, var, clip, eps = _read_obs_stats(Path(template_dir) / "best_vecnormalize.pkl")
    return model, np.asarray(mean, dtype=np.float64), np.sqrt(np.asarray(var, dtype=np.float64) + eps), clip


def save_run(model: Any, theta: np.ndarray, template_dir: Path, out_dir: Path, extra: dict[str, Any]) -> None:
    """Write θ as the model's action_net and save the run: best_model.zip, best_vecnormalize.pkl, config.yaml."""
    import torch

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    net = model.policy.action_net
    with torch.no_grad():
        net.weight.copy_(torch.as_tensor(theta[:, :-1], dtype=net.weight.dtype))
        net.bias.copy_(torch.as_tensor(theta[:, -1], dtype=net.bias.dtype))
    tmp = out_dir / "best_model.tmp.zip"
    model.save(tmp)
    tmp.replace(out_dir / "best_model.zip")
    shutil.copyfile(Path(template_dir) / "best_vecnormalize.pkl", out_dir / "best_vecnormalize.pkl")
    header = (
        "# The linear policy's weights (action_net) were set by Augmented Random Search\n"
        "# (towfish_agents.training.ars, settings in ars.json), not by PPO; the keys below are the template run's\n"
        f"# ({Path(template_dir).name}): the observation statistics, residual (if any) and env the replay uses.\n"
    )
    text = (Path(template_dir) / "config.yaml").read_text()
    (out_dir / "config.yaml").write_text(text if text.startswith(header) else header + text)
    (out_dir / "ars.json").write_text(json.dumps(extra, indent=1, default=str) + "\n")


def random_action_stats(
    env_id: str,
    env_kwargs: dict[str, Any],
    seeds: Sequence[int],
    reset_options: dict[str, Any] | None = None,
    action_seed: int = 0,
    about_zero: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Observation mean and variance (float64) over episodes of uniformly random actions.

    Episode m is reset with ``seeds[m]`` and driven by actions ~ U(−1, 1) drawn each step from
    ``default_rng(action_seed)``; every observation of a running episode counts (the reset one too), so the
    statistics cover every channel an actuator excites (the applied fin angle, the mass) without a controller.
    ``about_zero``: mean 0 and the mean square as the variance, so the normalized observation is 0 where the raw
    one is (the tow-fish's observation is the error from trim; random actions shift its mean away from it, e.g.
    the surge error by their drag).
    """
    import gymnasium as gym

    import towfish_env  # noqa: F401  (registers the envs)

    if env_id not in _ENV_CONTROLLER:
        raise ValueError(f"env_id must be one of {sorted(_ENV_CONTROLLER)}, got {env_id!r}")
    n = len(seeds)
    if n < 1:
        raise ValueError("seeds must name at least one episode")
    env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **env_kwargs)
    try:
        rng = np.random.default_rng(action_seed)
        obs, _ = env.reset(seed=[int(s) for s in seeds], options=reset_options or None)
        alive = np.ones(n, dtype=bool)
        seen = []
        for _ in range(env.max_episode_steps):
            seen.append(np.asarray(obs, dtype=np.float64)[alive])
            action = rng.uniform(-1.0, 1.0, (n, *env.single_action_space.shape)).astype(np.float32)
            obs, _, terminated, truncated, _ = env.step(action)
            alive &= ~(terminated | truncated)
            if not alive.any():
                break
    finally:
        env.close()
    data = np.concatenate(seen)
    if about_zero:
        return np.zeros(data.shape[1]), np.mean(data**2, axis=0)
    return data.mean(axis=0), data.var(axis=0)


def write_template(
    out_dir: Path,
    env_id: str,
    env_kwargs: dict[str, Any],
    obs_mean: np.ndarray,
    obs_var: np.ndarray,
    clip_obs: float = 10.0,
    residual: dict[str, Any] | None = None,
    header: str = "",
) -> Path:
    """A PPO run folder with a linear actor (``net_arch: {pi: []}``, θ = 0) and the given fixed observation
    statistics: best_model.zip, best_vecnormalize.pkl and config.yaml (``header`` as its leading comment), the
    template :func:`read_template` and :func:`save_run` take. ``residual``: the config's residual section
    (None: a plain linear policy)."""
    import gymnasium as gym
    import torch
    import yaml
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import towfish_env  # noqa: F401  (registers the envs)

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    venv = VecNormalize(DummyVecEnv([lambda: gym.make(env_id, **env_kwargs)]), norm_reward=False, clip_obs=clip_obs)
    try:
        mean, var = np.asarray(obs_mean, dtype=np.float64), np.asarray(obs_var, dtype=np.float64)
        shape = venv.observation_space.shape
        if mean.shape != shape or var.shape != shape or np.any(var < 0) or not np.all(np.isfinite([mean, var])):
            raise ValueError(f"obs_mean and obs_var must be finite arrays of shape {shape} (var >= 0)")
        venv.obs_rms.mean, venv.obs_rms.var = mean, var
        policy_kwargs = {"net_arch": {"pi": [], "vf": [8]}}
        model = PPO("MlpPolicy", venv, policy_kwargs=policy_kwargs, device="cpu", n_steps=64, seed=0)
        with torch.no_grad():
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()
        model.save(out_dir / "best_model.zip")
        venv.save(out_dir / "best_vecnormalize.pkl")
    finally:
        venv.close()
    config = template_config(env_id, env_kwargs, clip_obs, residual)
    (out_dir / "config.yaml").write_text(header + yaml.safe_dump(config))
    return out_dir


def template_config(
    env_id: str, env_kwargs: dict[str, Any], clip_obs: float = 10.0, residual: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The resolved training config (:func:`towfish_agents.common.config.parse_config`) of a linear-actor template
    run: PPO with ``net_arch: {pi: [], vf: [8]}``, frozen observation normalization and the env. Its training keys
    (``n_timesteps: 1`` and SB3's defaults) were never run: ARS sets the actor's weights."""
    from towfish_agents.common.config import parse_config

    raw: dict[str, Any] = {
        "algo": "ppo",
        "n_timesteps": 1,
        "policy": "MlpPolicy",
        "normalize": {"norm_obs": True, "norm_reward": False, "clip_obs": float(clip_obs)},
        "policy_kwargs": {"net_arch": {"pi": [], "vf": [8]}},
        "residual": residual,
    }
    if env_id == "TowFish-v0":
        raw["env"] = dict(env_kwargs)
    else:
        raw.update(env_id=env_id, env_kwargs=dict(env_kwargs))
    return parse_config(raw, "ARS template").to_yaml_dict()
