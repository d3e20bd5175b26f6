"""Learned agents on TowFish3D-v0: the config's env section, the residual on lqr3d, a smoke training, the
loader, and `towfish evaluate` on the 3-D suite (suite3d_v1) with its paired ratios."""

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
from towfish_agents.common.residual import base_controller, residual_action
from towfish_agents.common.trained import load_trained
from towfish_agents.common.vec_env import TowFish3DSB3VecEnv
from towfish_agents.evaluation.runner import evaluate
from towfish_agents.evaluation.scenarios import load_suite
from towfish_env.models.towfish3d import LQR3DPolicy

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SMOKE = CONFIGS / "ppo_residual_3d_smoke.yaml"


def _smoke() -> dict:
    return yaml.safe_load(SMOKE.read_text())


# ---------------------------------------------------------------------------------------------
# Config
def test_3d_configs_parse_and_name_their_env():
    names = ("ppo_residual_3d_sampling", "ppo_residual_3d_sampling_strong", "ppo_residual_3d_search", "ppo_3d_search")
    second_round = ("zero", "g995", "linear", "linear_g999", "linear_sde")
    names += (*(f"ppo_residual_3d_sampling_{n}" for n in second_round), "sac_residual_3d_sampling_linear")
    for name in names:
        cfg = load_config(CONFIGS / f"{name}.yaml")
        env_id, kwargs = cfg.training_env()
        assert env_id == "TowFish3D-v0" and kwargs["actuators"] == "all" and cfg.env_kwargs() == {}
        assert cfg.nominal_env() == (env_id, kwargs)
        assert (cfg.residual is not None) == ("residual" in name)
    cfg = load_config(SMOKE)
    assert (cfg.residual.controller, cfg.residual.variant) == ("lqr3d", None)
    # the resolved config round-trips (a run folder's config.yaml, read again on --resume)
    assert parse_config(yaml.safe_load(yaml.safe_dump(cfg.to_yaml_dict()))) == cfg


@pytest.mark.parametrize(
    ("change", "needles"),
    [
        ({"env": {"speed": 0.5}}, ["env:", "TowFish3D-v0 takes its arguments in env_kwargs"]),
        ({"residual": {"controller": "lqr"}}, ["residual.controller 'lqr' does not drive TowFish3D-v0", "'lqr3d'"]),
        ({"residual": {"controller": "lqr3d", "variant": "lowgain"}}, ["residual.variant", "'coupled'"]),
        ({"env_kwargs": {"speed": 0.5, "actuators": "both"}}, ["env_kwargs", "actuators"]),
        ({"env_kwargs": {"speed": 9.0}}, ["env_kwargs", "speed"]),
        ({"eval_env_id": "TowFish-v0"}, ["eval_env_id 'TowFish-v0'", "same model"]),
    ],
)
def test_bad_3d_config_is_one_clear_error(tmp_path, change, needles):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({**_smoke(), **change}))
    with pytest.raises(ConfigError) as err:
        load_config(path)
    for needle in needles:
        assert needle in str(err.value)
    assert str(path) in str(err.value)


def test_lqr3d_residual_on_the_longitudinal_env_is_refused(tmp_path):
    path = tmp_path / "bad.yaml"
    data = {"algo": "ppo", "n_timesteps": 1000, "n_steps": 64, "residual": {"controller": "lqr3d"}}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"residual\.controller 'lqr3d' does not drive TowFish-v0"):
        load_config(path)


def test_base_controller_lqr3d_is_the_evaluated_lqr():
    """The residual's base is the controller `towfish evaluate` runs as lqr3d:all[:coupled] (same actions)."""
    env = gym.make("TowFish3D-v0", speed=3.0, actuators="all")
    obs = np.stack([env.reset(seed=s)[0] for s in range(5)])
    env.close()
    for variant, coupled in ((None, False), ("coupled", True)):
        base = base_controller({"speed": 3.0, "actuators": "all"}, "lqr3d", variant, "TowFish3D-v0")
        assert isinstance(base, LQR3DPolicy) and base.coupled == coupled
        np.testing.assert_array_equal(base.predict(obs)[0], LQR3DPolicy("all", coupled=coupled).predict(obs)[0])
    lateral = base_controller({"actuators": "lateral"}, "lqr3d", None, "TowFish3D-v0")
    assert lateral.actuators == "lateral" and lateral.predict(obs)[0].shape == (5, 2)
    with pytest.raises(ValueError, match="coupled is for actuators='all'"):
        base_controller({"actuators": "lateral"}, "lqr3d", "coupled", "TowFish3D-v0")
    with pytest.raises(ValueError, match="drives TowFish3D-v0 only"):
        base_controller({}, "lqr3d", None, "TowFish-v0")
    with pytest.raises(ValueError, match="designed on TowFish-v0's model"):
        base_controller({}, "lqr", None, "TowFish3D-v0")


