"""A results folder that one writer owns at a time and that never mixes two runs.

- :func:`folder_lock`: an exclusive lock file (``.biomech.lock``, ``flock``) per results
  folder. A second writer (another batch, an ``analyze`` into the same trial folder, an
  orphaned worker of a killed run) gets a DataError naming the holder's process id. The
  operating system releases the lock when its holder dies, so a killed run leaves no stale
  lock.
- :func:`staged_run`: a run writes into a hidden staging folder inside the results folder;
  :func:`commit` moves its files onto their final names (each rename atomic), removes the
  files of the previous run that this run did not write again (from the folder's run
  manifest, :data:`RUN_MANIFEST`), and writes the new manifest last. A run that fails or is
  killed leaves the previous run's files, ``summary.json`` included, as they were.
"""
from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import time as _time
from pathlib import Path

from biomech.errors import DataError
from biomech.io.atomic import atomic_write, remove_stale_temporaries

LOCK_FILE = ".biomech.lock"
RUN_MANIFEST = ".biomech-run.json"
STAGING_PREFIX = ".staging-"

try:
    import fcntl
except ImportError:  # Windows: no advisory locks; the lock is a no-op there
    fcntl = None


def make_folder(path, what: str = "results folder") -> Path:
    """``path`` created (with parents); DataError with the reason when it cannot be."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise DataError(f"{path}: cannot create the {what}: a file of that name exists") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot create the {what} ({exc.strerror or exc})") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise DataError(f"{path}: the {what} is not writable")
    return path


@contextlib.contextmanager
def folder_lock(folder):
    """Hold the exclusive lock of results ``folder`` (created) for the block."""
    folder = make_folder(folder)
    path = folder / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise DataError(f"{folder}: cannot create the lock file {LOCK_FILE} ({exc.strerror or exc})") from None
    try:
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.pread(fd, 200, 0).decode("utf-8", "replace").strip() or "another process"
                raise DataError(f"{folder}: this results folder is in use by another biomech run ({holder}); wait "
                                "for it to finish, stop it, or write to another folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} since {_time.strftime('%Y-%m-%d %H:%M:%S')}".encode(), 0)
        yield folder
    finally:
        os.close(fd)  # releases the flock


def _clean_stale(folder: Path) -> None:
    """Staging folders and temporary files left by killed runs (the caller holds the lock)."""
    for p in folder.glob(f"{STAGING_PREFIX}*"):
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
    remove_stale_temporaries(folder)


@contextlib.contextmanager
def staged_run(folder):
    """A fresh staging folder inside ``folder`` (which the caller has locked); removed at the
    end of the block whatever happens (after :func:`commit` it is empty)."""
    folder = Path(folder)
    _clean_stale(folder)
    stage = folder / f"{STAGING_PREFIX}{os.getpid()}-{secrets.token_hex(4)}"
    stage.mkdir()
    try:
        yield stage
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def previous_files(folder) -> list[str]:
    """The files (relative paths) the folder's last committed run wrote, from its manifest, or
    (a folder written before manifests existed) the files its ``summary.json`` lists."""
    folder = Path(folder)
    try:
        return list(json.loads((folder / RUN_MANIFEST).read_text()).get("files", []))
    except (OSError, ValueError, AttributeError):
        pass
    try:
        listed = json.loads((folder / "summary.json").read_text()).get("files", {})
    except (OSError, ValueError, AttributeError):
        return []
    out: list[str] = []

    def names(x):
        if isinstance(x, dict):
            for v in x.values():
                names(v)
        elif isinstance(x, list):
            for v in x:
                names(v)
        elif isinstance(x, str) and "/" not in x and x not in out:
            out.append(x)

    names(listed)
    return out + (["summary.json"] if out else [])


def commit(stage, folder, last: tuple = (), manifest: dict | None = None) -> list[str]:
    """Move every file of ``stage`` onto its name in ``folder`` (files named in ``last``, e.g.
    the summary, after the others), remove the previous run's files that were not written
    again, and write the run manifest (``manifest`` plus the file list). Returns the files."""
    stage, folder = Path(stage), Path(folder)
    files = sorted(str(p.relative_to(stage)) for p in stage.rglob("*") if p.is_file())
    order = [f for f in files if f not in last] + [f for f in last if f in files]
    previous = previous_files(folder)  # before the new summary replaces the old one
    for rel in order:
        dest = folder / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(stage / rel, dest)
    keep = set(files) | {RUN_MANIFEST, LOCK_FILE}
    for rel in previous:
        if rel not in keep and ".." not in Path(rel).parts and not Path(rel).is_absolute():
            with contextlib.suppress(OSError):
                (folder / rel).unlink()
    record = dict(manifest or {})
    record["files"] = files
    atomic_write(folder / RUN_MANIFEST, json.dumps(record, indent=1))
    return files


def relocate(x, old: str, new: str):
    """``x`` (JSON-like) with every string's ``old`` path prefix replaced by ``new``."""
    if isinstance(x, dict):
        return {k: relocate(v, old, new) for k, v in x.items()}
    if isinstance(x, list):
        return [relocate(v, old, new) for v in x]
    if isinstance(x, str) and old in x:
        return x.replace(old, new)
    return x
