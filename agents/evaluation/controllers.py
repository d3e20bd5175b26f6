"""The controller registry: a policy spec's name -> how to build it, its kind and its table label.

A spec is ``<name>[:<arg>[:<arg>...]]`` (``lqr:fins:clipped``, ``mpc``, ``passive:mass``,
``pretrained:sac_sampling``); anything whose first field is not a registered name is read as a
``towfish train`` run directory (see :mod:`towfish_agents.evaluation.specs`). Adding a controller is
one module with a factory and one :func:`register` call::

    def make_pid(actuators: str = "both", *, params=None, limits=None):
        return PIDPolicy(actuators, params=params, limits=limits)

    register("pid", make_pid, kind="lqr", form="'pid[:<actuators>]' (cascaded PID depth autopilot)")

after which ``towfish evaluate --policy pid:fins`` runs it on every scenario where the LQR runs,
rebuilt for each scenario's limits, as a default reference of every learned policy on its
actuators (kind ``lqr``) and usable as ``--reference``.

The factory takes the spec's ``:`` fields as positional strings and the keywords ``params``
(:class:`~towfish_env.physics.parameters.TowFishParams`, the scenario's design model; None: nominal) and
``limits`` (:class:`~towfish_env.physics.parameters.ActuatorLimits`; None: the defaults), and returns an
object with SB3's ``predict``. A bad field raises ValueError (reported as an unknown policy with
the accepted forms); too many fields are refused before the factory runs.

Kinds (:data:`KINDS`) say how the evaluation treats a controller: where it runs in a suite
(``runs_as``: a scenario's ``controllers: [lqr, learned]`` list), whether it is a default
reference of the paired comparison, and whether it is rebuilt for each scenario's model and limits.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Callable
from typing import Any

__all__ = [
    "KINDS",
    "Controller",
    "ControllerKind",
    "is_reference",
    "kind_of",
    "lookup",
    "policy_forms",
    "register",
    "registered",
    "runs_as",
]


@dataclasses.dataclass(frozen=True)
class ControllerKind:
    """How the evaluation treats the controllers of one kind."""

    name: str
    runs_as: str
    """The suite controller class whose scenarios it runs on: ``"lqr"`` (model-based) or ``"learned"``."""
    reference: bool
    """A default reference of the paired comparison (every learned policy is compared against it)."""
    per_scenario: bool
    """Rebuilt for each scenario's design model and actuator limits (model-based controllers)."""


KINDS: dict[str, ControllerKind] = {
    k.name: k
    for k in (
        ControllerKind("lqr", runs_as="lqr", reference=True, per_scenario=True),
        ControllerKind("mpc", runs_as="lqr", reference=True, per_scenario=True),
        ControllerKind("learned", runs_as="learned", reference=False, per_scenario=False),
        ControllerKind("baseline", runs_as="lqr", reference=False, per_scenario=False),
    )
}
"""Entry kinds: the LQR variants, the MPC, trained agents, and the passive fish (a floor, not a controller)."""


@dataclasses.dataclass(frozen=True)
class Controller:
    """A registered controller: its spec name, factory, kind and how its table label is made."""

    name: str
    factory: Callable[..., Any]
    kind: str
    label: Callable[[str, Any], str] | None = None
    """``label(spec, policy)`` for the tables; None: the policy's ``name`` attribute, else the spec."""
    form: str = ""
    """One line for the list of accepted specs in error messages and ``--help``."""

    def make_label(self, spec: str, policy: Any) -> str:
        if self.label is not None:
            return str(self.label(spec, policy))
        return str(getattr(policy, "name", None) or spec)

    def build(self, spec: str, args: tuple[str, ...], params: Any = None, limits: Any = None) -> Any:
        """The policy of ``spec`` (``args``: its fields after the name); ValueError on a bad spec."""
        try:
            inspect.signature(self.factory).bind(*args, params=params, limits=limits)
        except TypeError as exc:
            raise ValueError(f"{self.name} takes other ':' fields ({exc})") from None
        return self.factory(*args, params=params, limits=limits)


_REGISTRY: dict[str, Controller] = {}


