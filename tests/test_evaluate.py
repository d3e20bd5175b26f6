"""`towfish evaluate`: the suite, the one evaluation loop, its statistics, the CLI and shipped agents."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

from towfish_agents.commands import evaluate as ev
from towfish_agents.commands.cli import main as cli_main
from towfish_agents.evaluation.scenarios import EVAL_SEED_MIN, load_suite
from towfish_env.control.lqr import LQRPolicy

REPO = Path(__file__).resolve().parents[1]
DEFAULT_LQR = f"lqr:both:{LQRPolicy.default_variant}"


# ---------------------------------------------------------------------------------------------
# Suite
# ---------------------------------------------------------------------------------------------


def test_suite_v1_is_seeded_versioned_and_disjoint_from_training():
    suite = load_suite("suite_v1")
    assert suite.version == 1
    assert {0.5, 3.0} <= set(suite.speeds)
    seeds = [s for sc in suite.scenarios(0.5) for s in sc.seeds]
    assert len(seeds) == len(set(seeds))
    assert min(seeds) >= EVAL_SEED_MIN
    random = [sc for sc in suite.scenarios(3.0) if sc.random]
    assert random and all(len(sc.seeds) >= 50 for sc in random)
    # The goal scenarios run with the default limits and impulses on.
    for sc in suite.scenarios(0.5, only=suite.goal_scenarios):
        assert sc.env_kwargs["kick_rate"] > 0
        assert sc.limits == type(sc.limits)()


def test_training_configs_stay_below_the_evaluation_seeds():
    """Training (seed + rank) and model selection (eval_seed) never touch an evaluation seed."""
    config = pytest.importorskip("towfish_agents.common.config")
    paths = sorted((REPO / "configs").glob("*.yaml"))
    if not paths:
        pytest.skip("no training configs yet")
    for path in paths:
        cfg = config.load_config(path)
        assert cfg.seed + cfg.n_envs < EVAL_SEED_MIN, path.name
        assert cfg.eval_seed < EVAL_SEED_MIN, path.name


def test_suite_rejects_training_seeds_and_unknown_keys(tmp_path):
    raw = yaml.safe_load((REPO / "agents" / "scenarios" / "suite_v1.yaml").read_text())
    raw["scenarios"][0]["seed_start"] = 5
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(raw))
    with pytest.raises(ValueError, match="seed_start 5"):
        load_suite(bad)
    raw = yaml.safe_load((REPO / "agents" / "scenarios" / "suite_v1.yaml").read_text())
    raw["scenarios"][1]["env_kwargs"]["kick_speed"] = 1.0
    bad.write_text(yaml.safe_dump(raw))
    with pytest.raises(ValueError, match="kick_speed"):
        load_suite(bad)
    with pytest.raises(ValueError, match=r"allowed speeds: \[0.5"):
        load_suite().scenarios(1.25)


# ---------------------------------------------------------------------------------------------
# The loop
# ---------------------------------------------------------------------------------------------


def _manual_cost(policy, scenario, seed: int) -> float:
    """J = -(sum of rewards) by a plain gymnasium loop, independent of the batched evaluator."""
    env = gym.make("TowFish-v0", speed=scenario.speed, actuators=policy.actuators, **scenario.env_kwargs)
    obs, _ = env.reset(seed=seed, options=scenario.reset_options)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy.predict(obs)[0])
        total -= reward
        done = terminated or truncated
    return total


def test_lqr_evaluation_is_deterministic_and_matches_a_plain_loop(tmp_path):
    a = ev.evaluate(["lqr"], [0.5], episodes=2, scenarios=["pitch15", "kicks"], progress=False)
    b = ev.evaluate(["lqr"], [0.5], episodes=2, scenarios=["pitch15", "kicks"], progress=False)
    key = (0.5, "kicks", DEFAULT_LQR)
    costs = [e["J"] for e in a.episodes[key]]
    assert costs == [e["J"] for e in b.episodes[key]]
    assert costs[0] != costs[1]  # different seeds, different kick sequences
    scenario = a.batches[key].scenario
    for seed, j in zip(scenario.seeds, costs, strict=True):
        assert j == pytest.approx(_manual_cost(LQRPolicy("both"), scenario, seed), rel=1e-9)
    pitch = a.episodes[(0.5, "pitch15", DEFAULT_LQR)][0]
    assert 0.0 < pitch["settling_s"] < 60.0
    assert pitch["peak_pitch_deg"] == pytest.approx(15.0)

    written = ev.write_outputs(a, tmp_path, "towfish evaluate --policy lqr --speed 0.5 --episodes 2", plots=False)
    table = (tmp_path / "table_0.5ms.md").read_text()
    assert f"`{DEFAULT_LQR}`" in table
    assert f"{np.mean(costs):.2f}" in table
    assert (tmp_path / "table_0.5ms.csv").read_text().startswith("speed,scenario,policy,n,J,J_ci95")
    assert tmp_path / "summary.md" in written
    headline = (tmp_path / "headline.md").read_text()
    assert "kicks @ 0.5 m/s" in headline and f"`{DEFAULT_LQR}`" in headline


class _SingleObsOnly:
    """A controller whose predict accepts only one observation (forces the unbatched path)."""

    def __init__(self, inner):
        self.inner = inner
        self.actuators = inner.actuators

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        if np.ndim(obs) != 1:
            raise ValueError("one observation at a time")
        return self.inner.predict(obs)


def test_batched_and_unbatched_policies_give_identical_episodes():
    suite = load_suite()
    (scenario,) = suite.scenarios(3.0, episodes=3, only=["pitch15_kicks"])
    lqr = LQRPolicy("fins")
    batched = ev.Entry("lqr:fins", "batched", "lqr", "fins", lqr)
    single = ev.Entry("x", "single", "learned", "fins", _SingleObsOnly(lqr))
    res_a, res_b = ev.run_scenario(batched, scenario), ev.run_scenario(single, scenario)
    assert batched.batched is True and single.batched is False
    np.testing.assert_array_equal(res_a.cost, res_b.cost)
    np.testing.assert_array_equal(res_a.traces["theta_deg"], res_b.traces["theta_deg"])


def test_learned_policy_gets_a_paired_lqr_reference_and_skips_lqr_only_scenarios():
    zero = ev.Entry("zero", "zero", "learned", "mass", _SingleObsOnly(_Zero()))
    out = ev.evaluate([zero], [0.5], episodes=3, progress=False)
    labels = [e.label for e in out.entries]
    reference = f"lqr:mass:{LQRPolicy.default_variant}"
    assert labels == ["zero", reference]  # reference added automatically
    assert (0.5, "pitch15_unlimited", "zero") not in out.episodes
    assert (0.5, "pitch15_unlimited", reference) in out.episodes
    rows = {r["scenario"]: r for r in out.comparison}
    assert set(rows) == {"pitch15", "kicks", "pitch15_kicks", "goal (pooled)"}
    assert rows["goal (pooled)"]["n"] == 6
    # A passive fish costs more than the LQR on the 15° case: the ratio says so.
    assert rows["pitch15"]["ratio"] > 1.0


def test_learned_policies_stay_inside_their_training_speeds_unless_asked():
    zero = ev.Entry("zero", "zero", "learned", "mass", _SingleObsOnly(_Zero()))
    zero.policy.env_kwargs = _Zero.env_kwargs
    out = ev.evaluate([zero, "passive:mass"], [0.5, 3.0], episodes=1, scenarios=["pitch15"], progress=False)
    assert (0.5, "pitch15", "zero") in out.episodes and (3.0, "pitch15", "zero") not in out.episodes
    assert any("trained on (0.5, 0.5)" in s for s in out.skipped)
    passive = out.episodes[(3.0, "pitch15", "passive:mass")][0]
    assert passive["rms_force_N"] == 0.0 and passive["rms_fin_deg"] == 0.0
    out = ev.evaluate([zero], [3.0], episodes=1, scenarios=["pitch15"], progress=False, off_distribution=True)
    assert (3.0, "pitch15", "zero") in out.episodes


class _Zero:
    actuators = "mass"
    env_kwargs = {"speed": 0.5, "actuators": "mass"}  # what a TrainedPolicy carries from its config

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros(1, dtype=np.float32), None


# ---------------------------------------------------------------------------------------------
# Statistics
# ---------------------------------------------------------------------------------------------


def test_settling_time_uses_a_2_percent_band():
    theta = np.array([15.0, 5.0, 1.0, 0.4, 0.29, -0.2, 0.1, 0.0])
    assert ev.settling_time(theta, 0.1, 15.0) == pytest.approx(0.4)  # last sample outside 0.3° is index 3
    # Still outside at the last sample: never settles within the record (inf, not "not measured").
    assert ev.settling_time(np.array([15.0, 1.0, 0.5]), 0.1, 15.0) == math.inf
    assert ev.settling_time(np.array([0.1, 0.0]), 0.1, 15.0) == 0.0  # never left the band
    # NaN samples after an episode's end are dropped, not counted as outside.
    assert ev.settling_time(np.array([15.0, 0.2, 0.1, np.nan, np.nan]), 0.1, 15.0) == pytest.approx(0.1)


def test_mean_ci_and_paired_ratio():
    rng = np.random.default_rng(1)
    x = rng.normal(10.0, 2.0, size=400)
    m, h = ev.mean_ci(x)
    assert m == pytest.approx(x.mean()) and h == pytest.approx(1.96 * x.std(ddof=1) / 20, rel=0.01)
    assert math.isnan(ev.mean_ci([3.0])[1])
    ref = rng.lognormal(2.0, 0.5, size=200)
    learned = 0.8 * ref * rng.lognormal(0.0, 0.05, size=200)
    ratio, lo, hi = ev.ratio_of_means_ci(learned, ref)
    assert ratio == pytest.approx(learned.mean() / ref.mean())
    assert lo < ratio < hi and lo < 0.8 < hi and hi - lo < 0.05  # pairing removes the common variance


# ---------------------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("policy", "message"),
    [
        ("nonsense", "unknown policy 'nonsense'"),
        ("lqr:wings", "actuators 'wings'"),
        ("lqr:both:magic", "LQR variant 'magic'"),
        ("pretrained:does_not_exist", "no shipped agent 'does_not_exist'"),
    ],
)
def test_cli_rejects_unknown_policies(policy, message, capsys, tmp_path):
    code = cli_main(["evaluate", "--policy", policy, "--speed", "0.5", "--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and "pretrained:<name>" in err  # names the accepted forms


@pytest.mark.parametrize("speed", ["1.25", "5"])
def test_cli_rejects_unknown_speeds(speed, capsys, tmp_path):
    code = cli_main(["evaluate", "--policy", "lqr", "--speed", speed, "--out", str(tmp_path), "--quiet"])
    assert code == 2
    assert "allowed speeds" in capsys.readouterr().err


def test_cli_writes_tables_and_plots(tmp_path):
    argv = ["evaluate", "--policy", "lqr", "--policy", "lqr:fins", "--speed", "3", "--episodes", "2"]
    argv += ["--scenario", "pitch15", "--scenario", "kicks", "--out", str(tmp_path), "--quiet"]
    assert cli_main(argv) == 0
    assert "--policy lqr --policy lqr:fins --speed 3" in (tmp_path / "summary.md").read_text()
    # The tables summarize the episodes: the CSV's mean J is the mean of episodes.csv's J.
    with (tmp_path / "episodes.csv").open() as fh:
        episodes = list(csv.DictReader(fh))
    with (tmp_path / "table_3ms.csv").open() as fh:
        table = {(r["scenario"], r["policy"]): r for r in csv.DictReader(fh)}
    assert set(table) == {(s, p) for s in ("pitch15", "kicks") for p in (DEFAULT_LQR, "lqr:fins:lowgain")}
    for (sid, policy), row in table.items():
        js = [float(e["J"]) for e in episodes if e["scenario"] == sid and e["policy"] == policy]
        assert int(row["n"]) == len(js) == (1 if sid == "pitch15" else 2)
        assert float(row["J"]) == pytest.approx(np.mean(js), rel=1e-5)
    md = (tmp_path / "table_3ms.md").read_text()
    assert f"| pitch15 | `{DEFAULT_LQR}` | 1 | {float(table[('pitch15', DEFAULT_LQR)]['J']):.2f} |" in md
    # Plots: the focus history (the LQR on the best learned agent's actuators; here none is
    # learned, so the default 'both'), the rest in small multiples, and the J box plot.
    from PIL import Image

    for name, min_size in (("history_pitch15_3ms.png", (800, 600)), ("history_pitch15_3ms_all.png", (600, 200))):
        with Image.open(tmp_path / name) as image:
            assert image.format == "PNG" and image.size[0] >= min_size[0] and image.size[1] >= min_size[1], name
    with Image.open(tmp_path / "J_box.png") as image:
        assert image.format == "PNG"
    assert not (tmp_path / "comparison.md").exists()  # no learned policy: nothing to compare


def test_plots_focus_on_the_lqr_variants_and_the_best_learned_agent():
    """The main history shows the LQRs on the best learned agent's actuators and that agent."""
    from towfish_agents.evaluation.plots import best_learned, focus_labels

    good = ev.Entry("good", "good", "learned", "fins", LQRPolicy("fins"))
    bad = ev.Entry("bad", "bad", "learned", "fins", _SingleObsOnly(_ZeroFins()))
    out = ev.evaluate([bad, good, "lqr:both", "lqr:fins:clipped"], [0.5], episodes=2, progress=False)
    assert best_learned(out, 0.5) is good
    assert focus_labels(out, 0.5) == ["lqr:fins:clipped", "good"]


