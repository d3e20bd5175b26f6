"""A residual on the LQI (``residual: {variant: integral-aw}``): the base's integrators are a per-episode state,
stepped with the env in training (ResidualVecEnv), model selection (the eval env, eval_speeds) and replay
(TrainedPolicy, towfish evaluate's rollout), and restarted at every episode start."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from conftest import assert_same_stateful_predictions
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

import towfish_env  # noqa: F401
from towfish_agents.common.config import ConfigError, load_config, parse_config
from towfish_agents.common.residual import ResidualVecEnv, base_controller
from towfish_agents.common.vec_env import TowFishSB3VecEnv
from towfish_env.control.lqi import LQIPolicy
from towfish_env.envs.towfish_v1 import V1_LIMITS, V1_PHYSICS, v1_limits, v1_params

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
V1_SECTION = {**V1_PHYSICS, **V1_LIMITS, "speed": 0.5, "actuators": "both", "initial_pitch_deg": 5.0}
HORIZON = 40  # short episodes, so a rollout crosses episode ends
N_STEPS = 130


def _lqi_reference(env_id: str, env_kwargs: dict, seed: int, lqi: LQIPolicy, n_steps: int) -> tuple:
    """Observations, actions and integrals of the LQI alone in one raw env, restarted at each episode end
    (reset without a seed after the first, as an SB3 VecEnv does), the integrals restarted with it."""
    env = gym.make(env_id, **env_kwargs)
    obs, _ = env.reset(seed=seed)
    state, fresh = None, True
    observations, actions, states, ends = [obs], [], [], []
    for _ in range(n_steps):
        action, state = lqi.predict(obs[None], state=state, episode_start=np.array([fresh]))
        states.append(np.asarray(state)[0])
        actions.append(action[0])
        obs, _, terminated, truncated, _ = env.step(action[0])
        fresh = terminated or truncated
        ends.append(fresh)
        if fresh:
            obs, _ = env.reset()
        observations.append(obs)
    env.close()
    return np.array(observations), np.array(actions), np.array(states), np.array(ends)


@pytest.mark.parametrize("kind", ["dummy", "batched"])
def test_zero_residual_is_the_lqi_across_episode_ends(kind):
    """A zero network makes the env take exactly the LQI's actions, and the integrators restart with each episode."""
    n = 2
    if kind == "dummy":  # TowFish-v1 with a CG offset: the integrals grow, so a missed restart shows
        env_id, kwargs = "TowFish-v1", {"speed": 0.5, "cg_offset_x": 0.004, "max_episode_steps": HORIZON}
        venv = make_vec_env(env_id, n_envs=n, seed=7, env_kwargs=kwargs, vec_env_cls=DummyVecEnv)
        lqi = LQIPolicy("both", params=v1_params(), limits=v1_limits())  # lqr:both:integral-aw on suite_v5_bias
        section = V1_SECTION
    else:  # the natively batched TowFish-v0 adapter, full 600-step episodes (the end at step 600 is crossed)
        env_id, kwargs = "TowFish-v0", {"speed": 0.5, "actuators": "both", "initial_pitch_deg": 15.0}
        venv = TowFishSB3VecEnv(n, **kwargs)
        venv.seed(7)
        lqi = LQIPolicy("both")
        section = kwargs
    n_steps = N_STEPS if kind == "dummy" else 620
    base = base_controller(section, variant="integral-aw")
    assert isinstance(base, LQIPolicy) and base.anti_windup == "back-calculation"
    wrapped = ResidualVecEnv(venv, base, scale=0.3)
    obs = wrapped.reset()
    observations, actions, states = [obs], [], []
    for _ in range(n_steps):
        obs, *_ = wrapped.step(np.zeros((n, 2), np.float32))
        observations.append(obs)
        actions.append(wrapped.last_base_action)
        states.append(wrapped.base_state)
    wrapped.close()
    observations, actions, states = np.array(observations), np.array(actions), np.array(states)
    for i in range(n):  # env i is seeded 7 + i
        ref_obs, ref_actions, ref_states, ends = _lqi_reference(env_id, kwargs, 7 + i, lqi, n_steps)
        np.testing.assert_array_equal(actions[:, i], ref_actions)
        np.testing.assert_array_equal(observations[:, i], ref_obs)
        np.testing.assert_array_equal(states[:, i], ref_states)
        (end,) = np.flatnonzero(ends)[:1]
        assert np.abs(ref_states[end]).max() > 1e-3  # the integrals the restart must clear are not small
        fresh = lqi.predict(ref_obs[end + 1][None], state=None, episode_start=np.array([True]))[1][0]
        np.testing.assert_array_equal(states[end + 1, i], fresh)  # the next episode's first step starts from 0


