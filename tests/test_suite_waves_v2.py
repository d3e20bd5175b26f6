"""suite_v6_waves_v2: suite_v4_waves's scenarios and seeds on TowFishWaves-v2 (docs/waves.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from towfish_agents.evaluation.scenarios import load_suite


def test_v2_suite_is_the_v4_scenarios_on_the_dynamic_tow() -> None:
    v4, v6 = load_suite("suite_v4_waves"), load_suite("suite_v6_waves_v2")
    assert v6.env_id == "TowFishWaves-v2" and v4.env_id == "TowFishWaves-v1"
    assert v6.speeds == v4.speeds and v6.goal_scenarios == v4.goal_scenarios == ("ss5", "ss5_kicks")
    for speed in v6.speeds:
        for a, b in zip(v4.scenarios(speed), v6.scenarios(speed), strict=True):
            assert (a.id, a.seeds, a.env_kwargs, a.reset_options) == (b.id, b.seeds, b.env_kwargs, b.reset_options)
            assert b.random and b.params == a.params and b.limits == a.limits  # v1's fish, v1's nominal model


@pytest.mark.parametrize("speed", [0.5, 3.0])
def test_v2_suite_builds_the_v2_env_and_meets_v1_s_sea(speed: float) -> None:
    from towfish_env.envs.towfish_waves_v2 import TowFishWavesV2Env

    (scenario,) = load_suite("suite_v6_waves_v2").scenarios(speed, episodes=1, only=["ss5_kicks"])
    (same_v1,) = load_suite("suite_v4_waves").scenarios(speed, episodes=1, only=["ss5_kicks"])
    env, env_v1 = scenario.make_env("both"), same_v1.make_env("both")
    assert isinstance(env.unwrapped, TowFishWavesV2Env)
    _, info = env.reset(seed=scenario.seeds[0], options=scenario.reset_options)
    env_v1.reset(seed=same_v1.seeds[0], options=same_v1.reset_options)
    assert info["tension_N"] > 0.0 and env.unwrapped.sea.code == 5
    # Both resets draw the sea last, by waves.realize(sea, np_random): the same sea spec, the same draws.
    assert env.unwrapped.sea == env_v1.unwrapped.sea
    assert env.unwrapped.np_random.bit_generator.state == env_v1.unwrapped.np_random.bit_generator.state
    env.close()
    env_v1.close()


def test_v2_suite_takes_the_tow_arguments_and_refuses_v1_s_cable(tmp_path) -> None:
    text = Path(load_suite("suite_v6_waves_v2").source).read_text()
    rigged = tmp_path / "rigged.yaml"
    rigged.write_text(text.replace("{sea_state: 5, kick_rate: 0.0,", "{sea_state: 5, rig: lazy, kick_rate: 0.0,"))
    assert load_suite(rigged).scenarios(3.0, only=["ss5"])[0].env_kwargs["rig"] == "lazy"
    cabled = tmp_path / "cabled.yaml"
    cabled.write_text(text.replace("{sea_state: 5, kick_rate: 0.0,", "{sea_state: 5, cable: constant, kick_rate: 0.0,"))
    with pytest.raises(ValueError, match=r"scenario 'ss5': env_kwargs \['cable'\] not allowed"):
        load_suite(cabled)


def test_v2_training_config_names_its_env_and_needs_v1_physics(tmp_path) -> None:
    from towfish_agents.common.config import load_config

    path = Path(__file__).resolve().parents[1] / "configs" / "ppo_residual_waves_v2.yaml"
    cfg = load_config(path)
    assert cfg.env_id == "TowFishWaves-v2" and cfg.waves_kwargs() == {"sea_state": 5} and cfg.waves == 5
    assert cfg.residual is not None and cfg.residual.variant == "clipped"
    v0_fish = tmp_path / "v0_fish.yaml"
    v0_fish.write_text(path.read_text().replace("  tail_pitch_damping: true\n", ""))
    with pytest.raises(ValueError, match=r"waves needs TowFish-v1's physics in the env section \(TowFishWaves-v2\)"):
        load_config(v0_fish)


@pytest.mark.slow  # builds and steps TowFishWaves-v2 through the agent
def test_shipped_v2_agent_runs_in_the_env_it_was_trained_on() -> None:
    from towfish_agents.common.trained import load_trained, pretrained_dir

    policy = load_trained(pretrained_dir() / "ppo_residual_waves_v2")
    assert policy.env_id == "TowFishWaves-v2"
    (scenario,) = load_suite("suite_v6_waves_v2").scenarios(3.0, episodes=1, only=["ss5_kicks"])
    env = scenario.make_env("both")
    try:
        assert policy.env_warning(env) is None  # trained in a sea, runs in a sea
        obs, _ = env.reset(seed=scenario.seeds[0], options=scenario.reset_options)
        for _ in range(5):
            action, _ = policy.predict(obs)
            obs, _, terminated, _, _ = env.step(action)
            assert not terminated
    finally:
        env.close()


def test_v2_scenario_digest_follows_the_resolved_default_rig(monkeypatch: pytest.MonkeyPatch) -> None:
    """Episodes run on another default rig must not pass for these: the rig the env resolves is part of
    the scenario's settings, while the suite file does not change."""

    from towfish_env.sea.tow import rig as rig_module

    sc = next(s for s in load_suite("suite_v6_waves_v2").scenarios(3.0) if s.id == "ss5_kicks")
    before = sc.digest
    assert "rig" in sc.settings["resolved_defaults"]
    floated = rig_module.RIGS["floated"]
    monkeypatch.setitem(rig_module.RIGS, "floated", lambda: floated().with_segments(secondary=20))
    assert sc.digest != before
    monkeypatch.setitem(rig_module.RIGS, "floated", floated)
    assert sc.digest == before


def test_committed_v2_results_are_reusable_on_the_current_default_rig(tmp_path: Path) -> None:
    """The committed manifests' digests are the current suite's, so `--reuse-episodes` accepts them."""
    import json

    suite = load_suite("suite_v6_waves_v2")
    current = {(sp, s.id): s.digest for sp in suite.speeds for s in suite.scenarios(sp)}
    for folder in ("waves_v2", "waves_v2_mpc"):
        path = Path(__file__).parents[1] / "docs" / "results" / folder / "evaluate_manifest.json"
        manifest = json.loads(path.read_text())
        for entry in manifest["scenarios"]:
            assert entry["digest"] == current[(entry["speed"], entry["id"])], (folder, entry["id"])