# ---------------------------------------------------------------------------------------------
# A few hundred steps of training, then the loader and the evaluation
@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "ppo_residual_3d_smoke"
    assert main(["train", str(SMOKE), "--output", str(out), "--no-progress"]) == 0
    return out


def test_smoke_run_trains_and_replays_its_evaluation(run):
    """The EvalCallback ran lqr3d + residual in the wrapped 3-D eval env; load_trained replays that episode."""
    cfg = load_config(run / "config.yaml")
    evaluations = np.load(run / "evaluations.npz")
    assert int(evaluations["timesteps"][-1]) == cfg.n_timesteps
    policy = load_trained(run, which="best")
    assert policy.name == "ppo+lqr3d:ppo_residual_3d_smoke" and policy.actuators == "all"
    assert isinstance(policy.base, LQR3DPolicy) and policy.residual_scale == pytest.approx(0.3)
    assert policy.env_id == "TowFish3D-v0" and policy.env_kwargs["speed"] == 0.5

    def replay(controller) -> float:
        return episode_return(policy.make_env(), controller, cfg.eval_seed)

    logged = float(evaluations["results"][-1][0])
    assert replay(policy) == pytest.approx(logged, rel=1e-5)
    assert replay(LQR3DPolicy("all")) != pytest.approx(logged, rel=1e-6)  # the residual acted
    obs = np.stack([policy.make_env().reset(seed=s)[0] for s in range(3)])
    expected = residual_action(LQR3DPolicy("all").predict(obs)[0], policy.network_action(obs), 0.3)
    np.testing.assert_array_equal(policy.predict(obs)[0], expected)


def test_evaluate_runs_the_3d_suite_with_paired_ratios(run):
    ev = evaluate(
        ["lqr3d:all", "lqr3d:all:coupled", str(run)],
        speeds=[0.5],
        suite="suite3d_v1",
        episodes=3,
        scenarios=["kicks3d"],
        progress=False,
    )
    labels = {e.label for e in ev.entries}
    assert labels == {"lqr3d:all", "lqr3d:all:coupled", "ppo+lqr3d:ppo_residual_3d_smoke@best"}
    pairs = {(r["lqr"], r["scenario"]) for r in ev.comparison}
    assert pairs == {(ref, sid) for ref in ("lqr3d:all", "lqr3d:all:coupled") for sid in ("kicks3d", "goal (pooled)")}
    # The LQR's J is that of a plain loop over the scenario's seeds and reset options (independent of the runner).
    sc = load_suite("suite3d_v1").scenarios(0.5, episodes=3, only=["kicks3d"])[0]
    lqr = LQR3DPolicy("all")
    for ep in ev.episodes[(0.5, "kicks3d", "lqr3d:all")]:
        env = gym.make("TowFish3D-v0", speed=0.5, actuators="all", **sc.env_kwargs)
        obs, _ = env.reset(seed=ep["seed"], options=sc.reset_options)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(lqr.predict(obs)[0])
            total -= reward
            done = terminated or truncated
        env.close()
        assert ep["J"] == pytest.approx(total, rel=1e-12)
        assert ep["rms_roll_deg"] > 0 and ep["rms_yaw_deg"] > 0  # the lateral metrics are recorded
    batch = ev.batches[(0.5, "kicks3d", "lqr3d:all")]
    assert batch.dt == pytest.approx(0.1) and np.isfinite(batch.traces["yaw_deg"]).all()
    assert set(batch.flags) == {"fin_saturated", "rail_stop", "rudder_saturated", "lateral_rail_stop"}


