"""Atomic output files: write to a temporary file in the same folder, then rename.

A run that fails or is interrupted never leaves half a file and never replaces an
earlier good result with a partial one.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .exceptions import ConfigError


def check_writable(path: str | os.PathLike, what: str = "output") -> Path:
    """Fail early, before any work, if ``path`` cannot be written.

    Raises:
        ConfigError: the folder is missing or read-only, or ``path`` is a folder.
    """
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise ConfigError(f"{what} path '{p}' is a folder; give a file name")
    if not folder.is_dir():
        raise ConfigError(f"{what} folder '{folder}' does not exist; create it first")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} folder '{folder}' is not writable; choose another path")
    return p


def check_writable_dir(path: str | os.PathLike, what: str = "output") -> Path:
    """Like :func:`check_writable` for a folder that may be created (its parent must exist)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{what} path '{p}' exists and is not a folder")
    parent = p if p.exists() else (p.parent if str(p.parent) else Path("."))
    if not parent.is_dir():
        raise ConfigError(f"{what} folder '{parent}' does not exist; create it first")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} folder '{parent}' is not writable; choose another path")
    return p


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    On any exception (including KeyboardInterrupt) the temporary file is removed and
    ``path`` is left as it was.
    """
    target = Path(path)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{target.name}.",
        suffix=suffix if suffix is not None else target.suffix + ".tmp",
        dir=str(target.parent) if str(target.parent) else ".",
    )
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        mode = 0o666 & ~_umask()
        os.chmod(tmp_path, mode)
        os.replace(tmp_path, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
