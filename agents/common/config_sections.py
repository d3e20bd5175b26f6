"""The sections of a training config and its scalar types: pydantic models checked before anything runs.

``policy_kwargs`` (:class:`PolicyKwargs`, also in the zoo's string form ``"dict(net_arch=[64, 64])"``),
``normalize`` (:class:`NormalizeConfig`), ``residual`` (:class:`ResidualConfig`), ``integral_obs``
(:class:`IntegralObsConfig`) and ``env``
(:class:`EnvConfig`), and the YAML-tolerant scalar types (``Count``, ``Real``, ``Schedule``, ``Gamma``)
that :class:`towfish_agents.training.config.TrainConfig` and the per-algorithm hyperparameters use.
``towfish_agents.training.config`` re-exports the public names.
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import math
import re
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from towfish_env.physics.parameters import SPEED_RANGE, ActuatorLimits, Disturbances, TowFishParams

__all__ = [
    "ACTIVATIONS",
    "PRETRAIN_SEED_END",
    "Count",
    "EnvConfig",
    "Gamma",
    "IntegralObsConfig",
    "NormalizeConfig",
    "PolicyKwargs",
    "PretrainConfig",
    "Real",
    "ResidualConfig",
    "Schedule",
    "Speed",
    "count_arg",
    "format_validation_errors",
]

ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu")


# ---------------------------------------------------------------------------------------------
# Scalar types: YAML 1.1 reads ``1e6`` (no dot) as a string and the zoo writes ``!!float 1e6``
# for counts, so counts accept any integral number or numeric string.
def _to_int(value: Any) -> Any:
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            return value
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        return int(value)
    return value


def _to_float(value: Any) -> Any:
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def count_arg(text: str) -> int:
    """An argparse type for a step count: a whole number >= 1, also in float notation (``2e6``, ``1e4``).

    Configs write counts as ``!!float 2e6``; the command line takes the same spelling. ``1.5``,
    ``0`` and negatives get a one-line error.
    """
    import argparse

    value = _to_int(text)
    if not isinstance(value, int) or value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number of steps >= 1 (e.g. 2000000 or 2e6), got {text!r}")
    return value


Count = Annotated[int, BeforeValidator(_to_int)]
Real = Annotated[float, BeforeValidator(_to_float)]

_SCHEDULE = re.compile(r"^lin_([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)$")


def _check_schedule(value: Any) -> Any:
    """A positive float, or the zoo's linear schedule string ``lin_<initial value>``."""
    value = _to_float(value)
    if isinstance(value, str):
        match = _SCHEDULE.match(value)
        if not match:
            raise ValueError(
                f"must be a positive number or a linear schedule 'lin_<value>' (e.g. lin_3e-4), got {value!r}"
            )
        if float(match.group(1)) <= 0:
            raise ValueError(f"schedule {value!r} must start from a positive value")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ValueError(f"must be a positive number or a linear schedule 'lin_<value>', got {value!r}")
    return float(value)


Schedule = Annotated[float | str, BeforeValidator(_check_schedule)]
Gamma = Annotated[Real, Field(gt=0.0, le=1.0)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_default=True)


# ---------------------------------------------------------------------------------------------
def _zoo_literal(node: ast.AST) -> Any:
    """Evaluate the zoo's ``"dict(net_arch=[64, 64], activation_fn=nn.ReLU)"`` without ``eval``."""
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        return {kw.arg: _zoo_literal(kw.value) for kw in node.keywords}
    if isinstance(node, ast.Attribute):  # nn.ReLU, th.nn.Tanh -> "relu", "tanh"
        name = node.attr.lower()
        return {"leakyrelu": "leaky_relu"}.get(name, name)
    if isinstance(node, ast.Dict):
        return {_zoo_literal(k): _zoo_literal(v) for k, v in zip(node.keys, node.values, strict=True)}
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_zoo_literal(e) for e in node.elts]
    return ast.literal_eval(node)


