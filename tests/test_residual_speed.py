"""A speed-dependent residual reach (``residual: {scale: {speed: reach, ...}}``): the interpolation, the wrapper,
the loader, the imitation targets, and the config's one-line refusals."""

from __future__ import annotations

import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

import towfish_env  # noqa: F401
from towfish_agents.common.config import ConfigError, load_config, parse_config
from towfish_agents.common.residual import (
    ResidualVecEnv,
    SpeedScale,
    base_controller,
    reach_at,
    residual_action,
    residual_scale,
)
from towfish_agents.common.trained import load_trained
from towfish_agents.training.imitation import residual_targets
from towfish_env.control.lqr import LQRPolicy

KNOTS = {0.5: [1.0, 0.5], 1.5: [1.2, 0.5], 3.0: [1.2, 2.0]}
SHIPPED = Path(__file__).resolve().parents[1] / "agents" / "pretrained" / "ppo_residual_dagger_mpc_ft"


def _obs_at(speed: float, rng: np.random.Generator) -> np.ndarray:
    """A TowFish-v0 observation at ``speed``: obs[8] = (V̄ − 1.75) / 1.25, the rest small random values."""
    obs = rng.uniform(-0.3, 0.3, size=9).astype(np.float32)
    obs[8] = (speed - 1.75) / 1.25
    return obs


def test_reach_at_and_between_the_knots_is_the_hand_interpolation():
    s = SpeedScale(KNOTS, 2)
    # At the knots, and between them by hand: 1.0 is halfway 0.5 -> 1.5, 2.25 halfway 1.5 -> 3.0.
    np.testing.assert_allclose(s(0.5), [1.0, 0.5])
    np.testing.assert_allclose(s(1.5), [1.2, 0.5])
    np.testing.assert_allclose(s(3.0), [1.2, 2.0])
    np.testing.assert_allclose(s(1.0), [1.1, 0.5])
    np.testing.assert_allclose(s(2.25), [1.2, 1.25])
    np.testing.assert_allclose(s(2.7), [1.2, 0.5 + 1.5 * 1.2 / 1.5])
    np.testing.assert_allclose(s(np.array([0.5, 1.0, 2.25])), [[1.0, 0.5], [1.1, 0.5], [1.2, 1.25]])
    # Outside the knots the end reach holds (a schedule from 1 m/s covers 0.5 m/s with its first knot).
    narrow = SpeedScale({1.0: 0.4, 2.0: 0.8}, 2)
    np.testing.assert_allclose(narrow(np.array([0.5, 1.5, 3.0])), [[0.4, 0.4], [0.6, 0.6], [0.8, 0.8]])
    # From an observation: the speed is decoded from obs[8].
    rng = np.random.default_rng(0)
    batch = np.stack([_obs_at(v, rng) for v in (0.5, 1.0, 2.25, 3.0)])
    np.testing.assert_allclose(s.at_obs(batch), [[1.0, 0.5], [1.1, 0.5], [1.2, 1.25], [1.2, 2.0]], atol=1e-6)
    np.testing.assert_allclose(s.at_obs(batch[1]), [1.1, 0.5], atol=1e-6)
    # The knots given out of order are the same reach; the config mapping round-trips.
    assert SpeedScale({3.0: [1.2, 2.0], 0.5: [1.0, 0.5], 1.5: [1.2, 0.5]}, 2) == s
    assert SpeedScale(s.to_config(), 2) == s


def test_residual_action_uses_the_reach_at_each_rows_speed():
    rng = np.random.default_rng(1)
    obs = np.stack([_obs_at(v, rng) for v in (0.5, 2.25)])
    base = np.array([[0.1, -0.2], [0.0, 0.3]])
    rl = np.array([[0.5, 1.0], [-0.5, 0.4]])
    by_hand = np.clip(base + np.array([[1.0, 0.5], [1.2, 1.25]]) * rl, -1, 1)
    np.testing.assert_allclose(residual_action(base, rl, SpeedScale(KNOTS, 2), obs), by_hand, atol=1e-6)
    with pytest.raises(TypeError, match="needs the observation") as err:
        residual_action(base, rl, SpeedScale(KNOTS, 2))
    assert "\n" not in str(err.value)
    # Plain reaches ignore the observation: a number and a per-channel list are as before.
    assert reach_at(0.3, obs) == 0.3
    np.testing.assert_array_equal(reach_at(residual_scale([0.6, 2.0], 2), obs), [0.6, 2.0])


