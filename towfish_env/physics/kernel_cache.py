"""numba's on-disk cache of the compiled kernels, dropped whenever any source of the package changes.

The kernels are compiled with ``cache=True``; numba keys each cached function on its own source file
only, while the kernels inline helpers from other modules (the env step inlines the physics of
:mod:`towfish_env.physics.dynamics`, the cable models, ...). After an edit or a ``git pull`` that changes
a helper's file but not the caller's, numba would load the caller compiled with the old helper: old
physics without any error. So the package keeps one digest of all its sources beside the caches; when
the digest differs, every cached kernel of the package is deleted before anything compiles, and numba
compiles afresh once.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]
STAMP = "towfish_kernel_sources.sha256"


def source_digest(root: Path = PACKAGE) -> str:
    """SHA-256 over the relative paths and bytes of every ``.py`` file under ``root``."""
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def user_cache_dirs(root: Path = PACKAGE, cache_dir: str | None = None) -> list[Path]:
    """The folders numba caches ``root``'s kernels in when ``NUMBA_CACHE_DIR`` is set: one per source
    folder, named as numba's ``UserProvidedCacheLocator`` names it (the folder's name and the SHA-1 of its
    absolute path), ``root``'s own first. Empty when no cache folder is set."""
    cache_dir = os.environ.get("NUMBA_CACHE_DIR") if cache_dir is None else cache_dir
    if not cache_dir:
        return []
    folders = [root, *sorted({p.parent for p in root.rglob("*.py")} - {root})]
    return [Path(cache_dir) / f"{d.name}_{hashlib.sha1(os.path.abspath(d).encode()).hexdigest()}" for d in folders]


def _refresh(stamp: Path, stale: list[Path], digest: str) -> list[Path]:
    try:
        if stamp.exists() and stamp.read_text().strip() == digest:
            return []
        for path in stale:
            path.unlink(missing_ok=True)
        stamp.parent.mkdir(parents=True, exist_ok=True)
        tmp = stamp.with_suffix(".tmp")
        tmp.write_text(digest + "\n")
        tmp.replace(stamp)
    except OSError:
        return []
    return stale


def refresh_kernel_cache(root: Path = PACKAGE, cache_dir: str | None = None) -> list[Path]:
    """Delete ``root``'s numba cache files (``__pycache__/*.nbi``, ``*.nbc``, and those under
    ``NUMBA_CACHE_DIR`` when it is set, or ``cache_dir``) if its sources changed since they were written (or
    no digest was recorded there); returns the deleted files. Each cache location keeps its own digest, so a
    cache folder reused across checkouts or edits is refreshed too. A read-only location is left alone."""
    digest = source_digest(root)
    deleted = _refresh(root / "__pycache__" / STAMP, list(root.rglob("__pycache__/*.nb[ic]")), digest)
    user = user_cache_dirs(root, cache_dir)
    if user:
        stale = [p for d in user if d.is_dir() for p in d.glob("*.nb[ic]")]
        deleted += _refresh(user[0] / STAMP, stale, digest)
    return deleted
