"""Is the imitation residual's steady 3 m/s effort in TowFishWaves-v2 (docs/waves.md, learned agents on v2)
a change of fish, or the sea?

`pretrained:ppo_residual_dagger_mpc` was trained on TowFish-v0's fish in calm water; the waves envs carry
TowFish-v1's fish. This runs it and the clipped LQR from trim, without kicks, in calm TowFish-v0 and
TowFish-v1 at 3 m/s (deterministic: no sea, no kicks) and prints J. Command:
``nice python studies/imitation_offset.py``.
"""

from __future__ import annotations

import warnings

import gymnasium as gym

import towfish_env  # noqa: F401  (registers the envs)
from towfish_agents.common.trained import load_trained, pretrained_dir
from towfish_agents.evaluation.controllers import make_lqr
from towfish_agents.evaluation.rollout import run_episodes
from towfish_env.envs.towfish_v1 import v1_limits, v1_params


def calm_costs(speed: float = 3.0) -> dict[tuple[str, str], float]:
    """J of the imitation residual and the clipped LQR from trim in calm TowFish-v0 and TowFish-v1."""
    agent = load_trained(pretrained_dir() / "ppo_residual_dagger_mpc")
    out = {}
    for env_id in ("TowFish-v0", "TowFish-v1"):
        env = gym.make(env_id, speed=speed, kick_rate=0.0)
        nominal = {"params": v1_params(), "limits": v1_limits()} if env_id == "TowFish-v1" else {}
        for name, policy in (
            ("ppo_residual_dagger_mpc", agent),
            ("lqr:both:clipped", make_lqr("both", "clipped", **nominal)),
        ):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # the agent runs outside its training env on v1
                batch = run_episodes(policy, [env], [0], {"initial_pitch_deg": 0.0})
            out[(env_id, name)] = float(batch.cost[0])
        env.close()
    return out


if __name__ == "__main__":
    for (env_id, name), cost in calm_costs().items():
        print(f"{env_id:11s} {name:24s} J = {cost:.4g}")