def test_learned_3d_agent_gets_lqr3d_as_its_default_reference(run):
    ev = evaluate([str(run)], speeds=[0.5], suite="suite3d_v1", episodes=1, scenarios=["kicks3d"], progress=False)
    assert [e.spec for e in ev.entries][1:] == ["lqr3d:all"]


def test_cli_writes_the_3d_tables(run, tmp_path):
    out = tmp_path / "ev"
    args = ["evaluate", "--suite", "suite3d_v1", "--policy", str(run), "--speed", "0.5", "--episodes", "2"]
    assert main([*args, "--scenario", "kicks3d", "--no-plots", "--quiet", "--out", str(out)]) == 0
    table = (out / "table_0.5ms.md").read_text()
    assert "RMS φ (°)" in table and "RMS ψ (°)" in table and "`lqr3d:all`" in table
    assert "the TowFish3D goal" in (out / "comparison.md").read_text()


# ---------------------------------------------------------------------------------------------
# The 3-D suite file
def test_suite3d_loads_with_its_env_and_seeds():
    suite = load_suite("suite3d_v1")
    assert suite.env_id == "TowFish3D-v0" and {0.5, 3.0} <= set(suite.speeds)
    assert suite.goal_scenarios == ("kicks3d", "kicks3d_strong")
    for sc in suite.scenarios(3.0):
        assert sc.random and min(sc.seeds) >= 30_000
        env = sc.make_env("all")
        assert env.spec.id == "TowFish3D-v0" and env.unwrapped.speed == 3.0
        env.close()


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"env_kwargs": {"initial_pitch_deg": 15.0}}, "env_kwargs ['initial_pitch_deg'] not allowed"),
        ({"env_kwargs": {"kick_rate": -1.0}}, "kick_rate"),
        ({"reset_options": {"initial_pitch_deg": 15.0}}, "reset_options ['initial_pitch_deg'] not allowed"),
        ({"reset_options": {"initial_yaw_deg": 120.0}}, "initial_yaw_deg"),
        ({"actuators": ["both"]}, "actuators must be a subset of"),
        ({"settling": True}, "settling"),
        ({"seed_start": 5}, "reserved for training"),
    ],
)
def test_bad_3d_suite_is_one_clear_error(tmp_path, change, needle):
    raw = yaml.safe_load(Path(load_suite("suite3d_v1").source).read_text())
    raw["scenarios"] = [{**raw["scenarios"][0], **change}]
    raw["goal_scenarios"] = []
    path = tmp_path / "bad3d.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ValueError, match="kicks3d") as err:
        load_suite(path)
    assert needle in str(err.value)


# ---------------------------------------------------------------------------------------------
# The shipped 3-D agent
def test_shipped_3d_residual_loads_and_beats_the_lqr_on_a_strong_kick_episode():
    """pretrained:ppo_residual_3d_search is LQR + network on TowFish3D-v0 at 3 m/s; on the first kicks3d_strong
    episode its J is below lqr3d:all's (docs/towfish3d.md: 98 % of the 50 episodes)."""
    ev = evaluate(
        ["pretrained:ppo_residual_3d_search", "lqr3d:all"],
        speeds=[3.0],
        suite="suite3d_v1",
        episodes=1,
        scenarios=["kicks3d_strong"],
        progress=False,
    )
    learned, lqr = ev.entries
    assert learned.kind == "learned" and learned.actuators == "all" and isinstance(learned.policy.base, LQR3DPolicy)
    assert learned.policy.env_id == "TowFish3D-v0" and learned.policy.env_kwargs["speed"] == 3.0
    j_learned = ev.episodes[(3.0, "kicks3d_strong", learned.label)][0]["J"]
    j_lqr = ev.episodes[(3.0, "kicks3d_strong", lqr.label)][0]["J"]
    assert 0.0 < j_learned < j_lqr


def test_agents_of_the_other_env_family_are_refused_in_one_line():
    with pytest.raises(ValueError, match=r"trained on TowFish3D-v0; suite_v1 runs TowFish-v0: use a TowFish3D suite"):
        evaluate(["pretrained:ppo_residual_3d_search"], speeds=[3.0], episodes=1, progress=False)
    with pytest.raises(ValueError, match=r"trained on TowFish-v0; suite3d_v1 runs TowFish3D-v0: use a TowFish suite"):
        evaluate(["pretrained:ppo_residual_search"], speeds=[3.0], suite="suite3d_v1", episodes=1, progress=False)


