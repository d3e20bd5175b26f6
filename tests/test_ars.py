"""ARS (towfish_agents.training.ars): the update on a quadratic, common random numbers, the saved run's replay."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from conftest import episode_return

from towfish_agents.training.ars import LinearResidualRollout, ars_update, save_run

ENV_KWARGS = {
    "speed": 0.5,
    "actuators": "all",
    "initial_yaw_deg": 0.0,
    "initial_roll_deg": 0.0,
    "kick_rate": 0.2,
    "kick_std_deg_s": 20.0,
}


def test_ars_update_converges_on_a_quadratic():
    """R(θ) = −‖A(θ − θ*)‖² + noise shared by the ± pair (CRN): ARS reaches the closed-form optimum θ*."""
    rng = np.random.default_rng(0)
    target = rng.standard_normal((3, 4))
    a = np.diag([1.0, 2.0, 0.5, 1.5])

    def ret(theta, noise):
        return -np.sum(((theta - target) @ a) ** 2) + noise

    theta = np.zeros_like(target)
    start = np.linalg.norm(theta - target)
    for _ in range(400):
        deltas = rng.standard_normal((8, *theta.shape))
        noise = rng.normal(0.0, 5.0)  # large, but the same for θ + νδ and θ − νδ: it cancels in R+ − R−
        r_plus = np.array([ret(theta + 0.05 * d, noise) for d in deltas])
        r_minus = np.array([ret(theta - 0.05 * d, noise) for d in deltas])
        theta = ars_update(theta, deltas, r_plus, r_minus, step_size=0.02, top_b=4)
    assert np.linalg.norm(theta - target) < 0.05 * start


def test_ars_update_rejects_bad_arguments():
    d = np.zeros((4, 2))
    with pytest.raises(ValueError, match="top_b"):
        ars_update(np.zeros(2), d, np.zeros(4), np.zeros(4), 0.1, 5)
    with pytest.raises(ValueError, match="r_plus"):
        ars_update(np.zeros(2), d, np.zeros(3), np.zeros(4), 0.1, 2)


def _stats():
    rng = np.random.default_rng(3)
    return rng.normal(0.0, 0.05, 18), rng.uniform(0.05, 0.5, 18)


@pytest.mark.slow  # the LQR design (~7 s) and numba warm-up
def test_crn_plus_and_minus_rollouts_see_the_same_kicks(monkeypatch):
    """θ + νδ and θ − νδ on one seed get the same kick times and jumps (and different returns)."""
    import towfish_env.envs.towfish3d_v0 as v0

    mean, std = _stats()
    rollout = LinearResidualRollout({**ENV_KWARGS, "kick_rate": 2.0}, mean, std, 10.0, 0.3)
    log = []
    original = v0.dynamics3d.kick_batch

    def spy(params, xs, roll, yaw):
        log.append((np.array(roll), np.array(yaw)))
        return original(params, xs, roll, yaw)

    monkeypatch.setattr(v0.dynamics3d, "kick_batch", spy)
    delta = np.random.default_rng(1).standard_normal((4, 19))
    thetas = np.stack([0.3 * delta, -0.3 * delta])
    r = rollout.returns(thetas, [100_000, 100_001], max_steps=60)  # rows: (+, s0), (+, s1), (-, s0), (-, s1)
    assert r.shape == (2, 2)
    assert np.all(r[0] != r[1])  # the policies differ
    assert len(log) >= 3
    for roll, yaw in log:  # the kicked rows come in row order: the + rows' jumps, then the same for the - rows
        n = len(roll)
        assert n % 2 == 0
        np.testing.assert_array_equal(roll[: n // 2], roll[n // 2 :])
        np.testing.assert_array_equal(yaw[: n // 2], yaw[n // 2 :])
    kicked_s0 = sum(1 for roll, _ in log if len(roll) in (2, 4))
    assert kicked_s0 > 0
    rollout.close()


def _template(tmp_path):
    """A linear-residual PPO run folder (net_arch pi: []) with fixed observation statistics, as towfish train writes."""
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import towfish_env  # noqa: F401

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("TowFish3D-v0", **ENV_KWARGS)]), norm_reward=False)
    mean, std = _stats()
    venv.obs_rms.mean, venv.obs_rms.var = mean, std**2
    model = PPO("MlpPolicy", venv, policy_kwargs={"net_arch": {"pi": [], "vf": [8]}}, device="cpu", n_steps=64)
    run = tmp_path / "template"
    run.mkdir()
    model.save(run / "best_model.zip")
    venv.save(run / "best_vecnormalize.pkl")
    config = {
        "algo": "ppo",
        "normalize": {"norm_obs": True, "norm_reward": False, "clip_obs": 10.0},
        "policy_kwargs": {"net_arch": {"pi": [], "vf": [8]}},
        "residual": {"controller": "lqr3d", "variant": None, "scale": 0.3},
        "env_id": "TowFish3D-v0",
        "env_kwargs": ENV_KWARGS,
    }
    (run / "config.yaml").write_text(yaml.safe_dump(config))
    venv.close()
    return run


@pytest.mark.slow  # three LQR designs (~7 s each on a loaded machine)
def test_saved_run_replays_lqr_plus_linear_residual(tmp_path):
    """load_trained of the saved run: θ = 0 gives lqr3d:all exactly; θ ≠ 0 gives the rollout's LQR + θ·obs."""
    from towfish_agents.common.trained import load_trained
    from towfish_agents.training.ars import read_template

    template = _template(tmp_path)
    model, mean, std, clip = read_template(template)
    rollout = LinearResidualRollout(ENV_KWARGS, mean, std, clip, 0.3)
    env = rollout._env(16)
    obs, _ = env.reset(seed=100_000)
    for _ in range(30):  # observations off the straight tow
        obs, *_ = env.step(rollout.base_action(obs) + np.random.default_rng(0).uniform(-0.3, 0.3, (16, 4)))

    save_run(model, np.zeros((4, 19)), template, tmp_path / "zero", {})
    zero = load_trained(tmp_path / "zero")
    np.testing.assert_array_equal(zero.predict(obs)[0], zero.base.predict(obs)[0])
    np.testing.assert_array_equal(zero.predict(obs)[0], rollout.base.predict(obs)[0])

    theta = 0.3 * np.random.default_rng(2).standard_normal((4, 19))
    save_run(model, theta, template, tmp_path / "theta", {})
    agent = load_trained(tmp_path / "theta")
    from towfish_agents.common.residual import residual_action

    x = np.clip((obs.astype(np.float64) - mean) / std, -clip, clip)
    expected = residual_action(agent.base.predict(obs)[0], np.clip(x @ theta[:, :-1].T + theta[:, -1], -1, 1), 0.3)
    np.testing.assert_allclose(agent.predict(obs)[0], expected, atol=2e-6)
    ours = residual_action(rollout.base_action(obs), rollout.network_action(theta[None], obs[None])[0], 0.3)
    np.testing.assert_allclose(agent.predict(obs)[0], ours, atol=2e-6)
    assert np.abs(agent.predict(obs)[0] - zero.predict(obs)[0]).max() > 0.01
    rollout.close()


