"""Hyperparameter search spaces for ``towfish tune``: read from YAML, checked, sampled with Optuna.

A search space file (``configs/tune/ppo.yaml``) names the algorithm and, per training-config key,
an Optuna distribution::

    algo: ppo
    params:
      gamma: {float: [1.0e-4, 0.1], log: true, one_minus: true}   # samples 1 - gamma
      learning_rate: {float: [1.0e-5, 2.0e-3], log: true}
      learning_rate_schedule: {categorical: [constant, linear]}     # lin_<lr> when linear
      n_steps: {categorical: [64, 128, 256, 512, 1024, 2048]}
      policy_kwargs.net_arch: {categorical: {small: [64, 64], medium: [256, 256]}}
      residual.scale: {float: [0.1, 1.0]}
      gradient_steps: {same_as: train_freq}

Keys are training-config keys (``towfish_agents.common.config``), dotted for ``policy_kwargs.*`` and
``residual.*``. ``float``/``int`` take ``[low, high]`` (optional ``log``, ``step``);
``categorical`` takes a list of values, or a mapping of label -> value for values Optuna cannot
store (lists such as ``net_arch``). The env, the seed, the budget and the evaluation settings
belong to the base config and the tuner, not to the search space.
"""

from __future__ import annotations

import copy
import difflib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from towfish_agents.common import config
from towfish_agents.common.config import ALGOS, PROJECT_KEYS, PolicyKwargs, ResidualConfig

__all__ = ["Param", "SearchSpace", "SearchSpaceError", "TuneError", "load_search_space"]

SPECIAL_KEYS = ("learning_rate_schedule",)
"""Keys that are not config keys but modify one: ``constant``/``linear`` turns ``learning_rate`` into ``lin_<lr>``."""
# The base config fixes the env, seeds, evaluation and budget; residual.* stays searchable.
FIXED_KEYS = tuple(sorted((PROJECT_KEYS | {"n_timesteps", "policy"}) - {"residual"}))
"""Config keys a search space may not touch: the base config and the tuner fix them."""
_KINDS = ("float", "int", "categorical", "same_as")
_OPTIONS = {"float": {"log", "step", "one_minus"}, "int": {"log", "step"}, "categorical": set(), "same_as": set()}


class SearchSpaceError(ValueError):
    """A search space file is invalid; the message names the file, the key and what is allowed."""


class TuneError(ValueError):
    """Bad tuner input (storage, study, budget); the message names the option and what is allowed."""


@dataclass(frozen=True)
class Param:
    """One searched key: its Optuna distribution (or a copy of another key's value)."""

    key: str
    kind: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    step: float | None = None
    one_minus: bool = False
    choices: tuple[Any, ...] = ()
    labels: dict[str, Any] | None = None
    same_as: str | None = None

    @property
    def optuna_name(self) -> str:
        """The parameter's name in the study (rl-zoo's ``one_minus_gamma`` style for ``one_minus``)."""
        return f"one_minus_{self.key}" if self.one_minus else self.key

    def suggest(self, trial: Any) -> Any:
        """Draw this parameter from ``trial`` and return the config value."""
        if self.kind == "float":
            x = trial.suggest_float(self.optuna_name, self.low, self.high, log=self.log, step=self.step)
            return 1.0 - x if self.one_minus else x
        if self.kind == "int":
            return trial.suggest_int(
                self.optuna_name, int(self.low), int(self.high), log=self.log, step=int(self.step or 1)
            )
        value = trial.suggest_categorical(self.optuna_name, list(self.choices))
        return copy.deepcopy(self.labels[value]) if self.labels is not None else value

    def config_value(self, optuna_value: Any) -> Any:
        """The config value for a stored Optuna parameter value (used to rebuild a trial's config)."""
        if self.kind == "float" and self.one_minus:
            return 1.0 - optuna_value
        if self.labels is not None:
            return copy.deepcopy(self.labels[optuna_value])
        return optuna_value


