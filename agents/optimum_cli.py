"""``towfish optimum``: the clairvoyant optimum J* of every episode of a suite, cached, with policies beside it.

For each (scenario, seed, speed) of the suite it solves the episode's full-horizon optimal-control
problem (:func:`towfish_env.optimum.solve_episode`), replays the optimal actions in the env and
caches J* (and the relaxation's lower bound, solve time, which limits are active) in a JSON file
keyed ``suite/scenario/seed/speed/actuators``. ``--compare`` rolls out policies (``lqr[:<act>[:<variant>]]``,
``mpc[:<act>]``, ``passive``) on the same episodes and writes a Markdown/CSV table of J and J/J*.
An infeasible episode is reported with the binding constraint and makes the exit code 1.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from towfish_agents.scenarios import load_suite
from towfish_env import optimum

DEFAULT_CACHE = Path("docs/results/optimum_cache.json")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--suite", default="suite_v2_deterministic", help="suite name or YAML path")
    parser.add_argument("--speeds", type=float, nargs="+", help="speeds (m/s); default: the suite's")
    parser.add_argument("--scenarios", nargs="+", help="scenario ids; default: all")
    parser.add_argument("--episodes", type=int, help="cap on episodes per scenario (the first seeds)")
    parser.add_argument("--actuators", default="both", choices=("fins", "mass", "both"))
    parser.add_argument("--max-steps", type=int, help="shorter episodes than the registration's 600 steps")
    parser.add_argument("--warm", nargs="+", default=list(optimum.WARM_VARIANTS), help="LQR variants to start from")
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help=f"JSON cache of J* (default {DEFAULT_CACHE})")
    parser.add_argument("--recompute", action="store_true", help="solve again even if the cache has the episode")
    parser.add_argument("--compare", nargs="*", default=[], help="policy specs to roll out beside J*")
    parser.add_argument(
        "--cached-only", action="store_true", help="report cached episodes only: no solves, no rollouts"
    )
    parser.add_argument(
        "--merge", type=Path, nargs="+", default=[], help="first merge these caches into --cache (per-run files)"
    )
    parser.add_argument("--table", type=Path, help="write <table>.md and <table>.csv with J and J/J*")


def cache_key(suite: str, scenario: str, seed: int, speed: float, actuators: str, max_steps: int | None) -> str:
    """Key of one episode's J* in the cache."""
    tail = "" if max_steps is None else f"/steps={max_steps}"
    return f"{suite}/{scenario}/{seed}/{speed:g}/{actuators}{tail}"


def load_cache(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text()) if path.exists() else {}


