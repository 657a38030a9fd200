"""Files in and out: input files read without blocking, atomic output files.

Input files (URDF, TOML) are opened without blocking and checked to be regular files
before a byte is read, so a named pipe or a device never hangs the run.

Output files are written to a temporary file in the same folder, then renamed. A run
that fails or is interrupted never leaves half a file and never replaces an earlier good
result with a partial one.
"""

from __future__ import annotations

import contextlib
import errno
import fnmatch
import os
import re
import stat
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

from planner.core import signals
from planner.core.exceptions import ConfigError


class InputFileError(Exception):
    """An input file cannot be read; ``kind`` says why: ``missing``, ``folder``,
    ``special`` (a device, pipe or socket), ``too large`` or ``unreadable``.

    Callers turn it into their own one-line :class:`~planner.core.exceptions.InputError`.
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


NAME_MAX = 255  # bytes of a file name, where os.pathconf cannot tell
PATH_MAX = 4096  # bytes of a path, where os.pathconf cannot tell
STALE_GRACE = 10.0  # [s] a temporary file of a dead process is stale after this age
STALE_AGE = 3600.0  # [s] any temporary file of ours is stale after this age
_RANDOM = 8  # characters tempfile adds to a name
_SUFFIX_KEEP = 16  # characters of the target's suffix kept in its temporary name


def check_writable(path: str | os.PathLike, what: str = "output") -> Path:
    """Fail early, before any work, if ``path`` cannot be written.

    The target must be absent or a regular file; a symbolic link is refused (an output
    never replaces what the user did not name: a link to a system file would have it
    overwritten). A device, pipe or socket is refused: the atomic rename would
    replace the node itself. The name and the whole path must fit the file system, and so
    must the temporary name used while writing. The folder is probed by creating (and
    removing) a temporary file in it, because permission bits do not tell the whole
    story: root may write anywhere permissions allow, yet not into ``/proc`` or a
    read-only mount.

    Raises:
        ConfigError: the folder is missing, is a file, or is not writable; ``path`` is a
            folder, a symbolic link or not a regular file; the name or path is too long.
    """
    if not os.fspath(path):
        raise ConfigError(f"{what} needs a file name")
    p = Path(path)
    refuse_link(p, what)
    target = resolve_target(p, what)
    kind = _node(target, what)
    if kind == "folder":
        raise ConfigError(f"{what} path '{p}' is a folder; give a file name")
    if kind not in (None, "regular file"):
        raise ConfigError(
            f"{what} path '{p}' is a {kind}, not a regular file; writing would replace it, "
            "so give the name of a regular file"
        )
    folder = target.parent if str(target.parent) else Path(".")
    _check_folder(folder, what)
    _check_length(target, what, len(os.fsencode(_temp_name(target, folder, "X" * _RANDOM))))
    return p


def check_writable_dir(path: str | os.PathLike, what: str = "output") -> Path:
    """Like :func:`check_writable` for a folder that may be created (its parent must exist).

    Raises:
        ConfigError: ``path`` exists and is not a folder, its name is too long, or the
            folder it goes into cannot be written.
    """
    if not os.fspath(path):
        raise ConfigError(f"{what} needs a folder name")
    p = Path(path)
    refuse_link(p, what)
    kind = _node(p, what)
    if kind is not None and kind != "folder":
        raise ConfigError(f"{what} path '{p}' is a {kind}, not a folder; give a folder")
    folder = p if kind == "folder" else (p.parent if str(p.parent) else Path("."))
    _check_folder(folder, what)
    if kind is None:
        _check_length(p, what, len(os.fsencode(p.name)))
    return p


def check_outputs(
    files: Mapping[str, str | os.PathLike | None],
    folders: Mapping[str, str | os.PathLike | None] = {},  # noqa: B006 - read only
    folder_files: Sequence[str] = (),
    inputs: Mapping[str, str | os.PathLike | None] = {},  # noqa: B006 - read only
) -> None:
    """Check every output of a run before any work: each on its own
    (:func:`check_writable`, :func:`check_writable_dir`), and against each other and
    the inputs, so that no output overwrites another one or an input file.

    Args:
        files: option (``--json``) to output file; None entries are skipped.
        folders: option (``--plots``) to output folder.
        folder_files: glob patterns of the files written into the folders.
        inputs: option (``--config``) to input file, never to be overwritten.

    Raises:
        ConfigError: an output cannot be written, two outputs collide, or an output is
            an input.
    """
    given_files = {k: v for k, v in files.items() if v is not None}
    given_folders = {k: v for k, v in folders.items() if v is not None}
    for what, path in given_files.items():
        check_writable(path, what)
    for what, path in given_folders.items():
        check_writable_dir(path, what)
    names = list(given_files.items())
    for i, (a, pa) in enumerate(names):
        for b, pb in names[i + 1 :]:
            if same_file(resolve_target(pa), resolve_target(pb)):
                raise ConfigError(
                    f"{a} and {b} both write '{pa}'; the second would replace the first, "
                    "so give each output its own path"
                )
    for a, pa in given_files.items():
        target = resolve_target(pa)
        for b, folder in given_folders.items():
            if same_file(target, folder):
                raise ConfigError(
                    f"{a} '{pa}' is also the {b} folder; give the file another path"
                )
            if same_file(target.parent if str(target.parent) else ".", folder) and any(
                fnmatch.fnmatchcase(target.name, g) for g in folder_files
            ):
                raise ConfigError(
                    f"{a} '{pa}' is also a file that {b} writes into '{folder}'; give it "
                    "another name"
                )
        for b, source in inputs.items():
            if source is not None and same_file(target, source):
                raise ConfigError(
                    f"{a} '{pa}' is the {b} file; writing the result would replace it, so "
                    "give another path"
                )
    for a, folder in given_folders.items():
        for b, source in inputs.items():
            if source is not None and same_file(folder, source):
                raise ConfigError(f"{a} '{folder}' is the {b} file; give a folder")


def refuse_link(path: str | os.PathLike, what: str = "output") -> None:
    """Refuse an output path that is a symbolic link (its last part; a folder above it
    may be one): writing through it would replace a file the user did not name.

    Raises:
        ConfigError: ``path`` is a symbolic link.
    """
    try:
        is_link = stat.S_ISLNK(os.lstat(path).st_mode)
    except OSError:
        return  # absent, or a name too long: the checks that follow say so
    if is_link:
        raise ConfigError(
            f"{what} {os.fspath(path)} is a symbolic link; give the target path or "
            "remove the link"
        )


def resolve_target(path: str | os.PathLike, what: str = "output") -> Path:
    """The file an output path writes: ``path`` itself, or the file a symbolic link at
    ``path`` points to (so that the link survives the atomic rename).

    Raises:
        ConfigError: a loop of symbolic links.
    """
    p = Path(path)
    try:
        if not stat.S_ISLNK(os.lstat(p).st_mode):
            return p
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise _too_long(what, p, exc) from None
        return p  # absent, or below a file: the checks that follow say so
    try:
        return Path(os.path.realpath(p, strict=False))
    except (OSError, RuntimeError, ValueError) as exc:
        raise ConfigError(f"{what} path '{_cut(str(p))}' cannot be resolved ({exc})") from None


def _too_long(what: str, path: Path, exc: OSError) -> ConfigError:
    return ConfigError(
        f"{what} path '{_cut(str(path))}' is too long for the file system "
        f"({exc.strerror}); choose a shorter one"
    )


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether two paths name the same file (after symbolic links; hard links too)."""
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        pass
    try:
        return os.path.realpath(a) == os.path.realpath(b)
    except (OSError, ValueError):
        return False