def test_residual_section_takes_the_lqi_and_refuses_what_cannot_run():
    data = yaml.safe_load((CONFIGS / "ppo_residual_lqi_bias.yaml").read_text())
    cfg = parse_config(data)
    assert cfg.residual.variant == "integral-aw" and cfg.eval_speeds == [0.5, 1.0, 2.0, 3.0]
    assert cfg.n_eval_episodes % len(cfg.eval_speeds) == 0
    with pytest.raises(ConfigError, match="variant"):
        parse_config({**data, "residual": {"variant": "integral-bad"}})
    with pytest.raises(ConfigError, match=r"n_eval_episodes \(6\) must be a multiple of len\(eval_speeds\) \(4\)"):
        parse_config({**data, "n_eval_episodes": 6})
    with pytest.raises(ConfigError, match="eval_speeds"):
        parse_config({**data, "eval_speeds": [0.2]})
    plain = {"algo": "ppo", "n_timesteps": 1000, "n_steps": 64, "pretrain": {"demo_episodes": 2}}
    with pytest.raises(ConfigError, match=r"residual\.variant 'integral-aw' .*stateful"):
        parse_config({**plain, "residual": {"variant": "integral-aw"}})


def test_lqi_variant_names_are_the_evaluations():
    """The residual's variants are the names ``towfish evaluate`` builds as the LQI (lqr:<act>:integral[-aw])."""
    from towfish_agents.evaluation.controllers import LQI_VARIANTS, make_lqr
    from towfish_env.control.lqi import VARIANTS

    assert LQI_VARIANTS == VARIANTS
    for variant, anti_windup in VARIANTS.items():
        assert make_lqr("both", variant).anti_windup == anti_windup == base_controller({}, variant=variant).anti_windup


# ---------------------------------------------------------------------------------------------
EVAL_SPEEDS = [0.5, 3.0]


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """The integral smoke recipe on the LQI, model selection on one episode at each of two speeds."""
    from towfish_agents.commands.cli import main

    tmp = tmp_path_factory.mktemp("runs")
    data = yaml.safe_load((CONFIGS / "ppo_residual_integral_smoke.yaml").read_text())
    data["residual"] = {"variant": "integral-aw", "scale": 0.3}
    data["env"]["speed"] = [0.5, 3.0]
    data.update(n_eval_episodes=2, eval_speeds=EVAL_SPEEDS)
    config = tmp / "ppo_residual_lqi_smoke.yaml"
    config.write_text(yaml.safe_dump(data))
    out = tmp / "ppo_residual_lqi_smoke"
    assert main(["train", str(config), "--output", str(out), "--no-progress"]) == 0
    return out


