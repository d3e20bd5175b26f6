"""The evaluation driver: every policy on every scenario of a suite at the chosen speeds,
through the one episode loop, into an :class:`Evaluation` record (no files, no printing)."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from towfish_agents.common.evaluation_names import MANIFEST, MANIFEST_TOOL, STREAM_DIR
from towfish_agents.evaluation.controllers import is_reference, runs_as
from towfish_agents.evaluation.metrics import episode_metrics, paired_comparison, summarize
from towfish_agents.evaluation.rollout import EpisodeBatch, run_scenario
from towfish_agents.evaluation.scenarios import DEFAULT_SUITE, Scenario, Suite, load_suite
from towfish_agents.evaluation.specs import (
    Entry,
    _actuator_sets_3d,
    learned_limits_warning,
    make_entry,
    trained_speeds,
)
from towfish_env.envs.towfish_v0 import ACTUATOR_SETS


def _canonical(value: Any) -> Any:
    """JSON-able form of a configuration, floats to 10 significant digits (stable across BLAS builds)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            f.name: _canonical(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if not (f.metadata.get("omit_at_default") and getattr(value, f.name) == f.default)
        }
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return {"shape": list(value.shape), "values": [_canonical(v) for v in value.ravel().tolist()]}
    if isinstance(value, list | tuple):
        return [_canonical(v) for v in value]
    if isinstance(value, bool | str | int) or value is None:
        return value
    if isinstance(value, float | np.floating):
        return f"{float(value):.10g}"
    return repr(value)


def controller_config(spec: str, policy: Any, speed: float) -> dict[str, Any]:
    """What a cached policy result depends on: the spec, the controller class, its limits and
    design (the LQR's gains at ``speed``; the MPC's :class:`~towfish_env.control.mpc.MPCConfig`, cost
    weights, model parameters and fallback LQR gains)."""
    out: dict[str, Any] = {"spec": spec, "class": type(policy).__name__}
    for name in ("actuators", "variant", "dt", "limits", "config", "q", "r", "params", "n_act"):
        if hasattr(policy, name):
            out[name] = _canonical(getattr(policy, name))
    for name, lqr in (("gains", policy), ("fallback_gains", getattr(policy, "fallback", None))):
        if hasattr(lqr, "schedule"):
            out[name] = _canonical(np.asarray(lqr.schedule(speed), dtype=float))
    return out


def config_digest(config: dict[str, Any]) -> str:
    """Short SHA-256 of :func:`controller_config`."""
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]


def policy_digest(entry: Entry, sc: Scenario) -> str | None:
    """:func:`config_digest` of a model-based or baseline policy as built for ``sc`` (None for learned ones)."""
    if entry.kind == "learned":
        return None
    return config_digest(controller_config(entry.spec, entry.for_scenario(sc), sc.speed))


class ReusedEpisodes(dict):
    """Episodes of an earlier ``episodes.csv`` by (speed, scenario, policy), with the settings of each
    (speed, scenario) they were run on (``settings``: ``None`` for a CSV written without a manifest)."""

    def __init__(
        self,
        episodes: dict,
        source: Path,
        settings: dict[tuple[float, str], dict] | None,
        policies: dict[tuple[float, str, str], str] | None = None,
    ) -> None:
        super().__init__(episodes)
        self.source = source
        self.settings = settings
        self.policies = policies or {}
        """Controller digests (:func:`policy_digest`) of the (speed, scenario, label) the manifest has one for."""

    def check(self, sc: Scenario, suite: Suite, entry: Entry | None = None) -> None:
        """Raise a one-line ValueError unless these episodes of ``sc`` were run with ``sc``'s settings
        (and, where the manifest records it, by the same configuration of ``entry``'s controller)."""
        where = f"--reuse-episodes {self.source}"
        had_policy = self.policies.get((sc.speed, sc.id, entry.label)) if entry is not None else None
        if had_policy is not None and had_policy != policy_digest(entry, sc):
            raise ValueError(
                f"{where}: {entry.label} on {sc.id} at {sc.speed:g} m/s was run by another configuration of "
                f"that controller (digest {had_policy}, now {policy_digest(entry, sc)}); run it again instead"
            )
        if self.settings is None:
            if suite.packaged:
                return  # written before manifests: trusted only for the packaged (versioned, unedited) suites
            raise ValueError(
                f"{where}: no {MANIFEST} beside it, so the settings its episodes ran on are unknown; it can "
                f"stand in only for a packaged suite, not {suite.source} (run those episodes again)"
            )
        had = self.settings.get((sc.speed, sc.id))
        if had is None:
            raise ValueError(f"{where}: its manifest has no settings for {sc.id} at {sc.speed:g} m/s")
        if had.get("digest") != sc.digest:
            theirs = {k: v for k, v in had.items() if k != "digest"}
            raise ValueError(
                f"{where}: {sc.id} at {sc.speed:g} m/s ran with other settings ({theirs}) than {suite.source} "
                f"({sc.settings}); run it again instead"
            )


