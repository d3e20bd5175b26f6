r"""The 6-DOF tow-fish (:mod:`towfish_env.physics.dynamics3d`) as a :class:`~towfish_env.models.base.Model`.

State x = [b3, θ, q, u − V̄, w, r_x, ṙ_x | y, φ, ψ, v, p, r, r_y, ṙ_y] (longitudinal block in TowFish-v1's
order, then the lateral-directional block); inputs u = [δS, u_x, δR, u_y] (rad, N, rad, N); observation
[x̃ (15), δS_applied / fin_max, δR_applied / rudder_max, (V̄ − 1.75) / 1.25] with x̃ = T_x x.

Nondimensionalization as the longitudinal model's (mass m, length l, time l/V̄): positions / l, angles as
they are, rates · l/V̄, velocities / V̄, forces · l/(m V̄²). Default cost: the paper's Q = 1000 on depth and
pitch, mirrored to the lateral offset, roll and heading (1000 each); R = 100 on each fin angle, 1 on each rail
force (the paper's R for δS, u_m̄ applied to δR, u_y).

:func:`lateral_eigen` gives the lateral-directional modes; ``python benchmarks/towfish3d_lateral.py --eigen``
prints them at 0.5 and 3 m/s with the passive stability finding (docs/towfish3d.md).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from towfish_env.models.base import Layout, Model, ObsState, register_model
from towfish_env.physics import dynamics3d
from towfish_env.physics.parameters import PAPER_Q, PAPER_R, SPEED_GRID, SPEED_HALF, SPEED_MID, SPEED_RANGE

__all__ = [
    "TOWFISH3D",
    "LQR3DPolicy",
    "TowFish3DModel",
    "coupled_lqr",
    "lateral_eigen",
    "lateral_lqr",
    "longitudinal_lqr",
]

_LENGTH = ("b3", "rx", "y", "ry")
_RATE = ("q", "p", "r")
_VELOCITY = ("du", "w", "rx_dot", "v", "ry_dot")


class TowFish3DModel(Model):
    """Surge, sway, heave, roll, pitch and yaw of the towed spheroid; stern planes, rudder, a mass on two rails."""

    name = "towfish3d"
    state = Layout(dynamics3d.STATE_NAMES, dynamics3d.STATE_UNITS)
    inputs = Layout(dynamics3d.INPUT_NAMES, dynamics3d.INPUT_UNITS)
    observation = Layout(
        (*(f"{n}_nd" for n in dynamics3d.STATE_NAMES), "delta_s_applied", "delta_r_applied", "speed"),
        ("1",) * (dynamics3d.N_STATE + 3),
    )
    actuator_sets = {
        "all": (0, 1, 2, 3),
        "lateral": (2, 3),
        "rudder": (2,),
        "lateral_mass": (3,),
        "longitudinal": (0, 1),
    }
    speed_range = SPEED_RANGE
    default_q = (*PAPER_Q, 1000.0, 1000.0, 1000.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    default_r = (*PAPER_R, *PAPER_R)
    lateral = dynamics3d.LATERAL
    longitudinal = dynamics3d.LONGITUDINAL

    def default_params(self) -> dynamics3d.TowFish3DParams:
        return dynamics3d.TowFish3DParams()

    def default_limits(self) -> dynamics3d.TowFish3DLimits:
        return dynamics3d.TowFish3DLimits()

    def state_scale(self, params: dynamics3d.TowFish3DParams, speed: float) -> np.ndarray:
        length = params.longitudinal.length
        scale = {**dict.fromkeys(_LENGTH, 1 / length), **dict.fromkeys(_RATE, length / speed)}
        scale.update(dict.fromkeys(_VELOCITY, 1 / speed))
        return np.array([scale.get(n, 1.0) for n in self.state.names])

    def input_scale(self, params: dynamics3d.TowFish3DParams, speed: float) -> np.ndarray:
        force = params.longitudinal.length / (params.longitudinal.mass * speed**2)
        return np.array([1.0, force, 1.0, force])

    def time_scale(self, params: dynamics3d.TowFish3DParams, speed: float | np.ndarray) -> float | np.ndarray:
        return params.longitudinal.length / speed

    def input_limits(self, limits: dynamics3d.TowFish3DLimits) -> np.ndarray:
        """|u| limits of all four inputs (rad, N, rad, N)."""
        lon = limits.longitudinal
        return np.array(
            [
                math.radians(lon.fin_max_deg),
                lon.force_max,
                math.radians(limits.rudder_max_deg),
                limits.lateral_force_max,
            ]
        )

    def action_scale(self, limits: dynamics3d.TowFish3DLimits, actuators: str) -> np.ndarray:
        return self.input_limits(limits)[list(self.check_actuators(actuators))]

    def rhs(
        self, params: dynamics3d.TowFish3DParams, speed: float, x: np.ndarray, u: np.ndarray = (0.0,) * 4
    ) -> np.ndarray:
        return dynamics3d.rhs(params, speed, x, u)

    def linearize(
        self, params: dynamics3d.TowFish3DParams, speed: float, x: np.ndarray | None = None, u: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        return dynamics3d.linearize(params, speed, x, u)

    def design_state(self, params: dynamics3d.TowFish3DParams, pitch_deg: float = 15.0) -> np.ndarray:
        x0 = np.zeros(dynamics3d.N_STATE)
        x0[1] = math.radians(pitch_deg)
        return x0

    def attitude_state(self, yaw_deg: float = 0.0, roll_deg: float = 0.0, pitch_deg: float = 0.0) -> np.ndarray:
        """At rest at the trim with the given initial heading, roll and pitch (the lateral design disturbances)."""
        x0 = np.zeros(dynamics3d.N_STATE)
        x0[[9, 8, 1]] = np.radians([yaw_deg, roll_deg, pitch_deg])
        return x0

    def step(
        self,
        params: dynamics3d.TowFish3DParams,
        limits: dynamics3d.TowFish3DLimits,
        speed: float,
        x: np.ndarray,
        u: np.ndarray,
        dt: float = 0.1,
        n_substeps: int = 5,
        applied: tuple[float, float] = (0.0, 0.0),
        current: float = 0.0,
    ) -> np.ndarray:
        """One control period (:func:`dynamics3d.step`) with ``u`` clipped to the limits; the fin and rudder angles
        it ends at are ``self.last_applied`` and the rail stops touched ``self.last_hits``."""
        high = self.input_limits(limits)
        uc = np.clip(np.asarray(u, dtype=float).reshape(-1), -high, high)
        x_new, self.last_applied, self.last_hits = dynamics3d.step(
            params, limits, speed, x, uc, applied, dt, n_substeps, current
        )
        return x_new

    def casadi_rhs(self, params: dynamics3d.TowFish3DParams) -> Any:
        return dynamics3d.casadi_rhs_function(params)

    disturbances = Layout(("current",), ("m/s",))

    def casadi_disturbed_rhs(self, params: dynamics3d.TowFish3DParams) -> Any:
        return dynamics3d.casadi_rhs_function(params, current=True)

    def servo_rates(self, limits: dynamics3d.TowFish3DLimits) -> dict[int, float]:
        return {0: math.radians(limits.longitudinal.fin_rate_deg_s), 2: math.radians(limits.rudder_rate_deg_s)}

    def stops(self, limits: dynamics3d.TowFish3DLimits) -> dict[int, float]:
        return {5: float(limits.longitudinal.rail_max), 13: float(limits.lateral_rail_max)}

    def encode_obs(
        self,
        params: dynamics3d.TowFish3DParams,
        limits: dynamics3d.TowFish3DLimits,
        speed: float,
        x: np.ndarray,
        applied: np.ndarray,
    ) -> np.ndarray:
        xs = np.asarray(x, dtype=float) * self.state_scale(params, speed)
        high = self.input_limits(limits)
        extra = [float(applied[0]) / high[0], float(applied[2]) / high[2], (float(speed) - SPEED_MID) / SPEED_HALF]
        return np.append(xs, extra).astype(np.float32)

    def decode_obs(
        self, params: dynamics3d.TowFish3DParams, limits: dynamics3d.TowFish3DLimits, observation: np.ndarray
    ) -> ObsState:
        obs, _ = self.observation_batch(observation)
        speed = np.clip(SPEED_MID + SPEED_HALF * obs[:, 17], *SPEED_RANGE)
        x = obs[:, :15] / self.scales_over_speeds(params, speed)[0]
        high = self.input_limits(limits)
        applied = np.full((obs.shape[0], self.n_input), np.nan)
        applied[:, 0] = obs[:, 15] * high[0]
        applied[:, 2] = obs[:, 16] * high[2]
        return ObsState(x, speed, applied)


TOWFISH3D = register_model(TowFish3DModel(), env_ids=("TowFish3D-v0",))


def _check_grid(speeds: Any) -> np.ndarray:
    grid = np.asarray(speeds, dtype=float)
    if grid.ndim != 1 or grid.size < 2 or not np.all(np.isfinite(grid)) or np.any(np.diff(grid) <= 0):
        raise ValueError(f"speeds must be at least 2 strictly increasing speeds (m/s), got {speeds!r}")
    if grid[0] < SPEED_RANGE[0] or grid[-1] > SPEED_RANGE[1]:
        raise ValueError(f"speeds must lie in the speed range {list(SPEED_RANGE)} m/s, got {speeds!r}")
    return grid


def lateral_eigen(params: dynamics3d.TowFish3DParams | None = None, speed: float = 3.0) -> list[dict[str, Any]]:
    """The lateral-directional block's open-loop modes at the straight-tow trim, slowest first: eigenvalue,
    damping ratio, and the state dominating its eigenvector (on the nondimensional states)."""
    params = TOWFISH3D.default_params() if params is None else params
    a_mat, _ = TOWFISH3D.linearize(params, speed)
    lat = list(dynamics3d.LATERAL)
    tx = TOWFISH3D.state_scale(params, speed)[lat]
    values, vectors = np.linalg.eig(a_mat[np.ix_(lat, lat)])
    modes = []
    for k in np.argsort(-values.real):
        lam = complex(values[k])
        shape = np.abs(vectors[:, k] * tx)
        modes.append(
            {
                "eigenvalue": lam,
                "damping": -lam.real / abs(lam) if lam != 0 else 0.0,
                "dominant": TOWFISH3D.state.names[lat[int(np.argmax(shape))]],
            }
        )
    return modes


def lateral_lqr(speed: float, inputs: tuple[int, ...] = (2, 3), params: Any = None) -> np.ndarray:
    """The independent lateral LQR: u = −K x on the lateral block only, K (4, 15) with zero longitudinal columns."""
    import control

    params = TOWFISH3D.default_params() if params is None else params
    a_nd, b_nd = TOWFISH3D.nondimensional_linearization(params, speed)
    lat = list(dynamics3d.LATERAL)
    q = np.diag(np.asarray(TOWFISH3D.default_q)[lat])
    r = np.diag(np.asarray(TOWFISH3D.default_r)[list(inputs)])
    k_nd, _, _ = control.lqr(a_nd[np.ix_(lat, lat)], b_nd[np.ix_(lat, list(inputs))], q, r)
    return _to_physical(params, speed, k_nd, lat, inputs)


def coupled_lqr(speed: float, inputs: tuple[int, ...] = (0, 1, 2, 3), params: Any = None) -> np.ndarray:
    """The coupled full-state LQR on all 15 states and ``inputs`` (the longitudinal ones too)."""
    import control

    params = TOWFISH3D.default_params() if params is None else params
    a_nd, b_nd = TOWFISH3D.nondimensional_linearization(params, speed)
    k_nd, _, _ = control.lqr(
        a_nd,
        b_nd[:, list(inputs)],
        np.diag(TOWFISH3D.default_q),
        np.diag(np.asarray(TOWFISH3D.default_r)[list(inputs)]),
    )
    return _to_physical(params, speed, k_nd, list(range(15)), inputs)


def _to_physical(params, speed: float, k_nd: np.ndarray, states: list[int], inputs: tuple[int, ...]) -> np.ndarray:
    tx = TOWFISH3D.state_scale(params, speed)
    tu = TOWFISH3D.input_scale(params, speed)
    gain = np.zeros((4, 15))
    gain[np.ix_(list(inputs), states)] = k_nd * tx[states][None, :] / tu[list(inputs)][:, None]
    return gain


def longitudinal_lqr(speed: float, params: Any = None) -> np.ndarray:
    """The longitudinal LQR of the 6-DOF model (stern planes + longitudinal rail on the longitudinal block), K (4, 15)
    with zero lateral columns: the seed's longitudinal regulator beside the independent lateral one."""
    import control

    params = TOWFISH3D.default_params() if params is None else params
    a_nd, b_nd = TOWFISH3D.nondimensional_linearization(params, speed)
    lon, inputs = list(dynamics3d.LONGITUDINAL), (0, 1)
    q = np.diag(np.asarray(TOWFISH3D.default_q)[lon])
    r = np.diag(np.asarray(TOWFISH3D.default_r)[list(inputs)])
    k_nd, _, _ = control.lqr(a_nd[np.ix_(lon, lon)], b_nd[np.ix_(lon, list(inputs))], q, r)
    return _to_physical(params, speed, k_nd, lon, inputs)


