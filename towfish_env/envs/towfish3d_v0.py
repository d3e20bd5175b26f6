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
    initial heading and roll error, under random roll and yaw kicks, an optional cross-current step and an optional
    step of the ship's heading at the tow point.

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
    (m/s, 0: lateral cross-current, + starboard) switched on at ``current_time`` (s, 0), ``ship_turn_deg``
    (deg, 0: a step change of the ship's heading, + to starboard, at ``ship_turn_time`` s, 10; see
    :func:`ship_turn`), ``failure_penalty``
    (1000), ``n_substeps`` (5), ``render_mode`` (None or ``"rgb_array"``: the side view beside the top
    view, one (320, 960, 3) frame).

Version History
    v0: first version.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from towfish_env.envs import check_vector_arguments
from towfish_env.models.towfish3d import TOWFISH3D
from towfish_env.physics import dynamics3d
from towfish_env.physics.dynamics3d_params import TowFish3DLimits, TowFish3DParams
from towfish_env.physics.parameters import SPEED_HALF, SPEED_MID, check_range

__all__ = ["OBS_HIGH", "TowFish3DEnv", "TowFish3DVectorEnv", "ship_turn"]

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

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}
    dt = DT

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
        ship_turn_deg: float = 0.0,
        ship_turn_time: float = 10.0,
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
        self.ship_turn = math.radians(check_range("ship_turn_deg", ship_turn_deg, -90.0, 90.0))
        self.ship_turn_time = check_range("ship_turn_time", ship_turn_time, 0.0, 1e6)
        self._turn_step = round(self.ship_turn_time / DT)
        self.failure_penalty = check_range("failure_penalty", failure_penalty, 0.0, 1e9)
        self.n_substeps = int(check_range("n_substeps", n_substeps, 1, 100, integer=True))
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is not allowed; choose None or 'rgb_array'")
        self.render_mode = render_mode
        self._figs: tuple[Any, Any] = (None, None)
        self.model = model
        self._scale = model.action_scale(self.limits, actuators)
        self.action_space = spaces.Box(-1.0, 1.0, (len(self.cols),), dtype=np.float32)
        self.observation_space = spaces.Box(-OBS_HIGH, OBS_HIGH, dtype=np.float32)
        self._q = np.asarray(model.default_q, dtype=float)
        self._r = np.asarray(model.default_r, dtype=float)
        self._tx = model.state_scale(self.params, self.speed)
        self._tu = model.input_scale(self.params, self.speed)
        self._dt_nd = DT / model.time_scale(self.params, self.speed)
        self._high = model.input_limits(self.limits)
        self._x = np.zeros(dynamics3d.N_STATE)
        self._u = np.zeros(dynamics3d.N_INPUT)
        self._applied = (0.0, 0.0)
        self._t = 0.0

    # --- helpers -------------------------------------------------------------------------------
    def _applied_inputs(self) -> np.ndarray:
        return np.array([self._applied[0], self._u[1], self._applied[1], self._u[3]])

    def _obs(self) -> np.ndarray:
        raw = encode(self._x[None], np.asarray(self._applied)[None], self._tx, self._high, self.speed)[0]
        return np.clip(np.nan_to_num(raw), -OBS_HIGH, OBS_HIGH)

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

    def disturbance_schedule(self, n_steps: int) -> np.ndarray:
        """The model's known disturbances (the cross-current, m/s) over the next ``n_steps`` periods from a reset,
        (n_steps, 1): what :meth:`step` applies, for an optimal-control problem over the episode."""
        t, out = 0.0, np.zeros((int(n_steps), 1))
        for k in range(int(n_steps)):
            out[k, 0] = self.current if t >= self.current_time else 0.0
            t += DT
        return out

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
        u = np.zeros((1, dynamics3d.N_INPUT))
        u[0, self.cols] = np.clip(a, -1.0, 1.0) * self._scale
        if self.ship_turn and round(self._t / DT) == self._turn_step:
            self._x = ship_turn(self, self._x[None])[0]
        xs, applied, hits = dynamics3d.step_batch(
            self.params, self.limits, self.speed, self._x[None], u, np.asarray(self._applied)[None], DT,
            self.n_substeps, self._current_now(),
        )  # fmt: skip
        x, applied, finite = advance(self, self.np_random, self._x, self._applied, xs[0], applied[0])
        self._x, self._u, self._applied = x, u[0], applied
        self._t += DT
        raw, cost, terminated = outcome(self, x[None], np.asarray(applied)[None], u, np.array([finite]))
        reward = -cost[0] - (self.failure_penalty if terminated[0] else 0.0)
        hits_row = (bool(hits[0, 0]), bool(hits[0, 1]))
        return (
            np.clip(np.nan_to_num(raw[0]), -OBS_HIGH, OBS_HIGH),
            float(reward),
            bool(terminated[0]),
            False,
            (self._info(float(cost[0]), hits_row)),
        )

    # --- rendering -------------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """``render_mode="rgb_array"``: the side view of :func:`towfish_env.envs.rendering.draw_towfish` (depth,
        pitch, stern plane, longitudinal mass, cable) beside the top view (lateral offset, heading, rudder, lateral
        mass, cable, current), one (320, 960, 3) uint8 frame."""
        if self.render_mode is None:
            gym.logger.warn(
                'render() called without render_mode; use gym.make("TowFish3D-v0", render_mode="rgb_array")'
            )
            return None
        from towfish_env.envs.rendering import draw_top_view, draw_towfish

        side_fig, side = draw_towfish(
            self._figs[0], self.params.longitudinal, self._x[: len(dynamics3d.LONGITUDINAL)], self._applied[0],
            self.speed, self.limits.longitudinal,
        )  # fmt: skip
        top_fig, top = draw_top_view(
            self._figs[1], self.params, self.limits, self._x, self._applied[1], self._current_now()
        )
        self._figs = (side_fig, top_fig)
        return np.hstack([side, top])

    def close(self) -> None:
        import matplotlib.pyplot as plt

        for fig in self._figs:
            if fig is not None:
                plt.close(fig)
        self._figs = (None, None)

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_figs": (None, None)}  # render figures are redrawn on demand


def ship_turn(env: TowFish3DEnv, x: np.ndarray) -> np.ndarray:
    """States (n, 15) after the ship's heading steps by ``env.ship_turn`` (rad, + starboard) at the tow point: the
    depressor's track turns by Δ about the depressor, D = L + l/2 ahead of the fish (the cable's reach), so in
    the new track's axes the heading is ψ − Δ and the lateral offset D sin Δ + y cos Δ. Body velocities (relative
    to the water), depth, pitch, roll and the rails are unchanged; the depressor is taken onto the new track at
    once and the reach along it stays D (the model has no along-track position)."""
    x = np.array(x, dtype=float)
    delta = env.ship_turn
    reach = env.params.longitudinal.cable_length + 0.5 * env.params.longitudinal.length
    x[:, 7] = reach * math.sin(delta) + x[:, 7] * math.cos(delta)
    x[:, 9] = x[:, 9] - delta
    return x


def encode(x: np.ndarray, applied: np.ndarray, tx: np.ndarray, high: np.ndarray, speed: Any) -> np.ndarray:
    """Observations (n, 18) float32 of states ``x`` (n, 15) and applied (δS, δR) ``applied`` (n, 2): the model's
    :meth:`~towfish_env.models.towfish3d.TowFish3DModel.encode_obs`, row-wise (before clipping to the box)."""
    n = x.shape[0]
    out = np.empty((n, dynamics3d.N_STATE + 3))
    out[:, : dynamics3d.N_STATE] = x * tx
    out[:, 15] = applied[:, 0] / high[0]
    out[:, 16] = applied[:, 1] / high[2]
    out[:, 17] = (np.asarray(speed, dtype=float) - SPEED_MID) / SPEED_HALF
    return out.astype(np.float32)


def advance(env: TowFish3DEnv, rng: np.random.Generator, x_old, applied_old, x_new, applied_new):
    """One env's state after the period: the last finite one if the step was not finite (no NaN leaves the env),
    then a Poisson roll and yaw kick drawn from ``rng`` (the env's generator). Returns (x, applied, finite)."""
    if not np.all(np.isfinite(x_new)):
        return x_old, applied_old, False
    x, applied = x_new, (float(applied_new[0]), float(applied_new[1]))
    if env.kick_rate > 0.0 and rng.random() < -math.expm1(-env.kick_rate * DT):
        roll_jump, yaw_jump = rng.normal(0.0, env.kick_std, size=2)
        x = dynamics3d.kick(env.params, x, roll_rate=float(roll_jump), yaw_rate=float(yaw_jump))
    return x, applied, True


def outcome(env: TowFish3DEnv, x: np.ndarray, applied: np.ndarray, u: np.ndarray, stepped: np.ndarray):
    """(raw observations, costs, terminated) of rows ``x`` (n, 15) after a step with applied (δS, δR) ``applied``
    and commands ``u`` (n, 4): the cost on the state at the end of the step and the applied inputs; terminated
    when the step was not finite (``stepped`` False), the observation is not finite or leaves its box, or the cost
    is not finite."""
    inputs = np.column_stack([applied[:, 0], u[:, 1], applied[:, 1], u[:, 3]])
    xt = x * env._tx
    ut = inputs * env._tu
    cost = 0.5 * (np.sum(env._q * xt * xt, axis=1) + np.sum(env._r * ut * ut, axis=1)) * env._dt_nd
    raw = encode(x, applied, env._tx, env._high, env.speed)
    finite = stepped & np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(raw), axis=1)
    terminated = ~finite | np.any(np.abs(raw) > OBS_HIGH, axis=1) | ~np.isfinite(cost)
    cost = np.where(np.isfinite(cost), cost, 0.0)
    return raw, cost, terminated


