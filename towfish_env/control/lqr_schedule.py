"""Gain scheduling over tow speed: LQR gains designed on a speed grid (0.5 … 3 m/s) and
interpolated (the paper's gain-scheduling remark), plain or saturation-aware."""

from __future__ import annotations

import contextlib
import functools

import numpy as np

from towfish_env.control.lqr_design import check_actuators, lqr_design
from towfish_env.control.lqr_lowgain import saturation_aware_weights
from towfish_env.models import LONGITUDINAL, Model
from towfish_env.physics.parameters import (
    PAPER_R,
    SPEED_GRID,
    SPEED_RANGE,
    ActuatorLimits,
    TowFishParams,
    check_range,
)

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # only a speed-up
    threadpool_limits = None

DEFAULT_SPEED_GRID = SPEED_GRID
"""Gain-schedule grid: 0.5 … 3 m/s every 0.1 m/s (:data:`towfish_env.physics.parameters.SPEED_GRID`)."""
LOWGAIN_SPEED_GRID = tuple(float(v) for v in np.round(np.linspace(SPEED_RANGE[0], SPEED_RANGE[1], 11), 10))
"""Coarser grid (every 0.25 m/s) for the lowgain design, whose penalty search costs ~0.1 s a speed."""


@functools.lru_cache(maxsize=64)
def _schedule_table(
    params: TowFishParams,
    actuators: str,
    q: tuple,
    r: tuple,
    speeds: tuple,
    limits: ActuatorLimits | None,
    pitch_deg: float,
    dt: float | None,
    model: Model = LONGITUDINAL,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Nondimensional gains K̃(V̄) on the grid, the weights used (R_δS, R_u, fin-rate weight or
    nan) and whether the fin angle is a state (cached: frozen dataclasses are hashable)."""
    q_arr = np.asarray(q) if q else None
    r_arr = np.asarray(r) if r else None
    gains, weights = [], []
    rate_w = None
    with _single_thread_blas():
        for v in speeds:
            if limits is None:
                r_v = r_arr
            else:
                if model is not LONGITUDINAL:
                    raise ValueError(f"the lowgain design needs the longitudinal model, not {model.name!r}")
                r_v, rate_w = saturation_aware_weights(params, v, actuators, limits, q_arr, r_arr, pitch_deg, dt)
            gains.append(lqr_design(params, v, actuators, q_arr, r_v, dt, rate_w, model).gain_nd)
            r_default = PAPER_R if model is LONGITUDINAL else model.default_r
            r_full = np.asarray(r_default if r_v is None else r_v, dtype=float).reshape(-1)[:2]
            weights.append([*r_full, np.nan if rate_w is None else rate_w])
    table, weights = np.array(gains), np.array(weights)
    table.setflags(write=False)
    weights.setflags(write=False)
    return table, weights, rate_w is not None


def _single_thread_blas() -> contextlib.AbstractContextManager:
    """Thousands of 8×8 … 18×18 solves: a multi-threaded BLAS only adds contention (measured 7×
    slower on 2 busy cores), so the grid is designed with one BLAS thread."""
    return contextlib.nullcontext() if threadpool_limits is None else threadpool_limits(1, user_api="blas")


def _as_key(value) -> tuple:
    return () if value is None else tuple(np.asarray(value, dtype=float).ravel().tolist())


def scales_over_speeds(
    params: TowFishParams, speed: float | np.ndarray, model: Model = LONGITUDINAL
) -> tuple[np.ndarray, np.ndarray]:
    """T_x and T_u of ``model`` over an array of speeds: (..., n_state), (..., n_input) (one call per
    distinct speed: a batch of envs has a few)."""
    return model.scales_over_speeds(params, speed)


class GainSchedule:
    """LQR gains precomputed on a speed grid and interpolated (the paper's gain-scheduling remark).

    The *nondimensional* gain K̃(V̄) is interpolated (piecewise-cubic, shape-preserving PCHIP):
    it varies smoothly and slowly with speed, while the physical gains scale like V̄² on the force
    channel. ``schedule(speed)`` returns the physical K at any speed in the grid's range.
    ``weights`` holds, per grid speed, (R_δS, R_u, fin-rate weight or nan) as designed.
    With ``limits`` the grid holds the saturation-aware ("lowgain") design for those limits; with
    ``dt`` the sampled-data design for that control period (see :func:`lqr_design`).
    """

    def __init__(
        self,
        params: TowFishParams | None = None,
        actuators: str = "both",
        q: np.ndarray | tuple | None = None,
        r: np.ndarray | tuple | None = None,
        speeds: tuple[float, ...] | np.ndarray = DEFAULT_SPEED_GRID,
        limits: ActuatorLimits | None = None,
        pitch_deg: float = 15.0,
        dt: float | None = None,
        model: Model = LONGITUDINAL,
    ) -> None:
        import scipy.interpolate

        self.model = model
        self.params = model.default_params() if params is None else params
        self.actuators = actuators
        self.cols = check_actuators(actuators, model)
        grid = np.asarray(speeds, dtype=float)
        if grid.ndim != 1 or grid.size < 2 or np.any(np.diff(grid) <= 0):
            raise ValueError(f"speeds must be at least 2 strictly increasing values, got {speeds!r}")
        for v in (grid[0], grid[-1]):
            check_range("speeds", float(v), *model.speed_range)
        self.speeds = grid
        self.limits = limits
        self.dt = None if dt is None else float(dt)
        self.gains_nd, self.weights, self.fin_state = _schedule_table(
            self.params,
            actuators,
            _as_key(q),
            _as_key(r),
            tuple(grid.tolist()),
            limits,
            float(pitch_deg),
            self.dt,
            model,
        )
        self._interp = scipy.interpolate.PchipInterpolator(grid, self.gains_nd, axis=0, extrapolate=False)

    def gain_nd(self, speed: float | np.ndarray) -> np.ndarray:
        """Interpolated K̃ at ``speed`` (scalar → (n_act, 7); array (n,) → (n, n_act, 7))."""
        v = np.asarray(speed, dtype=float)
        lo, hi = self.speeds[0], self.speeds[-1]
        if np.any(~np.isfinite(v)) or np.any(v < lo - 1e-9) or np.any(v > hi + 1e-9):
            raise ValueError(f"speed={speed!r} is outside the scheduled range [{lo}, {hi}] m/s")
        return self._interp(np.clip(v, lo, hi))

    def __call__(self, speed: float | np.ndarray) -> np.ndarray:
        """Physical K at ``speed`` (scalar → (n_act, 7); array (n,) → (n, n_act, 7)), u = −K x.

        The last call's speeds and gains are kept: an episode at a fixed speed (every step asks
        for the same speeds) gets a copy of them instead of a new interpolation, same bits."""
        v = np.asarray(speed, dtype=float)
        key = (v.shape, v.tobytes())
        memo = getattr(self, "_memo", None)
        if memo is not None and memo[0] == key:
            return memo[1].copy()
        gains = self._gains(v)
        self._memo = (key, gains.copy())
        return gains

    def _gains(self, v: np.ndarray) -> np.ndarray:
        tx, tu = self.model.scales_over_speeds(self.params, v)
        tv = tu[..., list(self.cols)]
        if self.fin_state:  # z = [x, δS], first input the fin rate (see lqr_design)
            tx = np.concatenate([tx, np.ones((*v.shape, 1))], axis=-1)
            tv = tv.copy()
            tv[..., 0] = self.model.time_scale(self.params, v)
        return self.gain_nd(v) * tx[..., None, :] / tv[..., :, None]
