"""TowFish3D-v0: gymnasium's checker, seeding, bad input, disturbances, no NaN out."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import towfish_env  # noqa: F401  (registers TowFish3D-v0)
from towfish_env.envs.towfish3d_v0 import TowFish3DEnv


@pytest.mark.parametrize("actuators", ["rudder", "lateral_mass", "lateral", "all"])
def test_passes_gymnasiums_checker(actuators: str) -> None:
    env = gym.make("TowFish3D-v0", actuators=actuators, speed=1.0)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.action_space.shape == ({"rudder": 1, "lateral_mass": 1, "lateral": 2, "all": 4}[actuators],)
    env.close()
    env.close()


def run(env: gym.Env, seed: int, n: int = 30) -> np.ndarray:
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for k in range(n):
        obs, *_ = env.step(np.full(env.action_space.shape, 0.5 * np.sin(k)))
        out.append(obs)
    return np.array(out)


def test_same_seed_same_trajectory_other_seed_differs() -> None:
    env = TowFish3DEnv(speed=1.0, kick_rate=2.0)
    a, b, c = run(env, 3), run(env, 3), run(env, 4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_kicks_move_roll_and_yaw() -> None:
    calm, kicked = TowFish3DEnv(speed=1.0, kick_rate=0.0), TowFish3DEnv(speed=1.0, kick_rate=5.0, kick_std_deg_s=20.0)
    opts = {"initial_yaw_deg": 0.0, "initial_roll_deg": 0.0}
    calm.reset(seed=0, options=opts)
    kicked.reset(seed=0, options=opts)
    for _ in range(10):
        _, _, _, _, info_c = calm.step(np.zeros(4))
        _, _, _, _, info_k = kicked.step(np.zeros(4))
    assert abs(info_c["roll_deg"]) < 1e-9 and abs(info_c["yaw_deg"]) < 1e-9
    assert abs(info_k["roll_deg"]) > 0.1 and abs(info_k["yaw_deg"]) > 0.1


def test_cross_current_step_pushes_the_fish_off_the_track_after_its_start_time() -> None:
    env = TowFish3DEnv(speed=1.0, kick_rate=0.0, current=0.3, current_time=1.0)
    env.reset(seed=0, options={"initial_yaw_deg": 0.0, "initial_roll_deg": 0.0})
    ys = [env.step(np.zeros(4))[4]["y_m"] for _ in range(40)]
    assert max(abs(y) for y in ys[:9]) < 1e-12
    assert ys[-1] > 0.5  # carried to starboard by the current, held back by the cable


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"speed": 5.0}, "speed"),
        ({"actuators": "fins"}, "actuators"),
        ({"kick_rate": -1.0}, "kick_rate"),
        ({"current": 9.0}, "current"),
        ({"initial_roll_deg": 100.0}, "initial_roll_deg"),
        ({"n_substeps": 0}, "n_substeps"),
    ],
)
def test_bad_arguments_are_one_line_errors_naming_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises((ValueError, TypeError), match=field) as err:
        TowFish3DEnv(**kwargs)
    assert "\n" not in str(err.value)


def test_bad_action_is_refused_and_changes_nothing() -> None:
    env = TowFish3DEnv(speed=1.0, actuators="lateral")
    env.reset(seed=1)
    for bad in ([np.nan, 0.0], [0.0], [0.0, 0.0, 0.0]):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    obs1, *_ = env.step([0.0, 0.0])
    env2 = TowFish3DEnv(speed=1.0, actuators="lateral")
    env2.reset(seed=1)
    assert np.array_equal(obs1, env2.step([0.0, 0.0])[0])
    with pytest.raises(ValueError, match="state"):
        env.reset(options={"state": [np.nan] * 15})


def test_no_nan_leaves_the_env_from_a_wild_state() -> None:
    env = TowFish3DEnv(speed=3.0)
    x0 = np.zeros(15)
    x0[[8, 11, 12]] = [1.5, 30.0, -30.0]
    env.reset(seed=0, options={"state": x0})
    for _ in range(5):
        obs, reward, terminated, _, info = env.step(np.ones(4))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        assert all(np.isfinite(v) for v in info.values() if isinstance(v, float))
        if terminated:
            break
    assert terminated


def test_lateral_lqr_in_the_env_beats_the_passive_fish() -> None:
    """The lateral LQR (rudder + lateral mass) closing the loop through the env's observation: the env's own
    return is higher than the passive fish's from the same seeded 10° roll and 15° yaw start and kicks."""
    from towfish_env.models.towfish3d import TOWFISH3D, lateral_lqr

    env = TowFish3DEnv(speed=0.5, actuators="lateral")
    gain = lateral_lqr(0.5, (2, 3))
    returns = []
    for control in (True, False):
        obs, _ = env.reset(seed=7, options={"initial_yaw_deg": 15.0, "initial_roll_deg": 10.0})
        total = 0.0
        for _ in range(100):
            x = TOWFISH3D.decode_obs(env.params, env.limits, obs).x[0]
            u = -gain @ x if control else np.zeros(4)
            obs, reward, terminated, _, _ = env.step(np.clip(u[[2, 3]] / env._scale, -1, 1))
            total += reward
            assert not terminated
        returns.append(total)
    assert (
        returns[0] > 0.3 * returns[1]
    )  # rewards are negative: the LQR costs < 30 % of the passive fish (measured 17 %)


