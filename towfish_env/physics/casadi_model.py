r"""The physics kernel of :mod:`towfish_env.physics.dynamics` evaluated on CasADi symbols.

No model is written here. The kernel functions (``_rhs``, ``_solve_spd4``, ``_rk4_substep``,
``_stage_cost`` and the control-period loop of ``step_batch``) are plain Python that numba
compiles for floats and NumPy runs on complex numbers; this module runs the *same code objects*
again with their module globals rebound: ``np`` becomes a namespace of CasADi's elementary
functions, and the three branching helpers get symbolic stand-ins:

* ``_flow_angle`` → ``atan2(v3, v1)``, the function the float helper computes for every flow
  direction (it branches on the sign of v1 only to stay complex-step safe);
* ``_fin_update`` → the same servo lag and slew-rate clip written with ``fmin``/``fmax``
  (``"exact"``), or the next entry of a list of free fin angles (``"free"``, used by the
  relaxation in :mod:`towfish_env.control.optimum`);
* ``_apply_rail_stop`` → records r1 at every sub-step end and returns "not on a stop": the
  symbolic path is the dynamics *off* the stops, so callers must constrain |r1| < rail_max at
  the recorded points (the stop reaction inside ``_rhs`` is switched off the same way).

What comes out is therefore the env's own control period — fin update per sub-step, RK4,
trapezoidal cost — to round-off, as the tests check against the compiled kernel.
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca
import numpy as np

from towfish_env.physics import dynamics
from towfish_env.physics.parameters import ActuatorLimits, TowFishParams

FIN_MODES = ("exact", "smooth", "free")
SMOOTHING = 0.05
N_TARGET = dynamics.N_STATE + 2
"""Entries of an offset-free step's ``target``: x̃_s (7), δ_s (rad), u_s (N)."""
"""Corner radius of the ``"smooth"`` rate clip, as a fraction of the largest move per sub-step."""

_CASADI_NP = types.SimpleNamespace(
    sin=ca.sin,
    cos=ca.cos,
    sqrt=ca.sqrt,
    arctan=ca.atan,
    exp=ca.exp,
    pi=math.pi,
    empty=lambda n: [0.0] * int(n),
)


class _Rows(list):
    """A list of rows with the ``shape`` the kernel's batch loop reads."""

    @property
    def shape(self) -> tuple[int, ...]:
        return (len(self),)


def _rebind(fn: Callable, **names: Any) -> Callable:
    """A copy of kernel function ``fn`` (its Python source) whose globals see CasADi and ``names``."""
    py = getattr(fn, "py_func", fn)
    scope = dict(py.__globals__)
    scope["np"] = _CASADI_NP
    scope.update(names)
    return types.FunctionType(py.__code__, scope, py.__name__, py.__defaults__, py.__closure__)


def _flow_angle_symbolic(v1, v3, speed):
    return ca.atan2(v3, v1)


_rhs_towed_symbolic = _rebind(dynamics._rhs_towed, _flow_angle=_flow_angle_symbolic)
_rhs_symbolic = _rebind(dynamics._rhs, _rhs_towed=_rhs_towed_symbolic)


def _rhs_off_stops(x, vbar, fbar, delta_s, u_mbar, p, out, rail_constraint):
    """The kernel rhs with the stop reaction off (symbolic branches cannot test contact)."""
    _rhs_symbolic(x, vbar, fbar, delta_s, u_mbar, p, out, False)


_apply_kick_symbolic = _rebind(dynamics.apply_kick)
_rk4_fin_symbolic = _rebind(dynamics._rk4_substep_fin, _rhs=_rhs_off_stops)
_rk4_symbolic = _rebind(dynamics._rk4_substep, _rk4_substep_fin=_rk4_fin_symbolic)


def _servo_move(delta, delta_cmd, p, dt):
    """The fin move the servo lag asks for in one period and the rate limit's largest move
    (``dynamics._fin_update``'s arithmetic, in its order); the two updates differ only in the clip."""
    tau = p[dynamics.P_FIN_TAU]
    if tau > 0.0:
        target = delta_cmd + (delta - delta_cmd) * math.exp(-dt / tau)
    else:
        target = delta_cmd
    return target - delta, p[dynamics.P_FIN_RATE] * dt