class _Quadratic:
    """An episode set whose return is −‖θ − θ*‖² plus a per-seed offset every policy shares (CRN)."""

    def __init__(self, target):
        self.target = target

    def returns(self, thetas, seeds):
        offset = np.array([np.random.default_rng(s).normal(0.0, 3.0) for s in seeds])
        return -np.sum((thetas - self.target) ** 2, axis=(1, 2))[:, None] + offset[None, :]


def test_train_ars_logs_checkpoints_and_resumes(tmp_path):
    """train_ars converges on the quadratic, writes a log row and θ per iteration, and a rerun resumes."""
    import csv

    from towfish_agents.training.ars import ARSConfig, train_ars

    target = np.random.default_rng(5).standard_normal((2, 3))
    rollouts = [(_Quadratic(target), 4)]
    cfg = ARSConfig(n_directions=6, top_b=3, step_size=0.05, noise=0.05, iterations=150)
    half = ARSConfig(**{**cfg.__dict__, "iterations": 60})
    train_ars(rollouts, np.zeros((2, 3)), half, 0, tmp_path)  # "killed" after 60 iterations
    assert len(list((tmp_path / "checkpoints").glob("theta_*.npy"))) == 60
    theta = train_ars(rollouts, np.zeros((2, 3)), cfg, 0, tmp_path)  # resumes at iteration 60
    rows = list(csv.DictReader(open(tmp_path / "ars_log.csv")))
    assert [int(r["iteration"]) for r in rows] == list(range(150))
    np.testing.assert_array_equal(np.load(tmp_path / "theta.npy"), theta)
    assert np.linalg.norm(theta - target) < 0.1 * np.linalg.norm(target)
    assert float(rows[-1]["return_theta"]) > float(rows[-1]["return_lqr"])  # θ beats θ = 0 on the same seeds


V0_KWARGS = {
    "speed": 3.0,
    "actuators": "both",
    "initial_pitch_deg": 15.0,
    "fin_max_deg": 25.0,
    "fin_rate_deg_s": 60.0,
    "force_max": 200.0,
    "kick_rate": 0.5,
    "kick_std_deg_s": 10.0,
}