def _parse_zoo_string(value: Any) -> Any:
    if not isinstance(value, str):
        return value
    try:
        return _zoo_literal(ast.parse(value.strip(), mode="eval").body)
    except (SyntaxError, ValueError, TypeError) as exc:
        raise ValueError(f"could not parse {value!r} as a zoo-style dict(...) / {{...}} literal: {exc}") from None


class PolicyKwargs(_Strict):
    """``policy_kwargs``: a mapping, or the zoo's string form ``"dict(net_arch=[64, 64], ...)"``."""

    net_arch: list[Count] | dict[Literal["pi", "vf", "qf"], list[Count]] | None = None
    activation_fn: Literal[ACTIVATIONS] | None = None
    log_std_init: Real | None = None
    ortho_init: bool | None = None
    full_std: bool | None = None
    use_expln: bool | None = None
    squash_output: bool | None = None
    n_critics: Annotated[Count, Field(ge=1, le=10)] | None = None
    share_features_extractor: bool | None = None

    @field_validator("net_arch")
    @classmethod
    def _positive_layers(cls, value: Any) -> Any:
        layers = value.values() if isinstance(value, dict) else [value] if value is not None else []
        for arch in layers:
            if any(n < 1 for n in arch):
                raise ValueError(f"layer sizes must be >= 1, got {arch}")
        return value


class NormalizeConfig(_Strict):
    """``VecNormalize`` settings; ``normalize: true`` means the defaults below."""

    norm_obs: bool = True
    norm_reward: bool = True
    clip_obs: Annotated[Real, Field(gt=0.0)] = 10.0
    clip_reward: Annotated[Real, Field(gt=0.0)] = 10.0


def _channel_scale(value: Any, where: Any) -> float | list[float]:
    """One reach: a number in (0, 2] or a non-empty list of them (one per action channel)."""
    values = list(value) if isinstance(value, (list, tuple)) else [value]
    if not values:
        raise ValueError("a per-channel scale needs one entry per action channel, got []")
    out = []
    for v in values:
        x = _to_float(v)
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ValueError(f"must be a number in (0, 2] or a list of them, got {where!r}")
        if not x > 0:
            raise ValueError(f"must be greater than 0 (each entry), got {where!r}")
        if not x <= 2:
            raise ValueError(f"must be less than or equal to 2 (each entry), got {where!r}")
        out.append(float(x))
    return out if isinstance(value, (list, tuple)) else out[0]


def _residual_scale(value: Any) -> float | list[float] | dict[float, float | list[float]]:
    """``residual.scale``: a number in (0, 2], a non-empty list of them (one per action channel; its length is
    checked against the env's action channels where the wrapper is built), or a mapping speed (m/s, in the
    speed range) -> such a reach, at least two knots, every knot the same shape (the reach over speed,
    interpolated linearly between knots and held constant outside them: a speed-dependent residual)."""
    if not isinstance(value, dict):
        return _channel_scale(value, value)
    if len(value) < 2:
        raise ValueError(
            f"a speed-dependent scale needs at least two knots {{speed: scale, ...}} (one knot is a plain scale), "
            f"got {value!r}"
        )
    knots: dict[float, float | list[float]] = {}
    for speed, scale in value.items():
        v = _to_float(speed)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not SPEED_RANGE[0] <= v <= SPEED_RANGE[1]:
            raise ValueError(
                f"speed-dependent scale: knot speeds must be numbers in [{SPEED_RANGE[0]}, {SPEED_RANGE[1]}] m/s, "
                f"got {speed!r}"
            )
        if float(v) in knots:
            raise ValueError(f"speed-dependent scale: knot speed {float(v)} m/s is given twice in {value!r}")
        knots[float(v)] = _channel_scale(scale, value)
    shapes = {len(k) if isinstance(k, list) else 0 for k in knots.values()}
    if len(shapes) > 1:
        raise ValueError(
            "speed-dependent scale: every knot must be a number, or every knot a list of the same length, "
            f"got {value!r}"
        )
    return dict(sorted(knots.items()))


