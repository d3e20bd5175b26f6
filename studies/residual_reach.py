"""Is a residual agent's miss its reach or its fit? Per speed band, on saved MPC labels and on the grid.

For a residual agent ``a = clip(a_LQR + s · clip(n, −1, 1), −1, 1)`` (network output ``n``, reach ``s``):

* on the MPC labels of a ``labels.npz`` (``pretrain.labels_from``'s format), per speed band: the share of
  labels whose needed residual ``(a_MPC − a_LQR) / s`` lies outside ±1 per channel (beyond the reach:
  the residual cannot take the MPC's action), the share of states where the network sits at its bound
  (|n| ≥ 0.999), and the RMS action error ``a − a_MPC`` of the agent (the fit);
* on the deterministic grid (``suite_v2_deterministic``) at each speed: per scenario the agent's J, the
  share of steps with the network at its bound per channel, and the share of steps where the clipped
  residual action differs from the unclipped one (the bound bites).

Command: ``python studies/residual_reach.py --agent pretrained:ppo_residual_dagger_mpc_ft
--labels docs/results/vs_mpc/dagger_finetune_labels.npz`` (no MPC solve: the labels are reused).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

BANDS = ((0.5, 0.75), (0.75, 1.5), (1.5, 2.5), (2.5, 3.0))
"""Speed bands (m/s) of the label statistics: around the grid's 0.5, 1, 2 and 3 m/s."""
SPEC = "mpc:both"


def label_stats(policy: Any, labels: Path) -> list[dict[str, Any]]:
    """Per speed band: label count, share beyond the reach and at the network's bound (per channel), RMS error."""
    from towfish_agents.common.residual import reach_at
    from towfish_agents.training.imitation import LabelSet
    from towfish_env.physics.parameters import SPEED_RANGE

    data = LabelSet()
    data.load(labels, SPEC, policy.config["env"])
    obs, act, _, _ = data.arrays()
    lo, hi = SPEED_RANGE
    speed = 0.5 * (lo + hi) + 0.5 * (hi - lo) * obs[:, 8].astype(np.float64)
    scale = reach_at(policy.residual_scale, obs)
    base = np.asarray(policy.base.predict(obs)[0], dtype=np.float64)
    need = (act - base) / scale
    net = policy.network_action(obs).astype(np.float64)
    agent = np.clip(base + scale * np.clip(net, -1, 1), -1, 1)
    out = []
    for a, b in BANDS:
        m = (speed >= a - 1e-6) & (speed <= b + 1e-6)
        out.append(
            {
                "band_m_s": [a, b],
                "labels": int(m.sum()),
                "beyond_reach": (np.abs(need[m]) > 1.0 + 1e-6).mean(axis=0).round(4).tolist(),
                "network_at_bound": (np.abs(net[m]) >= 0.999).mean(axis=0).round(4).tolist(),
                "rms_error": np.sqrt(((agent[m] - act[m]) ** 2).mean(axis=0)).round(4).tolist(),
            }
        )
    return out


def grid_stats(policy: Any, speeds: list[float]) -> list[dict[str, Any]]:
    """Per speed and grid scenario: J, share of steps with the network at its bound, share where the bound bites."""
    from towfish_agents.common.residual import reach_at
    from towfish_agents.evaluation.scenarios import load_suite

    suite = load_suite("suite_v2_deterministic")
    out = []
    for v in speeds:
        for sc in suite.scenarios(v):
            env = sc.make_env("both")
            obs, _ = env.reset(seed=sc.seeds[0], options=sc.reset_options)
            cost, nets, bites = 0.0, [], []
            while True:
                o = np.asarray(obs, dtype=np.float32)[None]
                net = policy.network_action(o).astype(np.float64)[0]
                scale = np.asarray(reach_at(policy.residual_scale, o), dtype=np.float64).reshape(-1)
                base = np.asarray(policy.base.predict(o)[0], dtype=np.float64)[0]
                a = np.clip(base + scale * np.clip(net, -1, 1), -1, 1)
                nets.append(net)
                bites.append(np.abs(np.clip(base + scale * net, -1, 1) - a) > 1e-6)
                obs, reward, terminated, truncated, _ = env.step(a.astype(np.float32))
                cost -= float(reward)
                if terminated or truncated:
                    break
            env.close()
            nets_a = np.asarray(nets)
            out.append(
                {
                    "speed": v,
                    "scenario": sc.id,
                    "J": round(cost, 4),
                    "network_at_bound": (np.abs(nets_a) >= 0.999).mean(axis=0).round(4).tolist(),
                    "bound_bites": np.asarray(bites).mean(axis=0).round(4).tolist(),
                }
            )
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", required=True, help="a run folder or pretrained:<name>")
    parser.add_argument("--labels", type=Path, default=None)
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.5, 1.0, 2.0, 3.0])
    parser.add_argument("--no-grid", action="store_true")
    parser.add_argument("--out", type=Path, default=None, help="JSON file for the results")
    args = parser.parse_args(argv)

    from towfish_agents.evaluation.specs import resolve_policy

    policy = resolve_policy(args.agent)
    result: dict[str, Any] = {"agent": args.agent}
    if args.labels is not None:
        result["labels"] = str(args.labels)
        result["label_stats"] = label_stats(policy, args.labels)
        print("band m/s | labels | beyond reach [fin, mass] | network at bound | RMS action error")
        for r in result["label_stats"]:
            print(
                f"  {r['band_m_s']} | {r['labels']} | {r['beyond_reach']} | {r['network_at_bound']} | {r['rms_error']}"
            )
    if not args.no_grid:
        result["grid"] = grid_stats(policy, args.speeds)
        print("speed | scenario | J | network at bound [fin, mass] | bound bites")
        for r in result["grid"]:
            print(f"  {r['speed']} | {r['scenario']} | {r['J']} | {r['network_at_bound']} | {r['bound_bites']}")
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