def test_rgb_array_frame_is_the_side_view_beside_a_top_view_that_follows_heading() -> None:
    env = TowFish3DEnv(speed=1.0, render_mode="rgb_array", kick_rate=0.0)
    frames = []
    for yaw in (0.0, 30.0):
        env.reset(seed=0, options={"initial_yaw_deg": yaw, "initial_roll_deg": 0.0})
        frames.append(env.render())
    env.close()
    assert frames[0].shape == (320, 960, 3) and frames[0].dtype == np.uint8
    assert np.array_equal(frames[0][:, :480], frames[1][:, :480])  # same side view: pitch and depth unchanged
    assert not np.array_equal(frames[0][:, 480:], frames[1][:, 480:])  # the top view turned
    with pytest.raises(ValueError, match="render_mode"):
        TowFish3DEnv(render_mode="human")


def test_ship_turn_moves_the_track_and_the_lateral_lqr_brings_the_fish_onto_it() -> None:
    from towfish_agents.evaluation.specs import resolve_policy

    env = TowFish3DEnv(speed=1.0, actuators="lateral", kick_rate=0.0, ship_turn_deg=10.0, ship_turn_time=1.0)
    obs, _ = env.reset(seed=0, options={"initial_yaw_deg": 0.0, "initial_roll_deg": 0.0})
    policy = resolve_policy("lqr3d:lateral")
    for _ in range(10):
        obs, *_ = env.step(policy.predict(obs)[0])
    before = env._x.copy()
    obs, _, _, _, info = env.step(policy.predict(obs)[0])
    # independent geometry: the fish's signed distance from the line through the depressor at 10° to starboard
    reach = env.params.longitudinal.cable_length + 0.5 * env.params.longitudinal.length
    fish = np.array([-reach, before[7]])  # relative to the depressor, earth (x, y)
    track = np.array([np.cos(np.radians(10.0)), np.sin(np.radians(10.0))])
    offset = track[0] * fish[1] - track[1] * fish[0]  # cross product: + starboard of the new track
    assert 8.8 < offset < 8.9  # 51 m · sin 10°
    assert abs(info["y_m"] - offset) < 0.05 and abs(info["yaw_deg"] - (np.degrees(before[9]) - 10.0)) < 1.0
    for _ in range(600):
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        assert not terminated
    assert abs(info["y_m"]) < 0.2 and abs(info["yaw_deg"]) < 0.5  # back on the new track after 60 s
