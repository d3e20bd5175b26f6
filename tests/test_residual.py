"""Residual policy learning on top of the LQR: the wrapper, the loader and the config section."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from conftest import episode_return
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

import towfish_env  # noqa: F401
from towfish_agents.commands.cli import main
from towfish_agents.common.config import ConfigError, load_config, parse_config
from towfish_agents.common.residual import ResidualVecEnv, base_controller, residual_action, residual_scale
from towfish_agents.common.trained import load_trained
from towfish_agents.common.vec_env import TowFishSB3VecEnv
from towfish_env.control.lqr import DEFAULT_VARIANT, LQRPolicy

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
ENV = {"speed": 0.5, "actuators": "both", "initial_pitch_deg": 15.0}
N_STEPS = 120


def _lqr_rollout(seed: int, actions_fn=None) -> tuple[np.ndarray, np.ndarray]:
    """Observations and rewards of the LQR (plus ``actions_fn(obs)``, already in action units) in the raw env."""
    env = gym.make("TowFish-v0", **ENV)
    lqr = LQRPolicy(actuators="both")
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for _ in range(N_STEPS):
        action = lqr(obs) if actions_fn is None else actions_fn(lqr(obs), obs)
        obs, reward, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        assert not (terminated or truncated)
    env.close()
    return np.array(observations), np.array(rewards)


def _wrapped_rollout(venv, rl_actions) -> tuple[np.ndarray, np.ndarray]:
    obs = venv.reset()
    observations, rewards = [obs], []
    for k in range(N_STEPS):
        obs, reward, _, _ = venv.step(rl_actions(k, obs))
        observations.append(obs)
        rewards.append(reward)
    venv.close()
    return np.array(observations), np.array(rewards)


def _residual(venv) -> ResidualVecEnv:
    return ResidualVecEnv(venv, base_controller(ENV), scale=0.3)


@pytest.mark.parametrize("kind", ["dummy", "batched"])
def test_zero_residual_is_the_lqr(kind):
    n = 2
    if kind == "dummy":
        venv = make_vec_env("TowFish-v0", n_envs=n, seed=7, env_kwargs=ENV, vec_env_cls=DummyVecEnv)
    else:
        venv = TowFishSB3VecEnv(n, **ENV)
        venv.seed(7)
    obs, rewards = _wrapped_rollout(_residual(venv), lambda k, o: np.zeros((n, 2), np.float32))
    for i in range(n):  # env i is seeded 7 + i in both VecEnvs
        ref_obs, ref_rewards = _lqr_rollout(7 + i)
        np.testing.assert_allclose(obs[:, i], ref_obs, rtol=0, atol=1e-6)
        np.testing.assert_allclose(rewards[:, i], ref_rewards, rtol=1e-6, atol=1e-9)


def test_residual_is_added_scaled_and_clipped():
    rng = np.random.default_rng(0)
    residuals = rng.uniform(-1.5, 1.5, size=(N_STEPS, 2)).astype(np.float32)  # beyond [-1, 1] on purpose
    venv = make_vec_env("TowFish-v0", n_envs=1, seed=3, env_kwargs=ENV, vec_env_cls=DummyVecEnv)
    obs, rewards = _wrapped_rollout(_residual(venv), lambda k, o: residuals[k : k + 1])
    step = iter(range(N_STEPS))

    def by_hand(a_lqr, _obs):
        rl = np.clip(residuals[next(step)], -1, 1)
        return np.clip(a_lqr + 0.3 * rl, -1, 1).astype(np.float32)

    ref_obs, ref_rewards = _lqr_rollout(3, by_hand)
    np.testing.assert_allclose(obs[:, 0], ref_obs, atol=1e-6)
    np.testing.assert_allclose(rewards[:, 0], ref_rewards, rtol=1e-6, atol=1e-9)
    # The residual changed the trajectory: the test above would not pass for any action.
    assert np.abs(ref_obs - _lqr_rollout(3)[0]).max() > 1e-3


def test_residual_action_bounds():
    base = np.array([[0.9, -0.5], [-1.0, 0.0]], np.float32)
    out = residual_action(base, np.array([[1.0, 2.0], [-1.0, -0.5]]), 0.3)
    np.testing.assert_allclose(out, [[1.0, -0.2], [-1.0, -0.15]], atol=1e-7)
    assert out.dtype == np.float32
    with pytest.raises(ValueError, match="scale"):
        ResidualVecEnv(DummyVecEnv([lambda: gym.make("TowFish-v0")]), base_controller({}), 0.0)


def test_per_channel_scale_scales_each_action_channel():
    """``scale: [s_fin, s_mass]``: the fin residual by s_fin, the mass force's by s_mass; a scalar as before."""
    base = np.array([[0.0, 0.0], [0.9, -0.5]], np.float32)
    rl = np.array([[0.5, 0.5], [1.0, -1.0]], np.float32)
    np.testing.assert_allclose(residual_action(base, rl, np.array([0.6, 2.0])), [[0.3, 1.0], [1.0, -1.0]], atol=1e-7)
    np.testing.assert_allclose(residual_action(base[0], rl[0], np.array([0.2, 1.2])), [0.1, 0.6], atol=1e-7)
    assert residual_scale(1.2, 2) == 1.2 and isinstance(residual_scale(1.2, 2), float)
    np.testing.assert_array_equal(residual_scale([0.6, 2.0], 2), [0.6, 2.0])
    venv = ResidualVecEnv(
        make_vec_env("TowFish-v0", n_envs=1, seed=3, env_kwargs=ENV, vec_env_cls=DummyVecEnv),
        base_controller(ENV),
        [0.1, 0.9],
    )
    obs, _ = _wrapped_rollout(venv, lambda k, o: np.ones((1, 2), np.float32))
    ref_obs, _ = _lqr_rollout(3, lambda a, _o: np.clip(a + np.array([0.1, 0.9]), -1, 1).astype(np.float32))
    np.testing.assert_allclose(obs[:, 0], ref_obs, atol=1e-6)