def _fin_update_exact(delta, delta_cmd, p, dt):
    """``dynamics._fin_update`` with the clip as fmin/fmax (same arithmetic, same order)."""
    want, max_move = _servo_move(delta, delta_cmd, p, dt)
    move = ca.fmin(ca.fmax(want, -max_move), max_move)
    return delta + move


def _fin_update_smooth(delta, delta_cmd, p, dt):
    """The servo of :func:`_fin_update_exact` with the clip's corners rounded (radius ``SMOOTHING``
    times the largest move): twice differentiable for the NLP, within ``SMOOTHING``·max_move/2 of
    the env's clip; optima of it are judged by replaying them in the env."""
    want, max_move = _servo_move(delta, delta_cmd, p, dt)
    if not math.isfinite(max_move):
        return delta + want
    eps = SMOOTHING * max_move
    move = 0.5 * (ca.sqrt((want + max_move) ** 2 + eps**2) - ca.sqrt((want - max_move) ** 2 + eps**2))
    return delta + move


def packed_parameters(params: TowFishParams, limits: ActuatorLimits | None = None) -> list[float]:
    """The kernel's parameter vector as Python floats (CasADi multiplies those, not np.float64)."""
    return [float(v) for v in dynamics.pack_parameters(params, limits)]


def rhs(x: Sequence, speed: Any, tow_force: Any, delta_s: Any, u_mbar: Any, p: Sequence[float]) -> list:
    """ẋ = f(x, u) off the stops on CasADi (or float) arguments: the kernel's ``_rhs``."""
    out = [None] * dynamics.N_STATE
    _rhs_symbolic([x[i] for i in range(dynamics.N_STATE)], speed, tow_force, delta_s, u_mbar, list(p), out, False)
    return out


def rhs_function(params: TowFishParams, symbol: type = ca.SX) -> ca.Function:
    """CasADi Function ``f(x[7], u[2], speed, tow_force) -> xdot[7]`` of the kernel rhs."""
    x = symbol.sym("x", dynamics.N_STATE)
    u = symbol.sym("u", dynamics.N_INPUT)
    speed = symbol.sym("speed")
    fbar = symbol.sym("tow_force")
    out = rhs(ca.vertsplit(x), speed, fbar, u[0], u[1], packed_parameters(params))
    return ca.Function(
        "towfish_rhs", [x, u, speed, fbar], [ca.vertcat(*out)], ["x", "u", "speed", "tow_force"], ["xdot"]
    )


def control_period(
    x: Sequence,
    delta: Any,
    delta_cmd: Any,
    u_mbar: Any,
    speed: float,
    tow_force: float,
    p: Sequence[float],
    mass: float,
    dt: float,
    n_substeps: int,
    q_diag: Sequence[float],
    r_diag: Sequence[float],
    fin_mode: str = "exact",
    free_fins: Sequence | None = None,
    trace: list | None = None,
) -> tuple[list, Any, Any, list]:
    """One env control period, the kernel's ``step_batch`` loop on symbols (one row).

    Returns (state after the period, applied fin angle after it, nondimensional cost of the
    period, r1 at each sub-step end). ``fin_mode="exact"``: the env's servo from ``delta`` toward
    ``delta_cmd``; ``"smooth"``: the same with rounded clip corners; ``"free"``: the applied fin
    angle of sub-step j is ``free_fins[j]`` (the caller
    constrains it), ``delta_cmd`` unused. ``trace``, if given, receives (state, applied fin) at
    the period's start and after every sub-step: the points of the trapezoidal cost.
    """
    if fin_mode not in FIN_MODES:
        raise ValueError(f"fin_mode={fin_mode!r} is not allowed; choose one of {FIN_MODES}")
    if p[dynamics.P_FIN_EXACT] != 0.0:
        return _control_period_fin_exact(
            x, delta, delta_cmd, u_mbar, speed, tow_force, p, mass, dt, n_substeps, q_diag, r_diag, fin_mode,
            free_fins, trace,
        )  # fmt: skip
    rail_points: list = []

    def record_rail(xs, _p):
        rail_points.append(xs[5])
        if trace is not None:
            trace.append((list(xs), fins_applied[-1]))
        return False

    if fin_mode == "exact":
        fin_update = _fin_update_exact
    elif fin_mode == "smooth":
        fin_update = _fin_update_smooth
    else:
        if free_fins is None or len(free_fins) != n_substeps:
            raise ValueError(f"fin_mode='free' needs free_fins with n_substeps={n_substeps} entries")
        queue = list(free_fins)

        def fin_update(_delta, _cmd, _p, _dt):
            return queue.pop(0)

    fins_applied = [delta]

    def fin_update_recorded(*args):
        fins_applied.append(fin_update(*args))
        return fins_applied[-1]

    if trace is not None:
        trace.append(([x[i] for i in range(dynamics.N_STATE)], delta))
    loop = _rebind(
        dynamics._step_batch_strided,
        _rk4_substep=_rk4_symbolic,
        _fin_update=fin_update_recorded,
        _apply_rail_stop=record_rail,
    )
    states = _Rows([[x[i] for i in range(dynamics.N_STATE)]])
    deltas, cost, hits = [delta], [0.0], [0.0]
    loop(
        states, deltas, [speed], [tow_force], [delta_cmd], [u_mbar], list(p), float(mass), float(dt),
        int(n_substeps), list(q_diag), list(r_diag), cost, hits,
    )  # fmt: skip
    return states[0], deltas[0], cost[0], rail_points


