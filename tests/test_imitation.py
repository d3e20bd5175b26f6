"""pretrain: behaviour cloning + DAgger of an expert into the SB3 policy (LQR expert: cheap labels)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from towfish_agents.common.config import ConfigError, parse_config
from towfish_agents.training.imitation import NetworkPolicy, fit_obs_statistics, pretrain, training_scenario
from towfish_env.control.lqr import LQRPolicy

torch = pytest.importorskip("torch")
torch.set_num_threads(1)  # a 64x64 MLP: threads only fight the other processes for the 2 cores

ENV = {"speed": 3.0, "actuators": "both", "initial_pitch_deg": 15.0, "kick_rate": 0.1, "kick_std_deg_s": 10.0}
BASE = {
    "algo": "ppo",
    "n_timesteps": 64,
    "n_envs": 1,
    "normalize": {"norm_obs": True, "norm_reward": False},
    "n_steps": 64,
    "batch_size": 64,
    "policy_kwargs": {"net_arch": [64, 64], "ortho_init": False},
    "env": ENV,
}


def _episode_cost(policy, seed: int, steps: int) -> float:
    env = gym.make("TowFish-v0", **ENV)
    obs, _ = env.reset(seed=seed)
    cost = 0.0
    for _ in range(steps):
        obs, reward, terminated, _, _ = env.step(policy.predict(obs, deterministic=True)[0])
        cost -= reward
        if terminated:
            break
    env.close()
    return cost


@pytest.fixture(scope="module")
def cloned(tmp_path_factory):
    """A PPO policy pretrained on the LQR (BC on 6 short episodes + 3 DAgger rounds of 3)."""
    from stable_baselines3 import PPO

    from towfish_agents.training.train import make_train_env, normalize_env

    pre = {"expert": "lqr", "demo_episodes": 6, "dagger_iterations": 3, "dagger_episodes": 3, "beta": 0.0}
    pre.update(episode_steps=200, epochs=80, batch_size=64, loss="mse")
    cfg = parse_config({**BASE, "pretrain": pre})
    venv = normalize_env(make_train_env(cfg, seed=0), cfg)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [64, 64], "ortho_init": False})
    run = tmp_path_factory.mktemp("run")
    report = pretrain(model, venv, cfg, run, log=lambda *_: None)
    return model, venv, report, run


@pytest.mark.slow
def test_the_cloned_network_reproduces_the_lqr_cost_on_a_new_episode(cloned):
    model, venv, report, _ = cloned
    net = NetworkPolicy(model, venv)
    lqr = LQRPolicy("both")
    for seed in (9000, 9001, 9002):  # not pretraining seeds (those are 5000..5014)
        j_lqr, j_net = _episode_cost(lqr, seed, 200), _episode_cost(net, seed, 200)
        assert j_net == pytest.approx(j_lqr, rel=0.05), (seed, j_net, j_lqr)
    assert report["demo_labels"] == 6 * 200 and report["demo_excluded"] == 0
    assert [r["labels_total"] for r in report["rounds"]] == [1800, 2400, 3000]  # β = 0: 3 network episodes each


def test_an_untrained_network_is_far_from_the_lqr():
    """The check above can fail: the same network before pretraining is nowhere near the LQR's cost."""
    from stable_baselines3 import PPO

    from towfish_agents.training.train import make_train_env, normalize_env

    cfg = parse_config({**BASE, "pretrain": {"expert": "lqr"}})
    venv = normalize_env(make_train_env(cfg, seed=0), cfg)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [64, 64], "ortho_init": False})
    j_net = _episode_cost(NetworkPolicy(model, venv), 9000, 200)
    assert j_net > 1.5 * _episode_cost(LQRPolicy("both"), 9000, 200)


@pytest.mark.slow
def test_the_imitation_policy_is_saved_as_a_run_the_evaluation_loads(cloned):
    from towfish_agents.common.trained import load_trained

    model, venv, _, run = cloned
    loaded = load_trained(run / "pretrained", which="final")
    obs = np.array([0.01, -0.1, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], dtype=np.float32)
    np.testing.assert_allclose(loaded.predict(obs)[0], NetworkPolicy(model, venv).predict(obs)[0], atol=1e-6)
    assert (run / "pretrained" / "pretrain.json").is_file()
    assert any(p.name.startswith("episode-") for p in (run / "expert_cache").iterdir())


