r"""TowFish3D-v0: the 6-DOF tow-fish with stern planes, a rudder and a moving mass on two rails.

Physics (:mod:`towfish_env.physics.dynamics3d`, docs/towfish3d.md)
    Kirchhoff's equations for hull + fluid + point mass in Fossen's form M(r) ν̇ + C(ν)ν + D(ν)ν + g(η) = τ,
    derived from the kinetic energy: a 2 m 4:1 neutrally buoyant spheroid towed at the nose by a constant-force
    cable toward the depressor's nominal position (L = 50 m ahead), Lamb's added mass, the paper's hull and fin
    lift/drag, a cruciform tail (two stern planes δS, an upper and a lower rudder fin δR), a point mass m̄ = 0.2 m
    at γ = 0.125 m below the axis on a longitudinal and a lateral rail (spring-damper, stops, force limits).
    The longitudinal coefficients are TowFish-v1's. Each control period of 0.1 s: fin and rudder servos ramp at
    their slew rates, rail forces held, 5 RK4 sub-steps, rail stops.

Description
    Regulate depth, pitch, lateral offset, roll and heading to the straight tow at a fixed nominal speed after an
    initial heading and roll error, under random roll and yaw kicks and an optional cross-current step.

Action Space
    Box(−1, 1, (n,), float32): the used inputs of the actuator set over their limits.

    | actuators | inputs (scale) |
    |---|---|
    | ``"all"`` | δS (25°), u_x (200 N), δR (25°), u_y (200 N) |
    | ``"lateral"`` | δR, u_y |
    | ``"rudder"`` | δR |
    | ``"lateral_mass"`` | u_y |
    | ``"longitudinal"`` | δS, u_x |

    Unused inputs are 0 (a fin at 0 commanded, a rail force of 0 N).

Observation Space
    Box(−high, high, (18,), float32): x̃ = T_x x of the 15 states [b3, θ, q, u − V̄, w, r_x, ṙ_x, y, φ, ψ, v, p,
    r, r_y, ṙ_y] (positions / l, angles in rad, rates · l/V̄, velocities / V̄), the applied δS and δR over their
    limits, and (V̄ − 1.75)/1.25. ``high``: :data:`OBS_HIGH` (θ, φ within ±90°, ψ within ±180°, depth and lateral
    offset within ±100 m); leaving it ends the episode.

Rewards
    −½ (x̃ᵀ Q x̃ + ũᵀ R ũ) Δt̃ on the state at the end of the step and the applied inputs, Q = 1000 on depth,
    pitch, lateral offset, roll and heading, R = diag(100, 1, 100, 1) (the model's default cost, the cost the
    LQR minimizes); minus ``failure_penalty`` on a failing step.

Starting State
    The straight tow with a heading drawn uniformly in ±``initial_yaw_deg`` and a roll in ±``initial_roll_deg``.
    ``reset(options=...)``: ``initial_yaw_deg`` / ``initial_roll_deg`` fix them; ``state`` gives the 15 physical
    states.

Episode End
    Terminated when the observation leaves its box or the state is not finite; truncated by the registration's
    time limit (600 steps, 60 s).

Arguments
    ``speed`` (m/s, [0.5, 3]), ``actuators``, ``params`` (TowFish3DParams), ``limits`` (TowFish3DLimits),
    ``initial_yaw_deg`` (15), ``initial_roll_deg`` (10), ``kick_rate`` (1/s, 0.1: Poisson roll and yaw kicks),
    ``kick_std_deg_s`` (10: std of the roll- and yaw-rate jump of a kick, an angular impulse), ``current``
    (m/s, 0: lateral cross-current, + starboard) switched on at ``current_time`` (s, 0), ``failure_penalty``
    (1000), ``n_substeps`` (5).

Version History
    v0: first version.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from towfish_env.models.towfish3d import TOWFISH3D
from towfish_env.physics import dynamics3d
from towfish_env.physics.dynamics3d_params import TowFish3DLimits, TowFish3DParams
from towfish_env.physics.parameters import check_range

__all__ = ["OBS_HIGH", "TowFish3DEnv"]

DT = 0.1
"""Control period (s)."""
_HALF_PI = math.pi / 2
OBS_HIGH = np.array(
    [50.0, _HALF_PI, 50.0, 5.0, 5.0, 1.0, 10.0, 50.0, _HALF_PI, math.pi, 5.0, 50.0, 50.0, 1.0, 10.0, 1.0, 1.0, 1.0],
    dtype=np.float32,
)
"""Observation bounds (nondimensional): depth and lateral offset 100 m, θ and φ 90°, ψ 180°, the rails' full
travel, rates · l/V̄ 50, velocities / V̄ 5 (ṙ 10), fin fractions and speed 1."""


class TowFish3DEnv(gym.Env):
    """See the module docstring."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        speed: float = 1.75,
        actuators: str = "all",
        params: TowFish3DParams | None = None,
        limits: TowFish3DLimits | None = None,
        initial_yaw_deg: float = 15.0,
        initial_roll_deg: float = 10.0,
        kick_rate: float = 0.1,
        kick_std_deg_s: float = 10.0,
        current: float = 0.0,
        current_time: float = 0.0,
        failure_penalty: float = 1000.0,
        n_substeps: int = 5,
        render_mode: str | None = None,
    ) -> None:
        model = TOWFISH3D
        self.speed = check_range("speed", speed, *model.speed_range)
        if not isinstance(actuators, str):
            raise TypeError(f"actuators must be a string, one of {tuple(model.actuator_sets)}; got {actuators!r}")
        self.actuators = actuators
        self.cols = list(model.check_actuators(actuators))
        if params is not None and not isinstance(params, TowFish3DParams):
            raise TypeError(f"params must be a TowFish3DParams, got {type(params).__name__}")
        if limits is not None and not isinstance(limits, TowFish3DLimits):
            raise TypeError(f"limits must be a TowFish3DLimits, got {type(limits).__name__}")
        self.params = model.default_params() if params is None else params
        self.limits = model.default_limits() if limits is None else limits
        self.initial_yaw_deg = check_range("initial_yaw_deg", initial_yaw_deg, 0.0, 90.0)
        self.initial_roll_deg = check_range("initial_roll_deg", initial_roll_deg, 0.0, 60.0)
        self.kick_rate = check_range("kick_rate", kick_rate, 0.0, 10.0)
        self.kick_std = math.radians(check_range("kick_std_deg_s", kick_std_deg_s, 0.0, 360.0))
        self.current = check_range("current", current, -2.0, 2.0)
        self.current_time = check_range("current_time", current_time, 0.0, 1e6)
        self.failure_penalty = check_range("failure_penalty", failure_penalty, 0.0, 1e9)
        self.n_substeps = int(check_range("n_substeps", n_substeps, 1, 100, integer=True))
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r} is not allowed; TowFish3D-v0 has no rendering (None)")
        self.render_mode = None
        self.model = model
        self._scale = model.action_scale(self.limits, actuators)
        self.action_space = spaces.Box(-1.0, 1.0, (len(self.cols),), dtype=np.float32)
        self.observation_space = spaces.Box(-OBS_HIGH, OBS_HIGH, dtype=np.float32)
        self._q = np.asarray(model.default_q, dtype=float)
        self._r = np.asarray(model.default_r, dtype=float)
        self._x = np.zeros(dynamics3d.N_STATE)
        self._u = np.zeros(dynamics3d.N_INPUT)
        self._applied = (0.0, 0.0)
        self._t = 0.0

    # --- helpers -------------------------------------------------------------------------------
    def _applied_inputs(self) -> np.ndarray:
        return np.array([self._applied[0], self._u[1], self._applied[1], self._u[3]])

    def _obs(self) -> np.ndarray:
        obs = self.model.encode_obs(self.params, self.limits, self.speed, self._x, self._applied_inputs())
        return np.clip(np.nan_to_num(obs), -OBS_HIGH, OBS_HIGH)

    def _info(self, cost: float, hits: tuple[bool, bool] = (False, False)) -> dict[str, Any]:
        x = self._x
        lon = self.limits.longitudinal
        return {
            "cost": cost,
            "depth_m": float(x[0]),
            "theta_deg": math.degrees(x[1]),
            "y_m": float(x[7]),
            "roll_deg": math.degrees(x[8]),
            "yaw_deg": math.degrees(x[9]),
            "delta_s_deg": math.degrees(self._applied[0]),
            "delta_r_deg": math.degrees(self._applied[1]),
            "u_x_N": float(self._u[1]),
            "u_y_N": float(self._u[3]),
            "rx_m": float(x[5]),
            "ry_m": float(x[13]),
            "fin_saturated": abs(self._applied[0]) >= math.radians(lon.fin_max_deg) * (1 - 1e-9),
            "rudder_saturated": abs(self._applied[1]) >= math.radians(self.limits.rudder_max_deg) * (1 - 1e-9),
            "rail_stop": bool(hits[0]),
            "lateral_rail_stop": bool(hits[1]),
            "current_m_s": self._current_now(),
        }

    def _current_now(self) -> float:
        return self.current if self._t >= self.current_time else 0.0

    # --- gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"initial_yaw_deg", "initial_roll_deg", "state"}
        if unknown:
            raise ValueError(
                f"reset options {sorted(unknown)} are not allowed; use initial_yaw_deg, initial_roll_deg or state"
            )
        if "state" in options:
            x0 = np.asarray(options["state"], dtype=float)
            if x0.shape != (dynamics3d.N_STATE,) or not np.all(np.isfinite(x0)):
                raise ValueError(
                    f"options['state'] must be 15 finite values {dynamics3d.STATE_NAMES}, got {options['state']!r}"
                )
        else:
            yaw = options.get("initial_yaw_deg")
            roll = options.get("initial_roll_deg")
            yaw = self.np_random.uniform(-self.initial_yaw_deg, self.initial_yaw_deg) if yaw is None else yaw
            roll = self.np_random.uniform(-self.initial_roll_deg, self.initial_roll_deg) if roll is None else roll
            yaw = check_range("initial_yaw_deg", float(yaw) if isinstance(yaw, np.floating) else yaw, -90.0, 90.0)
            roll = check_range("initial_roll_deg", float(roll) if isinstance(roll, np.floating) else roll, -60.0, 60.0)
            x0 = self.model.attitude_state(yaw_deg=yaw, roll_deg=roll)
        self._x = x0.copy()
        self._u = np.zeros(dynamics3d.N_INPUT)
        self._applied = (0.0, 0.0)
        self._t = 0.0
        return self._obs(), self._info(0.0)

    def step(self, action: np.ndarray):
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be {self.action_space.shape[0]} finite values in [-1, 1], got {action!r}")
        u = np.zeros(dynamics3d.N_INPUT)
        u[self.cols] = np.clip(a, -1.0, 1.0) * self._scale
        x = self.model.step(
            self.params, self.limits, self.speed, self._x, u, DT, self.n_substeps, self._applied, self._current_now()
        )
        applied, hits = self.model.last_applied, self.model.last_hits
        finite = bool(np.all(np.isfinite(x)))
        if not finite:  # keep the last finite state: no NaN leaves the env
            x, applied = self._x, self._applied
        if finite and self.kick_rate > 0.0 and self.np_random.random() < -math.expm1(-self.kick_rate * DT):
            roll_jump, yaw_jump = self.np_random.normal(0.0, self.kick_std, size=2)
            x = dynamics3d.kick(self.params, x, roll_rate=float(roll_jump), yaw_rate=float(yaw_jump))
        self._x, self._u, self._applied = x, u, applied
        self._t += DT
        xt = x * self.model.state_scale(self.params, self.speed)
        ut = self._applied_inputs() * self.model.input_scale(self.params, self.speed)
        dt_nd = DT / self.model.time_scale(self.params, self.speed)
        cost = 0.5 * float(xt @ (self._q * xt) + ut @ (self._r * ut)) * dt_nd
        raw = self.model.encode_obs(self.params, self.limits, self.speed, x, self._applied_inputs())
        terminated = bool(not finite or not np.all(np.isfinite(raw)) or np.any(np.abs(raw) > OBS_HIGH))
        if not math.isfinite(cost):
            cost, terminated = 0.0, True
        reward = -cost - (self.failure_penalty if terminated else 0.0)
        return self._obs(), float(reward), terminated, False, self._info(cost, hits)
