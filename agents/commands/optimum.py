"""``towfish optimum``: the clairvoyant optimum J* of every episode of a suite, cached, with policies beside it.

For each (scenario, seed, speed) of the suite it solves the episode's full-horizon optimal-control
problem (:func:`towfish_env.control.optimum.solve_episode`), replays the optimal actions in the env and
caches J* (and the relaxation's lower bound, solve time, which limits are active) in a JSON file
keyed ``suite/scenario/seed/speed/actuators`` (default ``results/optimum_cache.json``; the shipped
cache ``docs/results/optimum_cache.json`` is written only when given as ``--cache``). Every entry
records the digest of its scenario's settings and every policy result the digest of the
controller's configuration (gains, MPC settings, limits): a result of other settings is solved or
rolled out again, never reported as this one's. ``--compare`` rolls out policies (``lqr[:<act>[:<variant>]]``,
``mpc[:<act>]``, ``passive``) on the same episodes and writes a Markdown/CSV table of J and J/J*.
An infeasible episode is reported with the binding constraint and makes the exit code 1.
Episodes are mapped over ``--workers N`` local processes or a Dask cluster (``--scheduler ADDR``;
:mod:`towfish_agents.evaluation.sweep`), each saved into the cache the moment it finishes (same results
whatever the number of workers; an interrupted run resumes from the cache).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from towfish_agents.common.evaluation_names import optimum_cache_key as cache_key  # re-exported: the cache's key

if TYPE_CHECKING:  # imported where used: `towfish optimum --help` loads neither CasADi nor the envs
    from towfish_agents.evaluation.scenarios import Scenario, Suite
    from towfish_env.control import optimum

DEFAULT_SUITE = "suite_v2_deterministic"
DEFAULT_CACHE = Path("results/optimum_cache.json")
SHIPPED_CACHE = Path("docs/results/optimum_cache.json")
"""The cache the tables in docs/results are made from; written only when passed as ``--cache``."""
POLICY_SPECS = "lqr[:<actuators>[:<variant>]], mpc[:<actuators>[:rti]] or passive[:<actuators>]"


class CacheError(ValueError):
    """A cache file that cannot be read (missing where required, not JSON, not a mapping of entries)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--suite", help=f"suite name or YAML path (default: {DEFAULT_SUITE})")
    parser.add_argument("--speeds", type=float, nargs="+", help="speeds (m/s); default: the suite's")
    parser.add_argument(
        "--scenarios", nargs="+", help=f"scenario ids of --suite (default: all; ids of {DEFAULT_SUITE} if no --suite)"
    )
    parser.add_argument("--episodes", type=int, help="cap on episodes per scenario (the first seeds)")
    parser.add_argument("--actuators", default="both", choices=("fins", "mass", "both"))
    parser.add_argument("--max-steps", type=int, help="shorter episodes than the registration's 600 steps")
    parser.add_argument(
        "--warm",
        nargs="+",
        help="LQR variants to start from (default: all of towfish_env.control.optimum.WARM_VARIANTS)",
    )
    parser.add_argument(
        "--cache",
        type=Path,
        default=DEFAULT_CACHE,
        help=f"JSON cache of J* (default {DEFAULT_CACHE}; the shipped one is {SHIPPED_CACHE})",
    )
    parser.add_argument("--recompute", action="store_true", help="solve again even if the cache has the episode")
    parser.add_argument("--compare", nargs="*", default=[], help=f"policy specs to roll out beside J*: {POLICY_SPECS}")
    parser.add_argument(
        "--cached-only", action="store_true", help="report cached episodes only: no solves, no rollouts"
    )
    parser.add_argument(
        "--merge", type=Path, nargs="+", default=[], help="first merge these caches into --cache (per-run files)"
    )
    parser.add_argument("--table", type=Path, help="write <table>.md and <table>.csv with J and J/J* (else: print it)")
    parser.add_argument(
        "--workers", type=int, default=1, help="local processes the episodes are mapped over (default 1; same results)"
    )
    parser.add_argument(
        "--scheduler", metavar="ADDR", help="map the episodes over a Dask scheduler's workers, e.g. tcp://host:8786"
    )