class ResidualConfig(_Strict):
    """``residual:``: learn a correction on top of a fixed controller (residual policy learning).

    The env receives ``clip(a_base(obs) + scale * a_rl, -1, 1)``, where ``a_base`` is the
    controller's action on the raw observation and ``a_rl`` in [-1, 1] the agent's; observations
    and rewards are unchanged. ``residual: true`` means the defaults below.
    """

    controller: Literal["lqr", "lqr3d"] = Field(
        default="lqr",
        description="lqr: LQRPolicy on TowFish-v0/v1's model; lqr3d: LQR3DPolicy on TowFish3D-v0 (env_id TowFish3D-v0)",
    )
    variant: str | None = Field(
        default=None,
        description="lqr: an LQRPolicy variant (null = its default) or 'integral' / 'integral-aw' (the LQI of "
        "the spec lqr:<actuators>:integral[-aw], whose integrators are a per-episode state stepped with the env); "
        "lqr3d: null (the independent lateral and longitudinal LQRs) or 'coupled' (the full-state LQR, "
        "actuators 'all')",
    )
    scale: Annotated[float | list[float] | dict[float, float | list[float]], BeforeValidator(_residual_scale)] = Field(
        default=0.3,
        description="the residual's reach in (0, 2]: a number, one per action channel (e.g. [fin, mass]), or a "
        "mapping speed (m/s) -> reach with at least two knots (e.g. {0.5: [1.0, 0.5], 3.0: [1.2, 2.0]}), "
        "interpolated linearly in the observed speed between knots, constant outside them",
    )
    zero_init: bool = Field(
        default=False,
        description="start the network's action layer (PPO's action mean, SAC's mu) at zero weights and bias, so the "
        "untrained agent is the base controller exactly (ortho_init's small gain leaves a residual of ~1e-5)",
    )

    @field_validator("variant")
    @classmethod
    def _known_variant(cls, value: str | None, info: ValidationInfo) -> str | None:
        if info.data.get("controller") == "lqr3d":
            if value not in (None, "coupled"):
                raise ValueError(f"lqr3d's variant must be null or 'coupled' (the full-state LQR), got {value!r}")
            return value
        return _check_lqr_variant(value)


def _check_lqr_variant(value: str | None) -> str | None:
    """``value`` if it is None, an LQRPolicy variant or an LQI variant, else a ValueError listing them."""
    if value is None:
        return value
    from towfish_env.control.lqi import VARIANTS as LQI_VARIANTS  # lazily: python-control costs seconds to import
    from towfish_env.control.lqr import VARIANTS

    if value not in VARIANTS and value not in LQI_VARIANTS:
        raise ValueError(
            f"must be one of {list(VARIANTS)} (LQRPolicy variants) or {list(LQI_VARIANTS)} (the LQI), got {value!r}"
        )
    return value


_PretrainSpeed = Annotated[Real, Field(ge=SPEED_RANGE[0], le=SPEED_RANGE[1])]


class DaggerInitialConfig(_Strict):
    """``pretrain.dagger_initial``: where DAgger episodes start. Episode k (seed s) starts level at a depth
    offset b3 ~ U(−depth_m, depth_m) for even k, at pitch θ ~ U(−pitch_deg, pitch_deg) on depth for odd
    k, at rest (drawn from the seed), so the network is labelled on the recoveries an evaluation grid
    asks of it, not only on the env's initial pitch."""

    depth_m: Annotated[Real, Field(ge=0.0, le=5.0)] = 1.0
    pitch_deg: Annotated[Real, Field(ge=0.0, le=45.0)] = 20.0


class IntegralObsConfig(_Strict):
    """``integral_obs:``: append the clamped integrals of the pitch and depth errors to the observation.

    The training and model-selection envs are wrapped in
    :class:`towfish_agents.common.integral_obs.IntegralObservation` (two more observation entries:
    ∫ θ dt in rad·s and ∫ b3 / l dt in s, clipped to ± the limits); a trained agent replays it as a
    stateful policy on the raw observation. ``integral_obs: true`` means the defaults below.
    """

    pitch_limit: Annotated[Real, Field(gt=0.0, le=1000.0)] = Field(default=0.5, description="bound on ∫θ dt (rad·s)")
    depth_limit: Annotated[Real, Field(gt=0.0, le=1000.0)] = Field(default=2.0, description="bound on ∫b3/l dt (s)")