def _node(path: Path, what: str) -> str | None:
    """What ``path`` is (after symbolic links): None if absent, "folder", "regular file",
    or a special node ("named pipe", "character device", ...)."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return None
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise _too_long(what, path, exc) from None
        if exc.errno == errno.ENOTDIR:
            return None  # _check_folder says which part is a file
        raise ConfigError(f"{what} path '{path}' cannot be examined ({exc.strerror})") from None
    if stat.S_ISDIR(mode):
        return "folder"
    if stat.S_ISREG(mode):
        return "regular file"
    return _node_kind(mode)


def _limit(folder: Path, name: str, default: int) -> int:
    try:
        value = os.pathconf(folder, name)
    except (OSError, ValueError, AttributeError):
        return default
    return value if value and value > 0 else default


def _check_length(target: Path, what: str, temp_name_bytes: int) -> None:
    """The name and the path of ``target`` and of its temporary file must fit."""
    folder = target.parent if str(target.parent) else Path(".")
    name_max = _limit(folder, "PC_NAME_MAX", NAME_MAX)
    path_max = _limit(folder, "PC_PATH_MAX", PATH_MAX)
    name = len(os.fsencode(target.name))
    if name > name_max:
        raise ConfigError(
            f"{what} file name '{_cut(target.name)}' is {name} bytes long, beyond the "
            f"{name_max} bytes a name may have on this file system; choose a shorter name"
        )
    longest = len(os.fsencode(str(folder))) + 1 + max(name, temp_name_bytes)
    if longest >= path_max:
        raise ConfigError(
            f"{what} path '{_cut(str(target))}' is too long: with its temporary file it "
            f"needs {longest} bytes, beyond the {path_max - 1} a path may have; choose a "
            "shorter one"
        )


def _cut(text: str, keep: int = 60) -> str:
    return text if len(text) <= keep else text[: keep - 3] + "..."


def _temp_parts(target: Path, folder: Path, suffix: str | None = None) -> tuple[str, str]:
    """Prefix and suffix of ``target``'s temporary file: ``.NAME.PID.`` and
    ``SUFFIX.tmp``, with NAME shortened so that the whole name fits the file system."""
    suffix = suffix if suffix is not None else target.suffix[:_SUFFIX_KEEP] + ".tmp"
    head = f".{os.getpid()}."
    # Room for the name with the widest PID, so that every run shortens it alike.
    widest = len(os.fsencode(f".{'9' * 10}." + suffix)) + 1 + _RANDOM
    room = _limit(folder, "PC_NAME_MAX", NAME_MAX) - widest
    name = os.fsencode(target.name)[: max(room, 1)].decode("utf-8", "ignore") or "out"
    return f".{name}{head}", suffix


def _temp_name(target: Path, folder: Path, middle: str) -> str:
    prefix, suffix = _temp_parts(target, folder)
    return prefix + middle + suffix


def remove_stale_temporaries(target: str | os.PathLike) -> list[Path]:
    """Remove temporary files that an earlier run writing ``target`` left behind (it was
    killed with SIGKILL, or the machine stopped, in the middle of a write).

    A temporary file ``.NAME.PID.XXXXXXXX.SUFFIX.tmp`` is stale when process PID no
    longer runs and the file is older than :data:`STALE_GRACE`, or when it is older than
    :data:`STALE_AGE` whatever its PID (the form without a PID, of earlier versions, only
    then). Only regular files are removed; files of a live writer are left alone.

    Returns:
        The files removed.
    """
    target = Path(target)
    folder = target.parent if str(target.parent) else Path(".")
    prefix, suffix = _temp_parts(target, folder)
    name = prefix[: prefix.rindex(f".{os.getpid()}.") + 1]  # ".NAME."
    pattern = re.compile(
        re.escape(name) + r"(?:(?P<pid>\d+)\.)?[A-Za-z0-9_]{" + str(_RANDOM) + "}"
        + re.escape(suffix)
    )
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        match = pattern.fullmatch(entry.name)
        if match is None:
            continue
        try:
            info = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if not stat.S_ISREG(info.st_mode):
            continue
        age = now - info.st_mtime
        pid = match.group("pid")
        if pid is not None and int(pid) == os.getpid():
            continue
        dead = pid is not None and not _alive(int(pid))
        if (dead and age > STALE_GRACE) or age > STALE_AGE:
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # exists under another user, or cannot be asked: leave its file alone
    return True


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

    A symbolic link at ``path`` is refused (:func:`refuse_link`); one that appears
    during the write is replaced itself by the rename, never written through. Stale
    temporary files of earlier killed runs are removed first
    (:func:`remove_stale_temporaries`). On any exception (including KeyboardInterrupt)
    the temporary file is removed and ``path`` is left as it was.

    Raises:
        ConfigError: the temporary file cannot be created, written or renamed (folder
            gone, read-only, disk full), or ``path`` has become something other than a
            regular file; ``path`` is left as it was.
    """
    refuse_link(path)
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    remove_stale_temporaries(target)
    prefix, tmp_suffix = _temp_parts(target, folder, suffix)
    tmp_path: Path | None = None
    try:
        with signals.deferred():
            try:
                fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=tmp_suffix, dir=str(folder))
            except OSError as exc:
                raise _write_error(target, exc) from None
            tmp_path = Path(tmp)
            os.close(fd)
        yield tmp_path
        mode = 0o666 & ~_umask()
        os.chmod(tmp_path, mode)
        with signals.deferred():
            kind = _node(target, "output")
            if kind not in (None, "regular file"):
                raise ConfigError(
                    f"cannot write '{target}': it is now a {kind}, not a regular file; "
                    "it was left unchanged"
                )
            os.replace(tmp_path, target)
    except BaseException as exc:
        if tmp_path is not None:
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
