r"""Optimal control on any :class:`~towfish_env.models.base.Model` with a symbolic form: the NLP and a nonlinear MPC.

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
cost ½ s_Nᵀ S s_N and a first period of its own length turn it into an MPC stage.

:class:`ModelMPCPolicy` solves it every control period from the decoded observation over a receding horizon:
the env's period first (its own sub-steps), then longer model steps (:class:`~towfish_env.control.mpc.MPCConfig`'s
rule, the same nondimensional horizon at every speed), terminal cost from the LQR's Riccati matrix (the
unconstrained cost-to-go of the same cost), warm-started from its previous plan; IPOPT.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import casadi as ca
import numpy as np

from towfish_env.control.lqr_design import lqr_design
from towfish_env.control.transcription import DEFAULT_IPOPT, HESSIANS, Solution
from towfish_env.models import Model
from towfish_env.physics.casadi_model import SMOOTHING

__all__ = ["ModelMPCPolicy", "ModelProblem", "ModelTranscription", "period_function"]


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
    stop_margin: float = 1e-3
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
        if not 0.0 <= self.stop_margin < 1.0:
            raise ValueError(f"stop_margin must be in [0, 1), got {self.stop_margin!r}")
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
    s_next = ca.vertcat(xt, *[u_end[c] for c, _ in servos])
    return ca.Function(
        "model_period", [s, a, d], [s_next, ca.sumsqr(residuals), ca.vertcat(*stopped), residuals],
        ["s", "a", "d"], ["s_next", "cost", "stops", "residuals"],
    )  # fmt: skip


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
        nodes = ca.MX.sym("nodes", nn, n)
        acts = ca.MX.sym("acts", na, n)
        par = ca.MX.sym("par", nn + nd * n)
        dist = ca.reshape(par[nn:], nd, n)
        prev = ca.horzcat(par[:nn], nodes[:, : n - 1])
        if same:
            s_next, cost, stopped, res = self.step.map(n)(prev, acts, dist)
        else:
            s_next, cost, stopped, res = self.step_first(prev[:, 0], acts[:, 0], dist[:, 0])
            if n > 1:
                tail = self.step.map(n - 1)(prev[:, 1:], acts[:, 1:], dist[:, 1:])
                s_next, cost, res = ca.horzcat(s_next, tail[0]), ca.horzcat(cost, tail[1]), ca.horzcat(res, tail[3])
                stopped = ca.vertcat(stopped, ca.vec(tail[2]))
        defects = ca.vec(nodes - s_next)
        stopped = ca.vec(stopped)
        objective = ca.sum2(cost)
        terminal = 0
        if problem.terminal is not None:
            s_mat = ca.DM(np.asarray(problem.terminal, float).reshape(nn, nn))
            terminal = 0.5 * ca.bilin(s_mat, nodes[:, n - 1], nodes[:, n - 1])
            objective = objective + terminal
        self.w = ca.vertcat(ca.vec(nodes), ca.vec(acts))
        self.g = ca.vertcat(defects, stopped)
        self.par = par
        self.objective = objective
        self.n_nodes_w = nn * n
        self._cost_fn = ca.Function("model_step_costs", [self.w, par], [cost])
        self._g_fn = ca.Function("model_g", [self.w, par], [self.g])
        self.group_slices = {"dynamics": slice(0, defects.numel()), "stops": slice(defects.numel(), self.g.numel())}
        bounds = [b * (1.0 - problem.stop_margin) for b in problem.model.stops(problem.limits).values()]
        per_step = np.tile(bounds, first_ns)
        later = np.tile(bounds, problem.n_substeps * (n - 1))
        stop_hi = np.concatenate([per_step, later]) if bounds else np.zeros(0)
        self.lbg = np.concatenate([np.zeros(defects.numel()), -stop_hi])
        self.ubg = np.concatenate([np.zeros(defects.numel()), stop_hi])
        self.lbw = np.concatenate([np.full(nn * n, -np.inf), -np.ones(na * n)])
        self.ubw = -self.lbw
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
        """Decision vector from nodes (N+1, n_node) (row 0 is ignored) and actions (N, n_act)."""
        return np.concatenate([np.asarray(nodes, float)[1:].reshape(-1), np.asarray(actions, float).reshape(-1)])

    def unpack(self, w: np.ndarray, node0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n, nn = self.problem.n_steps, self.problem.n_node
        nodes = np.vstack([node0, w[: self.n_nodes_w].reshape(n, nn)])
        return nodes, w[self.n_nodes_w :].reshape(n, self.problem.n_act)

    def parameters(self, node0: np.ndarray, dist: np.ndarray | None = None) -> np.ndarray:
        n, nd = self.problem.n_steps, self.problem.model.disturbances.size
        dist = np.zeros((n, nd)) if dist is None else np.asarray(dist, float).reshape(n, nd)
        return np.concatenate([np.asarray(node0, float), dist.reshape(-1)])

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
            step = self.step_first if k == 0 else self.step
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
    ) -> Solution:
        """Solve from node ``node0`` = [x̃0, δ0] and guess ``w0``; ``dist`` (N, n_dist) the known disturbances."""
        par = self.parameters(node0, dist)
        kwargs = dict(x0=w0, p=par, lbx=self.lbw, ubx=self.ubw, lbg=self.lbg, ubg=self.ubg)
        if lam_w0 is not None:
            kwargs["lam_x0"] = lam_w0
        if lam_g0 is not None:
            kwargs["lam_g0"] = lam_g0
        t0 = time.perf_counter()
        res = self.solver(**kwargs)
        elapsed = time.perf_counter() - t0
        stats = self.solver.stats()
        w = np.array(res["x"]).ravel()
        nodes, acts = self.unpack(w, node0)
        return Solution(
            objective=float(res["f"]),
            nodes=nodes,
            actions=acts,
            fins=None,
            step_costs=np.array(self._cost_fn(w, par)).ravel(),
            success=bool(stats.get("success", False)),
            status=str(stats.get("return_status", "?")),
            iterations=int(stats.get("iter_count", -1)),
            solve_time=elapsed,
            violation=self.violations(w, par),
            w=w,
            lam_w=np.array(res["lam_x"]).ravel(),
            lam_g=np.array(res["lam_g"]).ravel(),
        )


class ModelMPCPolicy:
    """Nonlinear MPC on ``model``'s observations (module docstring): ``predict(obs) -> (action, None)``.

    ``config``: horizon, step lengths, sub-steps and IPOPT settings (:class:`~towfish_env.control.mpc.MPCConfig`,
    the longitudinal MPC's rules: the env's period first, then steps of ``step_time_units`` l/V̄ within the
    sub-step budget). Without it, ``horizon`` steps of ``dt`` with ``n_substeps`` RK4 sub-steps each. The terminal
    cost is the sampled-data LQR's Riccati matrix on x̃ (:func:`~towfish_env.control.lqr_design.lqr_design`)."""

    def __init__(
        self,
        model: Model,
        actuators: str | None = None,
        params: Any = None,
        limits: Any = None,
        horizon: int = 20,
        dt: float = 0.1,
        n_substeps: int = 2,
        config: Any = None,
    ) -> None:
        from towfish_env.control.mpc import MPCConfig

        if not isinstance(horizon, int) or not 1 <= horizon <= 500:
            raise ValueError(f"horizon must be an integer in [1, 500], got {horizon!r}")
        if config is None:
            config = MPCConfig(
                horizon=horizon, substep_budget=None, dt=float(dt), n_substeps=int(n_substeps),
                model_substeps=int(n_substeps), step_time_units=0.0, rail_margin=1e-3, tol=1e-8, max_iter=3000,
                max_cpu_time=1e6,
            )  # fmt: skip
        self.config = config
        self.model = model
        self.actuators = next(iter(model.actuator_sets)) if actuators is None else actuators
        self.cols = list(model.check_actuators(self.actuators))
        self.params = model.default_params() if params is None else params
        self.limits = model.default_limits() if limits is None else limits
        self.n_act = len(self.cols)
        self.name = f"model_mpc:{model.name}:{self.actuators}"
        self._scale = model.action_scale(self.limits, self.actuators)
        self._problems: dict[float, tuple[ModelTranscription, np.ndarray]] = {}
        self._plans: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        self.solve_cpu: list[float] = []
        self.iterations: list[int] = []
        self.failures = 0

    def problem(self, speed: float) -> ModelProblem:
        """The horizon problem at ``speed`` (m/s)."""
        import types

        cfg, m = self.config, self.model
        scale = types.SimpleNamespace(length=float(m.time_scale(self.params, speed)) * speed)  # l of t_s = l/V̄
        design = lqr_design(self.params, speed, self.actuators, dt=cfg.dt, model=m)
        n_node = m.n_state + len(ModelProblem(m, self.params, self.limits, speed, 1, self.actuators).servos)
        s_mat = np.zeros((n_node, n_node))
        s_mat[: m.n_state, : m.n_state] = design.riccati
        return ModelProblem(
            m, self.params, self.limits, speed, cfg.horizon_at(scale, speed), self.actuators,
            dt=cfg.model_period(scale, speed), n_substeps=cfg.later_substeps(scale, speed), first_dt=cfg.dt,
            first_substeps=cfg.n_substeps, terminal=tuple(s_mat.ravel().tolist()) if cfg.terminal_cost else None,
            stop_margin=cfg.rail_margin,
        )  # fmt: skip

    def _transcription(self, speed: float) -> tuple[ModelTranscription, np.ndarray]:
        if speed not in self._problems:
            problem = self.problem(speed)
            design = lqr_design(self.params, speed, self.actuators, dt=self.config.dt, model=self.model)
            self._problems[speed] = (ModelTranscription(problem, self.config.solver_options()), design.gain)
        return self._problems[speed]

    def _cold_guess(self, tr: ModelTranscription, gain: np.ndarray, node0: np.ndarray) -> np.ndarray:
        """The clipped LQR simulated on the NLP's own periods."""
        problem, m = tr.problem, self.model
        tx = m.state_scale(self.params, problem.speed)
        nodes, acts = [np.asarray(node0, float)], []
        for k in range(problem.n_steps):
            a = np.clip(-(gain @ (nodes[-1][: m.n_state] / tx)) / self._scale, -1.0, 1.0)
            acts.append(a)
            nodes.append(tr.rollout(nodes[-1], a[None])[-1] if k == 0 else self._later(tr, nodes[-1], a))
        return tr.pack(np.array(nodes), np.array(acts))

    @staticmethod
    def _later(tr: ModelTranscription, node: np.ndarray, a: np.ndarray) -> np.ndarray:
        return np.array(tr.step(node, a, np.zeros(tr.problem.model.disturbances.size))[0]).ravel()

    def act(self, x: np.ndarray, speed: float, applied: np.ndarray | None = None) -> np.ndarray:
        """Env action (n_act,) from the physical state ``x`` (and applied inputs) at ``speed``."""
        speed = round(float(speed), 4)
        tr, gain = self._transcription(speed)
        applied = np.zeros(self.model.n_input) if applied is None else np.nan_to_num(np.asarray(applied, float))
        node0 = tr.problem.node(x, applied)
        plan = self._plans.get(speed)
        lam_w = lam_g = None
        if plan is not None and np.max(np.abs(plan[0][1] - node0)) < self.config.warm_match:
            nodes, acts, lam_w, lam_g = plan
            if tr.problem.dt == self.config.dt:  # the plan's later steps are env steps: shift it by one
                nodes, acts = np.vstack([nodes[1:], nodes[-1:]]), np.vstack([acts[1:], acts[-1:]])
            w0 = tr.pack(nodes, acts)
        else:
            w0 = self._cold_guess(tr, gain, node0)
        c0 = time.thread_time()
        sol = tr.solve(node0, w0, None, lam_w, lam_g)
        self.solve_cpu.append(time.thread_time() - c0)
        self.iterations.append(sol.iterations)
        if not (np.all(np.isfinite(sol.actions)) and (sol.success or max(sol.violation.values()) < 1e-6)):
            self.failures += 1
            self._plans.pop(speed, None)
            return np.clip(w0[tr.n_nodes_w : tr.n_nodes_w + self.n_act], -1.0, 1.0)
        self._plans[speed] = (sol.nodes, sol.actions, sol.lam_w, sol.lam_g)
        return np.clip(sol.actions[0], -1.0, 1.0)

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        """SB3-style: (action float32, None) for one observation or a batch."""
        obs, single = self.model.observation_batch(observation)
        x, speed, applied = self.model.decode_obs(self.params, self.limits, obs)
        if episode_start is not None and np.any(episode_start):
            self._plans.clear()
        rows = zip(x, speed, applied, strict=True)
        actions = np.stack([self.act(xi, vi, ai) for xi, vi, ai in rows]).astype(np.float32)
        return (actions[0] if single else actions), None

    def reset_episodes(self) -> None:
        """Forget the warm starts (the episode loop calls this before a batch of episodes)."""
        self._plans.clear()
