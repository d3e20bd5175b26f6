r"""Offset-free MPC: the nonlinear MPC with an integrating disturbance estimate and a steady-state target.

The standard offset-free formulation (Muske & Badgwell, J. Process Control 12, 2002; Pannocchia &
Rawlings, AIChE J. 49, 2003), on the MPC of :mod:`towfish_env.control.mpc`:

* **Disturbance model.** The model of the MPC (the same CasADi evaluation of the physics kernel,
  :func:`towfish_env.physics.casadi_model.step_function` with ``offset_free=True``) carries two
  constant disturbances d = (M_d N·m, Z_d N): a pitching moment on the hull and a net weight at
  the centre of buoyancy, entering through the kernel's own asymmetry terms. They are integrating
  states of the estimator: d_{k+1} = d_k.
* **Estimator.** A steady-state Kalman filter designed on the linearization of the augmented
  model [s; d] (s = [x̃, δS], the env period's step, A = ∂F/∂s, B_d = ∂F/∂d at s = 0, d = 0),
  measurement y = s (the observation), ``scipy.linalg.solve_discrete_are``, current-estimator form
  L = P Cᵀ (C P Cᵀ + R)⁻¹. Each step: ŝ⁻ = F(ŝ, a_prev, d̂) (the nonlinear model), e = y − ŝ⁻,
  [ŝ; d̂] += L e. Stable because (A_aug, C) is detectable: rank [[I − A, −B_d], [C, 0]] = n + 2
  (B_d has full column rank; tested).
* **Target and regulation.** The NLP holds the target s_s, a_s as decision variables with
  s_s = F(s_s, a_s, d̂) and the regulated outputs (θ, and b3 with both actuators) at 0, weighted
  so that the nearest steady state is taken where none holds them at 0; stage and terminal costs
  are cost (3) on the deviations from the target (:mod:`towfish_env.control.transcription`).
  ``target_cost="economic"`` (spec ``mpc:<act>:offset-free-economic``) takes instead the steady
  state cheapest on cost (3) itself: cost (3) charges the steady trim force, so the clairvoyant
  optimum does not hold θ = b3 = 0 exactly, and neither does this target.

With both actuators d has as many entries as there are regulated outputs, so a constant
disturbance of this form is removed without offset. The documented asymmetries of TowFish-v1 are
of this form (a CG offset and C_M0: moments; a net weight: a force at the CB; a fin zero offset:
the planes' lift and its moment) except the fin offset's small drag change; the measurements are
in docs/trim.md. The estimator's state per episode (ŝ, d̂, the previous action) is SB3's recurrent
``state`` (``stateful = True``), so interleaved episodes keep their own estimates.
"""

from __future__ import annotations

import dataclasses
import functools

import casadi as ca
import numpy as np
import scipy.linalg

from towfish_env.control.lqr import observation_batch
from towfish_env.control.mpc import MPCConfig, MPCPolicy
from towfish_env.control.transcription import N_DIST, N_NODE, TARGET_COSTS, ProblemSpec
from towfish_env.physics import casadi_model, dynamics
from towfish_env.physics.parameters import (
    PAPER_Q,
    PAPER_R,
    SPEED_HALF,
    SPEED_MID,
    SPEED_RANGE,
    ActuatorLimits,
    TowFishParams,
)


@dataclasses.dataclass(frozen=True)
class EstimatorConfig:
    """Noise levels of the steady-state Kalman filter (per control period, one place)."""

    state_std: float = 1e-3
    """Process noise on each node entry s = [x̃, δS] (nondimensional, rad)."""
    moment_std: float = 0.5
    """Random-walk step of the pitching-moment estimate (N·m per period); a 4 mm CG offset is 8.4 N·m."""
    force_std: float = 0.25
    """Random-walk step of the net-weight estimate (N per period)."""
    measurement_std: float = 1e-3
    """Measurement noise on each node entry (the observation is exact to float32; this sets the bandwidth)."""


