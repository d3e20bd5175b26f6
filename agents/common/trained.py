"""Load trained runs as controllers that act on the raw TowFish-v0 observation.

    policy = load_trained("runs/ppo_sampling")            # best_model.zip, else final_model.zip
    action, _ = policy.predict(obs)  # obs from gym.make("TowFish-v0", **policy.env_kwargs)

A run folder (``towfish train``) or a shipped agent folder (``agents/pretrained/<name>/``: only
``config.yaml``, a model zip and its VecNormalize pickle) both work. The frozen VecNormalize
observation statistics are applied here, so no training env is needed.

:func:`ship_pretrained` copies a run into ``agents/pretrained/<name>/`` (what
``pretrained:<name>`` policy specs load); :func:`available_pretrained` lists them.

A run trained with a ``residual:`` section (:mod:`towfish_agents.common.residual`) is replayed as in training:
``predict`` returns ``clip(a_lqr(obs) + scale * a_rl, -1, 1)`` with the same LQR design. On the LQI
(``variant: integral[-aw]``) the policy is stateful: the base's integrators are part of its recurrent state.
"""

from __future__ import annotations

import pickle
import warnings
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

__all__ = ["MODEL_FILES", "TrainedPolicy", "available_pretrained", "load_trained", "pretrained_dir", "ship_pretrained"]

MODEL_FILES = {
    "best": ("best_model.zip", "best_vecnormalize.pkl"),
    "final": ("final_model.zip", "vecnormalize.pkl"),
}
"""Checkpoint -> (model zip, VecNormalize pickle) as ``towfish train`` writes them."""


