"""Training configs: rl-baselines3-zoo style YAML, validated with pydantic before anything runs.

A config is one flat mapping, as in the zoo's ``hyperparams/*.yml`` (without the env-id level):
the zoo keys (``n_timesteps``, ``policy``, ``n_envs``, ``normalize``, ``policy_kwargs``, the
algorithm's own hyperparameters, schedules such as ``lin_3e-4``), plus ``algo`` (``ppo``,
``sac``, or with the extra ``sbx`` the JAX ``sbx_sac``, ``sbx_tqc``, ``sbx_crossq``:
:mod:`towfish_agents.common.algos`), ``seed``, an ``env:`` section of ``TowFish-v0`` keyword
arguments and the evaluation / checkpoint settings. The training env is named as rl-zoo names
it: ``env_id:`` (default TowFish-v0) and ``env_kwargs:`` (that env's own arguments on top of the ``env:`` section, which
stays the nominal TowFish-v0 model that evaluation and the residual's LQR use), and likewise
``eval_env_id:`` / ``eval_env_kwargs:`` for model selection (default: the training env). Each env
checks its own arguments: the config builds it once. Example::

    algo: ppo
    seed: 0
    n_timesteps: !!float 1e6
    policy: MlpPolicy
    n_envs: 4
    normalize: true
    learning_rate: lin_1e-3
    env:
      speed: 0.5
      actuators: both

``load_config(path)`` returns a ``PPOConfig``, ``SACConfig``, ... (all :class:`TrainConfig`);
any unknown or repeated key, wrong type or out-of-range value raises :class:`ConfigError` naming
the file, the key and what is allowed. The algorithms' keys and defaults are read from the SB3
(or SBX) classes' constructor signatures (:func:`algo_config_class`), so they follow the installed
library; an ``sbx_*`` config without ``sbx-rl`` installed is a one-line ConfigError naming the extra.

The sections (``policy_kwargs``, ``normalize``, ``residual``, ``env``) and the scalar types are
defined in :mod:`towfish_agents.common.config_sections` and re-exported here; this module holds
the top-level :class:`TrainConfig`, the SB3-derived per-algorithm classes and the loading and
error messages.
"""

from __future__ import annotations

import inspect
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    BeforeValidator,
    Field,
    ValidationError,
    create_model,
    field_validator,
    model_validator,
)

from towfish_agents.common import yaml_io
from towfish_agents.common.algos import (
    ALGOS,
    NOT_HYPERPARAMETERS,
    SBX_ALGOS,
    algo_class,
    is_sbx,
    sb3_hyperparameters,
)
from towfish_agents.common.config_sections import (
    ACTIVATIONS,  # noqa: F401 (re-exported)
    PRETRAIN_SEED_END,  # noqa: F401 (re-exported)
    Count,
    EnvConfig,
    IntegralObsConfig,
    NormalizeConfig,
    PolicyKwargs,
    PretrainConfig,
    ResidualConfig,
    Speed,
    _parse_zoo_string,
    _Strict,
    count_arg,
    format_validation_errors,
)
from towfish_agents.common.yaml_io import UniqueKeyLoader

__all__ = [
    "ALGOS",
    "CONFIG_CLASSES",  # noqa: F822 (module __getattr__)
    "NOT_HYPERPARAMETERS",
    "PROJECT_KEYS",
    "THREE_D_ENV_IDS",
    "ZOO_KEYS",
    "ConfigError",
    "EnvConfig",
    "IntegralObsConfig",
    "NormalizeConfig",
    "PPOConfig",  # noqa: F822
    "PolicyKwargs",
    "PretrainConfig",
    "ResidualConfig",
    "SACConfig",  # noqa: F822
    "TrainConfig",
    "UniqueKeyLoader",
    "algo_config_class",
    "config_class",
    "count_arg",
    "load_config",
    "nominal_env",
    "parse_config",
    "read_yaml",
    "sb3_hyperparameters",
    "training_env",
]

THREE_D_ENV_IDS = ("TowFish3D-v0",)
"""The 6-DOF envs: all arguments in ``env_kwargs``, the residual on ``lqr3d``."""


class ConfigError(ValueError):
    """A training config failed validation; the message names the file, the key and what is allowed."""


