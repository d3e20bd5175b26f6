"""Measurements of trim, integral action and anti-windup on the biased TowFish-v1 (docs/trim.md).

Plain functions on one episode each (short episodes: the machine is shared): the steady state a
controller ends in under an asymmetry, the fin-limit hits under kicks, and the pitch overshoot of
a saturating start against the unsaturated linear closed loop with the same gains.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

import towfish_env  # noqa: F401  (registers the envs)
from towfish_env.control.lqi import LQIPolicy
from towfish_env.control.lqr_design import fin_state_model, van_loan
from towfish_env.envs.towfish_v1 import v1_limits, v1_params
from towfish_env.physics import dynamics

ENV_ID = "TowFish-v1"


def run_episode(
    policy: Any,
    speed: float,
    actuators: str,
    steps: int,
    seed: int = 0,
    pitch_deg: float = 0.0,
    kick_rate: float = 0.0,
    **env_kwargs: Any,
) -> dict[str, np.ndarray]:
    """One episode of ``policy`` (SB3 ``predict``; a stateful one gets its state back each step)
    from θ0 = ``pitch_deg`` at rest, ``steps`` control periods. Traces in physical units:
    ``theta_deg``, ``depth_m``, ``fin_deg`` (reported fin angle), ``fin_limited`` (at the angle limit), ``saturated``
    (any limit hit in the env, or the LQI's command cut to the limits),
    ``force_N``, ``r1_m``; ``steps`` run (fewer if the episode ended)."""
    env = gym.make(ENV_ID, speed=speed, actuators=actuators, kick_rate=kick_rate, max_episode_steps=steps, **env_kwargs)
    fin_max = env.unwrapped.limits.fin_max_deg
    length = env.unwrapped.params.length
    # A fixed start (the pitch option draws θ0 ~ U(−a, a)): θ0 exactly, at rest, through the state.
    state = np.zeros(dynamics.N_STATE)
    state[1] = math.radians(pitch_deg)
    obs, _ = env.reset(seed=seed, options={"state": state.tolist(), "speed": speed})
    stateful = bool(getattr(policy, "stateful", False))
    if hasattr(policy, "reset_episodes"):
        policy.reset_episodes()
    pstate, start = None, True
    keys = ("theta_deg", "depth_m", "fin_deg", "fin_limited", "saturated", "force_N", "r1_m")
    out: dict[str, list] = {k: [] for k in keys}
    for _ in range(steps):
        if stateful:
            action, pstate = policy.predict(obs, state=pstate, episode_start=np.array([start]))
            start = False
        else:
            action = policy.predict(obs)[0]
        obs, _, terminated, truncated, info = env.step(action)
        out["theta_deg"].append(math.degrees(float(obs[1])))
        out["depth_m"].append(float(obs[0]) * length)
        out["fin_deg"].append(float(obs[7]) * fin_max)
        out["fin_limited"].append(bool(info["fin_saturated"]))
        cut = bool(np.any(getattr(policy, "last_saturated", False)))  # the LQI cuts its own command
        out["saturated"].append(
            cut or bool(info["fin_saturated"] or info["fin_rate_limited"] or info["force_saturated"])
        )
        out["force_N"].append(float(info["u_mbar_N"]))
        out["r1_m"].append(float(info["r1_m"]))
        if terminated or truncated:
            break
    env.close()
    traces = {k: np.asarray(v) for k, v in out.items()}
    traces["steps"] = np.asarray(len(out["theta_deg"]))
    return traces


def steady_state(traces: dict[str, np.ndarray], tail: float = 0.2) -> dict[str, float]:
    """Means over the last ``tail`` of an episode: pitch (deg), depth (m), |fin| (deg), force (N)."""
    n = int(traces["steps"])
    sl = slice(n - max(1, int(tail * n)), n)
    return {
        "theta_deg": float(np.mean(traces["theta_deg"][sl])),
        "depth_m": float(np.mean(traces["depth_m"][sl])),
        "abs_fin_deg": float(np.mean(np.abs(traces["fin_deg"][sl]))),
        "force_N": float(np.mean(traces["force_N"][sl])),
    }


def overshoot_deg(theta_deg: np.ndarray, theta0_deg: float) -> float:
    """Peak excursion past zero on the far side of a start θ0 (deg, ≥ 0)."""
    return float(max(0.0, np.max(-np.sign(theta0_deg) * np.asarray(theta_deg))))


def linear_lqi_response(policy: LQIPolicy, speed: float, pitch_deg: float, steps: int) -> np.ndarray:
    """θ (deg) of the LQI's gains closed on the linearization (the design model, no limits, no
    saturation), sampled at the control period, integrators updated as the policy does."""
    params = policy.params
    a, b = dynamics.linearize(params, speed)
    cols = policy.cols
    if policy.fin_state:
        a_z, b_z = fin_state_model(a, b, cols)
    else:
        a_z, b_z = a, b[:, list(cols)]
    n, m = b_z.shape
    ad, bd, *_ = van_loan(a_z, b_z, np.zeros((n, n)), np.eye(m), policy.dt)
    gain = policy.gains(np.array([speed]))[0]
    z = np.zeros(n)
    z[1] = math.radians(pitch_deg)
    xi = np.zeros(len(policy.outputs))
    theta = []
    for _ in range(steps):
        u = -gain @ np.concatenate([z, xi])
        xi = xi + policy.dt * z[list(policy.outputs)]
        z = ad @ z + bd @ u
        theta.append(math.degrees(z[1]))
    return np.asarray(theta)


def lqi(actuators: str, anti_windup: str = "back-calculation") -> LQIPolicy:
    """The LQI designed on the nominal TowFish-v1 for its default limits."""
    return LQIPolicy(actuators, anti_windup, params=v1_params(), limits=v1_limits())


# ------------------------------------------------------------------------------------------------
# The goals of docs/trim.md: `python -m towfish_agents.paper.trim_study [--quick]` prints its tables.
# ------------------------------------------------------------------------------------------------

GOAL_SPEEDS = (0.5, 1.0, 2.0, 3.0)


def _biases() -> dict[str, dict[str, float]]:
    from towfish_env.envs.towfish_v1 import BIAS_RANGES

    each = {f"{k}=+{hi:g}": {k: hi} for k, (_, hi) in BIAS_RANGES.items()}
    each.update({f"{k}={lo:g}": {k: lo} for k, (lo, _) in BIAS_RANGES.items()})
    each["combined (+)"] = {k: hi for k, (_, hi) in BIAS_RANGES.items()}
    return each


def steady_table(steps: int, learned: tuple[str, ...] = ()) -> list[str]:
    """Steady pitch/depth error of the static LQR and the LQI under each documented bias.

    ``learned``: policy specs (``pretrained:<name>``, a run folder) of learned agents to add as columns,
    on their own actuator set (instead of the fins-only LQI column).
    """
    from towfish_env.control.lqr import LQRPolicy

    params, limits = v1_params(), v1_limits()
    pols = {
        "LQR both": (LQRPolicy("both", "lowgain", params, limits), "both"),
        "LQI both": (lqi("both"), "both"),
    }
    if learned:
        from towfish_agents.evaluation.specs import resolve_policy

        for spec in learned:
            pol = resolve_policy(spec)
            pols[spec] = (pol, pol.actuators)
    else:
        pols["LQI fins"] = (lqi("fins"), "fins")
    rows = [
        "| bias | V̄ (m/s) | " + " | ".join(f"{n}: θ (deg), b3 (cm), mean abs fin (deg)" for n in pols) + " |",
        "|---|---|" + "---|" * len(pols),
    ]
    worst = {n: [0.0, 0.0] for n in pols}
    for name, bias in _biases().items():
        for v in GOAL_SPEEDS:
            cells = []
            for label, (pol, act) in pols.items():
                s = steady_state(run_episode(pol, v, act, steps, **bias))
                cells.append(f"{s['theta_deg']:+.3f}, {100 * s['depth_m']:+.2f}, {s['abs_fin_deg']:.2f}")
                worst[label][0] = max(worst[label][0], abs(s["theta_deg"]))
                worst[label][1] = max(worst[label][1], abs(s["depth_m"]))
            rows.append(f"| {name} | {v} | " + " | ".join(cells) + " |")
    rows.append("")
    rows += [f"- worst |θ| {w[0]:.3f} deg, worst |b3| {100 * w[1]:.2f} cm: {n}" for n, w in worst.items()]
    return rows


def kick_table(
    steps: int,
    seeds: int,
    kick_rate: float,
    kick_std: float,
    speeds: tuple[float, ...] = GOAL_SPEEDS,
    cg_offset_x: float | None = None,
) -> list[str]:
    """Fin-limit hits under kicks with a CG offset (default the largest documented): fins-only LQI
    against both-actuator LQI."""
    from towfish_env.envs.towfish_v1 import BIAS_RANGES

    cg = BIAS_RANGES["cg_offset_x"][1] if cg_offset_x is None else float(cg_offset_x)
    pf, pb = lqi("fins"), lqi("both")
    rows = [
        "| V̄ (m/s) | fins-only LQI: fin-limit steps, mean abs fin (deg) "
        "| both LQI: fin-limit steps, mean abs fin (deg) | ratio |",
        "|---|---|---|---|",
    ]
    for v in speeds:
        res = []
        for pol, act in ((pf, "fins"), (pb, "both")):
            hits, fins = 0, []
            for i in range(seeds):
                tr = run_episode(
                    pol, v, act, steps, seed=50000 + i, kick_rate=kick_rate, kick_std_deg_s=kick_std, cg_offset_x=cg
                )
                hits += int(tr["fin_limited"].sum())
                fins.append(float(np.mean(np.abs(tr["fin_deg"]))))
            res.append((hits, float(np.mean(fins))))
        ratio = "n/a" if res[0][0] == 0 else f"{res[1][0] / res[0][0]:.2f}"
        rows.append(f"| {v} | {res[0][0]}, {res[0][1]:.2f} | {res[1][0]}, {res[1][1]:.2f} | {ratio} |")
    return rows


def windup_table(steps: int, pitch_deg: float = 20.0) -> list[str]:
    """Peak overshoot after a saturating start: plain integrator, back-calculation, linear loop."""
    rows = [
        "| actuators | V̄ (m/s) | linear (deg) | plain: overshoot (deg), ×linear, saturated steps | "
        "back-calculation: overshoot (deg), ×linear, saturated steps |",
        "|---|---|---|---|---|",
    ]
    for act in ("both", "fins", "mass"):
        plain, aw = lqi(act, "none"), lqi(act)
        for v in GOAL_SPEEDS:
            lin = overshoot_deg(linear_lqi_response(aw, v, pitch_deg, steps), pitch_deg)
            cells = []
            for pol in (plain, aw):
                tr = run_episode(pol, v, act, steps, pitch_deg=pitch_deg)
                os_ = overshoot_deg(tr["theta_deg"], pitch_deg)
                cells.append(f"{os_:.2f}, {os_ / lin:.2f}, {int(tr['saturated'].sum())}")
            rows.append(f"| {act} | {v} | {lin:.2f} | " + " | ".join(cells) + " |")
    return rows


def weight_table(steps: int = 1200, weights: tuple[float, ...] = (0.001, 300.0, 1000.0, 3000.0)) -> list[str]:
    """The integral weight's trade: linear-loop overshoot from 20° and time to |θ| < 0.05° (both actuators)."""
    rows = ["| integral weight | V̄ (m/s) | linear overshoot from 20° (deg) | time to stay within 0.05° (s) |"]
    rows.append("|---|---|---|---|")
    for w in weights:
        pol = LQIPolicy("both", params=v1_params(), limits=v1_limits(), integral_weight=w, speeds=(0.5, 1.0, 2.0, 3.0))
        for v in (0.5, 3.0):
            theta = linear_lqi_response(pol, v, 20.0, steps)
            outside = np.flatnonzero(np.abs(theta) > 0.05)
            settle = (outside[-1] + 1) * pol.dt if outside.size else 0.0
            rows.append(f"| {w:g} | {v} | {overshoot_deg(theta, 20.0):.2f} | {settle:.1f} |")
    return rows


