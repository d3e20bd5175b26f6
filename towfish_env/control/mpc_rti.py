r"""Real-time MPC: the NLP of :class:`towfish_env.control.mpc.MPCPolicy` solved by warm-started SQP.

Same problem, from the same source: :meth:`MPCPolicy.problem_spec` gives the horizon, model steps,
cost, terminal cost and every limit, and :class:`towfish_env.control.transcription.Transcription` builds
the multiple-shooting NLP from the env kernel on CasADi symbols. Only the method differs:

* Gauss-Newton Hessian H = J_Rᵀ J_R + S (the cost is ½‖R(w)‖² plus the terminal ½ sᵀ S s),
  positive semidefinite, so each SQP step is a convex QP;
* per control step, ``max_sqp`` SQP iterations (1: the real-time iteration of Diehl et al., one
  linearization and one QP per step) from the previous plan shifted by one step (the warm start
  and its plan matching are MPCPolicy's), stopping early once max|Δw| < ``step_tol``;
* the sparse QP  min ½ dᵀHd + ∇fᵀd  s.t.  lbg − g ≤ J_g d ≤ ubg − g,  lbw − w ≤ d ≤ ubw − w
  solved by a QP plugin of the casadi wheel (``qp_solver``: PIQP, a sparse proximal interior-point
  method, by default: on the 3 m/s problem (150 variables, 153 constraints) it took 1.1 ms median
  CPU per QP, OSQP 2.9 ms, daqp (dense) 10 ms, qpOASES 14 ms; qrqp, hpipm also ship).

The linearization (H, ∇f, g, J_g from one SX function, CasADi's algorithmic differentiation) and
the QP are timed apart (``lin_cpu``, ``qp_cpu``, ``sim_cpu`` for the plan's simulation), so the
step's CPU cost can be attributed to the sensitivities, the QP or the Python around them
(``solve_cpu`` minus the three).
"""

from __future__ import annotations

import dataclasses
import time

import casadi as ca
import numpy as np

from towfish_env.control.mpc import MPCConfig, MPCPolicy
from towfish_env.control.transcription import N_NODE, ProblemSpec, Solution, Transcription
from towfish_env.physics.parameters import (
    PAPER_Q,
    PAPER_R,
    SPEED_HALF,
    SPEED_MID,
    SPEED_RANGE,
    ActuatorLimits,
    TowFishParams,
)

QP_SOLVERS = ("daqp", "qpoases", "osqp", "qrqp", "hpipm", "piqp")


@dataclasses.dataclass(frozen=True)
class RTIConfig:
    """SQP settings of :class:`RTIMPCPolicy`; the problem itself is ``mpc``'s (one place)."""

    mpc: MPCConfig = dataclasses.field(default_factory=MPCConfig)
    """Horizon, model steps and limits: the IPOPT MPC's."""
    max_sqp: int = 1
    """SQP iterations per control step (1: real-time iteration)."""
    cold_start: str = "ipopt"
    """How a step without a plan to shift (a new episode) is solved: ``"ipopt"``, the IPOPT MPC's
    converged solve of the same NLP (RTI tracks a converged plan; full SQP steps from the LQR's
    guess on a 15° start diverge), or ``"rti"``, ``max_sqp`` iterations from the LQR's guess."""
    step_tol: float = 1e-6
    """Stop the step's SQP iterations once max|Δw| falls below this."""
    qp_solver: str = "piqp"
    rollout_plan: bool = True
    """Keep as the next step's plan the QP's actions run through the model (a trajectory of the
    model) rather than the QP's linearized nodes: 1.0093× instead of 1.0100× the IPOPT MPC's J on a
    0.5 m/s kicked episode."""
    regularization: float = 1e-2
    """Added to the Hessian's diagonal (a Levenberg-Marquardt step penalty). The Gauss-Newton Hessian
    has no curvature in a fin command beyond what the rate limit lets the fin reach, so without it
    the QP's commands are arbitrary there and flip between ±1 every step (1e-9: J 1600× the IPOPT
    MPC's on the 5° case at 3 m/s, 1e-4: 1.005×; at 0.5 m/s on the 5° case 1e-4: 1.91×, 1e-3: 1.09×,
    1e-2: 1.005×)."""

    def __post_init__(self) -> None:
        if self.qp_solver not in QP_SOLVERS:
            raise ValueError(f"qp_solver={self.qp_solver!r} is not allowed; choose one of {QP_SOLVERS}")
        if self.cold_start not in ("ipopt", "rti"):
            raise ValueError(f"cold_start={self.cold_start!r} is not allowed; choose one of ('ipopt', 'rti')")
        if int(self.max_sqp) < 1:
            raise ValueError(f"max_sqp={self.max_sqp!r} must be >= 1")
        if not self.step_tol >= 0:
            raise ValueError(f"step_tol={self.step_tol!r} must be >= 0")


