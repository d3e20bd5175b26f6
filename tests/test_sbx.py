"""The SBX (JAX) backend of ``towfish train``: config checks, a tiny training that saves, resumes and replays.

Needs the extra ``sbx`` (``pip install -e ".[sbx]"``; CI installs it): SBX's SAC, TQC and CrossQ are
checked against their own constructor signatures (fast), and a few hundred steps of ``sbx_sac`` go
through the CLI, ``load_trained``, ``ship_pretrained`` and ``--resume`` (slow: JAX's compilation).
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import sbx  # noqa: F401  (the dev extra; imported here so JAX's import time is not charged to one test)
import yaml

import towfish_env  # noqa: F401
from towfish_agents.commands.cli import main
from towfish_agents.common import config as config_module
from towfish_agents.common.config import ConfigError, load_config, parse_config
from towfish_agents.common.trained import load_trained, ship_pretrained
from towfish_agents.training.train import train

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
TINY = {"n_timesteps": 300, "learning_starts": 200, "eval_freq": 250, "save_freq": 280}
"""sbx_sac_smoke.yaml cut to 300 steps: 200 random, 100 with a gradient step each; one evaluation, one checkpoint."""


def _smoke(**changes) -> dict:
    data = yaml.safe_load((CONFIGS / "sbx_sac_smoke.yaml").read_text())
    return {**data, **TINY, **changes}


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("sbx")
    path = root / "config.yaml"
    path.write_text(yaml.safe_dump(_smoke()))
    assert main(["train", str(path), "--output", str(root / "run"), "--no-progress"]) == 0
    return root / "run"


# ---------------------------------------------------------------------------------------------
# Configs
@pytest.mark.parametrize(
    ("name", "algo", "cls"),
    [
        ("sbx_sac_search", "sbx_sac", "SBXSACConfig"),
        ("sbx_sac_search_n4_g4", "sbx_sac", "SBXSACConfig"),
        ("sbx_tqc_search", "sbx_tqc", "SBXTQCConfig"),
        ("sbx_crossq_search", "sbx_crossq", "SBXCrossQConfig"),
    ],
)
def test_sbx_configs_read_sbx_signatures(name, algo, cls):
    cfg = load_config(CONFIGS / f"{name}.yaml")
    assert (cfg.algo, type(cfg).__name__) == (algo, cls)
    assert {"qf_learning_rate", "policy_delay"} <= set(cfg.ALGO_KEYS)  # SBX's own arguments
    assert ("tau" in cfg.ALGO_KEYS) == (algo != "sbx_crossq")  # CrossQ has no target network


def test_sbx_and_sb3_sac_share_the_replay_ratio_of_their_config():
    torch_cfg, jax_cfg = (
        load_config(CONFIGS / "sac_search_n4_g4.yaml"),
        load_config(CONFIGS / "sbx_sac_search_n4_g4.yaml"),
    )
    a, b = torch_cfg.algo_kwargs(), jax_cfg.algo_kwargs()
    shared = set(a) & set(b)
    assert {"learning_rate", "batch_size", "gamma", "train_freq", "gradient_steps", "policy_kwargs"} <= shared
    assert {k: a[k] for k in shared} == {k: b[k] for k in shared}
    assert jax_cfg.gradient_steps == jax_cfg.n_envs * jax_cfg.train_freq  # one gradient step per env step


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"algo": "sbx_ppo"}, "algo: must be one of"),
        ({"algo": "sac", "policy_delay": 2}, "policy_delay: unknown key"),  # an SBX option on SB3's SAC
        ({"policy_kwargs": {"ortho_init": False}}, "policy_kwargs ['ortho_init'] are not arguments of sbx_sac"),
        ({"policy_kwargs": {"net_arch": {"pi": [8], "vf": [8]}}}, "needs exactly the keys pi and qf"),
        ({"pretrain": {"expert": "lqr"}}, "pretrain fits a torch network"),
        ({"residual": {"zero_init": True}}, "residual.zero_init zeroes a torch layer"),
        ({"policy_delay": 0}, "policy_delay: Input should be greater than or equal to 1"),
        ({"gradient_steps": 0}, "gradient_steps must be >= 1"),
    ],
)
def test_bad_sbx_configs_get_one_line_errors(changes, message):
    with pytest.raises(ConfigError) as info:
        parse_config(_smoke(**changes), "x.yaml")
    assert message in str(info.value)


def test_a_missing_extra_is_named(monkeypatch, tmp_path, capsys):
    run = tmp_path / "run"  # an SBX run folder as load_trained reads it (the model itself is never opened)
    run.mkdir()
    (run / "config.yaml").write_text(yaml.safe_dump({**_smoke(), "normalize": False}))
    (run / "final_model.zip").write_bytes(b"")
    # the SBX classes are built anew (restored after the test); SB3's stay the same classes for other tests
    for algo in ("sbx_sac", "sbx_tqc", "sbx_crossq"):
        monkeypatch.delitem(config_module._CONFIG_CLASSES, algo, raising=False)
    monkeypatch.setitem(sys.modules, "sbx", None)  # `import sbx` now raises ImportError
    with pytest.raises(ConfigError, match=r"x.yaml: algo 'sbx_sac' needs the optional dependency sbx-rl: pip install"):
        parse_config(_smoke(), "x.yaml")
    with pytest.raises(ImportError, match=r"towfish\[sbx\]"):
        load_trained(run)
    parse_config({**_smoke(), "algo": "sac"}, "x.yaml")  # SB3's algorithms need no sbx
    out = str(tmp_path / "eval")
    assert main(["evaluate", "--policy", str(run), "--speed", "3", "--episodes", "1", "--out", out]) == 2
    assert main(["train", str(run / "config.yaml"), "--output", str(tmp_path / "new")]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 2 and all("pip install 'towfish[sbx]'" in line for line in errors)


def test_zoo_export_refuses_an_sbx_config():
    from towfish_agents.training.zoo_export import zoo_hyperparams

    with pytest.raises(ConfigError, match="sbx_sac is an SBX"):
        zoo_hyperparams(load_config(CONFIGS / "sbx_sac_search.yaml"))


# ---------------------------------------------------------------------------------------------
# Training, saving, replaying: JAX compiles each network op on first use, about 20 s per fresh
# process at load 4 on 2 cores, hence slow.
@pytest.mark.slow
def test_sbx_run_saves_and_replays_through_load_trained(run, tmp_path):
    assert {"best_model.zip", "final_model.zip", "vecnormalize.pkl", "evaluations.npz"} <= {
        p.name for p in run.iterdir()
    }
    assert (run / "checkpoints" / "model_replay_buffer_300_steps.pkl").is_file()
    probe = (0.3 * np.random.default_rng(0).standard_normal((32, 9))).astype(np.float32)
    for which in ("best", "final"):
        policy = load_trained(run, which)
        assert policy.algo == "sbx_sac" and policy._actor64 is not None  # the float64 copy of the flax actor
        ours = policy.predict(probe)[0]
        theirs = policy.model.predict(policy.normalize_obs(probe), deterministic=True)[0]  # SBX's float32 jax
        np.testing.assert_allclose(ours, theirs, atol=1e-5)
        assert np.ptp(ours, axis=0).min() > 1e-3  # the probe observations get different actions
    from towfish_agents.evaluation.specs import resolve_policy  # what `towfish evaluate --policy RUN@final` loads

    np.testing.assert_array_equal(
        resolve_policy(f"{run}@final").predict(probe)[0], load_trained(run, "final").predict(probe)[0]
    )
    shipped = load_trained(ship_pretrained(run, "sbx_tiny", root=tmp_path), "best")
    np.testing.assert_array_equal(shipped.predict(probe)[0], load_trained(run, "best").predict(probe)[0])
    env = gym.make("TowFish-v0", **shipped.env_kwargs)
    obs, _ = env.reset(seed=3)
    for _ in range(5):
        obs, *_ = env.step(shipped.predict(obs)[0])
    assert np.all(np.isfinite(obs))


@pytest.mark.slow
def test_same_seed_same_sbx_run(run, tmp_path):
    cfg = parse_config(_smoke(), "tiny")
    again = load_trained(train(cfg, tmp_path / "again", progress_bar=False).run_dir, "final")
    probe = (0.3 * np.random.default_rng(1).standard_normal((16, 9))).astype(np.float32)
    np.testing.assert_array_equal(again.predict(probe)[0], load_trained(run, "final").predict(probe)[0])
    np.testing.assert_array_equal(
        np.load(tmp_path / "again" / "evaluations.npz")["results"], np.load(run / "evaluations.npz")["results"]
    )
    other = load_trained(train(cfg.model_copy(update={"seed": 1}), tmp_path / "other", progress_bar=False).run_dir)
    assert not np.array_equal(other.predict(probe)[0], again.predict(probe)[0])


@pytest.mark.slow
def test_same_seed_same_sbx_run_in_another_process(run, tmp_path):
    import subprocess

    (tmp_path / "config.yaml").write_text(yaml.safe_dump(_smoke()))
    command = [sys.executable, "-m", "towfish_agents.training.train", str(tmp_path / "config.yaml")]
    subprocess.run([*command, "--output", str(tmp_path / "other"), "--no-progress"], check=True, capture_output=True)
    probe = (0.3 * np.random.default_rng(4).standard_normal((64, 9))).astype(np.float32)
    ours, theirs = load_trained(run, "final"), load_trained(tmp_path / "other", "final")
    np.testing.assert_array_equal(theirs.predict(probe)[0], ours.predict(probe)[0])
    np.testing.assert_array_equal(
        np.load(tmp_path / "other" / "evaluations.npz")["results"], np.load(run / "evaluations.npz")["results"]
    )


@pytest.mark.slow
def test_extending_an_sbx_run_reloads_its_replay_buffer(run, tmp_path):
    import shutil

    shutil.copytree(run, tmp_path / "run")
    cfg = load_config(tmp_path / "run" / "config.yaml", n_timesteps=360)
    result = train(cfg, tmp_path / "run", resume=True, progress_bar=False)
    assert result.start_timesteps == 300 and result.model.num_timesteps == 360
    assert result.model.replay_buffer.size() == 360  # the 300 saved transitions came back


@pytest.mark.slow  # builds (compiles) a TQC and a CrossQ model
@pytest.mark.parametrize(("algo", "float64"), [("sbx_tqc", True), ("sbx_crossq", False)])
def test_float64_actor_of_tqc_and_crossq(algo, float64):
    from towfish_agents.common.trained import _float64_actor
    from towfish_agents.training.train import algo_class, sb3_kwargs

    cfg = parse_config(_smoke(algo=algo), "x.yaml")
    model = algo_class(algo)("MlpPolicy", gym.make("TowFish-v0", speed=3.0), seed=0, **sb3_kwargs(cfg))
    act = _float64_actor(model)  # TQC: the torch copy of its actor; CrossQ (batch renormalization): None
    assert (act is not None) == float64
    if act is not None:
        import torch

        probe = np.random.default_rng(0).standard_normal((16, 9))
        theirs = model.predict(probe.astype(np.float32), deterministic=True)[0]
        with torch.inference_mode():
            ours = act(torch.from_numpy(probe)).numpy()
        np.testing.assert_allclose(ours, theirs, atol=1e-5)
