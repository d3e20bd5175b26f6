"""TowFishWaves-v2: registration, calm-sea equilibrium, determinism, refused input, no NaN."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import towfish_env  # noqa: F401  (registers the envs)
from towfish_env.envs.towfish_waves_v2 import TowFishWavesV2Env, implicit_required_substeps, required_substeps
from towfish_env.physics import dynamics
from towfish_env.sea.tow import rig as R


@pytest.mark.parametrize("speed", [0.5, 3.0])
def test_calm_sea_the_fish_stays_at_trim(speed) -> None:
    """No sea, no kicks, fish at trim: the static tow is an equilibrium of the coupled dynamics."""
    env = gym.make("TowFishWaves-v2", sea_state=None, speed=speed, kick_rate=0.0).unwrapped
    _, info = env.reset(seed=0, options={"initial_pitch_deg": 0.0})
    t0 = info["tension_N"]
    for _ in range(30):
        _, _, term, _, info = env.step(np.zeros(2))
        assert not term
        assert abs(info["theta_deg"]) < 1e-9 and abs(info["depth_m"]) < 1e-9
        assert info["tension_N"] == pytest.approx(t0, rel=1e-9)
        assert abs(info["depressor_z_m"]) < 1e-9


def test_same_seed_same_trajectory_and_v1_still_registered() -> None:
    def roll(seed):
        env = gym.make("TowFishWaves-v2", sea_state=5, speed=3.0)
        env.reset(seed=seed)
        rng = np.random.default_rng(1)
        out = []
        for _ in range(20):
            obs, r, *_, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            out.append((*obs, r, info["tension_N"], info["depressor_z_m"]))
        return np.array(out)

    a, b, c = roll(3), roll(3), roll(4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert "TowFishWaves-v1" in gym.registry and "TowFishWaves-v2" in gym.registry


def test_substeps_below_the_stable_step_are_refused() -> None:
    need, _ = required_substeps(R.floated_rig(), 0.1, 3.0)
    with pytest.raises(ValueError, match=r"n_substeps=.*integrator='rk4'.*needs n_substeps >= "):
        TowFishWavesV2Env(n_substeps=need - 1, integrator="rk4")
    assert TowFishWavesV2Env(integrator="rk4").n_substeps == need
    env = TowFishWavesV2Env()
    need, _ = implicit_required_substeps(R.floated_rig(), env._cfg[: dynamics.N_PARAMS], 0.1)
    assert env.n_substeps == max(need, 5) and need >= 2
    with pytest.raises(ValueError, match=rf"n_substeps={need - 1} .*integrator='implicit'.*needs n_substeps >= {need}"):
        TowFishWavesV2Env(n_substeps=need - 1)
    with pytest.raises(ValueError, match="integrator must be one of"):
        TowFishWavesV2Env(integrator="euler")
    with pytest.raises(ValueError, match="rig="):
        TowFishWavesV2Env(rig="slack")
    with pytest.raises(TypeError, match="rig must be"):
        TowFishWavesV2Env(rig=3)


def test_no_nan_in_sea_state_8_with_random_actions() -> None:
    env = gym.make("TowFishWaves-v2", sea_state=8, speed=3.0)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(100):
        obs, r, term, _trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(r) and np.isfinite(info["tension_N"])
        if term:
            env.reset()


def test_batched_env_reproduces_single_envs() -> None:
    """N = 3 batched rows, seeds s + i, equal the single envs with those seeds to the last bit."""
    n, steps = 3, 15
    vec = gym.make_vec("TowFishWaves-v2", num_envs=n, vectorization_mode="vector_entry_point", sea_state=5)
    obs_v, _ = vec.reset(seed=10)
    rng = np.random.default_rng(2)
    actions = rng.uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    rec_v = []
    for k in range(steps):
        obs_v, r_v, *_, info_v = vec.step(actions[k])
        rec_v.append((obs_v.copy(), r_v.copy(), info_v["tension_N"].copy(), info_v["depressor_z_m"].copy()))
    for i in range(n):
        env = gym.make("TowFishWaves-v2", sea_state=5)
        env.reset(seed=10 + i)
        for k in range(steps):
            obs, r, *_, info = env.step(actions[k, i])
            assert np.array_equal(obs, rec_v[k][0][i]) and r == rec_v[k][1][i]
            assert info["tension_N"] == rec_v[k][2][i] and info["depressor_z_m"] == rec_v[k][3][i]


def _passive(speed: float, integrator: str, seconds: float = 80.0) -> np.ndarray:
    env = TowFishWavesV2Env(sea_state=5, speed=speed, kick_rate=0.0, initial_pitch_deg=0.0, integrator=integrator)
    env.reset(seed=0)
    rec = []
    for _ in range(round(seconds / env.dt)):
        _, _, term, _, info = env.step(np.zeros(2))
        assert not term
        rec.append((info["tension_N"], info["theta_deg"], info["depth_m"], info["depressor_z_m"]))
    return np.array(rec)[200:]  # after 20 s


@pytest.mark.parametrize("speed", [0.5, 3.0])
def test_implicit_chain_matches_the_explicit_rk4_reference(speed) -> None:
    """The default integrator (5 sub-steps: fish by RK4, chain linearly implicit) against one explicit
    RK4 over fish and chain at the required sub-steps (100 for the default rig), same sea: tension mean
    and σ, fish pitch, depth and depressor heave σ within 2 % (within 0.5 % over 300 s on the uniform
    20 + 20 rig: docs/waves.md), and the records themselves close (the same trajectory, not only the same
    statistics)."""
    a, b = _passive(speed, "implicit"), _passive(speed, "rk4")
    assert a[:, 0].mean() == pytest.approx(b[:, 0].mean(), rel=0.02)
    for col in range(4):
        assert a[:, col].std() == pytest.approx(b[:, col].std(), rel=0.02), col
        assert np.abs(a[:, col] - b[:, col]).max() <= 0.1 * np.ptp(b[:, col]), col