QP_OPTIONS = {
    "daqp": {"error_on_fail": False},
    "qpoases": {"printLevel": "none", "error_on_fail": False, "sparse": True},
    "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 20000}, "error_on_fail": False},
    "qrqp": {"print_iter": False, "print_header": False, "error_on_fail": False},
    "hpipm": {"error_on_fail": False},
    "piqp": {"error_on_fail": False},
}


class RTIProblem:
    """The transcription's NLP with a linearization function and a QP, ``solve`` like Transcription's."""

    def __init__(self, spec: ProblemSpec, config: RTIConfig) -> None:
        self.cold = None
        if config.cold_start == "ipopt":
            self.cold = Transcription(spec, config.mpc.solver_options(), config.mpc.hessian)
        tr = Transcription(spec, hessian="gauss-newton", nlpsol=False)
        self.tr = tr
        self.config = config
        w, par = tr.w, tr.par
        jac_r = ca.jacobian(tr.residuals, w)
        hess = ca.mtimes(jac_r.T, jac_r)
        if not isinstance(tr.terminal, int):
            hess = hess + ca.hessian(tr.terminal, w)[0]
        hess = hess + config.regularization * ca.MX.eye(w.numel())
        hess = ca.triu(hess) + ca.triu(hess, False).T  # the same sparsity on both triangles
        grad = ca.gradient(tr.objective, w)
        jac_g = ca.jacobian(tr.g, w)
        self.linearize = ca.Function(
            "towfish_rti_lin",
            [w, par],
            [hess, grad, tr.g, jac_g, tr.objective],
            ["w", "p"],
            ["h", "grad", "g", "a", "f"],
        ).expand()
        h_sp, a_sp = self.linearize.sparsity_out(0), self.linearize.sparsity_out(3)
        self.qp = ca.conic("towfish_rti_qp", config.qp_solver, {"h": h_sp, "a": a_sp}, QP_OPTIONS[config.qp_solver])
        self.simulate = self._simulation(tr)
        self.lin_cpu = 0.0
        self.qp_cpu = 0.0
        self.sim_cpu = 0.0
        self.was_cold = False

    @staticmethod
    def _simulation(tr: Transcription) -> ca.Function:
        """(par, actions (n_act, N)) -> nodes (8, N): the plan's actions run through the model."""
        spec = tr.spec
        n, na = spec.n_steps, spec.n_act
        par = ca.MX.sym("par", tr.par.numel())
        acts = ca.MX.sym("acts", na, n)
        node, out = par[:N_NODE], []
        for k in range(n):
            step = tr.step_first if k == 0 else tr.step
            cmd = spec.fin_max * acts[0, k] if spec.uses_fins else 0.0
            force = float(spec.limits.force_max) * acts[na - 1, k] if spec.uses_mass else 0.0
            xs, d = step(node[: N_NODE - 1], node[N_NODE - 1], cmd, force, par[N_NODE + k])[:2]
            node = ca.vertcat(xs, d)
            out.append(node)
        return ca.Function("towfish_rti_simulate", [par, acts], [ca.horzcat(*out)]).expand()

    # the attributes MPCPolicy's warm start reads
    @property
    def spec(self) -> ProblemSpec:
        return self.tr.spec

    @property
    def step(self):
        return self.tr.step

    @property
    def step_first(self):
        return self.tr.step_first

    @property
    def n_nodes_w(self) -> int:
        return self.tr.n_nodes_w

    def pack(self, nodes: np.ndarray, actions: np.ndarray, target: np.ndarray | None = None) -> np.ndarray:
        return self.tr.pack(nodes, actions, target=target)

    def unpack_target(self, w: np.ndarray) -> np.ndarray | None:
        return self.tr.unpack_target(w)

    def solve(
        self,
        node0: np.ndarray,
        w0: np.ndarray,
        jumps: np.ndarray | None = None,
        lam_w0: np.ndarray | None = None,
        lam_g0: np.ndarray | None = None,
        dist: np.ndarray | None = None,
    ) -> Solution:
        """``max_sqp`` SQP iterations from ``w0`` (the multipliers warm-start the QP's active set);
        without multipliers (a cold start) the IPOPT solve if ``cold_start="ipopt"``. ``dist``: the
        offset-free MPC's disturbance, which the real-time problem does not take (None only)."""
        if dist is not None:
            raise ValueError("the real-time MPC has no offset-free problem: dist must be None")
        tr, cfg = self.tr, self.config
        self.was_cold = lam_w0 is None
        if self.was_cold and self.cold is not None:
            self.lin_cpu = self.qp_cpu = self.sim_cpu = 0.0
            return self.cold.solve(node0, w0, jumps)
        par = tr.parameters(node0, jumps)
        w = np.asarray(w0, dtype=float).copy()
        lam_w = np.zeros(w.size) if lam_w0 is None else np.asarray(lam_w0, dtype=float)
        lam_g = np.zeros(tr.lbg.size) if lam_g0 is None else np.asarray(lam_g0, dtype=float)
        t0 = time.perf_counter()
        self.lin_cpu = self.qp_cpu = self.sim_cpu = 0.0
        success, status, it = True, "Solve_Succeeded", 0
        for it in range(1, int(cfg.max_sqp) + 1):  # noqa: B007
            c0 = time.thread_time()
            h, grad, g, a, _f = self.linearize(w, par)
            g = np.asarray(g).ravel()
            c1 = time.thread_time()
            sol = self.qp(
                h=h, g=grad, a=a, lba=tr.lbg - g, uba=tr.ubg - g, lbx=tr.lbw - w, ubx=tr.ubw - w,
                x0=np.zeros(w.size), lam_x0=lam_w, lam_a0=lam_g,
            )  # fmt: skip
            c2 = time.thread_time()
            self.lin_cpu += c1 - c0
            self.qp_cpu += c2 - c1
            stats = self.qp.stats()
            if not stats.get("success", False):
                success, status = False, str(stats.get("return_status", "QP failed"))
                break
            step = np.asarray(sol["x"]).ravel()
            w = w + step
            lam_w = np.asarray(sol["lam_x"]).ravel()
            lam_g = np.asarray(sol["lam_a"]).ravel()
            if float(np.max(np.abs(step), initial=0.0)) < cfg.step_tol:
                break
        if cfg.rollout_plan and success:
            acts = np.clip(w[tr.n_nodes_w :].reshape(tr.spec.n_steps, tr.spec.n_act), -1.0, 1.0)
            c0 = time.thread_time()
            nodes = np.asarray(self.simulate(par, acts.T)).T
            w = np.concatenate([nodes.ravel(), acts.ravel()])
            self.sim_cpu = time.thread_time() - c0
        elapsed = time.perf_counter() - t0
        nodes, acts, _fins = tr.unpack(w, node0)
        costs = np.array(tr._cost_fn(w, par)).ravel()
        return Solution(
            objective=float(np.sum(costs)),
            nodes=nodes,
            actions=acts,
            fins=None,
            step_costs=costs,
            success=success,
            status=status,
            iterations=it,
            solve_time=elapsed,
            violation=tr.violations(w, par),
            w=w,
            lam_w=lam_w,
            lam_g=lam_g,
        )


