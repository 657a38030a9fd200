"""Files in and out: input files read without blocking, atomic output files.

Input files (URDF, TOML) are opened without blocking and checked to be regular files
before a byte is read, so a named pipe or a device never hangs the run.

Output files are written to a temporary file in the same folder, then renamed. A run
that fails or is interrupted never leaves half a file and never replaces an earlier good
result with a partial one.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .exceptions import ConfigError


class InputFileError(Exception):
    """An input file cannot be read; ``kind`` says why: ``missing``, ``folder``,
    ``special`` (a device, pipe or socket), ``too large`` or ``unreadable``.

    Callers turn it into their own one-line :class:`~planner.exceptions.InputError`.
    """

    def __init__(self, kind: str, reason: str):
        super().__init__(reason)
        self.kind = kind
        self.reason = reason


def read_input_file(path: str | os.PathLike, max_bytes: int) -> bytes:
    """The bytes of a regular file, checked before any read.

    The file is opened non-blocking (opening a named pipe would otherwise wait for a
    writer) and checked with ``fstat`` on the open descriptor, so that what is read is
    what was checked.

    Args:
        path: the file.
        max_bytes: the largest size accepted, in [B].

    Raises:
        InputFileError: missing, a folder, not a regular file, too large or unreadable.
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise InputFileError("missing", "no such file; check the path") from None
    except IsADirectoryError:
        raise InputFileError("folder", "this is a folder, not a file") from None
    except OSError as exc:
        raise InputFileError("unreadable", f"cannot open it ({exc.strerror})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise InputFileError("folder", "this is a folder, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise InputFileError(
                "special", f"this is not a regular file (a {_node_kind(info.st_mode)})"
            )
        if info.st_size > max_bytes:
            raise InputFileError(
                "too large",
                f"it is {info.st_size / 2**20:.0f} MiB, beyond the limit of "
                f"{max_bytes / 2**20:.0f} MiB",
            )
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(max_bytes + 1)
    except OSError as exc:
        raise InputFileError("unreadable", f"cannot read it ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > max_bytes:  # it grew while being read
        raise InputFileError("too large", f"it is larger than {max_bytes / 2**20:.0f} MiB")
    return data


def _node_kind(mode: int) -> str:
    """What a non-regular file system node is, in words."""
    for test, word in ((stat.S_ISFIFO, "named pipe"), (stat.S_ISCHR, "character device"),
                       (stat.S_ISBLK, "block device"), (stat.S_ISSOCK, "socket")):
        if test(mode):
            return word
    return "special file"


def check_writable(path: str | os.PathLike, what: str = "output") -> Path:
    """Fail early, before any work, if ``path`` cannot be written.

    The folder is probed by creating (and removing) a temporary file in it, because
    permission bits do not tell the whole story: root may write anywhere permissions
    allow, yet not into ``/proc`` or a read-only mount.

    Raises:
        ConfigError: the folder is missing, is a file, or is not writable, or ``path``
            is a folder.
    """
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise ConfigError(f"{what} path '{p}' is a folder; give a file name")
    _check_folder(folder, what)
    return p


def check_writable_dir(path: str | os.PathLike, what: str = "output") -> Path:
    """Like :func:`check_writable` for a folder that may be created (its parent must exist)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{what} path '{p}' exists and is not a folder")
    _check_folder(p if p.exists() else (p.parent if str(p.parent) else Path(".")), what)
    return p


def _check_folder(folder: Path, what: str) -> None:
    if not folder.is_dir():
        if folder.exists():
            raise ConfigError(
                f"{what} folder '{folder}' is a file, not a folder; choose another path"
            )
        ancestor = next((a for a in folder.parents if a.exists()), None)
        if ancestor is not None and not ancestor.is_dir():
            raise ConfigError(
                f"{what} folder '{folder}' cannot exist: '{ancestor}' is a file, not a folder"
            )
        raise ConfigError(f"{what} folder '{folder}' does not exist; create it first")
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-test.", dir=str(folder))
    except OSError as exc:
        raise ConfigError(
            f"{what} folder '{folder}' is not writable: creating a file there fails "
            f"({exc.strerror}); choose another path"
        ) from None
    os.close(fd)
    os.unlink(probe)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    On any exception (including KeyboardInterrupt) the temporary file is removed and
    ``path`` is left as it was.

    Raises:
        ConfigError: the temporary file cannot be created, written or renamed (folder
            gone, read-only, disk full); ``path`` is left as it was.
    """
    target = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(
            prefix=f".{target.name}.",
            suffix=suffix if suffix is not None else target.suffix + ".tmp",
            dir=str(target.parent) if str(target.parent) else ".",
        )
    except OSError as exc:
        raise _write_error(target, exc) from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        mode = 0o666 & ~_umask()
        os.chmod(tmp_path, mode)
        os.replace(tmp_path, target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        if isinstance(exc, OSError):
            raise _write_error(target, exc) from None
        raise


def _write_error(target: Path, exc: OSError) -> ConfigError:
    reason = exc.strerror or str(exc)
    return ConfigError(f"cannot write '{target}' ({reason}); it was left unchanged")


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
