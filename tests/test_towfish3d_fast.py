"""TowFish3D's compiled control period: the same trajectory as CasADi's interpreter on the original model (symbolic
QR solve of M(r), both branches of every rail-stop test evaluated), the interpreter fallback without a compiler."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import towfish_env  # noqa: F401  (registers TowFish3D-v0)
from towfish_env.envs.towfish3d_v0 import TowFish3DEnv
from towfish_env.physics import dynamics3d


def stops_env() -> TowFish3DEnv:
    """Kicks often, and lateral stops at 2 cm (the 200 N rail force holds the mass 4 cm out against its spring)."""
    limits = dynamics3d.TowFish3DLimits(lateral_rail_max=0.02)
    return TowFish3DEnv(speed=1.0, kick_rate=2.0, kick_std_deg_s=20.0, limits=limits)


def episode(env: TowFish3DEnv, seed: int = 7, n: int = 120) -> tuple[np.ndarray, int]:
    """States of a seeded episode under bang-bang actions (that drive a mass onto stops it can reach)."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    states, stops = [env._x.copy()], 0
    for k in range(n):
        action = np.sign(np.sin(k / 6 + 0.3)) * rng.uniform(0.7, 1.0, env.action_space.shape)
        _, _, terminated, _, info = env.step(action)
        states.append(env._x.copy())
        stops += info["rail_stop"] + info["lateral_rail_stop"]
        if terminated:
            break
    return np.array(states), stops


@pytest.mark.parametrize("with_stops", [False, True], ids=["default limits", "on the stops"])
def test_compiled_period_matches_the_interpreted_qr_model_on_a_seeded_episode(monkeypatch, with_stops: bool) -> None:
    """The default env (kicks, masses never at a stop) and one whose lateral mass rests on its stops most of the
    time: the latter differed by 1e-4 between the two solves before a held mass's acceleration was set to exactly 0
    (round-off flipped the stop test inside a sub-step)."""
    make = stops_env if with_stops else lambda: TowFish3DEnv(speed=1.0, kick_rate=2.0, kick_std_deg_s=20.0)
    assert dynamics3d._compiled(TowFish3DEnv().params) is not None, "no C compiler: the fast path is not tested"
    fast, stops = episode(make())
    original = dynamics3d._period  # cached per (params, n, solver)
    monkeypatch.setattr(dynamics3d, "_compiled", lambda params: None)
    monkeypatch.setattr(dynamics3d, "_period", lambda params, n: original(params, n, "qr"))
    reference, _ = episode(make())
    assert (stops > 20) if with_stops else (stops == 0)
    assert fast.shape == reference.shape and fast.shape[0] > 100
    assert np.max(np.abs(fast - reference)) <= 1e-9


def test_ldl_solve_matches_numpy_on_the_mass_matrix() -> None:
    import casadi as ca

    params = TowFish3DEnv().params
    r = ca.SX.sym("r", 2)
    b = ca.SX.sym("b", 8, 3)
    mass = dynamics3d._functions(params)["mass"](r)
    fn = ca.Function("s", [r, b], [dynamics3d._spd_solve(ca, mass, b)])
    rhs = np.random.default_rng(0).normal(size=(8, 3))
    for rx, ry in ((0.0, 0.0), (0.1, -0.08), (-0.2, 0.15)):
        want = np.linalg.solve(dynamics3d.mass_matrix(params, rx, ry), rhs)
        assert np.allclose(np.asarray(fn([rx, ry], rhs)), want, rtol=1e-12, atol=1e-15)


def test_batch_rows_equal_single_steps() -> None:
    env = TowFish3DEnv()
    params, limits = env.params, env.limits
    rng = np.random.default_rng(1)
    high = env.model.input_limits(limits)
    x = np.zeros((6, dynamics3d.N_STATE))
    x[:, [8, 9]] = rng.uniform(-0.3, 0.3, (6, 2))
    u = rng.uniform(-1.0, 1.0, (6, 4)) * high
    applied = rng.uniform(-0.2, 0.2, (6, 2))
    speeds = np.linspace(0.5, 3.0, 6)
    xb, endb, hitsb = dynamics3d.step_batch(params, limits, speeds, x, u, applied)
    for k in range(6):
        xs, end, hits = dynamics3d.step(params, limits, speeds[k], x[k], u[k], tuple(applied[k]))
        assert np.array_equal(xs, xb[k]) and np.array_equal(end, endb[k]) and hits == tuple(hitsb[k])


