"""TowFish-v0: attitude and depth regulation of a towed sensor platform."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from towfish_env import dynamics, env_kernel
from towfish_env.env_kernel import (
    C_DELTA_CMD_DEG,
    C_DELTA_DEG,
    C_FIN_SAT,
    C_FORCE_SAT,
    C_HIT,
    C_INFO_COST,
    C_JUMP,
    C_KICKS,
    C_NONFINITE,
    C_RATE_LIMITED,
    C_REWARD,
    C_TERMINATED,
    C_THETA_DEG,
    C_U_MBAR,
)
from towfish_env.parameters import (
    PAPER_Q,
    PAPER_R,
    SPEED_RANGE,
    ActuatorLimits,
    Disturbances,
    TowFishParams,
    _check_range,
)

ACTUATOR_SETS = ("fins", "mass", "both")
_VELOCITY_BOUND = 50.0  # nondimensional rates beyond this are a numerical blow-up, not a fish
# Attributes the compiled step reads through TowFishEnv._cfg (re-packed when reassigned).
_KERNEL_INPUTS = frozenset(
    {"dt", "n_substeps", "q_diag", "r_diag", "fin_max", "force_max", "failure_penalty", "disturbances"}
    | {"observation_space", "action_space", "_kernel_params", "_mass", "_uses_fins", "_uses_mass"}
)


def split_env_kwargs(
    params: TowFishParams | dict | None = None,
    limits: ActuatorLimits | dict | None = None,
    disturbances: Disturbances | dict | None = None,
    **flat: Any,
) -> tuple[TowFishParams, ActuatorLimits, Disturbances]:
    """Build the three parameter objects from objects, dicts or flat field names.

    A flat keyword such as ``fin_max_deg=20`` or ``tail_chord=0.2`` goes to the dataclass that
    owns that field; an unknown name raises ``TypeError`` listing the accepted ones.
    """
    groups = {"params": (TowFishParams, params), "limits": (ActuatorLimits, limits)}
    groups["disturbances"] = (Disturbances, disturbances)
    built = {}
    for key, (cls, given) in groups.items():
        names = {f.name for f in dataclasses.fields(cls)}
        own = {k: flat.pop(k) for k in list(flat) if k in names}
        if isinstance(given, cls):
            built[key] = dataclasses.replace(given, **own) if own else given
        elif given is None or isinstance(given, dict):
            merged = {**(given or {}), **own}
            unknown = set(merged) - names
            if unknown:
                raise TypeError(f"{key}: unknown field(s) {sorted(unknown)}; allowed: {sorted(names)}")
            built[key] = cls(**merged)
        else:
            raise TypeError(f"{key} must be a {cls.__name__}, a dict or None, got {type(given).__name__}")
    if flat:
        allowed = sorted(f.name for c in (TowFishParams, ActuatorLimits, Disturbances) for f in dataclasses.fields(c))
        raise TypeError(f"unknown TowFish argument(s) {sorted(flat)}; physical/limit fields allowed: {allowed}")
    return built["params"], built["limits"], built["disturbances"]


def _check_speed_spec(speed: float | tuple[float, float] | None) -> tuple[float, float]:
    lo, hi = SPEED_RANGE
    if speed is None:
        return lo, hi
    if isinstance(speed, (tuple, list)):
        if len(speed) != 2:
            raise ValueError(f"speed range must be (low, high), got {speed!r}")
        a, b = float(speed[0]), float(speed[1])
        _check_range("speed[0]", a, lo, hi)
        _check_range("speed[1]", b, a, hi)
        return a, b
    v = float(speed)
    _check_range("speed", v, lo, hi)
    return v, v


class TowFishEnv(gym.Env):
    r"""
    ## Description

    Longitudinal dynamics of a towed sensor platform ("tow-fish"): a 2 m, 4:1 prolate spheroid,
    neutrally buoyant, towed from its nose by a 50 m cable toward a depressor at the nominal
    depth, with stern planes (δS) and an internal moving mass on a spring-damped rail (u_m̄).
    The physics is :mod:`towfish_env.dynamics` (the seed paper's model with its printed slips
    corrected); the goal is the paper's: hold pitch θ and depth b3 at zero against pitch
    disturbances, at sampling speed (0.5 m/s) up to search speed (3 m/s).

    ## Action Space

    ``Box(-1, 1, (n,), float32)``, scaled to the physical limits, clipped to [-1, 1]:

    | Actuators | Index | Action                          | Scale              |
    |-----------|-------|---------------------------------|--------------------|
    | "both"    | 0     | stern-plane command δS_cmd       | ``fin_max_deg``    |
    | "both"    | 1     | moving-mass force u_m̄           | ``force_max`` (N)  |
    | "fins"    | 0     | stern-plane command δS_cmd       | ``fin_max_deg``    |
    | "mass"    | 0     | moving-mass force u_m̄           | ``force_max`` (N)  |

    The applied fin angle follows the command through the rate limit ``fin_rate_deg_s`` and an
    optional servo lag ``fin_servo_tau``. Positive δS pitches the nose down.

    ## Observation Space

    ``Box(float32, (9,))``, nondimensional (mass m, length l, time l/V̄) so one policy can
    serve every speed:

    | Num | Observation                     | Bound                     |
    |-----|---------------------------------|---------------------------|
    | 0   | depth error b3 / l              | ± ``depth_fail`` / l      |
    | 1   | pitch θ (rad)                   | ± ``pitch_fail_deg``      |
    | 2   | pitch rate Ω2 l / V̄            | ± 50                      |
    | 3   | surge error (v1 − V̄) / V̄       | ± 50                      |
    | 4   | heave velocity v3 / V̄          | ± 50                      |
    | 5   | mass position r1 / l            | ± 0.5                     |
    | 6   | mass velocity ṙ1 / V̄           | ± 50                      |
    | 7   | applied fin angle δS / δS_max   | ± 1                       |
    | 8   | speed (V̄ − 1.75) / 1.25        | ± 1 (0.5 … 3 m/s)         |

    ## Rewards

    Minus the paper's nondimensional cost (3) integrated over the step (trapezoidal rule on the
    RK4 sub-steps): ``r = −∫ ½ x̃ᵀQx̃ + ½ ũᵀRũ dt̃`` with the applied inputs, Q = diag(1000,
    1000, 0, 0, 0, 0, 0), R = diag(100, 1) by default. The undiscounted return is −J, so LQR and
    learned policies compare on one number. A failure adds ``−failure_penalty``.

    ## Starting State

    At rest at the nominal speed with pitch θ0 ~ U(−``initial_pitch_deg``, +``initial_pitch_deg``)
    (default 15°). ``reset(options=...)`` accepts ``{"initial_pitch_deg": 15.0}`` for the
    paper's case, ``{"state": x0}`` (7 physical values), and ``{"speed": V̄}``.

    ## Episode End

    ``terminated`` on physical failure: |θ| > ``pitch_fail_deg`` (60°), |b3| > ``depth_fail``
    (10 m), a nondimensional rate beyond ±50 or a non-finite state; the terminal observation is
    clipped into the box. ``truncated`` by the time limit of the registration
    (``max_episode_steps=600``: 60 s at 10 Hz, several closed-loop settling times at 0.5 m/s).

    ## Arguments

    ``gym.make("TowFish-v0", speed=None, actuators="both", ...)``:

    * ``speed``: m/s in [0.5, 3]; ``None`` draws V̄ ~ U(0.5, 3) per episode; ``(lo, hi)`` a range.
    * ``actuators``: ``"fins"``, ``"mass"`` or ``"both"``.
    * ``params``, ``limits``, ``disturbances``: :class:`TowFishParams`, :class:`ActuatorLimits`,
      :class:`Disturbances` (or dicts); any of their fields may also be given flat, e.g.
      ``fin_max_deg=20``, ``kick_rate=0.0``, ``tail_chord=0.2``.
    * ``dt`` control period (0.1 s), ``n_substeps`` RK4 sub-steps per period (5, chosen by the
      convergence test), ``q_diag``, ``r_diag``, ``initial_pitch_deg``, ``pitch_fail_deg``,
      ``depth_fail``, ``failure_penalty``, ``render_mode`` (``"rgb_array"``).

    ## Version History

    * v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        render_mode: str | None = None,
        speed: float | tuple[float, float] | None = None,
        actuators: str = "both",
        params: TowFishParams | dict | None = None,
        limits: ActuatorLimits | dict | None = None,
        disturbances: Disturbances | dict | None = None,
        dt: float = 0.1,
        n_substeps: int = 5,
        q_diag: tuple[float, ...] = PAPER_Q,
        r_diag: tuple[float, ...] = PAPER_R,
        initial_pitch_deg: float = 15.0,
        pitch_fail_deg: float = 60.0,
        depth_fail: float = 10.0,
        failure_penalty: float = 1000.0,
        **physical: Any,
    ) -> None:
        self.params, self.limits, self.disturbances = split_env_kwargs(params, limits, disturbances, **physical)
        if actuators not in ACTUATOR_SETS:
            raise ValueError(f"actuators={actuators!r} is not allowed; choose one of {ACTUATOR_SETS}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode={render_mode!r} is not allowed; choose one of {self.metadata['render_modes']}"
            )
        for name in ("fin_max_deg", "force_max"):
            if getattr(self.limits, name) is None:
                raise ValueError(f"limits.{name} must be finite in the env: it scales the action in [-1, 1]")
        self.speed_range = _check_speed_spec(speed)
        _check_range("dt", float(dt), 0.0, 1.0, open_low=True)
        _check_range("n_substeps", float(n_substeps), 1, 1000)
        _check_range("initial_pitch_deg", float(initial_pitch_deg), 0.0, float(pitch_fail_deg))
        _check_range("pitch_fail_deg", float(pitch_fail_deg), 0.0, 90.0, open_low=True)
        _check_range("depth_fail", float(depth_fail), 0.0, 1e3, open_low=True)
        _check_range("failure_penalty", float(failure_penalty), 0.0, 1e9)
        self.q_diag = np.asarray(q_diag, dtype=float)
        self.r_diag = np.asarray(r_diag, dtype=float)
        if self.q_diag.shape != (7,) or np.any(~np.isfinite(self.q_diag)) or np.any(self.q_diag < 0):
            raise ValueError(f"q_diag must be 7 finite values >= 0, got {q_diag!r}")
        if self.r_diag.shape != (2,) or np.any(~np.isfinite(self.r_diag)) or np.any(self.r_diag < 0):
            raise ValueError(f"r_diag must be 2 finite values >= 0, got {r_diag!r}")

        self.render_mode = render_mode
        self.actuators = actuators
        self.dt = float(dt)
        self.n_substeps = int(n_substeps)
        self.initial_pitch_deg = float(initial_pitch_deg)
        self.pitch_fail = math.radians(pitch_fail_deg)
        self.depth_fail = float(depth_fail)
        self.failure_penalty = float(failure_penalty)
        self.fin_max = math.radians(self.limits.fin_max_deg)
        self.force_max = float(self.limits.force_max)
        self._uses_fins = actuators in ("fins", "both")
        self._uses_mass = actuators in ("mass", "both")
        self._kernel_params = dynamics.pack_parameters(self.params, self.limits)
        self._mass = self.params.mass

        n_act = 2 if actuators == "both" else 1
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n_act,), dtype=np.float32)
        high = np.array(
            [depth_fail / self.params.length, self.pitch_fail, *[_VELOCITY_BOUND] * 3, 0.5, _VELOCITY_BOUND, 1.0, 1.0],
            dtype=np.float32,
        )
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)

        # One row of the env kernel's work array (see env_kernel): a step is one compiled call
        # with four arguments; the named one-element buffers below are views into that row.
        self._pack_config()
        self._work = np.zeros((1, env_kernel.N_COLS))
        self._row = self._work[0]
        self._obs = np.zeros((1, env_kernel.N_OBS), dtype=np.float32)
        self._obs_row = self._obs[0]
        self._row_index = np.zeros(1, dtype=np.int64)
        self._state = self._work[:, : dynamics.N_STATE]
        self._delta = self._work[:, env_kernel.C_DELTA]
        self._vbar = self._work[:, env_kernel.C_VBAR]
        self._fbar = self._work[:, env_kernel.C_FBAR]
        self._delta_cmd = self._work[:, env_kernel.C_DELTA_CMD]
        self._u_mbar = self._work[:, env_kernel.C_U_MBAR]
        self._cost = self._work[:, env_kernel.C_COST]
        self._hits = self._work[:, env_kernel.C_HIT]
        self.speed = self.speed_range[0]
        self._fig = None

    # ------------------------------------------------------------------------------------------
    def __setattr__(self, name: str, value: Any) -> None:
        if name in ("q_diag", "r_diag"):
            value = np.array(value, dtype=float)  # our own copy: it is made read-only below
        super().__setattr__(name, value)
        # The compiled step reads constants from self._cfg: re-pack when one of them is reassigned.
        if name in _KERNEL_INPUTS and "_cfg" in self.__dict__:
            self._pack_config()

    def _pack_config(self) -> None:
        for name in ("q_diag", "r_diag"):  # packed into the kernel: in-place edits would be ignored
            getattr(self, name).flags.writeable = False
        self.__dict__["_cfg"] = env_kernel.pack_config(
            self._kernel_params,
            self._mass,
            self.dt,
            self.n_substeps,
            self.q_diag,
            self.r_diag,
            self.fin_max,
            self.force_max,
            self._uses_fins,
            self._uses_mass,
            self.action_space.shape[0],
            self.observation_space.high,
            self.failure_penalty,
            self.disturbances.kick_rate,
            self.disturbances.kick_std_deg_s,
        )
        self.__dict__["_kicks_on"] = self.disturbances.kick_rate > 0.0
        self.__dict__["_kick_lam"] = self.disturbances.kick_rate * self.dt
        self.__dict__["_action_shape"] = self.action_space.shape

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"speed", "initial_pitch_deg", "state"}
        if unknown:
            raise ValueError(f"reset options {sorted(unknown)} are unknown; allowed: speed, initial_pitch_deg, state")
        if "speed" in options:
            v = float(options["speed"])
            _check_range("options['speed']", v, *SPEED_RANGE)
        else:
            lo, hi = self.speed_range
            v = lo if lo == hi else float(self.np_random.uniform(lo, hi))
        x0 = np.zeros((1, dynamics.N_STATE))
        if "state" in options:
            given = np.asarray(options["state"], dtype=float)
            if given.shape != (7,) or not np.all(np.isfinite(given)):
                raise ValueError(f"options['state'] must be 7 finite values {dynamics.STATE_NAMES}, got {given!r}")
            x0[0] = given
        elif "initial_pitch_deg" in options:
            pitch = float(options["initial_pitch_deg"])
            bound = math.degrees(self.pitch_fail)
            _check_range("options['initial_pitch_deg']", pitch, -bound, bound)
            x0[0, 1] = math.radians(pitch)
        else:
            bound = self.initial_pitch_deg
            x0[0, 1] = math.radians(self.np_random.uniform(-bound, bound))
        rail = self.limits.rail_max
        if rail is not None and abs(x0[0, 5]) > rail:
            raise ValueError(f"options['state'][5] (r1={x0[0, 5]}) is outside the rail stops ±{rail} m")
        # The kernel clears the whole row (fin at 0, no command, no force, no cost), then observes.
        fbar = np.array([self.params.tow_force(v)])
        env_kernel.reset_rows(self._work, self._obs, self._cfg, self._row_index, np.array([v]), fbar, x0)
        self.speed = v
        if not self.observation_space.contains(self._obs_row):
            raise ValueError(
                f"options['state'] {self._state[0].tolist()} is outside the safe envelope "
                f"(nondimensional bounds ±{self.observation_space.high.tolist()})"
            )
        if self.render_mode == "rgb_array":
            self._close_figure()
        return self._obs_row.copy(), self._info()

    def _info(self, w: list[float] | None = None) -> dict:
        """Info of the last reset or step, from the kernel's work row (``w``: the row as a list)."""
        if w is None:
            w = self._row.tolist()
        return {
            "speed": self.speed,
            "theta_deg": w[C_THETA_DEG],
            "depth_m": w[0],
            "r1_m": w[5],
            "delta_s_deg": w[C_DELTA_DEG],
            "delta_s_cmd_deg": w[C_DELTA_CMD_DEG],
            "u_mbar_N": w[C_U_MBAR],
            "fin_saturated": w[C_FIN_SAT] != 0.0,
            "fin_rate_limited": w[C_RATE_LIMITED] != 0.0,
            "force_saturated": w[C_FORCE_SAT] != 0.0,
            "rail_stop": w[C_HIT] != 0.0,
            "cost": w[C_INFO_COST],
            "kicks": int(w[C_KICKS]),
        }

    def step(self, action: np.ndarray):
        # Hot path: a float32/float64 array of the right shape goes straight to the compiled
        # step (env_kernel.step_single), which clips, scales, integrates, observes and checks.
        a = action
        if type(a) is not np.ndarray or a.dtype.char not in "fd":
            a = np.asarray(action, dtype=float)
        if a.shape != self._action_shape:
            a = a.reshape(-1)
            if a.shape != self._action_shape:
                raise ValueError(
                    f"action must have shape {self.action_space.shape} for actuators={self.actuators!r}, "
                    f"got {np.shape(action)}"
                )
        if self._kicks_on:
            # Checked before drawing, so a rejected action leaves the random stream untouched.
            if not (math.isfinite(a[0]) and math.isfinite(a[-1])):
                raise ValueError(f"action contains NaN or inf: {action!r}")
            kicks = int(self.np_random.poisson(self._kick_lam))
            self._row[C_KICKS] = kicks
            if kicks:
                jumps = self.np_random.normal(0.0, self.disturbances.kick_std_deg_s, size=kicks)
                self._row[C_JUMP] = math.radians(float(jumps.sum()))
        if env_kernel.step_single(self._work, self._obs, a, self._cfg) >= 0:
            raise ValueError(f"action contains NaN or inf: {action!r}")
        w = self._row.tolist()
        info = self._info(w)
        terminated = w[C_TERMINATED] != 0.0
        if terminated:
            info["failure"] = "non-finite state" if w[C_NONFINITE] else "left the safe envelope"
        return self._obs_row.copy(), w[C_REWARD], terminated, False, info

    # ------------------------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn('render() called without render_mode; use gym.make("TowFish-v0", render_mode="rgb_array")')
            return None
        from towfish_env.rendering import draw_towfish

        self._fig, frame = draw_towfish(self._fig, self.params, self._state[0], self._delta[0], self.speed, self.limits)
        return frame

    def _close_figure(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None

    def close(self) -> None:
        self._close_figure()