@pytest.mark.parametrize(
    ("scale", "message"),
    [([0.6, 2.0, 1.0], "list of 2 entries"), ([0.6], "list of 2 entries"), ([0.6, 0.0], "entries must be > 0")],
)
def test_bad_per_channel_scale_is_refused_in_one_line(scale, message):
    with pytest.raises(ValueError, match=message) as err:
        ResidualVecEnv(DummyVecEnv([lambda: gym.make("TowFish-v0")]), base_controller({}), scale)
    assert "\n" not in str(err.value)


def test_base_controller_follows_the_env_limits():
    lqr = base_controller({"actuators": "fins", "fin_max_deg": 20.0})
    assert lqr.actuators == "fins" and lqr.variant == DEFAULT_VARIANT and lqr.limits.fin_max_deg == 20.0
    with pytest.raises(ValueError, match="controller"):
        base_controller({}, controller="pid")


# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "ppo_residual_smoke"
    assert main(["train", str(CONFIGS / "ppo_residual_smoke.yaml"), "--output", str(out), "--no-progress"]) == 0
    return out


def test_loader_replays_the_training_action(run):
    policy = load_trained(run)
    assert policy.name == "ppo+lqr:ppo_residual_smoke"
    assert policy.residual_scale == pytest.approx(0.3) and isinstance(policy.base, LQRPolicy)
    env = gym.make("TowFish-v0", **policy.env_kwargs)
    obs, _ = env.reset(seed=1)
    batch = []
    for _ in range(20):
        action, _ = policy.predict(obs)
        rl = policy.network_action(obs)  # SB3's network in float64; within float32 rounding of SB3's predict
        sb3, _ = policy.model.predict(policy.normalize_obs(obs), deterministic=True)
        np.testing.assert_allclose(rl, sb3, atol=1e-5)
        np.testing.assert_array_equal(action, residual_action(LQRPolicy(actuators="both")(obs), rl, 0.3))
        batch.append(obs)
        obs, *_ = env.step(action)
    env.close()
    batched, _ = policy.predict(np.array(batch))
    np.testing.assert_allclose(batched, [policy.predict(o)[0] for o in batch], atol=1e-6)


def test_loader_reproduces_the_eval_callback(run):
    """The EvalCallback ran LQR + residual in the wrapped eval env; load_trained replays its episode."""
    cfg = load_config(run / "config.yaml")
    evaluations = np.load(run / "evaluations.npz")
    assert len(evaluations["results"]) == 1  # so best_model.zip holds the evaluated weights

    def replay(policy) -> float:
        return episode_return(gym.make("TowFish-v0", **cfg.env_kwargs()), policy, cfg.eval_seed)

    logged = float(evaluations["results"][0][0])
    assert replay(load_trained(run, which="best")) == pytest.approx(logged, rel=1e-5)
    # The residual matters on this episode: the LQR alone does not give the logged return.
    assert replay(LQRPolicy(actuators="both")) != pytest.approx(logged, rel=1e-3)


def test_plain_runs_are_not_residual(tmp_path):
    data = yaml.safe_load((CONFIGS / "ppo_residual_smoke.yaml").read_text())
    assert parse_config(data).residual is not None
    del data["residual"]
    assert parse_config(data).residual is None


# ---------------------------------------------------------------------------------------------
def _cfg(residual) -> dict:
    return {"algo": "ppo", "n_timesteps": 1000, "n_steps": 64, "residual": residual}


def test_residual_section_defaults_and_round_trip():
    cfg = parse_config(_cfg(True))
    assert (cfg.residual.controller, cfg.residual.variant, cfg.residual.scale) == ("lqr", None, 0.3)
    assert parse_config(_cfg(False)).residual is None
    cfg = parse_config(_cfg({"variant": "clipped", "scale": 0.5}))
    assert parse_config(yaml.safe_load(yaml.safe_dump(cfg.to_yaml_dict()))) == cfg
    cfg = parse_config(_cfg({"scale": [0.8, "2.0"]}))  # one per action channel: fins, mass force
    assert cfg.residual.scale == [0.8, 2.0]
    assert parse_config(yaml.safe_load(yaml.safe_dump(cfg.to_yaml_dict()))) == cfg


@pytest.mark.parametrize(
    ("residual", "needles"),
    [
        (
            {"scael": 0.3},
            ["residual.scael", "did you mean 'scale'", "allowed keys: controller, scale, variant, zero_init"],
        ),
        ({"scale": 0.0}, ["residual.scale", "greater than 0"]),
        ({"scale": 2.5}, ["residual.scale", "less than or equal to 2"]),
        ({"scale": [0.6, -1.0]}, ["residual.scale", "greater than 0"]),
        ({"scale": [0.6, 2.5]}, ["residual.scale", "less than or equal to 2"]),
        ({"scale": []}, ["residual.scale", "one entry per action channel"]),
        ({"scale": [0.6, "wide"]}, ["residual.scale", "a number in (0, 2]"]),
        ({"variant": "highgain"}, ["residual.variant", "clipped", "lowgain"]),
        ({"controller": "pid"}, ["residual.controller", "'lqr'"]),
    ],
)
def test_bad_residual_section(tmp_path, residual, needles):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_cfg(residual)))
    with pytest.raises(ConfigError) as err:
        load_config(path)
    for needle in needles:
        assert needle in str(err.value)
    assert str(path) in str(err.value)
