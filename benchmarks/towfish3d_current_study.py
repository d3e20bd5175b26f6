"""Where the 6-DOF MPC loses to J* on the cross-current step (docs/towfish3d.md, "The cross-current step").

    nice python -u benchmarks/towfish3d_current_study.py --speed 3.0 --steps 100 [--controllers ...] [--write]

On ``benchmarks/towfish3d_optimum.py``'s ``current0.1`` episode (0.1 m/s starboard current from 0.5 s), per
controller, the cumulative cost −Σ r at a few times beside the same for:

* **J*** (the grid's, kept in its cache with its actions under ``jstar|…``; solved here, from the controllers'
  episodes, when the cache has no actions for it, and then kept there);
* **J*_causal**: the episode's optimum for a controller that learns the current one period after it starts (the
  estimate's delay): the env problem with the actions before that period fixed at 0 (what a controller at the
  trim that knows of no current does), solved from J*'s actions (zeroed there) and from the controllers' episodes,
  replayed in the env. J*_causal − J* is what knowing the current in advance is worth;
* the economic steady state of the current (:class:`towfish_env.control.model_mpc.SteadyStateSolver`, the env's
  5 sub-steps): its cost per period, the rate every controller that holds it pays for ever.

Controllers (``--controllers``): ``mpc:current`` (``mpc3d:all:current``), ``clairvoyant`` (told the current in
advance); suffixes ``-economic`` (the terminal cost about the current's economic steady state with its multiplier,
``economic="rotated"``; ``-economic_terminal``: without it), ``-end`` (told the episode's end: ``episode_steps``),
``:h<N>`` (N periods of horizon instead of :func:`towfish_env.control.mpc3d.mpc3d_config`'s). ``--write``: the table
to docs/results/towfish3d_current_study_<speed>_<steps>.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

from towfish_env.control.model_mpc import ModelTranscription, SteadyStateSolver, period_function
from towfish_env.control.mpc3d import mpc3d_config, mpc3d_policy
from towfish_env.control.optimum import model_problem, model_rollout
from towfish_env.models.towfish3d import LQR3DPolicy

sys.path.insert(0, str(Path(__file__).resolve().parent))
import towfish3d_optimum as grid  # the grid's episodes, J* and its cache

CASE = "current0.1"


def causal_optimum(ep, starts: dict[str, np.ndarray], k_info: int) -> tuple[float, np.ndarray, dict[str, float]]:
    """J*_causal (module docstring): the env problem with the actions of the first ``k_info`` periods fixed at 0,
    from each start (those actions zeroed), replayed in the env: (J of the best replay, its actions, each start's)."""
    problem, node0, dist = model_problem(ep, grid.J_STAR_SUBSTEPS)
    tr = ModelTranscription(problem, grid.J_STAR_OPTIONS)
    na = problem.n_act
    first = slice(tr.n_nodes_w, tr.n_nodes_w + k_info * na)
    tr.lbw, tr.ubw = tr.lbw.copy(), tr.ubw.copy()
    tr.lbw[first] = 0.0
    tr.ubw[first] = 0.0
    best, out = None, {}
    for name, acts in starts.items():
        acts = np.asarray(acts, float).reshape(problem.n_steps, na).copy()
        acts[:k_info] = 0.0
        sol = tr.solve(node0, tr.pack(tr.rollout(node0, acts, dist), acts), dist)
        ro = model_rollout(ep, actions=np.clip(sol.actions, -1.0, 1.0))
        ok = not (ro.terminated or ro.stop_hits) and abs(ro.cost - sol.objective) <= 5e-3 * abs(sol.objective)
        out[name] = ro.cost if ok else math.nan
        print(f"  J*_causal <- {name}: NLP {sol.objective:.6g} ({sol.status}), replay {ro.cost:.6g}", flush=True)
        if ok and (best is None or ro.cost < best[0]):
            best = (ro.cost, np.clip(sol.actions, -1.0, 1.0))
        if ok and sol.success:
            break  # one converged start is enough (every start reached the same optimum at 3 m/s over 10 s)
    if best is None:
        raise RuntimeError("no start of J*_causal replayed within 0.5 % of its NLP")
    return best[0], best[1], out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--speed", type=float, default=3.0)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--controllers", nargs="+", default=["mpc:current", "clairvoyant", "clairvoyant-end",
                                                        "mpc:current-end:h40", "clairvoyant-end:h40"])  # fmt: skip
    ap.add_argument("--cache", type=Path, default=grid.ROOT / "docs" / "results" / "towfish3d_grid_cache.json")
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args()
    import json

    load0 = grid.load_average()
    ep = grid.episode(CASE, a.speed, a.steps)
    _, _, dist = model_problem(ep, grid.J_STAR_SUBSTEPS)
    dist = np.asarray(dist, float).reshape(a.steps, -1)
    runs: dict[str, tuple] = {}  # name -> (rewards, actions, CPU s, failed solves, last node)
    names = list(a.controllers)
    for name in names:
        base, _, horizon = name.partition(":h")
        kw: dict = {"known_disturbances": dist} if base.startswith("clairvoyant") else {"current": True}
        if "-economic" in base:
            kw["economic"] = True if "-economic_terminal" in base else "rotated"
        if base.endswith("-end"):
            kw["episode_steps"] = a.steps
        policy = mpc3d_policy("all", **kw)
        if horizon:
            policy.config_at = lambda v, h=int(horizon): dataclasses.replace(mpc3d_config(v), horizon=h)
        t0 = time.process_time()
        ro = model_rollout(ep, policy)
        cpu = time.process_time() - t0
        runs[name] = (ro.rewards, ro.actions, cpu, policy.failures)
        print(f"{name}: J {ro.cost:.6g} ({cpu:.0f} s CPU, {policy.failures} failed solves)", flush=True)
    cache = json.loads(a.cache.read_text()) if a.cache.exists() else {}
    kept = grid.cached_jstar(cache, CASE, a.speed, a.steps, False)
    if kept is None or "actions" not in kept:
        lqr = model_rollout(ep, LQR3DPolicy("all"))
        warm = {n: r[1] for n, r in runs.items()} | {"lqr3d:all": lqr.actions}
        t0 = time.process_time()
        new = grid.solve_jstar(CASE, a.speed, a.steps, warm, kept)
        print(f"J* solved: {new['j_star']:.6g} ({time.process_time() - t0:.0f} s CPU; kept: "
              f"{kept['j_star'] if kept else None})", flush=True)  # fmt: skip
        if grid.keeps(kept, new):  # else the kept, lower J* stays (its actions unknown); the timeline uses the new
            cache = json.loads(a.cache.read_text()) if a.cache.exists() else {}  # another run may have written it
            cache[grid.jstar_key(CASE, a.speed, a.steps, False)] = new
            grid.save_cache(cache, a.cache)
        kept = new
    star = model_rollout(ep, actions=np.asarray(kept["actions"], float))
    assert abs(star.cost - kept["j_star"]) <= 1e-6 * kept["j_star"], (star.cost, kept["j_star"])
    k_info = round(ep.env_kwargs["current_time"] / 0.1) + 1
    t0 = time.process_time()
    _, acts_causal, causal_starts = causal_optimum(
        ep, {"jstar": star.actions} | {n: r[1] for n, r in runs.items()}, k_info
    )
    causal_cpu = time.process_time() - t0
    causal = model_rollout(ep, actions=acts_causal)
    problem, _, _ = model_problem(ep, grid.J_STAR_SUBSTEPS)
    steady = SteadyStateSolver(period_function(problem, 0.1, grid.J_STAR_SUBSTEPS), problem)(dist[-1])
    series = {"J*": star.rewards, "J*_causal": causal.rewards} | {n: r[0] for n, r in runs.items()}
    cpus = {"J*": kept.get("jstar_cpu_s", math.nan), "J*_causal": causal_cpu} | {n: r[2] for n, r in runs.items()}
    times = sorted({0.5, 1.0, 2.0, 3.0, 5.0, a.steps * 0.1 - 3.0, a.steps * 0.1 - 1.0, a.steps * 0.1})
    times = [t for t in times if 0 < t <= a.steps * 0.1 + 1e-9]
    lines = [
        f"`nice python -u benchmarks/towfish3d_current_study.py --speed {a.speed} --steps {a.steps}"
        + " --controllers " + " ".join(names) + "`",
        f"load average at start / end: {load0} / {grid.load_average()}",
        "",
        f"`{CASE}` at {a.speed} m/s over {a.steps * 0.1:g} s. Economic steady state of the current (env's 5 "
        f"sub-steps): {steady.cost:.5g} per period (ψ {math.degrees(steady.node[9] / 1.0):.2f}° nondim. heading),"
        f" × {a.steps - k_info + 1} periods after the onset = {steady.cost * (a.steps - k_info + 1):.4g}. "
        f"J*_causal: actions 0 for the first {k_info} periods ({causal_cpu:.0f} s CPU; starts: "
        + ", ".join(f"{k} {v:.6g}" for k, v in causal_starts.items()) + ").",
        "",
        "Cumulative cost −Σ r up to t:",
        "",
        "| controller | J | J/J* | J/J*_causal | CPU s | " + " | ".join(f"t = {t:g} s" for t in times) + " |",
        "|---|---:|---:|---:|---:|" + "---:|" * len(times),
    ]  # fmt: skip
    for name, rew in series.items():
        c = -np.cumsum(rew)
        cells = " | ".join(f"{c[round(t / 0.1) - 1]:.4g}" for t in times)
        lines.append(
            f"| {name} | {c[-1]:.5g} | {c[-1] / star.cost:.4f} | {c[-1] / causal.cost:.4f} | {cpus[name]:.0f} | "
            f"{cells} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    if a.write:
        out = grid.ROOT / "docs" / "results" / f"towfish3d_current_study_{a.speed:g}_{a.steps}.md"
        from towfish_agents.common.run_folder import write_text_atomic

        write_text_atomic(out, text)
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
