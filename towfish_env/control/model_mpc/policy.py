r"""The nonlinear MPC on any :class:`~towfish_env.models.base.Model` with a symbolic form, on the NLP of
:mod:`towfish_env.control.model_mpc.nlp`.

:class:`ModelMPCPolicy` solves it every control period from the decoded observation over a receding horizon:
the env's period first (its own sub-steps), then longer model steps (:class:`~towfish_env.control.mpc.MPCConfig`'s
rule, the same nondimensional horizon at every speed), terminal cost from the LQR's Riccati matrix (the
unconstrained cost-to-go of the same cost), warm-started from its previous plan; IPOPT. On the servo-path
relaxation its paths are held to the env's ramp (:attr:`ModelProblem.path_hold`), so that the plan's first period is
one the env flies. With ``estimate_disturbances`` it estimates the model's disturbances (TowFish3D's cross-current)
from each period's prediction error and plans with the estimate held over the horizon (an offset-free disturbance
estimate; the memory per episode travels in SB3's recurrent ``state``). With ``economic`` the terminal cost is
about the economic steady state of the disturbance the plan ends with (:class:`~towfish_env.control.model_mpc.nlp.
SteadyStateSolver`) instead of the trim.
"""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np

from towfish_env.control.lqr_design import lqr_design
from towfish_env.control.model_mpc.nlp import ModelProblem, ModelTranscription, SteadyState, SteadyStateSolver
from towfish_env.models import Model

__all__ = ["ModelMPCPolicy"]


