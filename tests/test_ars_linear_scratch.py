"""studies/ars_linear_scratch.py: its episode sets on TowFish-v0 and TowFish3D-v0, and a 3-D run from zero that
replays through load_trained."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import episode_return

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "studies"))

import ars_linear_scratch as study  # noqa: E402


def test_towfish_v0_sets_are_the_config_episodes_and_from_rest():
    kwargs = {"speed": 3.0, "actuators": "both", "initial_pitch_deg": 15.0}
    assert study.episode_sets("TowFish-v0", kwargs) == [(kwargs, {}), (kwargs, {"initial_pitch_deg": 0.0})]


def test_towfish3d_sets_have_the_goal_scenarios_kicks_and_a_random_attitude_start():
    """Two of the 3-D sets are suite3d_v1's goal scenarios' episodes (checked against the suite file), the first
    draws its heading and roll at random."""
    from towfish_agents.evaluation.scenarios import load_suite

    base = {"speed": 3.0, "actuators": "all", "initial_yaw_deg": 0.0, "initial_roll_deg": 0.0, "kick_rate": 0.1}
    sets = dict(zip(study.SETS_3D, study.episode_sets("TowFish3D-v0", base), strict=True))
    suite = {t["id"]: t for t in load_suite("suite3d_v1").templates}
    for name in ("kicks3d", "kicks3d_strong"):
        kwargs, options = sets[name]
        assert options == suite[name]["reset_options"]
        assert {k: kwargs[k] for k in suite[name]["env_kwargs"]} == suite[name]["env_kwargs"]
        assert kwargs["speed"] == 3.0 and kwargs["actuators"] == "all"
    kwargs, options = sets["attitude"]
    assert options == {} and kwargs["initial_yaw_deg"] == 10.0 and kwargs["initial_roll_deg"] == 5.0
    assert next(iter(study.SETS_3D)) == "attitude"  # the statistics' episodes


def test_a_config_of_the_other_env_is_refused(tmp_path):
    with pytest.raises(ValueError, match="env_id"):
        study.main(["--env", "TowFish3D-v0", "--speed", "3", "--config", "configs/ppo_search_tuned.yaml", "--out", "x"])


@pytest.mark.slow  # 32 random-action episodes, one ARS iteration and the LQR design on TowFish3D-v0
def test_towfish3d_run_from_zero_is_a_plain_linear_policy_that_replays(tmp_path, monkeypatch):
    """One ARS iteration on TowFish3D-v0: θ has no bias and no speed weight, the saved run is a plain linear policy
    (zero at trim, no LQR under it) and replays on a single env the return the batched rollout gives θ."""
    import gymnasium as gym

    import towfish_env  # noqa: F401
    from towfish_agents.common.config import read_yaml
    from towfish_agents.common.trained import load_trained
    from towfish_agents.training.ars import LinearPolicyRollout, read_template

    monkeypatch.chdir(ROOT)
    out = tmp_path / "run"
    args = ["--env", "TowFish3D-v0", "--speed", "3", "--out", str(out), "--iterations", "1", "--episodes", "1"]
    assert study.main([*args, "--directions", "2", "--top", "1"]) == 0
    theta = np.load(out / "theta.npy")
    assert theta.shape == (4, 19) and np.any(theta != 0)
    np.testing.assert_array_equal(theta[:, -1], 0.0)
    np.testing.assert_array_equal(theta[:, study.SPEED_OBS_3D], 0.0)
    agent = load_trained(out)
    assert agent.base is None and agent.env_id == "TowFish3D-v0"
    trim = np.zeros(18, dtype=np.float32)
    trim[study.SPEED_OBS_3D] = (3.0 - 1.75) / 1.25
    np.testing.assert_array_equal(agent.predict(trim)[0], np.zeros(4, dtype=np.float32))

    config = read_yaml(ROOT / study.CONFIGS_3D[3.0])
    kwargs, options = study.episode_sets("TowFish3D-v0", config["env_kwargs"])[1]  # kicks3d_strong-like
    _, mean, std, clip = read_template(out / "template")
    rollout = LinearPolicyRollout(kwargs, mean, std, clip, env_id="TowFish3D-v0", reset_options=options)
    theta32 = theta.astype(np.float32).astype(np.float64)
    seed = 200_001
    expected = rollout.returns(theta32[None], [seed])[0, 0]
    rollout.close()
    total = episode_return(gym.make("TowFish3D-v0", **kwargs), agent, seed, options)
    np.testing.assert_allclose(total, expected, rtol=1e-6)
