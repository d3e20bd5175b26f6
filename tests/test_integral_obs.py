"""The integral-of-error observation: wrapper, replay state, config section and a trained agent's replay."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from conftest import assert_same_stateful_predictions

import towfish_env  # noqa: F401
from towfish_agents.common.config import ConfigError, load_config, parse_config
from towfish_agents.common.integral_obs import (
    DEFAULT_DEPTH_LIMIT,
    DEFAULT_PITCH_LIMIT,
    IntegralObservation,
    IntegralState,
)

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


class _Scripted(gym.Env):
    """Observations from a script (index 0 depth, 1 pitch), control period 0.5 s."""

    def __init__(self, script: list[tuple[float, float]]) -> None:
        self.script = script
        self.dt = 0.5
        self.observation_space = gym.spaces.Box(-10.0, 10.0, shape=(3,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.k = 0

    def _obs(self) -> np.ndarray:
        depth, pitch = self.script[self.k]
        return np.array([depth, pitch, 7.0], dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.k = 0
        return self._obs(), {}

    def step(self, action):
        self.k += 1
        return self._obs(), 0.0, False, self.k == len(self.script) - 1, {}


def test_integral_by_hand_with_clipping():
    # pitch 0.1, 0.1, 0.1, -0.3, 0.0 rad; depth 1, 1, -1, 0, 0; dt 0.5 s; limits 0.12 rad s and 0.75 s
    script = [(1.0, 0.1), (1.0, 0.1), (-1.0, 0.1), (0.0, -0.3), (0.0, 0.0)]
    env = IntegralObservation(_Scripted(script), pitch_limit=0.12, depth_limit=0.75)
    obs, _ = env.reset()
    got = [obs[3:]]
    for _ in range(4):
        obs, *_ = env.step(np.zeros(1))
        got.append(obs[3:])
        np.testing.assert_array_equal(obs[:3], np.float32([*script[len(got) - 1], 7.0]))
    # ξθ: 0, 0.05, 0.10, min(0.15, 0.12) = 0.12, 0.12 − 0.15 = −0.03
    # ξb: 0, 0.5, min(1.0, 0.75) = 0.75, 0.75 − 0.5 = 0.25, 0.25
    expected = [(0, 0), (0.05, 0.5), (0.10, 0.75), (0.12, 0.25), (-0.03, 0.25)]
    np.testing.assert_allclose(got, expected, atol=1e-7)


def _biased_env(**kwargs):
    return gym.make("TowFish-v1", speed=1.0, cg_offset_x=0.004, kick_rate=0.0, **kwargs)


def test_integral_is_the_sum_of_the_errors_on_towfish():
    """Unclipped, ξ at step k is Σ_{j<k} dt (θ_j, b3_j / l) of the raw observations (np.cumsum)."""
    env = IntegralObservation(_biased_env(), pitch_limit=1e3, depth_limit=1e3)
    obs, _ = env.reset(seed=3, options={"initial_pitch_deg": 5.0})
    rows = [obs]
    for _ in range(60):
        obs, *_ = env.step(np.zeros(2, dtype=np.float32))  # passive: the bias drives pitch and depth off
        rows.append(obs)
    rows = np.array(rows, dtype=np.float64)
    sums = np.vstack([np.zeros(2), np.cumsum(0.1 * rows[:-1, [1, 0]], axis=0)])
    np.testing.assert_allclose(rows[:, 9:], sums, rtol=1e-6, atol=1e-9)
    assert np.abs(rows[-1, 9:]).min() > 1e-3  # the errors are not zero: the check has something to check
    env.close()


def test_reset_zeroes_the_integral_and_same_seed_same_trajectory():
    env = IntegralObservation(_biased_env())

    def episode(seed):
        obs, _ = env.reset(seed=seed, options={"initial_pitch_deg": 5.0})
        assert np.all(obs[9:] == 0.0) and np.all(env.integral == 0.0)
        out = [obs]
        for _ in range(30):
            obs, *_ = env.step(np.full(2, 0.3, dtype=np.float32))
            out.append(obs)
        assert np.any(obs[9:] != 0.0)
        return np.array(out)

    first = episode(5)
    np.testing.assert_array_equal(episode(5), first)
    env.close()


def test_space_bounds_hold_when_the_integral_saturates():
    env = IntegralObservation(_biased_env(actuators="fins"), pitch_limit=0.01, depth_limit=0.05)
    space = env.observation_space
    assert space.shape == (11,) and space.dtype == np.float32
    np.testing.assert_array_equal(space.high[9:], np.float32([0.01, 0.05]))
    np.testing.assert_array_equal(space.low[9:], np.float32([-0.01, -0.05]))
    obs, _ = env.reset(seed=0, options={"initial_pitch_deg": 5.0})
    hit = np.zeros(2, dtype=bool)
    for _ in range(200):
        obs, *_ = env.step(np.zeros(1, dtype=np.float32))
        assert space.contains(obs), obs
        hit |= np.isclose(np.abs(obs[9:]), space.high[9:])
    assert hit.all()  # both integrals reached their bound and stayed inside it
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "exc", "needle"),
    [
        ({"pitch_limit": 0.0}, ValueError, "pitch_limit must be finite and > 0"),
        ({"depth_limit": -1.0}, ValueError, "depth_limit must be finite and > 0"),
        ({"pitch_limit": float("nan")}, ValueError, "pitch_limit"),
        ({"depth_limit": float("inf")}, ValueError, "depth_limit"),
        ({"pitch_limit": "0.5"}, TypeError, "pitch_limit must be a number"),
        ({"depth_limit": True}, TypeError, "depth_limit must be a number"),
    ],
)
def test_bad_limits_are_one_line_errors(kwargs, exc, needle):
    base = _biased_env()
    with pytest.raises(exc) as err:
        IntegralObservation(base, **kwargs)
    assert needle in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(exc):
        IntegralState(0.1, **kwargs)
    base.close()


class _DiscreteObs(gym.Env):
    observation_space = gym.spaces.Discrete(3)
    action_space = gym.spaces.Discrete(2)
    dt = 0.1


def test_bad_env_and_step_before_reset():
    with pytest.raises(ValueError, match="1-D Box observation"):
        IntegralObservation(_DiscreteObs())
    env = IntegralObservation(_biased_env())
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, dtype=np.float32))
    env.close()


def test_replay_state_matches_the_wrapper_bit_for_bit():
    """IntegralState on raw observations (two lanes, one restarted) gives the wrapper's ξ exactly."""
    wrapped = [IntegralObservation(_biased_env()) for _ in range(2)]
    state = IntegralState(0.1, DEFAULT_PITCH_LIMIT, DEFAULT_DEPTH_LIMIT)
    start_options = {"initial_pitch_deg": 5.0}
    obs = np.array([w.reset(seed=s, options=start_options)[0] for w, s in zip(wrapped, (1, 2), strict=True)])
    xi, start = None, np.array([True, True])
    for k in range(80):
        if k == 40:  # lane 1 starts a new episode
            obs[1] = wrapped[1].reset(seed=9)[0]
            start = np.array([False, True])
        augmented, xi = state.augment(obs[:, :9], xi, start)
        np.testing.assert_array_equal(augmented, obs)
        start = np.array([False, False])
        obs = np.array([w.step(np.array([0.2, -0.1], dtype=np.float32))[0] for w in wrapped])
    for w in wrapped:
        w.close()


