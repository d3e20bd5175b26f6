"""The MPC, the decoupled and the coupled LQR against the clairvoyant optimum J* on a deterministic TowFish3D-v0 grid.

    nice python -u benchmarks/towfish3d_optimum.py --steps 100 --write   # docs/results/towfish3d_grid.{csv,md}

Every case is a deterministic ``TowFish3D-v0`` episode (``actuators="all"``, no kicks) at 0.5 and 3 m/s: a yaw,
a roll, a combined yaw + roll + pitch start, and a cross-current step from the trim. Per case:

* ``lqr3d:all`` (the independent lateral and longitudinal LQRs side by side) and ``lqr3d:all:coupled`` (the
  full-state LQR), clipped to the limits;
* the MPC (:func:`towfish_env.control.mpc3d.mpc3d_policy`: :class:`towfish_env.control.model_mpc.ModelMPCPolicy` on
  the 6-DOF model through the model interface, :class:`~towfish_env.control.mpc.MPCConfig`'s horizon rules, the
  LQR's Riccati terminal cost; it knows the limits, not the current) and ``mpc:current``, the same MPC estimating
  the cross-current from its one-period prediction errors (the ``mpc3d:all:current`` spec);
* J* (:func:`towfish_env.control.optimum.solve_model_episode`): the episode's NLP on the same model, warm-started
  from each controller's episode, replayed in the env. Checks that can fail: J* ≤ every controller's J (else
  the solve stopped at a poor local minimum), the replay in the env agreeing with the NLP's objective (``j_nlp``
  vs ``j_star``; the env's compiled period against the NLP's rounded servo); with ``--fine`` the NLP with 10
  RK4 sub-steps per period from J*'s actions, replayed, agrees with J*.

Each finished case is kept in ``--cache`` (JSON) as it ends: an interrupted run resumes there. A case's key names
the MPC's revision (:data:`MPC_REVISION`); rows of earlier revisions stay in the cache and in the table (``--write``
writes every cached row). J* depends on the episode alone, so it is kept under its own key
(:func:`jstar_key`: case, speed, steps, ``--fine``; with its actions) and a new MPC revision reuses it (from an
earlier revision's row if it has none of its own yet); it is solved again, from the controllers' episodes and the
kept J* actions, only when a controller's J is below it (a better local minimum exists) or when none is kept.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from towfish_env.control.mpc import MPCConfig
from towfish_env.control.mpc3d import mpc3d_config, mpc3d_policy
from towfish_env.control.optimum import (
    Episode,
    InfeasibleEpisodeError,
    model_problem,
    model_rollout,
    solve_model_episode,
)
from towfish_env.models.towfish3d import TOWFISH3D, LQR3DPolicy

ROOT = Path(__file__).resolve().parents[1]
SPEEDS = (0.5, 3.0)
CASES = {
    "yaw15": ({}, {"initial_yaw_deg": 15.0, "initial_roll_deg": 0.0}),
    "roll10": ({}, {"initial_yaw_deg": 0.0, "initial_roll_deg": 10.0}),
    "yaw15_roll10_pitch15": ({}, {"state": TOWFISH3D.attitude_state(15.0, 10.0, 15.0).tolist()}),
    "current0.1": ({"current": 0.1, "current_time": 0.5}, {"initial_yaw_deg": 0.0, "initial_roll_deg": 0.0}),
}
"""label -> (env kwargs, reset options); every case has ``kick_rate=0`` and ``actuators="all"``."""
CONTROLLERS = ("mpc", "mpc:current", "lqr3d:all", "lqr3d:all:coupled")
MPC_REVISION = "env_problem_low_speed"
"""The MPC of the rows this script writes: below :data:`towfish_env.control.mpc3d.ENV_PROBLEM_BELOW` (1 m/s) it
solves the env problem, above it the servo-path relaxation with its paths held to the env's ramp; the clairvoyant
references also told the episode's end (``mpc:clairvoyant-end``). ``economic``: the MPC at its own revision with
``mpc:current-economic`` (``mpc3d_policy(current=True, economic="rotated")``) and its clairvoyant form; not kept (it
gained 0.2 % of J* at 3 m/s over 10 s and lost much at 0.5 m/s). ``path_hold``: the relaxation, held, at every
speed; rows without a revision in their key are the MPC before the hold (paths free within each period; no
``mpc:current``)."""
MPC_NAMES = {"mpc": "mpc3d:all", "mpc:current": "mpc3d:all:current"}
JSTAR_FIELDS = ("j_star", "j_nlp", "jstar_cpu_s", "jstar_iter", "j_relax", "gap_relax_pct", "jstar_start",
                "jstar_starts", "active")  # fmt: skip
"""The fields of a row that are J*'s (the episode's, not the controllers')."""
J_STAR_OPTIONS = {"ipopt.max_iter": 300, "ipopt.mu_init": 1e-3, "ipopt.tol": 1e-6}
"""IPOPT for J*: a small initial barrier keeps the iterates near the (feasible) controller episodes it starts from
(the adaptive barrier strategy wandered off feasibility on the 6-DOF NLP)."""
J_STAR_SUBSTEPS = 5
"""RK4 sub-steps per 0.1 s period in J*'s NLP: the env's; the replay in the env, which J* is, checks the NLP to
:data:`~towfish_env.control.optimum.REPLAY_RTOL` on every case (``j_nlp`` vs ``j_star``)."""


