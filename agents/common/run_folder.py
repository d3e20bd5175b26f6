"""The run folder of ``towfish train``: what it holds, how it is written, locked and resumed.

Every file a run writes goes through :func:`atomic_path` (write a hidden temporary file in the
same folder, flush it to disk, then ``os.replace`` it onto the name), so a file under its real
name is always complete: a run killed mid-write leaves at most a ``.tmp-*`` file, which nothing
loads and the next session deletes. :class:`RunLock` (``flock`` on ``.lock``, holding the PID and
host) keeps two trainings out of one folder; the kernel drops it when its process dies, so the
lock of a killed run never blocks ``--resume``. :class:`SummaryLog` keeps ``summary.json`` up to
date while a session trains; :func:`resume_point` picks the saved state a resumed run starts from.

A model and its VecNormalize statistics are two files, so two renames: the model zip carries the
SHA-256 of the statistics saved with it (:func:`stamp_pair`), and :func:`stats_match` tells a
pair from a new model beside old statistics (a kill between the renames). Checkpoints need no
stamp: their names carry the step count, and the model zip, written last, marks them complete.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import math
import os
import re
import shutil
import socket
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from towfish_agents.common.algos import ALGOS, OFF_POLICY
from towfish_agents.common.config import ConfigError, TrainConfig, read_yaml

__all__ = [
    "LOCK_NAME",
    "RUN_DIRS",
    "RUN_FILES",
    "ResumePoint",
    "RunFolderError",
    "RunLock",
    "SummaryLog",
    "atomic_path",
    "check_output_path",
    "checkpoint_pair",
    "find_checkpoint",
    "foreign_entries",
    "is_run_folder",
    "is_temp_file",
    "prepare_new_run",
    "read_summary",
    "remove_temp_files",
    "resume_point",
    "stamp_pair",
    "stats_match",
    "write_text_atomic",
    "zip_intact",
    "zip_timesteps",
]

LOCK_NAME = ".lock"
TEMP_PREFIX = ".tmp-"
_TEMP = re.compile(r"^\.tmp-\d+-")
RUN_FILES = (
    "config.yaml",
    "final_model.zip",
    "vecnormalize.pkl",
    "best_model.zip",
    "best_vecnormalize.pkl",
    "evaluations.npz",
    "summary.json",
)
RUN_DIRS = ("checkpoints", "tb", "monitor", "pretrained", "expert_cache")
KEEP_ON_OVERWRITE = ("expert_cache",)
"""Kept by ``--overwrite``: the expert labels of ``pretrain:`` are keyed by everything they depend on
(:mod:`towfish_agents.training.experts`), stay valid for any config, and cost minutes of MPC solves each."""
_CHECKPOINT = re.compile(r"^model_(\d+)_steps\.zip$")
# SB3's loader reads only "data", "*.pth" and its text members, so this one is ignored by it.
PAIR_MEMBER = "towfish_stats.sha256"


class RunFolderError(ValueError):
    """The run folder cannot be used as asked (not a run, locked by a live training, a file...)."""


# ---------------------------------------------------------------------------------------------
@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success it replaces ``path`` in one step.

    The temporary name keeps the suffix (SB3 appends ``.zip``/``.pkl`` to names without it) and
    starts with ``.tmp-``, which no loader's pattern matches. On an exception it is deleted.
    """
    path = Path(path)
    tmp = path.with_name(f"{TEMP_PREFIX}{os.getpid()}-{path.name}")
    try:
        yield tmp
        with open(tmp, "rb+") as f:  # the data must be on disk before the name points at it
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old or the new file, never a part."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def is_temp_file(path: Path) -> bool:
    """A leftover of :func:`atomic_path` (``.tmp-<pid>-<name>``)."""
    return bool(_TEMP.match(path.name))


def remove_temp_files(run_dir: Path) -> list[Path]:
    """Delete the ``.tmp-*`` leftovers of writes that a killed process did not finish."""
    removed = []
    for folder in (run_dir, run_dir / "checkpoints"):
        for tmp in folder.iterdir() if folder.is_dir() else []:
            if not is_temp_file(tmp):
                continue
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
                removed.append(tmp)
    return removed