class RTIMPCPolicy(MPCPolicy):
    """MPCPolicy's problem, warm start and fallback, solved by (real-time-iteration) SQP.

    ``solve_cpu`` / ``solve_times``: CPU / wall seconds of each step's solve (linearization, QP,
    plan simulation, the Python between them); ``lin_cpu``, ``qp_cpu`` and ``sim_cpu``: the
    linearization's, the QP's and the plan simulation's share (zero at IPOPT cold starts).
    A QP failure applies the shifted plan's action, as an IPOPT failure does in MPCPolicy.
    """

    def __init__(
        self,
        actuators: str = "both",
        params: TowFishParams | None = None,
        limits: ActuatorLimits | None = None,
        config: RTIConfig | None = None,
        q: tuple[float, ...] = PAPER_Q,
        r: tuple[float, ...] = PAPER_R,
    ) -> None:
        self.rti = RTIConfig() if config is None else config
        if not isinstance(self.rti, RTIConfig):
            raise TypeError(f"config must be an RTIConfig, got {type(config).__name__}")
        super().__init__(actuators, params, limits, self.rti.mpc, q, r)
        self.name = f"mpc:{actuators}:rti"
        self.lin_cpu: list[float] = []
        self.qp_cpu: list[float] = []
        self.sim_cpu: list[float] = []
        self.cold_steps: list[bool] = []
        """Per step: solved from a cold start (IPOPT with ``cold_start="ipopt"``)."""

    def _build(self, spec: ProblemSpec) -> RTIProblem:  # type: ignore[override]
        return RTIProblem(spec, self.rti)

    def act(self, obs: np.ndarray) -> np.ndarray:
        action = super().act(obs)
        tr = self.problem(float(np.clip(SPEED_MID + SPEED_HALF * float(obs[8]), *SPEED_RANGE)))
        self.lin_cpu.append(tr.lin_cpu)
        self.qp_cpu.append(tr.qp_cpu)
        self.sim_cpu.append(tr.sim_cpu)
        self.cold_steps.append(tr.was_cold)
        return action

    def reset_stats(self) -> None:
        super().reset_stats()
        self.lin_cpu.clear()
        self.qp_cpu.clear()
        self.sim_cpu.clear()
        self.cold_steps.clear()

    def __repr__(self) -> str:
        return f"RTIMPCPolicy(actuators={self.actuators!r}, max_sqp={self.rti.max_sqp}, qp={self.rti.qp_solver!r})"
