"""Measurements of TowFishWaves-v2's two-stage tow: segment convergence, MoorDyn agreement, rig slack
and peak tension, attenuation against a single cable. Each subcommand prints a Markdown table.

    nice python studies/tow_v2.py convergence   # secondary/primary segment counts, sea state 5
    nice python studies/tow_v2.py rigs          # neutral / lazy / floated: slack, peak/mean tension
    nice python studies/tow_v2.py moordyn       # v2 vs MoorDyn, calm shape and sea state 5
    nice python studies/tow_v2.py attenuation   # two-stage vs single cable, sea states 4-6

Passive fish (zero action), kicks off, fish started at trim; statistics after a 30 s start.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from towfish_env.envs.towfish_waves_v2 import TowFishWavesV2Env
from towfish_env.sea import cable
from towfish_env.sea.tow import rig as R

SKIP_S = 30.0


def run(rig: R.TowRig, speed: float, sea_state: int | None, seed: int, seconds: float, **kw) -> dict:
    """One passive episode of TowFishWaves-v2; per-step records after SKIP_S and the µs per step."""
    env = TowFishWavesV2Env(sea_state=sea_state, speed=speed, rig=rig, kick_rate=0.0, initial_pitch_deg=0.0,
                            pitch_fail_deg=90.0, depth_fail=1e3, **kw)  # fmt: skip
    env.reset(seed=seed)
    n = round(seconds / env.dt)
    keys = ("tension_N", "cable_slack", "depressor_z_m", "theta_deg", "depth_m", "stern_tension_N")
    rec = {k: np.empty(n) for k in keys}
    rec["stern_z_m"] = np.empty(n)
    a = np.zeros(env.action_space.shape)
    t0 = time.perf_counter()
    try:
        for k in range(n):
            _, _, term, _, info = env.step(a)
            for key in keys:
                rec[key][k] = info[key]
            rec["stern_z_m"][k] = env._waves[0, cable.W_DEP1 + 1]
            if term:
                raise RuntimeError(f"episode ended at step {k}: {info.get('failure')} {info.get('moordyn_error', '')}")
    finally:
        env.close()
    us = (time.perf_counter() - t0) / n * 1e6
    skip = round(SKIP_S / env.dt)
    out = {k: v[skip:] for k, v in rec.items()}
    out["us_per_step"] = us
    out["n_substeps"] = env.n_substeps
    out["dt"] = env.dt
    return out


def stats(r: dict) -> dict:
    """Tension mean/σ/max, slack %, peak/mean, depressor heave σ, fish pitch and depth σ."""
    t = r["tension_N"]
    return {
        "T_mean": float(t.mean()),
        "T_std": float(t.std()),
        "T_max": float(t.max()),
        "slack_pct": 100.0 * float(np.mean(r["cable_slack"])),
        "peak_over_mean": float(t.max() / t.mean()),
        "dep_z_std": float(r["depressor_z_m"].std()),
        "theta_std_deg": float(r["theta_deg"].std()),
        "depth_std": float(r["depth_m"].std()),
    }


def pooled(rig, speed, sea_state, seeds, seconds, **kw) -> dict:
    """Stats pooled over seeds (records concatenated)."""
    runs = [run(rig, speed, sea_state, s, seconds, **kw) for s in seeds]
    cat = {k: np.concatenate([r[k] for r in runs]) for k in runs[0] if isinstance(runs[0][k], np.ndarray)}
    out = stats(cat)
    out["us_per_step"] = float(np.median([r["us_per_step"] for r in runs]))
    out["n_substeps"] = runs[0]["n_substeps"]
    return out


COLS = ("T_mean", "T_std", "T_max", "slack_pct", "peak_over_mean", "dep_z_std", "theta_std_deg", "depth_std")


def _row(label: str, s: dict) -> str:
    return "| " + label + " | " + " | ".join(f"{s[c]:.4g}" for c in COLS) + " |"


HEADER = "| case | T mean (N) | σ_T (N) | T max (N) | slack % | max/mean | σ_zd (m) | σ_θ (°) | σ_depth (m) |"
RULE = "|---|" + "---:|" * len(COLS)


def _mesh_label(line: R.Line) -> str:
    return " + ".join(f"{length:g}/{n}" for length, n in line.section_list())


def mesh_rig(spec: str) -> R.TowRig:
    """The default rig with the meshes of ``spec``, e.g. "P:30/8,120/10 S:35/16,15/12": per line (P the
    primary from the stern, S the secondary from the depressor) its sections as length/segments."""
    rig = R.floated_rig()
    for part in spec.split():
        key, _, value = part.partition(":")
        name = {"P": "primary", "S": "secondary"}[key]
        sections = tuple((float(a), int(b)) for a, b in (x.split("/") for x in value.split(",")))
        line = dataclasses.replace(getattr(rig, name), segments=sum(n for _, n in sections), sections=sections)
        rig = dataclasses.replace(rig, **{name: line})
    return rig


def convergence(args) -> None:
    """The default (graded) rig, or ``--mesh``'s, refined line by line: every segment of one line split in
    ``f`` for each factor f (``Line.refined``: the grading kept), and the uniform meshes of ``--uniform``."""
    print(HEADER[:-2] + " | substeps | µs/step |")
    print(RULE + "---:|---:|")
    base = mesh_rig(args.mesh) if args.mesh else R.floated_rig()
    cases = [("mesh" if args.mesh else "default", base)]
    cases += [(f"secondary ×{f}", base.refined(secondary=f)) for f in args.refine if f > 1]
    cases += [(f"primary ×{f}", base.refined(primary=f)) for f in args.refine if f > 1]
    cases += [(f"uniform {p} + {s}", base.with_segments(primary=p, secondary=s)) for p, s in args.uniform]
    for speed in args.speeds:
        for label, rig in cases:
            kw = {"n_substeps": args.n_substeps} if args.n_substeps else {}
            s = pooled(rig, speed, 5, args.seeds, args.seconds, **kw)
            mesh = f"primary {_mesh_label(rig.primary)}, secondary {_mesh_label(rig.secondary)}"
            print(_row(f"{speed} m/s, {label} ({mesh})", s)[:-1] + f"| {s['n_substeps']} | {s['us_per_step']:.0f} |",
                  flush=True)  # fmt: skip


def rigs(args) -> None:
    print(HEADER)
    print(RULE)
    for speed in (0.5, 3.0):
        for name in ("neutral", "lazy", "floated"):
            s = pooled(R.RIGS[name](), speed, 5, args.seeds, args.seconds)
            print(_row(f"{speed} m/s, {name}", s), flush=True)
        for name in ("lazy", "floated"):  # the rope's knee at 100 N (1 % of break load) instead of 300 N
            s = pooled(R.RIGS[name](knee_tension=100.0), speed, 5, args.seeds, args.seconds)
            print(_row(f"{speed} m/s, {name}, knee 100 N", s), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("convergence")
    c.add_argument("--mesh", default="", help='a candidate mesh, e.g. "P:30/8,120/10 S:35/16,15/12"')
    c.add_argument("--speeds", type=float, nargs="+", default=[0.5, 3.0])
    c.add_argument("--n-substeps", type=int, default=None, help="sub-steps per control period (default: the env's)")
    c.add_argument("--refine", type=int, nargs="+", default=[2, 4], help="refinement factors of each line")
    c.add_argument("--uniform", type=lambda s: tuple(int(v) for v in s.split("+")), nargs="*", default=[(20, 20)],
                   help="uniform meshes PRIMARY+SECONDARY to compare, e.g. 20+20 40+40")  # fmt: skip
    c.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    c.add_argument("--seconds", type=float, default=330.0)
    r = sub.add_parser("rigs")
    r.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    r.add_argument("--seconds", type=float, default=330.0)
    a = sub.add_parser("attenuation")
    a.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    a.add_argument("--seconds", type=float, default=330.0)
    a.add_argument("--figures", default="docs/figures/tow_v2")
    m = sub.add_parser("moordyn")
    m.add_argument("--seed", type=int, default=0)
    m.add_argument("--seconds", type=float, default=330.0)
    m.add_argument("--settle", type=float, default=200.0, help="calm shape: MoorDyn's settling time (s)")
    args = ap.parse_args()
    {"convergence": convergence, "rigs": rigs, "moordyn": moordyn_cmd, "attenuation": attenuation}[args.cmd](args)


# ---- MoorDyn ---------------------------------------------------------------------------------


def static_positions(rg: R.TowRig, vbar: float, fbar: float, nose=(1.0, 0.0)):
    """Node positions and tensions of the static march (fish frame)."""
    from towfish_env.sea.tow import chain

    seg, node, dep = chain.pack(rg)
    n = seg.shape[0]
    px, pz, tens = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n)
    chain.static_march(seg, node, vbar, fbar, nose[0], nose[1], px, pz, tens)
    return px, pz, tens, dep


def moordyn_model(rg: R.TowRig, vbar: float, fbar: float, nose=(1.0, 0.0), dtm: float = 5e-4, offset: float = 2.0):
    """MoorDynTow with the ends at the static shape and the free points started ``offset`` m away."""
    from towfish_env.sea.tow import chain, reference

    px, pz, tens, _dep = static_positions(rg, vbar, fbar, nose)
    floats = {k for k, _ in chain.float_nodes(rg)}
    guesses = {
        k: (px[k] + offset, pz[k] + (-offset if k in floats else offset)) for k in reference.free_point_nodes(rg)
    }
    md = reference.MoorDynTow(rg, vbar, (px[0], pz[0]), (px[-1], pz[-1]), guesses, dtm=dtm)
    return md, px, pz, tens


def moordyn_static(rg: R.TowRig, vbar: float, fbar: float, settle_s: float = 200.0, dtm: float = 5e-4) -> dict:
    """Largest node distance between MoorDyn's settled shape and the static march, and the nose forces."""
    md, px, pz, tens = moordyn_model(rg, vbar, fbar, dtm=dtm)
    try:
        _, fn = md.settle(settle_s)
        prim, sec = md.node_positions()
        pts = np.concatenate([prim, sec[1:]])
        dev = float(np.hypot(pts[:, 0] - px, pts[:, 1] - pz).max())
        return {"max_dev_m": dev, "nose_force_x": float(fn[0]), "nose_force_z": float(fn[1]),
                "nose_T_md": md.nose_tension(), "nose_T": float(tens[-1])}  # fmt: skip
    finally:
        md.close()


