"""``towfish dataset``: expert demonstrations (LQR or MPC) on suite scenarios as local Minari datasets.

One dataset per (speed, scenario), each with the exact env spec it was recorded on (``gym.make``'s
id and kwargs: speed, actuators, the scenario's limits and disturbances) and the reset options in
every episode's ``options``, written under ``--out`` (Minari's ``MINARI_DATASETS_PATH``)::

    towfish dataset --expert mpc --suite suite_v1 --scenario kicks --speed 3 --episodes 20 --out demos/

    export MINARI_DATASETS_PATH=demos
    python -c "import minari; print(minari.load_dataset('towfish/suite_v1-kicks-3ms/mpc-both-v0'))"

Seeds are ``--seed``, ``--seed + 1``, ...: training seeds, below the suite's evaluation seeds
(refused otherwise), so no dataset holds an episode the evaluation scores. An episode on which the
expert failed (an MPC solve not converged, an exception) is listed in ``dataset_report.md`` with
the reason and left out of the dataset; the report and the dataset's description give the count.
Episodes run on ``--workers`` processes and are cached per episode in ``--cache``
(:mod:`towfish_agents.training.experts`), so a second run with the same settings solves nothing again.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import shlex
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from towfish_agents.common.evaluation_names import DEFAULT_SUITE, EVAL_SEED_MIN
from towfish_agents.evaluation.sweep import SweepError, check_workers
from towfish_agents.training.experts import ExpertEpisode, check_expert, expert_actuators, expert_episodes

if TYPE_CHECKING:
    from towfish_agents.evaluation.scenarios import Scenario

NAMESPACE = "towfish"
REPORT = "dataset_report.md"


def dataset_id(suite: str, scenario_id: str, speed: float, expert: str) -> str:
    """Minari id of one dataset: ``towfish/<suite>-<scenario>-<speed>ms/<expert>-v0`` (``.`` → ``p``)."""
    family = expert.split(":")[0]
    tag = "-".join([family, *expert.split(":")[1:]]) if ":" in expert else f"{family}-{expert_actuators(expert)}"
    speed_tag = f"{speed:g}".replace(".", "p")
    return f"{NAMESPACE}/{suite}-{scenario_id}-{speed_tag}ms/{tag}-v0"


@contextlib.contextmanager
def datasets_path(folder: Path) -> Iterator[None]:
    """Point Minari's local dataset root (``MINARI_DATASETS_PATH``) at ``folder`` for the block."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(folder).resolve())
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def training_seeds(seed: int, episodes: int) -> tuple[int, ...]:
    """``episodes`` seeds from ``seed``; a one-line ValueError if they reach the evaluation seeds."""
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    if seed < 0 or seed + episodes > EVAL_SEED_MIN:
        raise ValueError(
            f"--seed {seed} with --episodes {episodes}: seeds must lie in [0, {EVAL_SEED_MIN}) "
            "(the suite's evaluation seeds start there and stay out of every dataset)"
        )
    return tuple(range(seed, seed + episodes))


def write_dataset(
    expert: str,
    scenario: Scenario,
    episodes: Sequence[ExpertEpisode],
    out: Path,
    suite_name: str,
) -> tuple[str, int, int]:
    """The episodes the expert did not fail on as a Minari dataset under ``out``: (id, kept, excluded)."""
    import minari
    from minari.data_collector import EpisodeBuffer

    did = dataset_id(suite_name, scenario.id, scenario.speed, expert)
    kept = [e for e in episodes if e.error is None]
    excluded = len(episodes) - len(kept)
    if not kept:
        raise ValueError(f"{did}: the expert failed on all {len(episodes)} episodes; nothing to write")
    buffers = [
        EpisodeBuffer(
            id=i,
            seed=e.seed,
            options=dict(scenario.reset_options),
            observations=e.observations,
            actions=e.actions,
            rewards=list(e.rewards),
            terminations=list(e.terminations),
            truncations=list(e.truncations),
        )
        for i, e in enumerate(kept)
    ]
    env = scenario.make_env(expert_actuators(expert))
    try:
        with datasets_path(out):
            minari.create_dataset_from_buffers(
                dataset_id=did,
                buffer=buffers,
                env=env.spec,
                eval_env=env.spec,
                algorithm_name=f"towfish {expert}",
                author="towfish",
                description=(
                    f"{expert} on {suite_name} scenario {scenario.id} at {scenario.speed:g} m/s "
                    f"({scenario.description}); seeds {kept[0].seed}..{kept[-1].seed} (training range); "
                    f"{len(kept)} episodes, {excluded} excluded because the expert failed (see {REPORT}). "
                    "Rewards are the env's: -(cost (3) per step), -1000 on a failure."
                ),
                data_format="hdf5",
            )
    finally:
        env.close()
    return did, len(kept), excluded