def _episode_return(policy, seed, kwargs=V0_KWARGS):
    """Undiscounted return of ``policy`` (SB3 predict on raw obs) on gym.make("TowFish-v0") reset with ``seed``."""
    import gymnasium as gym

    import towfish_env  # noqa: F401

    return episode_return(gym.make("TowFish-v0", **kwargs), policy, seed)


@pytest.mark.slow  # the LQR design and the numba warm-up
def test_linear_policy_from_scratch_replays_its_training_return(tmp_path):
    """A plain linear policy on TowFish-v0 (no controller in it): the saved run's replay through load_trained
    on a single env returns exactly what the batched training rollout returned for θ on that seed, and the
    rollout's reference row is the default LQR's return on the same episode."""
    from towfish_agents.common.residual import base_controller
    from towfish_agents.common.trained import load_trained
    from towfish_agents.training.ars import LinearPolicyRollout, random_action_stats, read_template, write_template

    seeds = [300_000 + i for i in range(4)]
    mean, var = random_action_stats("TowFish-v0", V0_KWARGS, seeds)
    again = random_action_stats("TowFish-v0", V0_KWARGS, seeds)
    np.testing.assert_array_equal(mean, again[0])  # reproducible
    assert np.all(var[:8] > 0)  # every channel the actuators move varies (the speed, fixed here, does not)
    template = write_template(tmp_path / "template", "TowFish-v0", V0_KWARGS, mean, var)
    model, mean_t, std_t, clip = read_template(template)
    np.testing.assert_array_equal(mean_t, mean)
    rollout = LinearPolicyRollout(V0_KWARGS, mean_t, std_t, clip)
    assert rollout.base is None
    theta = (0.2 * np.random.default_rng(4).standard_normal((2, 10))).astype(np.float32).astype(np.float64)
    theta[:, 8] = 0.0  # the speed channel is constant
    seed = 100_003
    r = rollout.returns(np.stack([theta, np.zeros_like(theta)]), [seed - 1, seed], reference=True)
    assert r.shape == (3, 2)
    zero = r[1, 1]

    save_run(model, theta, template, tmp_path / "theta", {"iteration": 0})
    agent = load_trained(tmp_path / "theta")
    assert agent.base is None and agent.env_id == "TowFish-v0"
    assert _episode_return(agent, seed) == r[0, 1]
    lqr = base_controller(V0_KWARGS, "lqr", None)
    assert lqr.name == "lqr:both:lowgain"  # the default LQR, as `towfish evaluate --policy lqr` builds it
    assert _episode_return(lqr, seed) == r[2, 1]
    save_run(model, np.zeros_like(theta), template, tmp_path / "zero", {})
    assert _episode_return(load_trained(tmp_path / "zero"), seed) == zero
    assert len({r[0, 1], zero, r[2, 1]}) == 3  # three different policies
    rollout.close()


class _Cost:
    """Returns −J with J = (1 + ‖θ − θ*‖²) · c_seed, c_seed a per-seed factor in [1, 1000] every policy shares."""

    def __init__(self, target):
        self.target = target

    def returns(self, thetas, seeds):
        factor = np.array([10.0 ** np.random.default_rng(s).uniform(0.0, 3.0) for s in seeds])
        return -(1.0 + np.sum((thetas - self.target) ** 2, axis=(1, 2)))[:, None] * factor[None, :]


def test_train_ars_log_cost_objective(tmp_path):
    """objective "log_cost" climbs −mean log J (each episode's relative change alike) and converges where a
    few episodes' J are 1000× the others; the log still reports the mean return; a bad name is refused."""
    import csv

    from towfish_agents.training.ars import ARSConfig, train_ars

    target = np.random.default_rng(6).standard_normal((2, 3))
    cfg = ARSConfig(n_directions=6, top_b=3, step_size=0.05, noise=0.05, iterations=150, objective="log_cost")
    theta = train_ars([(_Cost(target), 4)], np.zeros((2, 3)), cfg, 0, tmp_path)
    assert np.linalg.norm(theta - target) < 0.1 * np.linalg.norm(target)
    row = list(csv.DictReader(open(tmp_path / "ars_log.csv")))[-1]
    factor = [10.0 ** np.random.default_rng(149 * 4 + j).uniform(0.0, 3.0) for j in range(4)]
    j_lqr = np.mean(factor) * (1.0 + np.sum(target**2))  # θ = 0 on the last batch's seeds: the raw mean
    np.testing.assert_allclose(-float(row["return_lqr"]), j_lqr, rtol=1e-6)
    with pytest.raises(ValueError, match="objective"):
        train_ars([(_Cost(target), 4)], np.zeros((2, 3)), ARSConfig(objective="mean"), 0, tmp_path / "bad")


