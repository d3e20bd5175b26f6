"""Reports of an evaluation: Markdown and CSV tables, the summary page, and the files
``towfish evaluate`` writes (plots through :mod:`towfish_agents.evaluation.plots`)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

from towfish_agents.evaluation.metrics import (
    METRICS,
    METRICS_3D,
    WEAR_METRICS,
    robustness_rows,
    summarize_wear,
    wear_metrics,
)
from towfish_agents.evaluation.runner import MANIFEST, MANIFEST_TOOL, STREAM_DIR, Evaluation
from towfish_agents.evaluation.tables import fmt_ci, sig_format, write_csv


def speed_table_md(rows: list[dict], speed: float, settling_note: bool = True) -> str:
    """Markdown table of one speed (mean ± 95 % CI half-width over episodes)."""
    metrics = METRICS
    if any("rms_roll_deg" in r for r in rows if r["speed"] == speed):  # TowFish3D-v0: the lateral columns too
        metrics = (*METRICS, *METRICS_3D)
    solver = any(math.isfinite(r.get("solver_failures", math.nan)) for r in rows if r["speed"] == speed)
    header = ["scenario", "policy", "n", *[h for _, h, _ in metrics], "failures", *(["solver failures"] * solver)]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * 3 + ["---:"] * (len(header) - 3)) + "|"]
    for r in rows:
        if r["speed"] != speed:
            continue
        cells = [r["scenario"], f"`{r['policy']}`", str(r["n"])]
        for key, _, fmt in metrics:
            if key == "settling_s" and not math.isfinite(r[key]) and r["scenario_settling"]:
                cells.append("> 60")
            else:
                cells.append(fmt_ci(r[key], r[key + "_ci95"], fmt))
        cells.append(f"{r['failures']}/{r['n']}")
        if solver:  # an MPC's failed solves over all its steps; – for a policy without a solver
            done = math.isfinite(r.get("solver_failures", math.nan))
            cells.append(f"{r['solver_failures']}/{r['solves']}" if done else "–")
        lines.append("| " + " | ".join(cells) + " |")
    out = "\n".join(lines) + "\n"
    if settling_note:
        out += (
            "\nMean ± 95 % CI half-width (Student t) over the scenario's episodes. J = −(sum of rewards): the "
            "paper's nondimensional cost (3) over the 60 s episode (+1000 per failure). Settling: 2 % band "
            "of the initial 15°. Saturation columns: % of control steps with the fin at its angle limit, fin "
            "slew-rate limited, moving-mass force at its limit, mass on a rail stop. RMS δS, u_m̄: control effort.\n"
        )
        if solver:
            out += (
                "Failures: episodes that terminated (left the safe envelope); solver failures: an MPC's steps whose "
                "solve failed (its fallback action applied), of all its steps.\n"
            )
    return out


def comparison_md(rows: list[dict]) -> str:
    """Markdown table of the paired ratios."""
    lines = [
        "| speed (m/s) | scenario | policy | reference | n | J policy | J reference | ratio | 95 % CI "
        "| policy better in |",
        "|---:|---|---|---|---:|---:|---:|---:|---|---:|",
    ]
    for r in rows:
        ci = f"[{r['ratio_ci_low']:.3f}, {r['ratio_ci_high']:.3f}]" if math.isfinite(r["ratio_ci_low"]) else "–"
        ratio = f"{r['ratio']:.3f}"
        if r["scenario"] == "goal (pooled)":
            ratio = f"**{ratio}**"
        lines.append(
            f"| {r['speed']:g} | {r['scenario']} | `{r['learned']}` | `{r['lqr']}` | {r['n']} | {r['J_learned']:.2f} "
            f"| {r['J_lqr']:.2f} | {ratio} | {ci} | {100 * r['learned_better_frac']:.0f} % |"
        )
    text = "\n".join(lines) + "\n"
    against_lqr3d = all(r["lqr"].startswith("lqr3d") for r in rows)
    against_lqr = not against_lqr3d and all(r["lqr"].startswith("lqr") for r in rows)
    goal = " (the learned-vs-LQR goal: ≤ 1.0 at 0.5 m/s, ≤ 1.1 at 3 m/s)" if against_lqr else ""
    if against_lqr3d:
        goal = " (the TowFish3D goal: ≤ 1.0 against the better of the LQRs at 0.5 and 3 m/s)"
    text += (
        "\nratio = mean J (policy) / mean J (reference) over the same seeds; 95 % CI from a paired BCa bootstrap "
        f"(4999 resamples). 'goal (pooled)' pools the default-limits impulse scenarios{goal}. "
        "'policy better in': share of episodes where the policy's J is lower.\n"
    )
    return text


def headline_md(ev: Evaluation, scenario_ids: Sequence[str] | None = None) -> str:
    """Compact J table: one row per policy, one column per (speed, scenario); mean ± 95 % CI.

    Default columns: the settling scenarios with default limits and the goal scenarios.
    """
    by_key = {(r["speed"], r["scenario"], r["policy"]): r for r in ev.summary}
    default = [
        t["id"]
        for t in ev.suite.templates
        if t["id"] in ev.suite.goal_scenarios or (t["settling"] and "learned" in t["controllers"])
    ]
    ids = list(scenario_ids or default)
    cols = [(v, sid) for v in ev.speeds for sid in ids if any(k[:2] == (v, sid) for k in by_key)]
    lines = [
        "| policy | " + " | ".join(f"{sid} @ {v:g} m/s" for v, sid in cols) + " |",
        "|---|" + "---:|" * len(cols),
    ]
    for e in ev.entries:
        cells = []
        for v, sid in cols:
            r = by_key.get((v, sid, e.label))
            if r is None:
                cells.append("")
                continue
            text = fmt_ci(r["J"], r["J_ci95"], sig_format(r["J"]))
            if r["failures"]:
                text += f" ({r['failures']}/{r['n']} failed)"
            cells.append(text)
        lines.append(f"| `{e.label}` | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def wear_pairs_rows(ev: Evaluation) -> list[dict]:
    """Paired wear ratios (policy / reference, mean over the same episodes) for every pair of the J
    comparison whose two policies both have recorded trajectories."""
    rows = []
    pairs = dict.fromkeys((r["learned"], r["lqr"]) for r in ev.comparison)
    for speed in ev.speeds:
        for learned, ref in pairs:
            for key in [k for k in ev.batches if k[0] == speed and k[2] == learned]:
                other = (speed, key[1], ref)
                if other not in ev.batches:
                    continue
                a, b = wear_metrics(ev.batches[key]), wear_metrics(ev.batches[other])
                if [e["seed"] for e in a] != [e["seed"] for e in b]:
                    continue
                row = {"speed": speed, "scenario": key[1], "policy": learned, "reference": ref, "n": len(a)}
                for k, _, _ in WEAR_METRICS:
                    den = sum(e[k] for e in b)
                    row[k + "_ratio"] = sum(e[k] for e in a) / den if den > 0 else math.nan
                rows.append(row)
    return rows


def wear_md(rows: list[dict], pairs: list[dict] | None = None) -> str:
    """Markdown table of the actuator wear (mean ± 95 % CI half-width over episodes), and the paired
    policy / reference ratios of their means if ``pairs`` (:func:`wear_pairs_rows`)."""
    header = ["V̄ (m/s)", "scenario", "policy", "n", *[h for _, h, _ in WEAR_METRICS]]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * 3 + ["---:"] * (len(header) - 3)) + "|"]
    for r in rows:
        cells = [f"{r['speed']:g}", r["scenario"], f"`{r['policy']}`", str(r["n"])]
        cells += [fmt_ci(r[k], r[k + "_ci95"], fmt) for k, _, fmt in WEAR_METRICS]
        lines.append("| " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    text += (
        "\nPer episode: fin travel Σ|Δδ_S| over the 60 s, RMS fin rate Δδ_S/dt, moving-mass travel Σ|Δr₁| and "
        "RMS commanded mass force; mean ± 95 % CI half-width (Student t) over the scenario's episodes. Episodes "
        "reused from an earlier episodes.csv have no trajectories and are not in this table.\n"
    )
    if pairs:
        head = ["V̄ (m/s)", "scenario", "policy", "reference", "n", *[h for _, h, _ in WEAR_METRICS]]
        text += "\nPaired ratios, policy / reference (mean over the same episodes):\n\n"
        text += "| " + " | ".join(head) + " |\n|" + "|".join(["---"] * 4 + ["---:"] * (len(head) - 4)) + "|\n"
        for r in pairs:
            cells = [f"{r['speed']:g}", r["scenario"], f"`{r['policy']}`", f"`{r['reference']}`", str(r["n"])]
            cells += [f"{r[k + '_ratio']:.2f}" for k, _, _ in WEAR_METRICS]
            text += "| " + " | ".join(cells) + " |\n"
    return text


def robustness_md(rows: list[dict]) -> str:
    """The robustness table: per speed, scenario and policy."""
    header = ["V̄ (m/s)", "scenario", "policy", "n", "failure %", "at limit %", "J mean", "worst-5 % J (CVaR)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = [f"{r['speed']:g}", r["scenario"], f"`{r['policy']}`", str(r["n"]), f"{r['failure_rate_pct']:.1f}"]
        cells += [f"{r['at_limit_pct']:.1f}", f"{r['J_mean']:.2f}", f"{r['J_cvar5']:.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def is_results_folder(out: Path) -> bool:
    """True if ``out`` was written by ``towfish evaluate``: it has the manifest, or (folders from before
    manifests) a ``summary.md`` that starts as the evaluation's summary does."""
    if (out / MANIFEST).is_file():
        return True
    summary = out / "summary.md"
    try:
        return summary.is_file() and summary.read_text(errors="replace").startswith("# towfish evaluation (")
    except OSError:
        return False


