r"""The NLP of optimal control on any :class:`~towfish_env.models.base.Model` with a symbolic form.

:class:`ModelTranscription` is the multiple-shooting NLP of ``n_steps`` control periods built from the model
interface alone — :meth:`~towfish_env.models.base.Model.casadi_disturbed_rhs` (the rhs with its known
disturbances), :meth:`~towfish_env.models.base.Model.servo_rates` (the rate-limited servos :meth:`Model.step`
applies), :meth:`~towfish_env.models.base.Model.stops` (the states the step stops outside the rhs), the cost
scaling and the default cost — so a model needs no transcription of its own (no hand-copied model). Per period
k, with node s_k = [x̃_k, δ_k] (the nondimensional state and the applied servo angles) and env action
a_k ∈ [−1, 1]ⁿ (u = a · action_scale on the actuator set's inputs, the others 0)::

    δ(t) = δ_k + clip(u_servo − δ_k, ±δ̇max t)      the servo ramp from the period start (corners rounded)
    x_{k+1} = RK4(f(·, u(t), V̄, d_k), x_k, dt, n_substeps)   u(t) at each RK4 stage, as the env's step
    cost_k = ½ (x̃_{k+1}ᵀ Q x̃_{k+1} + ũ_kᵀ R ũ_k) Δt̃          on the end state and the applied inputs

subject to s_{k+1} = F(s_k, a_k, d_k) (the defects), |a_k| ≤ 1 and each stopped state within its stop
(1 − ``stop_margin``) at every sub-step end (so the optimum stays off the stops, where the rhs is the env's).
This is the cost the env's reward sums (−Σ r), so an optimum replayed in the env reproduces its objective up
to the servo's rounded corners (:data:`~towfish_env.physics.casadi_model.SMOOTHING`). An optional terminal
cost ½ s_Nᵀ S s_N and a first period of its own length turn it into an MPC stage; with ``terminal_target`` the
terminal cost is about a target node given with the initial node, ½ (s_N − s_t)ᵀ S (s_N − s_t) − λᵀ(s_N − s_t), the
local cost-to-go about a steady state (:class:`SteadyStateSolver`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import casadi as ca
import numpy as np

from towfish_env.control.transcription import DEFAULT_IPOPT, HESSIANS, Solution, solve_nlp
from towfish_env.models import Model
from towfish_env.physics.casadi_model import SMOOTHING

__all__ = ["ModelProblem", "ModelTranscription", "SteadyState", "SteadyStateSolver", "period_function"]


@dataclasses.dataclass(frozen=True)
class ModelProblem:
    """Everything that shapes the NLP of :class:`ModelTranscription` (the initial node and the disturbances are
    its parameters)."""

    model: Model
    params: Any
    limits: Any
    speed: float
    n_steps: int
    actuators: str
    dt: float = 0.1
    n_substeps: int = 5
    first_dt: float | None = None
    """Period (s) of the first step if it differs from ``dt`` (an MPC whose later steps are longer)."""
    first_substeps: int | None = None
    terminal: tuple[float, ...] | None = None
    """Row-major weight S of a terminal cost ½ sᵀ S s on the last node (n_node × n_node), or None."""
    terminal_target: bool = False
    """The terminal cost about a target node s_t with a linear term, ½ (s_N − s_t)ᵀ S (s_N − s_t) − λᵀ(s_N − s_t),
    s_t and λ (n_node each) parameters of the NLP after the disturbances (:meth:`ModelTranscription.parameters`).
    With the economic steady state of the planned disturbance and its multiplier (:class:`SteadyStateSolver`) this is
    the infinite-horizon cost-to-go from s_N less the steady cost per period, to second order (the rotated cost of
    economic MPC); with s_t = λ = 0 it is the plain ½ s_Nᵀ S s_N. Needs ``terminal``."""
    period_weights: bool = False
    """Weights w_0 … w_{N−1} of the periods' costs and w_N of the terminal cost, parameters of the NLP (last; default
    1): an MPC near an episode's end weights the periods past it by ~0 and drops the terminal cost (the MPC told the
    episode's end, a reference). Exact Hessian only."""
    stop_margin: float = 1e-3
    servo_path: bool = False
    """The relaxation: the servo angles at the RK4 stage times (every half sub-step) are decision variables within
    the angle limits, moving at most δ̇max h/2 between stages (linear constraints). Every env ramp sampled there
    satisfies them, so the relaxation's minimum is ≤ the env problem's; its servo-column actions are unused (0)."""
    path_hold: float = 0.0
    """Weight ρ of a penalty ρ · r_c · mean_m (p_m − p_end)² Δt̃/2 per period and servo (r_c its input weight, p_m the
    servo path's stage angles, p_end the angle it ends the period at, which the env is commanded): among the
    rate-limited paths ending at p_end the one that makes it 0 soonest is the env's ramp (full rate toward the
    command, then hold), so with ρ > 0 the relaxation's paths are pulled onto what the env does. Without it
    (ρ = 0, the lower bound J* needs) the input cost sees only the end angle and a relaxed path may swing the servo
    within a period at no cost and end near 0: a plan the env cannot fly (an MPC commanding that end angle gets
    little of the swing's effect). ``servo_path`` only."""
    servo_smoothing: float = SMOOTHING
    """Corner radius of the servo clip as a fraction of the largest move per sub-step (twice differentiable for
    IPOPT; replayed in the env the optimum is judged by the env's exact clip); 0: the exact clip."""

    def __post_init__(self) -> None:
        self.model.check_actuators(self.actuators)
        if not isinstance(self.n_steps, int) or not 1 <= self.n_steps <= 100_000:
            raise ValueError(f"n_steps must be an integer in [1, 100000], got {self.n_steps!r}")
        for name in ("n_substeps", "first_substeps"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, int) or not 1 <= value <= 1000):
                raise ValueError(f"{name} must be an integer in [1, 1000], got {value!r}")
        for name in ("dt", "first_dt"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
        if not 0.0 <= self.servo_smoothing <= 10.0:
            raise ValueError(f"servo_smoothing must be in [0, 10], got {self.servo_smoothing!r}")
        if not (math.isfinite(self.path_hold) and self.path_hold >= 0.0):
            raise ValueError(f"path_hold must be a finite number >= 0, got {self.path_hold!r}")
        if self.path_hold > 0.0 and not self.servo_path:
            raise ValueError("path_hold needs servo_path (it weights the relaxation's servo paths)")
        if not 0.0 <= self.stop_margin < 1.0:
            raise ValueError(f"stop_margin must be in [0, 1), got {self.stop_margin!r}")
        if self.servo_path and (
            self.first_dt not in (None, self.dt) or self.first_substeps not in (None, self.n_substeps)
        ):
            raise ValueError("servo_path needs every period alike (first_dt and first_substeps None)")
        if self.terminal_target and self.terminal is None:
            raise ValueError("terminal_target needs terminal (the weight S of the cost about the target)")
        if self.terminal is not None and len(self.terminal) != self.n_node**2:
            raise ValueError(f"terminal must hold {self.n_node**2} values ({self.n_node}²), got {len(self.terminal)}")

    @property
    def cols(self) -> tuple[int, ...]:
        """The input columns the actuator set drives."""
        return tuple(self.model.check_actuators(self.actuators))

    @property
    def servos(self) -> tuple[tuple[int, float], ...]:
        """(input column, slew rate rad/s) of the actuator set's servo inputs, in column order."""
        rates = self.model.servo_rates(self.limits)
        return tuple((c, float(rates[c])) for c in self.cols if c in rates)

    @property
    def n_act(self) -> int:
        return len(self.cols)

    @property
    def n_node(self) -> int:
        return self.model.n_state + len(self.servos)

    @property
    def n_path(self) -> int:
        """Servo path variables per period (``servo_path``): each servo's angle at the 2 n_substeps half sub-steps."""
        return len(self.servos) * 2 * self.n_substeps if self.servo_path else 0

    def servo_max(self) -> np.ndarray:
        """|δ| limits (rad) of the servo inputs, in :attr:`servos` order."""
        scale = dict(zip(self.cols, self.model.action_scale(self.limits, self.actuators), strict=True))
        return np.array([float(scale[c]) for c, _ in self.servos])

    def ramp_path(self, nodes: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """(N, n_path) servo angles of the env's ramps (exact clip) at the half sub-steps, from the nodes' applied
        angles and the actions' commands (servo-major, then time)."""
        n = self.model.n_state
        col_of = {c: j for j, c in enumerate(self.cols)}
        t = np.arange(1, 2 * self.n_substeps + 1) * 0.5 * self.dt / self.n_substeps
        paths = []
        for i, ((c, rate), top) in enumerate(zip(self.servos, self.servo_max(), strict=True)):
            delta0 = np.asarray(nodes, float)[:-1, n + i][:, None]
            cmd = np.asarray(actions, float)[:, col_of[c]][:, None] * top
            paths.append(delta0 + np.clip(cmd - delta0, -rate * t, rate * t))
        return np.concatenate(paths, axis=1) if paths else np.zeros((len(actions), 0))

    def node(self, x: np.ndarray, applied: np.ndarray) -> np.ndarray:
        """[x̃, δ] of a physical state ``x`` and the applied inputs ``applied`` (n_input, physical)."""
        tx = self.model.state_scale(self.params, self.speed)
        return np.append(np.asarray(x, float) * tx, [float(applied[c]) for c, _ in self.servos])


def period_function(problem: ModelProblem, dt: float, n_substeps: int) -> ca.Function:
    """One control period on the model: (s[n_node], a[n_act], d[n_dist]) -> (s_next, cost, stopped states at the
    sub-step ends (n_stops · n_substeps,))."""
    m, p = problem.model, problem.params
    f = m.casadi_disturbed_rhs(p)
    n, nd = m.n_state, m.disturbances.size
    servos = problem.servos
    s = ca.SX.sym("s", problem.n_node)
    a = ca.SX.sym("a", problem.n_act)
    d = ca.SX.sym("d", nd)
    n_half = 2 * n_substeps
    path = ca.SX.sym("path", len(servos) * n_half) if problem.servo_path else None
    tx = m.state_scale(p, problem.speed)
    tu = m.input_scale(p, problem.speed)
    scale = m.action_scale(problem.limits, problem.actuators)
    h = dt / n_substeps
    x = s[:n] / tx
    cmd = [ca.SX(0.0)] * m.n_input
    for j, c in enumerate(problem.cols):
        cmd[c] = a[j] * float(scale[j])

    def inputs_at(t: float) -> ca.SX:
        u = list(cmd)
        if path is not None:  # the relaxation: the stage's own path variable (t is a multiple of h/2)
            m_half = round(t / (0.5 * h))
            for i, (c, _) in enumerate(servos):
                u[c] = s[n + i] if m_half == 0 else path[i * n_half + m_half - 1]
            return ca.vertcat(*u)
        for i, (c, rate) in enumerate(servos):
            want, limit = cmd[c] - s[n + i], rate * t
            if problem.servo_smoothing > 0.0:
                eps = problem.servo_smoothing * rate * h
                move = 0.5 * (ca.sqrt((want + limit) ** 2 + eps**2) - ca.sqrt((want - limit) ** 2 + eps**2))
            else:
                move = ca.fmin(ca.fmax(want, -limit), limit)
            u[c] = s[n + i] + move
        return ca.vertcat(*u)

    stops = m.stops(problem.limits)
    stopped = []
    for j in range(n_substeps):
        t0 = j * h
        u0, um, u1 = inputs_at(t0), inputs_at(t0 + 0.5 * h), inputs_at(t0 + h)
        k1 = f(x, u0, problem.speed, d)
        k2 = f(x + 0.5 * h * k1, um, problem.speed, d)
        k3 = f(x + 0.5 * h * k2, um, problem.speed, d)
        k4 = f(x + h * k3, u1, problem.speed, d)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        stopped.extend(x[c] for c in stops)
    u_end = inputs_at(dt)
    xt, ut = x * tx, u_end * tu
    q, r = np.asarray(m.default_q, float), np.asarray(m.default_r, float)
    weight = 0.5 * dt / m.time_scale(p, problem.speed)
    residuals = ca.vertcat(np.sqrt(q * weight) * xt, np.sqrt(r * weight) * ut)  # cost = ‖residuals‖²
    if path is not None and problem.path_hold > 0.0:  # the stage angles' distance from the period's end angle
        hold = []
        for i, (c, _) in enumerate(servos):
            w_c = np.sqrt(problem.path_hold * r[c] * weight / n_half) * float(tu[c])
            hold += [w_c * (path[i * n_half + m] - path[i * n_half + n_half - 1]) for m in range(n_half - 1)]
        residuals = ca.vertcat(residuals, *hold)
    s_next = ca.vertcat(xt, *[u_end[c] for c, _ in servos])
    ins, names = [s, a, d], ["s", "a", "d"]
    outs, out_names = (
        [s_next, ca.sumsqr(residuals), ca.vertcat(*stopped), residuals],
        ["s_next", "cost", "stops", "residuals"],
    )
    if path is not None:  # the moves between consecutive stage angles (bounded by δ̇max h/2)
        moves = [path[i * n_half] - s[n + i] for i in range(len(servos))]
        moves += [path[i * n_half + m] - path[i * n_half + m - 1] for i in range(len(servos)) for m in range(1, n_half)]
        ins, names = [*ins, path], [*names, "path"]
        outs, out_names = [*outs, ca.vertcat(*moves)], [*out_names, "moves"]
    return ca.Function("model_period", ins, outs, names, out_names)


class ModelTranscription:
    """The NLP of a :class:`ModelProblem` (module docstring), built once, solved for any initial node and
    disturbance sequence."""

    def __init__(self, problem: ModelProblem, solver_options: dict | None = None, hessian: str = "exact") -> None:
        """``hessian``: ``"exact"`` (IPOPT's exact Hessian of the Lagrangian) or ``"gauss-newton"`` (the cost is a
        sum of squares of the weighted x̃, ũ: 2 J_Rᵀ J_R, positive semidefinite, without the dynamics' curvature)."""
        if hessian not in HESSIANS:
            raise ValueError(f"hessian={hessian!r} is not allowed; choose one of {HESSIANS}")
        self.problem = problem
        n, na, nn = problem.n_steps, problem.n_act, problem.n_node
        nd = problem.model.disturbances.size
        self.step = period_function(problem, problem.dt, problem.n_substeps)
        first_dt = problem.dt if problem.first_dt is None else problem.first_dt
        first_ns = problem.n_substeps if problem.first_substeps is None else problem.first_substeps
        same = first_dt == problem.dt and first_ns == problem.n_substeps
        self.step_first = self.step if same else period_function(problem, first_dt, first_ns)
        ramp = dataclasses.replace(problem, servo_path=False, path_hold=0.0)
        self.ramp_step = period_function(ramp, problem.dt, problem.n_substeps) if problem.servo_path else self.step
        """The env problem's period (the servo ramp): what :meth:`rollout` simulates."""
        self.env_period = self.ramp_step if problem.servo_path else self.step_first
        """The first period as the env flies it (its servo ramp, its own length and sub-steps)."""
        nodes = ca.MX.sym("nodes", nn, n)
        acts = ca.MX.sym("acts", na, n)
        n_target = 2 * nn if problem.terminal_target else 0
        n_weights = n + 1 if problem.period_weights else 0
        if problem.period_weights and hessian != "exact":
            raise ValueError("period_weights needs hessian='exact'")
        par = ca.MX.sym("par", nn + nd * n + n_target + n_weights)
        dist = ca.reshape(par[nn : nn + nd * n], nd, n)
        prev = ca.horzcat(par[:nn], nodes[:, : n - 1])
        paths = ca.MX.sym("paths", problem.n_path, n) if problem.servo_path else None
        moves = None
        if paths is not None:
            s_next, cost, stopped, res, moves = self.step.map(n)(prev, acts, dist, paths)
        elif same:
            s_next, cost, stopped, res = self.step.map(n)(prev, acts, dist)
        else:
            s_next, cost, stopped, res = self.step_first(prev[:, 0], acts[:, 0], dist[:, 0])
            if n > 1:
                tail = self.step.map(n - 1)(prev[:, 1:], acts[:, 1:], dist[:, 1:])
                s_next, cost, res = ca.horzcat(s_next, tail[0]), ca.horzcat(cost, tail[1]), ca.horzcat(res, tail[3])
                stopped = ca.vertcat(stopped, ca.vec(tail[2]))
        defects = ca.vec(nodes - s_next)
        stopped = ca.vec(stopped)
        weights = par[par.numel() - n_weights :] if problem.period_weights else None
        objective = ca.sum2(cost) if weights is None else ca.dot(ca.vec(cost), weights[:n])
        terminal = 0
        if problem.terminal is not None:
            s_mat = ca.DM(np.asarray(problem.terminal, float).reshape(nn, nn))
            if problem.terminal_target:  # about the target s_t, with the steady state's multiplier λ
                target, lam = par[nn + nd * n : nn + nd * n + nn], par[nn + nd * n + nn : nn + nd * n + 2 * nn]
                dev = nodes[:, n - 1] - target
                terminal = 0.5 * ca.bilin(s_mat, dev, dev) - ca.dot(lam, dev)
            else:
                terminal = 0.5 * ca.bilin(s_mat, nodes[:, n - 1], nodes[:, n - 1])
            objective = objective + (terminal if weights is None else weights[n] * terminal)
        self.w = ca.vertcat(ca.vec(nodes), ca.vec(acts), *([ca.vec(paths)] if paths is not None else []))
        self.g = ca.vertcat(defects, stopped, *([ca.vec(moves)] if moves is not None else []))
        self.par = par
        self.objective = objective
        self.n_nodes_w = nn * n
        self._cost_fn = ca.Function("model_step_costs", [self.w, par], [cost])
        self._g_fn = ca.Function("model_g", [self.w, par], [self.g])
        n_stops = stopped.numel()
        self.group_slices = {
            "dynamics": slice(0, defects.numel()),
            "stops": slice(defects.numel(), defects.numel() + n_stops),
            "servo_rate": slice(defects.numel() + n_stops, self.g.numel()),
        }
        bounds = [b * (1.0 - problem.stop_margin) for b in problem.model.stops(problem.limits).values()]
        per_step = np.tile(bounds, first_ns)
        later = np.tile(bounds, problem.n_substeps * (n - 1))
        stop_hi = np.concatenate([per_step, later]) if bounds else np.zeros(0)
        n_sv, half = len(problem.servos), 2 * problem.n_substeps
        rate_hi = np.zeros(0)
        path_hi = np.zeros(0)
        if paths is not None:
            step_max = np.array([rate for _, rate in problem.servos]) * 0.5 * problem.dt / problem.n_substeps
            rate_hi = np.tile(np.concatenate([step_max, np.repeat(step_max, half - 1)]), n)
            path_hi = np.tile(np.repeat(problem.servo_max(), half), n)
        self.lbg = np.concatenate([np.zeros(defects.numel()), -stop_hi, -rate_hi])
        self.ubg = np.concatenate([np.zeros(defects.numel()), stop_hi, rate_hi])
        act_hi = np.ones((n, na))
        if paths is not None:  # the servo columns' commands are not used by the relaxation: fixed at 0
            act_hi[:, [problem.cols.index(c) for c, _ in problem.servos]] = 0.0
        self.ubw = np.concatenate([np.full(nn * n, np.inf), act_hi.reshape(-1), path_hi])
        self.lbw = -self.ubw
        self.n_acts_w = na * n
        del n_sv
        opts = dict(DEFAULT_IPOPT)
        opts.update(solver_options or {})
        if hessian == "gauss-newton":  # 2 J_Rᵀ J_R (+ the terminal's Hessian): PSD, no constraint curvature
            jac = ca.jacobian(ca.vec(res), self.w)
            hess = 2.0 * ca.mtimes(jac.T, jac)
            if not isinstance(terminal, int):
                hess = hess + ca.hessian(terminal, self.w)[0]
            lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.g.numel())
            opts["hess_lag"] = ca.Function(
                "model_hess_gn", [self.w, par, lam_f, lam_g], [ca.triu(lam_f * hess)],
                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"],
            )  # fmt: skip
        nlp = {"x": self.w, "p": par, "f": objective, "g": self.g}
        self.solver = ca.nlpsol("model_ocp", "ipopt", nlp, opts)

    def pack(self, nodes: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Decision vector from nodes (N+1, n_node) (row 0 is ignored) and actions (N, n_act); with ``servo_path``
        the paths are the env ramps of the actions' servo commands (whose columns the vector then holds at 0)."""
        problem = self.problem
        acts = np.asarray(actions, float)
        parts = [np.asarray(nodes, float)[1:].reshape(-1)]
        if problem.servo_path:
            paths = problem.ramp_path(nodes, acts)
            acts = acts.copy()
            acts[:, [problem.cols.index(c) for c, _ in problem.servos]] = 0.0
            return np.concatenate([*parts, acts.reshape(-1), paths.T.reshape(-1, order="F")])
        return np.concatenate([*parts, acts.reshape(-1)])

    def unpack(self, w: np.ndarray, node0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nodes (N+1, n_node) and env actions (N, n_act); with ``servo_path`` the servo commands are the angles the
        paths end each period at (over their limits: the env's ramp reaches them, the rate constraints hold)."""
        problem = self.problem
        n, nn = problem.n_steps, problem.n_node
        nodes = np.vstack([node0, w[: self.n_nodes_w].reshape(n, nn)])
        acts = w[self.n_nodes_w : self.n_nodes_w + self.n_acts_w].reshape(n, problem.n_act).copy()
        for i, ((c, _), top) in enumerate(zip(problem.servos, problem.servo_max(), strict=True)):
            if problem.servo_path:
                acts[:, problem.cols.index(c)] = np.clip(nodes[1:, problem.model.n_state + i] / top, -1.0, 1.0)
        return nodes, acts

    def parameters(
        self,
        node0: np.ndarray,
        dist: np.ndarray | None = None,
        target: tuple[np.ndarray, np.ndarray] | None = None,
        weights: np.ndarray | None = None,
    ) -> np.ndarray:
        """The NLP's parameters: the initial node, the disturbances (N, n_dist) (default 0) and, with
        ``terminal_target``, the target node s_t and multiplier λ of the terminal cost (default 0, 0)."""
        n, nd, nn = self.problem.n_steps, self.problem.model.disturbances.size, self.problem.n_node
        dist = np.zeros((n, nd)) if dist is None else np.asarray(dist, float).reshape(n, nd)
        parts = [np.asarray(node0, float), dist.reshape(-1)]
        if self.problem.terminal_target:
            s_t, lam = (np.zeros(nn), np.zeros(nn)) if target is None else target
            parts += [np.asarray(s_t, float).reshape(nn), np.asarray(lam, float).reshape(nn)]
        elif target is not None:
            raise ValueError("target needs a problem with terminal_target")
        if self.problem.period_weights:
            w = np.ones(n + 1) if weights is None else np.asarray(weights, float).reshape(n + 1)
            parts.append(w)
        elif weights is not None:
            raise ValueError("weights needs a problem with period_weights")
        return np.concatenate(parts)

    def violations(self, w: np.ndarray, par: np.ndarray) -> dict[str, float]:
        gval = np.array(self._g_fn(w, par)).ravel()
        excess = np.maximum(self.lbg - gval, 0.0) + np.maximum(gval - self.ubg, 0.0)
        return {name: float(np.max(excess[sl], initial=0.0)) for name, sl in self.group_slices.items()}

    def rollout(self, node0: np.ndarray, actions: np.ndarray, dist: np.ndarray | None = None) -> np.ndarray:
        """Nodes (N+1, n_node) of ``actions`` (N, n_act) simulated on the NLP's own periods (a feasible guess)."""
        par = self.parameters(node0, dist)
        nd = self.problem.model.disturbances.size
        nodes = [np.asarray(node0, float)]
        for k, a in enumerate(np.asarray(actions, float)):
            step = self.step_first if k == 0 and not self.problem.servo_path else self.ramp_step
            out = step(nodes[-1], a, par[self.problem.n_node + nd * k : self.problem.n_node + nd * (k + 1)])
            nodes.append(np.array(out[0]).ravel())
        return np.array(nodes)

    def solve(
        self,
        node0: np.ndarray,
        w0: np.ndarray,
        dist: np.ndarray | None = None,
        lam_w0: np.ndarray | None = None,
        lam_g0: np.ndarray | None = None,
        target: tuple[np.ndarray, np.ndarray] | None = None,
        weights: np.ndarray | None = None,
    ) -> Solution:
        """Solve from node ``node0`` = [x̃0, δ0] and guess ``w0``; ``dist`` (N, n_dist) the known disturbances;
        ``target`` (s_t, λ) of a ``terminal_target`` problem; ``weights`` (N + 1,) of a ``period_weights`` one."""
        par = self.parameters(node0, dist, target, weights)
        fields = solve_nlp(self, par, w0, lam_w0, lam_g0)
        nodes, acts = self.unpack(fields["w"], node0)
        return Solution(nodes=nodes, actions=acts, fins=None, **fields)


@dataclasses.dataclass
class SteadyState:
    """The economic steady state of a period map under a constant disturbance (:class:`SteadyStateSolver`)."""

    node: np.ndarray
    """s_s = [x̃_s, δ_s] (n_node,): F(s_s, a_s, d) = s_s."""
    action: np.ndarray
    """a_s (n_act,), env actions (the servo columns the commands that hold δ_s)."""
    multiplier: np.ndarray
    """λ (n_node,) of s − F(s, a, d) = 0 at the minimum (CasADi's sign: the Lagrangian ℓ + λᵀ(s − F))."""
    cost: float
    """ℓ(s_s, a_s): the cost per period of holding it."""
    success: bool


class SteadyStateSolver:
    """The steady state cheapest on the stage cost under a constant disturbance d: min over (s, a) of ℓ(s, a) (the
    ``period``'s cost) s.t. s = F(s, a, d) (its s_next: the servo ramp, whose node holds the applied angles, so δ_s
    is the servo command), |a| ≤ 1 and the stops within (1 − stop_margin) — the optimal steady-state target of Rao &
    Rawlings (J. Process Control 9, 1999). Its multiplier λ makes the rotated stage cost
    ℓ(s, a) − ℓ_s + λᵀ(s − F(s, a, d)) stationary at (s_s, a_s), and Σ_k ℓ = Σ_k (rotated) + N ℓ_s + λᵀ(s_0 − s_N):
    so the cost-to-go from s_N is, to second order, N ℓ_s − λᵀ(s_N − s_s) + ½ (s_N − s_s)ᵀ P (s_N − s_s) (P the
    rotated problem's Riccati matrix; the trim's to first order in d), the terminal cost of a ``terminal_target``
    problem. ``period``: a :func:`period_function` of the env's ramp (no ``servo_path``)."""

    def __init__(self, period: ca.Function, problem: ModelProblem, solver_options: dict | None = None) -> None:
        nn, na, nd = problem.n_node, problem.n_act, problem.model.disturbances.size
        s, a, d = ca.SX.sym("s", nn), ca.SX.sym("a", na), ca.SX.sym("d", nd)
        s_next, cost, stopped = period(s, a, d)[:3]
        opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-12, "ipopt.max_iter": 200}
        opts.update(solver_options or {})
        nlp = {"x": ca.vertcat(s, a), "p": d, "f": cost, "g": ca.vertcat(s - s_next, stopped)}
        self.solver = ca.nlpsol("steady_state", "ipopt", nlp, opts)
        self.n_node, self.n_act, self.n_dist = nn, na, nd
        bounds = [b * (1.0 - problem.stop_margin) for b in problem.model.stops(problem.limits).values()]
        stop_hi = np.tile(bounds, stopped.numel() // len(bounds)) if bounds else np.zeros(0)
        self._lbg, self._ubg = np.concatenate([np.zeros(nn), -stop_hi]), np.concatenate([np.zeros(nn), stop_hi])
        self._ubx = np.concatenate([np.full(nn, np.inf), np.ones(na)])

    def __call__(self, dist: np.ndarray, guess: SteadyState | None = None) -> SteadyState:
        """The steady state under ``dist`` (n_dist,), from ``guess`` (a previous one; default the trim)."""
        d = np.asarray(dist, float).reshape(self.n_dist)
        nn = self.n_node
        kwargs = dict(p=d, lbx=-self._ubx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg, x0=np.zeros(nn + self.n_act))
        if guess is not None:
            kwargs["x0"] = np.concatenate([guess.node, guess.action])
            kwargs["lam_g0"] = np.concatenate([guess.multiplier, np.zeros(len(self._lbg) - nn)])
        res = self.solver(**kwargs)
        z, lam = np.array(res["x"]).ravel(), np.array(res["lam_g"]).ravel()
        ok = bool(self.solver.stats().get("success", False))
        return SteadyState(z[:nn], z[nn:], lam[:nn], float(res["f"]), ok)
