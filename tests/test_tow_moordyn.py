"""The tow chain against MoorDyn (v2, an independent lumped-mass code): the same lines, depressor,
float and ends built from a generated input file; calm static shape and sea-state-5 statistics."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import gymnasium as gym
import moordyn  # noqa: F401  (the reference: a missing install fails, never skips)
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))
import tow_v2

from towfish_env.envs.towfish_waves_v2 import TowFishWavesV2Env, implicit_required_substeps
from towfish_env.physics import dynamics
from towfish_env.sea.tow import rig as R

FBAR = {0.5: 1.9510, 3.0: 70.236}


def test_calm_static_shape_coarse_rig_3ms() -> None:
    """Coarse default rig (5 + 10 segments) at 3 m/s: MoorDyn, started with its free points 2 m off,
    settles onto the static march within 1 % of the 200 m of cable (in fact within centimetres)."""
    rg = R.floated_rig(segments=10).with_segments(primary=5)
    fbar = tow_v2.TowFishWavesV2Env(speed=3.0).params.tow_force(3.0)
    s = tow_v2.moordyn_static(rg, 3.0, fbar, settle_s=160.0, dtm=1e-3)
    assert s["max_dev_m"] < 0.01 * 200.0
    assert s["max_dev_m"] < 0.2
    assert s["nose_force_x"] == pytest.approx(fbar, rel=0.03)


@pytest.mark.slow
@pytest.mark.parametrize("speed", [0.5, 3.0])
def test_calm_static_shape_default_rig(speed) -> None:
    """The default rig: within 0.1 % of the cable length after 200 s; nose force F̄ within 1 %."""
    fbar = tow_v2.TowFishWavesV2Env(speed=speed).params.tow_force(speed)
    s = tow_v2.moordyn_static(R.floated_rig(), speed, fbar, settle_s=200.0)
    assert s["max_dev_m"] < 0.001 * 200.0
    assert s["nose_force_x"] == pytest.approx(fbar, rel=0.01)


@pytest.mark.slow
@pytest.mark.parametrize("speed", [0.5, 3.0])
def test_sea_state_5_statistics_agree(speed) -> None:
    """A shortened sea-state-5 run (100 s after the 30 s start), passive fish, the env on its chain and
    with cable="moordyn" from the same static state: tension mean and σ, depressor heave σ, fish
    pitch and depth σ within the goal's 10 %, slack within 5 points (docs/waves.md: 300 s records)."""
    ours, theirs, _ = tow_v2.moordyn_sea(R.floated_rig(), speed, 5, 0, 130.0)
    a, b = tow_v2.stats(ours), tow_v2.stats(theirs)
    assert a["T_mean"] == pytest.approx(b["T_mean"], rel=0.10)
    assert a["T_std"] == pytest.approx(b["T_std"], rel=0.10)
    assert abs(a["slack_pct"] - b["slack_pct"]) <= 5.0
    assert a["dep_z_std"] == pytest.approx(b["dep_z_std"], rel=0.10)
    assert a["theta_std_deg"] == pytest.approx(b["theta_std_deg"], rel=0.10)
    assert a["depth_std"] == pytest.approx(b["depth_std"], rel=0.10)
    assert np.isfinite(list(a.values())).all() and np.isfinite(list(b.values())).all()


# ---- TowFishWaves-v2 with cable="moordyn" ----------------------------------------------------------

KEYS = ("tension_N", "theta_deg", "depth_m", "depressor_z_m", "stern_tension_N")


def _episode(env, seed: int, steps: int) -> np.ndarray:
    """Observations, rewards and KEYS of a deterministic controlled episode (sinusoidal fin and mass)."""
    env.reset(seed=seed)
    out = []
    for k in range(steps):
        a = np.array([0.5 * np.sin(0.3 * k), 0.5 * np.cos(0.2 * k)], dtype=np.float32)
        obs, r, term, trunc, info = env.step(a)
        assert not term and not trunc
        out.append([*obs, r, *(info[key] for key in KEYS)])
    return np.array(out)


