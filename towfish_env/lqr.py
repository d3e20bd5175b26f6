r"""LQR reference controller: the seed paper's Section 3, gain-scheduled over speed, saturation-aware.

The design is the paper's: ``control.lqr`` on the nondimensional linearization about the trim
(mass m, length l, time l/V̄), cost (3) with Q = diag(1000, 1000, 0, 0, 0, 0, 0), R = diag(100, 1),
solved separately for each actuator set, the gain converted back to physical units::

    ũ = −K̃ x̃,  x̃ = T_x x,  ũ = T_u u   ⇒   u = −K x,  K = T_u⁻¹ K̃ T_x.

Layers, bottom up (no gymnasium, no SB3 here: controllers sit above the physics):

* :func:`solve_lqr` — ``control.lqr`` with a clear :class:`RiccatiError` on failure.
* :func:`lqr_design` / :func:`lqr_gain` — the paper's design at one speed for one actuator set.
* :func:`saturation_aware_weights` — the "lowgain" variant: penalties raised per input until
  the *linear* closed-loop response to the design disturbance stays inside the actuator limits.
* :class:`GainSchedule` — gains precomputed on a speed grid (0.5 … 3 m/s) and interpolated.
* :class:`LQRPolicy` — the SB3-shaped ``predict(obs, state, episode_start, deterministic)`` on
  TowFish-v0 observations, so evaluation code treats the LQR and learned agents alike.

Variants (``LQRPolicy.variants``):

* ``"clipped"``: the paper's unconstrained LQR, its command clipped to the limits. A
  static state feedback has no integrator, so there is nothing to wind up; saturation only costs
  performance, and the fin rate limit and rail stops act inside the plant.
* ``"lowgain"`` (default): LQR with the penalties tuned to the limits (see
  :func:`saturation_aware_weights`): the applied fin angle becomes a state and its rate the input,
  and each penalty is raised until the linear response to the design disturbance (15° pitch)
  stays inside |δS| ≤ 25°, |δ̇S| ≤ 60°/s, |u_m̄| ≤ 200 N and the rail stops; the command is still
  clipped as a safety net. Under the env's limits it is the only variant that regulates at 3 m/s
  (the clipped LQR falls into a fin rate-limit oscillation there); at 0.5 m/s it costs a few
  percent more than "clipped". Measured, not assumed: README, "LQR reference controller".
"""

from __future__ import annotations

import contextlib
import functools
import math
from typing import NamedTuple

import control
import numpy as np
import scipy.linalg

from towfish_env import dynamics
from towfish_env.parameters import (
    PAPER_Q,
    PAPER_R,
    SPEED_HALF,
    SPEED_MID,
    SPEED_RANGE,
    ActuatorLimits,
    TowFishParams,
    _check_range,
)

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # only a speed-up
    threadpool_limits = None

ACTUATOR_INPUTS = {"fins": (0,), "mass": (1,), "both": (0, 1)}
"""Columns of u = [δS, u_m̄] each actuator set uses."""
VARIANTS = ("clipped", "lowgain")
DEFAULT_VARIANT = "lowgain"
DEFAULT_DT = 0.1
"""Control period (s) of TowFish-v0 the policy's gains are designed for (sampled-data LQR)."""
DEFAULT_SPEED_GRID = tuple(float(v) for v in np.round(np.linspace(SPEED_RANGE[0], SPEED_RANGE[1], 26), 10))
"""Gain-schedule grid: 0.5 … 3 m/s every 0.1 m/s."""
LOWGAIN_SPEED_GRID = tuple(float(v) for v in np.round(np.linspace(SPEED_RANGE[0], SPEED_RANGE[1], 11), 10))
"""Coarser grid (every 0.25 m/s) for the lowgain design, whose penalty search costs ~0.1 s a speed."""


class RiccatiError(RuntimeError):
    """The continuous algebraic Riccati equation has no stabilizing solution for this design."""