class _ZeroFins:
    actuators = "fins"

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros(1, dtype=np.float32), None


# ---------------------------------------------------------------------------------------------
# Shipped agents
# ---------------------------------------------------------------------------------------------


def test_the_headline_agents_load_and_beat_the_passive_fish():
    """Fast check of the two agents the README's headline command uses (all of them: slow)."""
    out = ev.evaluate(
        ["pretrained:ppo_residual_sampling", "passive"], [0.5], episodes=1, scenarios=["pitch15"], progress=False
    )
    learned = out.episodes[(0.5, "pitch15", "pretrained:ppo_residual_sampling")][0]
    passive = out.episodes[(0.5, "pitch15", "passive")][0]
    assert out.entries[0].kind == "learned" and 0.0 < learned["J"] < 0.1 * passive["J"]
    assert ev.make_entry("pretrained:ppo_residual_search").actuators == "both"


@pytest.mark.slow
def test_pretrained_agents_load_and_evaluate():
    names = ev.available_pretrained()
    assert {"ppo_residual_sampling", "ppo_residual_search"} <= set(names)  # the README's headline command
    for name in names:
        entry = ev.make_entry(f"pretrained:{name}")
        three_d = entry.policy.env_id == "TowFish3D-v0"  # the 6-DOF agents run on the 3-D suite
        suite = load_suite("suite3d_v1" if three_d else "suite_v1")
        scenarios = ["kicks3d"] if three_d else ["pitch15", "kicks"]
        assert entry.kind == "learned" and entry.actuators in (("all",) if three_d else ("fins", "mass", "both"))
        folder = ev.pretrained_dir() / name
        assert sum(p.stat().st_size for p in folder.iterdir()) < 1_000_000, f"{name} is too big to ship"
        lo, hi = ev.trained_speeds(entry) or (0.5, 3.0)
        speeds = sorted({v for v in suite.speeds if lo <= v <= hi} & {lo, hi})
        assert speeds, f"{name}: trained at {lo}-{hi} m/s, no suite speed there"
        out = ev.evaluate([entry], speeds, suite=suite, episodes=2, scenarios=scenarios, progress=False)
        for speed in speeds:
            eps = out.episodes[(speed, scenarios[-1], entry.label)]
            assert len(eps) == 2 and all(np.isfinite(e["J"]) and e["steps"] > 0 for e in eps)
        reference = "lqr3d:all" if three_d else f"lqr:{entry.actuators}:{LQRPolicy.default_variant}"
        assert {r["lqr"] for r in out.comparison} == {reference}