def test_imitation_targets_invert_the_speed_dependent_residual():
    """residual_targets' network outputs make the residual policy take the expert's action, at every speed."""
    rng = np.random.default_rng(2)
    base = LQRPolicy(actuators="both")
    obs = np.stack([_obs_at(v, rng) for v in np.linspace(0.5, 3.0, 11)])
    a_base = base.predict(obs)[0]
    expert = np.clip(a_base + rng.uniform(-0.4, 0.4, size=a_base.shape), -1, 1).astype(np.float32)
    targets = residual_targets(base, obs, expert, KNOTS)
    assert np.all(np.abs(targets) < 1)  # within reach (the smallest reach is 0.5)
    np.testing.assert_allclose(residual_action(a_base, targets, SpeedScale(KNOTS, 2), obs), expert, atol=1e-6)


@pytest.mark.parametrize("speed", [0.5, 1.0, 2.25, 3.0])
def test_zero_residual_is_the_lqr_and_ones_take_the_full_reach_at_each_speed(speed):
    env_kwargs = {"speed": speed, "actuators": "both", "initial_pitch_deg": 15.0}

    def rollout(rl_value: float, by_hand) -> None:
        venv = ResidualVecEnv(
            make_vec_env("TowFish-v0", n_envs=1, seed=5, env_kwargs=env_kwargs, vec_env_cls=DummyVecEnv),
            base_controller(env_kwargs),
            KNOTS,
        )
        obs = venv.reset()
        env = gym.make("TowFish-v0", **env_kwargs)
        ref, _ = env.reset(seed=5)
        lqr = LQRPolicy(actuators="both")
        for k in range(60):
            sign = 1.0 if k % 4 < 2 else -1.0  # +1, +1, -1, -1, ...: the full reach both ways, no runaway
            obs, *_ = venv.step(np.full((1, 2), sign * rl_value, np.float32))
            ref, *_ = env.step(by_hand(lqr(ref), sign))
            np.testing.assert_allclose(obs[0], ref, atol=1e-6)
        venv.close()
        env.close()

    rollout(0.0, lambda a, sign: a)  # a zero network is the LQR exactly
    reach = SpeedScale(KNOTS, 2)(speed)
    rollout(1.0, lambda a, sign: np.clip(a + sign * reach, -1, 1).astype(np.float32))