def offset_free_table(speeds: tuple[float, ...], cases: tuple[str, ...], actuators: str = "both") -> list[str]:
    """J / J* of the MPC, the offset-free MPC and the LQI on suite_v5_bias's deterministic cases.

    J* is the clairvoyant optimum of the biased episode (:func:`towfish_env.control.optimum.solve_episode`,
    the bias known, replayed in the env); the controllers are designed on the symmetric fish.
    Rows are printed as they finish (a case costs minutes: J* is a 600-step NLP).
    """
    from towfish_agents.evaluation.scenarios import load_suite
    from towfish_env.control import optimum
    from towfish_env.control.mpc import MPCPolicy
    from towfish_env.control.mpc_offset_free import OffsetFreeMPCPolicy

    suite = load_suite("suite_v5_bias")
    params, limits = v1_params(), v1_limits()
    pols = {
        "MPC": MPCPolicy(actuators, params, limits),
        "offset-free MPC": OffsetFreeMPCPolicy(actuators, params, limits),
        "offset-free MPC, economic target": OffsetFreeMPCPolicy(actuators, params, limits, target_cost="economic"),
        "LQI (aw)": lqi(actuators),
    }
    head = [
        "| case | V̄ (m/s) | J* | J_relax | "
        + " | ".join(f"{n}: J/J*" for n in pols)
        + " | offset-free end: θ (deg), b3 (cm) |",
        "|---|---|---|---|" + "---|" * len(pols) + "---|",
    ]
    print("\n".join(head), flush=True)
    rows = list(head)
    for v in speeds:
        for sc in suite.scenarios(v, only=list(cases)):
            ep = optimum.Episode(
                speed=v, actuators=actuators, env_kwargs=dict(sc.env_kwargs), reset_options=dict(sc.reset_options),
                seed=sc.seeds[0], label=f"{sc.id} at {v} m/s", env_id=sc.env_id,
            )  # fmt: skip
            best = optimum.solve_episode(ep)
            cells, end = [], ""
            for name, pol in pols.items():
                pol.reset_episodes()
                ro = optimum.rollout(ep, pol)
                cells.append(f"{ro.cost / best.j_star:.4f}")
                if name == "offset-free MPC":
                    length = params.length
                    end = f"{math.degrees(ro.nodes[-1, 1]):+.4f}, {100 * ro.nodes[-1, 0] * length:+.3f}"
            row = f"| {sc.id} | {v} | {best.j_star:.4g} | {best.j_relax:.4g} | " + " | ".join(cells) + f" | {end} |"
            print(row, flush=True)
            rows.append(row)
    return rows


