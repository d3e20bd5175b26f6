"""Formatting of numbers and tables (Markdown cells, mean ± CI, CSV rows): one place for every report."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any


def fmt_ci(mean: float, half: float, fmt: str) -> str:
    """``mean ± half`` with ``fmt`` ("–" for a non-finite mean, no ± without a finite half-width)."""
    if not math.isfinite(mean):
        return "–"
    text = fmt.format(mean)
    if math.isfinite(half) and half > 0:
        text += " ± " + fmt.format(half)
    return text


def sig_format(x: float) -> str:
    """A format with about three significant digits and no exponent."""
    x = abs(x)
    return "{:,.0f}" if x >= 100 else "{:.1f}" if x >= 10 else "{:.2f}" if x >= 0.1 else "{:.3f}"


def fmt_number(value: float | str) -> str:
    """A table cell: strings as they are, inf as "never", else 0 / 3 / 2 decimals by magnitude."""
    if isinstance(value, str):
        return value
    if math.isinf(value):
        return "never"
    if value == 0:
        return "0"
    if abs(value) >= 100:
        return f"{value:.0f}"
    if abs(value) >= 1:
        return f"{value:.2f}"
    return f"{value:.3f}"


def markdown_table(rows: list[dict], first: str) -> str:
    """Rows of dicts (same keys) as a Markdown table, ``first`` the label column."""
    keys = [first] + [k for k in rows[0] if k != first]

    def cell(text: str) -> str:
        return text.replace("|", "\\|")  # |θ| inside a Markdown table cell

    lines = ["| " + " | ".join(cell(k) for k in keys) + " |", "|" + "|".join("---" for _ in keys) + "|"]
    for row in rows:
        lines.append("| " + " | ".join(cell(fmt_number(row[k])) for k in keys) + " |")
    return "\n".join(lines)


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """Rows of dicts as CSV, floats with 6 significant digits (nothing written for no rows); the columns are every
    row's keys in order of appearance, a key a row lacks an empty cell (episodes cached before a column existed)."""
    if not rows:
        return
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        for r in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


__all__ = ["fmt_ci", "fmt_number", "markdown_table", "sig_format", "write_csv"]