@pytest.mark.parametrize("loss", ["nll", "mse"])
def test_behaviour_cloning_fits_the_expert_actions_on_its_states(loss):
    """Both losses bring the network's deterministic action onto the LQR's on the demonstration states."""
    from stable_baselines3 import PPO

    from towfish_agents.training.experts import run_expert_episode
    from towfish_agents.training.imitation import fit_policy
    from towfish_agents.training.train import make_train_env, normalize_env

    cfg = parse_config({**BASE, "pretrain": {"expert": "lqr"}})
    venv = normalize_env(make_train_env(cfg, seed=0), cfg)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [64, 64], "ortho_init": False})
    sc = training_scenario(cfg)
    eps = [run_expert_episode("lqr:both", sc, s, max_steps=60) for s in (1, 2)]
    obs = np.concatenate([e.observations[:-1] for e in eps])
    act = np.concatenate([e.actions for e in eps])
    fit_obs_statistics(venv, obs)
    net = NetworkPolicy(model, venv)
    before = np.sqrt(np.mean((net.predict(obs)[0] - act) ** 2))
    history = fit_policy(model, venv.normalize_obs(obs), act, loss, 150, 32, 1e-3, 0)
    after = np.sqrt(np.mean((net.predict(obs)[0] - act) ** 2))
    assert history[-1] < history[0]
    assert after < 0.03 < before / 3, (before, after)


def test_obs_statistics_keep_every_demonstration_state_inside_the_clip():
    class _VN:
        clip_obs = 10.0

        class obs_rms:
            mean = var = count = None

    rng = np.random.default_rng(0)
    obs = rng.normal(0, 0.01, (500, 3))
    obs[0] = [1.0, 0.0, 0.0]  # one large state among many small ones (the initial pitch)
    vn = _VN()
    fit_obs_statistics(vn, obs)
    z = (obs - vn.obs_rms.mean) / np.sqrt(vn.obs_rms.var)
    assert np.max(np.abs(z)) <= 5.0 + 1e-9
    np.testing.assert_allclose(vn.obs_rms.var[1:], obs[:, 1:].var(axis=0), rtol=0.5)  # no outlier: about the variance


