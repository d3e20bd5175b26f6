"""Reliability of the envs at the edges of their documented settings: a blown-up lumped cable ends
the episode cleanly, refused calls change no state, the vector envs seed and refuse as gymnasium's
SyncVectorEnv does, and the constraint-cost signal of ``info``."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import towfish_env  # noqa: F401  (registers the envs)
from towfish_env.envs import waves_kernel
from towfish_env.envs.towfish_waves_v1 import TowFishWavesEnv
from towfish_env.sea import cable, lumped_cable

LUMPED_EXTREMES = [
    # (kwargs, seed): documented settings that used to raise ZeroDivisionError inside the kernel
    ({"cable": "lumped", "n_substeps": 20, "force_max": 1e6}, 0),
    ({"cable": "lumped", "n_substeps": 20, "kick_rate": 10.0, "kick_std_deg_s": 360.0}, 1),
]


def _sign_actions(steps: int, n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).choice([-1.0, 1.0], size=(steps, n, 2)).astype(np.float32)


def _assert_finite_info(info: dict) -> None:
    for key, value in info.items():
        if isinstance(value, float):
            assert math.isfinite(value), (key, value)


@pytest.mark.parametrize(("kwargs", "seed"), LUMPED_EXTREMES)
def test_blown_up_lumped_cable_terminates_with_the_row_restored(kwargs: dict, seed: int) -> None:
    """±1 actions at 10⁶ N or kicks of 360°/s whip the cable's nodes beyond RK4's stability region;
    the step terminates (non-finite state or the envelope), never raises, and leaves no absurd node."""
    env = TowFishWavesEnv(**kwargs)
    env.reset(seed=seed)
    actions = _sign_actions(200, 1)
    ended = None
    for k in range(200):
        row = env._waves[0]
        b = lumped_cable.base_of(row)
        nodes_before = row[b + lumped_cable.L_HEAD :].copy()
        xi_before = row[cable.W_XI]
        obs, reward, terminated, _, info = env.step(actions[k, 0])
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        assert math.isfinite(reward)
        _assert_finite_info(info)
        if terminated:
            ended = info["failure"]
            if ended == "non-finite state":
                assert reward == -env.failure_penalty
                assert np.array_equal(row[b + lumped_cable.L_HEAD :], nodes_before)
                assert row[cable.W_XI] == xi_before
            # no link of the cable left as the step ends is blown up
            l0 = row[b + lumped_cable.L_L0]
            xs = row[b + lumped_cable.L_HEAD :: lumped_cable.L_PER][: env.cable_segments - 1]
            zs = row[b + lumped_cable.L_HEAD + 1 :: lumped_cable.L_PER][: env.cable_segments - 1]
            assert np.all(np.hypot(np.diff(xs), np.diff(zs)) <= waves_kernel.MAX_LINK_STRETCH * l0)
            break
    assert ended is not None  # these settings do end the episode


def test_blown_up_lumped_cable_in_the_vector_env_ends_only_its_row() -> None:
    """The batched waves env used to stop the whole batch with ZeroDivisionError; now the blown-up
    row terminates and the batch goes on, reproducing SyncVectorEnv of single envs."""
    kwargs = {"cable": "lumped", "n_substeps": 20, "force_max": 1e6, "sea_state": 5}
    n, steps = 3, 40
    actions = _sign_actions(steps, n, seed=2)
    vec = gym.make_vec("TowFishWaves-v1", n, vectorization_mode="vector_entry_point", **kwargs)
    sync = SyncVectorEnv([lambda: gym.make("TowFishWaves-v1", **kwargs)] * n)
    o1, _ = vec.reset(seed=4)
    o2, _ = sync.reset(seed=4)
    ends = 0
    for k in range(steps):
        o1, r1, t1, _, i1 = vec.step(actions[k])
        o2, r2, t2, _, i2 = sync.step(actions[k])
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(t1, t2)
        assert np.array_equal(i1["tension_N"], i2["tension_N"])
        assert np.all(np.isfinite(i1["tension_N"]))
        ends += int(t1.sum())
    assert ends > 0


VECTOR_IDS = ["TowFish-v0", "TowFish-v1", "TowFishWaves-v1", "TowFishWaves-v2"]
SHORT_FAIL = {"pitch_fail_deg": 5.0, "initial_pitch_deg": 4.0}  # episodes end at scattered steps


@pytest.mark.parametrize("env_id", VECTOR_IDS)
def test_refused_action_changes_no_state_before_the_autoreset(env_id: str) -> None:
    """NEXT_STEP: a NaN action in a stepping row is refused before the rows that just finished are
    reset (their generators untouched, their done flags kept), as SyncVectorEnv refuses it."""
    n = 4
    vec = gym.make_vec(env_id, n, vectorization_mode="vector_entry_point", **SHORT_FAIL)
    sync = SyncVectorEnv([lambda: gym.make(env_id, **SHORT_FAIL)] * n)
    vec.reset(seed=7)
    sync.reset(seed=7)
    rng = np.random.default_rng(1)
    refused = 0
    for _ in range(60):
        actions = rng.choice([-1.0, 1.0], size=(n, 2))
        o1, r1, t1, u1, _ = vec.step(actions)
        o2, r2, t2, u2, _ = sync.step(actions)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(t1, t2)
        assert np.array_equal(u1, u2)
        done = t1 | u1
        if not done[0] and done[1:].any():  # row 0 steps next, a later row autoresets
            bad = actions.copy()
            bad[0, 0] = np.nan
            states = vec.unwrapped._work.copy()
            waves = getattr(vec.unwrapped, "_waves", np.zeros(0)).copy()  # the sea and the cable's nodes
            rng_states = [g.bit_generator.state for g in vec.unwrapped.np_randoms]
            with pytest.raises(ValueError, match=r"actions\[0\] contains NaN or inf"):
                vec.step(bad)
            with pytest.raises(ValueError, match="NaN or inf"):
                sync.step(bad)
            assert np.array_equal(vec.unwrapped._work, states)
            assert np.array_equal(getattr(vec.unwrapped, "_waves", np.zeros(0)), waves)
            assert [g.bit_generator.state for g in vec.unwrapped.np_randoms] == rng_states
            refused += 1
    assert refused > 0


@pytest.mark.parametrize("env_id", VECTOR_IDS)
def test_np_random_seed_is_created_on_retrieval(env_id: str) -> None:
    """As gymnasium's vector envs: seeds exist (random ints) before the first reset, stay the same
    on a second retrieval, and a reset without a seed draws from those generators."""
    vec = gym.make_vec(env_id, 3, vectorization_mode="vector_entry_point")
    seeds = vec.np_random_seed
    sync_seeds = SyncVectorEnv([lambda: gym.make(env_id)] * 3).np_random_seed
    assert all(isinstance(s, int) for s in seeds) and all(isinstance(s, int) for s in sync_seeds)
    assert len(set(seeds)) == 3
    assert vec.np_random_seed == seeds
    obs, _ = vec.reset()
    again, _ = gym.make_vec(env_id, 3, vectorization_mode="vector_entry_point").reset(seed=list(seeds))
    assert np.array_equal(obs, again)
    assert vec.np_random_seed == seeds


def test_vector_waves_env_refuses_randomize() -> None:
    """As the TowFish-v1 vector entry point: the rows share one parameter vector."""
    with pytest.raises(ValueError, match="randomize is supported by the single env only"):
        gym.make_vec("TowFishWaves-v1", 4, vectorization_mode="vector_entry_point", randomize=True)
    with pytest.raises(ValueError, match="randomize is supported by the single env only"):
        gym.make_vec(
            "TowFishWaves-v1", 2, vectorization_mode="vector_entry_point", randomize={"body_cd0_override": (0.05, 0.11)}
        )
    gym.make_vec("TowFishWaves-v1", 2, vectorization_mode="vector_entry_point", randomize=False)


FLAGS = ("fin_saturated", "fin_rate_limited", "force_saturated", "rail_stop")
STRONG = {"force_max": 2000.0}  # the default 200 N holds the mass short of its stops on the spring
CONSTRAINT_IDS = [("TowFish-v0", STRONG), ("TowFish-v1", STRONG), ("TowFishWaves-v1", {**STRONG, "sea_state": 5})]


@pytest.mark.parametrize(("env_id", "kwargs"), CONSTRAINT_IDS)
def test_constraint_cost_counts_the_limits_hit(env_id: str, kwargs: dict) -> None:
    """info["constraint_cost"] is the number of limit flags set, in the single env and the vector
    env alike; ±1 actions (the force held 3 s each way) reach every limit, zero actions none of the actuator ones."""
    env = gym.make(env_id, **kwargs)
    _, info = env.reset(seed=3)
    assert info["constraint_cost"] == 0.0
    actions = _sign_actions(150, 1, seed=5)
    actions[:, 0, 1] = np.where(np.arange(150) // 30 % 2, -1.0, 1.0)  # the mass held onto its stops
    seen = dict.fromkeys(FLAGS, False)
    single = []
    for k in range(150):
        _, _, terminated, truncated, info = env.step(actions[k, 0])
        assert info["constraint_cost"] == sum(float(info[f]) for f in FLAGS)
        single.append(info["constraint_cost"])
        for f in FLAGS:
            seen[f] |= info[f]
        if terminated or truncated:
            break
    assert all(seen.values()), seen
    vec = gym.make_vec(env_id, 1, vectorization_mode="vector_entry_point", **kwargs)
    vec.reset(seed=3)
    for k, expected in enumerate(single):
        *_, info = vec.step(actions[k])
        assert info["constraint_cost"][0] == expected
        assert info["_constraint_cost"][0]
    env.reset(seed=3)
    *_, info = env.step(np.zeros(2))
    assert not (info["fin_saturated"] or info["force_saturated"] or info["fin_rate_limited"])


TOWFISH_IDS = sorted(env_id for env_id in gym.registry if env_id.startswith("TowFish"))


@pytest.mark.parametrize("env_id", TOWFISH_IDS)
def test_gymnasium_check_env_passes_on_every_registered_id(env_id: str) -> None:
    """gymnasium.utils.env_checker.check_env, warnings as errors, on every id the package registers
    (and the waves env's lumped cable)."""
    from gymnasium.utils.env_checker import check_env

    variants = [{}] + ([{"cable": "lumped", "n_substeps": 20}] if env_id == "TowFishWaves-v1" else [])
    for kwargs in variants:
        env = gym.make(env_id, **kwargs)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped, skip_render_check=True)
        env.close()