def check_out(out: Path, flag: str = "--out") -> None:
    """Refuse (one-line ValueError) an output path that is a file, or a non-empty folder that is not
    an earlier results folder of ``towfish evaluate`` (or holds only ``towfish optimum`` caches, as the
    default ``results/`` may): the evaluation never writes among other files."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"{flag} {out} is a file, not a folder: give a new or empty folder")
    # `towfish optimum` keeps its cache in results/ (evaluate's default folder): its caches are no user files.
    # An interrupted evaluation leaves only its streamed results (evaluation.STREAM_DIR): resumed, not refused.
    ours = ("optimum_cache", STREAM_DIR)
    others = [p for p in out.iterdir() if not p.name.startswith(ours)] if out.is_dir() else []
    if others and not is_results_folder(out):
        raise ValueError(
            f"{flag} {out} is a non-empty folder not written by `towfish evaluate` (no {MANIFEST}): "
            "give a new or empty folder, or an earlier results folder"
        )
    for parent in out.parents:
        if parent.exists() and not parent.is_dir():
            raise ValueError(f"{flag} {out}: {parent} is a file, not a folder")


def manifest(ev: Evaluation, command: str) -> dict:
    """The manifest of a results folder (:data:`towfish_agents.evaluation.runner.MANIFEST`)."""
    scenarios, seen = [], set()
    for speed in ev.speeds:
        for sc in ev.suite.scenarios(speed):
            if (speed, sc.id) in seen or not any(k[:2] == (speed, sc.id) for k in ev.episodes):
                continue
            seen.add((speed, sc.id))
            policies = {k[2]: v for k, v in ev.policy_configs.items() if k[:2] == (speed, sc.id)}
            scenarios.append(
                {"speed": speed, "id": sc.id, "digest": sc.digest, "settings": sc.settings, "policies": policies}
            )
    return {
        "written_by": MANIFEST_TOOL,
        "command": command,
        "suite": ev.suite.name,
        "suite_version": ev.suite.version,
        "suite_source": ev.suite.source,
        "episodes_csv": "episodes.csv",
        "scenarios": scenarios,
    }


def write_outputs(ev: Evaluation, out: Path, command: str, plots: bool = True) -> list[Path]:
    """Write tables (Markdown, CSV), per-episode CSV, summary, plots and the manifest into ``out``
    (checked by :func:`check_out` first)."""
    check_out(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / MANIFEST).write_text(json.dumps(manifest(ev, command), indent=1) + "\n")
    written = [out / MANIFEST]
    table_rows = [{k: v for k, v in r.items() if k != "scenario_settling"} for r in ev.summary]
    for speed in ev.speeds:
        md = out / f"table_{speed:g}ms.md"
        md.write_text(f"# {ev.suite.name}, V̄ = {speed:g} m/s\n\n" + speed_table_md(ev.summary, speed))
        rows = [r for r in table_rows if r["speed"] == speed]
        write_csv(out / f"table_{speed:g}ms.csv", rows)
        written += [md, out / f"table_{speed:g}ms.csv"]
    ep_rows = []
    for (speed, sid, label), eps in ev.episodes.items():
        ep_rows += [{"speed": speed, "scenario": sid, "policy": label, **e} for e in eps]
    write_csv(out / "episodes.csv", ep_rows)
    written.append(out / "episodes.csv")
    (out / "headline.md").write_text(headline_md(ev))
    written.append(out / "headline.md")
    if ev.comparison:
        (out / "comparison.md").write_text("# Paired comparison, policy / reference\n\n" + comparison_md(ev.comparison))
        write_csv(out / "comparison.csv", ev.comparison)
        written += [out / "comparison.md", out / "comparison.csv"]
    if ev.batches:  # a file of its own: the J tables above keep their columns (and bytes)
        wear_rows = summarize_wear(ev.batches)
        pair_rows = wear_pairs_rows(ev)
        (out / "wear.md").write_text("# Actuator wear\n\n" + wear_md(wear_rows, pair_rows))
        write_csv(out / "wear.csv", wear_rows)
        written += [out / "wear.md", out / "wear.csv"]
        if pair_rows:
            write_csv(out / "wear_ratios.csv", pair_rows)
            written.append(out / "wear_ratios.csv")
    if plots:
        from towfish_agents.evaluation import plots as plotting  # matplotlib only when plotting

        written += plotting.write_plots(ev, out)
    summary = [f"# towfish evaluation ({ev.suite.name} v{ev.suite.version})", "", "```", command, "```", ""]
    for e in ev.entries:
        summary.append(f"- `{e.label}`: {e.kind}, actuators {e.actuators} (spec `{e.spec}`)")
    summary.append("")
    for speed in ev.speeds:
        summary += [f"## V̄ = {speed:g} m/s", "", speed_table_md(ev.summary, speed, settling_note=False)]
    if ev.comparison:
        summary += ["## Paired comparison (policy / reference)", "", comparison_md(ev.comparison)]
    if ev.suite.version >= 3:  # robustness tables from suite v3 on (older suites' outputs unchanged)
        rob = robustness_md(robustness_rows(ev.batches, ev.episodes))
        (out / "robustness.md").write_text("# Robustness (failure rate, steps at a limit, worst-5 % J)\n\n" + rob)
        written.append(out / "robustness.md")
        summary += ["## Robustness", "", rob]
    if ev.skipped:
        summary += ["## Not run", ""] + [f"- {s}" for s in dict.fromkeys(ev.skipped)] + [""]
    (out / "summary.md").write_text("\n".join(summary))
    written.append(out / "summary.md")
    return written


__all__ = [
    "check_out",
    "comparison_md",
    "headline_md",
    "is_results_folder",
    "manifest",
    "robustness_md",
    "speed_table_md",
    "wear_md",
    "wear_pairs_rows",
    "write_outputs",
]