def test_suite_with_a_repeated_key_is_refused(tmp_path):
    text = (REPO / "agents" / "scenarios" / "suite_v1.yaml").read_text()
    twice = text.replace("version: 1\n", "version: 1\nversion: 2\n", 1)
    assert twice != text
    path = tmp_path / "suite_twice.yaml"
    path.write_text(twice)
    with pytest.raises(ValueError, match=r"duplicate key 'version' at line \d+ \(first given at line \d+\)"):
        load_suite(path)


def test_reference_compares_every_other_policy_against_it():
    """--reference: the passive fish and the clipped LQR, paired against the default LQR, with
    the ratio of the same episodes' mean J (the clipped LQR is within a few % at 0.5 m/s)."""
    out = ev.evaluate(
        ["passive", "lqr:both:clipped"], [0.5], episodes=2, scenarios=["kicks"], progress=False, references=["lqr"]
    )
    ref = f"lqr:both:{LQRPolicy.default_variant}"
    rows = [r for r in out.comparison if r["scenario"] == "kicks"]
    assert {(r["learned"], r["lqr"]) for r in rows} == {("passive", ref), ("lqr:both:clipped", ref)}
    j = {label: np.mean([e["J"] for e in out.episodes[(0.5, "kicks", label)]]) for label in ("passive", ref)}
    passive_row = next(r for r in rows if r["learned"] == "passive")
    assert passive_row["ratio"] == pytest.approx(j["passive"] / j[ref]) and passive_row["ratio"] > 1.5