@pytest.mark.slow  # the LQR design and the numba warm-up
def test_absorbing_failure_charges_the_steps_a_failure_skipped():
    """With absorbing_failure a failed episode's return is the env's return plus (steps not run) × the reward of
    its last step before the failure, both taken from a single env; an episode that does not fail is unchanged."""
    import gymnasium as gym

    import towfish_env  # noqa: F401
    from towfish_agents.training.ars import LinearPolicyRollout

    mean, std = np.zeros(9), np.ones(9)
    theta = np.zeros((2, 10))
    theta[0, -1] = -1.0  # full nose-up fin, all the time: the pitch fails within seconds
    seeds = [100_000]
    plain = LinearPolicyRollout(V0_KWARGS, mean, std, 10.0)
    absorbing = LinearPolicyRollout(V0_KWARGS, mean, std, 10.0, absorbing_failure=True)
    r_plain = plain.returns(np.stack([theta, np.zeros_like(theta)]), seeds)
    r_abs = absorbing.returns(np.stack([theta, np.zeros_like(theta)]), seeds)

    env = gym.make("TowFish-v0", **V0_KWARGS)
    env.reset(seed=seeds[0])
    rewards, terminated, truncated = [], False, False
    while not (terminated or truncated):
        _, reward, terminated, truncated, _ = env.step(np.array([-1.0, 0.0], dtype=np.float32))
        rewards.append(reward)
    env.close()
    assert terminated and len(rewards) < 300
    assert r_plain[0, 0] == sum(rewards)
    np.testing.assert_allclose(r_abs[0, 0], sum(rewards) + (600 - len(rewards)) * rewards[-2], rtol=1e-12)
    assert r_abs[0, 0] < r_plain[0, 0] - 1000.0
    assert r_abs[1, 0] == r_plain[1, 0]  # zero action survives this episode: nothing added
    plain.close()
    absorbing.close()


def test_train_ars_trainable_mask_freezes_entries(tmp_path):
    """Entries outside ``trainable`` keep their θ0 values; the others converge to the optimum; a wrong shape is
    refused."""
    from towfish_agents.training.ars import ARSConfig, train_ars

    target = np.random.default_rng(7).standard_normal((2, 3))
    mask = np.array([[True, True, False], [True, False, True]])
    theta0 = np.full((2, 3), 0.5)
    cfg = ARSConfig(n_directions=6, top_b=3, step_size=0.05, noise=0.05, iterations=150)
    theta = train_ars([(_Quadratic(target), 4)], theta0, cfg, 0, tmp_path, trainable=mask)
    np.testing.assert_array_equal(theta[~mask], theta0[~mask])
    np.testing.assert_allclose(theta[mask], target[mask], atol=0.1 * np.abs(target).max())
    with pytest.raises(ValueError, match="trainable"):
        train_ars([(_Quadratic(target), 4)], theta0, cfg, 0, tmp_path / "bad", trainable=np.ones((3, 2), bool))


@pytest.mark.parametrize(
    ("name", "speed", "folder"), [("ars_linear_search", 3.0, "3ms"), ("ars_linear_sampling", 0.5, "0.5ms")]
)
def test_shipped_linear_agent_replays_its_suite_episodes(name, speed, folder):
    """The shipped from-scratch agent is a plain linear policy (no controller in it, zero at trim) and replays
    the J that docs/results/pure_ars/<folder>/episodes.csv recorded for suite_v1's first goal episodes."""
    import csv
    from pathlib import Path

    import gymnasium as gym

    import towfish_env  # noqa: F401
    from towfish_agents.common.trained import load_trained, pretrained_dir
    from towfish_agents.evaluation.scenarios import load_suite

    agent = load_trained(pretrained_dir() / name)
    assert agent.base is None and agent.env_id == "TowFish-v0"
    assert agent.model.policy.mlp_extractor.policy_net.__len__() == 0  # linear: action_net on obs_n
    trim = np.zeros(9, dtype=np.float32)
    trim[8] = (speed - 1.75) / 1.25
    np.testing.assert_array_equal(agent.predict(trim)[0], np.zeros(2, dtype=np.float32))
    results = Path(__file__).resolve().parents[1] / "docs" / "results" / "pure_ars" / folder / "episodes.csv"
    recorded = {
        (r["scenario"], int(r["seed"])): float(r["J"])
        for r in csv.DictReader(results.open())
        if r["policy"] == f"pretrained:{name}"
    }
    for template in load_suite("suite_v1").templates:
        if template["id"] not in ("kicks", "pitch15_kicks"):
            continue
        seed = template["seed_start"]
        env = gym.make("TowFish-v0", speed=speed, actuators="both", **template["env_kwargs"])
        total = episode_return(env, agent, seed, template["reset_options"])
        np.testing.assert_allclose(-total, recorded[(template["id"], seed)], rtol=1e-5)