class TowFish3DVectorEnv(VectorEnv):
    """N TowFish3D-v0 envs stepped by one call of the compiled period loop (:func:`dynamics3d.step_batch`).

    ``gym.make_vec("TowFish3D-v0", num_envs=N, vectorization_mode="vector_entry_point", **kwargs)`` returns it: N
    :class:`TowFish3DEnv` with ``gym.make``'s time limit, same observations, rewards, info and kicks; env i owns
    the generator of a single env reset with ``seed + i`` and draws from it as that env does.
    ``autoreset_mode``: ``NEXT_STEP`` (default, as gymnasium's ``SyncVectorEnv``), ``SAME_STEP`` (the done step
    returns the reset observation, the last one in ``info["final_obs"]``) or ``DISABLED`` (reset finished envs with
    ``options={"reset_mask": done}``). ``max_episode_steps``: 600 (the registration's), None for none.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = 600,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **env_kwargs: Any,
    ) -> None:
        num_envs, max_episode_steps, mode = check_vector_arguments(num_envs, max_episode_steps, autoreset_mode, 1e7)
        if env_kwargs.get("render_mode") is not None:
            raise ValueError("render_mode is not supported by TowFish3DVectorEnv; render a single TowFish3D-v0 env")
        self.template = TowFish3DEnv(**env_kwargs)
        self.num_envs = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.render_mode = None
        self.single_observation_space = self.template.observation_space
        self.single_action_space = self.template.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n = self.num_envs
        self._x = np.zeros((n, dynamics3d.N_STATE))
        self._u = np.zeros((n, dynamics3d.N_INPUT))
        self._applied = np.zeros((n, 2))
        self._t = np.zeros(n)
        self._steps = np.zeros(n, dtype=np.int64)
        self._obs = np.zeros((n, OBS_HIGH.shape[0]), dtype=np.float32)
        self._cost = np.zeros(n)
        self._hits = np.zeros((n, 2), dtype=bool)
        self._done = np.zeros(n, dtype=bool)
        self._ready = np.zeros(n, dtype=bool)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._seeds = [-1] * n

    @property
    def states(self) -> np.ndarray:
        """Physical states x (N, 15) (copy)."""
        return self._x.copy()

    @property
    def np_random_seed(self) -> tuple[int, ...]:
        """Seed of each env's generator, as ``SyncVectorEnv.np_random_seed``: a generator not created yet is created
        on retrieval with a random seed (as gymnasium's ``Env.np_random_seed``), and a later ``reset(seed=None)``
        draws from it."""
        for e in range(self.num_envs):
            if self._rngs[e] is None:
                self._rngs[e], self._seeds[e] = seeding.np_random(None)
        return tuple(self._seeds)

    def _reset_rows(self, rows: np.ndarray, options: dict[str, Any]) -> None:
        env = self.template
        for e in rows:
            if self._rngs[e] is None:
                self._rngs[e], self._seeds[e] = seeding.np_random(None)
            env._np_random = self._rngs[e]
            env.reset(options=options)  # validates the options, draws the start from env e's generator
            self._x[e], self._applied[e], self._u[e] = env._x, env._applied, env._u
        self._t[rows] = 0.0
        self._steps[rows] = 0
        self._cost[rows] = 0.0
        self._hits[rows] = False
        self._done[rows] = False
        self._obs[rows] = self._observe(rows)

    def _observe(self, rows: np.ndarray) -> np.ndarray:
        env = self.template
        raw = encode(self._x[rows], self._applied[rows], env._tx, env._high, env.speed)
        return np.clip(np.nan_to_num(raw), -OBS_HIGH, OBS_HIGH)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all envs (or ``options["reset_mask"]``); ``seed`` int: env i gets ``seed + i``."""
        n = self.num_envs
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(n, dtype=bool)
        elif not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (n,):
            raise TypeError(f"options['reset_mask'] must be a numpy bool array of shape ({n},), got {mask!r}")
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        elif isinstance(seed, (list, tuple)) and len(seed) == n:
            seeds = list(seed)
        else:
            raise TypeError(f"seed must be an int, a list of num_envs={n} ints/None or None, got {seed!r}")
        rows = np.flatnonzero(mask)
        self.template._np_random = np.random.default_rng(0)  # a throwaway generator: no env's draws
        TowFish3DEnv.reset(self.template, options=options)  # refuse bad options before any env changes
        for e in rows:
            if seeds[e] is not None:
                self._rngs[e], self._seeds[e] = seeding.np_random(seeds[e])
        self._reset_rows(rows, options)
        self._ready[rows] = True
        return self._obs.copy(), self._infos(rows)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step all envs with ``actions`` (N, n_act) in [-1, 1]."""
        if not self._ready.all():
            raise ResetNeeded("call reset() before step() (every env must have been reset once)")
        a = np.asarray(actions, dtype=float)
        if a.shape != self.action_space.shape:
            raise ValueError(f"actions must have shape {self.action_space.shape}, got {np.shape(actions)}")
        bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
        if bad.size:
            raise ValueError(f"actions[{bad[0]}] contains NaN or inf: {a[bad[0]]!r}")
        if self.autoreset_mode == AutoresetMode.DISABLED and self._done.any():
            raise ResetNeeded(
                f"envs {np.flatnonzero(self._done).tolist()} finished; with autoreset_mode=DISABLED reset them "
                "with reset(options={'reset_mask': ...}) before the next step"
            )
        resetting = self._done.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros_like(self._done)
        if resetting.any():
            self._reset_rows(np.flatnonzero(resetting), {})
        rows = np.flatnonzero(~resetting)
        sel = rows if resetting.any() else slice(None)  # a slice: views, no copies, when every env steps
        env = self.template
        u = np.zeros((rows.size, dynamics3d.N_INPUT))
        u[:, env.cols] = np.clip(a[sel], -1.0, 1.0) * env._scale
        if env.ship_turn:
            turning = rows[np.rint(self._t[rows] / DT) == env._turn_step]
            self._x[turning] = ship_turn(env, self._x[turning])
        current = np.where(self._t[sel] >= env.current_time, env.current, 0.0)
        xs, applied, hits = dynamics3d.step_batch(
            env.params, env.limits, env.speed, self._x[sel], u, self._applied[sel], DT, env.n_substeps, current
        )
        finite = np.all(np.isfinite(xs), axis=1)
        if not finite.all():  # keep the last finite state: no NaN leaves the env
            xs[~finite], applied[~finite] = self._x[sel][~finite], self._applied[sel][~finite]
        if env.kick_rate > 0.0:  # each env draws from its own generator, as the single env (advance)
            p_kick = -math.expm1(-env.kick_rate * DT)
            rngs, kicked, jumps = self._rngs, [], []
            for j, e in zip(np.flatnonzero(finite).tolist(), rows[finite].tolist(), strict=True):
                rng = rngs[e]
                if rng.random() < p_kick:
                    kicked.append(j)
                    jumps.append(rng.normal(0.0, env.kick_std, size=2))
            if kicked:
                jump = np.array(jumps)
                xs[kicked] = dynamics3d.kick_batch(env.params, xs[kicked], jump[:, 0], jump[:, 1])
        self._x[sel], self._applied[sel], self._u[sel], self._hits[sel] = xs, applied, u, hits
        self._t[sel] += DT
        self._steps[sel] += 1
        raw, cost, term = outcome(env, xs, applied, u, finite)
        self._cost[sel] = cost
        self._obs[sel] = np.clip(np.nan_to_num(raw), -OBS_HIGH, OBS_HIGH)
        terminated = np.zeros(self.num_envs, dtype=bool)
        terminated[sel] = term
        rewards = np.zeros(self.num_envs)
        rewards[sel] = -cost - np.where(term, env.failure_penalty, 0.0)
        truncated = np.zeros(self.num_envs, dtype=bool)
        if self.max_episode_steps is not None:
            truncated[sel] = self._steps[sel] >= self.max_episode_steps
        done = terminated | truncated
        if self.autoreset_mode != AutoresetMode.SAME_STEP:
            self._done = done
            return self._obs.copy(), rewards, terminated, truncated, self._infos(np.arange(self.num_envs))
        infos: dict[str, Any] = {}
        if done.any():
            ended = np.flatnonzero(done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for e in ended:
                final_obs[e] = self._obs[e].copy()
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = self._infos(ended), done.copy()
            self._reset_rows(ended, {})
        infos.update(self._infos(np.arange(self.num_envs)))
        return self._obs.copy(), rewards, terminated, truncated, infos

    def _infos(self, rows: np.ndarray) -> dict[str, Any]:
        """SyncVectorEnv-style info: per key an (N,) array and its ``_key`` mask (``rows`` set)."""
        n, env = self.num_envs, self.template
        mask = np.zeros(n, dtype=bool)
        mask[rows] = True
        x, lon = self._x, self.template.limits.longitudinal
        values = {
            "cost": self._cost,
            "depth_m": x[:, 0],
            "theta_deg": np.degrees(x[:, 1]),
            "y_m": x[:, 7],
            "roll_deg": np.degrees(x[:, 8]),
            "yaw_deg": np.degrees(x[:, 9]),
            "delta_s_deg": np.degrees(self._applied[:, 0]),
            "delta_r_deg": np.degrees(self._applied[:, 1]),
            "u_x_N": self._u[:, 1],
            "u_y_N": self._u[:, 3],
            "rx_m": x[:, 5],
            "ry_m": x[:, 13],
            "fin_saturated": np.abs(self._applied[:, 0]) >= math.radians(lon.fin_max_deg) * (1 - 1e-9),
            "rudder_saturated": np.abs(self._applied[:, 1]) >= math.radians(env.limits.rudder_max_deg) * (1 - 1e-9),
            "rail_stop": self._hits[:, 0],
            "lateral_rail_stop": self._hits[:, 1],
            "current_m_s": np.where(self._t >= env.current_time, env.current, 0.0),
        }
        infos: dict[str, Any] = {}
        full = bool(mask.all())
        for key, value in values.items():
            array = value.copy() if full else np.where(mask, value, 0).astype(value.dtype)
            infos[key], infos[f"_{key}"] = array, mask.copy()
        return infos