def test_batched_3d_sb3_vec_env_steps_as_the_dummy_vec_env():
    """TowFish3DSB3VecEnv (what `towfish train` uses for TowFish3D-v0 with n_envs > 1) gives DummyVecEnv's
    observations, float32 rewards, dones, terminal observations and Monitor episodes, through two autoresets."""
    kwargs = {"speed": 3.0, "actuators": "all", "kick_rate": 0.5, "kick_std_deg_s": 20.0}
    dummy = make_vec_env("TowFish3D-v0", n_envs=3, seed=7, env_kwargs=kwargs, vec_env_cls=DummyVecEnv)
    batched = TowFish3DSB3VecEnv(3, monitor=True, **kwargs)
    batched.seed(7)
    np.testing.assert_array_equal(dummy.reset(), batched.reset())
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(1300):
        action = rng.uniform(-1, 1, (3, 4)).astype(np.float32)
        (oa, ra, da, ia), (ob, rb, db, ib) = dummy.step(action), batched.step(action)
        np.testing.assert_array_equal(oa, ob)
        assert ra.dtype == rb.dtype == np.float32
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(da, db)
        for a, b in zip(ia, ib, strict=True):
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            assert ("terminal_observation" in a) == ("terminal_observation" in b)
            if "terminal_observation" in a:
                ends += 1
                np.testing.assert_array_equal(a["terminal_observation"], b["terminal_observation"])
                assert (a["episode"]["r"], a["episode"]["l"]) == (b["episode"]["r"], b["episode"]["l"])
    assert ends == 6  # every env truncated at 600 and 1200 steps
    dummy.close()
    batched.close()


# ---------------------------------------------------------------------------------------------
# residual.zero_init: the untrained agent is its base controller exactly
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_zero_action_layer_makes_the_deterministic_residual_zero(algo):
    from stable_baselines3 import PPO, SAC

    from towfish_agents.common.residual import zero_action_layer

    venv = make_vec_env("TowFish3D-v0", n_envs=1, seed=0, env_kwargs={"speed": 0.5, "actuators": "all"})
    model = {"ppo": PPO, "sac": SAC}[algo]("MlpPolicy", venv, seed=0, policy_kwargs={"net_arch": [16, 16]})
    obs = np.random.default_rng(0).normal(size=(5, venv.observation_space.shape[0])).astype(np.float32)
    assert np.abs(model.predict(obs, deterministic=True)[0]).max() > 0  # SB3's own init is not zero
    zero_action_layer(model)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], 0.0)
    venv.close()


def test_zero_action_layer_refuses_a_model_without_one():
    from towfish_agents.common.residual import zero_action_layer

    class Policy:
        pass

    class Model:
        policy = Policy()

    with pytest.raises(TypeError, match="zero_init: Model has no linear action layer"):
        zero_action_layer(Model())


def test_zero_init_training_starts_at_the_lqr(tmp_path):
    """With residual.zero_init the model `towfish train` builds acts as lqr3d exactly until its first update."""
    from stable_baselines3.common.callbacks import BaseCallback

    from towfish_agents.training.train import train

    seen = []

    class FirstRollout(BaseCallback):
        def _on_step(self) -> bool:
            if self.model.num_timesteps <= self.model.n_steps * self.model.n_envs:  # before the first update
                obs = self.locals["obs_tensor"].cpu().numpy()
                seen.append(self.model.policy.predict(obs, deterministic=True)[0])
            return True

    data = {**_smoke(), "residual": {"controller": "lqr3d", "scale": 0.3, "zero_init": True}, "n_timesteps": 128}
    cfg = parse_config(data)
    assert cfg.residual.zero_init
    train(cfg, tmp_path / "run", progress_bar=False, extra_callbacks=[FirstRollout()])
    actions = np.concatenate(seen)
    assert len(actions) >= 64
    np.testing.assert_array_equal(actions, 0.0)  # SB3's own init is not (the test above)