ESTIMATORS: dict[str, EstimatorConfig] = {
    "default": EstimatorConfig(),
    "fast": EstimatorConfig(moment_std=50.0, force_std=25.0),
}
"""Named estimator tunings (spec ``mpc:<act>:offset-free[-economic]:<name>``). ``default``: the disturbance
error's slowest mode decays in 1.2 s at 0.5 m/s but 9.3 s at 3 m/s, where a 1° fin zero offset is a
114 N·m, 114 N disturbance to learn. ``fast``: 100× the random-walk steps, 0.1 s at both speeds (the
state is measured exactly, so the faster estimate costs no noise here; kicks, which the model does not
know, move d̂ more). The measurements are in docs/trim.md."""


def detectable(a_mat: np.ndarray, b_dist: np.ndarray) -> bool:
    """Whether the augmented pair ([[A, B_d], [0, I]], [I, 0]) is detectable:
    rank [[I − A, −B_d], [I, 0]] = n + n_d (Pannocchia & Rawlings 2003, Lemma 1)."""
    n, nd = b_dist.shape
    m = np.block([[np.eye(n) - a_mat, -b_dist], [np.eye(n), np.zeros((n, nd))]])
    return int(np.linalg.matrix_rank(m)) == n + nd


def kalman_gain(a_mat: np.ndarray, b_dist: np.ndarray, q_diag: np.ndarray, r_diag: np.ndarray) -> np.ndarray:
    """Current-estimator steady-state Kalman gain L ((n + n_d) × n) of the augmented model, y = s."""
    n, nd = b_dist.shape
    if not detectable(a_mat, b_dist):
        raise ValueError("the disturbance model is not detectable: rank [[I - A, -B_d], [I, 0]] < n + n_d")
    a_aug = np.block([[a_mat, b_dist], [np.zeros((nd, n)), np.eye(nd)]])
    c_aug = np.hstack([np.eye(n), np.zeros((n, nd))])
    p = scipy.linalg.solve_discrete_are(a_aug.T, c_aug.T, np.diag(q_diag), np.diag(r_diag))
    return p @ c_aug.T @ np.linalg.inv(c_aug @ p @ c_aug.T + np.diag(r_diag))