VECTOR_CASES = [
    ("TowFish-v0", {}),
    ("TowFish-v1", {}),
    ("TowFishWaves-v1", {"sea_state": 5}),
    ("TowFishWaves-v1", {"cable": "lumped", "n_substeps": 20, "cable_segments": 4, "sea_state": 5}),
    ("TowFishWaves-v2", {"sea_state": 5}),
]


@pytest.mark.parametrize(("env_id", "kwargs"), VECTOR_CASES)
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_native_vector_env_matches_sync_vector_env(env_id: str, kwargs: dict, mode: AutoresetMode) -> None:
    """The native vector env against SyncVectorEnv of single envs, compared with gymnasium's own
    ``data_equivalence`` (exact): observations, rewards, flags and infos (final_obs/final_info
    included) through autoresets, after a seed list, an int seed and a seedless reset.
    (gymnasium's ``check_environments_match`` takes single envs only: it tests ``if terminated``.)"""
    from gymnasium.utils.env_checker import data_equivalence

    kwargs = {**kwargs, **SHORT_FAIL}
    native = gym.make_vec(env_id, 3, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs)
    sync = SyncVectorEnv([lambda: gym.make(env_id, **kwargs)] * 3, autoreset_mode=mode)
    actions = _sign_actions(40, 3, seed=8)
    ends = 0
    for seed in ([3, 9, 27], 11, None):
        assert data_equivalence(native.reset(seed=seed), sync.reset(seed=seed), exact=True)
        for k in range(40):
            a = native.step(actions[k])
            b = sync.step(actions[k])
            assert data_equivalence(a, b, exact=True), (seed, k)
            ends += int((a[2] | a[3]).sum())
    assert ends > 0  # the comparison went through autoresets


@pytest.mark.parametrize("ramp", [5e-324, 1e-310])
def test_subnormal_wave_ramp_is_refused(ramp: float) -> None:
    """π / wave_ramp_s overflows to inf for a subnormal ramp: the depressor's first state was NaN
    (found by the waves fuzz); 0 is no ramp and 1e-300 a working one."""
    with pytest.raises(ValueError, match=r"wave_ramp_s=.* use 0 \(no ramp\) or >= 1e-300"):
        TowFishWavesEnv(wave_ramp_s=ramp)
    for ok in (0.0, 1e-300):
        env = TowFishWavesEnv(wave_ramp_s=ok)
        _, info = env.reset(seed=0)
        *_, info = env.step(np.zeros(2))
        _assert_finite_info(info)