class TrainedPolicy:
    """A trained SB3 agent with its frozen observation normalization.

    Attributes: ``name`` (the run folder's name; ``"<algo>+lqr:<folder>"`` for a residual
    agent), ``algo`` (``"ppo"``/``"sac"``/``"sbx_sac"``, ...), ``env_kwargs`` (for ``gym.make("TowFish-v0",
    **env_kwargs)``; a TowFish3D-v0 agent's for ``gym.make("TowFish3D-v0", **env_kwargs)``),
    ``actuators``, ``config`` (the resolved training config), ``model`` (the SB3 or SBX
    model), ``model_path``, ``stats_path`` (its VecNormalize pickle, or None), and for a residual
    agent ``base`` (the fixed controller whose action the network corrects) and ``residual_scale``
    (both None otherwise).

    ``env_id`` and ``train_env_kwargs``: the env it was trained on and the ``gym.make`` kwargs
    (a shipped agent's ``provenance.yaml``, else derived from the config:
    :func:`towfish_agents.common.config.training_env`); :meth:`make_env` builds it, and
    :meth:`env_warning` says when another env is not the one it was trained for.
    """

    def __init__(
        self,
        model: Any,
        config: dict[str, Any],
        name: str,
        model_path: Path,
        obs_mean: np.ndarray | None = None,
        obs_var: np.ndarray | None = None,
        clip_obs: float = 10.0,
        epsilon: float = 1e-8,
        base: Any = None,
        residual_scale: float | np.ndarray | None = None,
        stats_path: Path | None = None,
        env: tuple[str, dict[str, Any]] | None = None,
        integral: Any = None,
    ) -> None:
        if (base is None) != (residual_scale is None):
            raise ValueError("a residual policy needs both base and residual_scale")
        self.model = model
        self.config = config
        self.name = name
        self.model_path = model_path
        self.stats_path = stats_path
        self.algo: str = config["algo"]
        from towfish_agents.common.config import nominal_env, training_env  # lazy: pydantic only once loaded

        nominal_id, nominal_kwargs = nominal_env(config)
        self.env_kwargs: dict[str, Any] = dict(nominal_kwargs)
        if isinstance(self.env_kwargs.get("speed"), list):
            self.env_kwargs["speed"] = tuple(self.env_kwargs["speed"])
        self.actuators: str = self.env_kwargs.get("actuators", "all" if nominal_id == "TowFish3D-v0" else "both")
        self._mean = None if obs_mean is None else np.asarray(obs_mean, dtype=np.float64)
        self._std = None if obs_var is None else np.sqrt(np.asarray(obs_var, dtype=np.float64) + epsilon)
        self._clip = float(clip_obs)
        self.base = base
        self.residual_scale = residual_scale
        self.integral = integral
        self.base_stateful = bool(getattr(base, "stateful", False))  # the LQI's integrators
        # The error integrals and a stateful base's state are per-episode state (the rollout passes it).
        self.stateful = integral is not None or self.base_stateful
        self.env_id, self.train_env_kwargs = training_env(config) if env is None else env
        self._actor64 = _float64_actor(model)

    def make_env(self, **overrides: Any):
        """``gym.make`` of the env this agent was trained on (``overrides`` replace kwargs, e.g. ``speed``)."""
        import gymnasium as gym

        import towfish_env  # noqa: F401  (registers the envs)

        kwargs = {**self.train_env_kwargs, **overrides}
        if isinstance(kwargs.get("speed"), list):
            kwargs["speed"] = tuple(kwargs["speed"])
        if isinstance(kwargs.get("randomize"), dict):
            kwargs["randomize"] = {k: tuple(v) for k, v in kwargs["randomize"].items()}
        return gym.make(self.env_id, **kwargs)

    def env_warning(self, env: Any) -> str | None:
        """Why ``env`` is not the env this agent was trained for (a sea vs calm water), or None."""
        spec = getattr(env, "spec", None)
        here = getattr(spec, "id", None)
        if here is None:
            return None
        trained_waves, here_waves = self.env_id.startswith("TowFishWaves"), here.startswith("TowFishWaves")
        if trained_waves and not here_waves:
            return f"{self.name} was trained in a sea ({self.env_id}) and runs here in calm water ({here})"
        if here_waves and not trained_waves:
            return f"{self.name} was trained in calm water ({self.env_id}) and runs here in a sea ({here})"
        return None

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """The observation as the network saw it in training (VecNormalize, frozen)."""
        return self._normalize64(obs).astype(np.float32)

    def _normalize64(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32).astype(np.float64)
        if self._mean is None:
            return obs
        return np.clip((obs - self._mean) / self._std, -self._clip, self._clip)

    def network_action(self, obs: np.ndarray) -> np.ndarray:
        """The network's deterministic action for raw observation(s), computed in float64.

        SB3's ``predict`` runs the float32 network; which float32 kernel the BLAS library picks
        (CPU, ``MKL_CBWR``, batch size, memory alignment) changes the last bit of an action, and a
        bang-bang pure-RL agent amplifies that into a different episode (docs/results.md,
        "Reproducing the tables"). In float64 the rounding differences stay far below what
        changes an episode.
        Falls back to SB3's float32 ``predict`` for networks :func:`_float64_actor` does not know.
        """
        if self._actor64 is None:
            return np.asarray(self.model.predict(self.normalize_obs(obs), deterministic=True)[0], dtype=np.float32)
        import torch

        x = self._normalize64(obs)
        with torch.inference_mode():
            action = self._actor64(torch.from_numpy(x.reshape(-1, x.shape[-1]))).numpy()
        return action.reshape(*x.shape[:-1], action.shape[-1]).astype(np.float32)

    def predict(
        self,
        obs: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Action in [-1, 1] for a raw observation (n_obs,) or a batch (n, n_obs) of the env it was
        trained on (TowFish-v0: 9 values); SB3's signature.

        An agent trained with ``integral_obs`` or on a stateful base (the LQI) is stateful (``stateful``):
        ``state`` is what the previous call returned, per row the (2,) error integral ξ of
        :class:`towfish_agents.common.integral_obs.IntegralState` (with ``integral_obs``) followed by the
        base's state (the LQI's integrals); ``episode_start`` restarts both per row (None and None: a fresh
        episode), and the next state is returned. The network sees the observation with ξ appended and the
        base steps its integrators, as in training (:class:`towfish_agents.common.residual.ResidualVecEnv`)."""
        obs = np.asarray(obs)
        n_net = self.model.observation_space.shape[0]
        n_obs = n_net - 2 if self.integral is not None else n_net
        if obs.shape[-1:] != (n_obs,) or obs.ndim not in (1, 2):
            raise ValueError(f"obs must have shape ({n_obs},) or (n, {n_obs}) (raw env observation), got {obs.shape}")
        n_rows = 1 if obs.ndim == 1 else obs.shape[0]
        n_xi = 2 if self.integral is not None else 0
        if state is not None:
            state = np.asarray(state, dtype=np.float64).reshape(n_rows, -1)
        parts = []
        net_obs = obs
        if self.integral is not None:
            net_obs, xi = self.integral.augment(obs, None if state is None else state[:, :n_xi], episode_start)
            parts.append(np.asarray(xi).reshape(n_rows, n_xi))
        if deterministic:
            action = self.network_action(net_obs)
        else:
            action, _ = self.model.predict(self.normalize_obs(net_obs), deterministic=False)
        if self.base is not None:  # the env action of towfish_agents.common.residual.ResidualVecEnv
            from towfish_agents.common.residual import residual_action

            if self.base_stateful:
                fresh = state is None  # a fresh episode: the base restarts, whatever it kept from earlier calls
                starts = np.ones(n_rows, dtype=bool) if fresh else episode_start
                base_action, base_state = self.base.predict(
                    obs, state=None if fresh else state[:, n_xi:], episode_start=starts
                )
                parts.append(np.asarray(base_state, dtype=np.float64).reshape(n_rows, -1))
            else:
                base_action = self.base.predict(obs)[0]
            action = residual_action(base_action, action, self.residual_scale, obs)
        next_state = None
        if parts:
            next_state = np.concatenate(parts, axis=1)
            if obs.ndim == 1:
                next_state = next_state[0]
        return np.asarray(action, dtype=np.float32), next_state

    def __repr__(self) -> str:
        model = self.model_path.name
        return f"TrainedPolicy(name={self.name!r}, algo={self.algo!r}, actuators={self.actuators!r}, model={model!r})"


def _float64_actor(model: Any) -> Any:
    """A float64 copy of the deterministic actor of an SB3 PPO/SAC MLP policy (normalized obs ->
    action in the action space), or None for a network of another shape.

    PPO: ``action_net(mlp_extractor.forward_actor(obs))`` clipped to the action space (SB3's
    ``predict``; with gSDE too, the deterministic action is the mean). SAC: ``tanh(mu(latent_pi(obs)))``
    rescaled to the action space; SBX's SAC/TQC (flax): the same, from the actor's Dense layers
    (:func:`_sbx_layers`). Checked against the model's float32 ``predict`` on probe observations.
    """
    import copy

    import torch
    from stable_baselines3.common.torch_layers import FlattenExtractor

    policy = getattr(model, "policy", None)
    space = getattr(model, "action_space", None)
    if policy is None or space is None or not hasattr(space, "low"):
        return None
    low = torch.as_tensor(np.asarray(space.low, dtype=np.float64))
    high = torch.as_tensor(np.asarray(space.high, dtype=np.float64))
    actor = getattr(policy, "actor", None)
    if hasattr(policy, "actor_state"):  # SBX (JAX)
        layers = _sbx_layers(policy)
        if layers is None:
            return None
        latent, mu = layers

        def act(obs: Any) -> Any:
            return low + 0.5 * (torch.tanh(mu(latent(obs.flatten(1)))) + 1.0) * (high - low)

    elif actor is not None and hasattr(actor, "latent_pi") and hasattr(actor, "mu") and not actor.use_sde:
        if not isinstance(actor.features_extractor, FlattenExtractor):
            return None
        latent, mu = copy.deepcopy(actor.latent_pi).double(), copy.deepcopy(actor.mu).double()

        def act(obs: Any) -> Any:
            return low + 0.5 * (torch.tanh(mu(latent(obs.flatten(1)))) + 1.0) * (high - low)

    elif hasattr(policy, "mlp_extractor") and hasattr(policy, "action_net") and not policy.squash_output:
        if not isinstance(policy.pi_features_extractor, FlattenExtractor):
            return None
        net = copy.deepcopy(policy.mlp_extractor.policy_net).double()
        head = copy.deepcopy(policy.action_net).double()

        def act(obs: Any) -> Any:
            return torch.clamp(head(net(obs.flatten(1))), low, high)

    else:
        return None
    n_obs = int(np.prod(model.observation_space.shape))
    probe = np.random.default_rng(0).standard_normal((8, n_obs))
    with torch.inference_mode():
        ours = act(torch.from_numpy(probe)).numpy()
    theirs = model.predict(probe.astype(np.float32), deterministic=True)[0]
    if ours.shape != np.shape(theirs) or not np.allclose(ours, theirs, atol=1e-4):
        warnings.warn("float64 actor does not match SB3's predict; using SB3's float32 predict", stacklevel=3)
        return None
    return act


def _sbx_layers(policy: Any) -> tuple[Any, Any] | None:
    """float64 torch copies ``(latent_pi, mu)`` of an SBX SAC/TQC actor (``SquashedGaussianActor``: Dense layers
    with the activation, then the mean layer; its deterministic action is tanh of the mean), or None for
    another network (CrossQ's batch renormalization, Simba's residual blocks)."""
    import functools

    import torch
    import torch.nn.functional as F

    actor = policy.actor
    if type(actor).__name__ != "SquashedGaussianActor":
        return None
    params = policy.actor_state.params.get("params", {})
    n_hidden = len(actor.net_arch)
    if sorted(params) != sorted(f"Dense_{i}" for i in range(n_hidden + 2)):  # hidden, mean, log_std
        return None
    fn = actor.activation_fn
    name, keywords = getattr(fn, "__name__", None), {}
    if isinstance(fn, functools.partial):
        name, keywords = getattr(fn.func, "__name__", None), dict(fn.keywords)
    exact_gelu = keywords.pop("approximate", True) is False
    torch_fn = {
        "relu": torch.relu,
        "tanh": torch.tanh,
        "elu": F.elu,
        "leaky_relu": F.leaky_relu,
        "silu": F.silu,
        "gelu": functools.partial(F.gelu, approximate="none" if exact_gelu else "tanh"),
    }.get(name)
    if torch_fn is None or keywords:
        return None

    def dense(i: int) -> Any:
        layer = torch.nn.Linear(*np.shape(params[f"Dense_{i}"]["kernel"]), dtype=torch.float64)
        with torch.no_grad():
            layer.weight.copy_(torch.as_tensor(np.asarray(params[f"Dense_{i}"]["kernel"], dtype=np.float64).T))
            layer.bias.copy_(torch.as_tensor(np.asarray(params[f"Dense_{i}"]["bias"], dtype=np.float64)))
        return layer.requires_grad_(False)

    class _Activation(torch.nn.Module):
        def forward(self, x: Any) -> Any:
            return torch_fn(x)

    hidden = [module for i in range(n_hidden) for module in (dense(i), _Activation())]
    return torch.nn.Sequential(*hidden), dense(n_hidden)


def _read_obs_stats(path: Path) -> tuple[np.ndarray | None, np.ndarray | None, float, float]:
    # A VecNormalize pickle unpickles without its venv (SB3 drops it in __getstate__).
    with open(path, "rb") as f:
        vec_normalize = pickle.load(f)
    if not getattr(vec_normalize, "norm_obs", True):
        return None, None, 10.0, 1e-8
    rms = vec_normalize.obs_rms
    return rms.mean, rms.var, float(vec_normalize.clip_obs), float(vec_normalize.epsilon)


def load_trained(run_dir: str | Path, which: Literal["best", "final"] = "best") -> TrainedPolicy:
    """Load a run folder or a shipped agent folder as a :class:`TrainedPolicy`.

    ``which="best"`` takes ``best_model.zip`` (+ ``best_vecnormalize.pkl``) and falls back to
    ``final_model.zip`` (+ ``vecnormalize.pkl``) when there is no best model. A model that does
    not match the statistics beside it (a training killed between writing the two) is never
    paired with them: the final model is replaced by the checkpoint of the same step, which is
    the same state; a best model by the final one (with a warning).
    """
    if which not in MODEL_FILES:
        raise ValueError(f"which={which!r} is not allowed; choose 'best' or 'final'")
    run_dir = Path(run_dir)
    config_path = run_dir / "config.yaml"
    if not config_path.is_file():
        raise FileNotFoundError(f"{run_dir} is not a trained run: no config.yaml")
    from towfish_agents.common.config import read_yaml  # lazy: pydantic only once a run is loaded
    from towfish_agents.common.run_folder import checkpoint_pair, stats_match, zip_timesteps

    config = read_yaml(config_path)  # a key given twice is a ConfigError, not "last wins"
    from towfish_agents.common.algos import ALGOS, algo_class

    if not isinstance(config, dict) or config.get("algo") not in ALGOS:
        raise ValueError(f"{config_path}: 'algo' must be one of {list(ALGOS)}")
    env = _provenance_env(run_dir)

    normalize = config.get("normalize")
    normalized = bool(normalize) and (normalize is True or normalize.get("norm_obs", True))
    order = [which, "final"] if which == "best" else ["final"]
    model_path = stats_path = None
    for kind in order:
        model_name, stats_name = MODEL_FILES[kind]
        candidate, candidate_stats = run_dir / model_name, run_dir / stats_name
        if not candidate.is_file():
            continue
        if not normalized or not candidate_stats.is_file() or stats_match(candidate, candidate_stats):
            model_path, stats_path = candidate, candidate_stats
            break
        # The checkpoint at the final model's step is saved just before it: the same state.
        pair = checkpoint_pair(run_dir, zip_timesteps(candidate)) if kind == "final" else None
        if pair is not None:
            model_path, stats_path = pair
            break
        warnings.warn(
            f"{run_dir}: {model_name} was not saved with the {stats_name} beside it "
            "(a training killed between the two writes); not loading it",
            stacklevel=2,
        )
    if model_path is None:
        names = " or ".join(MODEL_FILES[k][0] for k in order)
        why = " with matching statistics" if any((run_dir / MODEL_FILES[k][0]).is_file() for k in order) else ""
        raise FileNotFoundError(f"{run_dir}: no {names}{why}")

    stats: tuple = (None, None, 10.0, 1e-8)
    if normalized:
        if not stats_path.is_file():
            raise FileNotFoundError(
                f"{run_dir}: {model_name} was trained with normalized observations but {stats_name} is missing"
            )
        stats = _read_obs_stats(stats_path)

    import torch

    torch.set_num_threads(1)  # inference on a 9-input MLP: extra threads only cost
    algo = algo_class(config["algo"])  # an SBX run without sbx-rl installed: ImportError naming the extra
    # Schedules are only needed to keep training; replacing them avoids unpickling closures
    # across Python/SB3 versions (rl-zoo's enjoy.py does the same).
    custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    model = algo.load(model_path, device="cpu", custom_objects=custom)
    integral = _integral_state(config)
    residual = config.get("residual")
    if not residual:
        return TrainedPolicy(
            model, config, run_dir.name, model_path, *stats, stats_path=stats_path, env=env, integral=integral
        )
    from towfish_agents.common.config import ResidualConfig, nominal_env
    from towfish_agents.common.residual import base_controller, residual_scale

    residual = ResidualConfig.model_validate({} if residual is True else residual)
    nominal_id, env_kwargs = nominal_env(config)
    if isinstance(env_kwargs.get("speed"), list):
        env_kwargs["speed"] = tuple(env_kwargs["speed"])
    base = base_controller(env_kwargs, residual.controller, residual.variant, nominal_id)
    name = f"{config['algo']}+{residual.controller}:{run_dir.name}"
    return TrainedPolicy(
        model,
        config,
        name,
        model_path,
        *stats,
        base=base,
        residual_scale=residual_scale(residual.scale, int(np.prod(model.action_space.shape)), nominal_id),
        stats_path=stats_path,
        env=env,
        integral=integral,
    )


def _integral_state(config: dict[str, Any]) -> Any:
    """The :class:`IntegralState` of a config's ``integral_obs`` section (None without one), with the env's dt."""
    section = config.get("integral_obs")
    if not section:
        return None
    from towfish_agents.common.config import IntegralObsConfig
    from towfish_agents.common.integral_obs import IntegralState

    limits = IntegralObsConfig.model_validate({} if section is True else section)
    dt = (config.get("env") or {}).get("dt") or _default_dt()
    return IntegralState(dt, **limits.model_dump())


def _default_dt() -> float:
    import inspect

    from towfish_env.envs.towfish_v0 import TowFishEnv

    return float(inspect.signature(TowFishEnv.__init__).parameters["dt"].default)


def _provenance_env(run_dir: Path) -> tuple[str, dict[str, Any]] | None:
    """``(env_id, env_kwargs)`` from a shipped agent's ``provenance.yaml`` (None without one)."""
    path = run_dir / "provenance.yaml"
    if not path.is_file():
        return None
    provenance = yaml.safe_load(path.read_text()) or {}
    if "env_id" not in provenance:
        return None
    return str(provenance["env_id"]), dict(provenance.get("env_kwargs") or {})