class LQRDesign(NamedTuple):
    """An LQR design at one speed: gains (physical and nondimensional), Riccati solution, poles."""

    speed: float
    actuators: str
    gain: np.ndarray
    """K (n_act × 7), physical units: u = −K x with u in (rad, N). With ``fin_state``: K (n_act × 8)
    on z = [x, δS_applied] and the first input is the fin rate δ̇S (rad/s) instead of δS."""
    gain_nd: np.ndarray
    """K̃ on the nondimensional state and input (same shape as ``gain``)."""
    riccati: np.ndarray
    """S (7 × 7 or 8 × 8), nondimensional: the optimal cost (3) from x̃0 is ½ x̃0ᵀ S x̃0."""
    poles: np.ndarray
    """Closed-loop eigenvalues of the linearization, physical units (1/s)."""
    q: np.ndarray
    r: np.ndarray
    dt: float | None = None
    """Zero-order-hold period (s) the gain is designed for; None = continuous time (the paper)."""
    fin_rate_weight: float | None = None
    """Nondimensional penalty on the fin rate (dδS/dt̃)² if the fin angle is a state, else None."""

    @property
    def fin_state(self) -> bool:
        """True for the fin-rate design: the applied fin angle is fed back, the fin rate commanded."""
        return self.fin_rate_weight is not None


def _check_actuators(actuators: str) -> tuple[int, ...]:
    if actuators not in ACTUATOR_INPUTS:
        raise ValueError(f"actuators={actuators!r} is not allowed; choose one of {tuple(ACTUATOR_INPUTS)}")
    return ACTUATOR_INPUTS[actuators]


