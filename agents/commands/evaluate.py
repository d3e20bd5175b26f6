"""``towfish evaluate``: LQR vs learned policies on the versioned scenario suite (the CLI).

Every policy runs through the one episode loop (:mod:`towfish_agents.evaluation.rollout`) in the same raw
env (``gym.make("TowFish-v0", ...)`` with the scenario's kwargs and the policy's actuator set),
on the same seeds, and is scored on the raw cost J = −(sum of rewards) of the paper's cost (3),
never on a normalized reward. Each policy only needs SB3's ``predict(obs, deterministic=True)``.

Usage::

    towfish evaluate --policy lqr --policy lqr:both:lowgain --policy pretrained:sac_sampling \\
        --speed 0.5 --speed 3 --out results/

Writes, into ``--out``: ``table_<speed>ms.md`` / ``.csv`` (mean ± 95 % CI of every metric, per
scenario and policy), ``comparison.md`` / ``.csv`` (paired learned/LQR ratio of mean J with a
bootstrap CI), ``episodes.csv`` (every episode), ``headline.md``, ``summary.md`` (all of it, with
the command), PNG plots (time histories, J box plot) and ``evaluate_manifest.json`` (the settings
of every scenario and the configuration of every controller that ran: what ``--reuse-episodes``
checks). ``--out`` must be new, empty or an earlier results folder. Each (speed, scenario, policy) is saved
into ``--out``/episodes_stream/ the moment it finishes: the same command run again after an
interruption takes the finished ones instead of running them again. ``--workers N`` maps the runs
over N local processes, ``--scheduler tcp://host:8786`` over a Dask cluster (same results).

The work is done in :mod:`~towfish_agents.evaluation.specs` (specs to policies),
:mod:`~towfish_agents.evaluation.rollout` (the loop), :mod:`~towfish_agents.evaluation.metrics`,
:mod:`~towfish_agents.evaluation.runner` (the driver) and :mod:`~towfish_agents.evaluation.reports` (files);
their public names are re-exported here for ``from towfish_agents.commands.evaluate import ...``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from towfish_agents.common.evaluation_names import DEFAULT_SUITE, MANIFEST, STREAM_DIR

# The re-exported names, imported on first use: `towfish evaluate --help` must not load the envs,
# numba, SciPy or torch just to describe its options.
_REEXPORTS = {
    "towfish_agents.common.trained": ("available_pretrained", "pretrained_dir", "ship_pretrained"),
    "towfish_agents.evaluation.metrics": (
        "METRICS",
        "SETTLING_BAND",
        "episode_metrics",
        "mean_ci",
        "paired_comparison",
        "ratio_of_means_ci",
        "settling_time",
        "summarize",
    ),
    "towfish_agents.evaluation.reports": (
        "check_out",
        "comparison_md",
        "headline_md",
        "speed_table_md",
        "write_outputs",
    ),
    "towfish_agents.evaluation.rollout": ("FLAG_KEYS", "TRACE_KEYS", "EpisodeBatch", "run_episodes", "run_scenario"),
    "towfish_agents.evaluation.runner": ("Evaluation", "evaluate", "read_episodes"),
    "towfish_agents.evaluation.scenarios": ("load_suite",),
    "towfish_agents.evaluation.specs": (
        "POLICY_FORMS",
        "Entry",
        "PassivePolicy",
        "Policy",
        "make_entry",
        "resolve_policy",
        "trained_speeds",
    ),
    "towfish_agents.evaluation.sweep": ("SweepError",),
}
_HOME = {name: module for module, names in _REEXPORTS.items() for name in names}


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(_HOME[name]), name)
    globals()[name] = value
    return value


__all__ = ["add_arguments", "main", "run", *sorted(_HOME)]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from towfish_agents.common.trained import available_pretrained

    parser.add_argument(
        "--policy",
        action="append",
        metavar="SPEC",
        help="repeatable: lqr | lqr:<fins|mass|both>[:<variant>] | passive[:<actuators>] | mpc[:<actuators>] "
        "| pretrained:<name> | RUN_DIR[@best|@final] | RUN_DIR/best_model.zip (default: lqr). "
        f"Shipped: {', '.join(available_pretrained())}",
    )
    parser.add_argument(
        "--speed",
        action="append",
        type=float,
        metavar="M_S",
        help="repeatable; one of the suite's speeds (default: all)",
    )
    parser.add_argument(
        "--suite", default=DEFAULT_SUITE, help=f"packaged suite name or YAML path (default: {DEFAULT_SUITE})"
    )
    parser.add_argument("--scenario", action="append", metavar="ID", help="repeatable; restrict to these scenario ids")
    parser.add_argument(
        "--episodes", type=int, default=None, help="cap episodes per scenario (the first seeds; for quick checks)"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results"),
        help=f"output folder (default: results/): new, empty, or an earlier results folder (it has {MANIFEST})",
    )
    parser.add_argument(
        "--off-distribution",
        action="store_true",
        help="also run learned policies at speeds outside their training range (skipped by default)",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument(
        "--optimum-cache", type=Path, help="J* cache of `towfish optimum`: also write optimum.md (J / J* per policy)"
    )
    parser.add_argument(
        "--reference",
        action="append",
        metavar="SPEC",
        help="repeatable: compare every other policy against this one (added if missing), e.g. mpc on "
        "impulse scenarios; default: learned policies against the LQRs",
    )
    parser.add_argument(
        "--reuse-episodes",
        type=Path,
        metavar="CSV",
        help="episodes.csv of an earlier run: its (speed, scenario, policy) episodes with the same seeds are "
        "taken instead of run again (e.g. the MPC's); they are not plotted. Refused if the manifest beside it "
        f"({MANIFEST}, or <csv stem>.manifest.json for a copied CSV) shows other scenario settings",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        help="local processes the (speed, scenario, policy) runs are mapped over (default 1: this process); "
        "the results are the same whatever the number",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="run on the workers of a Dask distributed scheduler instead, e.g. tcp://host:8786 "
        "(see docs/performance.md; a SLURM cluster through dask-jobqueue)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no tables on stdout")


def run(args: argparse.Namespace) -> int:
    from towfish_agents.evaluation.reports import check_out, comparison_md, speed_table_md, write_outputs
    from towfish_agents.evaluation.runner import evaluate, read_episodes
    from towfish_agents.evaluation.scenarios import load_suite
    from towfish_agents.evaluation.sweep import SweepError

    try:
        suite = load_suite(args.suite)
        speeds = args.speed or list(suite.speeds)
        for v in speeds:
            try:
                suite.check_speed(v)
            except ValueError as exc:
                raise ValueError(f"--speed: {exc}") from None
        unknown = [s for s in args.scenario or () if s not in suite.scenario_ids]
        if unknown:
            raise ValueError(f"--scenario {unknown}: not in {suite.name}; it has {list(suite.scenario_ids)}")
        if args.episodes is not None and args.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
        check_out(Path(args.out))
        from towfish_agents.evaluation.sweep import check_workers

        check_workers(args.workers, args.scheduler)
        j_star_cache = None
        if args.optimum_cache is not None:
            from towfish_agents.commands.optimum import load_cache

            j_star_cache = load_cache(args.optimum_cache, must_exist=True, flag="--optimum-cache")
        t0 = time.perf_counter()
        ev = evaluate(
            args.policy or ["lqr"],
            speeds,
            suite=suite,
            episodes=args.episodes,
            scenarios=args.scenario,
            progress=not args.quiet,
            off_distribution=args.off_distribution,
            references=args.reference,
            reuse=read_episodes(args.reuse_episodes) if args.reuse_episodes is not None else None,
            workers=args.workers,
            scheduler=args.scheduler,
            stream=Path(args.out) / STREAM_DIR,
        )
    except (ValueError, TypeError, OSError, SweepError) as exc:
        print(f"towfish evaluate: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    command = _command(args)
    written = write_outputs(ev, Path(args.out), command, plots=not args.no_plots)
    if j_star_cache is not None:
        from towfish_agents.commands.optimum import j_star_md, j_star_pivot_md, j_star_rows

        j_rows = j_star_rows(ev, j_star_cache)
        table = j_star_pivot_md(j_rows) + "\nPer scenario, paired CI where a scenario has several episodes:\n\n"
        table += j_star_md(j_rows)
        (Path(args.out) / "optimum.md").write_text(f"Command: `{command}`\n\n{table}")
        written.append(Path(args.out) / "optimum.md")
        if not args.quiet:
            print(table)
    if not args.quiet:
        for speed in ev.speeds:
            print(f"\nV̄ = {speed:g} m/s\n" + speed_table_md(ev.summary, speed, settling_note=False))
        if ev.comparison:
            print(comparison_md(ev.comparison))
        for note in dict.fromkeys(s for s in ev.skipped if "off-distribution" in s):
            print(f"skipped: {note}")
        print(f"{len(written)} files in {args.out}/ ({time.perf_counter() - t0:.1f} s)")
    return 0


def _one_line(exc: BaseException) -> str:
    """The error's message on one line (a policy error lists the accepted forms on the lines after it)."""
    return " ".join(part.strip() for part in str(exc).splitlines() if part.strip())


def _command(args: argparse.Namespace) -> str:
    parts = ["towfish evaluate"]
    for p in args.policy or ["lqr"]:
        parts.append(f"--policy {shlex.quote(p)}")
    for v in args.speed or []:
        parts.append(f"--speed {v:g}")
    if args.suite != DEFAULT_SUITE:
        parts.append(f"--suite {shlex.quote(str(args.suite))}")
    for s in args.scenario or []:
        parts.append(f"--scenario {s}")
    if args.episodes is not None:
        parts.append(f"--episodes {args.episodes}")
    if args.off_distribution:
        parts.append("--off-distribution")
    for r in args.reference or []:
        parts.append(f"--reference {shlex.quote(r)}")
    if args.reuse_episodes is not None:
        parts.append(f"--reuse-episodes {shlex.quote(str(args.reuse_episodes))}")
    if args.optimum_cache is not None:
        parts.append(f"--optimum-cache {shlex.quote(str(args.optimum_cache))}")
    parts.append(f"--out {shlex.quote(str(args.out))}")
    return " ".join(parts)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m towfish_agents.commands.evaluate", description=__doc__.splitlines()[0]
    )
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