def load_cache(path: Path, must_exist: bool = False, flag: str = "--cache") -> dict[str, Any]:
    """The cache at ``path`` ({} if it does not exist, unless ``must_exist``); CacheError if unreadable."""
    path = Path(path)
    if not path.exists():
        if must_exist:
            raise CacheError(f"{flag}: no such file {path}")
        return {}
    if path.is_dir():
        raise CacheError(f"{flag}: {path} is a folder, not a JSON cache file")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CacheError(f"{flag}: {path} is not a JSON cache of `towfish optimum` ({exc})") from None
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise CacheError(f"{flag}: {path} is not a JSON cache of `towfish optimum` (not a mapping of entries)")
    return data


def _save(path: Path, data: dict) -> None:
    from towfish_agents.common.run_folder import write_text_atomic

    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(data, indent=1, sort_keys=True))  # an interrupted run never half-writes it


class _Passive:
    def __init__(self, n_act: int) -> None:
        self.n_act = n_act

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(self.n_act, dtype=np.float32), None


def parse_spec(spec: str, actuators: str) -> tuple[str, str, str | None]:
    """(kind, actuators, LQR variant) of a ``--compare`` spec; a one-line ValueError if it is not one."""
    from towfish_env.control.lqr import VARIANTS

    parts = spec.split(":")
    kind, act = parts[0], parts[1] if len(parts) > 1 else actuators
    longest = {"lqr": 3, "mpc": 3, "passive": 2}.get(kind)
    if longest is None or len(parts) > longest or (kind == "mpc" and len(parts) == 3 and parts[2] != "rti"):
        raise ValueError(f"--compare {spec!r}: use {POLICY_SPECS}")
    if act not in ("fins", "mass", "both"):
        raise ValueError(f"--compare {spec!r}: actuators {act!r} is not one of ('fins', 'mass', 'both')")
    variant = (parts[2] if len(parts) > 2 else "lowgain") if kind == "lqr" else None
    if variant is not None and variant not in VARIANTS:
        raise ValueError(f"--compare {spec!r}: LQR variant {variant!r} is not one of {VARIANTS}")
    return kind, act, variant


def make_policy(spec: str, actuators: str, limits, params=None):
    """A policy from ``lqr[:<act>[:<variant>]]``, ``mpc[:<act>]`` or ``passive[:<act>]``."""
    from towfish_env.control.lqr import LQRPolicy
    from towfish_env.control.mpc import MPCPolicy

    kind, act, variant = parse_spec(spec, actuators)
    if kind == "lqr":
        return LQRPolicy(act, variant, params=params, limits=limits)
    if kind == "mpc" and spec.endswith(":rti"):
        from towfish_env.control.mpc_rti import RTIMPCPolicy

        return RTIMPCPolicy(act, params=params, limits=limits)
    if kind == "mpc":
        return MPCPolicy(act, params=params, limits=limits)
    return _Passive(2 if act == "both" else 1)


def _fail(msg: str) -> int:
    print(f"towfish optimum: error: {msg}", file=sys.stderr)
    return 2


