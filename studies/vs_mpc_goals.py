"""The MPC-imitation goals of docs/training.md from `towfish evaluate` output folders.

From the ``comparison.csv`` of a run against ``--reference mpc`` on suite_v1 ``kicks`` + ``pitch15_kicks``
at 0.5 and 3 m/s: per policy the pooled ratio at each speed, ``kicks`` at 3 m/s, and both speeds pooled
(the ratio of the summed pooled means, policy over MPC); from the ``optimum.md`` of a run on
suite_v2_deterministic with ``--optimum-cache``: the geometric mean (and worst) J / J* per speed.
Command: ``python studies/vs_mpc_goals.py --vs-mpc /tmp/eval --grid /tmp/grid``.
"""

from __future__ import annotations

import argparse
import csv
import re
from pathlib import Path


def vs_mpc_goals(folder: Path) -> dict[str, dict[str, float]]:
    """policy -> {pooled_0.5, pooled_3, kicks_3, both}: ratios to the MPC (mean J over mean J)."""
    rows = list(csv.DictReader(open(folder / "comparison.csv")))
    out: dict[str, dict[str, float]] = {}
    means: dict[str, dict[float, tuple[float, float]]] = {}
    for r in rows:
        speed, policy = float(r["speed"]), r["learned"]
        goals = out.setdefault(policy, {})
        if r["scenario"] == "goal (pooled)":
            goals[f"pooled_{speed:g}"] = float(r["ratio"])
            means.setdefault(policy, {})[speed] = (float(r["J_learned"]), float(r["J_lqr"]))
        elif r["scenario"] == "kicks" and speed == 3.0:
            goals["kicks_3"] = float(r["ratio"])
            goals["kicks_3_ci"] = (float(r["ratio_ci_low"]), float(r["ratio_ci_high"]))
    for policy, by_speed in means.items():
        if len(by_speed) == 2:
            out[policy]["both"] = sum(p for p, _ in by_speed.values()) / sum(m for _, m in by_speed.values())
    return out


def grid_goals(folder: Path) -> dict[str, dict[str, tuple[float, float]]]:
    """policy -> {speed: (geometric mean, worst)} J / J* from an evaluation's optimum.md."""
    text = (folder / "optimum.md").read_text()
    out: dict[str, dict[str, tuple[float, float]]] = {}
    for block in re.split(r"\*\*(?=[\d.]+ m/s\*\*)", text)[1:]:
        speed = block.split(" m/s")[0]
        header = next(line for line in block.splitlines() if line.startswith("| scenario"))
        policies = [c.strip().strip("`") for c in header.strip("|").split("|")[2:]]
        stats = {}
        for line in block.splitlines():
            for name in ("geometric mean", "worst"):
                if line.startswith(f"| {name} |"):
                    stats[name] = [c.strip().strip("*") for c in line.strip("|").split("|")[2:]]
        for p, g, w in zip(policies, stats["geometric mean"], stats["worst"], strict=True):
            if g != "–":
                out.setdefault(p, {})[speed] = (float(g), float(w))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vs-mpc", type=Path, action="append", default=[])
    parser.add_argument("--grid", type=Path, action="append", default=[])
    args = parser.parse_args(argv)
    for folder in args.vs_mpc:
        print(f"{folder}: policy | 0.5 pooled | 3 pooled | kicks 3 [CI] | both speeds")
        for policy, g in vs_mpc_goals(folder).items():
            lo, hi = g.get("kicks_3_ci", (float("nan"), float("nan")))
            print(
                f"  {policy} | {g.get('pooled_0.5', float('nan')):.3f} | {g.get('pooled_3', float('nan')):.3f} | "
                f"{g.get('kicks_3', float('nan')):.3f} [{lo:.2f}, {hi:.2f}] | {g.get('both', float('nan')):.4f}"
            )
    for folder in args.grid:
        print(f"{folder}: policy | grid J/J* geometric mean (worst) per speed")
        for policy, by_speed in grid_goals(folder).items():
            cells = " / ".join(f"{s}: {g:.3f} ({w:.2f})" for s, (g, w) in by_speed.items())
            print(f"  {policy} | {cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