@dataclasses.dataclass
class Evaluation:
    """Everything one ``towfish evaluate`` run measured; keys are (speed, scenario id, label)."""

    suite: Suite
    entries: list[Entry]
    speeds: list[float]
    batches: dict[tuple[float, str, str], EpisodeBatch]
    episodes: dict[tuple[float, str, str], list[dict]]
    summary: list[dict]
    comparison: list[dict]
    skipped: list[str]
    policy_configs: dict[tuple[float, str, str], str | None] = dataclasses.field(default_factory=dict)
    """Controller digest (:func:`policy_digest`) per key: of the controller that ran, or the one the reused
    episodes' manifest records (None: learned, or reused without a record)."""


def _plain(value: Any) -> Any:
    if isinstance(value, np.bool_ | bool):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


def resume_digest(entry: Entry, sc: Scenario) -> str | None:
    """What a streamed result of ``entry`` on ``sc`` depends on: the controller digest, or a learned
    policy's model file's SHA-256 (None: unknown, never resumed)."""
    digest = policy_digest(entry, sc)
    if digest is not None:
        return digest
    model = getattr(entry, "model_path", None)
    if model is None or not Path(model).is_file():
        return None
    return "model:" + hashlib.sha256(Path(model).read_bytes()).hexdigest()[:16]