@pytest.mark.parametrize(
    ("pretrain", "message"),
    [
        ({"expert": "ppo"}, "pretrain.expert"),
        ({"expert": "mpc", "variant": "lowgain"}, "variant is an LQR setting"),
        ({"expert": "lqr", "variant": "nope"}, "pretrain.variant"),
        ({"method": "bc", "dagger_iterations": 2}, "method 'bc' runs no DAgger rounds"),
        ({"seed_start": 9990}, "must be <= 10000"),
        ({"beta": 1.5}, "pretrain.beta"),
        ({"workers": 0}, "pretrain.workers"),
        ({"workers": 2, "scheduler": "tcp://127.0.0.1:8786"}, "exclusive"),
        ({"loss": "l1"}, "pretrain.loss"),
        ({"unknown": 1}, "pretrain.unknown"),
    ],
)
def test_bad_pretrain_sections_are_refused_naming_the_key(pretrain, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_config({**BASE, "pretrain": pretrain})


def test_pretrain_refuses_randomized_training_and_takes_a_residual():
    assert parse_config({**BASE, "pretrain": True, "residual": True}).residual.scale == 0.3
    with pytest.raises(ConfigError, match="randomize"):
        parse_config({**BASE, "pretrain": True, "randomize": True})


def test_residual_targets_make_the_residual_policy_take_the_expert_action():
    """Closed form: clip(a_base + scale · target) is the expert's action wherever it is in reach."""
    from towfish_agents.common.residual import residual_action
    from towfish_agents.training.imitation import residual_targets

    base = LQRPolicy("both", variant="lowgain")
    rng = np.random.default_rng(3)
    obs = np.zeros((50, 9), dtype=np.float32)
    obs[:, :8] = rng.normal(0.0, 0.05, (50, 8))
    obs[:, 8] = rng.uniform(-1.0, 1.0, 50)
    base_act = base.predict(obs)[0]
    expert = np.clip(base_act + rng.normal(0.0, 0.1, base_act.shape), -1, 1).astype(np.float32)
    expert[0] = np.clip(base_act[0] + 0.9, -1, 1)  # beyond a 0.3 residual's reach: clipped target
    target = residual_targets(base, obs, expert, 0.3)
    assert target.min() >= -1 and target.max() <= 1
    reach = np.all(np.abs(expert - base_act) <= 0.3 - 1e-6, axis=1)
    assert reach.sum() > 40 and not reach[0]
    np.testing.assert_allclose(residual_action(base_act, target, 0.3)[reach], expert[reach], atol=1e-6)


def test_residual_pretraining_clones_an_expert_unlike_its_base(tmp_path):
    """Residual BC: LQR('clipped') taught on top of LQR('lowgain'); on the demonstration states within
    the residual's reach the residual policy's actions move from the base's onto the expert's."""
    from stable_baselines3 import PPO

    from towfish_agents.training.experts import run_expert_episode
    from towfish_agents.training.train import make_train_env, normalize_env

    pre = {"expert": "lqr", "variant": "clipped", "demo_episodes": 4, "method": "bc", "episode_steps": 150}
    pre.update(epochs=60, batch_size=64, loss="mse")
    cfg = parse_config({**BASE, "pretrain": pre, "residual": {"variant": "lowgain", "scale": 0.5}})
    venv = normalize_env(make_train_env(cfg, seed=0), cfg)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [64, 64], "ortho_init": False})
    report = pretrain(model, venv, cfg, tmp_path, log=lambda *_: None)
    assert report["residual_scale"] == 0.5 and report["demo_excluded"] == 0
    base, expert = LQRPolicy("both", variant="lowgain"), LQRPolicy("both", variant="clipped")
    net = NetworkPolicy(model, venv, base, 0.5)
    obs = run_expert_episode("lqr:both:clipped", training_scenario(cfg), 5000, max_steps=150).observations[:-1]
    a_base, a_expert = base.predict(obs)[0], expert.predict(obs)[0]
    reach = np.all(np.abs(a_expert - a_base) <= 0.5, axis=1)
    assert reach.sum() >= 40
    gap_base = np.sqrt(np.mean((a_base - a_expert)[reach] ** 2))
    gap_net = np.sqrt(np.mean((net.predict(obs)[0] - a_expert)[reach] ** 2))
    assert gap_net < 0.35 * gap_base, (gap_net, gap_base)


def test_label_set_pairs_consecutive_steps_of_one_trajectory_only():
    from towfish_agents.training.imitation import LabelSet

    data = LabelSet()
    data.add(np.zeros((3, 9)), np.zeros((3, 2)))  # steps 0, 1, 2
    data.add(np.zeros((4, 9)), np.zeros((4, 2)), step=np.array([0, 1, 3, 4]))  # step 2 excluded (expert failed)
    np.testing.assert_array_equal(data.next_row(), [1, 2, -1, 4, -1, 6, -1])


def test_speed_weights_follow_the_speed_in_the_observation():
    from towfish_agents.training.imitation import speed_weights

    obs = np.zeros((3, 9), dtype=np.float32)
    obs[:, 8] = [-1.0, 0.0, 1.0]  # 0.5, 1.75, 3 m/s
    w = speed_weights(obs, 2.0)
    expected = np.array([0.5, 1.75, 3.0]) ** 2
    np.testing.assert_allclose(w, expected / expected.mean(), rtol=1e-6)
    np.testing.assert_allclose(speed_weights(obs, 0.0), 1.0)