def episode(label: str, speed: float, steps: int) -> Episode:
    kwargs, options = CASES[label]
    return Episode(
        speed=speed, actuators="all", env_kwargs={"kick_rate": 0.0, **kwargs}, reset_options=options, seed=0,
        max_steps=steps, label=f"{label} @ {speed} m/s", env_id="TowFish3D-v0",
    )  # fmt: skip


def mpc_config(speed: float) -> MPCConfig:
    """The MPC's config at ``speed``: :func:`towfish_env.control.mpc3d.mpc3d_config` (also the ``mpc3d`` spec's)."""
    return mpc3d_config(speed)


def controller(name: str, speed: float):
    if name in MPC_NAMES:  # the mpc3d spec's policy (its config at each observed speed is mpc_config's)
        return mpc3d_policy("all", current=name == "mpc:current")
    return LQR3DPolicy("all", coupled=name.endswith(":coupled"))


def jstar_key(label: str, speed: float, steps: int, fine: bool) -> str:
    """The cache key of an episode's J* (what J* depends on: not the MPC's revision)."""
    return f"jstar|{label}|{speed}|{steps}|fine={fine}"


def cached_jstar(cache: dict, label: str, speed: float, steps: int, fine: bool) -> dict | None:
    """The kept J* of an episode: its own entry, else the lowest J* of the cached rows of that episode (an earlier
    revision's, without actions), else None."""
    key = jstar_key(label, speed, steps, fine)
    if key in cache:
        return cache[key]
    rows = [r for k, r in cache.items() if not k.startswith("jstar|") and k.split("|")[:4] == key.split("|")[1:]]
    rows = [r for r in rows if math.isfinite(r.get("j_star", math.nan))]
    if not rows:
        return None
    best = min(rows, key=lambda r: r["j_star"])
    return {f: best[f] for f in JSTAR_FIELDS if f in best}


