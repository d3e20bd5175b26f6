"""The one set of episode metrics (cost, RMS/peak, settling, saturation, actuator wear) and their
statistics (Student-t mean CI, paired bootstrap ratio of mean J), computed from recorded episodes."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.stats

from towfish_agents.evaluation.rollout import FLAG_KEYS, EpisodeBatch

SETTLING_BAND = 0.02
"""Settling band: 2 % of the initial pitch."""
METRICS = (
    # key, header, format
    ("J", "J", "{:.2f}"),
    ("rms_pitch_deg", "RMS θ (°)", "{:.2f}"),
    ("peak_pitch_deg", "peak θ (°)", "{:.2f}"),
    ("rms_depth_m", "RMS b3 (m)", "{:.3f}"),
    ("peak_depth_m", "peak b3 (m)", "{:.3f}"),
    ("settling_s", "settle (s)", "{:.1f}"),
    ("fin_saturated", "fin sat %", "{:.1f}"),
    ("fin_rate_limited", "fin rate %", "{:.1f}"),
    ("force_saturated", "force sat %", "{:.1f}"),
    ("rail_stop", "rail %", "{:.1f}"),
    ("rms_fin_deg", "RMS δS (°)", "{:.2f}"),
    ("rms_force_N", "RMS u_m̄ (N)", "{:.1f}"),
)
"""The per-episode metrics of the evaluation tables, in column order."""
METRICS_3D = (
    ("rms_roll_deg", "RMS φ (°)", "{:.2f}"),
    ("peak_roll_deg", "peak φ (°)", "{:.2f}"),
    ("rms_yaw_deg", "RMS ψ (°)", "{:.2f}"),
    ("peak_yaw_deg", "peak ψ (°)", "{:.2f}"),
    ("rms_y_m", "RMS y (m)", "{:.3f}"),
    ("rudder_saturated", "rudder sat %", "{:.1f}"),
    ("lateral_rail_stop", "lat. rail %", "{:.1f}"),
    ("rms_rudder_deg", "RMS δR (°)", "{:.2f}"),
    ("rms_force_y_N", "RMS u_y (N)", "{:.1f}"),
)
"""The lateral-directional metrics of TowFish3D-v0 episodes (tables of a TowFish3D suite add these columns)."""
WEAR_METRICS = (
    # key, header, format
    ("fin_travel_deg", "fin travel (°)", "{:.0f}"),
    ("fin_rate_rms_deg_s", "RMS δ̇S (°/s)", "{:.2f}"),
    ("mass_travel_m", "mass travel (m)", "{:.3f}"),
    ("force_rms_N", "RMS u_m̄ (N)", "{:.1f}"),
)
"""Actuator wear per episode (:func:`wear_metrics`): what J barely charges, so a chattering policy
shows here. A table of their own (``wear.md``), beside the J tables whose columns stay as they are."""


def settling_time(y: np.ndarray, dt: float, initial: float, band: float = SETTLING_BAND) -> float:
    """Time after which |y| stays within ``band`` · |initial|, for samples y_k at t = k·dt.

    0.0 if y never leaves the band; ``math.inf`` if it is still outside at the last sample:
    it never settles within the record (a failed episode included). NaN samples (after an
    episode's end) are dropped. Metrics that do not measure settling report NaN ("not measured").
    """
    bound = band * abs(initial)
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    outside = np.flatnonzero(np.abs(y) > bound)
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    return math.inf if last == y.size - 1 else (last + 1) * dt


def rms(y: np.ndarray) -> float:
    """Root mean square of the finite samples."""
    y = np.asarray(y, dtype=float)
    return float(np.sqrt(np.mean(y[np.isfinite(y)] ** 2)))


def peak(y: np.ndarray) -> float:
    """max |y| over the finite samples."""
    y = np.asarray(y, dtype=float)
    return float(np.max(np.abs(y[np.isfinite(y)])))


def episode_metrics(
    batch: EpisodeBatch, initial_pitch_deg: float | None = None, settling: bool | None = None
) -> list[dict[str, Any]]:
    """Per-episode metrics (saturation flags in % of the episode's steps).

    ``initial_pitch_deg`` (the settling reference) and ``settling`` (measure it at all) default
    to the batch's scenario: its ``reset_options`` and ``settling`` flag.
    """
    if initial_pitch_deg is None:
        options = batch.scenario.reset_options if batch.scenario is not None else {}
        initial_pitch_deg = float(options.get("initial_pitch_deg", 0.0))
    if settling is None:
        settling = bool(batch.scenario.settling) if batch.scenario is not None else True
    out = []
    for i in range(batch.seeds.size):
        tr = {k: v[i][np.isfinite(v[i])] for k, v in batch.traces.items()}
        fl = {k: v[i][np.isfinite(v[i])] for k, v in batch.flags.items()}
        row = {
            "seed": int(batch.seeds[i]),
            "J": float(batch.cost[i]),
            "rms_pitch_deg": rms(tr["theta_deg"]),
            "peak_pitch_deg": peak(tr["theta_deg"]),
            "rms_depth_m": rms(tr["depth_m"]),
            "peak_depth_m": peak(tr["depth_m"]),
            "settling_s": settling_time(tr["theta_deg"], batch.dt, initial_pitch_deg) if settling else math.nan,
            "rms_fin_deg": rms(tr["delta_s_deg"][1:]),  # the commands, not the reset's zero
            "rms_force_N": rms(tr["u_mbar_N"][1:]),
            "failed": bool(batch.failed[i]),
            "steps": int(batch.steps[i]),
            "solver_failures": math.nan if batch.solver_failures is None else float(batch.solver_failures[i]),
        }
        for k in dict.fromkeys((*FLAG_KEYS, *fl)):  # a flag the env does not report: NaN
            row[k] = 100.0 * float(np.mean(fl[k])) if k in fl and fl[k].size else math.nan
        if "roll_deg" in tr:  # a TowFish3D-v0 episode
            row.update(
                rms_roll_deg=rms(tr["roll_deg"]),
                peak_roll_deg=peak(tr["roll_deg"]),
                rms_yaw_deg=rms(tr["yaw_deg"]),
                peak_yaw_deg=peak(tr["yaw_deg"]),
                rms_y_m=rms(tr["y_m"]),
                rms_rudder_deg=rms(tr["delta_r_deg"][1:]),
                rms_force_y_N=rms(tr["u_y_N"][1:]),
            )
        out.append(row)
    return out


def total_variation(y: np.ndarray) -> float:
    """Σ |y_{k+1} − y_k| over the finite samples: the distance an actuator travels."""
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    return float(np.sum(np.abs(np.diff(y)))) if y.size > 1 else 0.0


def wear_metrics(batch: EpisodeBatch) -> list[dict[str, Any]]:
    """Per episode: fin travel Σ|Δδ_S| (deg, from the reset's δ_S), the RMS fin rate Δδ_S/dt (deg/s),
    the moving mass's travel Σ|Δr₁| (m) and the RMS commanded mass force u_m̄ (N, commands only)."""
    out = []
    for i in range(batch.seeds.size):
        fin = batch.traces["delta_s_deg"][i]
        fin = fin[np.isfinite(fin)]
        rate = np.diff(fin) / batch.dt
        out.append(
            {
                "seed": int(batch.seeds[i]),
                "fin_travel_deg": total_variation(fin),
                "fin_rate_rms_deg_s": rms(rate) if rate.size else 0.0,
                "mass_travel_m": total_variation(batch.traces["r1_m"][i]),
                "force_rms_N": rms(batch.traces["u_mbar_N"][i][1:]),
            }
        )
    return out


def summarize_wear(batches: dict[tuple[float, str, str], EpisodeBatch]) -> list[dict[str, Any]]:
    """Mean and CI half-width of every :data:`WEAR_METRICS` per (speed, scenario, policy) with recorded
    trajectories (episodes reused from a CSV have none and are left out)."""
    rows = []
    for (speed, scenario_id, label), batch in batches.items():
        eps = wear_metrics(batch)
        row: dict[str, Any] = {"speed": speed, "scenario": scenario_id, "policy": label, "n": len(eps)}
        for key, _, _ in WEAR_METRICS:
            m, h = mean_ci([e[key] for e in eps])
            row[key] = m
            row[key + "_ci95"] = h
        rows.append(row)
    return rows


def pooled_flag_percent(batch: EpisodeBatch, key: str) -> float:
    """% of all steps of all episodes with flag ``key`` set (steps pooled, not a mean of episodes)."""
    return 100 * float(np.nansum(batch.flags[key])) / int(batch.steps.sum())


def late_rms(batch: EpisodeBatch, i: int, start_s: float) -> float | None:
    """RMS of θ of episode ``i`` over the samples after ``start_s`` (None if it ended before)."""
    first = round(start_s / batch.dt) + 1
    end = int(batch.steps[i]) + 1
    if end <= first:
        return None
    return rms(batch.traces["theta_deg"][i, first:end])


def mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """Mean and half-width of its Student-t confidence interval over the finite values (NaN
    half-width for n < 2; an unsettled episode's inf is left out, the table says "> 60")."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan
    if x.size < 2:
        return float(x[0]), math.nan
    half = scipy.stats.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)
    return float(x.mean()), float(half)


def ratio_of_means_ci(
    learned: np.ndarray, reference: np.ndarray, level: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """mean(learned)/mean(reference) on paired episodes, with a paired bootstrap CI (BCa)."""
    learned = np.asarray(learned, dtype=float)
    reference = np.asarray(reference, dtype=float)
    ratio = float(learned.mean() / reference.mean())
    if learned.size < 3 or (np.allclose(learned, learned[0]) and np.allclose(reference, reference[0])):
        return ratio, math.nan, math.nan

    def stat(a, b, axis=-1):
        return a.mean(axis=axis) / b.mean(axis=axis)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # BCa warns on degenerate resamples; the percentile fallback covers it
        res = scipy.stats.bootstrap(
            (learned, reference),
            stat,
            paired=True,
            vectorized=True,
            n_resamples=4999,
            confidence_level=level,
            method="BCa",
            rng=np.random.default_rng(seed),
        )
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        boot = res.bootstrap_distribution
        lo, hi = (float(q) for q in np.quantile(boot, [(1 - level) / 2, (1 + level) / 2]))
    return ratio, lo, hi


def summarize(results: dict[tuple[float, str, str], list[dict]]) -> list[dict[str, Any]]:
    """Mean and CI half-width of every metric per (speed, scenario, policy)."""
    rows = []
    for (speed, scenario_id, label), eps in results.items():
        row: dict[str, Any] = {"speed": speed, "scenario": scenario_id, "policy": label, "n": len(eps)}
        for key, _, _ in (*METRICS, *(METRICS_3D if eps and "rms_roll_deg" in eps[0] else ())):
            m, h = mean_ci([e[key] for e in eps])
            row[key] = m
            row[key + "_ci95"] = h
        row["failures"] = int(sum(e["failed"] for e in eps))
        solver = [e.get("solver_failures", math.nan) for e in eps]
        row["solver_failures"] = int(sum(solver)) if solver and all(math.isfinite(v) for v in solver) else math.nan
        row["solves"] = int(sum(e["steps"] for e in eps)) if math.isfinite(row["solver_failures"]) else math.nan
        rows.append(row)
    return rows


def paired_comparison(
    results: dict[tuple[float, str, str], list[dict]],
    pairs: Sequence[tuple[str, str]],
    goal_scenarios: Sequence[str],
) -> list[dict[str, Any]]:
    """Learned/reference ratio of mean J on the same episodes, per speed and scenario, and pooled
    over the goal scenarios; ``pairs``: (learned label, reference label)."""
    rows = []
    speeds = sorted({k[0] for k in results})
    for learned, ref in pairs:
        for speed in speeds:
            pooled_l, pooled_r = [], []
            scenario_ids = [k[1] for k in results if k[0] == speed and k[2] == learned]
            for sid in scenario_ids:
                a, b = results.get((speed, sid, learned)), results.get((speed, sid, ref))
                if not a or not b:
                    continue
                if [e["seed"] for e in a] != [e["seed"] for e in b]:
                    raise ValueError(f"paired comparison of {learned} and {ref} on {sid} needs the same seeds")
                jl = np.array([e["J"] for e in a])
                jr = np.array([e["J"] for e in b])
                rows.append(_ratio_row(speed, sid, learned, ref, jl, jr))
                if sid in goal_scenarios:
                    pooled_l.append(jl)
                    pooled_r.append(jr)
            if pooled_l:
                jl, jr = np.concatenate(pooled_l), np.concatenate(pooled_r)
                rows.append(_ratio_row(speed, "goal (pooled)", learned, ref, jl, jr))
    return rows


def _ratio_row(speed: float, sid: str, learned: str, ref: str, jl: np.ndarray, jr: np.ndarray) -> dict[str, Any]:
    ratio, lo, hi = ratio_of_means_ci(jl, jr)
    return {
        "speed": speed,
        "scenario": sid,
        "learned": learned,
        "lqr": ref,
        "n": int(jl.size),
        "J_learned": float(jl.mean()),
        "J_lqr": float(jr.mean()),
        "ratio": ratio,
        "ratio_ci_low": lo,
        "ratio_ci_high": hi,
        "learned_better_frac": float(np.mean(jl < jr)),
    }


CVAR_LEVEL = 0.05
"""Tail share of the worst-case cost: CVaR_5% J = mean J of the worst 5 % of episodes (at least one)."""


def cvar(values: Sequence[float], level: float = CVAR_LEVEL) -> float:
    """Mean of the worst (largest) ``level`` share of ``values``, at least one value."""
    v = np.sort(np.asarray(values, dtype=float))[::-1]
    k = max(1, math.ceil(level * v.size - 1e-9))
    return float(np.mean(v[:k]))


def at_limit_percent(batch: EpisodeBatch) -> np.ndarray:
    """Per episode: % of its steps with any actuator limit active (fin angle or rate, force, stop)."""
    any_flag = None
    for key in batch.flags:
        flags = np.nan_to_num(batch.flags[key], nan=0.0) > 0.5
        any_flag = flags if any_flag is None else any_flag | flags
    steps = np.maximum(batch.steps, 1)
    return 100.0 * any_flag.sum(axis=1) / steps


def robustness_rows(
    batches: dict[tuple[float, str, str], EpisodeBatch], results: dict[tuple[float, str, str], list[dict]]
) -> list[dict[str, Any]]:
    """Safe-control-gym-style robustness per (speed, scenario, policy): failure rate, share of
    steps at a limit, mean J and the worst-5 % J (CVaR)."""
    rows = []
    for key, eps in results.items():
        speed, sid, label = key
        j = [e["J"] for e in eps]
        rows.append(
            {
                "speed": speed,
                "scenario": sid,
                "policy": label,
                "n": len(eps),
                "failure_rate_pct": 100.0 * float(np.mean([e["failed"] for e in eps])),
                "at_limit_pct": float(np.mean(at_limit_percent(batches[key]))) if key in batches else math.nan,
                "J_mean": float(np.mean(j)),
                "J_cvar5": cvar(j),
            }
        )
    return rows


__all__ = [
    "CVAR_LEVEL",
    "METRICS",
    "METRICS_3D",
    "SETTLING_BAND",
    "WEAR_METRICS",
    "at_limit_percent",
    "cvar",
    "episode_metrics",
    "late_rms",
    "mean_ci",
    "paired_comparison",
    "peak",
    "pooled_flag_percent",
    "ratio_of_means_ci",
    "rms",
    "robustness_rows",
    "settling_time",
    "summarize",
    "summarize_wear",
    "total_variation",
    "wear_metrics",
]
