"""Training-config validation: every shipped config loads; bad configs fail before training, clearly."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from towfish_agents.common.config import (
    ALGOS,
    NOT_HYPERPARAMETERS,
    ConfigError,
    PPOConfig,
    SACConfig,
    algo_config_class,
    load_config,
    parse_config,
)
from towfish_agents.training.train import sb3_kwargs

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
PRETRAINED = sorted((ROOT / "agents" / "pretrained").glob("*/config.yaml"))
REQUIRED = {"ppo_search", "ppo_sampling", "sac_search", "sac_sampling", "ppo_smoke", "sac_smoke"}


def _write(tmp_path: Path, data: dict, name: str = "bad.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def _base(**extra) -> dict:
    return {"algo": "ppo", "n_timesteps": 1000, "n_steps": 64, **extra}


def test_required_configs_exist():
    assert REQUIRED <= {p.stem for p in CONFIGS}


@pytest.mark.parametrize("path", CONFIGS + PRETRAINED, ids=lambda p: p.stem if p.stem != "config" else p.parent.name)
def test_shipped_configs_load_and_round_trip(path: Path):
    cfg = load_config(path)
    assert cfg.algo in ALGOS
    again = parse_config(yaml.safe_load(yaml.safe_dump(cfg.to_yaml_dict())), "resolved")
    assert again == cfg  # RUN/config.yaml reproduces the run
    assert sb3_kwargs(cfg)  # every value turns into an SB3 argument


def test_multispeed_config_draws_speed_over_the_whole_range():
    multi = [load_config(p) for p in CONFIGS if "multi" in p.stem]
    assert multi, "a multi-speed config is required"
    assert all(c.env_kwargs()["speed"] == (0.5, 3.0) for c in multi)


def test_fixed_speed_configs_match_their_names():
    for path in CONFIGS:
        speed = load_config(path).training_env()[1].get("speed")  # TowFish3D-v0 configs: in env_kwargs
        if "sampling" in path.stem:
            assert speed == 0.5
        if "search" in path.stem:
            assert speed == 3.0


def test_zoo_forms_are_accepted(tmp_path: Path):
    cfg = load_config(
        _write(
            tmp_path,
            _base(
                n_timesteps="1e5",  # YAML 1.1 reads 1e5 as a string
                normalize="{'norm_obs': True, 'norm_reward': False}",
                policy_kwargs="dict(log_std_init=-2, ortho_init=False, activation_fn=nn.ReLU, "
                "net_arch=dict(pi=[64], vf=[64]))",
                learning_rate="lin_3e-4",
                clip_range="lin_0.2",
            ),
        )
    )
    assert isinstance(cfg, PPOConfig)
    assert cfg.n_timesteps == 100_000
    assert cfg.normalize.norm_obs and not cfg.normalize.norm_reward
    assert cfg.policy_kwargs.activation_fn == "relu" and cfg.policy_kwargs.net_arch == {"pi": [64], "vf": [64]}
    kwargs = sb3_kwargs(cfg)
    assert kwargs["learning_rate"](1.0) == pytest.approx(3e-4) and kwargs["learning_rate"](0.5) == pytest.approx(1.5e-4)
    assert kwargs["clip_range"](0.25) == pytest.approx(0.05)
    import torch.nn as nn

    assert kwargs["policy_kwargs"]["activation_fn"] is nn.ReLU


def test_normalize_true_and_false():
    assert parse_config(_base(normalize=True)).normalize.norm_reward is True
    assert parse_config(_base(normalize=False)).normalize is None
    assert parse_config(_base(normalize=False)).to_yaml_dict()["normalize"] is False


def test_overrides_replace_keys(tmp_path: Path):
    cfg = load_config(_write(tmp_path, _base(seed=1)), seed=7, n_timesteps=None)
    assert cfg.seed == 7 and cfg.n_timesteps == 1000


def test_sac_keys(tmp_path: Path):
    cfg = load_config(_write(tmp_path, {"algo": "sac", "n_timesteps": 10, "ent_coef": "auto_0.1"}))
    assert isinstance(cfg, SACConfig) and sb3_kwargs(cfg)["ent_coef"] == "auto_0.1"


@pytest.mark.parametrize(
    ("data", "needles"),
    [
        (_base(n_step=5), ["n_step", "unknown key", "did you mean 'n_steps'", "allowed keys"]),
        (_base(gamma=1.5), ["gamma", "less than or equal to 1", "1.5"]),
        (_base(n_envs="four"), ["n_envs", "valid integer", "four"]),
        (_base(n_timesteps=0), ["n_timesteps", "greater than or equal to 1"]),
        (_base(learning_rate="exp_1e-3"), ["learning_rate", "lin_<value>"]),
        (_base(learning_rate=-1.0), ["learning_rate", "positive"]),
        (_base(batch_size=1000), ["batch_size", "n_steps * n_envs = 64"]),
        (_base(policy="CnnPolicy"), ["policy", "MlpPolicy"]),
        (_base(normalize={"norm_ob": True}), ["normalize.norm_ob", "did you mean 'norm_obs'"]),
        (_base(policy_kwargs={"net_arch": [64, 0]}), ["policy_kwargs.net_arch", ">= 1"]),
        (_base(policy_kwargs={"activation_fn": "sigmoid"}), ["policy_kwargs.activation_fn", "'tanh'", "sigmoid"]),
        (_base(policy_kwargs="dict(net_arch=[64"), ["policy_kwargs", "could not parse"]),
        ({"n_timesteps": 10}, ["algo", "'ppo', 'sac'"]),
        ({"algo": "a2c", "n_timesteps": 10}, ["algo", "'a2c'"]),
        (_base(n_timesteps=None), ["n_timesteps"]),
        ({"algo": "sac", "n_timesteps": 10, "n_epochs": 4}, ["n_epochs", "unknown key"]),
        ({"algo": "sac", "n_timesteps": 10, "ent_coef": "automatic"}, ["ent_coef", "'auto'"]),
        ({"algo": "sac", "n_timesteps": 10, "gradient_steps": 0}, ["gradient_steps", "-1"]),
        (_base(env={"speed": 5.0}), ["env.speed", "less than or equal to 3"]),
        (_base(env={"speed": [2.0, 1.0]}), ["env.speed", "lo <= hi"]),
        (_base(env={"actuators": "rudder"}), ["env.actuators", "'fins'", "'mass'", "'both'"]),
        (_base(env={"kick_rte": 1.0}), ["env", "kick_rte", "did you mean 'kick_rate'"]),
        (_base(env={"kick_rate": "often"}), ["env", "kick_rate", "float", "often"]),
        (_base(env={"include_cable": 1.0}), ["env", "include_cable", "bool"]),
        (_base(env={"fin_max_deg": -3.0}), ["env", "fin_max_deg", "outside the allowed range"]),
        (_base(env={"limits": {"fin_maxdeg": 3.0}}), ["env", "fin_maxdeg", "allowed"]),
        (_base(env={"q_diag": [1.0, 2.0]}), ["env.q_diag", "7"]),
        (_base(env={"initial_pitch_deg": 70.0}), ["env", "initial_pitch_deg", "60"]),
    ],
)
def test_bad_config_names_file_key_and_allowed(tmp_path: Path, data: dict, needles: list[str]):
    data = {k: v for k, v in data.items() if v is not None}
    path = _write(tmp_path, data)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = str(info.value)
    assert str(path) in message
    for needle in needles:
        assert needle in message, f"{needle!r} missing from:\n{message}"


def test_not_a_mapping_and_bad_yaml(tmp_path: Path):
    lst = tmp_path / "list.yaml"
    lst.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_config(lst)
    broken = tmp_path / "broken.yaml"
    broken.write_text("algo: [ppo\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(broken)
    with pytest.raises(ConfigError, match="no such config file"):
        load_config(tmp_path / "missing.yaml")


def test_cli_rejects_bad_config_before_training(tmp_path: Path, capsys):
    from towfish_agents.commands.cli import main

    out = tmp_path / "run"
    code = main(["train", str(_write(tmp_path, _base(gama=0.9))), "--output", str(out), "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err
    assert "gama" in err and "did you mean 'gamma'" in err
    assert not out.exists()


def test_pretrained_agents_have_configs():
    assert len(PRETRAINED) >= 5


def test_a_duplicate_key_names_the_key_and_the_file(tmp_path: Path):
    path = tmp_path / "dup.yaml"
    path.write_text("algo: ppo\nn_timesteps: 1000\nn_steps: 64\ngamma: 0.9\nenv:\n  speed: 1.0\ngamma: 0.95\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(path) in str(info.value) and "duplicate key 'gamma'" in str(info.value)
    assert "line 7" in str(info.value) and "line 4" in str(info.value)
    nested = tmp_path / "nested.yaml"
    nested.write_text("algo: ppo\nn_timesteps: 1000\nn_steps: 64\nenv:\n  speed: 1.0\n  speed: 2.0\n")
    with pytest.raises(ConfigError, match="duplicate key 'speed'"):
        load_config(nested)
    # YAML merge keys may repeat a key on purpose; the explicit one wins as in PyYAML.
    from towfish_agents.common.config import read_yaml

    merged = tmp_path / "merged.yaml"
    merged.write_text("a: &b {x: 1, y: 2}\nc:\n  <<: *b\n  x: 3\n")
    assert read_yaml(merged)["c"] == {"x": 3, "y": 2}


@pytest.mark.parametrize(("algo", "config_cls"), [("ppo", PPOConfig), ("sac", SACConfig)])
def test_algorithm_keys_and_defaults_are_sb3s_own(algo, config_cls):
    """Every YAML-valued keyword of the SB3 constructor is a key, with SB3's default."""
    import inspect

    import stable_baselines3

    sb3_cls = getattr(stable_baselines3, algo.upper())
    params = inspect.signature(sb3_cls.__init__).parameters
    objects = {"rollout_buffer_class", "replay_buffer_class", "action_noise"}  # not YAML values
    expected = {k for k in params if k not in NOT_HYPERPARAMETERS and k not in objects}
    assert set(config_cls.ALGO_KEYS) == expected
    for key in expected:
        assert config_cls.model_fields[key].default == params[key].default, key
    cfg = parse_config({"algo": algo, "n_timesteps": 10})
    kwargs = cfg.algo_kwargs()
    assert set(kwargs) == expected
    assert kwargs == {k: params[k].default for k in expected}


