r"""LQR with integral action (LQI) and anti-windup: removes the steady error an asymmetry leaves.

A static state feedback u = −Kx holds a biased fish where the bias balances −Kx, i.e. off x = 0
(:mod:`towfish_env.physics.trim`). Integral states on the regulated outputs remove that error:

    ξ̇ = y,  y = (θ, b3) with both actuators, y = θ with one (a single input can hold one output:
    the augmented pair below is not stabilizable with two integrators and one input; tested).

Design (python-control, as the paper's LQR): the saturation-aware ("lowgain") model and weights
of :mod:`towfish_env.control.lqr_lowgain` at each speed — z̃ = [x̃, δS] with the fin rate as the input
when the fins are used — augmented with ξ̃ = ∫ ỹ dt̃ (nondimensional, t̃ = t V̄/l), weighted by
``integral_weight`` (:data:`INTEGRAL_WEIGHT`), and solved as the sampled-data LQR for the env's
0.1 s control period (Van Loan discretization, ``control.dlqr``, :func:`lqr_design.solve_lqr`).
The design model is the symmetric fish at x = 0: the controller does not know the bias.
Gains are scheduled over speed like the LQR's (:class:`LQIPolicy`).

Anti-windup by back-calculation (Åström & Hägglund, *Advanced PID Control*, ISA 2006, §3.5;
Åström & Murray, *Feedback Systems*, 2008, §10.4): when the command u is cut to what the
actuators can do, u_s (fin angle and rate limits, moving-mass force limit), the integrators are
driven back so that the unsaturated command approaches u_s with tracking time T_t::

    ξ_{k+1} = ξ_k + dt y_k + (dt / T_t) K_ξ⁺ (u_k − u_s,k)     (K_ξ⁺ the pseudo-inverse)

The seed paper's reference [6] for its windup remark is not identified here (its reference list
is not in the seed text); back-calculation is the standard technique and the one used for
underwater vehicles with saturating planes, so it is used and named as such.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy.linalg

from towfish_env.control.lqr_design import (
    ACTUATOR_INPUTS,
    check_actuators,
    fin_state_model,
    nondimensional_model,
    solve_lqr,
)
from towfish_env.control.lqr_lowgain import saturation_aware_weights
from towfish_env.control.lqr_schedule import LOWGAIN_SPEED_GRID, _single_thread_blas, scales_over_speeds
from towfish_env.physics.parameters import (
    PAPER_Q,
    PAPER_R,
    SPEED_HALF,
    SPEED_MID,
    SPEED_RANGE,
    ActuatorLimits,
    TowFishParams,
)

INTEGRATED_OUTPUTS = {"fins": (1,), "mass": (1,), "both": (1, 0)}
"""State indices integrated per actuator set: pitch θ (and depth b3 with both actuators)."""
INTEGRAL_WEIGHT = 3000.0
"""Nondimensional weight on each (∫ỹ dt̃)² (Q on θ̃, b̃3 is the paper's 1000)."""
ANTI_WINDUP = ("none", "back-calculation")
VARIANTS = {"integral": "none", "integral-aw": "back-calculation"}
"""The ``lqr:<actuators>:<variant>`` names of the LQI and their ``anti_windup``."""
TRACKING_PERIODS = 2.0
"""Back-calculation tracking time T_t in control periods."""
DEFAULT_DT = 0.1


def augmented_model(a: np.ndarray, b: np.ndarray, outputs: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """[z; ξ] with ξ̇ = z[outputs]: A_aug = [[A, 0], [C, 0]], B_aug = [B; 0]."""
    n, m = b.shape
    k = len(outputs)
    a_aug = np.zeros((n + k, n + k))
    a_aug[:n, :n] = a
    for row, i in enumerate(outputs):
        a_aug[n + row, i] = 1.0
    b_aug = np.zeros((n + k, m))
    b_aug[:n] = b
    return a_aug, b_aug


def integral_rank_condition(a: np.ndarray, b: np.ndarray, outputs: tuple[int, ...]) -> bool:
    """Whether integrators on ``outputs`` can be stabilized: rank [[A, B], [C, 0]] = n + k."""
    n, m = b.shape
    c = np.zeros((len(outputs), n))
    for row, i in enumerate(outputs):
        c[row, i] = 1.0
    big = np.block([[a, b], [c, np.zeros((len(outputs), m))]])
    return int(np.linalg.matrix_rank(big)) == n + len(outputs)


@functools.lru_cache(maxsize=64)
def _lqi_table(
    params: TowFishParams, actuators: str, limits: ActuatorLimits, speeds: tuple, weight: float, dt: float
) -> tuple[np.ndarray, bool]:
    """Nondimensional LQI gains on the grid (n_speeds, n_act, n_z + k) and whether δS is a state."""
    cols = check_actuators(actuators)
    outputs = INTEGRATED_OUTPUTS[actuators]
    q_mat = np.diag(PAPER_Q)
    gains = []
    fin_state = False
    with _single_thread_blas():
        for v in speeds:
            r_v, rate_w = saturation_aware_weights(params, v, actuators, limits, None, None, 15.0, dt)
            r_v = np.asarray(PAPER_R if r_v is None else r_v, dtype=float)
            a_nd, b_nd, _, _, ts = nondimensional_model(params, float(v))
            if rate_w is None:
                a, b = a_nd, b_nd[:, list(cols)]
                qq = q_mat
                rr = np.diag(r_v[list(cols)])
            else:
                fin_state = True
                a, b = fin_state_model(a_nd, b_nd, cols)
                qq = scipy.linalg.block_diag(q_mat, np.diag(r_v[:1]))
                rr = np.diag(r_v[list(cols)])
                rr[0, 0] = rate_w
            a_aug, b_aug = augmented_model(a, b, outputs)
            q_aug = scipy.linalg.block_diag(qq, weight * np.eye(len(outputs)))
            context = f"LQI speed={v} m/s, actuators={actuators!r}"
            k_nd, _, _ = solve_lqr(a_aug, b_aug, q_aug, rr, context, dt / ts)
            gains.append(k_nd)
    table = np.array(gains)
    table.setflags(write=False)
    return table, fin_state


class LQIPolicy:
    """Gain-scheduled LQI on TowFish observations, with SB3's recurrent ``predict`` signature.

    ``predict(obs, state, episode_start)`` returns (action, state): ``state`` (n, k) holds the
    physical integrals (∫θ dt in rad·s, ∫b3 dt in m·s); ``episode_start`` rows restart at zero.
    Called without ``state`` it keeps the integrals itself (one episode batch at a time;
    :meth:`reset_episodes` clears them). ``anti_windup``: ``"back-calculation"`` or ``"none"``.
    """

    stateful = True
    """The evaluation loop passes ``state`` and ``episode_start`` (towfish_agents.evaluation.rollout)."""

    def __init__(
        self,
        actuators: str = "both",
        anti_windup: str = "back-calculation",
        params: TowFishParams | None = None,
        limits: ActuatorLimits | None = None,
        speeds: tuple[float, ...] = LOWGAIN_SPEED_GRID,
        integral_weight: float = INTEGRAL_WEIGHT,
        dt: float = DEFAULT_DT,
        tracking_periods: float = TRACKING_PERIODS,
    ) -> None:
        import scipy.interpolate

        check_actuators(actuators)
        if anti_windup not in ANTI_WINDUP:
            raise ValueError(f"anti_windup={anti_windup!r} is not allowed; choose one of {ANTI_WINDUP}")
        self.params = TowFishParams() if params is None else params
        self.limits = ActuatorLimits() if limits is None else limits
        for field in ("fin_max_deg", "force_max"):
            if getattr(self.limits, field) is None:
                raise ValueError(f"limits.{field} must be finite: it scales the env action in [-1, 1]")
        self.actuators = actuators
        self.anti_windup = anti_windup
        self.variant = next(name for name, aw in VARIANTS.items() if aw == anti_windup)
        self.name = f"lqr:{actuators}:{self.variant}"
        self.dt = float(dt)
        self.tracking_time = float(tracking_periods) * self.dt
        self.cols = ACTUATOR_INPUTS[actuators]
        self.outputs = INTEGRATED_OUTPUTS[actuators]
        self.n_act = len(self.cols)
        self.speeds = np.asarray(speeds, dtype=float)
        self.gains_nd, self.fin_state = _lqi_table(
            self.params, actuators, self.limits, tuple(self.speeds.tolist()), float(integral_weight), self.dt
        )
        self._interp = scipy.interpolate.PchipInterpolator(self.speeds, self.gains_nd, axis=0, extrapolate=False)
        self.fin_max = math.radians(self.limits.fin_max_deg)
        rate = self.limits.fin_rate_deg_s
        self.fin_rate = math.inf if rate is None else math.radians(rate)
        full = np.array([self.fin_max, float(self.limits.force_max)])
        self._action_scale = full[list(self.cols)]
        self._xi: np.ndarray | None = None
        self.last_saturated = np.zeros(0, dtype=bool)
        """Rows of the last call whose command was cut to the limits (fin angle/rate, force)."""

    def gains(self, speed: np.ndarray) -> np.ndarray:
        """Physical gains (n, n_act, n_z + k) on [x, (δS), ∫y dt] at ``speed`` (n,)."""
        v = np.clip(np.asarray(speed, dtype=float), self.speeds[0], self.speeds[-1])
        k_nd = self._interp(v)
        tx, tu = scales_over_speeds(self.params, v)
        length = self.params.length
        parts = [tx]
        if self.fin_state:
            parts.append(np.ones((v.size, 1)))
        parts.append(tx[:, list(self.outputs)] * (v / length)[:, None])  # ξ̃ = T_x ξ V̄/l
        tz = np.concatenate(parts, axis=1)
        tv = tu[:, list(self.cols)].copy()
        if self.fin_state:
            tv[:, 0] = length / v
        return k_nd * tz[:, None, :] / tv[:, :, None]

    def schedule(self, speed: float) -> np.ndarray:
        """Physical gains (n_act, n_z + k) at one speed (what a configuration digest records)."""
        return self.gains(np.array([float(speed)]))[0]

    def _command(self, obs: np.ndarray, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(env action (n, n_act), next integrals (n, k)) from observations and integrals."""
        speed = np.clip(SPEED_MID + SPEED_HALF * obs[:, 8], *SPEED_RANGE)
        tx, _ = scales_over_speeds(self.params, speed)
        x = obs[:, :7] / tx
        gains = self.gains(speed)
        delta = obs[:, 7] * self.fin_max
        parts = [x, delta[:, None]] if self.fin_state else [x]
        z = np.concatenate([*parts, xi], axis=1)
        u = -np.einsum("nij,nj->ni", gains, z)  # fin rate (rad/s) or fin angle (rad); force (N)
        u_sat = u.copy()
        if 0 in self.cols:
            if self.fin_state:
                lo = np.maximum(-self.fin_rate, (-self.fin_max - delta) / self.dt)
                hi = np.minimum(self.fin_rate, (self.fin_max - delta) / self.dt)
                u_sat[:, 0] = np.clip(u[:, 0], lo, hi)
            else:
                u_sat[:, 0] = np.clip(u[:, 0], -self.fin_max, self.fin_max)
        if 1 in self.cols:
            u_sat[:, -1] = np.clip(u[:, -1], -self.limits.force_max, self.limits.force_max)
        self.last_saturated = np.any(np.abs(u - u_sat) > 1e-12 * (1.0 + np.abs(u)), axis=1)
        y = x[:, list(self.outputs)]
        xi_next = xi + self.dt * y
        if self.anti_windup == "back-calculation":
            k_xi = gains[:, :, -len(self.outputs) :]  # (n, n_act, k)
            excess = u - u_sat
            xi_next += (self.dt / self.tracking_time) * np.einsum("nki,ni->nk", np.linalg.pinv(k_xi), excess)
        cmd = u_sat.copy()
        if self.fin_state:
            cmd[:, 0] = delta + u_sat[:, 0] * self.dt
        action = np.clip(cmd / self._action_scale, -1.0, 1.0).astype(np.float32)
        return action, xi_next

    def predict(
        self,
        observation: np.ndarray,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """SB3 recurrent style: (action, integrals) for one observation (9,) or a batch (n, 9)."""
        obs = np.asarray(observation, dtype=float)
        single = obs.ndim == 1
        obs2 = obs.reshape(1, -1) if single else obs
        if obs2.ndim != 2 or obs2.shape[1] != 9:
            raise ValueError(f"observation must have shape (9,) or (n, 9), got {obs.shape}")
        n, k = obs2.shape[0], len(self.outputs)
        if state is not None:
            xi = np.array(state, dtype=float)
            if xi.size != n * k or not np.all(np.isfinite(xi)):
                raise ValueError(f"state must hold {n}×{k} finite integrals (∫θ dt, ∫b3 dt per row), got {state!r}")
            xi = xi.reshape(n, k)
        elif self._xi is not None and self._xi.shape == (n, k):
            xi = self._xi.copy()
        else:
            xi = np.zeros((n, k))
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool)
            if starts.size != n:
                raise ValueError(f"episode_start must hold {n} flags, got {episode_start!r}")
            xi[starts.reshape(n)] = 0.0
        action, xi_next = self._command(obs2, xi)
        self._xi = xi_next
        return (action[0] if single else action), (xi_next[0] if single else xi_next)

    def reset_episodes(self) -> None:
        """Forget the kept integrals: the next call starts new episodes."""
        self._xi = None

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return self.predict(observation)[0]

    def __repr__(self) -> str:
        return f"LQIPolicy(actuators={self.actuators!r}, anti_windup={self.anti_windup!r})"


__all__ = [
    "ANTI_WINDUP",
    "INTEGRAL_WEIGHT",
    "INTEGRATED_OUTPUTS",
    "VARIANTS",
    "LQIPolicy",
    "augmented_model",
    "integral_rank_condition",
]