class LQR3DPolicy:
    """u = −K(V̄) x on TowFish3D-v0's observation, clipped to the actuator limits, with SB3's ``predict``.

    ``actuators``: the env's actuator set, designed on the model's nondimensional linearization: ``"rudder"``,
    ``"lateral_mass"``, ``"lateral"`` the independent lateral LQR on those inputs; ``"longitudinal"`` the
    longitudinal LQR; ``"all"`` both side by side (decoupled), or with ``coupled`` the full-state LQR on all 15
    states and 4 inputs.

    Gain-scheduled over speed as the longitudinal LQR (:class:`towfish_env.control.lqr_schedule.GainSchedule`): the
    nondimensional gain K̃ designed on ``speeds`` (default every 0.1 m/s from 0.5 to 3) and interpolated
    piecewise-cubically (PCHIP), K = T_u⁻¹ K̃(V̄) T_x; ``speeds=None`` designs at each observed speed instead."""

    def __init__(
        self,
        actuators: str = "lateral",
        coupled: bool = False,
        params: Any = None,
        limits: Any = None,
        speeds: tuple[float, ...] | None = SPEED_GRID,
    ):
        self.actuators = actuators
        self.cols = list(TOWFISH3D.check_actuators(actuators))
        if coupled and actuators != "all":
            raise ValueError(f"coupled is for actuators='all' (the full-state LQR), got actuators={actuators!r}")
        self.coupled = bool(coupled)
        self.params = TOWFISH3D.default_params() if params is None else params
        self.limits = TOWFISH3D.default_limits() if limits is None else limits
        self._high = TOWFISH3D.input_limits(self.limits)
        self._gains: dict[float, np.ndarray] = {}
        self.speeds = None if speeds is None else _check_grid(speeds)
        self._interp = None
        suffix = ":coupled" if coupled else ""
        self.name = f"lqr3d:{actuators}{suffix}"

    def design(self, speed: float) -> np.ndarray:
        """K (4, 15) designed at ``speed`` (m/s), physical units."""
        lateral = [c for c in self.cols if c >= 2]
        if self.coupled:
            return coupled_lqr(speed, (0, 1, 2, 3), self.params)
        k = lateral_lqr(speed, tuple(lateral), self.params) if lateral else np.zeros((4, 15))
        if 0 in self.cols:
            k = k + longitudinal_lqr(speed, self.params)
        return k

    def gain(self, speed: float) -> np.ndarray:
        """K (4, 15) at ``speed`` (m/s): the schedule's (or the design at that speed), kept per speed."""
        speed = float(speed)
        if speed not in self._gains:
            if self.speeds is None:
                self._gains[speed] = self.design(speed)
            else:
                lo, hi = self.speeds[0], self.speeds[-1]
                if not (math.isfinite(speed) and lo - 1e-9 <= speed <= hi + 1e-9):
                    raise ValueError(f"speed={speed!r} is outside the scheduled range [{lo}, {hi}] m/s")
                if self._interp is None:
                    import scipy.interpolate

                    table = np.stack([self._nondimensional(v, self.design(v)) for v in self.speeds])
                    self._interp = scipy.interpolate.PchipInterpolator(self.speeds, table, axis=0)
                k_nd = self._interp(min(max(speed, lo), hi))
                self._gains[speed] = self._nondimensional(speed, k_nd, inverse=True)
        return self._gains[speed]

    def _nondimensional(self, speed: float, k: np.ndarray, inverse: bool = False) -> np.ndarray:
        """K̃ = T_u K T_x⁻¹ (``inverse``: K from K̃)."""
        tx = TOWFISH3D.state_scale(self.params, speed)
        tu = TOWFISH3D.input_scale(self.params, speed)
        ratio = tu[:, None] / tx[None, :]
        return k / ratio if inverse else k * ratio

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ):
        obs = np.asarray(observation, dtype=float)
        decoded = TOWFISH3D.decode_obs(self.params, self.limits, obs)
        u = np.stack([-self.gain(v) @ x for x, v in zip(decoded.x, decoded.speed, strict=True)])
        action = np.clip(u[:, self.cols] / self._high[self.cols], -1.0, 1.0).astype(np.float32)
        return (action if obs.ndim == 2 else action[0]), state

    def batch_action(self, observation: np.ndarray) -> np.ndarray:
        """:meth:`predict`'s actions for a batch (n, n_obs) of raw observations, for batched rollouts: rows at one
        speed take one gain product (X Kᵀ, equal to predict's per-row K x to rounding), rows at different speeds
        predict's per-row products."""
        decoded = TOWFISH3D.decode_obs(self.params, self.limits, observation)
        speeds = np.asarray(decoded.speed, dtype=float)
        if not np.all(speeds == speeds[0]):
            return self.predict(observation)[0]
        u = -np.asarray(decoded.x) @ self.gain(float(speeds[0])).T
        return np.clip(u[:, self.cols] / self._high[self.cols], -1.0, 1.0).astype(np.float32)