def test_no_compiler_warns_once_and_steps_with_the_interpreter(monkeypatch, tmp_path) -> None:
    params = TowFish3DEnv(speed=1.0).params
    x0 = np.zeros(dynamics3d.N_STATE)
    x0[9] = 0.2
    u = np.array([0.1, 50.0, -0.2, 80.0])
    assert dynamics3d._compiled(params) is not None
    compiled = dynamics3d.step(params, dynamics3d.TowFish3DLimits(), 1.0, x0, u)[0]
    monkeypatch.setattr(dynamics3d, "_compiler", lambda: None)
    monkeypatch.setattr(dynamics3d, "cache_dir", lambda: tmp_path)
    dynamics3d._compiled.cache_clear()
    try:
        with pytest.warns(UserWarning, match="no C compiler"):
            assert dynamics3d._compiled(params) is None
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # the answer (None) is kept: no second warning
            interpreted = dynamics3d.step(params, dynamics3d.TowFish3DLimits(), 1.0, x0, u)[0]
    finally:
        dynamics3d._compiled.cache_clear()
    assert np.max(np.abs(interpreted - compiled)) <= 1e-12
    assert interpreted[9] != 0.2


def test_bad_rows_are_refused() -> None:
    with pytest.raises(ValueError, match="rows must have shape"):
        dynamics3d.period_batch(TowFish3DEnv().params, np.zeros((3, 28)))


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_vector_env_reproduces_sync_vector_env_of_single_envs(mode: str) -> None:
    import gymnasium as gym

    kwargs = {"speed": 1.0, "kick_rate": 3.0, "actuators": "lateral", "max_episode_steps": 7, "autoreset_mode": mode}
    kwargs.update(ship_turn_deg=5.0, ship_turn_time=0.3)  # mid-episode: the turn is applied per env
    native = gym.make_vec("TowFish3D-v0", num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    sync = gym.make_vec("TowFish3D-v0", num_envs=3, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode},
                        **{k: v for k, v in kwargs.items() if k != "autoreset_mode"})  # fmt: skip
    assert type(native.unwrapped).__name__ == "TowFish3DVectorEnv"
    obs_a, _ = native.reset(seed=5)
    obs_b, _ = sync.reset(seed=5)
    assert np.array_equal(obs_a, obs_b)
    rng = np.random.default_rng(0)
    dones = 0
    for _ in range(16):
        action = rng.uniform(-1.0, 1.0, native.action_space.shape)
        a, b = native.step(action), sync.step(action)
        for got, want in zip(a[:4], b[:4], strict=True):
            assert np.array_equal(got, want)
        assert np.array_equal(a[4]["yaw_deg"], b[4]["yaw_deg"]) and np.array_equal(a[4]["cost"], b[4]["cost"])
        dones += int(np.sum(a[3]))
    assert dones >= 3  # the time limit ended episodes and the autoreset ran