def _fin_exact_symbolic(delta0, err, p, t, t_switch, fin_mode: str, eps: float):
    """``dynamics.fin_exact`` on symbols: the applied fin angle ``t`` s into the period.

    ``"exact"``: the ramp at the rate limit until ``t_switch``, then the lag (or the command), as
    ``if_else``. ``"smooth"`` with no lag: δ0 + clip(err, ±R t) with the clip's corners rounded by
    ``eps`` (rad), the same rounding as :func:`_fin_update_smooth`; with a lag, as ``"exact"``.
    """
    rate, tau = p[dynamics.P_FIN_RATE], p[dynamics.P_FIN_TAU]
    if not math.isfinite(rate):
        return delta0 + err if tau <= 0.0 else delta0 + err - err * ca.exp(-t / tau)
    if fin_mode == "smooth" and tau <= 0.0:
        bound = rate * t
        return delta0 + 0.5 * (ca.sqrt((err + bound) ** 2 + eps**2) - ca.sqrt((err - bound) ** 2 + eps**2))
    sign = ca.sign(err) + (err == 0)  # fin_exact's sign: +1 at err = 0
    if tau > 0.0:
        left = ca.if_else(t_switch > 0.0, err - sign * rate * t_switch, err)
        after = delta0 + err - left * ca.exp(-(t - t_switch) / tau)
    else:
        after = delta0 + err
    return ca.if_else(t < t_switch, delta0 + sign * rate * t, after)