# ---------------------------------------------------------------------------------------------
def foreign_entries(run_dir: Path) -> list[str]:
    """Names in ``run_dir`` that ``towfish train`` does not write (empty for a pure run folder)."""
    allowed = {*RUN_FILES, *RUN_DIRS, LOCK_NAME}
    out = []
    for entry in sorted(run_dir.iterdir()):
        if is_temp_file(entry):
            continue
        if entry.name not in allowed or (entry.name in RUN_DIRS) != entry.is_dir():
            out.append(entry.name)
    return out


def is_run_folder(run_dir: Path) -> bool:
    """Whether ``run_dir`` is a folder made by ``towfish train``: a training config and only run files."""
    if not run_dir.is_dir() or not (run_dir / "config.yaml").is_file() or foreign_entries(run_dir):
        return False
    try:
        config = read_yaml(run_dir / "config.yaml")
    except (ConfigError, UnicodeDecodeError):  # not valid YAML, or a key given twice: not ours
        return False
    return isinstance(config, dict) and config.get("algo") in ALGOS and "n_timesteps" in config


def check_output_path(run_dir: Path) -> None:
    """Refuse a run folder path that is an existing file."""
    if run_dir.exists() and not run_dir.is_dir():
        raise RunFolderError(f"{run_dir} is a file, not a run folder; give a folder path as --output")


def prepare_new_run(run_dir: Path, overwrite: bool) -> None:
    """Refuse a folder that holds anything; with ``overwrite`` empty it, but only if it is a run."""
    entries = [e for e in run_dir.iterdir() if e.name != LOCK_NAME and not is_temp_file(e)]
    if not entries:
        return
    if not is_run_folder(run_dir):
        foreign = foreign_entries(run_dir) or [e.name for e in entries]
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        why = " (--overwrite only replaces a towfish run folder)" if overwrite else ""
        raise RunFolderError(
            f"{run_dir} is not empty and is not a towfish run: it holds {shown}; "
            f"nothing was changed{why}; choose another --output"
        )
    if not overwrite:
        raise RunFolderError(
            f"{run_dir} already holds a towfish run; continue it with --resume {run_dir}, "
            "or use --output ANOTHER_DIR, or --overwrite to replace it"
        )
    for entry in entries:
        if entry.name in KEEP_ON_OVERWRITE and entry.is_dir():
            continue
        shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
    remove_temp_files(run_dir)


# ---------------------------------------------------------------------------------------------
# Where a resumed run starts
_SB3_MEMBERS = frozenset({"data", "_stable_baselines3_version"})
"""Written by every SB3 ``save`` (the version after the torch files): SBX's zips pickle the policy inside ``data``
and hold no ``policy.pth``."""


def zip_intact(path: Path) -> bool:
    """An SB3 (or SBX) model zip that opens, has SB3's members and whose members pass their CRC check.

    The member check matters: SB3 stores torch's own zips (``policy.pth``) uncompressed inside,
    so a zip cut short can still open, as the inner torch archive, and pass the CRC check.
    """
    try:
        with zipfile.ZipFile(path) as z:
            return _SB3_MEMBERS <= set(z.namelist()) and z.testzip() is None
    except (zipfile.BadZipFile, OSError, EOFError):
        return False


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def stamp_pair(model_zip: str | Path, stats: str | Path) -> None:
    """Record in ``model_zip`` the SHA-256 of ``stats``, the statistics saved with it (before either is renamed)."""
    digest = _sha256(Path(stats))
    with zipfile.ZipFile(model_zip, "a") as z:
        z.writestr(PAIR_MEMBER, digest)


def stats_match(model_zip: str | Path, stats: str | Path) -> bool:
    """Whether ``stats`` is the file that was saved with ``model_zip`` (see :func:`stamp_pair`).

    A model zip without a stamp (saved by plain SB3, or before pairs were stamped) cannot be
    checked and counts as matching; an unreadable zip or missing statistics do not.
    """
    try:
        with zipfile.ZipFile(model_zip) as z:
            if PAIR_MEMBER not in z.namelist():
                return True
            expected = z.read(PAIR_MEMBER).decode(errors="replace").strip()
        return _sha256(Path(stats)) == expected
    except (zipfile.BadZipFile, OSError, EOFError):
        return False


