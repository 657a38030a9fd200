"""Holding SIGINT and SIGTERM back for the few steps that must not be cut in two.

The commands turn SIGINT into KeyboardInterrupt and SIGTERM into
:class:`planner.cli.errors.Terminated`, which unwind the run and remove its temporary
files. A few steps must happen whole or not at all: creating a temporary file and
learning its name, renaming it onto the target, starting or stopping worker processes.
:func:`deferred` blocks both signals in the calling thread for such a step; a signal
that arrives meanwhile is delivered (and raises) as soon as the step is done.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM") if hasattr(signal, n))


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Block SIGINT and SIGTERM in this thread inside the ``with`` block.

    Processes forked inside the block start with both signals blocked (the mask is
    inherited), so they can ignore them before any could arrive.
    """
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    saved = None
    try:
        # Read the mask first: if a pending signal raises right after the blocking call,
        # ``saved`` is already known and the finally clause restores it.
        saved = signal.pthread_sigmask(signal.SIG_BLOCK, [])
        signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
        yield
    finally:
        if saved is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, saved)


def ignore_in_child() -> None:
    """In a worker process: ignore SIGINT and SIGTERM (the parent owns them: a terminal's
    Ctrl-C or a job runner's ``kill -TERM -PGID`` reaches the whole process group, the
    parent unwinds and stops its workers), then let the mask go."""
    for signum in SIGNALS:
        signal.signal(signum, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)


def die_with_parent() -> None:
    """Linux: have the kernel SIGKILL this process when its parent dies (even by
    SIGKILL), so that no worker outlives the run. Elsewhere a worker ends when its
    pipe to the parent closes."""
    import sys

    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - no libc prctl
        pass
