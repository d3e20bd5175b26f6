"""The clairvoyant optimum J*: replayable in TowFish-v0, below every policy, bracketed by its relaxation."""

from __future__ import annotations

import numpy as np
import pytest

from towfish_env.control import optimum
from towfish_env.control.lqr import LQRPolicy

NO_KICKS = {"kick_rate": 0.0}
UNLIMITED = {"kick_rate": 0.0, "fin_max_deg": 90.0, "fin_rate_deg_s": None, "rail_max": None, "force_max": 1e5}


@pytest.fixture(scope="module")
def pitch15_fast():
    ep = optimum.Episode(speed=3.0, env_kwargs=NO_KICKS, reset_options={"initial_pitch_deg": 15.0}, max_steps=80)
    return ep, optimum.solve_episode(ep)


def test_replayed_optimal_actions_reproduce_j_star(pitch15_fast):
    ep, res = pitch15_fast
    replay = optimum.rollout(ep, actions=res.actions)
    assert not replay.terminated and replay.rail_hits == 0
    assert replay.cost == pytest.approx(res.j_nlp, rel=5e-3)
    assert replay.cost == pytest.approx(res.j_star, rel=1e-12)


@pytest.mark.parametrize("variant", ["lowgain", "clipped"])
def test_j_star_below_lqr_and_above_relaxation(pitch15_fast, variant):
    ep, res = pitch15_fast
    lqr = optimum.rollout(ep, LQRPolicy("both", variant))
    assert res.j_star <= lqr.cost
    assert res.j_relax is not None and res.j_relax <= res.j_star
    assert res.gap < 0.02  # the relaxation's extra freedom (smooth fin paths inside a step) is worth < 2 %


def test_kick_sequence_is_the_envs_and_replay_matches():
    """Kicks are drawn from a copy of the env's generator: replaying J*'s actions must hit the same kicks."""
    ep = optimum.Episode(
        speed=1.0, env_kwargs={"kick_rate": 2.0, "kick_std_deg_s": 10.0}, reset_options={"initial_pitch_deg": 0.0},
        seed=20_123, max_steps=60,
    )  # fmt: skip
    data = optimum.episode_data(ep)
    assert np.count_nonzero(data.jumps) >= 3
    res = optimum.solve_episode(ep, warm=("lowgain",))
    assert res.j_star == pytest.approx(res.j_nlp, rel=5e-3)
    assert res.j_star <= optimum.rollout(ep, LQRPolicy("both", "lowgain")).cost


def test_unlimited_j_star_close_to_unconstrained_lqr():
    """Without limits the sampled-data LQR is optimal for the linearization: J* may beat it only by a few %."""
    ep = optimum.Episode(speed=1.0, env_kwargs=UNLIMITED, reset_options={"initial_pitch_deg": 15.0}, max_steps=150)
    res = optimum.solve_episode(ep, warm=("clipped",))
    from towfish_env.physics.parameters import ActuatorLimits

    limits = ActuatorLimits(fin_max_deg=90.0, fin_rate_deg_s=None, rail_max=None, force_max=1e5)
    lqr = optimum.rollout(ep, LQRPolicy("both", "clipped", limits=limits)).cost
    assert res.j_star <= lqr
    assert res.j_star >= 0.95 * lqr


def test_infeasible_initial_state_names_episode_and_constraint():
    ep = optimum.Episode(
        speed=1.0, env_kwargs=NO_KICKS, reset_options={"state": [0, 0, 0, 0, 0, 0.25, 0]}, max_steps=20, label="on-stop"
    )
    with pytest.raises(optimum.InfeasibleEpisodeError, match=r"on-stop.*'rail'"):
        optimum.solve_episode(ep)


def test_j_star_replays_on_towfish_v1():
    """TowFish-v1's servo is integrated in closed form (and its kicks are angular impulses): the NLP
    must model that period, or replaying its optimum misses its objective (2.777 vs 2.641 on the
    100-step version of this episode when the transcription used v0's per-sub-step servo)."""
    ep = optimum.Episode(
        speed=3.0, env_kwargs={"kick_rate": 1.0}, reset_options={"initial_pitch_deg": 5.0}, seed=50000,
        max_steps=40, env_id="TowFish-v1",
    )  # fmt: skip
    assert np.count_nonzero(optimum.episode_data(ep).jumps) >= 1
    res = optimum.solve_episode(ep, warm=("lowgain",))  # raises if the replay misses the NLP by > REPLAY_RTOL
    assert res.j_star == pytest.approx(res.j_nlp, rel=optimum.REPLAY_RTOL)
    assert res.j_relax is not None and res.j_relax <= res.j_star