def register(
    name: str,
    factory: Callable[..., Any],
    kind: str,
    label: Callable[[str, Any], str] | None = None,
    form: str | None = None,
    replace: bool = False,
) -> Controller:
    """Make ``name[:<args>]`` a policy spec built by ``factory`` (see the module docstring).

    ``kind``: one of :data:`KINDS`. Registering a taken name raises ValueError unless ``replace``.
    """
    if not isinstance(name, str) or not name or ":" in name or "@" in name or "/" in name or name != name.strip():
        raise ValueError(f"controller name must be a non-empty string without ':', '@', '/' or spaces, got {name!r}")
    if kind not in KINDS:
        raise ValueError(f"kind={kind!r} is not allowed; choose one of {tuple(KINDS)}")
    if not callable(factory):
        raise TypeError(f"factory for {name!r} must be callable, got {type(factory).__name__}")
    if name in _REGISTRY and not replace:
        raise ValueError(f"controller {name!r} is already registered (pass replace=True to override it)")
    entry = Controller(name, factory, kind, label, form if form is not None else f"'{name}[:...]'")
    _REGISTRY[name] = entry
    return entry


def unregister(name: str) -> None:
    """Remove a registered controller (tests register temporary ones)."""
    _REGISTRY.pop(name, None)


def registered() -> tuple[str, ...]:
    """The registered spec names, in registration order."""
    return tuple(_REGISTRY)


def lookup(spec: str) -> tuple[Controller, tuple[str, ...]] | None:
    """The registered controller of ``spec`` and its ``:`` fields, or None (then: a run directory)."""
    name, *args = str(spec).strip().split(":")
    entry = _REGISTRY.get(name)
    return None if entry is None else (entry, tuple(args))


def policy_forms() -> tuple[str, ...]:
    """One line per accepted spec form: the registered controllers, then run directories."""
    return (
        *(c.form for c in _REGISTRY.values()),
        "a run directory written by `towfish train` (optionally '<dir>@best' or '<dir>@final')",
        "a model zip inside such a run directory (best_model.zip or final_model.zip)",
    )


def kind_of(spec: str) -> str:
    """The kind of a spec: its registered controller's, else ``"learned"`` (a run directory)."""
    found = lookup(spec)
    return "learned" if found is None else found[0].kind


def runs_as(kind: str) -> str:
    """The suite controller class (``"lqr"``/``"learned"``) a kind's controllers run as."""
    if kind not in KINDS:
        raise ValueError(f"kind={kind!r} is not allowed; choose one of {tuple(KINDS)}")
    return KINDS[kind].runs_as


def is_reference(kind: str) -> bool:
    """Whether controllers of ``kind`` are default references of the paired comparison."""
    return kind in KINDS and KINDS[kind].reference


# ----------------------------------------------------------------------------------------------
# The built-in controllers (factories import their modules only when a spec is resolved)
# ----------------------------------------------------------------------------------------------


def _actuator_sets() -> tuple[str, ...]:
    from towfish_env.envs.towfish_v0 import ACTUATOR_SETS

    return ACTUATOR_SETS


def _check_actuators(actuators: str, what: str) -> None:
    if actuators not in _actuator_sets():
        raise ValueError(f"{what}: actuators {actuators!r} not in {_actuator_sets()}")


def make_lqr(actuators: str = "both", variant: str | None = None, *, params: Any = None, limits: Any = None) -> Any:
    """``lqr[:<actuators>[:<variant>]]``: :class:`towfish_env.control.lqr.LQRPolicy`."""
    from towfish_env.control.lqr import DEFAULT_VARIANT, LQRPolicy

    _check_actuators(actuators, "lqr")
    if variant in LQI_VARIANTS:  # integral action on pitch (and depth with both actuators)
        from towfish_env.control.lqi import LQIPolicy

        return LQIPolicy(actuators, anti_windup=LQI_VARIANTS[variant], params=params, limits=limits)
    if variant is not None and variant not in LQRPolicy.variants:
        raise ValueError(f"LQR variant {variant!r} not in {(*LQRPolicy.variants, *LQI_VARIANTS)}")
    return LQRPolicy(actuators, DEFAULT_VARIANT if variant is None else variant, params=params, limits=limits)