@dataclass(frozen=True)
class SearchSpace:
    """A checked search space: ``algo`` and the ordered :class:`Param` list."""

    algo: str
    params: tuple[Param, ...]
    source: str = "<search space>"

    def sample(self, trial: Any) -> dict[str, Any]:
        """Draw every parameter; return {config key: value} (``same_as`` keys resolved)."""
        values = {p.key: p.suggest(trial) for p in self.params if p.kind != "same_as"}
        return self._finish(values)

    def from_params(self, optuna_params: dict[str, Any]) -> dict[str, Any]:
        """{config key: value} from a finished trial's ``params`` (the inverse of :meth:`sample`)."""
        values = {}
        for p in self.params:
            if p.kind != "same_as" and p.optuna_name in optuna_params:
                values[p.key] = p.config_value(optuna_params[p.optuna_name])
        return self._finish(values)

    def params_of(self, config: dict[str, Any]) -> dict[str, Any]:
        """Optuna parameters that reproduce ``config``'s values (for ``enqueue_trial``).

        Keys whose value lies outside the search space are left out (the sampler draws them).
        """
        from towfish_agents.common.config import parse_config

        resolved = parse_config(config, "base config").model_dump(mode="json")
        out: dict[str, Any] = {}
        for p in self.params:
            if p.kind == "same_as":
                continue
            if p.key == "learning_rate_schedule":
                value = "linear" if isinstance(resolved.get("learning_rate"), str) else "constant"
            elif p.key == "learning_rate":
                value = float(str(resolved["learning_rate"]).removeprefix("lin_"))
            elif "." in p.key:
                section, sub = p.key.split(".", 1)
                value = (resolved.get(section) or {}).get(sub)
                if value is None and section == "policy_kwargs" and sub == "activation_fn":
                    value = "tanh"  # SB3's default for on- and off-policy MLPs
            else:
                value = resolved.get(p.key)
            if value is None:
                continue
            if p.kind in ("float", "int"):
                x = 1.0 - value if p.one_minus else value
                if isinstance(x, bool) or not isinstance(x, (int, float)) or not p.low <= x <= p.high:
                    continue
                out[p.optuna_name] = int(x) if p.kind == "int" else float(x)
            elif p.labels is not None:
                label = next((k for k, v in p.labels.items() if v == value), None)
                if label is not None:
                    out[p.optuna_name] = label
            elif value in p.choices:
                out[p.optuna_name] = value
        return out

    def _finish(self, values: dict[str, Any]) -> dict[str, Any]:
        for p in self.params:
            if p.kind == "same_as" and p.same_as in values:
                values[p.key] = values[p.same_as]
        return values