def test_optimum_table_puts_every_policy_above_the_committed_j_star(tmp_path):
    """`--optimum-cache`: J / J* per policy from the committed cache; J* is a lower bound that the
    LQRs and the passive fish cannot beat on the deterministic grid."""
    import json

    cache_path = REPO / "docs" / "results" / "optimum_cache.json"
    cache = json.loads(cache_path.read_text())
    policies = ["passive", "lqr", "lqr:both:clipped"]
    argv = ["evaluate", "--suite", "suite_v2_deterministic", "--speed", "3", "--scenario", "pitchp05"]
    argv += [a for p in policies for a in ("--policy", p)]
    argv += ["--optimum-cache", str(cache_path), "--out", str(tmp_path), "--no-plots", "--quiet"]
    assert cli_main(argv) == 0
    text = (tmp_path / "optimum.md").read_text()
    j_star = cache["suite_v2_deterministic/pitchp05/24000/3/both"]["j_star"]
    rows = list(csv.DictReader((tmp_path / "episodes.csv").open()))
    assert {r["policy"] for r in rows} == {"passive", "lqr:both:lowgain", "lqr:both:clipped"}
    for r in rows:
        assert float(r["J"]) >= j_star * (1 - 1e-6), r["policy"]
        assert f"{float(r['J']) / j_star:.3f}" in text
    assert "geometric mean" in text and "J / J*" in text