@pytest.mark.slow
def test_replay_reproduces_the_model_selection_episodes(run):
    """Both logged evaluation returns (0.5 then 3 m/s, one env: the second episode follows the first) are
    what the loaded policy gets on the raw env, the LQI's integrators and ξ restarted between them."""
    from towfish_agents.common.trained import load_trained

    cfg = load_config(run / "config.yaml")
    policy = load_trained(run, which="best")
    assert policy.stateful and policy.base_stateful and isinstance(policy.base, LQIPolicy)
    logged = np.load(run / "evaluations.npz")["results"][0]
    env = gym.make(cfg.eval_env(), **{**cfg.env_kwargs(), **cfg.eval_extra_kwargs()})
    totals, seed = [], cfg.eval_seed
    for speed in EVAL_SPEEDS:
        obs, _ = env.reset(seed=seed, options={"speed": speed})
        assert env.unwrapped.speed == speed
        seed = None
        total, done, state, start = 0.0, False, None, np.array([True])
        while not done:
            action, state = policy.predict(obs[None], state=state, episode_start=start)
            assert state.shape == (1, 4)  # ξ of the network's observation, then the LQI's two integrals
            start = np.array([False])
            obs, reward, terminated, truncated, _ = env.step(action[0])
            total += reward
            done = terminated or truncated
        totals.append(total)
    env.close()
    np.testing.assert_allclose(totals, logged, rtol=1e-5)
    assert abs(totals[0] - totals[1]) > 1e-3  # two different episodes, not one replayed twice


@pytest.mark.slow
def test_evaluate_rollout_replays_the_first_episode_and_a_zero_network_is_the_lqi(run):
    """towfish evaluate's rollout (state per lane) gives the logged return; with the network's output layer
    zeroed the agent takes exactly the actions of lqr:both:integral-aw."""
    import torch

    from towfish_agents.common.trained import _float64_actor, load_trained
    from towfish_agents.evaluation.controllers import make_lqr
    from towfish_agents.evaluation.rollout import run_episodes

    cfg = load_config(run / "config.yaml")
    policy = load_trained(run, which="best")
    logged = float(np.load(run / "evaluations.npz")["results"][0][0])

    def rollout(p):
        env = gym.make(cfg.eval_env(), **{**cfg.env_kwargs(), **cfg.eval_extra_kwargs()})
        try:
            return run_episodes(p, [env], [cfg.eval_seed], {"speed": EVAL_SPEEDS[0]}, "x")
        finally:
            env.close()

    assert -rollout(policy).cost[0] == pytest.approx(logged, rel=1e-5)
    with torch.no_grad():
        policy.model.policy.action_net.weight.zero_()
        policy.model.policy.action_net.bias.zero_()
    policy._actor64 = _float64_actor(policy.model)
    zeroed, lqi = rollout(policy), rollout(make_lqr("both", "integral-aw", params=v1_params(), limits=v1_limits()))
    assert zeroed.cost[0] == lqi.cost[0] and zeroed.cost[0] != pytest.approx(-logged, rel=1e-3)
    for key in zeroed.traces:
        np.testing.assert_array_equal(zeroed.traces[key], lqi.traces[key])


@pytest.mark.slow
def test_shipping_keeps_the_lqi_state(run, tmp_path):
    """A shipped copy (agents/pretrained form) is the same stateful policy, the LQI's integrals included."""
    from towfish_agents.common.trained import load_trained, ship_pretrained

    shipped = load_trained(ship_pretrained(run, "lqi_smoke", root=tmp_path))
    original = load_trained(run)
    assert shipped.stateful and shipped.base_stateful
    obs = (0.05 * np.random.default_rng(1).standard_normal((30, 3, 9))).astype(np.float32)
    state = assert_same_stateful_predictions(original, shipped, obs)
    assert state.shape == (3, 4) and np.abs(state[:, 2:]).max() > 0


@pytest.mark.slow
def test_the_shipped_lqi_residual_is_stateful_on_the_lqi():
    from towfish_agents.common.trained import load_trained, pretrained_dir

    policy = load_trained(pretrained_dir() / "ppo_residual_lqi_bias")
    assert policy.stateful and isinstance(policy.base, LQIPolicy) and policy.base.anti_windup == "back-calculation"
    assert policy.env_id == "TowFish-v1" and policy.config["eval_speeds"] == [0.5, 1.0, 2.0, 3.0]
