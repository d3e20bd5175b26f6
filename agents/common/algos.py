"""The algorithms ``towfish train`` runs, by config name, and where each class comes from.

=============  =========================================  ==========================================
``algo:``      class                                      install
=============  =========================================  ==========================================
``ppo``        ``stable_baselines3.PPO``                   always
``sac``        ``stable_baselines3.SAC``                   always
``sbx_sac``    ``sbx.SAC`` (JAX)                           the extra: ``pip install "towfish[sbx]"``
``sbx_tqc``    ``sbx.TQC`` (JAX)                           the extra
``sbx_crossq`` ``sbx.CrossQ`` (JAX)                        the extra
=============  =========================================  ==========================================

SBX (``sbx-rl``) is SB3's JAX sibling: the same ``learn``/``save``/``load`` API, SB3's VecEnvs
(VecNormalize), callbacks and replay buffer, with the networks and the gradient steps in JAX
(several gradient steps in one compiled call). rl-zoo's ``train_sbx.py`` registers these classes
under the SB3 names (``sac``, ``tqc``, ``crossq``); here the ``sbx_`` prefix keeps a run's
``config.yaml`` unambiguous about which library saved its model. ``sbx`` is imported only when an
``sbx_*`` algorithm is asked for.

:func:`sb3_hyperparameters` reads an algorithm's YAML-settable constructor arguments and defaults
(SB3's and SBX's alike), with the allowed ranges of those this project knows; the training config
(:mod:`towfish_agents.common.config`) builds its per-algorithm classes from them.
"""

from __future__ import annotations

import inspect
import re
import types
import typing
from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, Field

from towfish_agents.common.config_sections import Count, Gamma, Real, Schedule, _to_float

__all__ = [
    "ALGOS",
    "NOT_HYPERPARAMETERS",
    "OFF_POLICY",
    "SB3_ALGOS",
    "SBX_ALGOS",
    "MissingExtraError",
    "algo_class",
    "flax_activation",
    "is_sbx",
    "sb3_hyperparameters",
]

SB3_ALGOS = {"ppo": "PPO", "sac": "SAC"}
"""Config name -> class name in ``stable_baselines3``."""
SBX_ALGOS = {"sbx_sac": "SAC", "sbx_tqc": "TQC", "sbx_crossq": "CrossQ"}
"""Config name -> class name in ``sbx`` (the optional extra ``sbx``)."""
ALGOS = (*SB3_ALGOS, *SBX_ALGOS)
OFF_POLICY = frozenset({"sac", *SBX_ALGOS})
"""The algorithms with a replay buffer (saved with each checkpoint, loaded on resume)."""

SBX_MISSING = "algo {algo!r} needs the optional dependency sbx-rl: pip install 'towfish[sbx]'"


class MissingExtraError(ImportError, ValueError):
    """An ``sbx_*`` algorithm without ``sbx-rl`` installed: an ImportError that the commands' one-line
    error handling (which catches ValueError) reports as such."""


def is_sbx(algo: str) -> bool:
    """Whether ``algo`` is one of the JAX algorithms of ``sbx``."""
    return algo in SBX_ALGOS


def algo_class(algo: str) -> type:
    """The algorithm class of a config's ``algo`` (importing ``sbx`` only for the ``sbx_*`` names).

    Raises ValueError for an unknown name and :class:`MissingExtraError` (an ImportError and a
    ValueError, one line naming the extra) when an ``sbx_*`` algorithm is asked for without ``sbx-rl``.
    """
    if algo in SB3_ALGOS:
        import stable_baselines3

        return getattr(stable_baselines3, SB3_ALGOS[algo])
    if algo in SBX_ALGOS:
        try:
            import sbx
        except ImportError:
            raise MissingExtraError(SBX_MISSING.format(algo=algo)) from None
        return getattr(sbx, SBX_ALGOS[algo])
    raise ValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")


def flax_activation(name: str) -> Any:
    """The flax (jax.nn) function of a config's ``activation_fn`` name, as SBX policies take it."""
    import functools

    import flax.linen as nn

    functions = {"tanh": nn.tanh, "relu": nn.relu, "elu": nn.elu, "leaky_relu": nn.leaky_relu, "silu": nn.silu}
    # jax's gelu defaults to the tanh approximation; torch's nn.GELU (the SB3 meaning of "gelu") is exact.
    functions["gelu"] = functools.partial(nn.gelu, approximate=False)
    return functions[name]


# ---------------------------------------------------------------------------------------------
# The YAML-settable hyperparameters of an algorithm class, read from its constructor
def _check_ent_coef(value: Any) -> Any:
    value = _to_float(value)
    if isinstance(value, str):
        if value == "auto" or re.fullmatch(r"auto_[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?", value):
            return value
        raise ValueError(f"ent_coef must be a number >= 0, 'auto' or 'auto_<initial value>', got {value!r}")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
        raise ValueError(f"ent_coef must be a number >= 0, 'auto' or 'auto_<initial value>', got {value!r}")
    return float(value)