DIAGNOSIS_VARIANTS = ("economic", "oracle", "fast")
"""Variants of the economic-target MPC in :func:`offset_free_diagnosis`: as shipped; with d̂ starting at the
plant's equivalent disturbance (an oracle: J* knows the bias at t = 0, the estimator must learn it); with a
faster estimator (``fast_scale`` × the disturbance random-walk steps of :class:`EstimatorConfig`)."""


def offset_free_diagnosis(
    pairs: tuple[tuple[str, float], ...],
    cache: str,
    variants: tuple[str, ...] = DIAGNOSIS_VARIANTS,
    fast_scale: float = 100.0,
    actuators: str = "both",
) -> list[str]:
    """J / J* of the economic-target offset-free MPC on (scenario, speed) ``pairs`` of suite_v5_bias, J* read
    from a ``towfish optimum`` cache (never solved or written here): how much of its gap to J* is the
    estimator's transient (the oracle and fast variants) and how much the formulation."""
    import json

    from towfish_agents.evaluation.scenarios import load_suite
    from towfish_env.control import optimum
    from towfish_env.control.mpc_offset_free import EstimatorConfig, OffsetFreeMPCPolicy

    unknown = sorted(set(variants) - set(DIAGNOSIS_VARIANTS))
    if unknown:
        raise ValueError(f"variants {unknown} are not allowed; choose from {DIAGNOSIS_VARIANTS}")
    with open(cache) as fh:
        stars = json.load(fh)
    suite = load_suite("suite_v5_bias")
    params, limits = v1_params(), v1_limits()
    base = EstimatorConfig()
    fast = EstimatorConfig(moment_std=fast_scale * base.moment_std, force_std=fast_scale * base.force_std)
    labels = {"economic": "economic", "oracle": "economic, d̂0 = d", "fast": f"economic, estimator ×{fast_scale:g}"}
    head = [
        "| case | V̄ (m/s) | J* | equivalent d (N·m, N), unspanned | "
        + " | ".join(f"{labels[v]}: J/J*" for v in variants)
        + " |",
        "|---|---|---|---|" + "---|" * len(variants),
    ]
    print("\n".join(head), flush=True)
    rows = list(head)
    for case, v in pairs:
        (sc,) = suite.scenarios(v, only=[case])
        # the key of `towfish optimum`'s cache (towfish_agents.commands.optimum.cache_key, a layer above this one)
        entry = stars.get(f"{suite.name}/{sc.id}/{int(sc.seeds[0])}/{v:g}/{actuators}", {})
        if entry.get("scenario_digest") != sc.digest or "j_star" not in entry:
            raise ValueError(f"{cache} has no J* of {case} at {v} m/s (solve it with towfish optimum)")
        plant = v1_params(**{k: val for k, val in sc.env_kwargs.items() if k in _field_names(params)})
        ep = optimum.Episode(
            speed=v, actuators=actuators, env_kwargs=dict(sc.env_kwargs), reset_options=dict(sc.reset_options),
            seed=sc.seeds[0], label=f"{sc.id} at {v} m/s", env_id=sc.env_id,
        )  # fmt: skip
        probe = OffsetFreeMPCPolicy(actuators, params, limits, target_cost="economic")
        dist, unspanned = probe.equivalent_disturbance(plant, v)
        cells = []
        for name in variants:
            kw = {"initial_disturbance": tuple(dist)} if name == "oracle" else {}
            if name == "fast":
                kw["estimator"] = fast
            pol = OffsetFreeMPCPolicy(actuators, params, limits, target_cost="economic", **kw)
            ro = optimum.rollout(ep, pol)
            cells.append(f"{ro.cost / entry['j_star']:.4f}")
        row = (
            f"| {case} | {v} | {entry['j_star']:.4g} | {dist[0]:+.2f}, {dist[1]:+.2f}, {unspanned:.1e} | "
            + " | ".join(cells)
            + " |"
        )
        print(row, flush=True)
        rows.append(row)
    return rows


