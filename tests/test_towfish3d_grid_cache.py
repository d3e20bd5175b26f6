"""``benchmarks/towfish3d_optimum.py``'s cache keys J* by the episode alone: a new MPC revision reuses an earlier
revision's J* (the lowest), and a new solve never replaces a lower kept J*."""

from __future__ import annotations

import importlib.util
from pathlib import Path


def _grid():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "towfish3d_optimum.py"
    spec = importlib.util.spec_from_file_location("towfish3d_optimum", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench


def test_a_new_mpc_revision_reuses_the_episodes_lowest_jstar(tmp_path) -> None:
    grid = _grid()
    cache = {
        "current0.1|3.0|100|fine=False": {"j_star": 8.1, "j_nlp": 8.1, "jstar_start": "a"},
        "current0.1|3.0|100|fine=False|mpc=path_hold": {"j_star": 7.98, "j_nlp": 7.98, "jstar_start": "b"},
        "current0.1|3.0|30|fine=False|mpc=path_hold": {"j_star": 1.6},  # another episode
        "current0.1|3.0|100|fine=True|mpc=path_hold": {"j_star": 7.5},  # another J* (--fine)
    }
    kept = grid.cached_jstar(cache, "current0.1", 3.0, 100, False)
    assert kept["j_star"] == 7.98 and kept["jstar_start"] == "b" and "actions" not in kept
    assert grid.cached_jstar(cache, "current0.1", 0.5, 100, False) is None
    own = {"j_star": 7.9, "actions": [[0.0]]}
    cache[grid.jstar_key("current0.1", 3.0, 100, False)] = own
    assert grid.cached_jstar(cache, "current0.1", 3.0, 100, False) is own
    assert grid.keeps(None, {"j_star": 9.0}) and grid.keeps(kept, {"j_star": 7.97})
    assert not grid.keeps(kept, {"j_star": 7.99})
    path = tmp_path / "cache.json"
    grid.save_cache(cache, path)
    import json

    assert json.loads(path.read_text())[grid.jstar_key("current0.1", 3.0, 100, False)]["j_star"] == 7.9
    assert [p.name for p in tmp_path.iterdir()] == ["cache.json"]  # no temporary file left beside it
