"""PNG plots of an evaluation: time histories of the few policies a reader compares, the rest in
small multiples, and the J per episode of every policy (box plots).

Per history figure the *focus* policies are: the LQR variants on the actuator set of the best
learned agent, that agent (lowest mean J on the suite's goal scenarios at that speed), and any
policy of another kind than ``lqr``/``learned``/``baseline`` (an MPC or the open-loop optimum,
when such a spec exists). Everything else is drawn in a grid of small multiples, one row per
policy, on the same axes limits. Actuator limits are dotted lines in both.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")  # files only: no display on CI or servers
import matplotlib.pyplot as plt
import numpy as np

if TYPE_CHECKING:
    from towfish_agents.evaluation.rollout import EpisodeBatch
    from towfish_agents.evaluation.runner import Evaluation
    from towfish_agents.evaluation.specs import Entry

PANELS = (
    ("theta_deg", "θ (deg)", None),
    ("depth_m", "b3 (m)", None),
    ("delta_s_deg", "δS (deg)", "fin_max_deg"),
    ("u_mbar_N", "u_m̄ (N)", "force_max"),
    ("r1_m", "r1 (m)", "rail_max"),
)
GRID_PANELS = ("theta_deg", "delta_s_deg", "u_mbar_N")
"""Columns of the small multiples: the attitude and the two inputs."""
BASE_KINDS = ("lqr", "learned", "baseline")
STYLE = {
    # role -> matplotlib line style; fixed, so a policy looks the same in every figure
    "lqr:lowgain": {"color": "k", "ls": "-", "lw": 1.6},
    "lqr:clipped": {"color": "tab:orange", "ls": "--", "lw": 1.2},
    "learned": {"color": "tab:blue", "ls": "-", "lw": 1.2},
    "other": {"color": "tab:red", "ls": "-.", "lw": 1.4},
}


def _style(entry: Entry | None, label: str) -> dict:
    if entry is None:
        return STYLE["learned"]
    if entry.kind == "lqr":
        return STYLE["lqr:clipped"] if label.endswith(":clipped") else STYLE["lqr:lowgain"]
    return STYLE["learned"] if entry.kind == "learned" else STYLE["other"]


def _limit_lines(ax, limit: float | None, unit: str) -> None:
    if limit is None or limit >= 1e3:  # "unlimited" scenarios: no line
        return
    for sign in (-1, 1):
        ax.axhline(sign * limit, color="0.35", ls=":", lw=0.9)
    ax.annotate(
        f"±{limit:g}{unit} limit",
        xy=(1.0, limit),
        xycoords=("axes fraction", "data"),
        xytext=(-3, -2),
        textcoords="offset points",
        ha="right",
        va="top",
        fontsize=7,
        color="0.35",
    )


_UNITS = {"fin_max_deg": "°", "force_max": " N", "rail_max": " m"}
ZOOM_S = 10.0
"""The right column of a history figure shows the first ``ZOOM_S`` seconds (the recovery)."""


def plot_histories(
    batches: list[EpisodeBatch],
    path: Path,
    episode: int = 0,
    title: str = "",
    entries: dict[str, Entry] | None = None,
) -> Path:
    """θ, b3, δS, u_m̄ and r1 against time for a few policies on one episode of one scenario:
    the whole episode on the left, its first ``ZOOM_S`` s on the right; the legend sits below
    the axes, so it hides no data."""
    entries = entries or {}
    fig, axes = plt.subplots(len(PANELS), 2, figsize=(11, 9), sharey="row", width_ratios=(3, 2), layout="constrained")
    limits = batches[0].scenario.limits
    limits = getattr(limits, "longitudinal", limits)  # TowFish3D-v0: the panels are the longitudinal ones
    for b in batches:
        t = b.time
        label = b.label + (" (failed)" if b.failed[episode] else "")
        style = _style(entries.get(b.label), b.label)
        for row, (key, _, _) in zip(axes, PANELS, strict=True):
            for ax in row:
                ax.plot(t, b.traces[key][episode], label=label, **style)
                if b.failed[episode]:  # where the episode left the safe envelope
                    end = int(b.steps[episode])
                    ax.plot(t[end], b.traces[key][episode][end], "x", color=style["color"], ms=8)
    for row, (_, ylabel, limit_name) in zip(axes, PANELS, strict=True):
        row[0].set_ylabel(ylabel)
        row[1].set_xlim(0.0, ZOOM_S)
        for ax in row:
            ax.grid(alpha=0.3)
            if limit_name:
                _limit_lines(ax, getattr(limits, limit_name), _UNITS[limit_name])
    axes[-1][0].set_xlabel("time (s)")
    axes[-1][1].set_xlabel(f"time (s), first {ZOOM_S:g} s")
    fig.legend(*axes[0][0].get_legend_handles_labels(), loc="outside lower center", ncols=4, fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_small_multiples(
    batches: list[EpisodeBatch],
    path: Path,
    episode: int = 0,
    title: str = "",
    entries: dict[str, Entry] | None = None,
) -> Path:
    """One row per policy (θ, δS, u_m̄), the same y limits in each column, limits dotted."""
    entries = entries or {}
    n = len(batches)
    cols = len(GRID_PANELS)
    fig, axes = plt.subplots(
        n, cols, figsize=(10, 1.45 * n + 1.0), sharex=True, sharey="col", squeeze=False, layout="constrained"
    )
    limits = batches[0].scenario.limits
    limits = getattr(limits, "longitudinal", limits)  # TowFish3D-v0: the panels are the longitudinal ones
    names = {key: (ylabel, limit) for key, ylabel, limit in PANELS}
    for r, b in enumerate(batches):
        color = _style(entries.get(b.label), b.label)["color"]
        for c, key in enumerate(GRID_PANELS):
            ax = axes[r][c]
            ax.plot(b.time, b.traces[key][episode], color=color, lw=0.8)
            ax.grid(alpha=0.3)
            limit_name = names[key][1]
            if limit_name:
                _limit_lines(ax, getattr(limits, limit_name), _UNITS[limit_name])
            if r == 0:
                ax.set_title(names[key][0], fontsize=9)
        failed = "\n(failed)" if b.failed[episode] else ""
        axes[r][0].set_ylabel(b.label.replace("pretrained:", "") + failed, fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def plot_costs(ev: Evaluation, path: Path, scenario_ids: tuple[str, ...]) -> Path:
    """Box plots of the per-episode J of every policy: one row per scenario, one column per speed."""
    rows, cols = len(scenario_ids), len(ev.speeds)
    fig, axes = plt.subplots(
        rows, cols, figsize=(max(4.5, 3.8 * cols), 3.6 * rows), squeeze=False, layout="constrained"
    )
    for r, sid in enumerate(scenario_ids):
        for c, speed in enumerate(ev.speeds):
            ax = axes[r][c]
            data, labels = [], []
            for e in ev.entries:
                js = [ep["J"] for ep in ev.episodes.get((speed, sid, e.label), [])]
                if js:
                    data.append(js)
                    labels.append(e.label)
            if not data:
                ax.set_visible(False)
                continue
            means = {"marker": "D", "markerfacecolor": "w", "markeredgecolor": "k"}
            ax.boxplot(data, showmeans=True, meanprops=means)
            ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30, ha="right", fontsize=8)
            if min(min(d) for d in data) > 0:
                ax.set_yscale("log")
            ax.set_title(f"{sid}, V̄ = {speed:g} m/s", fontsize=10)
            ax.grid(alpha=0.3, axis="y")
        axes[r][0].set_ylabel("J per episode (◇ = mean)")
    fig.suptitle(f"cost J per episode ({ev.suite.name}, default limits and impulses)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def best_learned(ev: Evaluation, speed: float) -> Entry | None:
    """The learned policy with the lowest mean J over the goal scenarios at ``speed`` (None if
    no learned policy ran there)."""
    best, best_j = None, np.inf
    for e in ev.entries:
        if e.kind != "learned":
            continue
        js = [ep["J"] for sid in ev.suite.goal_scenarios for ep in ev.episodes.get((speed, sid, e.label), [])]
        if js and float(np.mean(js)) < best_j:
            best, best_j = e, float(np.mean(js))
    return best


def focus_labels(ev: Evaluation, speed: float) -> list[str]:
    """The policies of the main history figure at ``speed`` (see the module docstring)."""
    learned = best_learned(ev, speed)
    actuators = learned.actuators if learned is not None else "both"
    out = [e.label for e in ev.entries if e.kind == "lqr" and e.actuators == actuators]
    if learned is not None:
        out.append(learned.label)
    out += [e.label for e in ev.entries if e.kind not in BASE_KINDS]  # MPC, optimum, ...
    return out


def write_plots(ev: Evaluation, out: Path) -> list[Path]:
    """Histories of the settling scenarios and of the first goal scenario per speed (focus
    policies, then all controllers in small multiples; no passive baseline), and the J box plot."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    by_scenario: dict[tuple[float, str], list[EpisodeBatch]] = {}
    baselines = {e.label for e in ev.entries if e.kind == "baseline"}  # the passive fish would dwarf the rest
    entries = {e.label: e for e in ev.entries}
    for (speed, sid, label), batch in ev.batches.items():
        if label not in baselines:
            by_scenario.setdefault((speed, sid), []).append(batch)
    for (speed, sid), batches in by_scenario.items():
        first = batches[0].scenario
        if not (first.settling or sid in ev.suite.goal_scenarios[:1]):
            continue
        seed = int(batches[0].seeds[0])
        title = f"{sid} at V̄ = {speed:g} m/s (seed {seed}): {first.description}"
        focus = set(focus_labels(ev, speed))
        chosen = [b for b in batches if b.label in focus] or batches
        written.append(
            plot_histories(chosen, out / f"history_{sid}_{speed:g}ms.png", title=_wrap(title), entries=entries)
        )
        if len(batches) > len(chosen):
            grid_title = _wrap(f"every controller, {sid} at V̄ = {speed:g} m/s (seed {seed})")
            grid_path = out / f"history_{sid}_{speed:g}ms_all.png"
            written.append(plot_small_multiples(batches, grid_path, title=grid_title, entries=entries))
    goal = tuple(s for s in ev.suite.goal_scenarios if any(k[1] == s for k in ev.episodes))
    if goal:
        written.append(plot_costs(ev, out / "J_box.png", goal))
    return written


def _wrap(text: str, width: int = 100) -> str:
    words, lines, line = text.split(), [], ""
    for w in words:
        if len(line) + len(w) + 1 > width:
            lines.append(line)
            line = w
        else:
            line = f"{line} {w}".strip()
    lines.append(line)
    return "\n".join(lines)


__all__ = ["best_learned", "focus_labels", "plot_costs", "plot_histories", "plot_small_multiples", "write_plots"]
