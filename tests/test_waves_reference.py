"""Seeded TowFishWaves-v1 rollouts against stored ones: the committed waves results and the shipped
waves agents stay valid when the compiled wave and cable code is reworked.

``tests/data/waves_reference.npz`` was written by this module's ``__main__`` with the direct
per-step phasor sums and the NumPy transfer chain (the code before the sea's evaluation was
blocked over control periods and compiled). Rebuild it only for a deliberate change of the model:
``python tests/test_waves_reference.py``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import towfish_env  # noqa: F401  (registers the envs)

DATA = Path(__file__).resolve().parent / "data" / "waves_reference.npz"
# The compiled transfer chain and the vectorized sums over wave components differ from the
# reference by rounding only; a model change would move these values by far more.
RTOL, ATOL = 1e-10, 1e-9
INFO_KEYS = ("tension_N", "depressor_x_m", "depressor_z_m", "along_track_m")


def _single(n: int, seed: int, scale: float, **kwargs) -> dict[str, np.ndarray]:
    env = gym.make("TowFishWaves-v1", **kwargs)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out: dict[str, list] = {"obs": [obs], "reward": [], "terminated": []}
    out.update({k: [] for k in INFO_KEYS})
    for _ in range(n):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-scale, scale, 2).astype(np.float32))
        out["obs"].append(obs)
        out["reward"].append(reward)
        out["terminated"].append(terminated or truncated)
        for k in INFO_KEYS:
            out[k].append(info[k])
        if terminated or truncated:
            obs, _ = env.reset()
    return {k: np.asarray(v) for k, v in out.items()}


def _vector(n_envs: int, n: int, seed: int, **kwargs) -> dict[str, np.ndarray]:
    env = gym.make_vec("TowFishWaves-v1", num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out: dict[str, list] = {"obs": [obs], "reward": [], "terminated": []}
    out.update({k: [] for k in INFO_KEYS})
    for _ in range(n):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, (n_envs, 2)).astype(np.float32))
        out["obs"].append(obs)
        out["reward"].append(reward)
        out["terminated"].append(terminated | truncated)
        for k in INFO_KEYS:
            out[k].append(info[k])
    return {k: np.asarray(v) for k, v in out.items()}


CASES = {
    # a whole 600-step episode, ramp and all, with the tension observed
    "single_ss6": lambda: _single(600, 3, 0.3, sea_state=6, speed=3.0, observe_tension=True),
    # random full-scale actions at mixed speeds: episodes end and reset, new seas drawn
    "single_ss5": lambda: _single(300, 11, 1.0, sea_state=5, speed=(0.5, 3.0)),
    "constant_ss4": lambda: _single(150, 5, 0.5, sea_state=4, cable="constant"),
    "calm": lambda: _single(150, 7, 1.0, sea_state=None),
    # the batched env with autoreset: each row's sea from its own generator
    "vector_ss5": lambda: _vector(5, 250, 2, sea_state=5, speed=(0.5, 3.0)),
}


def _flatten(runs: dict[str, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {f"{case}/{key}": value for case, run in runs.items() for key, value in run.items()}


@pytest.mark.parametrize("case", sorted(CASES))
def test_rollout_matches_the_stored_reference(case: str) -> None:
    stored = np.load(DATA)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = CASES[case]()
    for key, value in run.items():
        ref = stored[f"{case}/{key}"]
        assert value.shape == ref.shape, key
        if value.dtype == bool:
            assert np.array_equal(value, ref), key  # the same episodes end at the same steps
        elif value.dtype == np.float32:  # observations: float32 rounding of the float64 state
            np.testing.assert_allclose(value, ref, rtol=1e-6, atol=1e-7, err_msg=key)
        else:
            np.testing.assert_allclose(value, ref, rtol=RTOL, atol=ATOL, err_msg=key)


if __name__ == "__main__":
    runs = {case: make() for case, make in CASES.items()}
    np.savez_compressed(DATA, **_flatten(runs))
    print(f"wrote {DATA} ({DATA.stat().st_size} bytes)")