def cost_timeline(
    case: str, speed: float, actions_file: str | None = None, every_s: float = 10.0, actuators: str = "both"
) -> list[str]:
    """Where the economic-target MPC's J exceeds J* on one suite_v5_bias case: the cumulative cost of both
    every ``every_s`` seconds, and the pitch, depth and moving-mass force each holds at the end.

    J* is solved here (lowgain warm start, as the suite's cache) unless ``actions_file`` (.npz with
    ``actions``) holds its action sequence; a solved one is saved there when the file does not exist.
    """
    import os

    from towfish_agents.evaluation.scenarios import load_suite
    from towfish_env.control import optimum
    from towfish_env.control.mpc_offset_free import OffsetFreeMPCPolicy

    suite = load_suite("suite_v5_bias")
    (sc,) = suite.scenarios(speed, only=[case])
    ep = optimum.Episode(
        speed=speed, actuators=actuators, env_kwargs=dict(sc.env_kwargs), reset_options=dict(sc.reset_options),
        seed=sc.seeds[0], label=f"{sc.id} at {speed} m/s", env_id=sc.env_id,
    )  # fmt: skip
    if actions_file is not None and os.path.exists(actions_file):
        actions = np.load(actions_file)["actions"]
    else:
        actions = optimum.solve_episode(ep, warm=("lowgain",)).actions
        if actions_file is not None:
            np.savez(actions_file, actions=actions)
    star = optimum.rollout(ep, actions=actions)
    params, limits = v1_params(), v1_limits()
    mpc = optimum.rollout(ep, OffsetFreeMPCPolicy(actuators, params, limits, target_cost="economic"))
    dt = 0.1
    every = max(1, round(every_s / dt))
    rows = [
        f"{case} at {speed} m/s: J* {star.cost:.4g}, economic MPC {mpc.cost:.4g} ({mpc.cost / star.cost:.4f} J*)",
        "",
        "| t (s) | J* so far | economic MPC so far | difference | difference in this interval |",
        "|---|---|---|---|---|",
    ]
    c_star, c_mpc = -np.cumsum(star.rewards), -np.cumsum(mpc.rewards)
    prev = 0.0
    for k in range(every - 1, len(c_star), every):
        diff = c_mpc[k] - c_star[k]
        rows.append(f"| {(k + 1) * dt:.0f} | {c_star[k]:.4f} | {c_mpc[k]:.4f} | {diff:+.4f} | {diff - prev:+.4f} |")
        prev = diff
    tail = slice(-max(1, round(5.0 / dt)), None)
    for name, ro in (("J*", star), ("economic MPC", mpc)):
        theta = np.degrees(ro.nodes[tail, 1]).mean()
        depth = 100 * ro.nodes[tail, 0].mean() * params.length
        force = ro.actions[tail, -1].mean() * limits.force_max
        rows.append(f"- {name}, last 5 s: θ {theta:+.3f} deg, b3 {depth:+.2f} cm, u_m̄ {force:+.1f} N")
    print("\n".join(rows), flush=True)
    return rows