def make_mpc(
    actuators: str = "both",
    solver: str | None = None,
    estimator: str | None = None,
    *,
    params: Any = None,
    limits: Any = None,
) -> Any:
    """``mpc[:<actuators>[:rti|:offset-free[-economic][:<estimator>]]]``: :class:`towfish_env.control.mpc.MPCPolicy`
    (IPOPT), with ``rti`` :class:`towfish_env.control.mpc_rti.RTIMPCPolicy` (real-time SQP on the same problem),
    with ``offset-free`` :class:`towfish_env.control.mpc_offset_free.OffsetFreeMPCPolicy` (disturbance
    estimate and steady-state target; ``<estimator>`` a tuning of
    :data:`towfish_env.control.mpc_offset_free.ESTIMATORS`, default ``default``)."""
    if actuators not in _actuator_sets():
        raise ValueError(f"mpc takes one of the actuator sets {_actuator_sets()}")
    if estimator is not None and solver not in ("offset-free", "offset-free-economic"):
        raise ValueError(f"mpc's fourth field (an estimator) needs 'offset-free[-economic]', got {solver!r}")
    if solver is None:
        from towfish_env.control.mpc import MPCPolicy

        return MPCPolicy(actuators, params=params, limits=limits)
    if solver in ("offset-free", "offset-free-economic"):
        from towfish_env.control.mpc_offset_free import ESTIMATORS, OffsetFreeMPCPolicy

        name = "default" if estimator is None else estimator
        if name not in ESTIMATORS:
            raise ValueError(f"mpc's estimator field must be one of {tuple(ESTIMATORS)}, got {estimator!r}")
        cost = "economic" if solver.endswith("economic") else "outputs"
        pol = OffsetFreeMPCPolicy(actuators, params=params, limits=limits, target_cost=cost, estimator=ESTIMATORS[name])
        if estimator is not None:
            pol.name += f":{estimator}"
        return pol
    if solver != "rti":
        raise ValueError(f"mpc's third field is 'rti', 'offset-free' or 'offset-free-economic', got {solver!r}")
    from towfish_env.control.mpc_rti import RTIMPCPolicy

    return RTIMPCPolicy(actuators, params=params, limits=limits)


def make_passive(actuators: str = "both", *, params: Any = None, limits: Any = None) -> Any:
    """``passive[:<actuators>]``: :class:`towfish_agents.evaluation.specs.PassivePolicy`."""
    from towfish_agents.evaluation.specs import PassivePolicy

    if actuators not in _actuator_sets():
        raise ValueError(f"passive takes one of the actuator sets {_actuator_sets()}")
    return PassivePolicy(actuators)


def make_pretrained(name: str, *, params: Any = None, limits: Any = None) -> Any:
    """``pretrained:<name>``: a shipped agent of ``agents/pretrained/``."""
    from towfish_agents.common.trained import available_pretrained, pretrained_dir
    from towfish_agents.evaluation.specs import load_run

    names = available_pretrained()
    if name not in names:
        raise ValueError(f"no shipped agent {name!r}; available: {names or 'none'}")
    return load_run(pretrained_dir() / name, None)


def make_lqr3d(actuators: str = "lateral", design: str | None = None, *, params: Any = None, limits: Any = None) -> Any:
    """``lqr3d[:<actuators>[:coupled]]``: :class:`towfish_env.models.towfish3d.LQR3DPolicy` for TowFish3D-v0 only
    (its actuator sets are not the TowFish suites' fins|mass|both, so no TowFish suite takes it as an entry)."""
    from towfish_env.models.towfish3d import TOWFISH3D, LQR3DPolicy
    from towfish_env.physics.dynamics3d_params import TowFish3DLimits, TowFish3DParams

    if actuators not in TOWFISH3D.actuator_sets:
        raise ValueError(f"lqr3d: actuators {actuators!r} not in {tuple(TOWFISH3D.actuator_sets)}")
    if design not in (None, "coupled"):
        raise ValueError(f"lqr3d's design field is 'coupled' (the full-state LQR), got {design!r}")
    if params is not None and not isinstance(params, TowFish3DParams):
        raise ValueError(f"lqr3d drives TowFish3D-v0 only (TowFish3DParams), got params of {type(params).__name__}")
    if limits is not None and not isinstance(limits, TowFish3DLimits):
        raise ValueError(f"lqr3d drives TowFish3D-v0 only (TowFish3DLimits), got limits of {type(limits).__name__}")
    return LQR3DPolicy(actuators, coupled=design == "coupled", params=params, limits=limits)


