r"""Multiple-shooting NLP of N TowFish-v0 control periods, solved with IPOPT (via CasADi).

Shooting nodes are the env steps. Decision variables per step k: the env action a_k ∈ [−1, 1]ⁿ
(fin command a·fin_max and/or moving-mass force a·force_max, exactly what the env applies) and
the node s_{k+1} = [x̃ (7, the observation's nondimensional state), applied fin angle δ] after
the step; the defect s_{k+1} − F(s_k, a_k, ΔΩ2_k) = 0 closes it. F is
:func:`towfish_env.physics.casadi_model.step_function`: the env's own control period (fin update and RK4
per sub-step, trapezoidal cost), so the objective Σ cost_k is −Σ rewards of the env.

Fin models (``fin_mode``):

* ``"exact"``: the env's servo, δ_j = δ_{j−1} + clip(c − δ_{j−1}, ±δ̇max h), non-smooth at the
  kinks but exact: an optimum of this problem is an env trajectory (replay reproduces it).
* ``"free"``: the applied fin angle of every sub-step is a decision variable, with
  |δ_j − δ_{j−1}| ≤ δ̇max h and |δ_j| ≤ δmax. Every fin path the env can produce satisfies these,
  so this is a *relaxation*: its global minimum is ≤ the env problem's global minimum.

Path constraints: |r1| ≤ rail_max (1 − ``rail_margin``) at every sub-step end (where the env
tests the stops, so the optimum stays off them), the env's envelope |x̃_i| ≤ bound_i at the nodes.
An optional terminal cost ½ s_Nᵀ S s_N turns the problem into an MPC stage.

Offset-free (``offset_free=True``, the offset-free MPC of :mod:`towfish_env.control.mpc`): two more
parameters d = (M_d N·m, Z_d N), a constant pitching moment and net weight on the model
(:func:`towfish_env.physics.casadi_model.step_function`), and a steady-state target
s_s = [x̃_s, δ_s], a_s among the decision variables with s_s = F(s_s, a_s, d) (the env period's
fixed point: ẋ = 0 at the commanded fin angle) and the regulated outputs (θ̃, and b̃3 with both
actuators, :data:`TARGET_OUTPUTS`) weighted ½ ``target_weight`` ỹ_s². Stage and terminal costs
are on s − s_s and u − u_s: the target calculation of Pannocchia & Rawlings (AIChE J. 49, 2003)
solved in the same NLP as the regulation, so the target is the model's own steady state with
the estimated disturbance, and where no steady state holds ỹ_s = 0 the nearest one is taken.

Hessian (``hessian``): ``"exact"``, IPOPT's exact Hessian of the Lagrangian, or
``"gauss-newton"``: the cost is ½‖R(w)‖² (the trapezoid points' weighted x̃, δ, ũ), so
J_Rᵀ J_R (+ S) approximates it without the residuals' and the defects' curvature; it costs one
Jacobian sweep instead of second derivatives, is positive semidefinite, and leaves the
problem's optimum unchanged (only the path to it).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import casadi as ca
import numpy as np

from towfish_env.physics import casadi_model, dynamics
from towfish_env.physics.parameters import PAPER_Q, PAPER_R, ActuatorLimits, TowFishParams

N_NODE = dynamics.N_STATE + 1  # x̃ and the applied fin angle
ENVELOPE = (5.0, math.radians(60.0), 50.0, 50.0, 50.0, 0.5, 50.0)
"""TowFish-v0's default safe envelope on x̃ (depth 10 m / l, 60° pitch, rates ±50, r1/l ±0.5)."""
CONSTRAINT_GROUPS = ("dynamics", "rail", "fin_rate", "envelope", "target")
TARGET_OUTPUTS = {"fins": (1,), "mass": (1,), "both": (1, 0)}
"""Regulated outputs of the offset-free target per actuator set: pitch (and depth with both), as
the LQI's integrators (one input holds one output)."""
N_DIST = 2
TARGET_COSTS = ("outputs", "economic")
"""Disturbance parameters of an offset-free problem: pitching moment (N·m), net weight (N)."""
HESSIANS = ("exact", "gauss-newton")


