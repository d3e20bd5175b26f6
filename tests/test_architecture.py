"""The package layout is the architecture: rooms of at most ~10 modules, imports pointing one way, no cycles.

Layers, lowest first: physics → models → sea → envs → control (``towfish_env``), then common → evaluation →
training → tuning → paper → commands (``towfish_agents``). A module may import its own layer and the layers
below it, never one above (lazy imports inside functions included).
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = (
    "towfish_env.physics",
    "towfish_env.models",
    "towfish_env.sea",
    "towfish_env.envs",
    "towfish_env.control",
    "towfish_agents.common",
    "towfish_agents.evaluation",
    "towfish_agents.training",
    "towfish_agents.tuning",
    "towfish_agents.paper",
    "towfish_agents.commands",
)
MAX_MODULES_PER_FOLDER = 10
# envs/ holds one module per env version (gymnasium's env-per-file), so it grows by one with each new env;
# control/ holds one module per controller (safe-control-gym's registry layout): the MPC family is five of them
# (the longitudinal MPC, its RTI and offset-free forms, the model-interface MPC and the 6-DOF fish's settings of
# it) and is the next folder to split into a package of its own.
# common/ gained algos.py (the algorithm names, classes and constructor-read hyperparameters that configs, run
# folders and trained-agent loading share); yaml_io.py and evaluation_names.py are the candidates to fold together.
FOLDER_LIMITS = {"envs": 11, "control": 12, "common": 11}
MAX_LINES = 600
# The compiled kernel stays one module: the CasADi form re-evaluates its functions with their module
# globals rebound (towfish_env.physics.casadi_model), which a split across modules would break.
# The 6-DOF model is one derivation (kinetic energy -> equations of motion -> period -> its compiled C loop)
# whose pieces share private CasADi helpers; its C build and cache are the part to move out next.
LONG_MODULES = {"towfish_env.physics.dynamics", "towfish_env.physics.dynamics3d"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    parts[0] = {"agents": "towfish_agents"}.get(parts[0], parts[0])
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {
    _module_name(p): p
    for top in ("towfish_env", "agents")
    for p in (ROOT / top).rglob("*.py")
    if "pretrained" not in p.parts
}


def _imports(path: Path, *, module_level: bool) -> set[str]:
    """The project modules ``path`` imports (``from pkg import submodule`` counts as the submodule)."""
    tree = ast.parse(path.read_text())
    nodes = [n for n in tree.body if not isinstance(n, ast.If)] if module_level else list(ast.walk(tree))
    found: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return {m for m in found if m in MODULES}


def _layer(module: str) -> int | None:
    for i, layer in enumerate(LAYERS):
        if module == layer or module.startswith(layer + "."):
            return i
    return None


def test_every_module_sits_in_a_layer() -> None:
    outside = [m for m in MODULES if _layer(m) is None and m not in ("towfish_env", "towfish_agents")]
    assert outside == ["towfish_env._compat"], outside


def test_imports_point_down_the_layers() -> None:
    upward = [
        f"{m} -> {dep}"
        for m, path in MODULES.items()
        for dep in _imports(path, module_level=False)
        if _layer(m) is not None and _layer(dep) is not None and _layer(dep) > _layer(m)
    ]
    assert upward == []


def test_no_import_cycle_at_module_level() -> None:
    graph = {m: _imports(p, module_level=True) for m, p in MODULES.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    assert cycles == []


@pytest.mark.parametrize("folder", sorted({p.parent for p in MODULES.values()}), ids=lambda p: p.name)
def test_no_folder_holds_more_than_ten_modules(folder: Path) -> None:
    modules = [p for p in folder.glob("*.py") if p.name != "__init__.py"]
    assert len(modules) <= FOLDER_LIMITS.get(folder.name, MAX_MODULES_PER_FOLDER), sorted(p.name for p in modules)


def test_no_module_is_longer_than_600_lines() -> None:
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert set(long) <= LONG_MODULES, long


def test_old_flat_module_names_import_the_same_module_with_a_deprecation_warning() -> None:
    """In a fresh interpreter (nothing imported by other tests): each old name is its new module, and warns."""
    code = """
import importlib, json, warnings
from towfish_env._compat import MOVED
bad = []
for old, new in MOVED.items():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        module = importlib.import_module(old)
    if module is not importlib.import_module(new):
        bad.append(old + ": not the same module")
    if not any(issubclass(w.category, DeprecationWarning) and old in str(w.message) for w in caught):
        bad.append(old + ": no DeprecationWarning")
print(json.dumps([len(MOVED), bad]))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    n, bad = json.loads(out.stdout.strip().splitlines()[-1])
    assert n >= 50 and bad == []