def test_saved_labels_join_a_later_pretraining_and_other_experts_are_refused(tmp_path):
    """labels.npz of one pretraining is read back by labels_from (every row, the trajectories kept);
    labels of another expert or env settings are refused with the file named."""
    from stable_baselines3 import PPO

    from towfish_agents.training.imitation import LABELS_FILE, LabelSet
    from towfish_agents.training.train import make_train_env, normalize_env

    pre = {"expert": "lqr", "demo_episodes": 2, "method": "bc", "episode_steps": 40, "epochs": 2, "loss": "mse"}
    cfg = parse_config({**BASE, "pretrain": pre})
    venv = normalize_env(make_train_env(cfg, seed=0), cfg)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [8], "ortho_init": False})
    first = tmp_path / "first"
    pretrain(model, venv, cfg, first, log=lambda *_: None)
    saved = first / "pretrained" / LABELS_FILE
    with np.load(saved) as z:
        assert z["observations"].shape == (80, 9) and z["actions"].shape == (80, 2)
        assert set(z["trajectory"].tolist()) == {0, 1}

    later = parse_config({**BASE, "pretrain": {**pre, "labels_from": [str(saved)], "seed_start": 6000}})
    report = pretrain(model, venv, later, tmp_path / "second", log=lambda *_: None)
    assert report["labels_from"] == {str(saved): 80}
    with np.load(tmp_path / "second" / "pretrained" / LABELS_FILE) as z:
        assert z["observations"].shape[0] == 160 and len(set(z["trajectory"].tolist())) == 4
    same = parse_config({**BASE, "pretrain": {**pre, "labels_from": [str(saved)]}})  # the same demonstrations
    report = pretrain(model, venv, same, tmp_path / "third", log=lambda *_: None)
    assert report["demo_episodes_already_in_labels_from"] == 2
    with np.load(tmp_path / "third" / "pretrained" / LABELS_FILE) as z:
        assert z["observations"].shape[0] == 80  # not counted twice

    data = LabelSet()
    with pytest.raises(ConfigError, match=r"labels_from: .*labels\.npz holds labels of lqr:both"):
        data.load(saved, "mpc:both", cfg.env_kwargs())
    with pytest.raises(ConfigError, match="labels_from"):
        data.load(saved, "lqr:both", {**cfg.env_kwargs(), "kick_rate": 0.5})
    assert data.n_traj == 0  # a refused file adds nothing


def test_the_smoothness_term_reduces_step_to_step_chatter():
    """A short fit (30 epochs) on an LQR episode: with smooth_weight the network's changes along the
    trajectory follow the expert's more closely than without (measured 3.4x closer), and the defaults
    of the new arguments leave the plain fit unchanged, bit for bit."""
    from stable_baselines3 import PPO

    from towfish_agents.training.experts import run_expert_episode
    from towfish_agents.training.imitation import LabelSet, fit_policy
    from towfish_agents.training.train import make_train_env, normalize_env

    cfg = parse_config({**BASE, "pretrain": {"expert": "lqr"}})
    ep = run_expert_episode("lqr:both", training_scenario(cfg), 1, max_steps=150)
    obs, expert = ep.observations[:-1], ep.actions
    data = LabelSet()
    data.add(obs, expert)

    def fitted(**extra):
        venv = normalize_env(make_train_env(cfg, seed=0), cfg)
        fit_obs_statistics(venv, obs)
        model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [64, 64], "ortho_init": False})
        fit_policy(model, venv.normalize_obs(obs), expert, "mse", 30, 32, 1e-3, 0, **extra)
        return NetworkPolicy(model, venv).predict(obs)[0]

    def chatter(a):
        return float(np.sqrt(np.mean((np.diff(a, axis=0) - np.diff(expert, axis=0)) ** 2)))

    plain = fitted()
    np.testing.assert_array_equal(plain, fitted(weights=None, smooth_weight=0.0))
    smooth = fitted(next_row=data.next_row(), smooth_weight=10.0)
    assert chatter(smooth) < 0.5 * chatter(plain), (chatter(smooth), chatter(plain))


@pytest.mark.parametrize(
    ("pretrain", "message"),
    [
        ({"speed_weight": 1.0, "loss": "nll"}, "need loss 'mse'"),
        ({"smooth_weight": -1.0}, "pretrain.smooth_weight"),
        ({"dagger_speed": [3.0, 2.0]}, "lo <= hi"),
        ({"dagger_speed": [0.1, 2.0]}, "pretrain.dagger_speed"),
    ],
)
def test_bad_label_weighting_is_refused_naming_the_key(pretrain, message):
    with pytest.raises(ConfigError, match=message):
        parse_config({**BASE, "pretrain": pretrain})