def test_moordyn_env_agrees_with_the_chain_on_a_controlled_episode() -> None:
    """Sea state 5 at 3 m/s, the default rig, 8 s of sinusoidal fin and mass commands, the same seed
    (sea, kicks): MoorDyn carrying the lines against the default chain. Both start from the same
    static state and share the discretization, so what differs is the integration (the chain's
    linearly implicit step, 5 sub-steps; MoorDyn's RK4 at 0.5 ms with the nose force held 10 ms):
    over 300 s that moves every statistic by ≤ 0.4 % (docs/waves.md). Pointwise over this episode the
    gaps measured 0.37 % of the mean nose tension, 0.05° of pitch (0.5 % of its σ), 1.1 cm of depth
    (1.3 % of σ), 1.4 mm of depressor heave and 1 % of the mean stern tension (the stiff primary's
    axial modes, damped by the implicit step); the bounds are 2.7-3.4× those. The chain with a 10 %
    stiffer secondary (low-load EA) is 3.3 % of the mean tension away: the bounds discriminate."""
    kw = {"sea_state": 5, "speed": 3.0, "wave_ramp_s": 2.0}
    chain_env = gym.make("TowFishWaves-v2", **kw)
    md_env = gym.make("TowFishWaves-v2", cable="moordyn", **kw)
    try:
        a, b = _episode(chain_env, 3, 80), _episode(md_env, 3, 80)
    finally:
        md_env.close()
    col = {key: 10 + i for i, key in enumerate(KEYS)}

    def gaps(x, y):
        return {key: float(np.abs(x[:, c] - y[:, c]).max()) for key, c in col.items()}

    g = gaps(a, b)
    assert a[:, col["theta_deg"]].std() > 5.0 and a[:, col["depth_m"]].std() > 0.5  # a lively episode
    assert g["tension_N"] <= 0.01 * a[:, col["tension_N"]].mean()
    assert g["theta_deg"] <= 0.15
    assert g["depth_m"] <= 0.03
    assert g["depressor_z_m"] <= 0.005
    assert g["stern_tension_N"] <= 0.03 * a[:, col["stern_tension_N"]].mean()
    stiff = R.floated_rig()
    stiff = R.TowRig(secondary=dataclasses.replace(stiff.secondary, low_load_stiffness=2200.0), floats=stiff.floats)
    other = gym.make("TowFishWaves-v2", rig=stiff, **kw)
    c = _episode(other, 3, 80)
    g2 = gaps(a, c)
    assert g2["tension_N"] > 0.02 * a[:, col["tension_N"]].mean()  # measured 3.3 %: 9x the MoorDyn gap


def test_moordyn_env_calm_tow_is_an_equilibrium() -> None:
    """No sea, no kicks, fish at trim: MoorDyn started on the chain's static shape stays on it (the
    same discretization's equilibrium), nose load F̄ and depressor still."""
    env = gym.make("TowFishWaves-v2", cable="moordyn", sea_state=None, speed=0.5, kick_rate=0.0).unwrapped
    try:
        _, info = env.reset(seed=0, options={"initial_pitch_deg": 0.0})
        t0 = info["tension_N"]
        for _ in range(10):
            _, _, term, _, info = env.step(np.zeros(2))
            assert not term
            assert abs(info["theta_deg"]) < 1e-9 and abs(info["depth_m"]) < 1e-9
            assert info["tension_N"] == pytest.approx(t0, rel=1e-9)
            assert abs(info["depressor_z_m"]) < 1e-9
    finally:
        env.close()


def test_moordyn_env_same_seed_same_trajectory_and_reset_rebuilds_cleanly() -> None:
    """Same seed, same trajectory: across resets of one env (MoorDyn reset to the static shape) and in a
    second env; another seed differs. A new speed builds a new MoorDyn system and removes the old
    one's input folder; close() frees the last and is idempotent."""
    env = gym.make("TowFishWaves-v2", cable="moordyn", sea_state=5, speed=[0.5, 3.0], wave_ramp_s=1.0).unwrapped
    other = gym.make("TowFishWaves-v2", cable="moordyn", sea_state=5, speed=[0.5, 3.0], wave_ramp_s=1.0)
    try:
        a = _episode(env, 5, 15)
        first = env._md
        folder = Path(first._dir.name)
        assert folder.is_dir() and (folder / "tow.txt").is_file()
        b = _episode(other, 6, 15)
        assert not np.array_equal(a, b)
        assert np.array_equal(_episode(env, 5, 15), a)
        assert np.array_equal(_episode(other, 5, 15), a)
        env.reset(seed=5, options={"speed": 1.25 if env.speed != 1.25 else 2.0})
        assert env._md is not first and first.system is None and not folder.exists()
        last = Path(env._md._dir.name)
        assert last.is_dir()
    finally:
        env.close()
        other.close()
    assert env._md is None and not last.exists()
    env.close()