def solve_jstar(label: str, speed: float, steps: int, warm: dict, kept: dict | None = None) -> dict:
    """J* of an episode from the controllers' episodes ``warm`` (name -> actions) and the ``kept`` J*'s actions:
    the :data:`JSTAR_FIELDS` and ``actions``; never above ``kept`` (its value is kept when no start beats it).
    Raises InfeasibleEpisodeError when no start converges."""
    ep = episode(label, speed, steps)
    starts = dict(warm)
    if kept is not None and "actions" in kept:
        starts["jstar (kept)"] = np.asarray(kept["actions"], float)
    t0 = time.process_time()
    opt = solve_model_episode(ep, starts, J_STAR_OPTIONS, n_substeps=J_STAR_SUBSTEPS)
    out = dict(j_star=opt.j_star, j_nlp=opt.j_nlp, jstar_cpu_s=time.process_time() - t0, jstar_iter=opt.iterations)
    out.update(j_relax=opt.j_relax, gap_relax_pct=100.0 * opt.gap if opt.gap is not None else math.nan)
    replays = {k: v for k, v in opt.starts.items() if k.startswith("replay ") and math.isfinite(v)}
    out["jstar_start"] = min(replays, key=replays.get).removeprefix("replay ")
    out["jstar_starts"] = "; ".join(f"{k} {v:.6g}" for k, v in opt.starts.items())
    out["active"] = ", ".join(f"{k} {100 * v:.1f} %" for k, v in opt.active.items() if v > 0) or "-"
    out["actions"] = np.asarray(opt.actions, float).tolist()
    if kept is not None and kept["j_star"] < out["j_star"] and "actions" in kept:
        return {**kept, "jstar_cpu_s": kept.get("jstar_cpu_s", 0.0) + out["jstar_cpu_s"]}
    return out


def keeps(kept: dict | None, new: dict) -> bool:
    """Whether a new J* solve may replace the kept one in the cache: it is no higher (a kept J* without actions,
    from an earlier revision's row, stays when the new solve ends above it; nothing lower is lost)."""
    return kept is None or new["j_star"] <= kept["j_star"] * (1.0 + 1e-9)


def save_cache(cache: dict, path: Path) -> None:
    """Write the cache atomically (a temporary file renamed over it: an interrupted write loses nothing)."""
    from towfish_agents.common.run_folder import write_text_atomic

    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(cache, indent=1, default=float))


def run_case(label: str, speed: float, steps: int, fine: bool, cache: dict | None = None) -> dict:
    """One grid row: every controller's episode, and J* (kept in ``cache`` under :func:`jstar_key`, reused when no
    controller beats it)."""
    cache = {} if cache is None else cache
    ep = episode(label, speed, steps)
    row: dict = {"case": label, "speed": speed, "steps": steps, "mpc_revision": MPC_REVISION, "load": load_average()}
    warm = {}
    for name in CONTROLLERS:
        policy = controller(name, speed)
        t0 = time.process_time()
        ro = model_rollout(ep, policy)
        print(f"  {label} {speed} m/s {name}: J {ro.cost:.6g} ({time.process_time() - t0:.0f} s CPU)", flush=True)
        row[f"J[{name}]"] = ro.cost
        row[f"stop_hits[{name}]"] = ro.stop_hits
        row[f"failed[{name}]"] = ro.terminated
        if name in MPC_NAMES:
            tag = name.replace(":", "_").replace("-", "_")
            row[f"{tag}_cpu_s"] = time.process_time() - t0
            row[f"{tag}_solver_failures"] = policy.failures
            row[f"{tag}_iter_median"] = float(np.median(policy.iterations))
        if not ro.terminated:
            warm[name] = ro.actions
    key = jstar_key(label, speed, steps, fine)
    kept = cached_jstar(cache, label, speed, steps, fine)
    beaten = kept is not None and any(row[f"J[{n}]"] < kept["j_star"] * (1 - 1e-9) for n in warm)
    if kept is None or beaten:
        try:
            new = solve_jstar(label, speed, steps, warm, kept)
        except InfeasibleEpisodeError as err:  # no start converged within the iteration cap: no J*, said so
            row.update(j_star=math.nan, j_nlp=math.nan, jstar_start=str(err))
            for name in CONTROLLERS:
                row[f"J/J*[{name}]"] = math.nan
            return row
        if keeps(kept, new):
            kept = cache[key] = new
        row["jstar_solved"] = "beaten by a controller: solved again" if beaten else "solved"
    else:
        row["jstar_solved"] = "kept"
    row.update({f: kept[f] for f in JSTAR_FIELDS if f in kept})
    for name in CONTROLLERS:
        row[f"J/J*[{name}]"] = row[f"J[{name}]"] / row["j_star"]
    row["jstar_below_all"] = all(row["j_star"] <= row[f"J[{n}]"] * (1 + 1e-9) for n in CONTROLLERS)
    if fine:
        fine_opt = solve_model_episode(ep, {"jstar": kept["actions"]}, J_STAR_OPTIONS, n_substeps=10)
        row["j_star_fine"] = fine_opt.j_star
        row["fine_rel_diff"] = (fine_opt.j_star - row["j_star"]) / row["j_star"]
    return row