class OffsetFreeMPCPolicy(MPCPolicy):
    """:class:`~towfish_env.control.mpc.MPCPolicy` with a disturbance estimate and a steady-state target.

    SB3 recurrent ``predict(obs, state, episode_start) -> (action, state)``; ``state`` per row is
    [ŝ (8), d̂ (2), previous action (n_act)].
    """

    stateful = True

    def __init__(
        self,
        actuators: str = "both",
        params: TowFishParams | None = None,
        limits: ActuatorLimits | None = None,
        config: MPCConfig | None = None,
        q: tuple[float, ...] = PAPER_Q,
        r: tuple[float, ...] = PAPER_R,
        estimator: EstimatorConfig | None = None,
        target_weight: float = 1e4,
        target_cost: str = "outputs",
        initial_disturbance: tuple[float, float] | None = None,
    ) -> None:
        super().__init__(actuators, params, limits, config, q, r)
        if target_cost not in TARGET_COSTS:
            raise ValueError(f"target_cost={target_cost!r} is not allowed; choose one of {TARGET_COSTS}")
        self.target_cost = target_cost
        self.name = f"mpc:{actuators}:offset-free" + ("-economic" if target_cost == "economic" else "")
        self.estimator = EstimatorConfig() if estimator is None else estimator
        if not target_weight > 0.0:
            raise ValueError(f"target_weight={target_weight!r} must be > 0")
        self.target_weight = float(target_weight)
        d0 = np.zeros(N_DIST) if initial_disturbance is None else np.asarray(initial_disturbance, dtype=float)
        if d0.shape != (N_DIST,) or not np.all(np.isfinite(d0)):
            raise ValueError(
                f"initial_disturbance must be {N_DIST} finite values (N·m, N), got {initial_disturbance!r}"
            )
        self.initial_disturbance = d0
        """d̂ at every episode start (default 0: the bias unknown; the true disturbance is an oracle diagnostic)."""
        self._state: np.ndarray | None = None
        self.last_estimate: np.ndarray | None = None
        """d̂ (n, 2) after the last call: (pitching moment N·m, net weight N)."""

    @property
    def state_size(self) -> int:
        return N_NODE + N_DIST + self.n_act

    def problem_spec(self, speed: float) -> ProblemSpec:
        base = super().problem_spec(speed)
        weight, cost = self.target_weight, self.target_cost
        return dataclasses.replace(base, offset_free=True, target_weight=weight, target_cost=cost)

    @functools.lru_cache(maxsize=16)  # noqa: B019  (one policy object per run; speeds are few)
    def _filter(self, speed: float) -> tuple[ca.Function, np.ndarray]:
        """(the env period's step F(s, a, d) -> s_next, Kalman gain L) at ``speed``."""
        spec = self.problem_spec(speed)
        f = casadi_model.step_function(
            spec.params,
            spec.limits,
            spec.speed,
            spec.first_dt,
            spec.first_substeps,
            spec.q_diag,
            spec.r_diag,
            spec.fin_mode,
            offset_free=True,
        )  # fmt: skip  (the NLP's first step: the env period)
        s = ca.SX.sym("s", N_NODE)
        a = ca.SX.sym("a", self.n_act)
        d = ca.SX.sym("d", N_DIST)
        cmd = spec.fin_max * a[0] if spec.uses_fins else 0.0
        force = float(spec.limits.force_max) * a[self.n_act - 1] if spec.uses_mass else 0.0
        out = f(s[: dynamics.N_STATE], s[dynamics.N_STATE], cmd, force, 0.0, d, ca.DM.zeros(N_NODE + 1))
        s_next = ca.vertcat(out[0], out[1])
        step = ca.Function("offset_free_step", [s, a, d], [s_next])
        jac = ca.Function("offset_free_jac", [s, a, d], [ca.jacobian(s_next, s), ca.jacobian(s_next, d)])
        a_mat, b_dist = (np.array(m) for m in jac(np.zeros(N_NODE), np.zeros(self.n_act), np.zeros(N_DIST)))
        est = self.estimator
        q_diag = np.array([est.state_std**2] * N_NODE + [est.moment_std**2, est.force_std**2])
        r_diag = np.full(N_NODE, est.measurement_std**2)
        return step, kalman_gain(a_mat, b_dist, q_diag, r_diag)

    def equivalent_disturbance(self, plant: TowFishParams, speed: float) -> tuple[np.ndarray, float]:
        """(d, relative residual): the (M_d N·m, Z_d N) with which the model's env period from rest
        (s = 0, zero action) best matches that of a plant with ``plant``'s asymmetries (least squares,
        Gauss-Newton), and |F_plant − F(d)| / |F_plant − F(0)|, the part of the asymmetry the two
        disturbance channels do not span (0 for a CG offset and a net weight)."""
        spec = self.problem_spec(round(float(speed), 4))
        step, _gain = self._filter(spec.speed)
        f_b = casadi_model.step_function(
            plant, spec.limits, spec.speed, spec.first_dt, spec.first_substeps, spec.q_diag, spec.r_diag, spec.fin_mode
        )
        out = f_b(np.zeros(dynamics.N_STATE), 0.0, 0.0, 0.0, 0.0)
        target = np.append(np.array(out[0]).ravel(), float(out[1]))
        s0, a0 = np.zeros(N_NODE), np.zeros(self.n_act)
        d = ca.SX.sym("d", N_DIST)
        jac = ca.Function("offset_free_jac_d", [d], [ca.jacobian(step(s0, a0, d), d)])
        dist = np.zeros(N_DIST)
        gap0 = np.linalg.norm(target - np.array(step(s0, a0, dist)).ravel())
        for _ in range(4):
            gap = target - np.array(step(s0, a0, dist)).ravel()
            dist = dist + np.linalg.lstsq(np.array(jac(dist)), gap, rcond=None)[0]
        rest = np.linalg.norm(target - np.array(step(s0, a0, dist)).ravel())
        return dist, float(rest / gap0) if gap0 > 0.0 else 0.0

    def _estimate(self, obs: np.ndarray, row: np.ndarray, start: bool) -> np.ndarray:
        """The row's estimator state after measuring ``obs``."""
        y = np.append(np.asarray(obs[:7], dtype=float), float(obs[7]) * self.fin_max)
        if start:
            return np.concatenate([y, self.initial_disturbance, np.zeros(self.n_act)])
        speed = round(float(np.clip(SPEED_MID + SPEED_HALF * float(obs[8]), *SPEED_RANGE)), 4)  # as problem()
        step, gain = self._filter(speed)
        s_hat, d_hat, a_prev = row[:N_NODE], row[N_NODE : N_NODE + N_DIST], row[N_NODE + N_DIST :]
        prior = np.array(step(s_hat, a_prev, d_hat)).ravel()
        update = gain @ (y - prior)
        return np.concatenate([prior + update[:N_NODE], d_hat + update[N_NODE:], a_prev])

    def predict(
        self,
        observation: np.ndarray,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """SB3 recurrent style: (action float32, estimator state) for one observation (9,) or (n, 9)."""
        obs2, single = observation_batch(observation)
        n, k = obs2.shape[0], self.state_size
        if state is not None:
            rows = np.array(state, dtype=float)
            if rows.size != n * k or not np.all(np.isfinite(rows)):
                raise ValueError(f"state must hold {n}×{k} values (ŝ, d̂, previous action), got {state!r}")
            rows = rows.reshape(n, k)
            starts = np.zeros(n, dtype=bool)
        elif self._state is not None and self._state.shape == (n, k):
            rows, starts = self._state.copy(), np.zeros(n, dtype=bool)
        else:
            rows, starts = np.zeros((n, k)), np.ones(n, dtype=bool)
        if episode_start is not None:
            flags = np.asarray(episode_start, dtype=bool).reshape(-1)
            if flags.size != n:
                raise ValueError(f"episode_start must hold {n} flags, got {episode_start!r}")
            starts |= flags
            if np.any(flags):
                self._plans.clear()
        out = np.empty((n, k))
        actions = np.empty((n, self.n_act), dtype=np.float32)
        for i in range(n):
            row = self._estimate(obs2[i], rows[i], bool(starts[i]))
            a = self.act(obs2[i], row[N_NODE : N_NODE + N_DIST])
            row[N_NODE + N_DIST :] = a
            out[i], actions[i] = row, a
        self._state = out
        self.last_estimate = out[:, N_NODE : N_NODE + N_DIST].copy()
        return (actions[0] if single else actions), (out[0] if single else out)

    def reset_episodes(self) -> None:
        super().reset_episodes()
        self._state = None

    def __repr__(self) -> str:
        return f"OffsetFreeMPCPolicy(actuators={self.actuators!r}, horizon={self.config.horizon})"


def disturbance_of(params: TowFishParams, speed: float) -> np.ndarray:
    """(M_d N·m, Z_d N) of ``params``' asymmetries at θ = 0 that the disturbance model represents
    exactly: the CG offset's and C_M0's pitching moments and the net weight (for tests and reports)."""
    p = dynamics.pack_parameters(params)
    q = 0.5 * p[dynamics.P_RHO] * speed * speed * p[dynamics.P_VISCOUS]  # the kernel's q_body
    moment = -p[dynamics.P_HULL_MOMENT_X] + p[dynamics.P_CM0_VOLUME] * q
    return np.array([moment, p[dynamics.P_NET_WEIGHT]])


__all__ = ["EstimatorConfig", "OffsetFreeMPCPolicy", "detectable", "disturbance_of", "kalman_gain"]