def test_vector_env_refuses_bad_actions_without_changing_state() -> None:
    import gymnasium as gym

    env = gym.make_vec("TowFish3D-v0", num_envs=2, vectorization_mode="vector_entry_point", speed=1.0)
    env.reset(seed=0)
    before = env.unwrapped.states
    with pytest.raises(ValueError, match=r"actions\[1\]"):
        env.step(np.array([[0.0, 0.0, 0.0, 0.0], [0.0, np.nan, 0.0, 0.0]]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((3, 4)))
    assert np.array_equal(env.unwrapped.states, before)


def test_failed_compile_warns_and_leaves_no_library(monkeypatch, tmp_path) -> None:
    params = TowFish3DEnv(speed=1.0).params
    monkeypatch.setattr(dynamics3d, "_compiler", lambda: "false")  # a "compiler" that always fails
    monkeypatch.setattr(dynamics3d, "cache_dir", lambda: tmp_path)
    dynamics3d._compiled.cache_clear()
    try:
        with pytest.warns(UserWarning, match="compiling the period failed"):
            assert dynamics3d._compiled(params) is None
    finally:
        dynamics3d._compiled.cache_clear()
    assert list(tmp_path.iterdir()) == []


def test_vector_env_disabled_autoreset_needs_a_masked_reset() -> None:
    import gymnasium as gym
    from gymnasium.error import ResetNeeded

    env = gym.make_vec("TowFish3D-v0", num_envs=2, vectorization_mode="vector_entry_point", speed=1.0,
                       autoreset_mode="Disabled", max_episode_steps=2)  # fmt: skip
    env.reset(seed=0)
    action = np.zeros((2, 4))
    env.step(action)
    truncated = env.step(action)[3]
    assert truncated.all()
    with pytest.raises(ResetNeeded, match="reset_mask"):
        env.step(action)
    env.reset(options={"reset_mask": np.array([True, True])})
    assert np.all(env.unwrapped._steps == 0)
    env.step(action)


def test_vector_np_random_seed_is_a_tuple_per_env_like_sync_vector_env() -> None:
    """As TowFishVectorEnv and SyncVectorEnv: env i's seed after reset(seed=s) is s + i, a None keeps the env's own
    generator, and seeds exist before the first reset (created on retrieval, stable, drawn from by reset())."""
    import gymnasium as gym
    from gymnasium.vector import SyncVectorEnv

    kwargs = dict(num_envs=3, speed=1.0)
    native = gym.make_vec("TowFish3D-v0", vectorization_mode="vector_entry_point", **kwargs)
    sync = gym.make_vec("TowFish3D-v0", vectorization_mode="sync", **kwargs)
    native.reset(seed=4)
    sync.reset(seed=4)
    assert native.np_random_seed == sync.np_random_seed == (4, 5, 6)
    native.reset(seed=[9, None, 11])
    assert native.np_random_seed == (9, 5, 11)
    fresh = gym.make_vec("TowFish3D-v0", 3, vectorization_mode="vector_entry_point", speed=1.0)
    seeds = fresh.np_random_seed
    assert all(isinstance(s, int) for s in seeds) and len(set(seeds)) == 3 and fresh.np_random_seed == seeds
    obs, _ = fresh.reset()
    again, _ = gym.make_vec("TowFish3D-v0", 3, vectorization_mode="vector_entry_point", speed=1.0).reset(
        seed=list(seeds)
    )
    assert np.array_equal(obs, again) and fresh.np_random_seed == seeds
    assert isinstance(SyncVectorEnv([lambda: gym.make("TowFish3D-v0")] * 2).np_random_seed[0], int)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"num_envs": 0}, ValueError, r"num_envs=0 is outside the allowed range \[1"),
        ({"num_envs": 2.5}, TypeError, "num_envs must be an integer"),
        ({"max_episode_steps": 0}, ValueError, "max_episode_steps"),
        ({"autoreset_mode": "sometimes"}, ValueError, "autoreset_mode='sometimes' is not allowed"),
    ],
)
def test_vector_envs_check_their_own_arguments_in_one_place(kwargs, error, match) -> None:
    """TowFishVectorEnv and TowFish3DVectorEnv refuse bad num_envs / max_episode_steps / autoreset_mode with the same
    one-line error, from towfish_env.envs.check_vector_arguments."""
    from gymnasium.vector import AutoresetMode

    from towfish_env.envs import check_vector_arguments
    from towfish_env.envs.towfish3d_v0 import TowFish3DVectorEnv
    from towfish_env.envs.vector import TowFishVectorEnv

    args = {"num_envs": 1, "max_episode_steps": 10, "autoreset_mode": "NextStep", **kwargs}
    for make, max_envs in ((TowFishVectorEnv, 1e9), (TowFish3DVectorEnv, 1e7)):
        with pytest.raises(error, match=match) as by_env:
            make(**args)
        with pytest.raises(error) as by_check:
            check_vector_arguments(**args, max_envs=max_envs)
        assert str(by_env.value) == str(by_check.value)
    assert check_vector_arguments(3, None, "SameStep") == (3, None, AutoresetMode.SAME_STEP)