def clairvoyant_mpc(label: str, speed: float, steps: int) -> dict:
    """The MPC told the episode's cross-current in advance (``known_disturbances``: J*'s knowledge, not a
    controller), ``mpc:clairvoyant``, and told the episode's end too (``episode_steps``: the periods past it cost
    nothing, nor does its end), ``mpc:clairvoyant-end``: J and CPU, to split J*'s lead over ``mpc:current`` into
    knowing the current before it comes, knowing the end, and the MPC itself."""
    ep = episode(label, speed, steps)
    _, _, dist = model_problem(ep, J_STAR_SUBSTEPS)
    out = {}
    for name, end in (("mpc:clairvoyant", None), ("mpc:clairvoyant-end", steps)):
        known = np.asarray(dist, float).reshape(steps, -1)
        policy = mpc3d_policy("all", known_disturbances=known, episode_steps=end)
        t0 = time.process_time()
        ro = model_rollout(ep, policy)
        cpu = time.process_time() - t0
        print(f"  {label} {speed} m/s {name}: J {ro.cost:.6g} ({cpu:.0f} s CPU)", flush=True)
        tag = name.replace(":", "_").replace("-", "_")
        out.update({f"J[{name}]": ro.cost, f"{tag}_cpu_s": cpu, f"{tag}_solver_failures": policy.failures})
    return out


def write_table(rows: list[dict], out: Path, command: str, loads: list[str]) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(out.with_suffix(".csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    cols = ["case", "speed", "steps", "mpc_revision", "j_star", "j_nlp", "j_relax", "gap_relax_pct", "J/J*[mpc]",
            "J/J*[mpc:current]", "J/J*[mpc:clairvoyant]", "J/J*[mpc:clairvoyant-end]", "J/J*[lqr3d:all]",
            "J/J*[lqr3d:all:coupled]", "jstar_below_all", "jstar_solved", "jstar_start", "active",
            "mpc_solver_failures", "mpc_current_solver_failures", "mpc_cpu_s", "mpc_current_cpu_s",
            "mpc_clairvoyant_cpu_s", "mpc_clairvoyant_end_cpu_s", "jstar_cpu_s", "load"]  # fmt: skip
    if any("fine_rel_diff" in r for r in rows):
        cols.insert(8, "fine_rel_diff")

    def fmt(v):
        if isinstance(v, float):
            return f"{v:.4f}" if abs(v) < 1e4 else f"{v:.4g}"
        return str(v)

    lines = [f"Command: `{command}`", "", f"Load average (`uptime`) of this run, start / end: {loads[0]} / {loads[1]}"]
    lines += ["(a case read from the cache keeps its own in the csv's `load`, where recorded; CPU: the process's)"]
    lines += ["", "Every case of the cache, from this and earlier runs; `mpc_revision` empty: the MPC before its servo "
              "paths were held to the env's ramp (free within each period), and no `mpc:current`; `path_hold`: held, "
              "the relaxation at every speed; `economic`: the env problem below 1 m/s, and `mpc:current-economic` "
              "(not kept); `env_problem_low_speed`: the env problem below 1 m/s, the clairvoyant MPC also told the "
              "episode's end. J* is the episode's, kept across revisions (`jstar_solved`)."]  # fmt: skip
    lines += [""]
    lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(fmt(r.get(c, "")) for c in cols) + " |" for r in rows]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")


