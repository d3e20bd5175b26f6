"""The nonlinear MPC of TowFish3D-v0: :class:`~towfish_env.control.model_mpc.ModelMPCPolicy` on the 6-DOF model.

The settings of ``benchmarks/towfish3d_optimum.py``'s grid (docs/towfish3d.md, "The MPC and J* through the model
interface") and of the ``mpc3d[:<actuators>]`` policy spec: the servo-path relaxation, every model step one env
period, RK4 sub-steps by :class:`~towfish_env.control.mpc.MPCConfig`'s rule, the horizon below, IPOPT's caps
MPCConfig's (2 s CPU per solve).
"""

from __future__ import annotations

import types
from typing import Any

from towfish_env.control.model_mpc import ModelMPCPolicy
from towfish_env.control.mpc import MPCConfig
from towfish_env.models.towfish3d import TOWFISH3D

__all__ = ["MPC_HORIZON_S", "mpc3d_config", "mpc3d_policy"]

MPC_HORIZON_S = 1.5
"""The 6-DOF MPC's horizon (s) at 3 m/s (15 periods); at lower speeds it grows as l/V̄ within the 40-sub-step budget."""


def mpc3d_config(speed: float, params: Any = None) -> MPCConfig:
    """The 6-DOF MPC's config at ``speed`` (m/s): every model step one env period (the servo-path relaxation needs
    them alike), RK4 sub-steps by MPCConfig's rule (2 at 3 m/s, 1 at 0.5 m/s), 15 periods at 3 m/s and as many as
    the 40-sub-step budget allows below."""
    params = TOWFISH3D.default_params() if params is None else params
    base = MPCConfig(step_time_units=0.0)
    n_sub = base.later_substeps(types.SimpleNamespace(length=params.longitudinal.length), speed)
    horizon = min(40 // n_sub, max(15, round(MPC_HORIZON_S * 3.0 / speed / 0.1)))
    return MPCConfig(horizon=horizon, substep_budget=None, n_substeps=n_sub, model_substeps=n_sub, step_time_units=0.0)


def mpc3d_policy(actuators: str = "all", params: Any = None, limits: Any = None) -> ModelMPCPolicy:
    """The 6-DOF MPC on ``actuators`` with :func:`mpc3d_config` at each observed speed, named ``mpc3d:<actuators>``."""
    params = TOWFISH3D.default_params() if params is None else params
    policy = ModelMPCPolicy(
        TOWFISH3D, actuators, params=params, limits=limits, config=mpc3d_config(3.0, params), servo_path=True,
        config_at=lambda speed: mpc3d_config(speed, params),
    )  # fmt: skip
    policy.name = f"mpc3d:{actuators}"
    return policy