def test_dagger_starts_alternate_depth_offsets_and_pitches_within_their_bounds():
    import math

    from towfish_agents.training.imitation import dagger_start

    cfg = parse_config({**BASE, "pretrain": {"expert": "lqr", "dagger_initial": {"depth_m": 1.0, "pitch_deg": 20.0}}})
    sc = training_scenario(cfg)
    states = [dagger_start(sc, 5000 + k, k, 1.0, 20.0).reset_options["state"] for k in range(40)]
    depth = np.array([s[0] for s in states[0::2]])
    pitch = np.degrees([s[1] for s in states[1::2]])
    assert all(s[1] == 0.0 for s in states[0::2]) and all(s[0] == 0.0 for s in states[1::2])
    assert np.all(np.abs(depth) <= 1.0) and depth.min() < -0.5 and depth.max() > 0.5
    assert np.all(np.abs(pitch) <= 20.0) and pitch.min() < -10 and pitch.max() > 10
    assert states[3] == dagger_start(sc, 5003, 3, 1.0, 20.0).reset_options["state"]  # from the seed alone
    env = sc.make_env("both")
    obs, _ = env.reset(seed=5001, options=dagger_start(sc, 5001, 1, 1.0, 20.0).reset_options)
    assert math.isclose(obs[1], states[1][1], rel_tol=1e-6) and obs[0] == 0.0
    env.close()
    with pytest.raises(ConfigError, match=r"pretrain\.dagger_initial\.pitch_deg"):
        parse_config({**BASE, "pretrain": {"dagger_initial": {"pitch_deg": 90.0}}})


def test_dagger_seed_start_moves_the_dagger_episodes_and_is_bounded():
    pre = {"expert": "lqr", "dagger_seed_start": 9000, "dagger_iterations": 2, "dagger_episodes": 4}
    assert parse_config({**BASE, "pretrain": pre}).pretrain.dagger_seed_start == 9000
    with pytest.raises(ConfigError, match="dagger_seed_start"):
        parse_config({**BASE, "pretrain": {**pre, "dagger_seed_start": 9999}})


def test_dagger_rounds_run_at_dagger_speed_from_dagger_starts_and_seeds(tmp_path):
    """The DAgger episodes of a pretraining (in its labels.npz after the demonstrations) run at the
    dagger_speed range and start where dagger_start puts seeds dagger_seed_start, ... ."""
    from stable_baselines3 import PPO

    from towfish_agents.training.imitation import LABELS_FILE, dagger_start
    from towfish_agents.training.train import make_train_env, normalize_env

    pre = {"expert": "lqr", "demo_episodes": 1, "dagger_iterations": 1, "dagger_episodes": 2, "beta": 0.0}
    pre.update(episode_steps=20, epochs=1, loss="mse", dagger_speed=[0.5, 0.5], dagger_seed_start=9000)
    pre["dagger_initial"] = {"depth_m": 0.8, "pitch_deg": 12.0}
    cfg = parse_config({**BASE, "pretrain": pre})  # the env runs at 3 m/s
    venv = normalize_env(make_train_env(cfg, seed=0), cfg)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={"net_arch": [8], "ortho_init": False})
    pretrain(model, venv, cfg, tmp_path, log=lambda *_: None)
    with np.load(tmp_path / "pretrained" / LABELS_FILE) as z:
        obs, traj, step = z["observations"], z["trajectory"], z["step"]
    np.testing.assert_allclose(obs[traj == 0, 8], 1.0)  # the demonstration: the env's 3 m/s
    from towfish_env.physics.parameters import TowFishParams

    sc = training_scenario(cfg)
    for k in (0, 1):
        first = obs[(traj == k + 1) & (step == 0)]
        assert first.shape[0] == 1 and np.isclose(first[0, 8], -1.0)  # 0.5 m/s
        depth, pitch = dagger_start(sc, 9000 + k, k, 0.8, 12.0).reset_options["state"][:2]
        assert (depth != 0.0) == (k == 0) and (pitch != 0.0) == (k == 1)
        np.testing.assert_allclose(first[0, :2], [depth / TowFishParams().length, pitch], rtol=1e-5, atol=1e-7)