PRETRAIN_SEED_END = 10_000
"""Pretraining episodes use seeds below this (the default ``eval_seed`` of model selection)."""


class PretrainConfig(_Strict):
    """``pretrain:``: imitate an expert before the RL fine-tuning (:mod:`towfish_agents.training.imitation`).

    Behaviour cloning on ``demo_episodes`` expert episodes in the training env, then (``method:
    dagger``) ``dagger_iterations`` rounds of ``dagger_episodes`` episodes run by the β-mixture
    (each episode by the expert with probability β, else by the current network; β = ``beta`` ·
    ``beta_decay``^round), every visited state relabelled by the expert; after each round the
    network is fit again on the aggregated data. The VecNormalize observation statistics are fit
    on the demonstration states first. The RL algorithm then starts from that network.
    """

    expert: Literal["lqr", "mpc"] = "mpc"
    variant: str | None = Field(default=None, description="LQR variant of an 'lqr' expert; null = its default")
    method: Literal["bc", "dagger"] = "dagger"
    demo_episodes: Annotated[Count, Field(ge=1, le=5000)] = 8
    dagger_iterations: Annotated[Count, Field(ge=0, le=100)] = 4
    dagger_episodes: Annotated[Count, Field(ge=1, le=5000)] = 4
    beta: Annotated[Real, Field(ge=0.0, le=1.0)] = 0.5
    beta_decay: Annotated[Real, Field(ge=0.0, le=1.0)] = 0.5
    episode_steps: Annotated[Count, Field(ge=1, le=100_000)] | None = Field(
        default=None, description="cut pretraining episodes to this many steps; null = the env's time limit"
    )
    epochs: Annotated[Count, Field(ge=1, le=10_000)] = 30
    batch_size: Annotated[Count, Field(ge=1, le=1_000_000)] = 256
    learning_rate: Annotated[Real, Field(gt=0.0, le=1.0)] = 1e-3
    loss: Literal["auto", "nll", "mse"] = Field(
        default="auto",
        description="nll: -log π(a*|s) (PPO); mse: squared error of the deterministic action; auto: nll for "
        "PPO, mse for SAC",
    )
    seed_start: Annotated[Count, Field(ge=0, lt=PRETRAIN_SEED_END)] = 5_000
    workers: Annotated[Count, Field(ge=1, le=64)] = 1
    scheduler: str | None = Field(
        default=None,
        description="address of a Dask scheduler (tcp://host:8786) whose workers label; exclusive with workers > 1",
    )
    cache_dir: str | None = Field(
        default=None, description="folder of the expert's cached labels; null = <run>/expert_cache"
    )
    labels_from: list[str] = Field(
        default_factory=list,
        description="labels.npz files of earlier pretrainings (<run>/pretrained/labels.npz) joining the "
        "demonstrations; same expert and env settings (but the speed) required",
    )
    dagger_speed: tuple[_PretrainSpeed, _PretrainSpeed] | None = Field(
        default=None, description="[lo, hi] m/s the DAgger episodes draw their speed from; null = the env's"
    )
    dagger_seed_start: Annotated[Count, Field(ge=0, lt=PRETRAIN_SEED_END)] | None = Field(
        default=None, description="first seed of the DAgger episodes; null = seed_start + demo_episodes"
    )
    dagger_initial: DaggerInitialConfig | None = Field(
        default=None,
        description="initial states of the DAgger episodes: alternately a depth offset and a pitch drawn "
        "uniformly within these bounds; null = the env's reset",
    )
    speed_weight: Annotated[Real, Field(ge=-4.0, le=4.0)] = Field(
        default=0.0, description="loss weight per label ∝ (V / 1.75 m/s)^speed_weight (mse loss; 0: equal)"
    )
    smooth_weight: Annotated[Real, Field(ge=0.0, le=1000.0)] = Field(
        default=0.0, description="weight of the step-to-step change error along trajectories (mse loss; 0: off)"
    )

    @field_validator("variant")
    @classmethod
    def _known_variant(cls, value: str | None) -> str | None:
        return _check_lqr_variant(value)

    @field_validator("dagger_speed")
    @classmethod
    def _ordered(cls, value: tuple[float, float] | None) -> tuple[float, float] | None:
        if value is not None and value[0] > value[1]:
            raise ValueError(f"[lo, hi] needs lo <= hi, got {list(value)}")
        return value

    @model_validator(mode="after")
    def _consistent(self) -> PretrainConfig:
        if self.variant is not None and self.expert != "lqr":
            raise ValueError(f"variant is an LQR setting; expert {self.expert!r} takes none")
        if (self.speed_weight or self.smooth_weight) and self.loss != "mse":
            raise ValueError("speed_weight and smooth_weight weigh the squared error: they need loss 'mse'")
        if self.scheduler is not None and self.workers != 1:
            raise ValueError(f"workers {self.workers} and scheduler are exclusive: the cluster's workers label")
        if self.method == "bc" and "dagger_iterations" in self.model_fields_set and self.dagger_iterations:
            raise ValueError("method 'bc' runs no DAgger rounds; drop dagger_iterations or use method 'dagger'")
        rounds = self.dagger_iterations if self.method == "dagger" else 0
        end = self.seed_start + self.demo_episodes + rounds * self.dagger_episodes
        if end > PRETRAIN_SEED_END:
            raise ValueError(
                f"seed_start + demo_episodes + dagger_iterations * dagger_episodes = {end} must be <= "
                f"{PRETRAIN_SEED_END} (model selection and evaluation seeds start there)"
            )
        if self.dagger_seed_start is not None and self.dagger_seed_start + rounds * self.dagger_episodes > (
            PRETRAIN_SEED_END
        ):
            raise ValueError(
                f"dagger_seed_start + dagger_iterations * dagger_episodes must be <= {PRETRAIN_SEED_END} "
                "(model selection and evaluation seeds start there)"
            )
        return self

    def expert_spec(self, actuators: str) -> str:
        """The policy spec of the expert on ``actuators`` (``mpc:both``, ``lqr:fins:lowgain``)."""
        return ":".join([self.expert, actuators, *([self.variant] if self.variant else [])])