def apply_values(base: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """The base config mapping with the sampled values put in (dotted keys into their sections).

    ``learning_rate_schedule: linear`` turns the learning rate into the zoo's ``lin_<lr>``; a PPO
    ``batch_size`` above the rollout (``n_steps * n_envs``) is cut to it, as rl-zoo's sampler does.
    """
    out = copy.deepcopy(base)
    schedule = None
    for key, value in values.items():
        if key == "learning_rate_schedule":
            schedule = value
            continue
        if "." in key:
            section, sub = key.split(".", 1)
            current = out.get(section)
            current = {} if current in (None, True, False) or isinstance(current, str) else dict(current)
            current[sub] = value
            out[section] = current
        else:
            out[key] = value
    if schedule == "linear":
        lr = out.get("learning_rate", 3e-4)
        lr = float(str(lr).removeprefix("lin_"))
        out["learning_rate"] = f"lin_{lr:.6g}"
    elif schedule == "constant" and isinstance(out.get("learning_rate"), str):
        out["learning_rate"] = float(out["learning_rate"].removeprefix("lin_"))
    if out.get("algo") == "ppo" and "batch_size" in out:
        rollout = int(float(out.get("n_steps", 2048))) * int(float(out.get("n_envs", 1)))
        out["batch_size"] = min(int(out["batch_size"]), rollout)
    return out


# ---------------------------------------------------------------------------------------------
def _allowed_keys(algo: str) -> list[str]:
    cls = config.CONFIG_CLASSES[algo]  # first use reads the SB3 signatures (imports torch)
    top = [k for k in cls.model_fields if k not in FIXED_KEYS and k not in ("policy_kwargs", "residual", "normalize")]
    nested = [f"policy_kwargs.{k}" for k in PolicyKwargs.model_fields]
    nested += [f"residual.{k}" for k in ResidualConfig.model_fields]
    return sorted([*top, *nested, *SPECIAL_KEYS])


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SearchSpaceError(f"{where}: must be a finite number, got {value!r}")
    return float(value)


def _parse_param(source: str, key: str, spec: Any, allowed: list[str]) -> Param:
    where = f"{source}: params.{key}"
    if key not in allowed:
        if key.split(".")[0] in FIXED_KEYS:
            raise SearchSpaceError(f"{where}: {key!r} is fixed by the base config or the tuner, not searchable")
        close = difflib.get_close_matches(key, allowed, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise SearchSpaceError(f"{where}: unknown search-space key {key!r}{hint}; allowed keys: {', '.join(allowed)}")
    if not isinstance(spec, dict):
        raise SearchSpaceError(f"{where}: must be a mapping such as {{float: [low, high], log: true}}, got {spec!r}")
    kinds = [k for k in spec if k in _KINDS]
    if len(kinds) != 1:
        raise SearchSpaceError(f"{where}: needs exactly one of {', '.join(_KINDS)}, got keys {sorted(spec)}")
    kind = kinds[0]
    extra = set(spec) - {kind} - _OPTIONS[kind]
    if extra:
        raise SearchSpaceError(
            f"{where}: unknown option(s) {sorted(extra)} for {kind}; allowed: {sorted(_OPTIONS[kind])}"
        )
    body = spec[kind]
    if kind == "same_as":
        if body not in allowed or body == key:
            raise SearchSpaceError(f"{where}: same_as must name another searchable key, got {body!r}")
        return Param(key, kind, same_as=body)
    if kind == "categorical":
        if isinstance(body, dict):
            if not body:
                raise SearchSpaceError(f"{where}: categorical needs at least one choice, got an empty mapping")
            labels = {str(k): v for k, v in body.items()}
            return Param(key, kind, choices=tuple(labels), labels=labels)
        if not isinstance(body, list) or not body:
            raise SearchSpaceError(f"{where}: categorical needs a non-empty list of choices, got {body!r}")
        for choice in body:
            if not (choice is None or isinstance(choice, (bool, int, float, str))):
                raise SearchSpaceError(
                    f"{where}: choice {choice!r} is not a number, string, bool or null; "
                    "give a mapping label -> value instead (e.g. {{small: [64, 64]}})"
                )
        if len(set(map(repr, body))) != len(body):
            raise SearchSpaceError(f"{where}: categorical choices must be distinct, got {body!r}")
        return Param(key, kind, choices=tuple(body))
    if not isinstance(body, list) or len(body) != 2:
        raise SearchSpaceError(f"{where}: {kind} needs [low, high], got {body!r}")
    low, high = _number(f"{where} low", body[0]), _number(f"{where} high", body[1])
    if not low < high:
        raise SearchSpaceError(f"{where}: empty range [{body[0]}, {body[1]}]; needs low < high")
    if kind == "int" and not (low.is_integer() and high.is_integer()):
        raise SearchSpaceError(f"{where}: int range needs integer bounds, got {body!r}")
    log = spec.get("log", False)
    if not isinstance(log, bool):
        raise SearchSpaceError(f"{where}: log must be true or false, got {log!r}")
    if log and low <= 0:
        raise SearchSpaceError(f"{where}: a log range needs low > 0, got {body!r}")
    step = spec.get("step")
    if step is not None:
        step = _number(f"{where} step", step)
        if step <= 0 or log:
            raise SearchSpaceError(f"{where}: step must be > 0 and cannot be combined with log, got {step!r}")
    one_minus = spec.get("one_minus", False)
    if not isinstance(one_minus, bool):
        raise SearchSpaceError(f"{where}: one_minus must be true or false, got {one_minus!r}")
    return Param(key, kind, low=low, high=high, log=log, step=step, one_minus=one_minus)


def parse_search_space(data: Any, source: str = "<search space>") -> SearchSpace:
    """Check a search-space mapping (see the module docstring) and return a :class:`SearchSpace`."""
    if not isinstance(data, dict):
        raise SearchSpaceError(f"{source}: a search space must be a YAML mapping with 'algo' and 'params'")
    unknown = set(data) - {"algo", "params"}
    if unknown:
        raise SearchSpaceError(f"{source}: unknown top-level key(s) {sorted(unknown)}; allowed: algo, params")
    algo = data.get("algo")
    if algo not in ALGOS:
        raise SearchSpaceError(f"{source}: algo: must be one of {sorted(ALGOS)}, got {algo!r}")
    params = data.get("params")
    if not isinstance(params, dict) or not params:
        raise SearchSpaceError(f"{source}: params: needs a non-empty mapping of config key -> distribution")
    allowed = _allowed_keys(algo)
    parsed = tuple(_parse_param(source, str(k), v, allowed) for k, v in params.items())
    keys = {p.key for p in parsed}
    for p in parsed:
        if p.kind == "same_as" and p.same_as not in keys:
            raise SearchSpaceError(f"{source}: params.{p.key}: same_as {p.same_as!r} is not searched in this file")
    if "learning_rate_schedule" in keys:
        sched = next(p for p in parsed if p.key == "learning_rate_schedule")
        if sched.kind != "categorical" or not set(sched.choices) <= {"constant", "linear"}:
            raise SearchSpaceError(f"{source}: params.learning_rate_schedule: categorical of constant/linear only")
    return SearchSpace(algo=algo, params=parsed, source=source)


def load_search_space(path: str | Path) -> SearchSpace:
    """Read and check a search-space YAML file."""
    path = Path(path)
    if not path.is_file():
        raise SearchSpaceError(f"{path}: no such search-space file")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise SearchSpaceError(f"{path}: not valid YAML: {exc}") from None
    return parse_search_space(data, str(path))