# ---------------------------------------------------------------------------------------------
def _waves_kwargs(waves: Any) -> dict[str, Any]:
    if waves is None:
        return {}
    return {"waves": dict(waves)} if isinstance(waves, dict) else {"sea_state": waves}


def training_env(config: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """The env a training config (a ``RUN/config.yaml`` dict) trains on: ``(env_id, gym.make kwargs)``.

    A config that names its env (``env_id:`` and ``env_kwargs:``) trains on that env with the env
    section and those arguments. Run folders written before configs named their env say it with
    flags: ``waves:`` -> ``TowFishWaves-v1`` with the sea arguments; ``randomize:`` -> ``TowFish-v1``
    with the coefficient ranges; else ``TowFish-v0`` (whose ``env:`` section may carry v1's
    physics flags). Values stay plain YAML types (lists, not tuples).
    """
    env = dict(config.get("env") or {})
    if config.get("env_id") is not None:
        return config["env_id"], {**env, **dict(config.get("env_kwargs") or {})}
    if config.get("waves") is not None:
        return "TowFishWaves-v1", {**env, **_waves_kwargs(config["waves"])}
    if config.get("randomize") not in (None, False):
        return "TowFish-v1", {**env, "randomize": config["randomize"]}
    return "TowFish-v0", env


def nominal_env(config: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """The env a training config's (a ``RUN/config.yaml`` dict) fixed controllers and evaluation take as its model:
    ``("TowFish-v0", env section)``, or for a TowFish3D-v0 config that env with its ``env_kwargs``."""
    if config.get("env_id") in THREE_D_ENV_IDS:
        return training_env(config)
    return "TowFish-v0", dict(config.get("env") or {})


class TrainConfig(_Strict):
    """Keys shared by every algorithm (zoo names where the zoo has one).

    The algorithm's hyperparameters are added per algorithm by :func:`algo_config_class`, from
    the SB3 constructor's own signature.
    """

    algo: str
    seed: Annotated[Count, Field(ge=0, le=2**32 - 1)] = 0
    n_timesteps: Annotated[Count, Field(ge=1, le=10**9)]
    policy: Literal["MlpPolicy"] = "MlpPolicy"
    n_envs: Annotated[Count, Field(ge=1, le=256)] = 1
    normalize: NormalizeConfig | None = None
    policy_kwargs: Annotated[PolicyKwargs | None, BeforeValidator(_parse_zoo_string)] = None
    env: EnvConfig = Field(default_factory=EnvConfig)
    residual: ResidualConfig | None = None
    integral_obs: IntegralObsConfig | None = None
    pretrain: PretrainConfig | None = None
    randomize: bool | dict[str, tuple[float, float]] = Field(
        default=False,
        description="domain randomization while training: the training envs are TowFish-v1 with this "
        "randomize= (True or {field: [low, high]}); the env section must then hold TowFish-v1's physics "
        "(towfish_v1.V1_PHYSICS, V1_LIMITS), which evaluation and the residual's LQR use as the nominal model",
    )
    waves: int | dict[str, Any] | None = Field(
        default=None,
        description="train (and select models) in TowFishWaves-v1: a sea-state code (2-8) or a dict of "
        "SeaState fields; the env section must then hold TowFish-v1's physics, the nominal model of the "
        "residual's LQR",
    )
    # ``randomize`` and ``waves`` are the deprecated spellings of these (read, mapped, and still
    # readable as attributes; a run folder's config.yaml names the env).
    env_id: str = Field(default="TowFish-v0", description="gymnasium id of the training env")
    extra_env_kwargs: dict[str, Any] = Field(
        default_factory=dict,
        alias="env_kwargs",
        description="the training env's own arguments on top of the env section (e.g. randomize, sea_state)",
    )
    eval_env_id: str | None = Field(default=None, description="gymnasium id of the model-selection env (None: env_id)")
    eval_env_kwargs: dict[str, Any] | None = Field(
        default=None, description="its own arguments on top of the env section (None: env_kwargs)"
    )
    # Evaluation and checkpoints, in total env steps (divided by n_envs for the callbacks).
    eval_freq: Annotated[Count, Field(ge=1)] = 10_000
    n_eval_episodes: Annotated[Count, Field(ge=1, le=1000)] = 5
    eval_seed: Annotated[Count, Field(ge=0, le=2**32 - 1)] = 10_000
    eval_speeds: list[Speed] | None = Field(
        default=None,
        min_length=1,
        description="model-selection episode k (counted from each evaluation's seeded reset) runs at "
        "eval_speeds[k % len] m/s (reset option speed), so every speed weighs the same number of episodes "
        "in the selected return; null: the model-selection env draws its speeds",
    )
    save_freq: Annotated[Count, Field(ge=1)] = 50_000
    device: Literal["cpu", "cuda", "auto"] = "cpu"
    torch_threads: Annotated[Count, Field(ge=1, le=64)] = 1

    ALGO_KEYS: ClassVar[tuple[str, ...]] = ()
    """Keys passed to the SB3 algorithm constructor (besides policy, policy_kwargs, seed, device)."""

    @model_validator(mode="before")
    @classmethod
    def _deprecated_env_flags(cls, data: Any) -> Any:
        """``waves: X`` -> TowFishWaves-v1 with ``sea_state: X`` (or ``waves: {...}``); ``randomize: X`` ->
        TowFish-v1 with ``randomize: X``, models selected on the nominal TowFish-v0 (as before)."""
        if not isinstance(data, dict):
            return data
        waves, randomize = data.get("waves"), data.get("randomize", False)
        if waves is None and randomize in (False, None):
            return data
        if waves is not None and randomize not in (False, None):
            raise ValueError("waves and randomize cannot be combined (TowFishWaves-v1 draws no coefficients)")
        if waves is not None:
            env_id, extra = "TowFishWaves-v1", {"waves": waves} if isinstance(waves, dict) else {"sea_state": waves}
            evaluation: dict[str, Any] = {}
            old, new = f"waves: {waves!r}", f"env_id: TowFishWaves-v1 and env_kwargs: {extra!r}"
        else:
            env_id, extra = "TowFish-v1", {"randomize": randomize}
            evaluation = {"eval_env_id": "TowFish-v0", "eval_env_kwargs": {}}
            old = f"randomize: {randomize!r}"
            new = f"env_id: TowFish-v1, env_kwargs: {extra!r}, eval_env_id: TowFish-v0, eval_env_kwargs: {{}}"
        given = {k: data[k] for k in ("env_id", "env_kwargs") if k in data}
        if given and (given.get("env_id", env_id) != env_id or given.get("env_kwargs", extra) != extra):
            raise ValueError(f"{old} contradicts {given}: name the env once, with env_id and env_kwargs")
        warnings.warn(f"{old} is deprecated; write {new}", DeprecationWarning, stacklevel=2)
        evaluation.update({k: data[k] for k in evaluation if k in data})  # an explicit eval env wins
        return {**data, "env_id": env_id, "env_kwargs": extra, **evaluation}

    @field_validator("env_id", "eval_env_id")
    @classmethod
    def _registered_env(cls, value: Any) -> Any:
        import gymnasium as gym

        import towfish_env  # noqa: F401  (registers the TowFish envs)

        if value is not None and value not in gym.registry:
            towfish = sorted(k for k in gym.registry if k.startswith("TowFish"))
            raise ValueError(f"{value!r} is not a registered gymnasium env; the TowFish envs are {towfish}")
        return value

    @model_validator(mode="before")
    @classmethod
    def _three_d_env_section(cls, data: Any) -> Any:
        """A TowFish3D-v0 config names all its env arguments in ``env_kwargs``: the ``env:`` section holds
        TowFish-v0's arguments (fins|mass|both, pitch starts), which the 6-DOF env does not take."""
        if isinstance(data, dict) and data.get("env_id") in THREE_D_ENV_IDS and data.get("env") not in (None, {}):
            raise ValueError(
                f"env: {data['env_id']} takes its arguments in env_kwargs (speed, actuators, kick_rate, ...); "
                f"the env section is TowFish-v0's, leave it out (got {data['env']!r})"
            )
        return data

    @model_validator(mode="after")
    def _three_d_consistent(self) -> TrainConfig:
        """The residual's base controller, the model-selection env and the imitation expert fit the training env."""
        three_d = self.env_id in THREE_D_ENV_IDS
        if three_d != (self.eval_env() in THREE_D_ENV_IDS):
            raise ValueError(
                f"eval_env_id {self.eval_env()!r} and env_id {self.env_id!r}: select models on the same model"
            )
        if self.residual is not None and three_d != (self.residual.controller == "lqr3d"):
            want = "lqr3d" if three_d else "lqr"
            raise ValueError(
                f"residual.controller {self.residual.controller!r} does not drive {self.env_id}; use {want!r}"
            )
        if three_d and self.pretrain is not None:
            raise ValueError(f"pretrain runs its expert on TowFish-v0; it does not take {self.env_id}")
        return self

    @model_validator(mode="after")
    def _envs_accept_their_kwargs(self) -> TrainConfig:
        """Each env checks its own arguments (built once); a v1 env needs v1 physics in the env section,
        which is the nominal model evaluation and the residual's LQR are designed on."""
        import gymnasium as gym

        for env_id, extra, key in (
            (self.env_id, self.extra_env_kwargs, "env_kwargs"),
            (self.eval_env(), self.eval_extra_kwargs(), "eval_env_kwargs"),
        ):
            if env_id in ("TowFish-v1", "TowFishWaves-v1", "TowFishWaves-v2"):
                from towfish_env.envs.towfish_v1 import V1_LIMITS, V1_PHYSICS

                env = self.env_kwargs()
                missing = {k: v for k, v in {**V1_PHYSICS, **V1_LIMITS}.items() if env.get(k) != v}
                if missing:
                    what = {"TowFishWaves-v1": "waves", "TowFishWaves-v2": "waves", "TowFish-v1": "randomize"}
                    what = what[env_id] if extra else env_id
                    raise ValueError(f"{what} needs TowFish-v1's physics in the env section ({env_id}); set {missing}")
            if env_id == "TowFish-v0" and not extra:
                continue  # the env section was built as TowFish-v0 already
            try:
                gym.make(env_id, **self.env_kwargs(), **extra).close()
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{key}: {env_id} rejects {extra}: {exc}") from None
        # The deprecated attributes, readable from either spelling.
        if self.env_id == "TowFish-v1":
            self.randomize = self.extra_env_kwargs.get("randomize", False)
        if self.env_id in ("TowFishWaves-v1", "TowFishWaves-v2"):
            self.waves = self.extra_env_kwargs.get("waves", self.extra_env_kwargs.get("sea_state"))
        return self

    def train_env_kwargs(self) -> dict[str, Any]:
        """``gym.make(cfg.env_id, **cfg.train_env_kwargs())``: the env section and the env's own arguments."""
        return {**self.env_kwargs(), **self.extra_env_kwargs}

    def eval_env(self) -> str:
        """The model-selection env id."""
        return self.env_id if self.eval_env_id is None else self.eval_env_id

    def eval_extra_kwargs(self) -> dict[str, Any]:
        """The model-selection env's own arguments (on top of the env section)."""
        return dict(self.extra_env_kwargs if self.eval_env_kwargs is None else self.eval_env_kwargs)

    @model_validator(mode="after")
    def _pretrain_plain_env(self) -> TrainConfig:
        if self.pretrain is not None:
            if self.waves is not None:
                raise ValueError("pretrain runs its expert on TowFish-v0; it does not take waves")
            if self.randomize is not False:
                raise ValueError("pretrain runs its expert on TowFish-v0; it does not take randomize")
            if self.integral_obs is not None:
                raise ValueError("pretrain clones the expert on the raw observation; it does not take integral_obs")
            from towfish_env.control.lqi import VARIANTS as LQI_VARIANTS

            if self.residual is not None and self.residual.variant in LQI_VARIANTS:
                raise ValueError(
                    f"pretrain labels a static residual base; residual.variant {self.residual.variant!r} (the LQI) "
                    "is stateful, train it without pretrain"
                )
        return self

    @model_validator(mode="after")
    def _eval_speeds_divide_episodes(self) -> TrainConfig:
        if self.eval_speeds is not None and self.n_eval_episodes % len(self.eval_speeds):
            raise ValueError(
                f"n_eval_episodes ({self.n_eval_episodes}) must be a multiple of len(eval_speeds) "
                f"({len(self.eval_speeds)}): each speed gets the same number of model-selection episodes"
            )
        return self

    def waves_kwargs(self) -> dict[str, Any]:
        """The sea arguments of TowFishWaves-v1/v2 (``sea_state`` or ``waves``), empty without waves."""
        if self.env_id not in ("TowFishWaves-v1", "TowFishWaves-v2"):
            return {}
        return {k: v for k, v in self.extra_env_kwargs.items() if k in ("sea_state", "waves")}

    def training_env(self) -> tuple[str, dict[str, Any]]:
        """The env id and ``gym.make`` kwargs this config trains on (see :func:`training_env`)."""
        return training_env(self.to_yaml_dict())

    @field_validator("normalize", "residual", "integral_obs", "pretrain", mode="before")
    @classmethod
    def _normalize_forms(cls, value: Any) -> Any:
        value = _parse_zoo_string(value) if isinstance(value, str) else value
        if value is True:
            return {}
        if value is False:
            return None
        return value

    def algo_kwargs(self) -> dict[str, Any]:
        """SB3 constructor kwargs, with schedules as zoo strings (train.py turns them into callables)."""
        out = {k: getattr(self, k) for k in self.ALGO_KEYS}
        if self.policy_kwargs is not None:
            out["policy_kwargs"] = self.policy_kwargs.model_dump(exclude_none=True)
        return out

    def env_kwargs(self) -> dict[str, Any]:
        """The env section's TowFish-v0 arguments (empty for TowFish3D-v0, which takes all of its in env_kwargs)."""
        return {} if self.env_id in THREE_D_ENV_IDS else self.env.kwargs()

    def nominal_env(self) -> tuple[str, dict[str, Any]]:
        """The env whose model the residual's base controller is designed on: TowFish-v0 with the env section,
        or TowFish3D-v0 with its own arguments (see :func:`nominal_env`)."""
        return nominal_env(self.to_yaml_dict())

    def to_yaml_dict(self) -> dict[str, Any]:
        """The resolved config as plain YAML types (what ``RUN/config.yaml`` holds)."""
        out = self.model_dump(mode="json", exclude={"env", "waves", "randomize"}, by_alias=True)
        out["env"] = {} if self.env_id in THREE_D_ENV_IDS else self.env.model_dump(mode="json", exclude_none=True)
        if out["policy_kwargs"] is not None:
            out["policy_kwargs"] = self.policy_kwargs.model_dump(mode="json", exclude_none=True)
        out["normalize"] = out["normalize"] if out["normalize"] is not None else False
        return out


ZOO_KEYS = frozenset({"n_timesteps", "policy", "n_envs", "normalize", "policy_kwargs"})
"""The rl-zoo keys of a config besides the algorithm's hyperparameters."""
PROJECT_KEYS = (frozenset(TrainConfig.model_fields) | {"env_kwargs"}) - ZOO_KEYS
"""This project's own config keys (env section, seeds, evaluation, residual, randomize, waves, ...):
not rl-zoo keys and not hyperparameters, so neither searchable nor exported to rl_zoo3."""


class _PPOChecks(TrainConfig):
    @model_validator(mode="after")
    def _batch_fits_rollout(self) -> _PPOChecks:
        rollout = self.n_steps * self.n_envs
        if self.batch_size > rollout:
            raise ValueError(f"batch_size={self.batch_size} must be <= n_steps * n_envs = {rollout}")
        return self


class _SACChecks(TrainConfig):
    @field_validator("gradient_steps", check_fields=False)
    @classmethod
    def _not_zero(cls, value: int) -> int:
        if value == 0:
            raise ValueError("gradient_steps must be >= 1, or -1 (as many as env steps)")
        return value


class _SBXChecks(_SACChecks):
    """What the JAX algorithms do not take: policy_kwargs their policy has no argument for, and the
    project's torch-only steps (imitation pretraining, the residual's zeroed action layer)."""

    @model_validator(mode="after")
    def _sbx_supported(self) -> _SBXChecks:
        if self.pretrain is not None:
            raise ValueError(f"pretrain fits a torch network; algo {self.algo!r} (JAX) does not take it")
        if self.residual is not None and self.residual.zero_init:
            raise ValueError(f"residual.zero_init zeroes a torch layer; algo {self.algo!r} (JAX) does not take it")
        if self.policy_kwargs is not None:
            given = self.policy_kwargs.model_dump(exclude_none=True)
            policy = algo_class(self.algo).policy_aliases[self.policy]
            allowed = set(inspect.signature(policy.__init__).parameters) & set(PolicyKwargs.model_fields)
            refused = sorted(set(given) - allowed)
            if refused:
                raise ValueError(
                    f"policy_kwargs {refused} are not arguments of {self.algo}'s {self.policy}; "
                    f"allowed: {sorted(allowed)}"
                )
            arch = given.get("net_arch")
            if isinstance(arch, dict) and set(arch) != {"pi", "qf"}:
                raise ValueError(
                    f"policy_kwargs.net_arch as a dict needs exactly the keys pi and qf, got {sorted(arch)}"
                )
        return self


_CHECKS: dict[str, type[TrainConfig]] = {"ppo": _PPOChecks, "sac": _SACChecks, **dict.fromkeys(SBX_ALGOS, _SBXChecks)}


def algo_config_class(algo: str, algo_cls: type | None = None) -> type[TrainConfig]:
    """The config class of ``algo`` (one of :data:`ALGOS`): :class:`TrainConfig` plus the algorithm's arguments.

    Keys and defaults are read from ``algo_cls`` (default: :func:`towfish_agents.common.algos.algo_class`,
    e.g. ``stable_baselines3.PPO``, ``sbx.SAC``); values are checked against the ranges above where
    known, else against the constructor's annotation.
    """
    if algo_cls is None:
        algo_cls = algo_class(algo)
    fields = sb3_hyperparameters(algo_cls)
    cls = create_model(
        f"{'SBX' if is_sbx(algo) else ''}{algo_cls.__name__}Config",
        __base__=_CHECKS.get(algo, TrainConfig),
        __doc__=f"``{algo}`` hyperparameters: the keyword arguments of ``{algo_cls.__module__}.{algo_cls.__name__}``.",
        algo=(Literal[algo], ...),
        **fields,
    )
    cls.ALGO_KEYS = tuple(fields)
    return cls


_CONFIG_CLASSES: dict[str, type[TrainConfig]] = {}
"""The config classes built so far, by algo name (one class per algo for the whole process)."""


def config_class(algo: str) -> type[TrainConfig]:
    """The config class of ``algo``, built on first use (ImportError naming the extra for a missing ``sbx``)."""
    cls = _CONFIG_CLASSES.get(algo)
    if cls is None:
        cls = _CONFIG_CLASSES[algo] = algo_config_class(algo)
    return cls


class _ConfigClasses(Mapping):
    """``{algo: config class}`` for :data:`ALGOS`; each class is built when first looked up, so the SB3
    algorithms need no ``sbx`` installed."""

    def __getitem__(self, algo: str) -> type[TrainConfig]:
        if algo not in ALGOS:
            raise KeyError(algo)
        return config_class(algo)

    def __iter__(self):
        return iter(ALGOS)

    def __len__(self) -> int:
        return len(ALGOS)


def __getattr__(name: str) -> Any:
    # Built on first use: reading the SB3 signatures imports torch, which `towfish --help` does not need.
    if name == "CONFIG_CLASSES":
        return _ConfigClasses()
    if name in ("PPOConfig", "SACConfig"):
        return config_class(name[:3].lower())
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def parse_config(data: Any, source: str = "<config>") -> TrainConfig:
    """Validate a config mapping; raise :class:`ConfigError` naming ``source``, the key and what is allowed."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a training config must be a YAML mapping of keys, got {type(data).__name__}")
    algo = data.get("algo")
    if algo not in ALGOS:
        raise ConfigError(f"{source}: algo: must be one of {sorted(ALGOS)} (got {algo!r})")
    try:
        cls = config_class(algo)
    except ImportError as exc:  # an sbx_* algorithm without the extra
        raise ConfigError(f"{source}: {exc}") from None
    try:
        return cls.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_errors(f"{source}: invalid training config", cls, exc)) from None


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file strictly (:func:`towfish_agents.common.yaml_io.read_yaml`); its errors as ConfigError."""
    try:
        return yaml_io.read_yaml(path)
    except yaml_io.YAMLFileError as exc:
        raise ConfigError(str(exc)) from None


def load_config(path: str | Path, **overrides: Any) -> TrainConfig:
    """Read and validate a YAML training config; ``overrides`` (e.g. ``seed=3``) replace top-level keys."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such config file")
    data = read_yaml(path)
    if isinstance(data, dict):
        data = {**data, **{k: v for k, v in overrides.items() if v is not None}}
    return parse_config(data, str(path))