def build(
    expert: str,
    suite: str,
    speeds: Sequence[float] | None,
    scenarios: Sequence[str] | None,
    episodes: int,
    seed: int,
    out: Path,
    workers: int = 1,
    cache_dir: Path | None = None,
    scheduler: str | None = None,
) -> list[dict[str, Any]]:
    """Record and write every (speed, scenario) dataset; returns one report row per dataset."""
    from towfish_agents.evaluation.scenarios import load_suite

    check_expert(expert)
    seeds = training_seeds(seed, episodes)
    the_suite = load_suite(suite)
    speeds = [the_suite.check_speed(v) for v in (speeds or the_suite.speeds)]
    unknown = [s for s in scenarios or () if s not in the_suite.scenario_ids]
    if unknown:
        raise ValueError(f"--scenario {unknown}: not in {the_suite.name}; it has {list(the_suite.scenario_ids)}")
    plan = []
    for v in speeds:
        for sc in the_suite.scenarios(v, only=scenarios):
            if sc.applies_to("lqr", expert_actuators(expert)):  # the MPC runs where the LQR runs
                plan.append(dataclasses.replace(sc, seeds=seeds))
    if not plan:
        raise ValueError(f"no scenario of {the_suite.name} takes the expert {expert} at {speeds} m/s")
    for sc in plan:  # refused before any expert runs, not after
        did = dataset_id(the_suite.name, sc.id, sc.speed, expert)
        if (out / did).exists():
            raise ValueError(f"--out {out}: dataset {did} exists already; give another --out or remove it")
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(sc, s) for sc in plan for s in sc.seeds]
    results = expert_episodes(expert, jobs, workers=workers, cache_dir=cache_dir, scheduler=scheduler)
    rows, k = [], 0
    for sc in plan:
        eps = results[k : k + len(sc.seeds)]
        k += len(sc.seeds)
        did, kept, excluded = write_dataset(expert, sc, eps, out, the_suite.name)
        rows.append(
            {
                "dataset_id": did,
                "speed": sc.speed,
                "scenario": sc.id,
                "episodes": kept,
                "excluded": excluded,
                "steps": int(sum(e.actions.shape[0] for e in eps if e.error is None)),
                "mean_J": float(np.mean([e.cost for e in eps if e.error is None])),
                "failures": [{"seed": e.seed, "error": e.error} for e in eps if e.error is not None],
            }
        )
    return rows


def report_md(rows: list[dict[str, Any]], command: str) -> str:
    lines = [
        "# towfish dataset",
        "",
        "```",
        command,
        "```",
        "",
        "Load with `MINARI_DATASETS_PATH=<this folder>` and `minari.load_dataset(id)` (no hub needed).",
        "",
        "| dataset id | episodes | excluded (expert failed) | steps | mean J |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(f"| `{r['dataset_id']}` | {r['episodes']} | {r['excluded']} | {r['steps']} | {r['mean_J']:.3f} |")
    failures = [(r["dataset_id"], f) for r in rows for f in r["failures"]]
    if failures:
        lines += ["", "Excluded episodes:", ""]
        lines += [f"- `{did}` seed {f['seed']}: {f['error']}" for did, f in failures]
    return "\n".join(lines) + "\n"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--expert", required=True, help="lqr[:<actuators>[:<variant>]] | mpc[:<actuators>]")
    parser.add_argument("--suite", default=DEFAULT_SUITE, help=f"packaged suite name or YAML path ({DEFAULT_SUITE})")
    parser.add_argument("--scenario", action="append", metavar="ID", help="repeatable (default: every scenario)")
    parser.add_argument("--speed", action="append", type=float, metavar="M_S", help="repeatable (default: all)")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per (speed, scenario) (default 10)")
    parser.add_argument("--seed", type=int, default=0, help=f"first seed (default 0; all below {EVAL_SEED_MIN})")
    parser.add_argument("--workers", type=int, default=1, help="expert processes (default 1)")
    parser.add_argument(
        "--scheduler", metavar="ADDRESS", help="Dask scheduler (tcp://host:8786) whose workers run the expert"
    )
    parser.add_argument("--cache", type=Path, help="folder of per-episode expert caches (default: <out>/.cache)")
    parser.add_argument("--out", type=Path, required=True, help="dataset root folder (MINARI_DATASETS_PATH)")


def run(args: argparse.Namespace) -> int:
    try:
        check_workers(args.workers, args.scheduler)
        if args.out.exists() and not args.out.is_dir():
            raise ValueError(f"--out {args.out} is a file, not a folder")
        cache = args.cache if args.cache is not None else args.out / ".cache"
        rows = build(
            args.expert, args.suite, args.speed, args.scenario, args.episodes, args.seed, args.out, args.workers, cache,
            args.scheduler,
        )  # fmt: skip
    except (ValueError, TypeError, OSError, SweepError) as exc:
        print(f"towfish dataset: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except Exception as exc:  # minari refuses an existing dataset id with its own error type
        print(f"towfish dataset: error: {type(exc).__name__}: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    command = _command(args)
    (args.out / REPORT).write_text(report_md(rows, command))
    (args.out / "dataset_report.json").write_text(json.dumps(rows, indent=1) + "\n")
    print(report_md(rows, command))
    return 0


def _command(args: argparse.Namespace) -> str:
    parts = ["towfish dataset", f"--expert {args.expert}"]
    if args.suite != DEFAULT_SUITE:
        parts.append(f"--suite {shlex.quote(str(args.suite))}")
    parts += [f"--scenario {s}" for s in args.scenario or []] + [f"--speed {v:g}" for v in args.speed or []]
    parts += [f"--episodes {args.episodes}", f"--seed {args.seed}", f"--out {shlex.quote(str(args.out))}"]
    return " ".join(parts)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m towfish_agents.commands.dataset", description=__doc__.splitlines()[0]
    )
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