def _jobs(args: argparse.Namespace) -> tuple[Suite, list[tuple[Scenario, int]]]:
    """The suite and its (scenario, seed) episodes the arguments select; one-line errors for bad ones."""
    from towfish_agents.evaluation.scenarios import load_suite
    from towfish_env.control import optimum

    if args.episodes is not None and args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if args.max_steps is not None and not 1 <= args.max_steps <= 600:
        raise ValueError(f"--max-steps must be in [1, 600] (the registration's episode), got {args.max_steps}")
    if args.warm is None:
        args.warm = list(optimum.WARM_VARIANTS)
    bad_warm = [w for w in args.warm if w not in optimum.WARM_VARIANTS]
    if bad_warm:
        raise ValueError(f"--warm {bad_warm}: LQR variants are {optimum.WARM_VARIANTS}")
    suite = load_suite(args.suite or DEFAULT_SUITE)
    if args.scenarios:
        unknown = [s for s in args.scenarios if s not in suite.scenario_ids]
        if unknown:
            hint = "" if args.suite else " (the default --suite; pass --suite for another one)"
            raise ValueError(f"--scenarios {unknown}: not in {suite.name}{hint}; it has {list(suite.scenario_ids)}")
    try:
        speeds = [suite.check_speed(v) for v in args.speeds or suite.speeds]
    except ValueError as exc:
        raise ValueError(f"--speeds: {exc}") from None
    jobs = []
    for speed in speeds:
        for sc in suite.scenarios(speed, episodes=args.episodes, only=args.scenarios):
            for seed in sc.seeds:
                jobs.append((sc, seed))
    if args.scenarios:  # in the order asked (the most wanted first when a run may be cut short)
        jobs.sort(key=lambda job: args.scenarios.index(job[0].id))
    return suite, jobs


def merge_caches(cache: dict[str, Any], paths: list[Path]) -> dict[str, Any]:
    """``cache`` with the entries of the caches at ``paths`` merged in (later files win per policy)."""
    for path in paths:
        for key, entry in load_cache(path, must_exist=True, flag="--merge").items():
            merged = {**cache.get(key, {}), **entry}
            merged["policies"] = {**cache.get(key, {}).get("policies", {}), **entry.get("policies", {})}
            cache[key] = merged
    return cache


def _scenario_matches(entry: dict[str, Any], sc: Scenario, suite: Suite) -> bool:
    """Whether a cached J* was solved on ``sc``'s settings (entries from before digests: only for packaged suites)."""
    digest = entry.get("scenario_digest")
    return suite.packaged if digest is None else digest == sc.digest


def _check_writable(path: Path, flag: str, suffixes: tuple[str, ...] = ("",)) -> None:
    """One-line ValueError if ``path`` (with each suffix) is a folder or lies under a file."""
    for suffix in suffixes:
        target = path.with_suffix(suffix) if suffix else path
        if target.is_dir():
            raise ValueError(f"{flag} {path}: {target} is a folder, not a file")
    for parent in path.parents:
        if parent.exists() and not parent.is_dir():
            raise ValueError(f"{flag} {path}: {parent} is a file, not a folder")


def run(args: argparse.Namespace) -> int:
    try:
        _check_writable(args.cache, "--cache")
        if args.table is not None:
            _check_writable(args.table, "--table", (".md", ".csv"))
        from towfish_agents.evaluation.sweep import check_workers

        check_workers(args.workers, args.scheduler)
        suite, jobs = _jobs(args)
        specs = list(dict.fromkeys(args.compare))
        for spec in specs:
            parse_spec(spec, args.actuators)
        cache = merge_caches(load_cache(args.cache), args.merge)
        policies = _Policies(args.actuators)
        for sc, _seed in jobs:  # every controller is built (and can fail) before the first solve
            for spec in specs:
                policies(spec, sc)
    except (ValueError, OSError) as exc:
        return _fail(str(exc))
    if args.merge:
        _save(args.cache, cache)
    return _run_jobs(args, suite, jobs, specs, cache, policies)


class _Policies:
    """The ``--compare`` controllers with their configuration digests, one per (spec, speed, limits, env):
    a scenario with its own limits gets its own controller."""

    def __init__(self, actuators: str) -> None:
        self.actuators = actuators
        self.built: dict[tuple, tuple[Any, str]] = {}

    def __call__(self, spec: str, sc: Scenario) -> tuple[Any, str]:
        pkey = (spec, sc.speed, repr(sc.limits), sc.env_id)
        if pkey not in self.built:
            from towfish_agents.evaluation.runner import config_digest, controller_config

            policy = make_policy(spec, self.actuators, sc.limits, sc.params)
            self.built[pkey] = (policy, config_digest(controller_config(spec, policy, sc.speed)))
        return self.built[pkey]


