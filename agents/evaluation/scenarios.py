"""The versioned evaluation suite: fixed, seeded scenarios, disjoint from training seeds.

A suite is a YAML file in ``agents/scenarios/`` (``suite_v1.yaml``): a list of scenario templates
(reset options, env kwargs, seeds, which actuator sets and controller kinds apply) run at each of
the suite's speeds. :func:`load_suite` validates it; :meth:`Suite.scenarios` expands the templates
at one speed into :class:`Scenario` objects, each of which builds its own raw env.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import gymnasium as gym

import towfish_env  # noqa: F401  (registers TowFish-v0)
from towfish_agents.common.evaluation_names import DEFAULT_SUITE, EVAL_SEED_MIN
from towfish_agents.common.yaml_io import read_yaml
from towfish_agents.evaluation.controllers import KINDS, runs_as
from towfish_env.envs.towfish_v0 import ACTUATOR_SETS
from towfish_env.physics.parameters import BIAS_LIMITS, SPEED_RANGE, ActuatorLimits, Disturbances, TowFishParams

CONTROLLER_KINDS = tuple(dict.fromkeys(k.runs_as for k in KINDS.values()))
"""The controller classes a scenario's ``controllers`` may list (``lqr``: model-based, ``learned``);
each registered kind runs as one of them (:data:`towfish_agents.evaluation.controllers.KINDS`)."""
_TEMPLATE_KEYS = {
    "id",
    "description",
    "reset_options",
    "env_kwargs",
    "seed_start",
    "episodes",
    "settling",
    "actuators",
    "controllers",
}
_SUITE_KEYS = {"name", "version", "speeds", "scenarios", "goal_scenarios", "env_id"}
ENV_IDS = ("TowFish-v0", "TowFish-v1", "TowFishWaves-v1", "TowFishWaves-v2", "TowFish3D-v0")
"""Env ids a suite may name (``env_id``, default TowFish-v0); only TowFish-v1 takes ``randomize``,
only the waves envs the sea and tow arguments of :data:`WAVES_FIELDS`
(:data:`WAVES_V2_FIELDS`); a TowFish3D-v0 suite takes that env's
own arguments (:data:`ENV3D_FIELDS`), reset options and actuator sets."""
ENV3D_FIELDS = (
    "initial_yaw_deg", "initial_roll_deg", "kick_rate", "kick_std_deg_s", "current", "current_time",
    "ship_turn_deg", "ship_turn_time", "failure_penalty",
)  # fmt: skip
"""The TowFish3D-v0 arguments a TowFish3D suite's scenario may set (speed and actuators come from the run)."""
RESET3D_OPTIONS = ("initial_yaw_deg", "initial_roll_deg", "state")
_ENV3D_KICK_RATE = 0.1
"""TowFish3D-v0's default ``kick_rate`` (1/s)."""
WAVES_FIELDS = ("sea_state", "waves", "cable", "vessel", "primary_cable", "secondary_cable", "wave_ramp_s")
"""TowFishWaves-v1's sea and cable arguments."""
WAVES_V2_FIELDS = ("sea_state", "waves", "vessel", "wave_ramp_s", "rig", "integrator", "n_substeps")
"""TowFishWaves-v2's sea and tow arguments."""
_WAVES_IDS = {"TowFishWaves-v1": WAVES_FIELDS, "TowFishWaves-v2": WAVES_V2_FIELDS}
_V1_PHYSICS_IDS = ("TowFish-v1", "TowFishWaves-v1", "TowFishWaves-v2")
_LIMIT_FIELDS = tuple(f.name for f in dataclasses.fields(ActuatorLimits))
_DISTURBANCE_FIELDS = tuple(f.name for f in dataclasses.fields(Disturbances))


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One scenario at one speed: how to build the env and how to reset each episode."""

    id: str
    description: str
    speed: float
    reset_options: dict[str, Any]
    env_kwargs: dict[str, Any]
    seeds: tuple[int, ...]
    settling: bool
    actuators: tuple[str, ...]
    controllers: tuple[str, ...]
    env_id: str = "TowFish-v0"

    @property
    def limits(self) -> ActuatorLimits:
        """The actuator limits of this scenario's env (TowFish3D-v0: its default TowFish3DLimits)."""
        if self.env_id == "TowFish3D-v0":
            from towfish_env.physics.dynamics3d_params import TowFish3DLimits

            return TowFish3DLimits()
        given = {k: v for k, v in self.env_kwargs.items() if k in _LIMIT_FIELDS}
        if self.env_id in _V1_PHYSICS_IDS:
            from towfish_env.envs.towfish_v1 import v1_limits

            return v1_limits(**given)
        return ActuatorLimits(**given)

    @property
    def params(self) -> TowFishParams:
        """The nominal physical parameters of this scenario's env (what an LQR is designed on;
        with ``randomize`` the plant's coefficients are drawn around them)."""
        if self.env_id == "TowFish3D-v0":
            from towfish_env.physics.dynamics3d_params import TowFish3DParams

            return TowFish3DParams()
        if self.env_id in _V1_PHYSICS_IDS:
            from towfish_env.envs.towfish_v1 import v1_params

            return v1_params()
        return TowFishParams()

    @property
    def random(self) -> bool:
        """True if episodes differ from one another (kicks on, a random initial pitch or drawn coefficients)."""
        if self.env_id == "TowFish3D-v0":
            kicks = float(self.env_kwargs.get("kick_rate", _ENV3D_KICK_RATE)) > 0.0
            fixed = {"initial_yaw_deg", "initial_roll_deg"} <= set(self.reset_options) or "state" in self.reset_options
            return kicks or not fixed
        kicks = float(self.env_kwargs.get("kick_rate", Disturbances().kick_rate)) > 0.0
        drawn = bool(self.env_kwargs.get("randomize", False))  # True, "bias" or a dict
        sea = self.env_id in _WAVES_IDS and self.env_kwargs.get("sea_state", 4) is not None
        return kicks or drawn or sea or not ({"initial_pitch_deg", "state"} & set(self.reset_options))

    @property
    def settings(self) -> dict[str, Any]:
        """What defines this scenario's episodes besides the seed: env id, speed, env kwargs, reset options."""
        out = {
            "env_id": self.env_id,
            "speed": float(self.speed),
            "env_kwargs": dict(self.env_kwargs),
            "reset_options": dict(self.reset_options),
        }
        defaults = resolved_defaults(self.env_id, self.env_kwargs)
        if defaults:
            out["resolved_defaults"] = defaults
        return out

    @property
    def digest(self) -> str:
        """A short SHA-256 of :attr:`settings`: two scenarios with the same digest run the same episodes per seed."""
        return settings_digest(self.settings)

    def applies_to(self, kind: str, actuators: str) -> bool:
        """Whether a controller of ``kind`` (a registered kind, or a class of :data:`CONTROLLER_KINDS`)
        on ``actuators`` runs here."""
        cls = kind if kind in CONTROLLER_KINDS else runs_as(kind)
        return cls in self.controllers and actuators in self.actuators

    def make_env(self, actuators: str) -> gym.Env:
        """The raw evaluation env (registered time limit, no wrappers of ours)."""
        return gym.make(self.env_id, speed=self.speed, actuators=actuators, **self.env_kwargs)