class ModelMPCPolicy:
    """Nonlinear MPC on ``model``'s observations (module docstring): ``predict(obs) -> (action, None)``.

    ``config``: horizon, step lengths, sub-steps and IPOPT settings (:class:`~towfish_env.control.mpc.MPCConfig`,
    the longitudinal MPC's rules: the env's period first, then steps of ``step_time_units`` l/V̄ within the
    sub-step budget). Without it, ``horizon`` steps of ``dt`` with ``n_substeps`` RK4 sub-steps each. The terminal
    cost is the sampled-data LQR's Riccati matrix on x̃ (:func:`~towfish_env.control.lqr_design.lqr_design`).
    ``config_at``: ``speed -> MPCConfig`` for the horizon problem at each speed (a per-speed horizon and sub-steps,
    :func:`towfish_env.control.mpc3d.mpc3d_config`); the env period and warm-start match stay ``config``'s.
    ``path_hold``: :attr:`ModelProblem.path_hold` of the relaxation (``servo_path``). ``estimate_disturbances``:
    plan with d̂, the disturbance estimate of :meth:`_estimate` (0 at an episode's start), held over the horizon;
    the policy is then ``stateful`` (:meth:`predict`). ``economic``: the terminal cost about the economic steady state
    s_s(d) of the disturbance d of the plan's last period, ½ (s_N − s_s)ᵀ S (s_N − s_s) − λᵀ(s_N − s_s) with its
    multiplier λ (:class:`~towfish_env.control.model_mpc.nlp.SteadyStateSolver`; the cost-to-go of the stage cost
    less its steady rate), instead of ½ s_Nᵀ S s_N about the trim, which a disturbance may make unreachable
    (with d = 0 the two are the same: s_s = λ = 0). ``servo_path_at``: ``speed -> bool``, the relaxation or the
    env problem per speed (default ``servo_path`` everywhere)."""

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
        servo_path: bool = False,
        config_at: Any = None,
        path_hold: float = 0.0,
        estimate_disturbances: bool = False,
        known_disturbances: np.ndarray | None = None,
        economic: bool | str = False,
        servo_path_at: Any = None,
        episode_steps: int | None = None,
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
        self.config_at = config_at
        self.servo_path = bool(servo_path)
        self.path_hold = float(path_hold)
        self.servo_path_at = servo_path_at
        if episode_steps is not None and (not isinstance(episode_steps, int) or episode_steps < 1):
            raise ValueError(f"episode_steps must be a positive integer or None, got {episode_steps!r}")
        self.episode_steps = episode_steps
        """The episode's length told in advance (periods): the plan weights the periods past its end by 1e-6 and
        drops the terminal cost when its horizon reaches the end (a reference, as ``known_disturbances``: the
        finite-episode optimum J* knows the end; one episode at a time, counted as ``known_disturbances``)."""
        if economic not in (False, True, "terminal", "rotated"):
            raise ValueError(f"economic must be False, True ('terminal') or 'rotated', got {economic!r}")
        self.economic = "terminal" if economic is True else economic
        self._steady: dict[float, SteadyState] = {}
        """speed -> the last economic steady state (the next one's warm start)."""
        self.targets: list[SteadyState] = []
        """The economic steady state each step's plan ended about (``economic``)."""
        self.estimate_disturbances = bool(estimate_disturbances)
        self.stateful = self.estimate_disturbances
        self.known_disturbances = None
        """(n, n_dist) disturbances of each env period from the episode's start, told in advance: the plan from step
        k uses rows k, k + 1, … (the last row beyond them). A clairvoyant reference, not a controller (one episode at
        a time: its step count restarts with :meth:`reset_episodes` or ``episode_start``)."""
        if known_disturbances is not None:
            known = np.asarray(known_disturbances, dtype=float)
            if known.ndim != 2 or known.shape[1] != model.disturbances.size or not np.all(np.isfinite(known)):
                raise ValueError(
                    f"known_disturbances must be a finite (n, {model.disturbances.size}) array, got shape {known.shape}"
                )
            if self.estimate_disturbances:
                raise ValueError("known_disturbances and estimate_disturbances exclude each other")
            self.known_disturbances = known
        self._step = 0
        """The estimator's memory travels in SB3's recurrent ``state`` (:meth:`predict`)."""
        self._previous: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        """speed -> (node, env action, disturbance estimate) of the last step: the estimator's memory."""
        self._dist_jacobians: dict[float, ca.Function] = {}
        self._steady_solvers: dict[float, SteadyStateSolver] = {}
        self.economic_fallbacks = 0
        """Steps whose steady-state solve failed (the terminal cost then about the trim, :meth:`_terminal_target`)."""
        self.estimates: list[np.ndarray] = []
        """The disturbance estimate each step's plan used (``estimate_disturbances``)."""
        self.model = model
        self.actuators = next(iter(model.actuator_sets)) if actuators is None else actuators
        self.cols = list(model.check_actuators(self.actuators))
        self.params = model.default_params() if params is None else params
        self.limits = model.default_limits() if limits is None else limits
        self.n_act = len(self.cols)
        n_node = ModelProblem(model, self.params, self.limits, 1.0, 1, self.actuators).n_node
        self.state_size = n_node + self.n_act + model.disturbances.size
        """Values of one row's estimator memory in :meth:`predict`'s state (node, env action, estimate)."""
        self.name = f"model_mpc:{model.name}:{self.actuators}"
        self._scale = model.action_scale(self.limits, self.actuators)
        self._problems: dict[float, tuple[ModelTranscription, np.ndarray]] = {}
        self._plans: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        self.solve_times: list[float] = []
        """Wall-clock seconds of each step's solve."""
        self.solve_cpu: list[float] = []
        self.iterations: list[int] = []
        self.failures = 0
        self.failure_status: list[str] = []
        """IPOPT's return status of each failed solve."""

    def config_for(self, speed: float) -> Any:
        """The :class:`~towfish_env.control.mpc.MPCConfig` of the horizon problem at ``speed``."""
        return self.config if self.config_at is None else self.config_at(speed)

    def servo_path_for(self, speed: float) -> bool:
        """Whether the horizon problem at ``speed`` is the servo-path relaxation (else the env problem)."""
        return self.servo_path if self.servo_path_at is None else bool(self.servo_path_at(speed))

    def problem(self, speed: float) -> ModelProblem:
        """The horizon problem at ``speed`` (m/s)."""
        import types

        cfg, m = self.config_for(speed), self.model
        scale = types.SimpleNamespace(length=float(m.time_scale(self.params, speed)) * speed)  # l of t_s = l/V̄
        design = lqr_design(self.params, speed, self.actuators, dt=cfg.dt, model=m)
        n_node = m.n_state + len(ModelProblem(m, self.params, self.limits, speed, 1, self.actuators).servos)
        s_mat = np.zeros((n_node, n_node))
        s_mat[: m.n_state, : m.n_state] = design.riccati
        dt, n_sub = cfg.model_period(scale, speed), cfg.later_substeps(scale, speed)
        alike = dt == cfg.dt and n_sub == cfg.n_substeps
        relaxed = self.servo_path_for(speed)
        return ModelProblem(
            m, self.params, self.limits, speed, cfg.horizon_at(scale, speed), self.actuators, dt=dt,
            n_substeps=n_sub, first_dt=None if alike else cfg.dt, first_substeps=None if alike else cfg.n_substeps,
            terminal=tuple(s_mat.ravel().tolist()) if cfg.terminal_cost else None, stop_margin=cfg.rail_margin,
            servo_path=relaxed, path_hold=self.path_hold if relaxed else 0.0,
            terminal_target=bool(self.economic) and cfg.terminal_cost, period_weights=self.episode_steps is not None,
        )  # fmt: skip

    def _transcription(self, speed: float) -> tuple[ModelTranscription, np.ndarray]:
        if speed not in self._problems:
            problem, cfg = self.problem(speed), self.config_for(speed)
            design = lqr_design(self.params, speed, self.actuators, dt=cfg.dt, model=self.model)
            tr = ModelTranscription(problem, cfg.solver_options())
            if problem.terminal_target:
                self._steady_solvers[speed] = SteadyStateSolver(tr.ramp_step, problem)
            self._problems[speed] = (tr, design.gain)
        return self._problems[speed]

    def _terminal_target(self, st: SteadyState, n_node: int) -> tuple[np.ndarray, np.ndarray]:
        """(s_t, λ) of the terminal cost about the steady state ``st``: λ its multiplier with ``"rotated"``, else 0;
        the trim (0, 0) when the steady-state solve failed."""
        if not st.success:
            self.economic_fallbacks += 1
            return np.zeros(n_node), np.zeros(n_node)
        return st.node, st.multiplier if self.economic == "rotated" else np.zeros(n_node)

    def steady_state(self, speed: float, dist: np.ndarray) -> SteadyState:
        """The economic steady state under the constant disturbance ``dist`` at ``speed`` (warm-started from the
        last one; ``economic`` only)."""
        speed = round(float(speed), 4)
        self._transcription(speed)
        if speed not in self._steady_solvers:
            raise ValueError("steady_state needs economic=True (and the config's terminal cost)")
        st = self._steady_solvers[speed](dist, self._steady.get(speed))
        if st.success:
            self._steady[speed] = st
        return st

    def _cold_guess(self, tr: ModelTranscription, gain: np.ndarray, node0: np.ndarray, dist: np.ndarray) -> np.ndarray:
        """The clipped LQR simulated on the NLP's own periods (with the disturbances ``dist``, (n_dist,))."""
        problem, m = tr.problem, self.model
        tx = m.state_scale(self.params, problem.speed)
        nodes, acts = [np.asarray(node0, float)], []
        for k in range(problem.n_steps):
            a = np.clip(-(gain @ (nodes[-1][: m.n_state] / tx)) / self._scale, -1.0, 1.0)
            acts.append(a)
            period = tr.env_period if k == 0 else tr.ramp_step
            nodes.append(np.array(period(nodes[-1], a, dist)[0]).ravel())
        return tr.pack(np.array(nodes), np.array(acts))

    def _estimate(self, tr: ModelTranscription, speed: float, node0: np.ndarray) -> np.ndarray:
        """The disturbance estimate d̂ (n_dist,) at ``node0``: the last estimate corrected by one Gauss-Newton step
        on the last period's prediction error, min ‖node0 − F(node, a, d̂ + Δ)‖ over Δ (F the env's period on the
        model; a disturbance held over one period is recovered in one step up to the model's curvature in it). An
        error of ``warm_match`` or more (an unknown kick, another episode's state) leaves the estimate as it was."""
        nd = self.model.disturbances.size
        previous = self._previous.get(speed)
        if previous is None:
            return np.zeros(nd)
        node, a, d = previous
        error = node0 - np.array(tr.env_period(node, a, d)[0]).ravel()
        if not np.max(np.abs(error)) < self.config.warm_match:
            return d
        if speed not in self._dist_jacobians:
            s, u, dd = (ca.MX.sym(k, n) for k, n in (("s", tr.problem.n_node), ("a", tr.problem.n_act), ("d", nd)))
            jac = ca.jacobian(tr.env_period(s, u, dd)[0], dd)
            self._dist_jacobians[speed] = ca.Function("dist_jacobian", [s, u, dd], [jac])
        jac = np.array(self._dist_jacobians[speed](node, a, d))
        return d + np.linalg.lstsq(jac, error, rcond=None)[0]

    def act(self, x: np.ndarray, speed: float, applied: np.ndarray | None = None) -> np.ndarray:
        """Env action (n_act,) from the physical state ``x`` (and applied inputs) at ``speed``."""
        speed = round(float(speed), 4)
        tr, gain = self._transcription(speed)
        applied = np.zeros(self.model.n_input) if applied is None else np.nan_to_num(np.asarray(applied, float))
        node0 = tr.problem.node(x, applied)
        d_hat = np.zeros(self.model.disturbances.size)
        if self.estimate_disturbances:
            d_hat = self._estimate(tr, speed, node0)
            self.estimates.append(d_hat)
        dist = np.tile(d_hat, (tr.problem.n_steps, 1))
        if self.known_disturbances is not None:
            rows = np.minimum(self._step + np.arange(tr.problem.n_steps), len(self.known_disturbances) - 1)
            dist = self.known_disturbances[rows]
        weights = None
        if self.episode_steps is not None:  # the periods past the episode's end cost ~nothing, nor does its end
            left = self.episode_steps - self._step
            h = tr.problem.n_steps
            weights = np.append(np.where(np.arange(h) < left, 1.0, 1e-6), 1.0 if left > h else 0.0)
        if self.known_disturbances is not None or self.episode_steps is not None:
            self._step += 1
        target = None
        if tr.problem.terminal_target:  # about the steady state of the disturbance the plan ends with
            st = self.steady_state(speed, dist[-1])
            self.targets.append(st)
            target = self._terminal_target(st, tr.problem.n_node)
        plan = self._plans.get(speed)
        lam_w = lam_g = None
        if plan is not None and np.max(np.abs(plan[0][1] - node0)) < self.config.warm_match:
            nodes, acts, lam_w, lam_g = plan
            if tr.problem.dt == self.config.dt:  # the plan's later steps are env steps: shift it by one
                nodes, acts = np.vstack([nodes[1:], nodes[-1:]]), np.vstack([acts[1:], acts[-1:]])
            w0 = tr.pack(nodes, acts)
        else:
            w0 = self._cold_guess(tr, gain, node0, d_hat)
        t0, c0 = time.perf_counter(), time.thread_time()
        sol = tr.solve(node0, w0, dist, lam_w, lam_g, target, weights)
        self.solve_times.append(time.perf_counter() - t0)
        self.solve_cpu.append(time.thread_time() - c0)
        self.iterations.append(sol.iterations)
        if not (np.all(np.isfinite(sol.actions)) and (sol.success or max(sol.violation.values()) < 1e-6)):
            self.failures += 1
            self.failure_status.append(sol.status)
            self._plans.pop(speed, None)
            action = np.clip(tr.unpack(w0, node0)[1][0], -1.0, 1.0)  # the guess's first action
        else:
            self._plans[speed] = (sol.nodes, sol.actions, sol.lam_w, sol.lam_g)
            action = np.clip(sol.actions[0], -1.0, 1.0)
        if self.estimate_disturbances:
            self._previous[speed] = (node0, action, d_hat)
        return action

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """SB3-style: (action float32, state) for one observation or a batch. Without ``estimate_disturbances`` the
        state is None. With it (``stateful``) the state is each row's estimator memory (:attr:`state_size` values:
        the last node, env action and disturbance estimate; NaN: none yet), as SB3's recurrent policies: pass it
        back with ``episode_start`` and interleaved episodes keep their own estimates; ``state=None`` uses the
        policy's own memory (one episode at a time, as :func:`towfish_env.control.optimum.model_rollout` runs)."""
        obs, single = self.model.observation_batch(observation)
        x, speed, applied = self.model.decode_obs(self.params, self.limits, obs)
        starts = np.zeros(len(obs), dtype=bool) if episode_start is None else np.asarray(episode_start, bool)
        starts = np.broadcast_to(starts.reshape(-1), (len(obs),))
        if np.any(starts):
            self._plans.clear()
            self._previous.clear()
            self._steady.clear()
            self._step = 0
        memory = None
        if self.stateful and state is not None:
            memory = np.asarray(state, float).reshape(len(obs), self.state_size)
        actions, states = [], []
        for i, (xi, vi, ai) in enumerate(zip(x, speed, applied, strict=True)):
            key = round(float(vi), 4)
            if memory is not None:  # this row's own memory, not the last row's
                self._previous.pop(key, None)
                if not starts[i] and np.all(np.isfinite(memory[i])):
                    nn = self.state_size - self.n_act - self.model.disturbances.size
                    parts = np.split(memory[i], [nn, nn + self.n_act])
                    self._previous[key] = (parts[0], parts[1], parts[2])
            actions.append(self.act(xi, vi, ai))
            if self.stateful:
                kept = self._previous.get(key)
                states.append(np.full(self.state_size, np.nan) if kept is None else np.concatenate(kept))
        out = np.stack(actions).astype(np.float32)
        if not self.stateful:
            return (out[0] if single else out), None
        st = np.stack(states)
        return (out[0] if single else out), (st[0] if single else st)

    def reset_episodes(self) -> None:
        """Forget the warm starts and the disturbance estimate (the episode loop calls this before a batch of
        episodes)."""
        self._plans.clear()
        self._previous.clear()
        self._steady.clear()
        self._step = 0

    def reset_stats(self) -> None:
        """Zero the solve statistics (``failures`` per episode: call it before each)."""
        self.solve_times.clear()
        self.solve_cpu.clear()
        self.iterations.clear()
        self.failures = 0
        self.failure_status.clear()
        self.estimates.clear()
        self.targets.clear()
        self.economic_fallbacks = 0
