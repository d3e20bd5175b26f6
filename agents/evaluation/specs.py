"""Policy specs: turn a CLI string (``lqr:both``, ``passive``, ``pretrained:<name>``, a run
directory) into a controller with SB3's ``predict``, and describe it for the tables (:class:`Entry`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from towfish_agents.evaluation.controllers import KINDS as CONTROLLER_KINDS
from towfish_agents.evaluation.controllers import LQI_VARIANTS, lookup, policy_forms
from towfish_agents.evaluation.scenarios import Scenario
from towfish_env.envs.towfish_v0 import ACTUATOR_SETS
from towfish_env.physics.parameters import ActuatorLimits, TowFishParams

POLICY_FORMS = policy_forms()
"""The accepted spec forms at import time (:func:`towfish_agents.evaluation.controllers.policy_forms` is live)."""
KINDS = tuple(CONTROLLER_KINDS)
"""Entry kinds (:data:`towfish_agents.evaluation.controllers.KINDS`): the LQR variants, the MPC, trained agents,
and the passive fish (a floor, not a controller)."""


class Policy(Protocol):
    """Anything with SB3's ``predict`` on raw TowFish-v0 observations (one row or a batch)."""

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]: ...


def _unknown_spec(spec: str, why: str) -> ValueError:
    forms = "\n  ".join(policy_forms())
    return ValueError(f"unknown policy {spec!r}: {why}. A policy is one of:\n  {forms}")


def load_run(path: Path, which: str | None) -> Policy:
    """A run folder (or shipped agent folder) as a policy; ``which``: "best", "final" or None (best, else final)."""
    import torch

    from towfish_agents.common.trained import load_trained

    torch.set_num_threads(1)  # 2 shared cores: inference of a small MLP gains nothing from threads
    return load_trained(path) if which is None else load_trained(path, which=which)


class PassivePolicy:
    """Zero action on an actuator set: fins at 0, no force on the mass (the uncontrolled fish)."""

    def __init__(self, actuators: str = "both") -> None:
        if actuators not in ACTUATOR_SETS:
            raise ValueError(f"actuators={actuators!r} is not allowed; choose one of {ACTUATOR_SETS}")
        self.actuators = actuators
        self.name = "passive" if actuators == "both" else f"passive:{actuators}"
        self._n = 2 if actuators == "both" else 1

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        obs = np.asarray(observation)
        shape = (self._n,) if obs.ndim == 1 else (obs.shape[0], self._n)
        return np.zeros(shape, dtype=np.float32), None


def resolve_policy(spec: str, params=None, limits: ActuatorLimits | None = None) -> Policy:
    """Turn a CLI policy spec into an object with ``predict``.

    ``<name>[:<args>]`` of a registered controller (:mod:`towfish_agents.evaluation.controllers`: ``lqr``,
    ``mpc``, ``passive``, ``pretrained``, ...) is built by its factory for ``params`` and ``limits``
    (the scenario's: the saturation-aware LQR depends on them); anything else must be a run
    directory of ``towfish train`` (``<dir>@best`` / ``<dir>@final`` pick the checkpoint) or a
    model zip in one. An unknown spec raises ValueError listing the accepted forms.
    """
    spec = str(spec).strip()
    found = lookup(spec)
    if found is not None:
        controller, args = found
        try:
            return controller.build(spec, args, params=params, limits=limits)
        except ValueError as exc:
            raise _unknown_spec(spec, str(exc)) from None
    which = None
    path_text = spec
    if "@" in spec and spec.rsplit("@", 1)[1] in ("best", "final"):
        path_text, which = spec.rsplit("@", 1)
    elif "@" in spec and Path(spec.rsplit("@", 1)[0]).is_dir() and not Path(spec).exists():
        # A run folder with a selector other than best/final (e.g. @latest): say so, not "no such run".
        raise _unknown_spec(spec, f"unknown model selector '@{spec.rsplit('@', 1)[1]}'; use @best or @final")
    path = Path(path_text)
    if path.is_file() and path.suffix == ".zip":
        stem_which = {"best_model": "best", "final_model": "final"}.get(path.stem)
        if stem_which is None:
            raise _unknown_spec(spec, "a model zip must be best_model.zip or final_model.zip inside a run directory")
        path, which = path.parent, stem_which
    if path.is_dir():
        if not (path / "config.yaml").is_file():
            raise _unknown_spec(spec, f"directory {path} has no config.yaml (not a `towfish train` run)")
        return load_run(path, which)
    raise _unknown_spec(spec, "not a registered controller and no such run directory")