@pytest.fixture(scope="module")
def speed_agent(tmp_path_factory) -> Path:
    """The shipped `_ft` network with a speed-dependent reach in its config (a copy; the stamp renewed)."""
    out = tmp_path_factory.mktemp("agents") / "ft_speed"
    shutil.copytree(SHIPPED, out)
    config = yaml.safe_load((out / "config.yaml").read_text())
    config["residual"]["scale"] = KNOTS
    (out / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    return out


def test_loader_applies_the_reach_of_the_observed_speed(speed_agent):
    policy = load_trained(speed_agent)
    assert policy.residual_scale == SpeedScale(KNOTS, 2)
    rng = np.random.default_rng(3)
    obs = np.stack([_obs_at(v, rng) for v in (0.5, 1.0, 2.25, 3.0)])
    net = np.clip(policy.network_action(obs).astype(np.float64), -1, 1)
    assert np.abs(net).max() > 1e-3  # the network is not zero, so the reach shows
    a_lqr = LQRPolicy(actuators="both", variant="clipped").predict(obs)[0]
    by_hand = np.clip(a_lqr + np.array([[1.0, 0.5], [1.1, 0.5], [1.2, 1.25], [1.2, 2.0]]) * net, -1, 1)
    np.testing.assert_allclose(policy.predict(obs)[0], by_hand, atol=1e-6)
    np.testing.assert_allclose(policy.predict(obs[2])[0], by_hand[2], atol=1e-6)


def test_loaded_zero_network_is_the_lqr_at_every_speed(speed_agent, tmp_path):
    from stable_baselines3 import PPO

    from towfish_agents.common.residual import zero_action_layer
    from towfish_agents.common.run_folder import atomic_path, stamp_pair

    folder = tmp_path / "zero"
    shutil.copytree(speed_agent, folder)
    model = PPO.load(folder / "final_model.zip", device="cpu")
    zero_action_layer(model)
    with atomic_path(folder / "vecnormalize.pkl") as stats, atomic_path(folder / "final_model.zip") as tmp:
        shutil.copyfile(speed_agent / "vecnormalize.pkl", stats)
        model.save(tmp)
        stamp_pair(tmp, stats)
    policy = load_trained(folder)
    rng = np.random.default_rng(4)
    obs = np.stack([_obs_at(v, rng) for v in np.linspace(0.5, 3.0, 26)])
    lqr = LQRPolicy(actuators="both", variant="clipped").predict(obs)[0]
    np.testing.assert_array_equal(policy.predict(obs)[0], lqr)


def _cfg(scale) -> dict:
    return {"algo": "ppo", "n_timesteps": 1000, "n_steps": 64, "residual": {"scale": scale}}


def test_config_takes_a_speed_mapping_and_round_trips():
    cfg = parse_config(_cfg({3.0: [1.2, "2.0"], "0.5": [1.0, 0.5]}))
    assert cfg.residual.scale == {0.5: [1.0, 0.5], 3.0: [1.2, 2.0]}  # sorted by speed, numbers
    assert list(cfg.residual.scale) == [0.5, 3.0]
    assert parse_config(yaml.safe_load(yaml.safe_dump(cfg.to_yaml_dict()))) == cfg
    assert parse_config(_cfg({0.5: 0.4, 3: 1.2})).residual.scale == {0.5: 0.4, 3.0: 1.2}
    assert parse_config(_cfg(1.2)).residual.scale == 1.2  # the plain forms are unchanged
    assert parse_config(_cfg([0.6, 2.0])).residual.scale == [0.6, 2.0]


@pytest.mark.parametrize(
    ("scale", "needle"),
    [
        ({0.5: 1.0}, "at least two knots"),
        ({}, "at least two knots"),
        ({0.2: 1.0, 3.0: 1.2}, "knot speeds must be numbers in [0.5, 3.0] m/s, got 0.2"),
        ({0.5: 1.0, 3.5: 1.2}, "knot speeds must be numbers in [0.5, 3.0] m/s, got 3.5"),
        ({"fast": 1.0, 3.0: 1.2}, "knot speeds must be numbers"),
        ({3: 1.0, "3.0": 1.2}, "knot speed 3.0 m/s is given twice"),
        ({0.5: [1.0, 0.5], 3.0: 1.2}, "every knot must be a number, or every knot a list of the same length"),
        ({0.5: [1.0, 0.5], 3.0: [1.2, 2.0, 1.0]}, "every knot a list of the same length"),
        ({0.5: 0.0, 3.0: 1.2}, "greater than 0"),
        ({0.5: [1.0, 2.5], 3.0: 1.2}, "less than or equal to 2"),
        ({0.5: "wide", 3.0: 1.2}, "a number in (0, 2]"),
    ],
)
def test_bad_knots_are_refused_in_one_line(tmp_path, scale, needle):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_cfg(scale)))
    with pytest.raises(ConfigError) as err:
        load_config(path)
    message = str(err.value)
    assert needle in message and "residual.scale" in message and str(path) in message
    assert len([line for line in message.splitlines() if needle in line]) == 1


@pytest.mark.parametrize(
    ("knots", "needle"),
    [
        ({0.5: [1.0, 0.5, 1.0], 3.0: [1.2, 2.0, 1.0]}, "list of 2 entries"),
        ({0.5: 1.0}, "at least two knots"),
        ({0.5: 1.0, "x": 1.2}, "knot speeds must be numbers"),
        ({0.5: 1.0, 1: -1.0}, "must be > 0"),
        ({0.5: 1.0, "0.5": 1.2}, "finite and distinct"),
    ],
)
def test_bad_knots_are_refused_in_one_line_by_the_wrapper(knots, needle):
    with pytest.raises(ValueError, match=needle) as err:
        ResidualVecEnv(DummyVecEnv([lambda: gym.make("TowFish-v0")]), base_controller({}), knots)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(("env_id", "n_obs", "n_act"), [("TowFish-v0", 9, 2), ("TowFish3D-v0", None, 4)])
def test_speed_read_off_the_observation_is_the_models_decoded_speed(env_id, n_obs, n_act):
    """SpeedScale reads V̄ from one observation entry (found once from the model's decode_obs): the same speed as
    decode_obs on random observations, one at a time (the per-step path) and in a batch."""
    from towfish_env.models.base import model_for_env

    model = model_for_env(env_id)
    n_obs = model.n_obs if n_obs is None else n_obs
    obs = np.random.default_rng(5).uniform(-1.3, 1.3, (200, n_obs))
    speed = model.decode_obs(model.default_params(), model.default_limits(), obs).speed
    s = SpeedScale({0.5: 0.4, 1.2: 1.5, 3.0: 0.9}, n_act, env_id)
    expected = np.stack([np.interp(speed, s.speeds, s.values[:, c]) for c in range(n_act)], axis=-1)
    np.testing.assert_allclose(s.at_obs(obs), expected, atol=1e-12)
    np.testing.assert_allclose(np.stack([s.at_obs(o) for o in obs]), expected, atol=1e-12)