def make_mpc3d(actuators: str = "all", current: str | None = None, *, params: Any = None, limits: Any = None) -> Any:
    """``mpc3d[:<actuators>[:current]]``: the 6-DOF MPC (:func:`towfish_env.control.mpc3d.mpc3d_policy`, the MPC of
    ``benchmarks/towfish3d_optimum.py``) for TowFish3D-v0 only, as ``lqr3d``; ``current``: with the cross-current
    estimated from its one-period prediction errors."""
    from towfish_env.control.mpc3d import mpc3d_policy
    from towfish_env.models.towfish3d import TOWFISH3D
    from towfish_env.physics.dynamics3d_params import TowFish3DLimits, TowFish3DParams

    if actuators not in TOWFISH3D.actuator_sets:
        raise ValueError(f"mpc3d: actuators {actuators!r} not in {tuple(TOWFISH3D.actuator_sets)}")
    if current not in (None, "current"):
        raise ValueError(f"mpc3d's third field is 'current' (the cross-current estimated), got {current!r}")
    if params is not None and not isinstance(params, TowFish3DParams):
        raise ValueError(f"mpc3d drives TowFish3D-v0 only (TowFish3DParams), got params of {type(params).__name__}")
    if limits is not None and not isinstance(limits, TowFish3DLimits):
        raise ValueError(f"mpc3d drives TowFish3D-v0 only (TowFish3DLimits), got limits of {type(limits).__name__}")
    return mpc3d_policy(actuators, params=params, limits=limits, current=current == "current")


def _spec_label(spec: str, policy: Any) -> str:
    return spec


LQI_VARIANTS = {"integral": "none", "integral-aw": "back-calculation"}
"""LQR variants with integral action (:class:`towfish_env.control.lqi.LQIPolicy`) and their anti-windup."""
_LQR_FORM = (
    "'lqr' (default variant, actuators both), 'lqr:<actuators>[:<variant>]' (actuators fins|mass|both), "
    "'lqr:<actuators>:integral[-aw]' (integral action on pitch, and depth with both; -aw: anti-windup)"
)
_PASSIVE_FORM = "'passive[:<actuators>]' (zero action: the uncontrolled fish, a floor for every controller)"
_MPC_FORM = (
    "'mpc[:<actuators>[:rti|:offset-free[-economic][:fast]]]' (constrained nonlinear MPC on the env's model, IPOPT "
    "or ':rti' real-time SQP; ':offset-free[-economic]': with a disturbance estimate and a steady-state target, "
    "pitch and depth at 0 or the cheapest steady state of cost (3), ':fast' its faster disturbance estimator; runs "
    "where the LQR runs)"
)
register("lqr", make_lqr, "lqr", form=_LQR_FORM)
register("passive", make_passive, "baseline", form=_PASSIVE_FORM)
register("mpc", make_mpc, "mpc", form=_MPC_FORM)
_LQR3D_FORM = (
    "'lqr3d[:<actuators>[:coupled]]' (TowFish3D-v0 only; actuators rudder|lateral_mass|lateral|longitudinal|all: "
    "the independent lateral and longitudinal LQRs, gain-scheduled over speed; 'all:coupled' the full-state LQR)"
)
register("lqr3d", make_lqr3d, "lqr", form=_LQR3D_FORM)
_MPC3D_FORM = (
    "'mpc3d[:<actuators>[:current]]' (TowFish3D-v0 only; actuators as lqr3d, default all: the nonlinear MPC on the "
    "6-DOF model with the servo-path relaxation, ~1-2 s CPU per step; ':current': it estimates the cross-current "
    "from its one-period prediction errors and plans with it)"
)
register("mpc3d", make_mpc3d, "mpc", form=_MPC3D_FORM)
register("pretrained", make_pretrained, "learned", label=_spec_label, form="'pretrained:<name>' (a shipped agent)")