def episode_work(
    ep: optimum.Episode,
    entry: dict[str, Any],
    specs: list[str],
    warm: tuple[str, ...],
    recompute: bool,
    policy_for,
    sc: Scenario,
    on_solved=None,
) -> tuple[dict[str, Any], str | None]:
    """One episode's J* solve (unless cached) and its ``--compare`` rollouts: (the cache entry, an
    infeasibility message or None). ``on_solved(entry)`` is called with the entry once J* is solved."""
    from towfish_env.control import optimum

    entry = dict(entry)
    if recompute or "j_star" not in entry:
        try:
            res = optimum.solve_episode(ep, warm=warm)
        except optimum.InfeasibleEpisodeError as exc:
            return {"error": str(exc), "scenario_digest": sc.digest}, str(exc)
        entry = {
            "j_star": res.j_star, "j_nlp": res.j_nlp, "j_relax": res.j_relax, "gap": res.gap,
            "solve_time_s": round(res.solve_time, 2), "iterations": res.iterations,
            "starts": res.starts, "active": res.active, "scenario_digest": sc.digest,
        }  # fmt: skip
        if on_solved is not None:
            on_solved(entry)  # the solve is kept whatever happens next
    for spec in specs:
        policy, digest = policy_for(spec, sc)
        rec = entry.get("policies", {}).get(spec)
        if rec is not None and rec.get("config") == digest and not recompute:
            continue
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
        record["config"] = digest
        if rec is not None and rec.get("config") != digest:  # another controller's result: kept aside
            entry.setdefault("superseded", {}).setdefault(spec, []).append(rec)
        entry = {**entry, "policies": {**entry.get("policies", {}), spec: record}}
        if on_solved is not None:
            on_solved(entry)
    return entry, None


_WORKER_POLICIES: dict[str, _Policies] = {}
"""A worker process's ``--compare`` controllers, by actuator set (an MPC builds its NLPs once)."""


def optimum_task(payload: tuple) -> tuple[dict[str, Any], str | None]:
    """:func:`episode_work` in a worker process (towfish_agents.evaluation.sweep)."""
    ep, entry, specs, warm, recompute, actuators, sc = payload
    policies = _WORKER_POLICIES.setdefault(actuators, _Policies(actuators))
    return episode_work(ep, entry, specs, warm, recompute, policies, sc)