@dataclasses.dataclass(frozen=True)
class ProblemSpec:
    """Everything that shapes the NLP (the initial node and the kicks are its parameters)."""

    params: TowFishParams
    limits: ActuatorLimits
    speed: float
    n_steps: int
    actuators: str = "both"
    dt: float = 0.1
    n_substeps: int = 5
    q_diag: tuple[float, ...] = PAPER_Q
    r_diag: tuple[float, ...] = PAPER_R
    envelope: tuple[float, ...] = ENVELOPE
    fin_mode: str = "exact"
    rail_margin: float = 1e-3
    terminal: tuple[float, ...] | None = None
    """Row-major 8×8 weight S of a terminal cost ½ sᵀ S s on the last node, or None."""
    first_dt: float | None = None
    """Period (s) of the first step if it differs from ``dt`` (an MPC whose later model steps are
    longer than the env's period; the first one is the env's own)."""
    first_substeps: int | None = None
    """RK4 sub-steps of the first step if they differ from ``n_substeps`` (an MPC whose later,
    coarser model steps use fewer; the first one stays the env's own)."""
    offset_free: bool = False
    """Disturbance parameters and the steady-state target in the NLP (see the module doc)."""
    target_weight: float = 1e4
    target_cost: str = "outputs"
    """What the target minimizes (× ``target_weight``): ``"outputs"``, ½ ỹ_sᵀ ỹ_s (the regulated
    outputs at 0 where a steady state holds them: offset-free); ``"economic"``, the stage cost (3)
    at the steady state, ½ x̃_sᵀQx̃_s + ½ ũ_sᵀRũ_s (the optimal steady-state target of Rao &
    Rawlings, J. Process Control 9, 1999: the steady state the clairvoyant optimum tends to,
    trading pitch and depth error against the steady trim force)."""
    """Weight of ½ ỹ_sᵀ ỹ_s on the target's regulated outputs (nondimensional, the paper's Q is 1000)."""

    def __post_init__(self) -> None:
        if self.actuators not in ("fins", "mass", "both"):
            raise ValueError(f"actuators={self.actuators!r} is not allowed; choose one of ('fins', 'mass', 'both')")
        if int(self.n_steps) < 1:
            raise ValueError(f"n_steps={self.n_steps!r} must be >= 1")
        if self.fin_mode not in casadi_model.FIN_MODES:
            raise ValueError(f"fin_mode={self.fin_mode!r} is not allowed; choose one of {casadi_model.FIN_MODES}")
        for name in ("fin_max_deg", "force_max"):
            if getattr(self.limits, name) is None:
                raise ValueError(f"limits.{name} must be finite: it scales the env action in [-1, 1]")
        if self.first_substeps is not None and int(self.first_substeps) < 1:
            raise ValueError(f"first_substeps={self.first_substeps!r} must be >= 1 (or None)")
        if self.offset_free and self.fin_mode == "free":
            raise ValueError("offset_free is only supported for the env-problem fin modes ('exact', 'smooth')")
        if self.target_cost not in TARGET_COSTS:
            raise ValueError(f"target_cost={self.target_cost!r} is not allowed; choose one of {TARGET_COSTS}")
        if not self.target_weight > 0.0:
            raise ValueError(f"target_weight={self.target_weight!r} must be > 0")
        if self.terminal is not None and len(self.terminal) != N_NODE * N_NODE:
            raise ValueError(f"terminal must hold {N_NODE * N_NODE} values (8×8), got {len(self.terminal)}")

    @property
    def uses_fins(self) -> bool:
        return self.actuators in ("fins", "both")

    @property
    def uses_mass(self) -> bool:
        return self.actuators in ("mass", "both")

    @property
    def n_act(self) -> int:
        return 2 if self.actuators == "both" else 1

    @property
    def fin_max(self) -> float:
        return math.radians(self.limits.fin_max_deg)

    @property
    def fin_step(self) -> float:
        """Largest fin move per sub-step (rad)."""
        rate = self.limits.fin_rate_deg_s
        return math.inf if rate is None else math.radians(rate) * self.dt / self.n_substeps