def load_average() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=100, help="episode length (control periods of 0.1 s)")
    parser.add_argument("--speeds", type=float, nargs="+", default=list(SPEEDS))
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--fine", action="store_true", help="also solve with 10 RK4 sub-steps per period")
    parser.add_argument("--cache", type=Path, default=ROOT / "docs" / "results" / "towfish3d_grid_cache.json")
    parser.add_argument(
        "--clairvoyant",
        action="store_true",
        help="add to each case the MPC told the current in advance (mpc:clairvoyant, a reference)",
    )
    parser.add_argument("--write", action="store_true", help="write docs/results/towfish3d_grid.{csv,md}")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "towfish3d_grid")
    args = parser.parse_args()
    if not 1 <= args.steps <= 600:
        raise SystemExit(f"--steps must be in [1, 600], got {args.steps}")
    cache = json.loads(args.cache.read_text()) if args.cache.exists() else {}
    loads, rows = [load_average()], []
    for speed in args.speeds:
        for label in args.cases:
            key = f"{label}|{speed}|{args.steps}|fine={args.fine}|mpc={MPC_REVISION}"
            if key not in cache:
                cache[key] = run_case(label, speed, args.steps, args.fine, cache)
                save_cache(cache, args.cache)
            if args.clairvoyant and "J[mpc:clairvoyant-end]" not in cache[key]:
                extra = clairvoyant_mpc(label, speed, args.steps)
                j_star = cache[key]["j_star"]
                for name in ("mpc:clairvoyant", "mpc:clairvoyant-end"):
                    extra[f"J/J*[{name}]"] = extra[f"J[{name}]"] / j_star if j_star else math.nan
                cache[key].update(extra)
                save_cache(cache, args.cache)
            rows.append(cache[key])
            r = rows[-1]
            print(f"{label} {speed} m/s: J* {r['j_star']:.6g}, J/J* mpc {r['J/J*[mpc]']:.4f} mpc:current "
                  f"{r['J/J*[mpc:current]']:.4f} lqr {r['J/J*[lqr3d:all]']:.4f} coupled "
                  f"{r['J/J*[lqr3d:all:coupled]']:.4f}", flush=True)  # fmt: skip
    loads.append(load_average())
    command = "nice python -u benchmarks/towfish3d_optimum.py " + " ".join(
        [f"--steps {args.steps}", "--speeds", *map(str, args.speeds), "--cases", *args.cases,
         *(["--fine"] if args.fine else []), *(["--clairvoyant"] if args.clairvoyant else []), "--write"]
    )  # fmt: skip
    if args.write:  # every cached row (earlier runs and revisions too), this run's marked by its command
        every = sorted(
            (r for k, r in cache.items() if not k.startswith("jstar|")),
            key=lambda r: (r.get("mpc_revision", ""), r["steps"], -r["speed"], r["case"]),
        )
        write_table(every, args.out, command, loads)
        print(f"wrote {args.out}.csv/.md")
    else:
        print("not written (pass --write)")
    ratios = [r["J/J*[mpc]"] for r in rows if math.isfinite(r["J/J*[mpc]"])]
    if ratios:
        worst = max(ratios)
        print(f"worst J_MPC / J*: {worst:.4f} (goal <= 1.02: {'met' if worst <= 1.02 else 'missed'})")
    missing = [f"{r['case']} @ {r['speed']}" for r in rows if not math.isfinite(r["j_star"])]
    if missing:
        print(f"no J* (no start converged within {J_STAR_OPTIONS['ipopt.max_iter']} iterations): {missing}")


if __name__ == "__main__":
    main()
