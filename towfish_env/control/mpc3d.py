"""The nonlinear MPC of TowFish3D-v0: :class:`~towfish_env.control.model_mpc.ModelMPCPolicy` on the 6-DOF model.

The settings of ``benchmarks/towfish3d_optimum.py``'s grid (docs/towfish3d.md, "The MPC and J* through the model
interface") and of the ``mpc3d[:<actuators>[:current]]`` policy spec: the servo-path relaxation with its
paths held to the env's ramp (:data:`PATH_HOLD`) at :data:`ENV_PROBLEM_BELOW` m/s and above, the env problem (the
servo ramp itself) below, every model step one env period, RK4 sub-steps by
:class:`~towfish_env.control.mpc.MPCConfig`'s rule, the horizon below, IPOPT's caps MPCConfig's (2 s CPU per solve).
With ``current=True`` the MPC estimates the cross-current from each period's prediction error (the model's
disturbance, one Gauss-Newton step per period: an offset-free disturbance estimate) and plans with it held over
the horizon; without, it plans with no current. ``economic`` (not a spec: measured, docs/towfish3d.md) puts the
terminal cost about that current's economic steady state instead of the trim; ``known_disturbances`` and
``episode_steps`` make the MPC a reference told the current or the episode's end in advance.
"""

from __future__ import annotations

import types
from typing import Any

from towfish_env.control.model_mpc import ModelMPCPolicy
from towfish_env.control.mpc import MPCConfig
from towfish_env.models.towfish3d import TOWFISH3D

__all__ = ["ENV_PROBLEM_BELOW", "MPC_HORIZON_S", "PATH_HOLD", "mpc3d_config", "mpc3d_policy", "relaxed_at"]

MPC_HORIZON_S = 1.5
"""The 6-DOF MPC's horizon (s) at 3 m/s (15 periods); at lower speeds it grows as l/V̄ within the 40-sub-step budget."""

PATH_HOLD = 10.0
""":attr:`~towfish_env.control.model_mpc.ModelProblem.path_hold` of the MPC: the relaxed servo paths pulled onto the
env's ramp. At 0 the plan swung the rudder within a period at no cost and commanded the small angle it ended at:
from a 2 cm track offset at 3 m/s its first rudder command was 0.13× the env problem's (with 10: 0.94×; 100: 1.0×),
and on the 3-s cross-current step at 3 m/s its J was 1.30× the LQR's (5.24; with 10: 4.29, the env problem 4.27).
Larger holds also tax the env's own ramp (its stage angles are not its end angle while it slews): on the 3-s
attitude start at 3 m/s J was 99.0 at 0, 98.7 at 1, 98.6 at 10 and 102.9 at 100 (the env problem 157, its solves
stalling at IPOPT's CPU cap)."""

ENV_PROBLEM_BELOW = 1.0
"""Speed (m/s) below which the MPC solves the env problem (the servo ramp, ``servo_path=False``) instead of the
relaxation. At 0.5 m/s the env problem converges (median 2 IPOPT iterations, no solve at the CPU cap) and on the
15-s attitude start costs J 37.84 against the held relaxation's 38.30 (the LQR 38.04); at 3 m/s its solves stall
at IPOPT's CPU cap (J 157 against 98.6 on the 3-s attitude start). Between the two speeds not measured."""


def relaxed_at(speed: float) -> bool:
    """Whether the MPC at ``speed`` (m/s) solves the servo-path relaxation (else the env problem)."""
    return speed >= ENV_PROBLEM_BELOW


def mpc3d_config(speed: float, params: Any = None) -> MPCConfig:
    """The 6-DOF MPC's config at ``speed`` (m/s): every model step one env period (the servo-path relaxation needs
    them alike), RK4 sub-steps by MPCConfig's rule (2 at 3 m/s, 1 at 0.5 m/s), 15 periods at 3 m/s and as many as
    the 40-sub-step budget allows below."""
    params = TOWFISH3D.default_params() if params is None else params
    base = MPCConfig(step_time_units=0.0)
    n_sub = base.later_substeps(types.SimpleNamespace(length=params.longitudinal.length), speed)
    horizon = min(40 // n_sub, max(15, round(MPC_HORIZON_S * 3.0 / speed / 0.1)))
    return MPCConfig(horizon=horizon, substep_budget=None, n_substeps=n_sub, model_substeps=n_sub, step_time_units=0.0)


def mpc3d_policy(
    actuators: str = "all",
    params: Any = None,
    limits: Any = None,
    current: bool = False,
    economic: bool | str = False,
    known_disturbances: Any = None,
    episode_steps: int | None = None,
) -> ModelMPCPolicy:
    """The 6-DOF MPC on ``actuators`` with :func:`mpc3d_config` at each observed speed, named ``mpc3d:<actuators>``
    (``mpc3d:<actuators>:current`` with ``current``: the cross-current estimated; module docstring). ``economic``:
    the terminal cost about the planned current's economic steady state (``True``/``"terminal"``; ``"rotated"`` with
    its multiplier's linear term; :class:`~towfish_env.control.model_mpc.ModelMPCPolicy`), name suffix
    ``-economic``.
    ``known_disturbances``: the episode's current told in advance (a clairvoyant reference, not a controller;
    :class:`~towfish_env.control.model_mpc.ModelMPCPolicy`), instead of ``current``'s estimate; ``episode_steps``: the
    episode's length told in advance (a reference too, name suffix ``-end``)."""
    if economic and not current and known_disturbances is None:
        raise ValueError("economic needs current=True or known_disturbances (the steady state of which current?)")
    params = TOWFISH3D.default_params() if params is None else params
    policy = ModelMPCPolicy(
        TOWFISH3D, actuators, params=params, limits=limits, config=mpc3d_config(3.0, params), servo_path=True,
        config_at=lambda speed: mpc3d_config(speed, params), path_hold=PATH_HOLD, estimate_disturbances=bool(current),
        economic=economic, known_disturbances=known_disturbances, servo_path_at=relaxed_at, episode_steps=episode_steps,
    )  # fmt: skip
    policy.name = f"mpc3d:{actuators}" + (":current" if current else "") + ("-economic" if economic and current else "")
    if known_disturbances is not None:
        policy.name = f"mpc3d:{actuators}:clairvoyant" + ("-economic" if economic else "")
    if episode_steps is not None:
        policy.name += "-end"
    return policy