# SB3 constructor arguments the config does not take as hyperparameters: ``policy``,
# ``policy_kwargs``, ``seed`` and ``device`` are zoo/config keys of their own, the rest is set by
# ``towfish train``. Arguments whose annotation is not a YAML value (buffer classes, action
# noise objects) cannot be given either.
NOT_HYPERPARAMETERS = frozenset(
    {"self", "policy", "env", "policy_kwargs", "seed", "device", "tensorboard_log", "verbose", "_init_setup_model"}
)

# Allowed ranges of the hyperparameters this project knows. Keys, defaults and every other
# argument come from the SB3 signature, so a new SB3 argument is accepted with SB3's default.
_RANGES: dict[str, dict[str, Any]] = {
    "common": {
        "learning_rate": Schedule,
        "gamma": Gamma,
        "sde_sample_freq": Annotated[Count, Field(ge=-1)],
        "stats_window_size": Annotated[Count, Field(ge=1)],
    },
    "ppo": {
        "n_steps": Annotated[Count, Field(ge=2)],
        "batch_size": Annotated[Count, Field(ge=2)],
        "n_epochs": Annotated[Count, Field(ge=1, le=1000)],
        "gae_lambda": Annotated[Real, Field(ge=0.0, le=1.0)],
        "clip_range": Schedule,
        "clip_range_vf": Annotated[Real, Field(gt=0.0)] | None,
        "ent_coef": Annotated[Real, Field(ge=0.0)],
        "vf_coef": Annotated[Real, Field(ge=0.0)],
        "max_grad_norm": Annotated[Real, Field(gt=0.0)],
        "target_kl": Annotated[Real, Field(gt=0.0)] | None,
    },
    "sac": {
        "buffer_size": Annotated[Count, Field(ge=1)],
        "learning_starts": Annotated[Count, Field(ge=0)],
        "batch_size": Annotated[Count, Field(ge=1)],
        "tau": Annotated[Real, Field(gt=0.0, le=1.0)],
        "train_freq": Annotated[Count, Field(ge=1)],
        "gradient_steps": Annotated[Count, Field(ge=-1)],
        "n_steps": Annotated[Count, Field(ge=1)],
        "ent_coef": Annotated[float | str, BeforeValidator(_check_ent_coef)],
        "target_update_interval": Annotated[Count, Field(ge=1)],
        "target_entropy": Annotated[float | Literal["auto"], BeforeValidator(_to_float)],
        # SBX's own (its SAC, TQC, CrossQ): a critic learning rate, actor updates every policy_delay critic ones
        "qf_learning_rate": Annotated[Real, Field(gt=0.0)] | None,
        "policy_delay": Annotated[Count, Field(ge=1)],
        "param_resets": list[Annotated[Count, Field(ge=0)]] | None,  # re-initialize the networks at these steps
    },
}
_RANGES["tqc"] = {**_RANGES["sac"], "top_quantiles_to_drop_per_net": Annotated[Count, Field(ge=0)]}
_RANGES["crossq"] = _RANGES["sac"]

_PLAIN_TYPES: dict[Any, Any] = {int: Count, float: Real, bool: bool, str: str, type(None): type(None)}


def _yaml_type(annotation: Any) -> Any:
    """The pydantic type for an SB3 annotation built from YAML values, else None (e.g. a class)."""
    if annotation in _PLAIN_TYPES:
        return _PLAIN_TYPES[annotation]
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        members = [_yaml_type(a) for a in args]
        return None if any(m is None for m in members) else typing.Union[tuple(members)]  # noqa: UP007
    if origin is dict and args and args[0] is str:
        return dict[str, Any]
    if origin in (tuple, list) and args and Ellipsis not in args:
        members = [_yaml_type(a) for a in args]
        return None if any(m is None for m in members) else tuple[tuple(members)]
    return None


def sb3_hyperparameters(algo_cls: type) -> dict[str, tuple[Any, Any]]:
    """``{name: (pydantic type, SB3 default)}`` for the YAML-settable arguments of an SB3 algorithm class."""
    name = algo_cls.__name__.lower()
    ranges = {**_RANGES["common"], **_RANGES.get(name, {})}
    out = {}
    try:  # annotations written as strings (``from __future__ import annotations``) are evaluated
        signature = inspect.signature(algo_cls.__init__, eval_str=True)
    except (NameError, TypeError, SyntaxError):
        signature = inspect.signature(algo_cls.__init__)
    for key, param in signature.parameters.items():
        if key in NOT_HYPERPARAMETERS or param.default is inspect.Parameter.empty:
            continue
        annotation = ranges.get(key) or _yaml_type(param.annotation)
        if annotation is not None:
            out[key] = (annotation, param.default)
    return out
