"""studies/dagger_finetune.py: a new residual scale keeps the start network's actions, and the big-kick
episodes carry their own kick spread (the MPC labels them, the rest of the env as the suite's)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))

import dagger_finetune as dft

from towfish_agents.common.trained import load_trained, pretrained_dir


def test_rescaled_output_layer_with_the_new_scale_takes_the_same_actions():
    start = pretrained_dir() / "ppo_residual_dagger_mpc_hs"
    model, vec_normalize = dft.load_start(start)
    obs = vec_normalize.normalize_obs((0.02 * np.random.default_rng(0).standard_normal((256, 9))).astype(np.float32))
    before = dft.network_actions(model.policy, obs)
    dft.rescale_output(model.policy, 0.6 / 1.2)
    after = dft.network_actions(model.policy, obs)
    inside = np.all(np.abs(before) < 1.0, axis=1)
    assert inside.mean() > 0.9  # near trim the network is inside its reach
    np.testing.assert_allclose(1.2 * after[inside], 0.6 * before[inside], atol=1e-6)
    assert np.abs(after).max() < 0.5 + 1e-6  # half the output for twice the reach


def test_per_channel_rescale_keeps_the_actions_with_a_per_channel_scale():
    """1.2 on both channels to [0.8, 2.0] (fins, mass force): each output row scaled by its own factor."""
    start = pretrained_dir() / "ppo_residual_dagger_mpc_ft"
    model, vec_normalize = dft.load_start(start)
    obs = vec_normalize.normalize_obs((0.02 * np.random.default_rng(1).standard_normal((256, 9))).astype(np.float32))
    before = dft.network_actions(model.policy, obs)
    new = np.array([0.8, 2.0])
    dft.rescale_output(model.policy, 1.2 / new)
    after = dft.network_actions(model.policy, obs)
    inside = np.all(np.abs(before) < 0.6, axis=1)  # the fin output grows 1.5x: inside ±1 after
    assert inside.mean() > 0.9
    np.testing.assert_allclose(new * after[inside], 1.2 * before[inside], atol=1e-6)
    assert dft.scale_arg("0.8,2") == [0.8, 2.0] and dft.scale_arg("1.2") == 1.2


def test_shipped_finetuned_agent_is_a_scale_1_2_residual_without_the_stage_pretrain_section():
    agent = load_trained(pretrained_dir() / "ppo_residual_dagger_mpc_ft", "final")
    assert agent.residual_scale == pytest.approx(1.2)
    assert "pretrain" not in agent.config


def test_big_kick_episodes_double_the_kick_spread_only():
    from towfish_agents.common.config import load_config
    from towfish_agents.training.imitation import training_scenario

    scenario = training_scenario(load_config(dft.CONFIG))
    jobs = dft.episode_scenarios(scenario, 7, dft.MIX_BIG)
    spreads = {kind: sc.env_kwargs["kick_std_deg_s"] for kind, sc, _, _ in jobs}
    assert spreads["bigkicks_hi"] == 20.0 and spreads["kicks_hi"] == 10.0
    big = next(sc for kind, sc, _, _ in jobs if kind == "bigkicks_hi")
    assert {k: v for k, v in big.env_kwargs.items() if k != "kick_std_deg_s"} == {
        k: v for k, v in scenario.env_kwargs.items() if k != "kick_std_deg_s"
    }
    assert big.reset_options == {"initial_pitch_deg": 0.0}
    assert len({seed for _, _, seed, _ in jobs}) == len(jobs)


def test_speed_dependent_scale_argument_and_anchor_targets_keep_the_start_residual():
    """``--scale 0.5=1.0,0.5;3=1.2,2.0``: knots; the anchor's targets at the new reach give the start residual."""
    from towfish_agents.common.residual import SpeedScale, residual_action

    knots = dft.scale_arg("3=1.2,2.0;0.5=1.0,0.5")
    assert knots == {3.0: [1.2, 2.0], 0.5: [1.0, 0.5]}
    for bad in ("0.5=1.0;0.5=1.2", "fast=1.0;3=1.2", "0.5=0;3=1.2"):
        with pytest.raises(Exception, match=r"knot|distinct|> 0"):
            dft.scale_arg(bad)
    rng = np.random.default_rng(2)
    obs = (0.1 * rng.standard_normal((64, 9))).astype(np.float32)
    obs[:, 8] = rng.uniform(-1.0, 1.0, 64)  # speeds over 0.5 ... 3 m/s
    outputs = rng.uniform(-0.4, 0.4, (64, 2)).astype(np.float32)
    scale = SpeedScale(knots, 2)
    targets = dft.anchor_targets(outputs, obs, 1.2, scale)
    base = np.zeros((64, 2))
    inside = np.all(np.abs(outputs * 1.2 / scale.at_obs(obs)) < 1.0, axis=1)
    assert inside.mean() > 0.8
    np.testing.assert_allclose(
        residual_action(base, targets, scale, obs)[inside], residual_action(base, outputs, 1.2)[inside], atol=1e-6
    )


def test_shipped_speed_reach_agent_has_its_schedule_and_no_stage_pretrain_section():
    from towfish_agents.common.residual import SpeedScale

    agent = load_trained(pretrained_dir() / "ppo_residual_dagger_mpc_speed", "final")
    knots = {0.5: [0.6, 0.5], 1.0: [0.8, 0.5], 2.0: [0.8, 0.8], 3.0: [0.6, 1.4]}
    assert agent.residual_scale == SpeedScale(knots, 2)
    assert agent.config["residual"]["scale"] == knots and "pretrain" not in agent.config
