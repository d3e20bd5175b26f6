r"""Constrained nonlinear MPC on TowFish-v0 observations, with SB3's ``predict`` signature.

Every control period it solves the env problem of :mod:`towfish_env.control.transcription` (the same
CasADi evaluation of the physics kernel as the clairvoyant optimum: fin servo with the rate
limit, RK4 sub-steps, trapezoidal cost; the fin clip's corners rounded) over ``horizon`` env
steps from the observed state, with a terminal cost ½ x̃ᵀ S x̃ from the sampled-data LQR's
Riccati matrix S (the unconstrained cost-to-go of the same cost (3)), inside every limit:
|δS| ≤ fin_max, the fin rate, |u_m̄| ≤ force_max, |r1| ≤ rail_max (1 − ``rail_margin``), the
envelope. It knows nothing of future kicks: the model has none.

Observation → state as :class:`towfish_env.control.lqr.LQRPolicy`: V̄ = 1.75 + 1.25·obs[8],
x̃ = obs[:7] (the observation *is* the nondimensional state the NLP uses), δS = obs[7]·fin_max.

Warm start: the previous plan shifted by one step. The policy is called per observation (the
evaluation loop interleaves episodes), so it keeps a few plans and shifts the one whose
predicted next node is nearest the observed state (within ``warm_match``, the pitch rate left
out); a new episode (no plan near it, or after ``reset_episodes``) starts from
the lowgain LQR simulated on the model. If IPOPT fails, the shifted plan's (else the LQR's)
action is applied and counted in ``failures``.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import time

import numpy as np

from towfish_env.control.lqr import ACTUATOR_INPUTS, LQRPolicy, lqr_design, observation_batch
from towfish_env.control.transcription import N_NODE, ProblemSpec, Transcription
from towfish_env.physics import dynamics
from towfish_env.physics.parameters import (
    PAPER_Q,
    PAPER_R,
    SPEED_HALF,
    SPEED_MID,
    SPEED_RANGE,
    ActuatorLimits,
    TowFishParams,
)

_MATCHED = [0, 1, 3, 4, 5, 6]  # x̃ without the pitch rate Ω2 (index 2)


@dataclasses.dataclass(frozen=True)
class MPCConfig:
    """Horizon, discretization and solver settings of :class:`MPCPolicy` (one place)."""

    horizon: int = 15
    """Longest prediction horizon in model steps: the env's period first, then :meth:`model_period`
    (cut to ``substep_budget`` by :meth:`horizon_at`)."""
    substep_budget: int | None = 40
    """Most RK4 sub-steps over the horizon (a solve's cost is proportional to them): at 0.5 m/s the
    rail's −16 /s mode needs 5 sub-steps per 0.6 s model step, so the horizon there is 8 steps
    (4.8 s; 15 steps cost twice the time for 0.01 % of J*); None: always ``horizon``."""
    dt: float = 0.1
    """The env's control period (s)."""
    n_substeps: int = 5
    """RK4 sub-steps of the first model step: the env's own (5), so the applied action is modelled exactly."""
    model_substeps: int | None = None
    """RK4 sub-steps of the later model steps; None: the fewest with sub-steps of at most
    ``substep_max_s`` and ``substep_max_units`` (fewer sub-steps make each solve cheaper)."""
    substep_max_s: float = 0.12
    """Longest later sub-step (s): RK4 on the model diverges at 0.2 s (0.5 m/s)."""
    substep_max_units: float = 0.075
    """Longest later sub-step in time units l/V̄: 0.15 (one 0.1 s sub-step at 3 m/s) costs 2 % of J*."""
    step_time_units: float = 0.15
    """Model step after the first, in time units l/V̄, rounded to a multiple of ``dt``: the env's
    0.1 s at 3 m/s, 0.6 s at 0.5 m/s, so the horizon covers the same nondimensional time (3.75
    units) at every speed."""
    rail_margin: float = 0.02
    """Keep |r1| ≤ rail_max (1 − margin): unknown kicks must not push the mass onto a stop."""
    terminal_cost: bool = True
    hessian: str = "exact"
    """``"exact"`` or ``"gauss-newton"`` (see :mod:`towfish_env.control.transcription`)."""
    tol: float = 1e-5
    """IPOPT tolerance: 1e-4 let the 8-step horizon at 0.5 m/s stop at poor plans (J/J* 1.11 on the −15° case;
    1e-5: 1.008, 1e-6: the same for 1.5× the time)."""
    max_iter: int = 60
    max_cpu_time: float = 2.0
    """CPU seconds IPOPT may spend on one step; then the shifted plan (or the LQR) acts."""
    warm_match: float = 0.05
    """Largest distance (nondimensional, max-norm over x̃ without the pitch rate, which an unknown
    kick changes by up to ~1) of a stored plan's next node to reuse it. Tight, so that an episode
    never starts from another episode's plan (a 20° start warm-started from a trim plan cost 50 %
    of J* at 3 m/s)."""

    def later_substeps(self, params: TowFishParams, speed: float) -> int:
        """RK4 sub-steps of the model steps after the first at ``speed``."""
        if self.model_substeps is not None:
            return int(self.model_substeps)
        period = self.model_period(params, speed)
        units = period * speed / params.length
        return max(1, math.ceil(period / self.substep_max_s - 1e-9), math.ceil(units / self.substep_max_units - 1e-9))

    def horizon_at(self, params: TowFishParams, speed: float) -> int:
        """Model steps of the horizon at ``speed``: ``horizon``, cut to the sub-step budget."""
        if self.substep_budget is None:
            return int(self.horizon)
        fit = 1 + (int(self.substep_budget) - self.n_substeps) // self.later_substeps(params, speed)
        return max(1, min(int(self.horizon), fit))

    def model_period(self, params: TowFishParams, speed: float) -> float:
        """Period (s) of the model steps after the first at ``speed``."""
        blocks = max(1, round(self.step_time_units * params.length / speed / self.dt))
        return blocks * self.dt

    def solver_options(self) -> dict:
        return {
            "ipopt.tol": self.tol,
            "ipopt.acceptable_tol": 1e-4,
            "ipopt.acceptable_iter": 3,
            "ipopt.max_iter": self.max_iter,
            "ipopt.max_cpu_time": self.max_cpu_time,
            "ipopt.warm_start_init_point": "yes",
            "ipopt.warm_start_bound_push": 1e-6,
            "ipopt.warm_start_mult_bound_push": 1e-6,
            "ipopt.mu_init": 1e-4,
            "expand": True,
        }


class MPCPolicy:
    """Nonlinear MPC acting on TowFish-v0 observations: ``predict(obs) -> (action, None)``."""

    def __init__(
        self,
        actuators: str = "both",
        params: TowFishParams | None = None,
        limits: ActuatorLimits | None = None,
        config: MPCConfig | None = None,
        q: tuple[float, ...] = PAPER_Q,
        r: tuple[float, ...] = PAPER_R,
    ) -> None:
        if actuators not in ACTUATOR_INPUTS:
            raise ValueError(f"actuators={actuators!r} is not allowed; choose one of {tuple(ACTUATOR_INPUTS)}")
        self.actuators = actuators
        self.params = TowFishParams() if params is None else params
        self.limits = ActuatorLimits() if limits is None else limits
        for name in ("fin_max_deg", "force_max"):
            if getattr(self.limits, name) is None:
                raise ValueError(f"limits.{name} must be finite: it scales the env action in [-1, 1]")
        self.config = MPCConfig() if config is None else config
        self.q, self.r = tuple(float(v) for v in q), tuple(float(v) for v in r)
        self.name = f"mpc:{actuators}"
        self.n_act = len(ACTUATOR_INPUTS[actuators])
        self.fin_max = math.radians(self.limits.fin_max_deg)
        self.fallback = LQRPolicy(actuators, "lowgain", self.params, self.limits, dt=self.config.dt)
        self._problems: dict[float, Transcription] = {}
        self._plans: collections.OrderedDict[int, tuple] = collections.OrderedDict()
        self._next_plan = 0
        self.solve_times: list[float] = []
        """Wall-clock seconds of each step's solve (what real time is judged by)."""
        self.solve_cpu: list[float] = []
        """CPU seconds of the solving thread per step (wall minus waiting for a busy machine)."""
        self.iterations: list[int] = []
        self.failures = 0

    # ------------------------------------------------------------------------------------------
    def problem(self, speed: float) -> Transcription:
        """The NLP at ``speed`` (built once per speed, rounded to 1e-4 m/s)."""
        key = round(float(speed), 4)
        if key not in self._problems:
            self._problems[key] = self._build(self.problem_spec(key))
        return self._problems[key]

    def problem_spec(self, speed: float) -> ProblemSpec:
        """The horizon problem at ``speed`` (m/s): the one source of the model, cost and limits."""
        cfg = self.config
        terminal = None
        if cfg.terminal_cost:
            design = lqr_design(self.params, speed, self.actuators, self.q, self.r, dt=cfg.dt)
            s_mat = np.zeros((N_NODE, N_NODE))
            s_mat[: dynamics.N_STATE, : dynamics.N_STATE] = design.riccati
            terminal = tuple(s_mat.ravel().tolist())
        return ProblemSpec(
            params=self.params, limits=self.limits, speed=speed, n_steps=cfg.horizon_at(self.params, speed),
            actuators=self.actuators,
            dt=cfg.model_period(self.params, speed), n_substeps=cfg.later_substeps(self.params, speed),
            q_diag=self.q, r_diag=self.r, fin_mode="smooth", rail_margin=cfg.rail_margin, terminal=terminal,
            first_dt=cfg.dt, first_substeps=cfg.n_substeps,
        )  # fmt: skip

    def _build(self, spec: ProblemSpec) -> Transcription:
        return Transcription(spec, self.config.solver_options(), self.config.hessian)

    def _cold_guess(self, tr: Transcription, node0: np.ndarray, speed_obs: float):
        """The lowgain LQR simulated on the model over the horizon."""
        spec = tr.spec
        nodes = [node0]
        acts = []
        for k in range(spec.n_steps):
            step = tr.step_first if k == 0 else tr.step
            node = nodes[-1]
            obs = np.append(np.append(node[:7], node[7] / self.fin_max), speed_obs).astype(np.float32)
            a = np.asarray(self.fallback.predict(obs)[0], dtype=float)
            cmd = spec.fin_max * a[0] if spec.uses_fins else 0.0
            force = float(spec.limits.force_max) * a[-1] if spec.uses_mass else 0.0
            extra = (np.zeros(2), np.zeros(N_NODE + 1)) if spec.offset_free else ()  # no disturbance, any target
            xs, d = step(node[:7], node[7], cmd, force, 0.0, *extra)[:2]
            nodes.append(np.append(np.array(xs).ravel(), float(d)))
            acts.append(a)
        return tr.pack(np.array(nodes), np.array(acts)), None, None

    def _warm_guess(self, tr: Transcription, node0: np.ndarray, speed: float):
        """Shift the stored plan whose predicted next node is nearest ``node0`` (or None)."""
        best, best_d = None, self.config.warm_match
        for key, (plan_speed, nodes, _acts, _w, _lw, _lg) in self._plans.items():
            if plan_speed != speed:
                continue
            d = float(np.max(np.abs(nodes[1, _MATCHED] - node0[_MATCHED])))
            if d < best_d:
                best, best_d = key, d
        if best is None:
            return None
        _speed, nodes, acts, w, lam_w, lam_g = self._plans.pop(best)
        target = tr.unpack_target(w)
        if tr.spec.dt != self.config.dt:  # model steps longer than one env step: reuse unshifted
            return tr.pack(nodes, acts, target=target), lam_w, lam_g
        shifted_nodes = np.vstack([nodes[1:], nodes[-1:]])
        shifted_acts = np.vstack([acts[1:], acts[-1:]])
        return tr.pack(shifted_nodes, shifted_acts, target=target), lam_w, lam_g

    def act(self, obs: np.ndarray, dist: np.ndarray | None = None) -> np.ndarray:
        """Env action (n_act,) for one observation (9,); ``dist`` the estimated disturbance of an
        offset-free problem (:class:`towfish_env.control.mpc_offset_free.OffsetFreeMPCPolicy`)."""
        speed = float(np.clip(SPEED_MID + SPEED_HALF * float(obs[8]), *SPEED_RANGE))
        tr = self.problem(speed)
        speed = tr.spec.speed
        node0 = np.append(np.asarray(obs[:7], dtype=float), float(obs[7]) * self.fin_max)
        guess = self._warm_guess(tr, node0, speed)
        if guess is None:
            guess = self._cold_guess(tr, node0, float(obs[8]))
        w0, lam_w, lam_g = guess
        t0, c0 = time.perf_counter(), time.thread_time()
        sol = tr.solve(node0, w0, None, lam_w, lam_g, dist)
        self.solve_times.append(time.perf_counter() - t0)
        self.solve_cpu.append(time.thread_time() - c0)
        self.iterations.append(sol.iterations)
        ok = np.all(np.isfinite(sol.actions)) and (sol.success or max(sol.violation.values()) < 1e-6)
        if not ok:
            self.failures += 1
            action = w0[tr.n_nodes_w : tr.n_nodes_w + tr.spec.n_act]
            return np.clip(action, -1.0, 1.0)
        self._plans[self._next_plan] = (speed, sol.nodes, sol.actions, sol.w, sol.lam_w, sol.lam_g)
        self._next_plan += 1
        while len(self._plans) > 64:
            self._plans.popitem(last=False)
        return np.clip(sol.actions[0], -1.0, 1.0)

    def predict(
        self,
        observation: np.ndarray,
        state: tuple | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """SB3-style: (action float32, None) for one observation (9,) or a batch (n, 9)."""
        obs2, single = observation_batch(observation)
        if episode_start is not None and np.any(episode_start):
            self._plans.clear()
        actions = np.stack([self.act(o) for o in obs2]).astype(np.float32)
        return (actions[0] if single else actions), None

    def reset_episodes(self) -> None:
        """Forget every stored plan: the next observations start new episodes (the episode loop
        calls this before a batch of episodes)."""
        self._plans.clear()

    def reset_stats(self) -> None:
        self.solve_times.clear()
        self.solve_cpu.clear()
        self.iterations.clear()
        self.failures = 0

    def __repr__(self) -> str:
        return f"MPCPolicy(actuators={self.actuators!r}, horizon={self.config.horizon})"
