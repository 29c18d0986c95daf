"""Atomic file writes: a reader (or a rerun) sees the previous complete file or the new
complete file, never half of one.

Every result writer goes through :func:`atomic_write` (text or bytes) or :func:`atomic_path`
(for writers that need a path, e.g. ``ElementTree.write``): the content goes to a temporary
file in the same folder (same file system, so the rename is atomic), is flushed and
fsync'ed, then renamed onto the final name. A failure (disk full, ``ulimit -f``, an
exception in the writer, a signal) removes the temporary file and leaves the previous file
untouched.

Temporary names are ``.<name>.<pid>.<random>.tmp``: hidden, never a result's name, and
removed by :func:`remove_stale_temporaries` when a folder is reused.
"""
from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path

from biomech.errors import DataError

TMP_SUFFIX = ".tmp"


def temporary_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}{TMP_SUFFIX}")


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # not supported (some file systems, Windows): the rename is still atomic
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path, error=DataError):
    """Yield a temporary path next to ``path``; on a clean exit it is fsync'ed and renamed
    onto ``path``, on an exception it is removed (and ``path`` left as it was). An OSError
    becomes ``error`` naming the file."""
    path = Path(path)
    tmp = temporary_name(path)
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise error(f"{path}: cannot be written ({exc.strerror or exc})") from None
    except BaseException:
        _remove(tmp)
        raise
    _fsync_dir(path.parent)


def atomic_write(path, content: str | bytes, error=DataError, encoding: str = "utf-8") -> Path:
    """Write ``content`` (str as UTF-8 with newlines as given, or bytes) to ``path`` atomically."""
    path = Path(path)
    with atomic_path(path, error) as tmp:
        data = content.encode(encoding) if isinstance(content, str) else content
        with open(tmp, "wb") as fh:  # atomic_path fsyncs the file before the rename
            fh.write(data)
    return path


def _remove(p: Path) -> None:
    try:
        os.unlink(p)
    except OSError:
        pass


def remove_stale_temporaries(folder) -> int:
    """Remove temporary files of interrupted writes (``.*.tmp``) in ``folder``; returns how many."""
    n = 0
    folder = Path(folder)
    if not folder.is_dir():
        return 0
    for p in folder.glob(f".*{TMP_SUFFIX}"):
        if p.is_file():
            _remove(p)
            n += 1
    return n