# ---------------------------------------------------------------------------------------------
def _cfg(section) -> dict:
    return {"algo": "ppo", "n_timesteps": 1000, "n_steps": 64, "integral_obs": section}


def test_config_section_defaults_and_round_trip():
    cfg = parse_config(_cfg(True))
    assert (cfg.integral_obs.pitch_limit, cfg.integral_obs.depth_limit) == (DEFAULT_PITCH_LIMIT, DEFAULT_DEPTH_LIMIT)
    assert parse_config(_cfg(False)).integral_obs is None
    assert parse_config({"algo": "ppo", "n_timesteps": 1000, "n_steps": 64}).integral_obs is None
    cfg = parse_config(_cfg({"pitch_limit": 0.2}))
    assert parse_config(yaml.safe_load(yaml.safe_dump(cfg.to_yaml_dict()))) == cfg


@pytest.mark.parametrize(
    ("section", "needles"),
    [
        ({"pitch_limt": 0.2}, ["integral_obs.pitch_limt", "did you mean 'pitch_limit'"]),
        ({"depth_limit": 0.0}, ["integral_obs.depth_limit", "greater than 0"]),
    ],
)
def test_bad_config_section(tmp_path, section, needles):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_cfg(section)))
    with pytest.raises(ConfigError) as err:
        load_config(path)
    for needle in needles:
        assert needle in str(err.value)


def test_pretrain_refuses_integral_obs():
    data = {**_cfg(True), "pretrain": {"demo_episodes": 2}}
    with pytest.raises(ConfigError, match="integral_obs"):
        parse_config(data)


# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    from towfish_agents.commands.cli import main

    out = tmp_path_factory.mktemp("runs") / "ppo_residual_integral_smoke"
    config = str(CONFIGS / "ppo_residual_integral_smoke.yaml")
    assert main(["train", config, "--output", str(out), "--no-progress"]) == 0
    return out


@pytest.mark.slow
def test_trained_agent_replays_the_eval_callback(run):
    """The EvalCallback ran the wrapped env; load_trained replays its episode on the raw env as a stateful policy."""
    from towfish_agents.common.trained import load_trained

    cfg = load_config(run / "config.yaml")
    policy = load_trained(run, which="best")
    assert policy.stateful and policy.model.observation_space.shape == (11,)
    env = gym.make(cfg.eval_env(), **{**cfg.env_kwargs(), **cfg.eval_extra_kwargs()})
    obs, _ = env.reset(seed=cfg.eval_seed)
    total, done, state, start = 0.0, False, None, np.array([True])
    while not done:
        action, state = policy.predict(obs[None], state=state, episode_start=start)
        start = np.array([False])
        obs, reward, terminated, truncated, _ = env.step(action[0])
        total += reward
        done = terminated or truncated
    env.close()
    logged = float(np.load(run / "evaluations.npz")["results"][0][0])
    assert total == pytest.approx(logged, rel=1e-5)
    with pytest.raises(ValueError, match=r"shape \(9,\)"):
        policy.predict(np.zeros(11, dtype=np.float32))


def test_zoo_export_names_the_wrapper():
    """rl_zoo3 builds the same observation from its ``env_wrapper`` key."""
    from towfish_agents.training.zoo_export import zoo_hyperparams

    data = {"algo": "ppo", "n_timesteps": 1000, "n_steps": 64, "integral_obs": {"pitch_limit": 0.2}}
    (wrapper,) = zoo_hyperparams(parse_config(data))["TowFish-v0"]["env_wrapper"]
    assert wrapper == {
        "towfish_agents.common.integral_obs.IntegralObservation": {"pitch_limit": 0.2, "depth_limit": 2.0}
    }
    assert (
        "env_wrapper"
        not in zoo_hyperparams(parse_config({"algo": "ppo", "n_timesteps": 1000, "n_steps": 64}))["TowFish-v0"]
    )


def test_residual_base_sees_the_raw_observation():
    """Below the integrals the residual's LQR gets the env's 9 values; a bad base_obs is refused."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    from towfish_agents.common.residual import ResidualVecEnv, base_controller

    kwargs = {"speed": 1.0, "kick_rate": 0.0}
    venv = make_vec_env("TowFish-v0", n_envs=1, seed=0, env_kwargs=kwargs, wrapper_class=IntegralObservation,
                        vec_env_cls=DummyVecEnv)  # fmt: skip
    base = base_controller(kwargs)
    for bad in (0, 12):
        with pytest.raises(ValueError, match="base_obs must be in"):
            ResidualVecEnv(venv, base, 0.3, base_obs=bad)
    env = ResidualVecEnv(venv, base, 0.3, base_obs=9)
    obs = env.reset()
    env.step(np.zeros((1, 2), dtype=np.float32))
    np.testing.assert_array_equal(env.last_base_action, base.predict(obs[:, :9])[0])
    env.close()


@pytest.mark.slow
def test_shipping_keeps_the_integral_state(run, tmp_path):
    """A shipped copy (agents/pretrained form) is the same stateful policy."""
    from towfish_agents.common.trained import load_trained, ship_pretrained

    shipped = load_trained(ship_pretrained(run, "integral_smoke", root=tmp_path))
    original = load_trained(run)
    assert shipped.stateful
    obs = (0.05 * np.random.default_rng(1).standard_normal((30, 3, 9))).astype(np.float32)
    state = assert_same_stateful_predictions(original, shipped, obs)
    assert np.abs(state).max() > 0


@pytest.mark.slow
def test_trim_study_steady_table_takes_a_learned_agent():
    """The shipped integral-observation agent runs through the steady-error table as a stateful policy."""
    from towfish_agents.paper.trim_study import steady_table

    rows = steady_table(20, ("pretrained:ppo_residual_integral_bias",))
    assert "pretrained:ppo_residual_integral_bias: θ (deg)" in rows[0] and "LQI fins" not in rows[0]
    body = [r.split(" | ") for r in rows[2:] if r.startswith("| cg_offset_x=+0.004 | 0.5")]
    (cells,) = body
    assert cells[2] != cells[4]  # the agent's column is its own episode, not the LQR's