def test_reused_episodes_stand_in_for_a_run_and_pair_like_it(tmp_path):
    """--reuse-episodes: a policy's episodes from an earlier episodes.csv replace running it (same
    seeds only), and the paired ratios equal those of the run that produced them (6-digit CSV)."""
    base = ["evaluate", "--speed", "0.5", "--scenario", "kicks", "--episodes", "2", "--no-plots", "--quiet"]
    first = tmp_path / "first"
    assert cli_main([*base, "--policy", "lqr:both:clipped", "--reference", "lqr", "--out", str(first)]) == 0
    reused = ev.read_episodes(first / "episodes.csv")
    assert set(reused) == {(0.5, "kicks", "lqr:both:clipped"), (0.5, "kicks", f"lqr:both:{LQRPolicy.default_variant}")}
    out = ev.evaluate(["lqr:both:clipped"], [0.5], episodes=2, scenarios=["kicks"], progress=False,
                      references=["lqr"], reuse=reused)  # fmt: skip
    assert not out.batches  # nothing was run
    again = list(csv.DictReader((first / "comparison.csv").open()))
    row = next(r for r in out.comparison if r["scenario"] == "kicks")
    assert row["ratio"] == pytest.approx(float(next(r for r in again if r["scenario"] == "kicks")["ratio"]), rel=1e-5)
    other_seeds = ev.evaluate(
        ["lqr:both:clipped"], [0.5], episodes=1, scenarios=["kicks"], progress=False, reuse=reused
    )
    assert other_seeds.batches  # one episode instead of two: the reused pair does not match, so it ran
    with pytest.raises(ValueError, match=r"is not an episodes\.csv of `towfish evaluate`"):
        ev.read_episodes(first / "comparison.csv")