def moordyn_sea(rg: R.TowRig, speed: float, sea_state: int, seed: int, seconds: float) -> tuple[dict, dict, float]:
    """The env's passive episode on its default chain and with ``cable="moordyn"`` (the same sea, fish
    and static start): (chain records, MoorDyn records, MoorDyn's µs per step)."""
    ours = run(rg, speed, sea_state, seed, seconds)
    theirs = run(rg, speed, sea_state, seed, seconds, cable="moordyn")
    return ours, theirs, theirs["us_per_step"]


def moordyn_cmd(args) -> None:
    rg = R.floated_rig()
    print("Calm sea, static shape (MoorDyn settled 200 s from free points started 2 m off):\n")
    print("| V̄ (m/s) | max node distance (m) | % of 200 m | nose force x MoorDyn / F̄ (N) | nose T MoorDyn / v2 (N) |")
    print("|---:|---:|---:|---:|---:|")
    for speed in (0.5, 3.0):
        fbar = TowFishWavesV2Env(speed=speed).params.tow_force(speed)
        s = moordyn_static(rg, speed, fbar, settle_s=args.settle)
        print(f"| {speed} | {s['max_dev_m']:.4f} | {s['max_dev_m'] / 2:.3f} | {s['nose_force_x']:.4g} / {fbar:.4g} | "
              f"{s['nose_T_md']:.4g} / {s['nose_T']:.4g} |", flush=True)  # fmt: skip
    print("\nSea state 5, passive fish, same sea and fish:\n")
    print("| V̄ | model | T mean (N) | σ_T (N) | T max (N) | slack % | σ_zd (m) | σ_θ (°) | σ_depth (m) |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    for speed in (0.5, 3.0):
        ours, theirs, md_us = moordyn_sea(rg, speed, 5, args.seed, args.seconds)
        for name, rec in (("v2", ours), ("MoorDyn", theirs)):
            s = stats(rec)
            print(
                f"| {speed} | {name} | {s['T_mean']:.4g} | {s['T_std']:.4g} | {s['T_max']:.4g} | "
                f"{s['slack_pct']:.3g} | {s['dep_z_std']:.4g} | {s['theta_std_deg']:.4g} | {s['depth_std']:.4g} |"
            )
        cost = f"v2 {ours['us_per_step']:.0f} us/step, cable='moordyn' {md_us:.0f} us/step"
        print(f"<!-- {speed} m/s: {cost} -->", flush=True)


def _psd(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    from scipy.signal import welch

    f, p = welch(x - x.mean(), fs=1.0 / dt, nperseg=min(1024, len(x)))
    return 2 * np.pi * f, p / (2 * np.pi)  # one-sided, per rad/s


def attenuation(args) -> None:
    """Two-stage (default rig, default integrator) vs single cable of the same length (explicit RK4), same
    seas and fish: σ ratios and PSDs."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    print("| V̄ (m/s) | sea state | σ_θ two-stage / single (°) | ratio | σ_depth two-stage / single (m) | ratio | "
          "σ_stern (m) |")  # fmt: skip
    print("|---:|---:|---:|---:|---:|---:|---:|")
    Path(args.figures).mkdir(parents=True, exist_ok=True)
    for speed in (0.5, 3.0):
        for ss in (4, 5, 6):
            recs = {}
            for name in ("floated", "single"):
                # the single steel cable by the explicit reference: on it the implicit step (7 sub-steps, the
                # nose segment's steel EA explicit in the fish's RK4) is off by up to 12 % in σ_θ, 19 % in
                # σ_depth and 65 % in σ_T (docs/waves.md)
                kw = {"integrator": "rk4"} if name == "single" else {}
                runs = [run(R.RIGS[name](), speed, ss, s, args.seconds, **kw) for s in args.seeds]
                recs[name] = {k: np.concatenate([r[k] for r in runs]) for k in ("theta_deg", "depth_m", "stern_z_m")}
                recs[name]["runs"] = runs
            two, one = recs["floated"], recs["single"]
            th2, th1 = two["theta_deg"].std(), one["theta_deg"].std()
            d2, d1 = two["depth_m"].std(), one["depth_m"].std()
            print(f"| {speed} | {ss} | {th2:.4g} / {th1:.4g} | {th2 / th1:.3f} | {d2:.4g} / {d1:.4g} | {d2 / d1:.3f} | "
                  f"{two['stern_z_m'].std():.3g} |", flush=True)  # fmt: skip
            if ss == 5:
                fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
                for ax, key, unit in ((axes[0], "theta_deg", "deg²·s/rad"), (axes[1], "depth_m", "m²·s/rad")):
                    top = 0.0
                    for name, style in (("floated", "-"), ("single", "--")):
                        w, p = _psd(recs[name]["runs"][0][key], 0.1)
                        ax.semilogy(w, p, style, label=f"{'two-stage' if name == 'floated' else 'single cable'}")
                        top = max(top, p.max())
                    ax.set_ylim(top * 1e-8, top * 3)
                    w, p = _psd(two["runs"][0]["stern_z_m"], 0.1)
                    ax2 = ax.twinx()
                    ax2.semilogy(w, p, ":", color="grey", label="stern heave (m²·s/rad)")
                    ax2.set_ylim(p.max() * 1e-4, p.max() * 3)
                    ax.set_xlim(0, 3)
                    ax.set_xlabel("ω (rad/s)")
                    ax.set_ylabel(f"{key} PSD ({unit})")
                    ax.legend(loc="upper right", fontsize=8)
                    ax2.legend(loc="lower left", fontsize=8)
                fig.suptitle(f"Sea state 5, {speed} m/s, passive fish, seed {args.seeds[0]}")
                fig.tight_layout()
                fig.savefig(Path(args.figures) / f"psd_{speed:g}ms.png", dpi=90)
                plt.close(fig)


if __name__ == "__main__":
    main()
