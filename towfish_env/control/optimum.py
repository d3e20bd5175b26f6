r"""The clairvoyant optimum J* of a TowFish-v0 episode: open-loop optimal actions, replayed in the env.

An episode is what a seeded ``gym.make("TowFish-v0", ...)`` + ``reset(seed, options)`` produces:
speed, limits, initial state and the kick sequence ΔΩ2_k its ``np_random`` will draw (kicks do
not depend on the actions, so they are drawn here from a copy of the env's generator, exactly as
``TowFishEnv.step`` draws them). Two problems of :mod:`towfish_env.control.transcription` are solved:

* the **relaxation** (``fin_mode="free"``): free sub-step fin paths inside the rate limit. Its
  *global* minimum J_relax is a lower bound on every env trajectory that stays off the rail stops
  and inside the envelope; IPOPT returns a local minimum, so J_relax is a lower bound only if that
  local minimum is global (multi-start from two LQR trajectories and the exact problem's optimum
  makes a lower local minimum unlikely, not impossible).
* the **env problem** with the servo's rate clip rounded at its corners (``fin_mode="smooth"``;
  the exact clip's kinks stall IPOPT), warm-started from the relaxation's fins projected onto env
  commands, then from the LQR rollouts if that start ends more than 1 % above J_relax. Its
  solution is a sequence of env actions; replaying them in ``TowFish-v0`` gives J* = −Σ rewards
  (checked to agree with the NLP objective within 0.5 %). J* is achieved by the env, so it is
  an upper bound on the true optimum, and J_relax ≤ true optimum ≤ J* brackets it.

J* (the replayed value) is what evaluation tables divide by. On kick episodes J* knows the
future: a loose bound, not a target for a causal controller.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np

import towfish_env  # noqa: F401  (registers TowFish-v0)
from towfish_env.control.transcription import ProblemSpec, Solution, Transcription
from towfish_env.physics import dynamics

WARM_VARIANTS = ("lowgain", "clipped")
FEASIBLE_TOL = 1e-6
REPLAY_RTOL = 5e-3


class InfeasibleEpisodeError(ValueError):
    """No trajectory of the episode satisfies the limits; the message names the binding constraint."""


@dataclasses.dataclass(frozen=True)
class Episode:
    """One seeded episode of TowFish-v0 (``max_steps`` None: the registration's 600 steps)."""

    speed: float
    actuators: str = "both"
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    reset_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    seed: int = 0
    max_steps: int | None = None
    label: str = ""
    env_id: str = "TowFish-v0"

    def make_env(self) -> gym.Env:
        extra = {} if self.max_steps is None else {"max_episode_steps": int(self.max_steps)}
        return gym.make(self.env_id, speed=self.speed, actuators=self.actuators, **extra, **self.env_kwargs)

    def name(self) -> str:
        return self.label or f"speed={self.speed} seed={self.seed} options={self.reset_options}"


@dataclasses.dataclass
class EpisodeData:
    """The episode as an optimal-control problem: spec, initial node [x̃0, δ0], kicks (rad/s)."""

    spec: ProblemSpec
    node0: np.ndarray
    jumps: np.ndarray


def episode_data(episode: Episode, fin_mode: str = "exact") -> EpisodeData:
    """Build the env, reset it as the episode does, and read off limits, x0 and the kick sequence."""
    env = episode.make_env()
    env.reset(seed=episode.seed, options=dict(episode.reset_options))
    raw = env.unwrapped
    n_steps = int(env.spec.max_episode_steps)
    rng = copy.deepcopy(raw.np_random)  # the env's stream, consumed below as step() consumes it
    jumps = np.zeros(n_steps)
    if raw.disturbances.kick_rate > 0.0:
        lam = raw.disturbances.kick_rate * raw.dt
        for k in range(n_steps):
            count = int(rng.poisson(lam))
            if count:
                draws = rng.normal(0.0, raw.disturbances.kick_std_deg_s, size=count)
                jumps[k] = math.radians(float(draws.sum()))
    x0 = np.array(raw.state if hasattr(type(raw), "state") else raw._state[0], dtype=float)
    envelope = tuple(float(v) for v in raw.observation_space.high[: dynamics.N_STATE])
    spec = ProblemSpec(
        params=raw.params,
        limits=raw.limits,
        speed=float(raw.speed),
        n_steps=n_steps,
        actuators=raw.actuators,
        dt=raw.dt,
        n_substeps=raw.n_substeps,
        q_diag=tuple(float(v) for v in raw.q_diag),
        r_diag=tuple(float(v) for v in raw.r_diag),
        envelope=envelope,
        fin_mode=fin_mode,
    )
    env.close()
    node0 = np.append(x0 * dynamics.state_scale(raw.params, spec.speed), 0.0)
    _check_initial_state(episode, spec, x0)
    return EpisodeData(spec, node0, jumps)


def _check_initial_state(episode: Episode, spec: ProblemSpec, x0: np.ndarray) -> None:
    rail = spec.limits.rail_max
    if rail is not None and abs(x0[5]) >= rail * (1.0 - spec.rail_margin):
        raise InfeasibleEpisodeError(
            f"episode {episode.name()}: infeasible, binding constraint 'rail': the initial mass position "
            f"r1={x0[5]} m is on or past the stops' margin ±{rail * (1.0 - spec.rail_margin)} m"
        )


@dataclasses.dataclass
class Rollout:
    """An env episode: nodes from the observations (N+1, 8), env actions (N, n_act), J = −Σ r."""

    nodes: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool
    rail_hits: int
    rate_limited: int

    @property
    def cost(self) -> float:
        return float(-np.sum(self.rewards))


def rollout(episode: Episode, policy=None, actions: np.ndarray | None = None) -> Rollout:
    """Run the episode in TowFish-v0 with ``policy.predict`` or a fixed action sequence."""
    env = episode.make_env()
    obs, _ = env.reset(seed=episode.seed, options=dict(episode.reset_options))
    fin_max = env.unwrapped.fin_max
    nodes, acts, rewards = [], [], []
    hits = rate = 0
    terminated = truncated = False
    k = 0
    while not (terminated or truncated):
        nodes.append(np.append(obs[: dynamics.N_STATE].astype(float), float(obs[7]) * fin_max))
        if actions is not None:
            a = np.asarray(actions[k], dtype=float)  # float64: the env applies it unrounded
        else:
            a = policy.predict(obs, deterministic=True)[0]
        obs, reward, terminated, truncated, info = env.step(a)
        acts.append(np.asarray(a, dtype=float).reshape(-1))
        rewards.append(reward)
        hits += bool(info["rail_stop"])
        rate += bool(info["fin_rate_limited"])
        k += 1
    nodes.append(np.append(obs[: dynamics.N_STATE].astype(float), float(obs[7]) * fin_max))
    env.close()
    return Rollout(np.array(nodes), np.array(acts), np.array(rewards), bool(terminated), hits, rate)


def fin_paths(node_fins: np.ndarray, commands: np.ndarray, spec: ProblemSpec) -> np.ndarray:
    """Sub-step fin angles the env's servo (no lag) produces: δ_j = δ0 + clip(c − δ0, ±j·step)."""
    j = np.arange(1, spec.n_substeps + 1)[None, :]
    move = np.clip((commands - node_fins)[:, None], -j * spec.fin_step, j * spec.fin_step)
    return node_fins[:, None] + move


def guess_from_rollout(tr: Transcription, ro: Rollout) -> np.ndarray:
    """Decision vector from an env rollout (padded with its last node if it ended early)."""
    spec = tr.spec
    n = spec.n_steps
    nodes = np.vstack([ro.nodes, np.repeat(ro.nodes[-1:], n + 1 - len(ro.nodes), axis=0)])
    acts = np.vstack([ro.actions, np.zeros((n - len(ro.actions), spec.n_act))])
    fins = None
    if spec.fin_mode == "free":
        cmds = spec.fin_max * acts[:, 0] if spec.uses_fins else np.zeros(n)
        fins = fin_paths(nodes[:-1, dynamics.N_STATE], cmds, spec) if spec.uses_fins else np.zeros((n, spec.n_substeps))
    return tr.pack(nodes, acts, fins)


@dataclasses.dataclass
class OptimumResult:
    """J* (replayed), the relaxation's lower bound, and how they were found."""

    episode: Episode
    j_star: float
    j_nlp: float
    j_relax: float | None
    actions: np.ndarray
    nodes: np.ndarray
    solve_time: float
    iterations: int
    starts: dict[str, float]
    active: dict[str, float]

    @property
    def gap(self) -> float | None:
        """(J* − J_relax) / J*: how tight the bracket around the true optimum is."""
        return None if self.j_relax is None else (self.j_star - self.j_relax) / self.j_star


_TRANSCRIPTIONS: dict[ProblemSpec, Transcription] = {}


def transcription(spec: ProblemSpec) -> Transcription:
    """The NLP of ``spec`` (cached: building and expanding it costs more than a warm solve)."""
    if spec not in _TRANSCRIPTIONS:
        _TRANSCRIPTIONS[spec] = Transcription(spec)
    return _TRANSCRIPTIONS[spec]


def _feasible(sol: Solution) -> bool:
    return max(sol.violation.values()) <= FEASIBLE_TOL and np.isfinite(sol.objective)


def active_fractions(spec: ProblemSpec, nodes: np.ndarray, actions: np.ndarray) -> dict[str, float]:
    """Fraction of steps on which each limit is active along a trajectory (1e-4 relative)."""
    tol = 1e-4
    out = {}
    if spec.uses_fins:
        delta = nodes[:, dynamics.N_STATE]
        out["fin"] = float(np.mean(np.abs(delta[1:]) >= spec.fin_max * (1 - tol)))
        if math.isfinite(spec.fin_step):
            out["fin_rate"] = float(np.mean(np.abs(np.diff(delta)) >= spec.fin_step * spec.n_substeps * (1 - tol)))
    if spec.uses_mass:
        out["force"] = float(np.mean(np.abs(actions[:, -1]) >= 1 - tol))
        if spec.limits.rail_max is not None:
            r1 = nodes[1:, 5] * spec.params.length
            out["rail"] = float(np.mean(np.abs(r1) >= spec.limits.rail_max * (1 - spec.rail_margin) * (1 - tol)))
    return out


def solve_episode(
    episode: Episode, warm: tuple[str, ...] = WARM_VARIANTS, relax: bool = True, check_replay: bool = True
) -> OptimumResult:
    """J* of ``episode``: the relaxation from each LQR start, then the env problem from the best.

    Raises :class:`InfeasibleEpisodeError` naming the episode and the binding constraint if no
    start converges to a point inside the limits.
    """
    from towfish_env.control.lqr import LQRPolicy

    data = episode_data(episode, "smooth")
    spec = data.spec
    rollouts = {}
    for variant in warm:
        policy = LQRPolicy(spec.actuators, variant, spec.params, spec.limits, dt=spec.dt)
        rollouts[variant] = rollout(episode, policy)
    total_time, iters = 0.0, 0
    starts: dict[str, float] = {}
    failures: list[Solution] = []
    guesses: list[tuple[str, Rollout]] = []
    j_relax = None
    if relax:
        free = transcription(dataclasses.replace(spec, fin_mode="free", rail_margin=0.0))
        relaxed = []
        for variant, ro in rollouts.items():
            sol = free.solve(data.node0, guess_from_rollout(free, ro), data.jumps)
            total_time += sol.solve_time
            iters += sol.iterations
            if _feasible(sol):
                relaxed.append(sol)
                starts[f"relax<-{variant}"] = sol.objective
            else:
                failures.append(sol)
        if relaxed:
            best_relax = min(relaxed, key=lambda sol: sol.objective)
            j_relax = best_relax.objective
            acts = best_relax.actions.copy()
            if spec.uses_fins:  # command the fin angle the relaxation reaches at the end of each step
                acts[:, 0] = np.clip(best_relax.nodes[1:, dynamics.N_STATE] / spec.fin_max, -1.0, 1.0)
            guesses.append(("relax", rollout(episode, actions=acts)))
    guesses.extend(rollouts.items())
    exact = transcription(spec)
    best = None
    for name, ro in guesses:
        sol = exact.solve(data.node0, guess_from_rollout(exact, ro), data.jumps)
        total_time += sol.solve_time
        iters += sol.iterations
        if _feasible(sol):
            starts[f"env<-{name}"] = sol.objective
            if best is None or sol.objective < best.objective:
                best = sol
            if name == "relax" and j_relax is not None and sol.objective <= j_relax * (1.0 + 0.01):
                break  # within 1 % of the relaxation: no other start can gain more than that
        else:
            failures.append(sol)
    if best is None:
        worst = max(failures, key=lambda sol: max(sol.violation.values()))
        group = max(worst.violation, key=worst.violation.get)
        raise InfeasibleEpisodeError(
            f"episode {episode.name()}: no start converged inside the limits (IPOPT: {worst.status}); "
            f"binding constraint {group!r} (violation {worst.violation[group]:.3g}; all: "
            f"{ {k: round(v, 6) for k, v in worst.violation.items()} })"
        )
    j_star = best.objective
    if check_replay:
        ro = rollout(episode, actions=best.actions)
        j_star = ro.cost
        if ro.terminated or ro.rail_hits or abs(ro.cost - best.objective) > REPLAY_RTOL * abs(best.objective):
            raise RuntimeError(
                f"episode {episode.name()}: replaying the optimal actions gives J={ro.cost:.6g} "
                f"(terminated={ro.terminated}, rail hits={ro.rail_hits}) but the NLP says {best.objective:.6g}"
            )
    if j_relax is not None:
        j_relax = min(j_relax, j_star)  # a relaxation start ending above J* was not its minimum
    return OptimumResult(
        episode=episode,
        j_star=j_star,
        j_nlp=best.objective,
        j_relax=j_relax,
        actions=best.actions,
        nodes=best.nodes,
        solve_time=total_time,
        iterations=iters,
        starts=starts,
        active=active_fractions(spec, best.nodes, best.actions),
    )


def node_from_state(spec: ProblemSpec, x: np.ndarray, delta: float = 0.0) -> np.ndarray:
    """[x̃, δ] from a physical state (helper for callers that build their own problems)."""
    return np.append(np.asarray(x, float) * dynamics.state_scale(spec.params, spec.speed), delta)


# --- the optimum on any model through the model interface (TowFish3D-v0) ------------------------------------------


@dataclasses.dataclass
class ModelRollout:
    """An episode of a model env: nodes [x̃, δ] (N+1, n_node), env actions (N, n_act), J = −Σ r, stop hits."""

    nodes: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool
    stop_hits: int

    @property
    def cost(self) -> float:
        return float(-np.sum(self.rewards))


def model_problem(episode: Episode, n_substeps: int | None = None) -> tuple[Any, np.ndarray, np.ndarray]:
    """(problem, node0, disturbances (N, n_dist)) of a deterministic episode of an env with a registered model
    (:func:`towfish_env.models.model_for_env`), from the env reset as the episode does. ``n_substeps``: RK4
    sub-steps per period of the NLP (default the env's). Refuses random kicks and state jumps (a ship turn):
    the model's NLP has neither."""
    from towfish_env.control.model_mpc import ModelProblem
    from towfish_env.models import model_for_env

    model = model_for_env(episode.env_id)
    env = episode.make_env()
    env.reset(seed=episode.seed, options=dict(episode.reset_options))
    raw = env.unwrapped
    for name in ("kick_rate", "ship_turn"):
        if getattr(raw, name, 0.0):
            env.close()
            raise ValueError(f"episode {episode.name()}: {name}={getattr(raw, name)!r}; the optimum needs 0 here")
    n_steps = int(env.spec.max_episode_steps)
    problem = ModelProblem(
        model, raw.params, raw.limits, float(raw.speed), n_steps, raw.actuators, dt=float(raw.dt),
        n_substeps=int(raw.n_substeps if n_substeps is None else n_substeps),
    )  # fmt: skip
    dist = raw.disturbance_schedule(n_steps) if model.disturbances.size else np.zeros((n_steps, 0))
    node0 = problem.node(raw._x, np.zeros(model.n_input))
    env.close()
    return problem, node0, dist


def model_rollout(episode: Episode, policy=None, actions: np.ndarray | None = None) -> ModelRollout:
    """Run the episode in its env with ``policy.predict`` or a fixed action sequence (nodes decoded by the model)."""
    from towfish_env.control.model_mpc import ModelProblem
    from towfish_env.models import model_for_env

    model = model_for_env(episode.env_id)
    env = episode.make_env()
    obs, _ = env.reset(seed=episode.seed, options=dict(episode.reset_options))
    raw = env.unwrapped
    problem = ModelProblem(model, raw.params, raw.limits, float(raw.speed), 1, raw.actuators)
    if hasattr(policy, "reset_episodes"):
        policy.reset_episodes()

    def node(o):
        decoded = model.decode_obs(raw.params, raw.limits, o[None])
        return problem.node(decoded.x[0], np.nan_to_num(decoded.applied[0]))

    nodes, acts, rewards = [node(obs)], [], []
    hits, k = 0, 0
    terminated = truncated = False
    while not (terminated or truncated):
        a = np.asarray(actions[k], dtype=float) if actions is not None else policy.predict(obs, deterministic=True)[0]
        obs, reward, terminated, truncated, info = env.step(a)
        acts.append(np.asarray(a, dtype=float).reshape(-1))
        rewards.append(reward)
        hits += any(bool(v) for key, v in info.items() if key.endswith("rail_stop"))
        nodes.append(node(obs))
        k += 1
    env.close()
    return ModelRollout(np.array(nodes), np.array(acts), np.array(rewards), bool(terminated), hits)


def solve_model_episode(
    episode: Episode,
    warm: dict[str, np.ndarray],
    solver_options: dict | None = None,
    n_substeps: int | None = None,
    check_replay: bool = True,
    relax: bool = True,
) -> OptimumResult:
    """J* of a deterministic episode of a model env (TowFish3D-v0) on the env's model through the model interface
    (:class:`~towfish_env.control.model_mpc.ModelTranscription`), from each warm start (``warm``: name -> env
    action sequences (N, n_act), e.g. controllers' episodes, each simulated on the NLP's own periods):

    * ``relax``: the relaxation (``servo_path``: free servo angles at the RK4 stages inside the rate limit) from
      each start; its minimum J_relax is a lower bound on every env trajectory off the stops if IPOPT's local
      minimum is global. Its servo angles at the period ends, commanded in the env, give an env trajectory;
    * the env problem (the servo ramp, corners rounded) from that projection and from each start.

    J* = −Σ r of the best of these replayed in the env (each refused if the replay differs from its NLP's
    objective by more than :data:`REPLAY_RTOL` or touches a stop; the projection's replay is its own). An achieved
    env trajectory: an upper bound on the true optimum, J_relax ≤ optimum ≤ J*. ``n_substeps``: the NLP's RK4
    sub-steps per period (default the env's); the replay is always the env's."""
    from towfish_env.control.model_mpc import ModelTranscription

    problem, node0, dist = model_problem(episode, n_substeps)
    exact = ModelTranscription(problem, solver_options)
    total, iters, starts, failures = 0.0, 0, {}, []
    guesses: dict[str, np.ndarray] = {}
    tried: list[np.ndarray] = []
    for name, acts in warm.items():
        acts = np.asarray(acts, dtype=float).reshape(problem.n_steps, problem.n_act)
        if not any(np.allclose(acts, other, rtol=0.0, atol=1e-6) for other in tried):
            tried.append(acts)  # a start equal to one given already is solved once
            guesses[name] = acts
    candidates: list[tuple[str, np.ndarray, float]] = []  # (name, env actions, NLP objective or nan)
    j_relax = None
    if relax:
        free = ModelTranscription(dataclasses.replace(problem, servo_path=True), solver_options)
        best_relax = None
        for name, acts in guesses.items():
            sol = free.solve(node0, free.pack(exact.rollout(node0, acts, dist), acts), dist)
            total, iters = total + sol.solve_time, iters + sol.iterations
            if _feasible(sol):
                starts[f"relax<-{name}"] = sol.objective
                if best_relax is None or sol.objective < best_relax.objective:
                    best_relax = sol
            else:
                failures.append(sol)
        if best_relax is not None:
            j_relax = best_relax.objective
            candidates.append(("relax (projected)", best_relax.actions, math.nan))
            guesses = {"relax": best_relax.actions, **guesses}
    for name, acts in guesses.items():
        sol = exact.solve(node0, exact.pack(exact.rollout(node0, acts, dist), acts), dist)
        total, iters = total + sol.solve_time, iters + sol.iterations
        if _feasible(sol):
            starts[f"env<-{name}"] = sol.objective
            candidates.append((f"env<-{name}", sol.actions, sol.objective))
            if name == "relax" and sol.objective <= j_relax * (1.0 + 0.01):
                break  # within 1 % of the relaxation: no other start can gain more than that
        else:
            failures.append(sol)
    best = None
    for name, acts, objective in candidates:
        ro = model_rollout(episode, actions=acts)
        off = math.isfinite(objective) and abs(ro.cost - objective) > REPLAY_RTOL * abs(objective) + 1e-9
        if check_replay and (ro.terminated or ro.stop_hits or off):
            starts[f"{name} (replay refused: J={ro.cost:.6g}, NLP {objective:.6g})"] = math.nan
            continue
        starts[f"replay {name}"] = ro.cost
        if best is None or ro.cost < best[2]:
            best = (name, acts, ro.cost, objective)
    if best is None:
        worst = max(failures, key=lambda sol: max(sol.violation.values())) if failures else None
        status = "no start" if worst is None else f"IPOPT: {worst.status}, violations {worst.violation}"
        raise InfeasibleEpisodeError(f"episode {episode.name()}: no start converged inside the limits ({status})")
    name, acts, j_star, j_nlp = best
    nodes = exact.rollout(node0, acts, dist)
    names = [problem.model.inputs.names[c] for c in problem.cols]
    active = {f"{n} limit": float(np.mean(np.abs(acts[:, j]) >= 1 - 1e-4)) for j, n in enumerate(names)}
    return OptimumResult(
        episode=episode, j_star=j_star, j_nlp=j_nlp, j_relax=j_relax, actions=acts, nodes=nodes,
        solve_time=total, iterations=iters, starts=starts, active=active,
    )  # fmt: skip