def _control_period_fin_exact(
    x, delta0, delta_cmd, u_mbar, speed, tow_force, p, mass, dt, n_substeps, q_diag, r_diag, fin_mode, free_fins, trace
):
    """:func:`control_period` with ``fin_rate_exact`` (TowFish-v1): ``dynamics.control_period``'s loop.

    The env integrates the servo in closed form and splits the sub-step that holds the instant
    t_s where the rate limit stops binding (``dynamics.fin_switch_time``). A symbolic t_s cannot
    choose which sub-step to split, so every sub-step [t_j, t_j+1] is integrated as two RK4
    pieces split at clamp(t_s, t_j, t_j+1): one of them has length 0 (the identity, weight 0 in
    the trapezoidal cost) except in the sub-step that holds t_s, which the env splits there too.
    ``"exact"`` is therefore the env's period to round-off; ``"smooth"`` rounds the clip's
    corners (t_s from a rounded |err|); ``"free"``: ``free_fins[j]`` is the applied angle at the
    end of sub-step j and the path between is linear (RK4 stages at its start, middle and end),
    unsplit: the rate limit's corner inside a sub-step is what this relaxation leaves out.
    """
    rate, tau = p[dynamics.P_FIN_RATE], p[dynamics.P_FIN_TAU]
    length = p[dynamics.P_L]
    h = dt / n_substeps
    force_scale = mass * speed * speed / length
    xs = [x[i] for i in range(dynamics.N_STATE)]
    err = delta_cmd - delta0
    eps = SMOOTHING * rate * h if math.isfinite(rate) else 0.0
    if not math.isfinite(rate):
        t_switch = 0.0
    elif fin_mode == "smooth":
        t_switch = ca.fmax((ca.sqrt(err**2 + eps**2) - rate * tau) / rate, 0.0)
    else:
        t_switch = ca.fmax((ca.fabs(err) - rate * tau) / rate, 0.0)
    if fin_mode == "free":
        if free_fins is None or len(free_fins) != n_substeps:
            raise ValueError(f"fin_mode='free' needs free_fins with n_substeps={n_substeps} entries")

    def fin_at(t):
        return _fin_exact_symbolic(delta0, err, p, t, t_switch, fin_mode, eps)

    k = [[0.0] * dynamics.N_STATE for _ in range(5)]
    delta = delta0 if fin_mode == "free" else fin_at(0.0)
    cost_prev = dynamics._stage_cost(xs, delta, u_mbar, speed, length, force_scale, q_diag, r_diag)
    if trace is not None:
        trace.append((list(xs), delta))
    integral = 0.0
    rail_points: list = []
    for j in range(n_substeps):
        t_a, t_end = j * h, (j + 1) * h
        if fin_mode == "free":
            pieces = [(t_a, t_end, delta, 0.5 * (delta + free_fins[j]), free_fins[j])]
        else:
            t_b = ca.fmin(ca.fmax(t_switch, t_a), t_end) if math.isfinite(rate) else t_a
            pieces = [
                (lo, hi, fin_at(lo), fin_at(0.5 * (lo + hi)), fin_at(hi)) for lo, hi in ((t_a, t_b), (t_b, t_end))
            ]
        for lo, hi, d_a, d_m, d_b in pieces:
            _rk4_fin_symbolic(xs, speed, tow_force, d_a, d_m, d_b, u_mbar, list(p), hi - lo, *k)
            delta = d_b
            cost = dynamics._stage_cost(xs, delta, u_mbar, speed, length, force_scale, q_diag, r_diag)
            integral = integral + 0.5 * (hi - lo) * (cost_prev + cost)
            cost_prev = cost
        if trace is not None:  # the sub-step ends: a Gauss-Newton residual of the split cost, not its exact root
            trace.append((list(xs), delta))
        rail_points.append(xs[5])
    return xs, delta, integral * speed / length, rail_points


