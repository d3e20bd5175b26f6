"""Fill numba's on-disk cache with the shared kernels once, before the pytest-xdist workers start.

From an empty cache every process that steps an env first compiles its kernel: both workers and
the subprocesses the tests start (benchmarks, the CLI, process pools) compile the same TowFish-v0
kernel at once, each for ~30 s of CPU, because none of them has finished writing the cache when the
others need it. With two or more workers the controller therefore compiles the kernels most tests
share in two parallel subprocesses (the TowFish-v0 and physics kernels in one, the waves envs' in the
other) before the workers start; every later process loads them from the cache. A filled cache
makes this a few seconds of loading. Single-process runs (``pytest tests/test_x.py``) skip it: they
compile only what their tests use.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

# Each script steps its envs the way the tests do (float32 and float64 actions, single and vector
# envs), so the compiled specializations are the ones the tests load.
_COMMON = """
import warnings
warnings.simplefilter("ignore")
import gymnasium as gym
import numpy as np
import towfish_env

def step_single(env_id, **kwargs):
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.float32))
    env.step(np.zeros(2))

def step_vector(env_id, **kwargs):
    env = gym.make_vec(env_id, 3, vectorization_mode="vector_entry_point", **kwargs)
    env.reset(seed=0)
    env.step(np.zeros((3, 2), dtype=np.float32))
    env.step(np.zeros((3, 2)))
"""

WARM_SCRIPTS = {
    "TowFish-v0 and step_batch": _COMMON
    + """
from towfish_env.physics import dynamics
from towfish_env.physics.parameters import PAPER_Q, PAPER_R, ActuatorLimits, TowFishParams
step_single("TowFish-v0")
step_vector("TowFish-v0")
params = TowFishParams()
one = np.zeros(1)
dynamics.step_batch(
    np.zeros((1, 7)), np.zeros(1), np.array([2.0]), np.array([params.tow_force(2.0)]), np.zeros(1), np.zeros(1),
    dynamics.pack_parameters(params, ActuatorLimits()), params.mass, 0.1, 5, np.array(PAPER_Q), np.array(PAPER_R),
    np.zeros(1), np.zeros(1),
)
""",
    "TowFishWaves-v1 and -v2": _COMMON
    + """
for env_id in ("TowFishWaves-v1", "TowFishWaves-v2"):
    step_single(env_id)
    step_vector(env_id)
step_single("TowFishWaves-v2", cable="moordyn")  # its fish kernels (the lines are MoorDyn's)
""",
}


def episode_return(env, policy, seed: int | None = None, options: dict | None = None) -> float:
    """Undiscounted return of one episode of ``env`` (then closed) under a stateless ``policy`` (SB3's
    ``predict`` on raw observations), reset with ``seed`` and ``options``: the replay the tests compare
    logged or batched returns with."""
    obs, _ = env.reset(seed=seed, options=options)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy.predict(obs)[0])
        total += reward
        done = terminated or truncated
    env.close()
    return total


def assert_same_stateful_predictions(first, second, obs):
    """``first`` and ``second`` (stateful policies) predict the batches ``obs`` (steps, envs, n_obs) step by step,
    each on its own recurrent state, episodes starting at step 0: the same actions and states at every step.
    Returns the last state."""
    import numpy as np

    states = [None, None]
    for k, batch in enumerate(obs):
        start = np.full(len(batch), k == 0)
        (a0, states[0]), (a1, states[1]) = (
            p.predict(batch, state=s, episode_start=start) for p, s in zip((first, second), states, strict=True)
        )
        np.testing.assert_array_equal(a0, a1)
        np.testing.assert_array_equal(states[0], states[1])
    return states[0]


def _workers(config: pytest.Config) -> int:
    n = getattr(config.option, "numprocesses", None)
    return n if isinstance(n, int) else 0


def pytest_configure(config: pytest.Config) -> None:
    if hasattr(config, "workerinput") or _workers(config) < 2 or config.option.collectonly:
        return  # a worker, or a run without parallel workers
    procs = {
        name: subprocess.Popen(
            [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        for name, script in WARM_SCRIPTS.items()
    }
    for name, proc in procs.items():
        out = proc.communicate()[0]
        if proc.returncode != 0:  # the tests then compile for themselves and report the error where it belongs
            print(f"conftest: warming numba's cache ({name}) failed:\n{out}", file=sys.stderr)