@dataclasses.dataclass
class Solution:
    """An NLP solution: nodes (N+1, 8), env actions (N, n_act), sub-step fins (free mode), costs."""

    objective: float
    nodes: np.ndarray
    actions: np.ndarray
    fins: np.ndarray | None
    step_costs: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time: float
    violation: dict[str, float]
    w: np.ndarray
    lam_w: np.ndarray
    lam_g: np.ndarray
    target: np.ndarray | None = None
    """Offset-free problems: the steady state [x̃_s, δ_s, a_s] the plan regulates to."""


def solve_nlp(
    tr: Any, par: np.ndarray, w0: np.ndarray, lam_w0: np.ndarray | None = None, lam_g0: np.ndarray | None = None
) -> dict[str, Any]:
    """One IPOPT solve of a transcription ``tr`` (its ``solver``, bounds ``lbw``/``ubw``/``lbg``/``ubg``, per-step
    ``_cost_fn`` and ``violations``) from the guess ``w0`` (multipliers ``lam_w0``, ``lam_g0`` if given) with the
    parameters ``par``: the :class:`Solution` fields every transcription shares, the decision vector ``w`` among
    them; nodes, actions and what else a transcription's layout holds are its own ``unpack``'s."""
    kwargs = dict(x0=w0, p=par, lbx=tr.lbw, ubx=tr.ubw, lbg=tr.lbg, ubg=tr.ubg)
    if lam_w0 is not None:
        kwargs["lam_x0"] = lam_w0
    if lam_g0 is not None:
        kwargs["lam_g0"] = lam_g0
    t0 = time.perf_counter()
    res = tr.solver(**kwargs)
    elapsed = time.perf_counter() - t0
    stats = tr.solver.stats()
    w = np.array(res["x"]).ravel()
    return dict(
        objective=float(res["f"]),
        step_costs=np.array(tr._cost_fn(w, par)).ravel(),
        success=bool(stats.get("success", False)),
        status=str(stats.get("return_status", "?")),
        iterations=int(stats.get("iter_count", -1)),
        solve_time=elapsed,
        violation=tr.violations(w, par),
        w=w,
        lam_w=np.array(res["lam_x"]).ravel(),
        lam_g=np.array(res["lam_g"]).ravel(),
    )


DEFAULT_IPOPT = {
    "ipopt.print_level": 0,
    "print_time": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-9,
    "ipopt.acceptable_tol": 1e-7,
    "ipopt.max_iter": 1000,
    "expand": False,  # SX expansion of N mapped periods costs minutes to build; the map is fast enough
}