def test_a_new_sb3_argument_is_accepted_without_touching_the_config_code():
    class FutureSAC:
        def __init__(
            self,
            policy,
            env,
            learning_rate=3e-4,
            gamma=0.99,
            new_knob: float = 1.5,
            flag: bool = False,
            noise: object | None = None,
            tensorboard_log: str | None = None,
        ):
            pass

    cls = algo_config_class("sac", FutureSAC)
    assert set(cls.ALGO_KEYS) == {"learning_rate", "gamma", "new_knob", "flag"}
    cfg = cls.model_validate({"algo": "sac", "n_timesteps": 10, "new_knob": "2.5"})
    assert cfg.new_knob == 2.5 and cfg.flag is False and cfg.algo_kwargs()["new_knob"] == 2.5
    with pytest.raises(ValueError, match="new_knob"):
        cls.model_validate({"algo": "sac", "n_timesteps": 10, "new_knob": "large"})
    with pytest.raises(ValueError, match="noise"):
        cls.model_validate({"algo": "sac", "n_timesteps": 10, "noise": 1})


def test_run_folders_are_read_with_the_duplicate_key_check(tmp_path: Path):
    """load_trained and is_run_folder read config.yaml like load_config: a repeated key is not "last wins"."""
    from towfish_agents.common.run_folder import is_run_folder
    from towfish_agents.common.trained import load_trained

    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text("algo: sac\nn_timesteps: 1000\nalgo: ppo\n")
    with pytest.raises(ConfigError, match="duplicate key 'algo'"):
        load_trained(run)
    assert not is_run_folder(run)
    (run / "config.yaml").write_text("algo: ppo\nn_timesteps: 1000\n")
    assert is_run_folder(run)
    with pytest.raises(FileNotFoundError, match=r"final_model\.zip"):
        load_trained(run)  # past the config: fails only for the missing model