def resolved_defaults(env_id: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """What an env takes from its own defaults that a scenario does not spell out and that may change
    between versions of the package: for TowFishWaves-v2 the rig (a digest of every field of the preset
    or rig the scenario names, its default when it names none) and the implicit step's default sub-steps.
    Part of :attr:`Scenario.settings`, so episodes run on another default rig are not reused as these."""
    if env_id != "TowFishWaves-v2":
        return {}
    import inspect

    from towfish_env.envs.towfish_waves_v2 import IMPLICIT_SUBSTEPS, TowFishWavesV2Env
    from towfish_env.sea.tow.rig import rig_arg

    default_rig = inspect.signature(TowFishWavesV2Env.__init__).parameters["rig"].default
    rig = rig_arg(env_kwargs.get("rig", default_rig))
    return {"rig": settings_digest(dataclasses.asdict(rig)), "implicit_substeps": IMPLICIT_SUBSTEPS}


def settings_digest(settings: dict[str, Any]) -> str:
    """Short SHA-256 (16 hex digits) of a JSON-serializable settings mapping (key order does not matter)."""
    text = json.dumps(settings, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclasses.dataclass(frozen=True)
class Suite:
    """A validated evaluation suite (see ``agents/scenarios/suite_v1.yaml``)."""

    name: str
    version: int
    speeds: tuple[float, ...]
    templates: tuple[dict[str, Any], ...]
    goal_scenarios: tuple[str, ...]
    source: str
    env_id: str = "TowFish-v0"

    @property
    def scenario_ids(self) -> tuple[str, ...]:
        return tuple(t["id"] for t in self.templates)

    @property
    def packaged(self) -> bool:
        """True if loaded from the package's ``scenarios/`` folder (by name), not from a YAML path elsewhere."""
        packaged_dir = Path(str(resources.files("towfish_agents") / "scenarios")).resolve()
        return Path(self.source).resolve().parent == packaged_dir

    def check_speed(self, speed: float) -> float:
        """Return ``speed`` if the suite defines it, else raise a ValueError listing the allowed ones."""
        for v in self.speeds:
            if math.isclose(float(speed), v, abs_tol=1e-9):
                return v
        raise ValueError(f"speed {speed} m/s is not in {self.name}; allowed speeds: {list(self.speeds)}")

    def scenarios(self, speed: float, episodes: int | None = None, only: Sequence[str] | None = None) -> list[Scenario]:
        """Expand the templates at ``speed``.

        ``episodes`` caps the number of seeds per scenario (the first ones, so a short run is a
        prefix of the full one); ``only`` selects scenario ids.
        """
        speed = self.check_speed(speed)
        if episodes is not None and episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {episodes}")
        if only:
            unknown = set(only) - set(self.scenario_ids)
            if unknown:
                raise ValueError(f"unknown scenario(s) {sorted(unknown)}; {self.name} has {list(self.scenario_ids)}")
        out = []
        for t in self.templates:
            if only and t["id"] not in only:
                continue
            n = t["episodes"] if episodes is None else min(t["episodes"], episodes)
            out.append(
                Scenario(
                    id=t["id"],
                    description=t["description"],
                    speed=speed,
                    reset_options=dict(t["reset_options"]),
                    env_kwargs=dict(t["env_kwargs"]),
                    seeds=tuple(range(t["seed_start"], t["seed_start"] + n)),
                    settling=bool(t["settling"]),
                    actuators=tuple(t["actuators"]),
                    controllers=tuple(t["controllers"]),
                    env_id=self.env_id,
                )
            )
        return out


def _suite_path(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") and path.exists():
        return path
    packaged = resources.files("towfish_agents") / "scenarios" / f"{name_or_path}.yaml"
    if packaged.is_file():
        return Path(str(packaged))
    available = sorted(
        p.name.removesuffix(".yaml") for p in (resources.files("towfish_agents") / "scenarios").iterdir()
    )
    raise FileNotFoundError(f"no evaluation suite {name_or_path!r}; packaged suites: {available}, or a .yaml path")


def _check_seeds(where: str, tid: str, t: dict[str, Any], seen_seeds: dict[int, str]) -> int:
    """The template's first seed; refuses seeds of the training range and seeds of two scenarios."""
    if int(t["episodes"]) < 1:
        raise ValueError(f"{where}: scenario {tid!r}: episodes must be >= 1")
    start = int(t["seed_start"])
    if start < EVAL_SEED_MIN:
        raise ValueError(f"{where}: scenario {tid!r}: seed_start {start} < {EVAL_SEED_MIN} (reserved for training)")
    for s in range(start, start + int(t["episodes"])):
        if s in seen_seeds:
            raise ValueError(f"{where}: seed {s} used by both {seen_seeds[s]!r} and {tid!r}")
        seen_seeds[s] = tid
    return start


def _load_suite3d(raw: dict[str, Any], path: Path, where: str, speeds: tuple[float, ...]) -> Suite:
    """A TowFish3D-v0 suite: each scenario's env arguments and reset options are the 6-DOF env's, checked by
    building the env and resetting it once; actuator sets are its own (``all``, ``lateral``, ...)."""
    from towfish_env.envs.towfish3d_v0 import TowFish3DEnv
    from towfish_env.models.towfish3d import TOWFISH3D

    actuator_sets = tuple(TOWFISH3D.actuator_sets)
    templates, seen_seeds = [], {}
    for t in raw["scenarios"]:
        tid = t.get("id", "?")
        unknown, missing = set(t) - _TEMPLATE_KEYS, _TEMPLATE_KEYS - set(t)
        if unknown or missing:
            raise ValueError(f"{where}: scenario {tid!r}: unknown keys {sorted(unknown)}, missing {sorted(missing)}")
        bad_env = set(t["env_kwargs"]) - set(ENV3D_FIELDS)
        if bad_env:
            raise ValueError(
                f"{where}: scenario {tid!r}: env_kwargs {sorted(bad_env)} not allowed: {sorted(ENV3D_FIELDS)}"
            )
        bad_reset = set(t["reset_options"]) - set(RESET3D_OPTIONS)
        if bad_reset:
            raise ValueError(
                f"{where}: scenario {tid!r}: reset_options {sorted(bad_reset)} not allowed: {list(RESET3D_OPTIONS)}"
            )
        if not t["actuators"] or not set(t["actuators"]) <= set(actuator_sets):
            raise ValueError(f"{where}: scenario {tid!r}: actuators must be a subset of {actuator_sets}")
        if not set(t["controllers"]) <= set(CONTROLLER_KINDS):
            raise ValueError(f"{where}: scenario {tid!r}: controllers must be a subset of {CONTROLLER_KINDS}")
        if t["settling"]:
            raise ValueError(f"{where}: scenario {tid!r}: settling (of an initial pitch) is not measured in 3-D")
        start = _check_seeds(where, tid, t, seen_seeds)
        for speed in speeds:  # the env is the one source of its ranges: a bad value fails here, naming the field
            try:
                env = TowFish3DEnv(speed=speed, **t["env_kwargs"])
                env.reset(seed=start, options=dict(t["reset_options"]))
                env.close()
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{where}: scenario {tid!r}: {exc}") from None
        templates.append({**t, "seed_start": start, "episodes": int(t["episodes"])})
    ids = [t["id"] for t in templates]
    if len(set(ids)) != len(ids):
        raise ValueError(f"{where}: duplicate scenario ids in {ids}")
    goal = tuple(raw.get("goal_scenarios", ()))
    if not set(goal) <= set(ids):
        raise ValueError(f"{where}: goal_scenarios {goal} must be scenario ids {ids}")
    return Suite(str(raw["name"]), int(raw["version"]), speeds, tuple(templates), goal, str(path), "TowFish3D-v0")


def load_suite(name_or_path: str | Path = DEFAULT_SUITE) -> Suite:
    """Load and validate a suite by packaged name (``"suite_v1"``) or YAML path."""
    path = _suite_path(name_or_path)
    raw = read_yaml(path)  # a key given twice is an error, not "last wins"
    where = f"{path.name}"
    if not isinstance(raw, dict):
        raise ValueError(f"{where}: expected a mapping at the top level")
    unknown = set(raw) - _SUITE_KEYS
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {sorted(unknown)}; allowed: {sorted(_SUITE_KEYS)}")
    env_id = raw.get("env_id", "TowFish-v0")
    if env_id not in ENV_IDS:
        raise ValueError(f"{where}: env_id {env_id!r} is not allowed; choose one of {ENV_IDS}")
    speeds = tuple(float(v) for v in raw["speeds"])
    for v in speeds:
        if not SPEED_RANGE[0] <= v <= SPEED_RANGE[1]:
            raise ValueError(f"{where}: speed {v} outside the env's range {SPEED_RANGE} m/s")
    if env_id == "TowFish3D-v0":
        return _load_suite3d(raw, path, where, speeds)
    templates = []
    seen_seeds: dict[int, str] = {}
    allowed_env = set(_LIMIT_FIELDS) | set(_DISTURBANCE_FIELDS) | ({"randomize"} if env_id == "TowFish-v1" else set())
    allowed_env |= set(_WAVES_IDS.get(env_id, ()))
    allowed_env |= set(BIAS_LIMITS) if env_id == "TowFish-v1" else set()  # the asymmetries
    for t in raw["scenarios"]:
        tid = t.get("id", "?")
        unknown = set(t) - _TEMPLATE_KEYS
        missing = _TEMPLATE_KEYS - set(t)
        if unknown or missing:
            raise ValueError(f"{where}: scenario {tid!r}: unknown keys {sorted(unknown)}, missing {sorted(missing)}")
        bad_env = set(t["env_kwargs"]) - allowed_env
        if bad_env:
            raise ValueError(
                f"{where}: scenario {tid!r}: env_kwargs {sorted(bad_env)} not allowed: {sorted(allowed_env)}"
            )
        bad_reset = set(t["reset_options"]) - {"initial_pitch_deg", "state"}
        if bad_reset:
            raise ValueError(f"{where}: scenario {tid!r}: reset_options {sorted(bad_reset)} not allowed")
        if not set(t["actuators"]) <= set(ACTUATOR_SETS):
            raise ValueError(f"{where}: scenario {tid!r}: actuators must be a subset of {ACTUATOR_SETS}")
        if not set(t["controllers"]) <= set(CONTROLLER_KINDS):
            raise ValueError(f"{where}: scenario {tid!r}: controllers must be a subset of {CONTROLLER_KINDS}")
        if t["settling"] and not t["reset_options"].get("initial_pitch_deg"):
            raise ValueError(f"{where}: scenario {tid!r}: settling needs a nonzero reset_options.initial_pitch_deg")
        start = _check_seeds(where, tid, t, seen_seeds)
        # Build the parameter objects once so a bad value fails at load time, naming the field.
        ActuatorLimits(**{k: v for k, v in t["env_kwargs"].items() if k in _LIMIT_FIELDS})
        Disturbances(**{k: v for k, v in t["env_kwargs"].items() if k in _DISTURBANCE_FIELDS})
        TowFishParams(**{k: v for k, v in t["env_kwargs"].items() if k in BIAS_LIMITS})
        if "randomize" in t["env_kwargs"]:
            from towfish_env.envs.towfish_v1 import check_randomize

            check_randomize(t["env_kwargs"]["randomize"])
        if env_id in _WAVES_IDS:
            from towfish_env.envs.towfish_waves_v1 import check_sea

            kw = t["env_kwargs"]
            check_sea(*([kw["sea_state"]] if "sea_state" in kw else []), kw.get("waves"))
        templates.append({**t, "seed_start": start, "episodes": int(t["episodes"])})
    ids = [t["id"] for t in templates]
    if len(set(ids)) != len(ids):
        raise ValueError(f"{where}: duplicate scenario ids in {ids}")
    goal = tuple(raw.get("goal_scenarios", ()))
    if not set(goal) <= set(ids):
        raise ValueError(f"{where}: goal_scenarios {goal} must be scenario ids {ids}")
    return Suite(
        name=str(raw["name"]),
        version=int(raw["version"]),
        speeds=speeds,
        templates=tuple(templates),
        goal_scenarios=goal,
        source=str(path),
        env_id=env_id,
    )