def _weights(q, r, cols: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Q (7×7) and the R block of the used inputs from diagonals or full matrices."""
    q = np.asarray(PAPER_Q if q is None else q, dtype=float)
    r = np.asarray(PAPER_R if r is None else r, dtype=float)
    q_mat = np.diag(q) if q.ndim == 1 else q
    r_mat = np.diag(r) if r.ndim == 1 else r
    if q_mat.shape != (7, 7) or not np.all(np.isfinite(q_mat)):
        raise ValueError(f"q must be 7 finite diagonal values or a 7×7 matrix, got shape {q.shape}")
    if r_mat.shape != (2, 2) or not np.all(np.isfinite(r_mat)):
        raise ValueError(f"r must be 2 finite diagonal values (δS, u_m̄) or a 2×2 matrix, got shape {r.shape}")
    return q_mat, r_mat[np.ix_(cols, cols)]


def _van_loan(a_mat: np.ndarray, b_mat: np.ndarray, q_mat: np.ndarray, r_mat: np.ndarray, h: float):
    """Exact zero-order-hold discretization of ẋ = Ax + Bu and of the cost ∫ xᵀQx + uᵀRu dt.

    Van Loan (1978): with z = [x; u], F = [[A, B], [0, 0]], W = blkdiag(Q, R),
    expm([[−Fᵀ, W], [0, F]] h) = [[·, G12], [0, G22]], e^{Fh} = G22 and ∫₀ʰ e^{Fᵀs} W e^{Fs} ds = G22ᵀ G12.
    Returns Ad, Bd, Qd, Rd, Nd (the cross term) of the sampled-data problem.
    """
    n, m = b_mat.shape
    f = np.zeros((n + m, n + m))
    f[:n, :n] = a_mat
    f[:n, n:] = b_mat
    w = scipy.linalg.block_diag(q_mat, r_mat)
    big = np.zeros((2 * (n + m), 2 * (n + m)))
    big[: n + m, : n + m] = -f.T
    big[: n + m, n + m :] = w
    big[n + m :, n + m :] = f
    g = scipy.linalg.expm(big * h)
    phi = g[n + m :, n + m :]
    wd = phi.T @ g[: n + m, n + m :]
    wd = 0.5 * (wd + wd.T)
    return phi[:n, :n], phi[:n, n:], wd[:n, :n], wd[n:, n:], wd[:n, n:]


def solve_lqr(
    a_mat: np.ndarray,
    b_mat: np.ndarray,
    q_mat: np.ndarray,
    r_mat: np.ndarray,
    context: str = "",
    dt: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """LQR gain (K, S, E) with u = −K x, raising :class:`RiccatiError` with a clear message.

    ``dt=None``: ``control.lqr(A, B, Q, R)`` for the continuous cost ∫ xᵀQx + uᵀRu dt; E are the
    closed-loop eigenvalues. ``dt`` (same time unit as A): the sampled-data design, the same
    continuous cost minimized over inputs held for ``dt`` (Van Loan discretization, then
    ``control.dlqr`` with the cross term); E are the closed-loop eigenvalues z of the sampled loop.
    Fails if (A, B) is not stabilizable, Q is not positive semi-definite, R is not positive
    definite, or (Q, A) has an unobservable mode on the stability boundary.
    """
    where = f" ({context})" if context else ""
    if np.any(np.linalg.eigvalsh(0.5 * (r_mat + r_mat.T)) <= 0.0):
        raise RiccatiError(f"LQR{where}: R must be positive definite, got eigenvalues {np.linalg.eigvalsh(r_mat)}")
    try:
        if dt is None:
            k, s, e = control.lqr(a_mat, b_mat, q_mat, r_mat)
        else:
            ad, bd, qd, rd, nd = _van_loan(a_mat, b_mat, q_mat, r_mat, dt)
            k, s, e = control.dlqr(ad, bd, qd, rd, nd)
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise RiccatiError(
            f"LQR{where}: the Riccati equation has no stabilizing solution ({exc}). Check that the "
            "linearization is stabilizable with these actuators and Q is positive semi-definite."
        ) from exc
    k, s, e = np.asarray(k, dtype=float), np.asarray(s, dtype=float), np.asarray(e)
    unstable = np.max(e.real) >= 0.0 if dt is None else np.max(np.abs(e)) >= 1.0
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(s))) or unstable:
        raise RiccatiError(f"LQR{where}: no stabilizing solution (closed-loop eigenvalues {np.round(e, 4)})")
    return k, s, e


@functools.lru_cache(maxsize=512)
def _nd_model(params: TowFishParams, speed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Ã, B̃, T_x, T_u and the time unit at one speed (cached: the complex-step Jacobian is slow)."""
    a_nd, b_nd = dynamics.nondimensional_linearization(params, speed)
    out = (a_nd, b_nd, dynamics.state_scale(params, speed), dynamics.input_scale(params, speed))
    for arr in out:
        arr.setflags(write=False)
    return (*out, dynamics.time_scale(params, speed))


def lqr_design(
    params: TowFishParams,
    speed: float,
    actuators: str = "both",
    q: np.ndarray | tuple | None = None,
    r: np.ndarray | tuple | None = None,
    dt: float | None = None,
    fin_rate_weight: float | None = None,
) -> LQRDesign:
    """The paper's LQR at nominal speed ``speed`` (m/s) for one actuator set.

    ``q``, ``r``: diagonals (7 and 2 values, for [δS, u_m̄]) or full matrices of the
    nondimensional cost (3); default the paper's. Only the R entries of the used inputs matter.
    ``dt`` (s): design for a zero-order hold of that period (the env's control period) instead of
    the paper's continuous-time feedback; same cost (3), see :func:`solve_lqr`.
    ``fin_rate_weight``: make the applied fin angle a state and its rate the input, penalized by
    this nondimensional weight on (dδS/dt̃)² on top of cost (3) (the paper's R on δS becomes a
    state weight): a design that can respect a fin slew-rate limit (``fins``/``both`` only).
    """
    _check_range("speed", float(speed), *SPEED_RANGE)
    if dt is not None:
        _check_range("dt", float(dt), 0.0, 10.0, open_low=True)
    cols = _check_actuators(actuators)
    q_mat, r_mat = _weights(q, r, cols)
    a_nd, b_nd, tx, tu_all, ts = _nd_model(params, float(speed))
    context = f"speed={speed} m/s, actuators={actuators!r}" + ("" if dt is None else f", dt={dt} s")
    if fin_rate_weight is None:
        a, b, qq, rr = a_nd, b_nd[:, cols], q_mat, r_mat
        tz, tv = tx, tu_all[list(cols)]
    else:
        if 0 not in cols:
            raise ValueError(f"fin_rate_weight needs the fins; actuators={actuators!r} has none")
        _check_range("fin_rate_weight", float(fin_rate_weight), 0.0, math.inf, open_low=True)
        a, b = _fin_state_model(a_nd, b_nd, cols)
        qq = scipy.linalg.block_diag(q_mat, r_mat[:1, :1])
        rr = r_mat.copy()
        rr[0, 0] = fin_rate_weight
        tz = np.append(tx, 1.0)
        tv = tu_all[list(cols)].copy()
        tv[0] = ts  # fin rate: dδ/dt̃ = (l/V̄) dδ/dt
        context += ", fin-rate design"
    k_nd, s, e = solve_lqr(a, b, qq, rr, context, None if dt is None else dt / ts)
    gain = k_nd * tz[None, :] / tv[:, None]
    poles = e / ts if dt is None else np.log(e.astype(complex)) / dt
    rate_w = None if fin_rate_weight is None else float(fin_rate_weight)
    return LQRDesign(float(speed), actuators, gain, k_nd, s, poles, qq, rr, dt, rate_w)


def _fin_state_model(a_nd: np.ndarray, b_nd: np.ndarray, cols: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """z̃ = [x̃, δS], inputs [dδS/dt̃, ũ_m̄ (if used)]: the fin angle integrates its commanded rate."""
    a = np.zeros((8, 8))
    a[:7, :7] = a_nd
    a[:7, 7] = b_nd[:, 0]
    b = np.zeros((8, len(cols)))
    b[7, 0] = 1.0
    if len(cols) == 2:
        b[:7, 1] = b_nd[:, 1]
    return a, b


def lqr_gain(
    params: TowFishParams,
    speed: float,
    actuators: str = "both",
    q: np.ndarray | tuple | None = None,
    r: np.ndarray | tuple | None = None,
    dt: float | None = None,
) -> np.ndarray:
    """K (n_act × 7) in physical units, u = −K x, of the paper's LQR (see :func:`lqr_design`)."""
    return lqr_design(params, speed, actuators, q, r, dt).gain


def care_gain(
    params: TowFishParams,
    speed: float,
    actuators: str = "both",
    q: np.ndarray | tuple | None = None,
    r: np.ndarray | tuple | None = None,
) -> np.ndarray:
    """The continuous gain from ``scipy.linalg.solve_continuous_are`` directly (a cross-check)."""
    cols = _check_actuators(actuators)
    q_mat, r_mat = _weights(q, r, cols)
    a_nd, b_nd = dynamics.nondimensional_linearization(params, speed)
    b = b_nd[:, cols]
    s = scipy.linalg.solve_continuous_are(a_nd, b, q_mat, r_mat)
    k_nd = np.linalg.solve(r_mat, b.T @ s)
    tx = dynamics.state_scale(params, speed)
    tu = dynamics.input_scale(params, speed)[list(cols)]
    return k_nd * tx[None, :] / tu[:, None]


# ----------------------------------------------------------------------------------------------
# Saturation-aware ("lowgain") design
# ----------------------------------------------------------------------------------------------


def design_state(params: TowFishParams, pitch_deg: float = 15.0) -> np.ndarray:
    """The design disturbance: the paper's initial pitch, at rest at the trim speed."""
    x0 = np.zeros(dynamics.N_STATE)
    x0[1] = math.radians(pitch_deg)
    return x0


def linear_peaks(
    params: TowFishParams, design: LQRDesign, x0: np.ndarray, duration_nd: float = 20.0
) -> dict[str, float]:
    """Peaks of the linear closed loop from x0: |δS| (rad), |δ̇S| (rad/s, fin-rate design only),
    |u_m̄| (N) and |r1| (m), as a dict with keys ``fin``, ``fin_rate``, ``force``, ``rail``.

    The linearization closed with ``design`` (continuous, or sampled with its ``dt``) is
    propagated exactly over ``duration_nd`` time units l/V̄.
    """
    a_nd, b_nd, tx, tu_all, ts = _nd_model(params, design.speed)
    cols = ACTUATOR_INPUTS[design.actuators]
    if design.fin_state:
        a, b = _fin_state_model(a_nd, b_nd, cols)
        tv = tu_all[list(cols)].copy()
        tv[0] = ts
        z0 = np.append(np.asarray(x0) * tx, 0.0)
    else:
        a, b, tv = a_nd, b_nd[:, list(cols)], tu_all[list(cols)]
        z0 = np.asarray(x0) * tx
    if design.dt is None:
        n_steps = 400
        phi = scipy.linalg.expm((a - b @ design.gain_nd) * duration_nd / n_steps)
    else:
        h = design.dt / ts
        n_steps = math.ceil(duration_nd / h)
        ad, bd, *_ = _van_loan(a, b, np.zeros(a.shape), np.eye(len(cols)), h)
        phi = ad - bd @ design.gain_nd
    zs = _propagate(phi, z0, n_steps)
    v = np.abs(zs @ design.gain_nd.T) / tv
    peaks = {"fin": 0.0, "fin_rate": 0.0, "force": 0.0, "rail": float(np.max(np.abs(zs[:, 5])) / tx[5])}
    for j, i in enumerate(cols):
        if i == 1:
            peaks["force"] = float(np.max(v[:, j]))
        elif design.fin_state:
            peaks["fin_rate"] = float(np.max(v[:, j]))
            peaks["fin"] = float(np.max(np.abs(zs[:, 7])))
        else:
            peaks["fin"] = float(np.max(v[:, j]))
    return peaks


def _propagate(phi: np.ndarray, z0: np.ndarray, n_steps: int) -> np.ndarray:
    """z_k = Φᵏ z0 for k = 0 … n_steps, (n_steps + 1, n): by eigendecomposition when well
    conditioned (one vectorized power), else step by step."""
    w, vecs = np.linalg.eig(phi)
    if np.linalg.cond(vecs) < 1e6:
        c = np.linalg.solve(vecs, z0.astype(complex))
        k = np.arange(n_steps + 1)[:, None]
        return ((w[None, :] ** k) * c[None, :] @ vecs.T).real
    zs = np.empty((n_steps + 1, z0.size))
    zs[0] = z0
    for i in range(n_steps):
        zs[i + 1] = phi @ zs[i]
    return zs


BASE_FIN_RATE_WEIGHT = 1e-3
"""Starting nondimensional fin-rate penalty of the lowgain search (negligible next to R_δS = 100)."""


def saturation_aware_weights(
    params: TowFishParams,
    speed: float,
    actuators: str,
    limits: ActuatorLimits,
    q: np.ndarray | tuple | None = None,
    r: np.ndarray | tuple | None = None,
    pitch_deg: float = 15.0,
    dt: float | None = None,
    tolerance: float = 0.05,
) -> tuple[np.ndarray, float | None]:
    """Input penalties tuned to the limits: (R diagonal (2,), fin-rate weight or None).

    The "lowgain" design. If the fins are used and ``limits.fin_rate_deg_s`` is finite, the fin
    angle becomes a state and its rate the input (:func:`lqr_design` with ``fin_rate_weight``).
    Each penalty is then raised by a multiplier s ≥ 1 until the *linear* response to a
    ``pitch_deg`` initial pitch keeps its constraint: R_δS for |δS| ≤ fin_max, the rate weight
    for |δ̇S| ≤ fin_rate, R_u for |u_m̄| ≤ force_max and |r1| ≤ rail_max. Multipliers are bisected
    in log-space (relative ``tolerance``) one at a time and only grow, sweeping until every
    constraint holds. Limits that are ``None`` are not constraints. This is an honest, local
    guarantee: larger disturbances still saturate (the command is clipped as a safety net).
    """
    cols = _check_actuators(actuators)
    base_r = np.asarray(PAPER_R if r is None else r, dtype=float)
    if base_r.shape != (2,):
        raise ValueError(f"r must be 2 diagonal values (δS, u_m̄) for the lowgain design, got shape {base_r.shape}")
    x0 = design_state(params, pitch_deg)
    fin_state = 0 in cols and limits.fin_rate_deg_s is not None
    # knob -> (constraints it answers for, their bounds)
    knobs: dict[str, dict[str, float]] = {}
    if 0 in cols and limits.fin_max_deg is not None:
        knobs["fin"] = {"fin": math.radians(limits.fin_max_deg)}
    if fin_state:
        knobs["fin_rate"] = {"fin_rate": math.radians(limits.fin_rate_deg_s)}
    if 1 in cols:
        knobs["force"] = {}
        if limits.force_max is not None:
            knobs["force"]["force"] = float(limits.force_max)
        if limits.rail_max is not None:
            knobs["force"]["rail"] = float(limits.rail_max)
    scale = dict.fromkeys(knobs, 1.0)

    def weights(s: dict[str, float]) -> tuple[np.ndarray, float | None]:
        rr = base_r * np.array([s.get("fin", 1.0), s.get("force", 1.0)])
        return rr, (BASE_FIN_RATE_WEIGHT * s["fin_rate"] if fin_state else None)

    memo: dict[tuple, dict[str, float]] = {}

    def violated(s: dict[str, float], knob: str) -> bool:
        key = tuple(sorted(s.items()))
        if key not in memo:  # one design per trial, whichever constraint is asked about
            rr, rate_w = weights(s)
            memo[key] = linear_peaks(params, lqr_design(params, speed, actuators, q, rr, dt, rate_w), x0)
        return any(memo[key][c] > bound for c, bound in knobs[knob].items())

    for _sweep in range(30):
        if not any(violated(scale, k) for k in knobs):
            return weights(scale)
        for knob in knobs:
            if not violated(scale, knob):
                continue
            lo, hi = scale[knob], scale[knob] * 4.0
            trial = dict(scale)
            while True:  # bracket: grow the penalty until its constraint holds
                trial[knob] = hi
                if not violated(trial, knob):
                    break
                lo, hi = hi, hi * 4.0
                if hi > 1e12:
                    raise RiccatiError(
                        f"lowgain LQR (speed={speed} m/s, actuators={actuators!r}): no input penalty keeps "
                        f"{sorted(knobs[knob])} inside the limits for a {pitch_deg}° initial pitch"
                    )
            while hi / lo > 1.0 + tolerance:
                mid = math.sqrt(lo * hi)
                trial[knob] = mid
                if violated(trial, knob):
                    lo = mid
                else:
                    hi = mid
            scale[knob] = hi
    raise RiccatiError(f"lowgain LQR (speed={speed} m/s, actuators={actuators!r}): penalty search did not converge")


# ----------------------------------------------------------------------------------------------
# Gain scheduling
# ----------------------------------------------------------------------------------------------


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
                r_v, rate_w = saturation_aware_weights(params, v, actuators, limits, q_arr, r_arr, pitch_deg, dt)
            gains.append(lqr_design(params, v, actuators, q_arr, r_v, dt, rate_w).gain_nd)
            r_full = np.asarray(PAPER_R if r_v is None else r_v, dtype=float).reshape(-1)[:2]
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


def _scales(params: TowFishParams, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`dynamics.state_scale` and :func:`dynamics.input_scale` vectorized over speeds (..., 7), (..., 2)."""
    v = np.asarray(speed, dtype=float)
    length = params.length
    tx = np.empty((*v.shape, 7))
    tx[..., [0, 5]] = 1.0 / length
    tx[..., 1] = 1.0
    tx[..., 2] = length / v
    tx[..., [3, 4, 6]] = (1.0 / v)[..., None]
    tu = np.empty((*v.shape, 2))
    tu[..., 0] = 1.0
    tu[..., 1] = length / (params.mass * v**2)
    return tx, tu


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
    ) -> None:
        import scipy.interpolate

        self.params = TowFishParams() if params is None else params
        self.actuators = actuators
        self.cols = _check_actuators(actuators)
        grid = np.asarray(speeds, dtype=float)
        if grid.ndim != 1 or grid.size < 2 or np.any(np.diff(grid) <= 0):
            raise ValueError(f"speeds must be at least 2 strictly increasing values, got {speeds!r}")
        for v in (grid[0], grid[-1]):
            _check_range("speeds", float(v), *SPEED_RANGE)
        self.speeds = grid
        self.limits = limits
        self.dt = None if dt is None else float(dt)
        self.gains_nd, self.weights, self.fin_state = _schedule_table(
            self.params, actuators, _as_key(q), _as_key(r), tuple(grid.tolist()), limits, float(pitch_deg), self.dt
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
        """Physical K at ``speed`` (scalar → (n_act, 7); array (n,) → (n, n_act, 7)), u = −K x."""
        v = np.asarray(speed, dtype=float)
        tx, tu = _scales(self.params, v)
        tv = tu[..., list(self.cols)]
        if self.fin_state:  # z = [x, δS], first input the fin rate (see lqr_design)
            tx = np.concatenate([tx, np.ones((*v.shape, 1))], axis=-1)
            tv = tv.copy()
            tv[..., 0] = self.params.length / v
        return self.gain_nd(v) * tx[..., None, :] / tv[..., :, None]


# ----------------------------------------------------------------------------------------------
# Policy with the SB3 call shape
# ----------------------------------------------------------------------------------------------


class LQRPolicy:
    """Gain-scheduled LQR acting on TowFish-v0 observations, with SB3's ``predict`` signature.

    ``predict(obs)`` recovers V̄ = 1.75 + 1.25·obs[8] and the physical state x = obs[:7] / T_x(V̄),
    applies u = −K(V̄) x and returns the env action u / (fin_max, force_max) clipped to [−1, 1]
    (float32, shape (n_act,) or (n, n_act)). ``"clipped"`` does not feed back the applied fin
    angle obs[7]: the paper's design is a 7-state feedback.

    With ``variant="lowgain"`` and a finite fin rate limit the applied fin angle obs[7] *is* fed
    back: the design commands a fin rate (see :func:`saturation_aware_weights`), sent to the env
    as the command δS + δ̇S·dt.

    ``dt`` is the control period the gains are designed for: the env's 0.1 s by default (the
    sampled-data LQR of the same cost (3)); ``None`` gives the paper's continuous-time gains,
    which at 3 m/s are *unstable* when held for 0.1 s (fast fin-driven mode; see README).
    """

    variants = VARIANTS
    default_variant = DEFAULT_VARIANT

    def __init__(
        self,
        actuators: str = "both",
        variant: str = DEFAULT_VARIANT,
        params: TowFishParams | None = None,
        limits: ActuatorLimits | None = None,
        q: np.ndarray | tuple | None = None,
        r: np.ndarray | tuple | None = None,
        speeds: tuple[float, ...] | np.ndarray | None = None,
        pitch_deg: float = 15.0,
        dt: float | None = DEFAULT_DT,
    ) -> None:
        _check_actuators(actuators)
        if variant not in VARIANTS:
            raise ValueError(f"variant={variant!r} is not allowed; choose one of {VARIANTS}")
        self.params = TowFishParams() if params is None else params
        self.limits = ActuatorLimits() if limits is None else limits
        for field in ("fin_max_deg", "force_max"):
            if getattr(self.limits, field) is None:
                raise ValueError(f"limits.{field} must be finite: it scales the env action in [-1, 1]")
        self.actuators = actuators
        self.variant = variant
        self.name = f"lqr:{actuators}:{variant}"
        self.dt = dt
        lowgain_limits = self.limits if variant == "lowgain" else None
        if lowgain_limits is not None and dt is None and self.limits.fin_rate_deg_s is not None and actuators != "mass":
            raise ValueError(
                "variant='lowgain' commands a fin rate over a control period: dt must be given (env: 0.1 s)"
            )
        if speeds is None:
            speeds = DEFAULT_SPEED_GRID if lowgain_limits is None else LOWGAIN_SPEED_GRID
        self.schedule = GainSchedule(self.params, actuators, q, r, speeds, lowgain_limits, pitch_deg, dt)
        full = np.array([math.radians(self.limits.fin_max_deg), float(self.limits.force_max)])
        self._action_scale = full[list(ACTUATOR_INPUTS[actuators])]
        self.n_act = len(ACTUATOR_INPUTS[actuators])

    @classmethod
    def from_spec(
        cls, spec: str, params: TowFishParams | None = None, limits: ActuatorLimits | None = None
    ) -> LQRPolicy:
        """Build from the CLI spec ``"lqr"`` or ``"lqr:<actuators>[:<variant>]"``."""
        parts = spec.split(":")
        if parts[0] != "lqr" or len(parts) > 3:
            raise ValueError(f"policy spec {spec!r} is not 'lqr' or 'lqr:<actuators>[:<variant>]'")
        actuators = parts[1] if len(parts) > 1 else "both"
        variant = parts[2] if len(parts) > 2 else DEFAULT_VARIANT
        return cls(actuators=actuators, variant=variant, params=params, limits=limits)

    def physical_input(self, obs: np.ndarray) -> np.ndarray:
        """Unclipped u = −K(V̄) x (rad, N) for the used inputs, from observations (n, 9)."""
        speed = SPEED_MID + SPEED_HALF * obs[:, 8]
        speed = np.clip(speed, SPEED_RANGE[0], SPEED_RANGE[1])  # float32 round-off at the ends
        x = obs[:, :7] / _scales(self.params, speed)[0]
        gains = self.schedule(speed)  # (n, n_act, 7) or (n, n_act, 8) with the fin state
        if not self.schedule.fin_state:
            return -np.einsum("nij,nj->ni", gains, x)
        delta = obs[:, 7] * self._action_scale[0]  # applied fin angle (rad)
        v = -np.einsum("nij,nj->ni", gains, np.concatenate([x, delta[:, None]], axis=1))
        v[:, 0] = delta + v[:, 0] * self.dt  # command where the commanded rate takes the fin in one period
        return v

    def predict(
        self,
        observation: np.ndarray,
        state: tuple | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """SB3-style: (action, None). ``state``/``episode_start``/``deterministic`` are accepted
        for signature compatibility; the LQR is stateless and deterministic."""
        obs = np.asarray(observation, dtype=float)
        single = obs.ndim == 1
        obs2 = obs.reshape(1, -1) if single else obs
        if obs2.ndim != 2 or obs2.shape[1] != 9:
            raise ValueError(f"observation must have shape (9,) or (n, 9) (TowFish-v0), got {obs.shape}")
        u = self.physical_input(obs2)
        action = np.clip(u / self._action_scale, -1.0, 1.0).astype(np.float32)
        return (action[0] if single else action), None

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """The action alone (for simple loops)."""
        return self.predict(observation)[0]

    def __repr__(self) -> str:
        return f"LQRPolicy(actuators={self.actuators!r}, variant={self.variant!r})"