def _save(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
    os.replace(tmp, path)  # atomic: an interrupted run never leaves a half-written cache


class _Passive:
    def __init__(self, n_act: int) -> None:
        self.n_act = n_act

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(self.n_act, dtype=np.float32), None


def make_policy(spec: str, actuators: str, limits):
    """A policy from ``lqr[:<act>[:<variant>]]``, ``mpc[:<act>]`` or ``passive``."""
    from towfish_env.lqr import LQRPolicy
    from towfish_env.mpc import MPCPolicy

    parts = spec.split(":")
    act = parts[1] if len(parts) > 1 else actuators
    if parts[0] == "lqr":
        return LQRPolicy(act, parts[2] if len(parts) > 2 else "lowgain", limits=limits)
    if parts[0] == "mpc" and len(parts) <= 2:
        return MPCPolicy(act, limits=limits)
    if parts[0] == "passive":
        return _Passive(2 if act == "both" else 1)
    raise ValueError(f"policy spec {spec!r}: use lqr[:<actuators>[:<variant>]], mpc[:<actuators>] or passive")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    suite = load_suite(args.suite)
    speeds = args.speeds or list(suite.speeds)
    jobs = []
    for speed in speeds:
        for sc in suite.scenarios(speed, episodes=args.episodes, only=args.scenarios):
            for seed in sc.seeds:
                jobs.append((sc, seed))
    if args.scenarios:  # in the order asked (the most wanted first when a run may be cut short)
        jobs.sort(key=lambda job: args.scenarios.index(job[0].id))
    cache = load_cache(args.cache)
    for path in args.merge:
        for key, entry in load_cache(path).items():
            merged = {**cache.get(key, {}), **entry}
            merged["policies"] = {**cache.get(key, {}).get("policies", {}), **entry.get("policies", {})}
            cache[key] = merged
    if args.merge:
        _save(args.cache, cache)
    rows, errors = [], []
    policies: dict[tuple[str, float], Any] = {}
    bar = tqdm(jobs, desc="optimum", unit="episode", file=sys.stderr)
    for sc, seed in bar:
        key = cache_key(suite.name, sc.id, seed, sc.speed, args.actuators, args.max_steps)
        bar.set_postfix_str(key)
        ep = optimum.Episode(
            speed=sc.speed, actuators=args.actuators, env_kwargs=sc.env_kwargs, reset_options=sc.reset_options,
            seed=seed, max_steps=args.max_steps, label=key, env_id=sc.env_id,
        )  # fmt: skip
        entry = cache.get(key, {})
        if args.cached_only:
            if "j_star" in entry:
                rows.append((sc, seed, key, entry))
            continue
        if args.recompute or "j_star" not in entry:
            try:
                res = optimum.solve_episode(ep, warm=tuple(args.warm))
            except optimum.InfeasibleEpisodeError as exc:
                errors.append(str(exc))
                tqdm.write(f"error: {exc}", file=sys.stderr)
                cache[key] = {"error": str(exc)}
                _save(args.cache, cache)
                continue
            entry = {
                "j_star": res.j_star, "j_nlp": res.j_nlp, "j_relax": res.j_relax, "gap": res.gap,
                "solve_time_s": round(res.solve_time, 2), "iterations": res.iterations,
                "starts": res.starts, "active": res.active,
            }  # fmt: skip
        for spec in args.compare:
            if spec in entry.get("policies", {}) and not args.recompute:
                continue
            pkey = (spec, sc.speed)
            if pkey not in policies:
                policies[pkey] = make_policy(spec, args.actuators, sc.limits)
            policy = policies[pkey]
            t0 = time.perf_counter()
            if hasattr(policy, "reset_stats"):
                policy.reset_stats()
            ro = optimum.rollout(ep, policy)
            record: dict[str, Any] = {"j": ro.cost, "terminated": ro.terminated, "rail_hits": ro.rail_hits}
            if hasattr(policy, "solve_times") and policy.solve_times:
                st = np.asarray(policy.solve_times)
                record.update(
                    solve_ms_median=round(1e3 * float(np.median(st)), 2),
                    solve_ms_p99=round(1e3 * float(np.percentile(st, 99)), 2),
                    solver_failures=int(policy.failures),
                )
            record["wall_s"] = round(time.perf_counter() - t0, 1)
            entry.setdefault("policies", {})[spec] = record
        cache[key] = entry
        _save(args.cache, cache)
        rows.append((sc, seed, key, entry))
    if args.table:
        argv = sys.argv[1:]
        write_table(args.table, rows, args.compare, " ".join(argv[1:] if argv[:1] == ["optimum"] else argv))
    for msg in errors:
        print(f"error: {msg}", file=sys.stderr)
    return 1 if errors else 0


def write_table(stem: Path, rows: list, specs: list[str], command: str) -> None:
    """Markdown and CSV: J*, relaxation gap, solve time, each policy's J and J/J*."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    header = ["scenario", "speed", "seed", "J*", "gap_relax_%", "solve_s", "active (% of steps)"]
    for spec in specs:
        header += [f"J[{spec}]", f"J/J*[{spec}]"]
    table = []
    for sc, seed, _key, e in rows:
        active = ", ".join(f"{k} {100 * v:.1f} %" for k, v in sorted(e.get("active", {}).items()) if v > 0) or "-"
        gap = e.get("gap")
        line = [sc.id, f"{sc.speed:g}", str(seed), f"{e['j_star']:.4f}", "-" if gap is None else f"{100 * gap:.2f}"]
        line += [f"{e['solve_time_s']:.0f}", active]
        for spec in specs:
            rec = e.get("policies", {}).get(spec)
            line += ["-", "-"] if rec is None else [f"{rec['j']:.4f}", f"{rec['j'] / e['j_star']:.4f}"]
        table.append(line)
    with open(stem.with_suffix(".csv"), "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(table)
    md = [f"Command: `towfish optimum {command}`", "", "| " + " | ".join(header) + " |"]
    md.append("|" + "---|" * len(header))
    md += ["| " + " | ".join(line) + " |" for line in table]
    stem.with_suffix(".md").write_text("\n".join(md) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="towfish optimum", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())


def j_star_rows(ev, cache: dict[str, Any]) -> list[dict[str, Any]]:
    """J / J* per (speed, scenario, policy) of an evaluation, over the episodes the cache has J* for.

    Ratio of mean J to mean J* on the same seeds with the paired bootstrap CI of the other ratios
    (:func:`towfish_agents.metrics.ratio_of_means_ci`; no CI from a single episode).
    """
    from towfish_agents.metrics import ratio_of_means_ci

    rows = []
    actuators = {e.label: e.actuators for e in ev.entries}
    for (speed, sid, label), episodes in ev.episodes.items():
        pairs = []
        for ep in episodes:
            key = cache_key(ev.suite.name, sid, ep["seed"], speed, actuators.get(label, "both"), None)
            if "j_star" in cache.get(key, {}):
                pairs.append((ep["J"], cache[key]["j_star"]))
        if not pairs:
            continue
        j, js = np.array(pairs).T
        ratio, lo, hi = ratio_of_means_ci(j, js) if len(j) > 1 else (float(j.mean() / js.mean()), np.nan, np.nan)
        rows.append(
            {"speed": speed, "scenario": sid, "policy": label, "n": len(j), "J": float(j.mean()),
             "J_star": float(js.mean()), "ratio": ratio, "ratio_ci_low": lo, "ratio_ci_high": hi}
        )  # fmt: skip
    return rows


def j_star_pivot_md(rows: list[dict[str, Any]]) -> str:
    """J / J* side by side: per speed, one row per scenario and one column per policy, then the
    geometric mean and the worst ratio over the scenarios a policy ran."""
    out = []
    for speed in sorted({r["speed"] for r in rows}):
        at = [r for r in rows if r["speed"] == speed]
        policies = list(dict.fromkeys(r["policy"] for r in at))
        scenarios = list(dict.fromkeys(r["scenario"] for r in at))
        cell = {(r["scenario"], r["policy"]): r["ratio"] for r in at}
        j_star = {r["scenario"]: r["J_star"] for r in at}
        out += [f"**{speed:g} m/s**, J / J*", ""]
        out.append("| scenario | J* | " + " | ".join(f"`{p}`" for p in policies) + " |")
        out.append("|---|---:|" + "---:|" * len(policies))
        for sid in scenarios:
            vals = [f"{cell[(sid, p)]:.3f}" if (sid, p) in cell else "–" for p in policies]
            out.append(f"| {sid} | {j_star[sid]:.4g} | " + " | ".join(vals) + " |")
        for name, agg in (("geometric mean", lambda v: float(np.exp(np.mean(np.log(v))))), ("worst", max)):
            vals = []
            for p in policies:
                v = [cell[(sid, p)] for sid in scenarios if (sid, p) in cell]
                vals.append(f"**{agg(v):.3f}**" if v else "–")
            out.append(f"| {name} | | " + " | ".join(vals) + " |")
        out.append("")
    return "\n".join(out)


def j_star_md(rows: list[dict[str, Any]]) -> str:
    """Markdown table of :func:`j_star_rows`."""
    lines = [
        "| speed (m/s) | scenario | policy | n | J | J* | J / J* | 95 % CI |",
        "|---:|---|---|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        ci = f"[{r['ratio_ci_low']:.3f}, {r['ratio_ci_high']:.3f}]" if np.isfinite(r["ratio_ci_low"]) else "–"
        lines.append(
            f"| {r['speed']:g} | {r['scenario']} | `{r['policy']}` | {r['n']} | {r['J']:.4g} | {r['J_star']:.4g} "
            f"| {r['ratio']:.4f} | {ci} |"
        )
    return "\n".join(lines) + "\n"