def _field_names(obj: Any) -> set[str]:
    import dataclasses

    return {f.name for f in dataclasses.fields(obj)}


def _pair(text: str) -> tuple[str, float]:
    case, sep, speed = text.partition(":")
    if not sep:
        raise ValueError(f"--pairs takes scenario:speed (e.g. cg_x:0.5), got {text!r}")
    return case, float(speed)


def _pair_arg(text: str) -> tuple[str, float]:
    import argparse

    try:
        return _pair(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def main(argv: list[str] | None = None) -> int:
    import argparse
    import os
    import time

    parser = argparse.ArgumentParser(description="Measure the trim / integral-action goals of docs/trim.md.")
    parser.add_argument("--steps", type=int, default=600, help="control periods per episode (default 600 = 60 s)")
    parser.add_argument("--seeds", type=int, default=10, help="kick episodes per speed and controller")
    parser.add_argument(
        "--only",
        choices=("steady", "kicks", "windup", "weights", "offset-free", "offset-free-diagnosis", "cost-timeline"),
        default=None,
    )
    parser.add_argument(
        "--pairs",
        nargs="+",
        type=_pair_arg,
        default=[("cg_x", 0.5), ("heavy", 0.5), ("combined", 0.5), ("fin_zero", 3.0)],
        help="scenario:speed pairs of the offset-free diagnosis (J* must be in --optimum-cache)",
    )
    parser.add_argument(
        "--optimum-cache", default="docs/results/suite_v5_bias/optimum_cache.json", help="J* cache (read only)"
    )
    parser.add_argument("--variants", nargs="+", default=list(DIAGNOSIS_VARIANTS), choices=DIAGNOSIS_VARIANTS)
    parser.add_argument("--actions-file", default=None, help="cost-timeline: J* actions (.npz, saved if missing)")
    parser.add_argument("--fast-scale", type=float, default=100.0, help="disturbance noise factor of 'fast'")
    parser.add_argument(
        "--cases",
        nargs="+",
        default=["cg_x", "cg_z", "heavy", "fin_zero", "cm0", "combined"],
        help="suite_v5_bias scenarios of the offset-free table (deterministic ones)",
    )
    parser.add_argument("--kick-std", type=float, default=20.0, help="kick amplitude std (deg/s; rate 0.5/s)")
    parser.add_argument("--speeds", type=float, nargs="+", default=list(GOAL_SPEEDS))
    parser.add_argument(
        "--learned", nargs="+", default=[], help="learned policy specs added to the steady table (e.g. pretrained:NAME)"
    )
    parser.add_argument("--cg", type=float, default=None, help="CG offset (m) of the kick table (default 0.004)")
    args = parser.parse_args(argv)
    t0 = time.time()
    sections = {
        "steady": lambda: steady_table(args.steps, tuple(args.learned)),
        "kicks": lambda: kick_table(args.steps, args.seeds, 0.5, args.kick_std, tuple(args.speeds), args.cg),
        "windup": lambda: windup_table(min(args.steps, 300)),
        "weights": weight_table,
        "offset-free": lambda: offset_free_table(tuple(args.speeds), tuple(args.cases)),
        "offset-free-diagnosis": lambda: offset_free_diagnosis(
            tuple(args.pairs), args.optimum_cache, tuple(args.variants), args.fast_scale
        ),
        "cost-timeline": lambda: cost_timeline(*args.pairs[0], args.actions_file),
    }
    for name, fn in sections.items():
        if args.only == name or (
            args.only is None and not name.startswith("offset-free")
        ):  # J* solves: only on request
            print(f"\n### {name}\n")
            print("\n".join(fn()), flush=True)
    print(f"\n({time.time() - t0:.0f} s wall, load average {os.getloadavg()[0]:.2f})")
    return 0


__all__ = [
    "linear_lqi_response",
    "lqi",
    "main",
    "offset_free_diagnosis",
    "offset_free_table",
    "overshoot_deg",
    "run_episode",
    "steady_state",
]

if __name__ == "__main__":
    raise SystemExit(main())
