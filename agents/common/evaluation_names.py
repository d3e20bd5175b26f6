"""Names the evaluation commands share (suite, seeds, files of a results folder), importing nothing.

Their ``--help`` texts and defaults read these, so ``towfish evaluate --help`` and ``towfish dataset --help``
answer without loading the envs, numba or SciPy; :mod:`~towfish_agents.evaluation.scenarios` and
:mod:`~towfish_agents.evaluation.runner` re-export them.
"""

DEFAULT_SUITE = "suite_v1"
EVAL_SEED_MIN = 20_000
"""Every evaluation seed is >= this; training (seed + rank) and model-selection (``eval_seed``,
10_000 by default in ``towfish train``) seeds stay below it."""
MANIFEST = "evaluate_manifest.json"
"""File ``towfish evaluate`` writes into every results folder: what was run (command, suite), the
settings and digest of every (speed, scenario) of ``episodes.csv`` and the configuration digest of
each controller that ran there. It marks the folder as a results folder (``--out`` may overwrite it)
and lets ``--reuse-episodes`` refuse episodes of other settings or another controller configuration."""
MANIFEST_TOOL = "towfish evaluate"
STREAM_DIR = "episodes_stream"
"""Folder inside ``--out`` where each finished (speed, scenario, policy) is saved the moment it
finishes (one JSON file each, written atomically): a rerun of an interrupted evaluation into the
same ``--out`` takes them instead of running them again, if the scenario's settings, seeds and the
controller's configuration (a learned policy's model file) are the same."""


def optimum_cache_key(suite: str, scenario: str, seed: int, speed: float, actuators: str, max_steps: int | None) -> str:
    """Key of one episode's J* in a ``towfish optimum`` cache (``--optimum-cache`` of ``towfish evaluate``)."""
    tail = "" if max_steps is None else f"/steps={max_steps}"
    return f"{suite}/{scenario}/{seed}/{speed:g}/{actuators}{tail}"