def step_function(
    params: TowFishParams,
    limits: ActuatorLimits,
    speed: float,
    dt: float = 0.1,
    n_substeps: int = 5,
    q_diag: Sequence[float] | None = None,
    r_diag: Sequence[float] | None = None,
    fin_mode: str = "exact",
    residuals: bool = False,
    offset_free: bool = False,
) -> ca.Function:
    """CasADi Function of one env control period on the observation's nondimensional state.

    ``F(xs[7], delta, cmd, force, jump[, fins[n_substeps]]) -> (xs_next[7], delta_next, cost,
    r1[n_substeps])`` with xs = T_x x (the env's observation scaling), ``delta`` the applied fin
    angle (rad), ``cmd`` the fin command (rad), ``force`` the moving-mass force (N) and ``jump``
    the pitch-rate kick ΔΩ2 (rad/s) the env adds before the period. ``r1`` (m) at the sub-step
    ends, where the env tests the rail stops. ``residuals=True`` adds an output ``res`` with
    cost = ½‖res‖²: the period's cost as a sum of squares, for a Gauss-Newton Hessian.

    ``offset_free=True`` (the offset-free MPC, :mod:`towfish_env.control.mpc`) adds two inputs
    after ``jump``: ``dist`` = (M_d N·m, Z_d N), a pitching moment on the hull (M_d cos θ in the
    pitch row, as a CG offset x_g's M_d = −W_h x_g) and a net weight at the centre of buoyancy,
    entering through the kernel's own asymmetry terms (``P_HULL_MOMENT_X`` −= M_d,
    ``P_NET_WEIGHT`` += Z_d); and ``target`` = (x̃_s[7], δ_s rad, u_s N), the steady state the
    cost is centred on: ``cost`` is then the trapezoidal cost (3) of the deviations from it
    (on the sub-step ends, where the kernel's cost is evaluated without the rate limit's split).
    """
    from towfish_env.physics.parameters import PAPER_Q, PAPER_R

    q_diag = PAPER_Q if q_diag is None else q_diag
    r_diag = PAPER_R if r_diag is None else r_diag
    scale = dynamics.state_scale(params, speed).tolist()
    xs = ca.SX.sym("xs", dynamics.N_STATE)
    delta = ca.SX.sym("delta")
    cmd = ca.SX.sym("cmd")
    force = ca.SX.sym("force")
    jump = ca.SX.sym("jump")
    fins = ca.SX.sym("fins", n_substeps)
    x = [xs[i] / scale[i] for i in range(dynamics.N_STATE)]
    p = packed_parameters(params, limits)
    dist = ca.SX.sym("dist", 2)
    target = ca.SX.sym("target", N_TARGET)
    if offset_free:
        p = list(p)
        p[dynamics.P_BIAS_ON] = 1.0
        p[dynamics.P_HULL_MOMENT_X] = p[dynamics.P_HULL_MOMENT_X] - dist[0]
        p[dynamics.P_NET_WEIGHT] = p[dynamics.P_NET_WEIGHT] + dist[1]
    _apply_kick_symbolic(x, jump, p)  # TowFish-v0: Ω2 += jump; with kick_angular_impulse the hull's impulse
    free = ca.vertsplit(fins) if fin_mode == "free" else None
    trace: list | None = [] if (residuals or offset_free) else None
    x_next, d_next, cost, rail = control_period(
        x, delta, cmd, force, float(speed), params.tow_force(speed), p, params.mass, dt, n_substeps,
        [float(v) for v in q_diag], [float(v) for v in r_diag], fin_mode, free, trace,
    )  # fmt: skip
    xs_next = ca.vertcat(*[x_next[i] * scale[i] for i in range(dynamics.N_STATE)])
    inputs = [xs, delta, cmd, force, jump] + ([dist, target] if offset_free else [])
    names = ["xs", "delta", "cmd", "force", "jump"] + (["dist", "target"] if offset_free else [])
    inputs += [fins] if fin_mode == "free" else []
    names += ["fins"] if fin_mode == "free" else []
    if offset_free:
        trace = [
            ([xv - target[i] / scale[i] for i, xv in enumerate(xt)], d - target[dynamics.N_STATE]) for xt, d in trace
        ]
        force_dev = force - target[N_TARGET - 1]
        res = _cost_residuals(trace, force_dev, params, speed, dt, n_substeps, q_diag, r_diag)
        cost = 0.5 * ca.sumsqr(res)
    outputs = [xs_next, d_next, cost, ca.vertcat(*rail)]
    out_names = ["xs_next", "delta_next", "cost", "r1"]
    if residuals:
        if not offset_free:
            res = _cost_residuals(trace, force, params, speed, dt, n_substeps, q_diag, r_diag)
        outputs.append(res)
        out_names.append("res")
    return ca.Function(f"towfish_period_{fin_mode}", inputs, outputs, names, out_names)


def _cost_residuals(trace, force, params, speed, dt, n_substeps, q_diag, r_diag) -> ca.SX:
    """res with ½‖res‖² = the period's cost: each trapezoid point's ½ x̃ᵀQx̃ + ½ ũᵀRũ (the kernel's
    ``_stage_cost``) times its weight (½ at the ends, 1 inside) and the nondimensional sub-step."""
    scale = dynamics.state_scale(params, speed).tolist()
    u_nd = force * params.length / (params.mass * speed * speed)
    dt_nd = dt / n_substeps * speed / params.length
    res = []
    for j, (x, d) in enumerate(trace):
        w = dt_nd * (0.5 if j in (0, len(trace) - 1) else 1.0)
        res += [math.sqrt(w * float(q)) * x[i] * scale[i] for i, q in enumerate(q_diag)]
        res += [math.sqrt(w * float(r_diag[0])) * d, math.sqrt(w * float(r_diag[1])) * u_nd]
    return ca.vertcat(*res)


def jacobians(params: TowFishParams, speed: float, x: np.ndarray | None = None, u: np.ndarray | None = None):
    """A = ∂f/∂x, B = ∂f/∂u by CasADi's algorithmic differentiation of the kernel rhs."""
    f = rhs_function(params)
    xs = ca.SX.sym("x", dynamics.N_STATE)
    us = ca.SX.sym("u", dynamics.N_INPUT)
    y = f(xs, us, speed, params.tow_force(speed))
    jac = ca.Function("towfish_jacobians", [xs, us], [ca.jacobian(y, xs), ca.jacobian(y, us)])
    x0 = np.zeros(dynamics.N_STATE) if x is None else np.asarray(x, dtype=float)
    u0 = np.zeros(dynamics.N_INPUT) if u is None else np.asarray(u, dtype=float)
    a_mat, b_mat = jac(x0, u0)
    return np.array(a_mat), np.array(b_mat)