@dataclasses.dataclass
class Entry:
    """A policy under evaluation: its spec, table label, kind (one of :data:`KINDS`) and actuator set.

    ``batched``: whether ``predict`` maps a batch row by row (None: not probed yet, see
    :func:`towfish_agents.evaluation.rollout.predicts_batches`).
    """

    spec: str
    label: str
    kind: str
    actuators: str
    policy: Policy
    batched: bool | None = None
    _by_limits: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in CONTROLLER_KINDS:
            raise ValueError(f"Entry {self.label!r}: kind={self.kind!r} is not allowed; choose one of {KINDS}")

    def for_scenario(self, scenario: Scenario) -> Policy:
        """The policy to run in ``scenario`` (model-based kinds are rebuilt for the scenario's model and limits)."""
        if not CONTROLLER_KINDS[self.kind].per_scenario:
            return self.policy
        limits = scenario.limits
        params = getattr(scenario, "params", None)  # the env's nominal model: the design model
        key = limits if params is None or params == TowFishParams() else (params, limits)
        if key not in self._by_limits:
            self._by_limits[key] = resolve_policy(self.spec, params=params, limits=limits)
        return self._by_limits[key]


def make_entry(spec: str) -> Entry:
    """Resolve ``spec`` and describe it for the tables (kind and label from its registration)."""
    policy = resolve_policy(spec)
    found = lookup(spec)
    actuators = getattr(policy, "actuators", None)
    if actuators is None:
        env_kwargs = getattr(policy, "env_kwargs", {}) or {}
        actuators = env_kwargs.get("actuators", "both")
    allowed = (*ACTUATOR_SETS, *_actuator_sets_3d())
    if actuators not in allowed:
        raise ValueError(f"policy {spec!r}: actuators {actuators!r} not in {allowed}")
    if found is not None:
        kind, label = found[0].kind, found[0].make_label(spec, policy)
    else:  # a run directory: say which checkpoint
        kind, label = "learned", getattr(policy, "name", None) or spec
        model_path = getattr(policy, "model_path", None)
        if model_path is not None:
            label = f"{label}@{'best' if Path(model_path).name == 'best_model.zip' else 'final'}"
    return Entry(spec=spec, label=str(label), kind=kind, actuators=actuators, policy=policy)


def _actuator_sets_3d() -> tuple[str, ...]:
    from towfish_env.models.towfish3d import TOWFISH3D

    return tuple(TOWFISH3D.actuator_sets)


def trained_speeds(entry: Entry) -> tuple[float, float] | None:
    """The speed range a learned policy was trained on (None: any / unknown)."""
    speed = (getattr(entry.policy, "env_kwargs", None) or {}).get("speed")
    if speed is None:
        return None
    if isinstance(speed, (list, tuple)):
        return float(speed[0]), float(speed[1])
    return float(speed), float(speed)


def learned_limits_warning(entry: Entry, scenario: Scenario) -> str | None:
    """A warning if the policy was trained with another action scale than this scenario's (TowFish3D-v0: the
    training config cannot change its limits, so there is nothing to compare)."""
    if scenario.env_id == "TowFish3D-v0":
        return None
    env_kwargs = getattr(entry.policy, "env_kwargs", None) or {}
    trained = {**dataclasses.asdict(ActuatorLimits()), **(env_kwargs.get("limits") or {})}
    trained.update({k: v for k, v in env_kwargs.items() if k in trained})
    here = dataclasses.asdict(scenario.limits)
    diff = {k: (trained[k], here[k]) for k in ("fin_max_deg", "force_max") if trained[k] != here[k]}
    if diff:
        return f"{entry.label} was trained with action scale {diff} (trained, scenario) != {scenario.id}'s"
    return None


__all__ = [
    "KINDS",
    "LQI_VARIANTS",
    "POLICY_FORMS",
    "Entry",
    "PassivePolicy",
    "Policy",
    "learned_limits_warning",
    "load_run",
    "make_entry",
    "resolve_policy",
    "trained_speeds",
]
