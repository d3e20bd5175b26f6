"""µs per control step, single env on CPU: a trained policy network beside the MPC and the LQR, same run.

    python benchmarks/bench_inference.py --policy runs/ppo_dagger_mpc/pretrained@final
    python benchmarks/bench_inference.py --policy pretrained:ppo_multispeed --write  # + results/inference.md

The observations are those of one MPC episode (``--scenario`` at ``--speed``, the suite's first
seed, its first ``--steps`` steps). Each controller is then timed on that sequence, one ``predict``
per observation in order (the MPC warm-starts along it as in an episode), in alternation
``--repeats`` times so all see the same machine load; the table gives the median per step. The
network is timed twice: through SB3 (``TrainedPolicy.predict``: normalization, ``obs_to_tensor``,
``torch.no_grad``, the forward pass, clipping) and as the same weights in plain numpy (the network
alone: what an embedded controller runs), checked to give the same actions.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"


def numpy_actor(policy):
    """The deterministic action of a PPO ``TrainedPolicy`` as numpy matmuls (a residual one: its
    LQR's ``predict`` plus the scaled network, clipped), or None."""
    import torch.nn as nn

    model = policy.model
    if policy.algo != "ppo":
        return None
    layers = []
    for module in model.policy.mlp_extractor.policy_net:
        if isinstance(module, nn.Linear):
            layers.append(("linear", module.weight.detach().numpy().astype(np.float64), module.bias.detach().numpy()))
        else:
            layers.append(("act", type(module).__name__, None))
    head = model.policy.action_net
    w_out, b_out = head.weight.detach().numpy().astype(np.float64), head.bias.detach().numpy()
    acts = {"Tanh": np.tanh, "ReLU": lambda x: np.maximum(x, 0.0)}
    if any(kind == "act" and name not in acts for kind, name, _ in layers):
        return None
    mean, std, clip = policy._mean, policy._std, policy._clip

    def net(obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float64)
        if mean is not None:
            x = np.clip((x - mean) / std, -clip, clip)
        for kind, a, b in layers:
            x = a @ x + b if kind == "linear" else acts[a](x)
        return np.clip(w_out @ x + b_out, -1.0, 1.0)

    if policy.base is None:
        return net
    from towfish_agents.common.residual import reach_at

    base, scale = policy.base, policy.residual_scale  # a float, one per action channel, or by speed

    def residual(obs: np.ndarray) -> np.ndarray:
        return np.clip(base.predict(obs)[0] + reach_at(scale, obs) * net(obs), -1.0, 1.0)

    return residual


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True, help="a learned policy spec of towfish evaluate")
    parser.add_argument("--scenario", default="kicks")
    parser.add_argument("--speed", type=float, default=3.0)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--write", action="store_true", help="write benchmarks/results/inference.md")
    parser.add_argument("--results-dir", type=Path, default=RESULTS)
    args = parser.parse_args(argv)

    import torch

    torch.set_num_threads(1)
    from towfish_agents.evaluation.scenarios import load_suite
    from towfish_agents.evaluation.specs import resolve_policy

    (sc,) = load_suite().scenarios(args.speed, episodes=1, only=[args.scenario])
    learned = resolve_policy(args.policy)
    mpc = resolve_policy("mpc:both", params=sc.params, limits=sc.limits)
    lqr = resolve_policy("lqr:both", params=sc.params, limits=sc.limits)
    env = sc.make_env("both")
    obs, _ = env.reset(seed=sc.seeds[0], options=sc.reset_options)
    seq = [obs]
    for _ in range(args.steps - 1):
        obs, _, terminated, truncated, _ = env.step(mpc.predict(obs)[0])
        if terminated or truncated:
            break
        seq.append(obs)
    env.close()
    seq = np.asarray(seq, dtype=np.float32)
    fast = numpy_actor(learned)
    if fast is not None:
        gap = max(float(np.max(np.abs(fast(o) - learned.predict(o)[0]))) for o in seq)
        if gap > 1e-4:
            raise RuntimeError(f"the numpy network differs from SB3's by {gap:.2g}")
    runners = {"network (SB3 predict)": lambda o: learned.predict(o), "LQR": lambda o: lqr.predict(o)}
    if fast is not None:
        runners["network (numpy)" if learned.base is None else "LQR + network (numpy)"] = fast
    runners["MPC"] = lambda o: mpc.predict(o)
    times: dict[str, list[float]] = {k: [] for k in runners}
    for _ in range(args.repeats):
        for name, run in runners.items():
            if name == "MPC":
                mpc.reset_episodes()
            per = []
            for o in seq:
                t0 = time.perf_counter()
                run(o)
                per.append(time.perf_counter() - t0)
            times[name].append(statistics.median(per))
    load = os.getloadavg()
    lines = [
        f"# Inference per control step ({args.policy}, {args.scenario} at {args.speed:g} m/s, {len(seq)} steps)",
        "",
        f"Command: `python benchmarks/bench_inference.py --policy {args.policy} --scenario {args.scenario} "
        f"--speed {args.speed:g} --steps {args.steps} --repeats {args.repeats}`",
        f"Load average: {load[0]:.2f}, {load[1]:.2f}, {load[2]:.2f} (2 cores, shared)",
        "",
        "| controller | median µs per step (median of repeats) | runs |",
        "|---|---:|---|",
    ]
    for name, t in times.items():
        runs = ", ".join(f"{1e6 * v:.0f}" for v in t)
        lines.append(f"| {name} | {1e6 * statistics.median(t):.1f} | {runs} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        args.results_dir.mkdir(parents=True, exist_ok=True)
        (args.results_dir / "inference.md").write_text(text)
    else:
        print("(not written; --write updates benchmarks/results/inference.md)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