def _run_jobs(args, suite: Suite, jobs: list, specs: list[str], cache: dict[str, Any], policy_for: _Policies) -> int:
    from tqdm import tqdm

    from towfish_agents.evaluation import sweep
    from towfish_env.control import optimum

    done, errors, notes = {}, [], []
    tasks, job_of = [], {}
    for sc, seed in jobs:
        key = cache_key(suite.name, sc.id, seed, sc.speed, args.actuators, args.max_steps)
        ep = optimum.Episode(
            speed=sc.speed, actuators=args.actuators, env_kwargs=sc.env_kwargs, reset_options=sc.reset_options,
            seed=seed, max_steps=args.max_steps, label=key, env_id=sc.env_id,
        )  # fmt: skip
        entry = cache.get(key, {})
        if "j_star" in entry and not _scenario_matches(entry, sc, suite):
            then = "not shown (run without --cached-only to solve it)" if args.cached_only else "solved again"
            notes.append(f"{key}: cached J* was solved on other scenario settings; {then}")
            if not args.cached_only:  # kept beside, under its settings' digest: a solve is never lost
                cache[f"{key}@{entry.get('scenario_digest', 'unrecorded')}"] = entry
            entry = {}
        if args.cached_only:
            if "j_star" in entry:
                shown = dict(entry, policies={})
                for spec in specs:
                    rec = entry.get("policies", {}).get(spec)
                    if rec is not None and rec.get("config") == policy_for(spec, sc)[1]:
                        shown["policies"][spec] = rec
                    elif rec is not None:
                        notes.append(
                            f"{key}: cached J of {spec!r} is from another controller configuration; not shown "
                            "(run without --cached-only to roll it out again)"
                        )
                done[key] = (sc, seed, key, shown)
            continue
        job_of[key] = (sc, seed)
        tasks.append((key, (ep, entry, specs, tuple(args.warm), args.recompute, args.actuators, sc)))

    bar = tqdm(total=len(tasks), desc="optimum", unit="episode", file=sys.stderr, disable=args.cached_only)

    def finished(key, value) -> None:
        entry, error = value
        cache[key] = entry
        _save(args.cache, cache)  # each episode is saved the moment it finishes
        if error is not None:
            errors.append(error)
            tqdm.write(f"error: {error}", file=sys.stderr)
        else:
            done[key] = (*job_of[key], key, entry)

    def saved(key):
        def save(entry):
            cache[key] = entry
            _save(args.cache, cache)

        return save

    if args.workers == 1 and args.scheduler is None:

        def fn(payload):
            ep, entry, *_rest, sc = payload
            return episode_work(ep, entry, specs, tuple(args.warm), args.recompute, policy_for, sc, saved(ep.label))
    else:
        fn = optimum_task
    try:
        sweep.run_tasks(fn, tasks, args.workers, args.scheduler, on_result=finished, progress=lambda _k: bar.update(1))
    except sweep.SweepError as exc:
        bar.close()
        return _fail(f"{exc} (every finished episode is in {args.cache}; run again to resume)")
    bar.close()
    rows = [done[k] for sc, seed in jobs for k in [cache_key(suite.name, sc.id, seed, sc.speed, args.actuators,
                                                              args.max_steps)] if k in done]  # fmt: skip
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    if args.table:
        argv = sys.argv[1:]
        write_table(args.table, rows, specs, " ".join(argv[1:] if argv[:1] == ["optimum"] else argv))
    else:
        print(table_md(rows, specs))
    for msg in errors:
        print(f"error: {msg}", file=sys.stderr)
    return 1 if errors else 0


def _table(rows: list, specs: list[str]) -> tuple[list[str], list[list[str]]]:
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
    return header, table


def table_md(rows: list, specs: list[str]) -> str:
    """The Markdown table of :func:`write_table` (without the command line)."""
    header, table = _table(rows, specs)
    md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(md + ["| " + " | ".join(line) + " |" for line in table]) + "\n"


def write_table(stem: Path, rows: list, specs: list[str], command: str) -> None:
    """Markdown and CSV: J*, relaxation gap, solve time, each policy's J and J/J*."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    header, table = _table(rows, specs)
    with open(stem.with_suffix(".csv"), "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(table)
    stem.with_suffix(".md").write_text(f"Command: `towfish optimum {command}`\n\n" + table_md(rows, specs))


def j_star_rows(ev, cache: dict[str, Any]) -> list[dict[str, Any]]:
    """J / J* per (speed, scenario, policy) of an evaluation, over the episodes the cache has J* for.

    J* solved on other scenario settings (an edited copy of the suite under the same name) is left out.
    Ratio of mean J to mean J* on the same seeds with the paired bootstrap CI of the other ratios
    (:func:`towfish_agents.evaluation.metrics.ratio_of_means_ci`; no CI from a single episode).
    """
    from towfish_agents.evaluation.metrics import ratio_of_means_ci

    rows = []
    actuators = {e.label: e.actuators for e in ev.entries}
    for (speed, sid, label), episodes in ev.episodes.items():
        pairs = []
        (sc,) = ev.suite.scenarios(speed, only=[sid])
        for ep in episodes:
            key = cache_key(ev.suite.name, sid, ep["seed"], speed, actuators.get(label, "both"), None)
            if "j_star" in cache.get(key, {}) and _scenario_matches(cache[key], sc, ev.suite):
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="towfish optimum", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