# ---------------------------------------------------------------------------------------------


# ---------------------------------------------------------------------------------------------
_PHYSICAL_CLASSES = (TowFishParams, ActuatorLimits, Disturbances)
_PHYSICAL_FIELDS = {f.name: (cls, f) for cls in _PHYSICAL_CLASSES for f in dataclasses.fields(cls)}
_SPEED_LO, _SPEED_HI = SPEED_RANGE
Speed = Annotated[Real, Field(ge=_SPEED_LO, le=_SPEED_HI)]


def _matches_annotation(value: Any, annotation: str) -> bool:
    """Whether ``value`` fits a dataclass field annotation such as ``"float | None"``."""
    allowed = {t.strip() for t in annotation.split("|")}
    if value is None or isinstance(value, bool):
        return ("None" if value is None else "bool") in allowed
    if isinstance(value, int):
        return bool(allowed & {"int", "float"})
    return isinstance(value, float) and "float" in allowed


class EnvConfig(BaseModel):
    """``env:``: keyword arguments of ``gym.make("TowFish-v0", **env)``.

    Besides the named fields, any field of :class:`TowFishParams`, :class:`ActuatorLimits` or
    :class:`Disturbances` may be given flat (``fin_max_deg: 20``, ``kick_rate: 0.0``). The whole
    section is finally checked by constructing the env, so every range the env enforces applies.
    """

    model_config = ConfigDict(extra="allow")

    speed: Speed | tuple[Speed, Speed] | None = Field(
        default=None, description="m/s in [0.5, 3]; [lo, hi] or null = drawn per episode"
    )
    actuators: Literal["fins", "mass", "both"] = "both"
    initial_pitch_deg: Annotated[Real, Field(ge=0.0, le=90.0)] | None = None
    pitch_fail_deg: Annotated[Real, Field(gt=0.0, le=90.0)] | None = None
    depth_fail: Annotated[Real, Field(gt=0.0)] | None = None
    failure_penalty: Annotated[Real, Field(ge=0.0)] | None = None
    dt: Annotated[Real, Field(gt=0.0, le=1.0)] | None = None
    n_substeps: Annotated[Count, Field(ge=1, le=1000)] | None = None
    q_diag: Annotated[list[Annotated[Real, Field(ge=0.0)]], Field(min_length=7, max_length=7)] | None = None
    r_diag: Annotated[list[Annotated[Real, Field(ge=0.0)]], Field(min_length=2, max_length=2)] | None = None
    params: dict[str, Any] | None = None
    limits: dict[str, Any] | None = None
    disturbances: dict[str, Any] | None = None

    @field_validator("speed")
    @classmethod
    def _ordered(cls, value: Any) -> Any:
        if isinstance(value, tuple) and value[0] > value[1]:
            raise ValueError(f"speed range [lo, hi] needs lo <= hi, got {list(value)}")
        return value

    @model_validator(mode="after")
    def _physical_fields(self) -> EnvConfig:
        for name, value in (self.model_extra or {}).items():
            if name not in _PHYSICAL_FIELDS:
                close = difflib.get_close_matches(name, [*type(self).model_fields, *_PHYSICAL_FIELDS], n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                allowed = sorted([*type(self).model_fields, *_PHYSICAL_FIELDS])
                raise ValueError(f"unknown TowFish-v0 argument {name!r}{hint}; allowed: {allowed}")
            owner, f = _PHYSICAL_FIELDS[name]
            if not _matches_annotation(value, str(f.type)):
                raise ValueError(f"{name} ({owner.__name__} field) must be {f.type}, got {value!r}")
        # The env is the single source of truth for its ranges: build it once, then drop it.
        from towfish_env.envs.towfish_v0 import TowFishEnv

        try:
            TowFishEnv(**self.kwargs()).close()
        except (TypeError, ValueError) as exc:
            raise ValueError(f"TowFish-v0 rejects these arguments: {exc}") from None
        return self

    def kwargs(self) -> dict[str, Any]:
        """The dict for ``gym.make("TowFish-v0", **kwargs)`` (unset options left to the env's defaults)."""
        out = self.model_dump(mode="python", exclude_none=True)
        if isinstance(out.get("speed"), tuple):
            out["speed"] = tuple(out["speed"])
        return out


def _model_at(cls: type[BaseModel], loc: tuple) -> type[BaseModel] | None:
    """The pydantic model class that owns the key at ``loc[:-1]`` (for listing allowed keys)."""
    for part in loc[:-1]:
        field = cls.model_fields.get(part) if isinstance(part, str) else None
        if field is None:
            return None
        candidates = [a for a in getattr(field.annotation, "__args__", (field.annotation,)) if isinstance(a, type)]
        models = [a for a in candidates if issubclass(a, BaseModel)]
        if not models:
            return None
        cls = models[0]
    return cls


def format_validation_errors(title: str, cls: type[BaseModel], error: ValidationError) -> str:
    """``title`` and one line per offending key of ``error`` (raised validating ``cls``): what was wrong, what
    was given, and for an unknown key the allowed keys and the closest one."""
    by_key: dict[str, list[str]] = {}
    for err in error.errors():
        # Drop pydantic's union-branch tags ("list[int]", "function-after[...]") from the location.
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and ("[" in p or "(" in p)))
        key = ".".join(str(p) for p in loc) or "(top level)"
        if err["type"] == "extra_forbidden":
            owner = _model_at(cls, loc)
            allowed = sorted(owner.model_fields) if owner else []
            close = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            by_key.setdefault(key, []).append(f"unknown key{hint}; allowed keys: {', '.join(allowed)}")
            continue
        msg = err["msg"].removeprefix("Value error, ")
        given = err.get("input")
        if not (isinstance(given, dict) or err["type"] == "missing" or "got " in msg):
            msg += f" (got {given!r})"
        if msg not in by_key.setdefault(key, []):
            by_key[key].append(msg)
    lines = [f"  {key}: " + "; or ".join(msgs) for key, msgs in by_key.items()]
    return title + "\n" + "\n".join(lines)