def test_moordyn_env_refuses_what_does_not_apply() -> None:
    with pytest.raises(ValueError, match=r"cable='moor' is not allowed; choose one of \('chain', 'moordyn'\)"):
        TowFishWavesV2Env(cable="moor")
    with pytest.raises(TypeError, match=r"cable must be one of \('chain', 'moordyn'\), got 3 \(int\)"):
        TowFishWavesV2Env(cable=3)
    with pytest.raises(ValueError, match=r"integrator='rk4' applies to cable='chain' only"):
        TowFishWavesV2Env(cable="moordyn", integrator="rk4")
    env = TowFishWavesV2Env(cable="moordyn")
    need, _ = implicit_required_substeps(R.floated_rig(), env._cfg[: dynamics.N_PARAMS], 0.1)
    assert env.n_substeps == 10 and env.integrator is None and env.cable == "moordyn"
    with pytest.raises(ValueError, match=rf"n_substeps={need - 1} .*cable='moordyn'.*needs n_substeps >= {need}"):
        TowFishWavesV2Env(cable="moordyn", n_substeps=need - 1)
    with pytest.raises(ValueError, match=r"cable='moordyn' is supported by the single env only"):
        gym.make_vec("TowFishWaves-v2", 2, vectorization_mode="vector_entry_point", cable="moordyn")
    assert TowFishWavesV2Env().cable == "chain" and TowFishWavesV2Env().integrator == "implicit"
    two = R.TowRig(floats=(R.FLOAT, R.Float(position=15.5, buoyancy=5.0, volume=0.001)))
    TowFishWavesV2Env(rig=two)  # the chain sums them on one node
    with pytest.raises(ValueError, match=r"rig.floats: positions \[15.0, 15.5\] m put two floats on one node"):
        TowFishWavesV2Env(rig=two, cable="moordyn")  # MoorDyn would abort the process on a line of no segments


def test_a_failed_moordyn_step_ends_the_episode_cleanly() -> None:
    """MoorDyn's lines corrupted (NaN node states): its step fails, the episode ends as a non-finite
    state with MoorDyn's error in info, the fish and the lines are restored (no NaN leaves the env),
    and the next step goes on from the restored state; reset works."""
    env = gym.make("TowFishWaves-v2", cable="moordyn", sea_state=5, speed=3.0).unwrapped
    try:
        env.reset(seed=0)
        obs0, *_ = env.step(np.zeros(2, dtype=np.float32))
        nodes = env._md.free_nodes()
        env._md.set_free_nodes(np.full_like(nodes, np.nan))
        obs, r, term, _, info = env.step(np.zeros(2, dtype=np.float32))
        assert term and info["failure"] == "non-finite state"
        assert "MoorDyn" in info["moordyn_error"]
        assert np.array_equal(obs, obs0) and np.isfinite(r)
        assert all(np.isfinite(v) for v in info.values() if isinstance(v, float))
        assert np.array_equal(env._md.free_nodes(), nodes)
        obs, r, term, _, info = env.step(np.zeros(2, dtype=np.float32))
        assert not term and np.isfinite(obs).all() and "moordyn_error" not in info
        env.reset(seed=1)
        assert not env.step(np.zeros(2, dtype=np.float32))[2]
    finally:
        env.close()


def test_moordyn_env_passes_check_env() -> None:
    env = gym.make("TowFishWaves-v2", cable="moordyn", sea_state=5, speed=3.0).unwrapped
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()
