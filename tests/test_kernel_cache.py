"""numba's cache of the kernels is dropped when any package source changes (numba itself checks only the
cached function's own file, while the kernels inline helpers from other files)."""

import os
import subprocess
import sys
from pathlib import Path

import conftest
import pytest

from towfish_env.physics import kernel_cache
from towfish_env.physics.kernel_cache import STAMP, refresh_kernel_cache, source_digest


def _package(tmp_path: Path) -> Path:
    root = tmp_path / "pkg"
    (root / "sub" / "__pycache__").mkdir(parents=True)
    (root / "__pycache__").mkdir()
    (root / "kernel.py").write_text("def f(): return helper()\n")
    (root / "sub" / "helper.py").write_text("def helper(): return 1\n")
    return root


def _caches(root: Path) -> list[Path]:
    files = [root / "__pycache__" / "kernel.f-1.py311.nbi", root / "sub" / "__pycache__" / "helper.h-1.py311.1.nbc"]
    for f in files:
        f.write_bytes(b"compiled")
    return files


def test_unrecorded_caches_are_dropped_and_the_digest_recorded(tmp_path: Path) -> None:
    root = _package(tmp_path)
    caches = _caches(root)
    assert sorted(refresh_kernel_cache(root)) == sorted(caches)
    assert not any(c.exists() for c in caches)
    assert (root / "__pycache__" / STAMP).read_text().strip() == source_digest(root)


def test_caches_survive_while_no_source_changes(tmp_path: Path) -> None:
    root = _package(tmp_path)
    refresh_kernel_cache(root)
    caches = _caches(root)
    assert refresh_kernel_cache(root) == []
    assert all(c.exists() for c in caches)


def test_an_edit_to_a_helper_in_another_file_drops_every_cache(tmp_path: Path) -> None:
    root = _package(tmp_path)
    refresh_kernel_cache(root)
    caches = _caches(root)
    (root / "sub" / "helper.py").write_text("def helper(): return 2\n")
    assert sorted(refresh_kernel_cache(root)) == sorted(caches)
    assert not any(c.exists() for c in caches)


def test_the_installed_package_has_recorded_the_digest_of_its_sources() -> None:
    stamp = kernel_cache.PACKAGE / "__pycache__" / STAMP
    assert stamp.read_text().strip() == source_digest()


@pytest.mark.skipif(
    "PYTEST_XDIST_WORKER" not in os.environ,
    reason="the controller warms the cache only for xdist workers; alone, these scripts compile for minutes",
)
@pytest.mark.parametrize("name", sorted(conftest.WARM_SCRIPTS))
def test_the_cache_warm_up_scripts_run(name: str) -> None:
    """The controller's warm-up only prints its failure (the tests then compile for themselves); this
    turns a warm-up script that no longer runs (an env renamed, a signature changed) into a failure.
    Under xdist the controller has filled the cache already: each script loads in about a second."""
    proc = subprocess.run([sys.executable, "-c", conftest.WARM_SCRIPTS[name]], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]


def test_caches_under_numba_cache_dir_are_found_where_numba_writes_them_and_refreshed(tmp_path: Path) -> None:
    """With ``NUMBA_CACHE_DIR`` set numba caches outside the tree; a real compile in a subprocess shows where
    (numba's own naming, not this module's), and an edit of a helper drops those files too."""
    root = _package(tmp_path)
    (root / "sub" / "kern.py").write_text("import numba\n@numba.njit(cache=True)\ndef g(x):\n    return x + 1\n")
    cache_dir = tmp_path / "numba_cache"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    code = f"import sys; sys.path.insert(0, {str(root / 'sub')!r}); import kern; assert kern.g(1) == 2"
    subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=120)
    written = sorted(cache_dir.rglob("*.nb[ic]"))
    assert written, "numba wrote no cache files"
    found = [p for d in kernel_cache.user_cache_dirs(root, str(cache_dir)) for p in d.glob("*.nb[ic]")]
    assert sorted(found) == written
    assert sorted(refresh_kernel_cache(root, str(cache_dir))) == written  # no digest recorded there yet
    assert not any(p.exists() for p in written)
    subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=120)
    assert refresh_kernel_cache(root, str(cache_dir)) == []  # nothing changed since: the new caches stay
    assert all(p.exists() for p in written)
    (root / "sub" / "helper.py").write_text("def helper(): return 3\n")
    assert sorted(refresh_kernel_cache(root, str(cache_dir))) == written
    assert not any(p.exists() for p in written)