class Transcription:
    """The NLP of :class:`ProblemSpec`, built once, solved for any initial node and kick sequence."""

    def __init__(
        self, spec: ProblemSpec, solver_options: dict | None = None, hessian: str = "exact", nlpsol: bool = True
    ) -> None:
        """``nlpsol=False`` builds the problem's expressions (``w``, ``par``, ``objective``, ``g``,
        ``residuals``, ``terminal``, bounds) without the IPOPT solver, for another method on the
        same NLP (:mod:`towfish_env.control.mpc_rti`)."""
        if hessian not in HESSIANS:
            raise ValueError(f"hessian={hessian!r} is not allowed; choose one of {HESSIANS}")
        self.spec = spec
        self.hessian = hessian
        n, na = int(spec.n_steps), spec.n_act
        ns = spec.n_substeps
        free = spec.fin_mode == "free"
        gn = hessian == "gauss-newton"
        of = spec.offset_free
        step = casadi_model.step_function(
            spec.params, spec.limits, spec.speed, spec.dt, ns, spec.q_diag, spec.r_diag, spec.fin_mode, gn, of
        )
        self.step = step
        self.step_first = step
        first_dt = spec.dt if spec.first_dt is None else spec.first_dt
        first_ns = ns if spec.first_substeps is None else int(spec.first_substeps)
        if first_dt != spec.dt or first_ns != ns:
            if free:
                raise ValueError("first_dt and first_substeps are only supported for the env-problem fin modes")
            self.step_first = casadi_model.step_function(
                spec.params, spec.limits, spec.speed, first_dt, first_ns, spec.q_diag, spec.r_diag, spec.fin_mode,
                gn, of,
            )  # fmt: skip
        nodes = ca.MX.sym("nodes", N_NODE, n)
        acts = ca.MX.sym("acts", na, n)
        fins = ca.MX.sym("fins", ns, n) if free else None
        n_dist = N_DIST if of else 0
        par = ca.MX.sym("par", N_NODE + n + n_dist)  # initial node, kicks ΔΩ2 (rad/s) per step, disturbance
        prev = ca.horzcat(par[:N_NODE], nodes[:, : n - 1])
        zero = ca.MX.zeros(1, n)
        cmd = spec.fin_max * acts[0, :] if spec.uses_fins else zero
        force = float(spec.limits.force_max) * acts[na - 1, :] if spec.uses_mass else zero
        args = [prev[: dynamics.N_STATE, :], prev[dynamics.N_STATE, :], cmd, force, par[N_NODE : N_NODE + n].T]
        target = None
        if of:
            target = ca.MX.sym("target", N_NODE + na)  # [x̃_s, δ_s, a_s]
            dist = par[N_NODE + n :]
            cmd_s = spec.fin_max * target[N_NODE] if spec.uses_fins else 0.0
            force_s = float(spec.limits.force_max) * target[N_NODE + na - 1] if spec.uses_mass else 0.0
            target_step = ca.vertcat(target[:N_NODE], force_s)
            args += [ca.repmat(dist, 1, n), ca.repmat(target_step, 1, n)]
        if free:
            args.append(fins)
        if self.step_first is step:
            xs_next, d_next, cost, *rest = step.map(n)(*args)
            rail, res = (ca.vec(r) for r in rest) if gn else (ca.vec(rest[0]), None)
        else:
            head = self.step_first(*[a[:, 0] for a in args])
            tail = step.map(n - 1)(*[a[:, 1:] for a in args]) if n > 1 else [ca.MX(o.size1(), 0) for o in head]
            xs_next, d_next, cost = (ca.horzcat(h, t) for h, t in zip(head[:3], tail[:3], strict=True))
            # the first step may have other sub-steps: stack the per-sub-step outputs as vectors
            rail, *res = (ca.vertcat(h, ca.vec(t)) for h, t in zip(head[3:], tail[3:], strict=True))
            res = res[0] if gn else None
        groups = {
            "dynamics": ca.vertcat(
                ca.vec(nodes[: dynamics.N_STATE, :] - xs_next), ca.vec(nodes[dynamics.N_STATE, :] - d_next)
            ),
            "rail": rail,
        }
        if of:
            fixed = self.step_first(
                target[: dynamics.N_STATE], target[dynamics.N_STATE], cmd_s, force_s, 0.0, dist, target_step
            )
            groups["target"] = ca.vertcat(fixed[0], fixed[1]) - target[:N_NODE]
        if free:
            path = ca.vertcat(prev[dynamics.N_STATE, :], fins)
            groups["fin_rate"] = ca.vec(path[1:, :] - path[:-1, :])
        objective = ca.sum2(cost)
        terminal = 0
        if spec.terminal is not None:
            s_mat = np.asarray(spec.terminal, dtype=float).reshape(N_NODE, N_NODE)
            last = nodes[:, n - 1] - (target[:N_NODE] if of else 0)
            terminal = 0.5 * ca.bilin(ca.DM(s_mat), last, last)
            objective = objective + terminal
        if of:
            if spec.target_cost == "outputs":
                picked = ca.vertcat(*[target[i] for i in TARGET_OUTPUTS[spec.actuators]])
            else:  # √ of the stage cost's weights times the target's nondimensional state and inputs
                u_nd = force_s * spec.params.length / (spec.params.mass * spec.speed**2)
                picked = ca.vertcat(
                    *[math.sqrt(float(q)) * target[i] for i, q in enumerate(spec.q_diag) if q > 0.0],
                    math.sqrt(float(spec.r_diag[0])) * target[dynamics.N_STATE],
                    math.sqrt(float(spec.r_diag[1])) * u_nd,
                )
            target_cost = 0.5 * float(spec.target_weight) * ca.sumsqr(picked)
            objective = objective + target_cost
            if gn:
                res = ca.vertcat(res, math.sqrt(float(spec.target_weight)) * picked)
        self._cost_fn = ca.Function("step_costs", [self._w_of(nodes, acts, fins, target), par], [cost])
        self.w = self._w_of(nodes, acts, fins, target)
        self.g = ca.vertcat(*groups.values())
        self._g_fn = ca.Function("towfish_g", [self.w, par], [self.g])
        self.group_slices = {}
        lo = 0
        for name, expr in groups.items():
            self.group_slices[name] = slice(lo, lo + expr.numel())
            lo += expr.numel()
        self._bounds(n, na, ns, free)
        self.par = par
        self.objective = objective
        self.terminal = terminal
        self.residuals = res
        """The stacked cost residuals (cost = ½‖residuals‖² + terminal) with ``hessian="gauss-newton"``, else None."""
        self.solver = None
        if not nlpsol:
            return
        opts = dict(DEFAULT_IPOPT)
        opts.update(solver_options or {})
        if gn:
            opts["hess_lag"] = self._gauss_newton(res, terminal, par, opts.get("expand", False))
        self.solver = ca.nlpsol("towfish_ocp", "ipopt", {"x": self.w, "p": par, "f": objective, "g": self.g}, opts)

    def _gauss_newton(self, res: ca.MX, terminal, par: ca.MX, expand: bool) -> ca.Function:
        """IPOPT's ``hess_lag`` (x, p, lam_f, lam_g) -> triu(lam_f (J_Rᵀ J_R + ∇²terminal))."""
        jac = ca.jacobian(res, self.w)
        hess = ca.mtimes(jac.T, jac)
        if not isinstance(terminal, int):
            hess = hess + ca.hessian(terminal, self.w)[0]
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", self.g.numel())
        fn = ca.Function(
            "towfish_hess_gn", [self.w, par, lam_f, lam_g], [ca.triu(lam_f * hess)],
            ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"],
        )  # fmt: skip
        return fn.expand() if expand else fn

    @staticmethod
    def _w_of(nodes, acts, fins, target=None):
        parts = [ca.vec(nodes), ca.vec(acts)] + ([ca.vec(fins)] if fins is not None else [])
        return ca.vertcat(*parts, *([target] if target is not None else []))

    def _bounds(self, n: int, na: int, ns: int, free: bool) -> None:
        spec = self.spec
        node_hi = np.array([*spec.envelope, spec.fin_max])
        rail = math.inf if spec.limits.rail_max is None else spec.limits.rail_max * (1.0 - spec.rail_margin)
        target_hi = []
        if spec.offset_free:  # the target inside the envelope, its mass off the stops' margin
            target_hi = [node_hi.copy(), np.ones(na)]
            target_hi[0][5] = min(target_hi[0][5], rail / spec.params.length)
        self.lbw = -np.concatenate(
            [np.tile(node_hi, n), np.ones(na * n)] + ([np.full(ns * n, spec.fin_max)] if free else []) + target_hi
        )
        self.ubw = -self.lbw
        if free and not spec.uses_fins:
            self.lbw[-ns * n :] = 0.0
            self.ubw[-ns * n :] = 0.0
        lbg = np.zeros(self.g.numel())
        ubg = np.zeros(self.g.numel())
        sl = self.group_slices["rail"]
        lbg[sl], ubg[sl] = -rail, rail
        if free:
            sl = self.group_slices["fin_rate"]
            lbg[sl], ubg[sl] = -spec.fin_step, spec.fin_step
        self.lbg, self.ubg = lbg, ubg
        self.n_nodes_w = N_NODE * n
        self.n_acts_w = na * n

    # ------------------------------------------------------------------------------------------
    def pack(
        self, nodes: np.ndarray, actions: np.ndarray, fins: np.ndarray | None = None, target: np.ndarray | None = None
    ) -> np.ndarray:
        """Decision vector from nodes (N+1, 8) (row 0 is ignored), actions (N, n_act), fins (N, ns)
        and (offset-free) the target [x̃_s, δ_s, a_s] (default: the last node and action)."""
        parts = [np.asarray(nodes, float)[1:].reshape(-1), np.asarray(actions, float).reshape(-1)]
        if self.spec.fin_mode == "free":
            if fins is None:
                raise ValueError("fin_mode='free' needs a fins guess (N, n_substeps)")
            parts.append(np.asarray(fins, float).reshape(-1))
        if self.spec.offset_free:
            if target is None:
                target = np.concatenate([np.asarray(nodes, float)[-1], np.asarray(actions, float)[-1]])
            parts.append(np.asarray(target, float).reshape(-1))
        return np.concatenate(parts)

    def unpack(self, w: np.ndarray, node0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        n, na = self.spec.n_steps, self.spec.n_act
        nodes = np.vstack([node0, w[: self.n_nodes_w].reshape(n, N_NODE)])
        acts = w[self.n_nodes_w : self.n_nodes_w + self.n_acts_w].reshape(n, na)
        fins = None
        if self.spec.fin_mode == "free":
            fins = w[self.n_nodes_w + self.n_acts_w :].reshape(n, self.spec.n_substeps)
        return nodes, acts, fins

    def unpack_target(self, w: np.ndarray) -> np.ndarray | None:
        """The offset-free target [x̃_s, δ_s, a_s] in ``w`` (None for other problems)."""
        return np.array(w[-(N_NODE + self.spec.n_act) :]) if self.spec.offset_free else None

    def parameters(
        self, node0: np.ndarray, jumps: np.ndarray | None = None, dist: np.ndarray | None = None
    ) -> np.ndarray:
        jumps = np.zeros(self.spec.n_steps) if jumps is None else np.asarray(jumps, float)
        if jumps.shape != (self.spec.n_steps,):
            raise ValueError(f"jumps must have shape ({self.spec.n_steps},), got {jumps.shape}")
        extra = []
        if self.spec.offset_free:
            extra = [np.zeros(N_DIST) if dist is None else np.asarray(dist, float).reshape(N_DIST)]
        elif dist is not None:
            raise ValueError("dist is a parameter of offset-free problems only (ProblemSpec(offset_free=True))")
        return np.concatenate([np.asarray(node0, float), jumps, *extra])

    def violations(self, w: np.ndarray, par: np.ndarray) -> dict[str, float]:
        """Largest violation per constraint group at ``w`` (scaled to the group's units)."""
        out = {}
        gval = np.array(self._g_fn(w, par)).ravel()
        excess = np.maximum(self.lbg - gval, 0.0) + np.maximum(gval - self.ubg, 0.0)
        for name, sl in self.group_slices.items():
            out[name] = float(np.max(excess[sl], initial=0.0))
        bound_excess = np.maximum(self.lbw - w, 0.0) + np.maximum(w - self.ubw, 0.0)
        out["envelope"] = float(np.max(bound_excess[: self.n_nodes_w], initial=0.0))
        return out

    def solve(
        self,
        node0: np.ndarray,
        w0: np.ndarray,
        jumps: np.ndarray | None = None,
        lam_w0: np.ndarray | None = None,
        lam_g0: np.ndarray | None = None,
        dist: np.ndarray | None = None,
    ) -> Solution:
        """Solve from initial node ``node0`` = [x̃0, δ0] and guess ``w0``; kicks ``jumps`` (rad/s);
        ``dist`` the disturbance (M_d N·m, Z_d N) of an offset-free problem."""
        par = self.parameters(node0, jumps, dist)
        fields = solve_nlp(self, par, w0, lam_w0, lam_g0)
        nodes, acts, fins = self.unpack(fields["w"], node0)
        return Solution(nodes=nodes, actions=acts, fins=fins, target=self.unpack_target(fields["w"]), **fields)