class EpisodeStream:
    """The finished (speed, scenario, policy) results of an evaluation, one JSON file each in ``folder``."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)

    def _path(self, sc: Scenario, label: str) -> Path:
        name = hashlib.sha256(repr((sc.speed, sc.id, label)).encode()).hexdigest()[:20]
        return self.folder / f"{name}.json"

    def save(self, sc: Scenario, entry: Entry, digest: str | None, episodes: list[dict]) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        record = {
            "speed": sc.speed, "scenario": sc.id, "label": entry.label, "spec": entry.spec,
            "seeds": [int(s) for s in sc.seeds], "scenario_digest": sc.digest, "policy_digest": digest,
            "episodes": [{k: _plain(v) for k, v in ep.items()} for ep in episodes],
        }  # fmt: skip
        path = self._path(sc, entry.label)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(record))
        tmp.replace(path)

    def load(self, sc: Scenario, entry: Entry, digest: str | None) -> list[dict] | None:
        """The saved episodes if they are of exactly this scenario, seeds and configuration, else None."""
        path = self._path(sc, entry.label)
        if digest is None or not path.is_file():
            return None
        try:
            rec = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            return None
        same = (
            rec.get("scenario") == sc.id and rec.get("speed") == sc.speed and rec.get("spec") == entry.spec
            and rec.get("seeds") == [int(s) for s in sc.seeds] and rec.get("scenario_digest") == sc.digest
            and rec.get("policy_digest") == digest
        )  # fmt: skip
        return rec["episodes"] if same else None


_WORKER_ENTRIES: dict[str, Entry] = {}
"""Entries a worker process has built, by spec (an MPC builds its NLPs once per process)."""


def scenario_task(payload: tuple[str, str, Scenario]) -> tuple[EpisodeBatch, list[dict]]:
    """One (scenario, policy) of an evaluation in a worker process: its batch and episode metrics."""
    spec, label, sc = payload
    entry = _WORKER_ENTRIES.get(spec)
    if entry is None:
        entry = _WORKER_ENTRIES[spec] = make_entry(spec)
        if "torch" in sys.modules:
            sys.modules["torch"].set_num_threads(1)
    entry.label = label
    batch = run_scenario(entry, sc)
    return batch, episode_metrics(batch)


def reference_pairs(entries: Sequence[Entry], references: Sequence[Entry] | None = None) -> list[tuple[str, str]]:
    """(policy, reference) label pairs of the paired comparison.

    By default every learned policy against every reference kind (LQR, MPC: see
    :data:`towfish_agents.evaluation.controllers.KINDS`) on its actuator set; with
    ``references``, every other policy on a reference's actuator set against that reference.
    """
    if references:
        return [
            (e.label, ref.label) for ref in references for e in entries if e is not ref and e.actuators == ref.actuators
        ]
    return [
        (learned.label, ref.label)
        for learned in entries
        if learned.kind == "learned"
        for ref in entries
        if is_reference(ref.kind) and ref.actuators == learned.actuators
    ]


def evaluate(
    specs: Sequence[str | Entry],
    speeds: Sequence[float],
    suite: Suite | str = DEFAULT_SUITE,
    episodes: int | None = None,
    scenarios: Sequence[str] | None = None,
    progress: bool = True,
    auto_reference: bool = True,
    off_distribution: bool = False,
    references: Sequence[str] | None = None,
    reuse: dict[tuple[float, str, str], list[dict]] | None = None,
    workers: int | None = 1,
    scheduler: str | None = None,
    stream: str | Path | None = None,
) -> Evaluation:
    """Evaluate every policy of ``specs`` (CLI specs or ready :class:`Entry` objects) on the
    suite's scenarios at ``speeds``.

    For each learned policy without an LQR of the same actuator set in ``specs``, the default
    LQR on that set is added (``auto_reference``) so the paired comparison always has a reference.
    A learned policy only runs at speeds inside its training range unless ``off_distribution``.
    ``references``: specs (added if missing) every other policy is compared against instead,
    e.g. ``["mpc"]`` on the impulse scenarios, where the MPC is the causal reference.
    ``reuse``: episodes of an earlier evaluation (:func:`read_episodes`) taken instead of running a
    (speed, scenario, policy) again, where they hold exactly that scenario's seeds (no trajectories:
    those runs are not plotted); a :class:`ReusedEpisodes` run on other scenario settings (an edited
    copy of the suite) is refused with a ValueError before anything runs.
    ``workers`` / ``scheduler``: the (speed, scenario, policy) runs are mapped over that many local
    processes or a Dask scheduler's workers (:mod:`towfish_agents.evaluation.sweep`); each run is the same
    computation whatever the number of workers, so the results are too. ``stream``: a folder
    (:class:`EpisodeStream`) each run is saved into as it finishes, and taken from on a rerun.
    """
    from towfish_agents.evaluation import sweep

    workers = sweep.check_workers(workers, scheduler)
    suite = load_suite(suite) if isinstance(suite, str) else suite
    speeds = [suite.check_speed(v) for v in speeds]
    if not specs:
        raise ValueError("give at least one --policy")
    entries = [s if isinstance(s, Entry) else make_entry(s) for s in specs]
    ref_entries = []
    for ref in references or ():
        match = next((e for e in entries if e.spec == ref), None)
        if match is None:
            match = make_entry(ref)
            entries.append(match)
        ref_entries.append(match)
    three_d = suite.env_id == "TowFish3D-v0"
    for e in entries:  # a 6-DOF agent has other observations and actions than the longitudinal envs' (and back)
        trained_on = getattr(e.policy, "env_id", None) if e.kind == "learned" else None
        if trained_on is not None and (trained_on == "TowFish3D-v0") != three_d:
            where = "a TowFish3D suite (--suite suite3d_v1)" if not three_d else "a TowFish suite (e.g. suite_v1)"
            raise ValueError(f"{e.label} was trained on {trained_on}; {suite.name} runs {suite.env_id}: use {where}")
    sets = _actuator_sets_3d() if three_d else ACTUATOR_SETS
    for e in entries:  # a policy of the other family would only be listed as "not run" in every scenario
        if e.actuators not in sets:
            raise ValueError(
                f"policy {e.spec!r}: actuators {e.actuators!r} are not one of {suite.env_id}'s {tuple(sets)} "
                f"({suite.name}); use a {'lqr3d' if three_d else 'lqr'} spec or a suite of that env"
            )
    if auto_reference:
        lqr = "lqr3d" if three_d else "lqr"  # the default LQR of the suite's env
        for learned in [e for e in entries if e.kind == "learned"]:
            if not any(is_reference(e.kind) and e.actuators == learned.actuators for e in entries):
                entries.append(make_entry(f"{lqr}:{learned.actuators}"))
    labels = [e.label for e in entries]
    for i, e in enumerate(entries):  # unique labels: the same spec twice, or two runs of one name
        if labels.count(e.label) > 1:
            e.label = f"{e.label}#{labels[: i + 1].count(e.label)}"
    plan = []
    skipped = []
    for speed in speeds:
        for sc in suite.scenarios(speed, episodes=episodes, only=scenarios):
            for e in entries:
                kind = runs_as(e.kind)
                trained = trained_speeds(e) if e.kind == "learned" else None
                if not sc.applies_to(kind, e.actuators):
                    skipped.append(f"{e.label} on {sc.id} @ {speed:g} m/s (not a {kind}/{e.actuators} scenario)")
                elif trained and not off_distribution and not trained[0] - 1e-9 <= speed <= trained[1] + 1e-9:
                    skipped.append(f"{e.label} @ {speed:g} m/s: trained on {trained} m/s (use --off-distribution)")
                else:
                    plan.append((sc, e))
    reuse_keys = set()
    for sc, e in plan:
        key = (sc.speed, sc.id, e.label)
        earlier = (reuse or {}).get(key)
        if earlier is not None and tuple(ep["seed"] for ep in earlier) == tuple(sc.seeds):
            if isinstance(reuse, ReusedEpisodes):
                reuse.check(sc, suite, e)
            reuse_keys.add(key)
    warned = set()
    for sc, e in plan:
        if e.kind == "learned" and e.label not in warned:
            msg = learned_limits_warning(e, sc)
            if msg:
                print(f"warning: {msg}", file=sys.stderr)
                warned.add(e.label)
    store = EpisodeStream(Path(stream)) if stream is not None else None
    batches, results, configs = {}, {}, {}
    tasks, by_key = [], {}
    for sc, e in plan:
        key = (sc.speed, sc.id, e.label)
        if key in reuse_keys:
            results[key] = reuse[key]
            configs[key] = reuse.policies.get(key) if isinstance(reuse, ReusedEpisodes) else None
            continue
        configs[key] = policy_digest(e, sc)
        saved = store.load(sc, e, resume_digest(e, sc)) if store is not None else None
        if saved is not None:
            results[key] = saved
            continue
        by_key[key] = (sc, e)
        tasks.append((key, (e.spec, e.label, sc)))

    def finished(key, value) -> None:
        sc, e = by_key[key]
        batches[key], results[key] = value
        if store is not None:
            store.save(sc, e, resume_digest(e, sc), value[1])

    if workers == 1 and scheduler is None:  # in this process, with the entries built above

        def fn(payload):
            _spec, label, sc = payload
            batch = run_scenario(next(e for e in entries if e.label == label), sc)
            return batch, episode_metrics(batch)
    else:
        fn = scenario_task
    bar = _progress(tasks, progress)
    tick = (lambda _key: bar.update(1)) if hasattr(bar, "update") else None
    try:
        sweep.run_tasks(fn, tasks, workers, scheduler, on_result=finished, progress=tick)
    finally:
        if hasattr(bar, "close"):
            bar.close()
    results = {k: results[k] for sc, e in plan for k in [(sc.speed, sc.id, e.label)]}
    batches = {k: batches[k] for k in results if k in batches}
    summary = summarize(results)
    settling_ids = {t["id"] for t in suite.templates if t["settling"]}
    for r in summary:
        r["scenario_settling"] = r["scenario"] in settling_ids
    comparison = paired_comparison(results, reference_pairs(entries, ref_entries), suite.goal_scenarios)
    return Evaluation(suite, entries, speeds, batches, results, summary, comparison, skipped, configs)


def manifest_for(path: Path) -> Path | None:
    """The manifest describing the episodes CSV ``path``: ``<stem>.manifest.json`` beside it (a copied
    CSV's), else the folder's :data:`MANIFEST` if it names this file; None if there is none."""
    own = path.with_name(path.stem + ".manifest.json")
    if own.is_file():
        return own
    folder = path.with_name(MANIFEST)
    if folder.is_file():
        try:
            names = json.loads(folder.read_text()).get("episodes_csv")
        except (json.JSONDecodeError, AttributeError):
            names = None
        if names == path.name:
            return folder
    return None


def read_manifest(path: Path) -> dict[str, Any]:
    """A manifest written by :func:`towfish_agents.evaluation.reports.write_outputs` (ValueError if it is not one)."""
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path} is not a manifest of `{MANIFEST_TOOL}` (invalid JSON: {exc})") from None
    if not isinstance(data, dict) or data.get("written_by") != MANIFEST_TOOL:
        raise ValueError(f"{path} is not a manifest of `{MANIFEST_TOOL}` (no written_by: {MANIFEST_TOOL!r})")
    return data


def read_episodes(path: str | Path) -> ReusedEpisodes:
    """The episodes of an earlier evaluation's ``episodes.csv`` by (speed, scenario, policy), typed
    as :func:`towfish_agents.evaluation.metrics.episode_metrics` returns them (floats to the CSV's 6 digits),
    with the scenario settings of its manifest (:func:`manifest_for`) if it has one."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"--reuse-episodes: no such file {path}")
    settings, policies = None, {}
    manifest = manifest_for(path)
    if manifest is not None:
        scenarios = read_manifest(manifest).get("scenarios", {})
        settings = {(float(s["speed"]), s["id"]): {**s["settings"], "digest": s["digest"]} for s in scenarios}
        policies = {
            (float(s["speed"]), s["id"], label): digest
            for s in scenarios
            for label, digest in s.get("policies", {}).items()
            if digest is not None
        }
    out: dict[tuple[float, str, str], list[dict]] = {}
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        missing = {"speed", "scenario", "policy", "seed", "J", "failed", "steps"} - set(reader.fieldnames or ())
        if missing:
            raise ValueError(
                f"--reuse-episodes: {path} is not an episodes.csv of `towfish evaluate` (no {sorted(missing)})"
            )
        for line, row in enumerate(reader, start=2):
            ep: dict[str, Any] = {}
            try:
                for k, v in row.items():
                    if k in ("speed", "scenario", "policy"):
                        continue
                    if v == "" and k not in ("seed", "steps", "failed"):  # a column written after this episode
                        ep[k] = math.nan
                        continue
                    ep[k] = int(v) if k in ("seed", "steps") else (v == "True") if k == "failed" else float(v)
                speed = float(row["speed"])
            except (ValueError, TypeError) as exc:
                raise ValueError(f"--reuse-episodes: {path} line {line}: {exc}") from None
            out.setdefault((speed, row["scenario"], row["policy"]), []).append(ep)
    return ReusedEpisodes(out, path, settings, policies)


def _progress(plan, enabled: bool):
    if not enabled:
        return plan
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return plan
    return tqdm(total=len(plan), desc="evaluate", unit="run", file=sys.stderr)


__all__ = [
    "MANIFEST",
    "STREAM_DIR",
    "EpisodeStream",
    "Evaluation",
    "ReusedEpisodes",
    "config_digest",
    "controller_config",
    "evaluate",
    "manifest_for",
    "policy_digest",
    "read_episodes",
    "read_manifest",
    "reference_pairs",
    "resume_digest",
    "scenario_task",
]