def pretrained_dir() -> Path:
    """The folder of shipped agents (package data)."""
    return Path(str(resources.files("towfish_agents") / "pretrained"))


def available_pretrained() -> list[str]:
    """Names usable as ``pretrained:<name>``."""
    root = pretrained_dir()
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / "config.yaml").is_file())


def ship_pretrained(run_dir: str | Path, name: str, which: str = "best", root: Path | None = None) -> Path:
    """Copy a ``towfish train`` run into ``agents/pretrained/<name>/`` as a small shipped agent.

    Keeps config.yaml, the chosen model zip (``which``: "best" or "final") with its VecNormalize
    pickle, and writes ``provenance.yaml`` (source run, training summary). The optimizer moments
    are dropped from the zip (inference does not need them; they are 2/3 of its size); the
    shipped model is checked to predict exactly like the original.
    """
    import json
    import shutil

    import torch

    from towfish_agents.common.run_folder import stamp_pair

    run_dir = Path(run_dir)
    original = load_trained(run_dir, which=which)
    kind = "best" if original.model_path.name == MODEL_FILES["best"][0] else "final"
    model_name, stats_name = MODEL_FILES[kind]
    dest = (root or pretrained_dir()) / name
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    shutil.copy2(run_dir / "config.yaml", dest / "config.yaml")
    if original.stats_path is not None and original.stats_path.is_file():
        shutil.copy2(original.stats_path, dest / stats_name)  # the statistics load_trained paired with it
    model = original.model
    for attr in ("actor", "critic", "policy"):
        optimizer = getattr(getattr(model, attr, None), "optimizer", None)
        if optimizer is not None:
            optimizer.state.clear()
    if getattr(model, "ent_coef_optimizer", None) is not None:
        model.ent_coef_optimizer.state.clear()
    model.save(dest / model_name)
    if (dest / stats_name).is_file():
        stamp_pair(dest / model_name, dest / stats_name)
    shipped = load_trained(dest, which=kind)
    n_obs = original.model.observation_space.shape[0] - (0 if original.integral is None else 2)  # raw env obs
    probe = (0.1 * np.random.default_rng(0).standard_normal((64, n_obs))).astype(np.float32)
    with torch.no_grad():
        same = np.array_equal(original.predict(probe)[0], shipped.predict(probe)[0])
    if not same:
        raise RuntimeError(f"shipped {name} does not reproduce {run_dir}'s actions")
    summary = run_dir / "summary.json"
    provenance = {
        "name": name,
        "source_run": str(run_dir),
        "checkpoint": kind,
        "algo": original.algo,
        "actuators": original.actuators,
        "env_id": original.env_id,
        "env_kwargs": original.train_env_kwargs,
        "training_summary": json.loads(summary.read_text()) if summary.is_file() else None,
    }
    (dest / "provenance.yaml").write_text(yaml.safe_dump(provenance, sort_keys=False))
    return dest