def zip_timesteps(path: Path) -> int:
    """``num_timesteps`` stored in an SB3 model zip (its ``data`` JSON), without loading torch."""
    with zipfile.ZipFile(path) as z:
        return int(json.loads(z.read("data"))["num_timesteps"])


def checkpoint_pair(run_dir: Path, steps: int) -> tuple[Path, Path] | None:
    """The checkpoint model zip (intact) and VecNormalize statistics saved at exactly ``steps``, or None."""
    ckpt_dir = Path(run_dir) / "checkpoints"
    model, stats = ckpt_dir / f"model_{steps}_steps.zip", ckpt_dir / f"model_vecnormalize_{steps}_steps.pkl"
    return (model, stats) if stats.is_file() and model.is_file() and zip_intact(model) else None


def find_checkpoint(run_dir: Path, cfg: TrainConfig) -> tuple[int, Path]:
    """The newest complete checkpoint: (timesteps, model zip path).

    Complete means the model zip is intact and its VecNormalize statistics (with ``normalize``)
    and replay buffer (SAC, SBX) exist; the zip is written last, so it marks a finished checkpoint.
    """
    ckpt_dir = run_dir / "checkpoints"
    found = []
    for path in ckpt_dir.glob("model_*_steps.zip") if ckpt_dir.is_dir() else []:
        match = _CHECKPOINT.match(path.name)
        if not match:
            continue
        steps = int(match.group(1))
        if cfg.normalize is not None and not (ckpt_dir / f"model_vecnormalize_{steps}_steps.pkl").exists():
            continue
        if cfg.algo in OFF_POLICY and not (ckpt_dir / f"model_replay_buffer_{steps}_steps.pkl").exists():
            continue
        found.append((steps, path))
    for steps, path in sorted(found, reverse=True):
        if zip_intact(path):
            return steps, path
    raise ConfigError(
        f"{run_dir}: no complete checkpoint in {ckpt_dir} to resume from; nothing was trained that can be "
        f"kept: start it again with --overwrite (towfish train CONFIG --output {run_dir} --overwrite)"
    )


@dataclass(frozen=True)
class ResumePoint:
    """The saved state a resumed run starts from."""

    steps: int
    model: Path
    vecnormalize: Path | None
    replay_buffer: Path | None
    finished: bool  # the final model of a finished run (not a checkpoint)


def resume_point(run_dir: Path, cfg: TrainConfig) -> ResumePoint:
    """The newest saved state of ``run_dir``: the final model, or a newer complete checkpoint.

    A finished run that is extended continues from its final model (the same state as its last
    checkpoint); a checkpoint wins only when it is newer (an extension that was interrupted), or
    when the final model does not match ``vecnormalize.pkl`` (a kill between their renames; the
    checkpoint of the same step, saved just before, holds the pair).
    """
    run_dir = Path(run_dir)
    ckpt_dir = run_dir / "checkpoints"
    final = run_dir / "final_model.zip"
    final_ok = (
        final.is_file()
        and zip_intact(final)
        and (cfg.normalize is None or stats_match(final, run_dir / "vecnormalize.pkl"))
    )
    try:
        ckpt_steps, ckpt = find_checkpoint(run_dir, cfg)
    except ConfigError:
        if not final_ok:
            raise
        ckpt_steps, ckpt = -1, None
    final_steps = zip_timesteps(final) if final_ok else -1
    if final_steps >= ckpt_steps:
        buffer = ckpt_dir / f"model_replay_buffer_{final_steps}_steps.pkl"
        if cfg.algo not in OFF_POLICY or not buffer.exists():
            buffer = None
        stats = run_dir / "vecnormalize.pkl" if cfg.normalize is not None else None
        return ResumePoint(final_steps, final, stats, buffer, finished=True)
    stats = ckpt_dir / f"model_vecnormalize_{ckpt_steps}_steps.pkl" if cfg.normalize is not None else None
    buffer = ckpt_dir / f"model_replay_buffer_{ckpt_steps}_steps.pkl" if cfg.algo in OFF_POLICY else None
    return ResumePoint(ckpt_steps, ckpt, stats, buffer, finished=False)


# ---------------------------------------------------------------------------------------------
class RunLock:
    """An exclusive ``flock`` on ``RUN/.lock``; the file names the holder (PID and host).

    ``acquire`` raises :class:`RunFolderError` while another live process holds it. A lock file
    left by a killed process is not held by anyone (the kernel released it) and is taken over.
    """

    def __init__(self, run_dir: str | Path) -> None:
        self.path = Path(run_dir) / LOCK_NAME
        self._fd: int | None = None

    def acquire(self) -> RunLock:
        """Take the lock (RunFolderError naming the holder when a live process has it)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
                os.close(fd)
                raise RunFolderError(
                    f"{self.path.parent} is in use by a training that is still running ({holder}); "
                    "wait for it to finish or stop it, or choose another --output"
                ) from None
            try:  # the holder may have released and unlinked the file between our open and flock
                if os.stat(self.path).st_ino == os.fstat(fd).st_ino:
                    break
            except FileNotFoundError:
                pass
            os.close(fd)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is None:
            return
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        os.close(self._fd)  # closing drops the flock
        self._fd = None

    def __enter__(self) -> RunLock:
        return self.acquire() if self._fd is None else self

    def __exit__(self, *exc: object) -> None:
        self.release()


# ---------------------------------------------------------------------------------------------
def read_summary(run_dir: Path) -> dict[str, Any]:
    """``summary.json``, with a session that never closed (its process was killed) marked ``killed``."""
    path = run_dir / "summary.json"
    summary = json.loads(path.read_text()) if path.is_file() else {"sessions": []}
    for session in summary["sessions"]:
        if session.get("status") == "running":
            session["status"] = "killed"
            session["interrupted"] = True
    return summary


class SummaryLog:
    """``summary.json`` of a run: one entry per training session, rewritten atomically as it goes.

    A session is ``running`` while it trains (``update`` stores its progress and wall time), then
    ``finished`` or ``interrupted``; a session left ``running`` by a killed process reads back as
    ``killed``, with the progress and wall time of its last update.
    """

    def __init__(self, run_dir: str | Path, start_timesteps: int) -> None:
        self.run_dir = Path(run_dir)
        self.summary = read_summary(self.run_dir)
        self.start_timesteps = int(start_timesteps)
        self.index = len(self.summary["sessions"])

    def update(
        self,
        end_timesteps: int,
        wall_time_s: float,
        *,
        status: str = "running",
        best_mean_reward: float = -math.inf,
        last_mean_reward: float = -math.inf,
    ) -> dict[str, Any]:
        """Record this session's progress (``status`` running/finished/interrupted) and write the file."""
        if status not in ("running", "finished", "interrupted"):
            raise ValueError(f"status must be 'running', 'finished' or 'interrupted', got {status!r}")
        done = int(end_timesteps) - self.start_timesteps
        session = {
            "start_timesteps": self.start_timesteps,
            "end_timesteps": int(end_timesteps),
            "wall_time_s": round(wall_time_s, 2),
            "steps_per_s": round(done / wall_time_s, 1) if wall_time_s > 0 else None,
            "status": status,
            "interrupted": status != "finished",
        }
        sessions = self.summary["sessions"]
        sessions[self.index : self.index + 1] = [session]
        self.summary["num_timesteps"] = int(end_timesteps)
        self.summary["wall_time_s"] = round(sum(s["wall_time_s"] for s in sessions), 2)
        finite = [v for v in (best_mean_reward, last_mean_reward) if math.isfinite(v)]
        self.summary["best_mean_reward"] = float(best_mean_reward) if finite else None
        self.summary["last_mean_reward"] = float(last_mean_reward) if finite else None
        self.summary["finished"] = status == "finished"
        write_text_atomic(self.run_dir / "summary.json", json.dumps(self.summary, indent=2) + "\n")
        return self.summary
