"""Shared exit-code handling of the ``plan`` and ``plan-compare`` commands.

Every failure becomes one line on stderr and a documented exit code
(``docs/errors.md``); ``--debug`` adds the Python traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import os
import signal
import sys
import traceback
import warnings
from collections.abc import Callable, Sequence
from typing import NoReturn

from planner.core.exceptions import (
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_TERMINATED,
    ConfigError,
    NoFeasiblePlan,
    PlannerError,
)


class OneLineParser(argparse.ArgumentParser):
    """Argument parser whose errors are one line and raise :class:`ConfigError` (exit 2
    through :func:`run_guarded`), instead of argparse's usage dump."""

    def error(self, message: str) -> NoReturn:
        raise ConfigError(f"{message} (see '{self.prog} --help')")


class Terminated(BaseException):
    """SIGTERM arrived: unwind like Ctrl-C, so that no temporary file is left behind."""


@contextlib.contextmanager
def _signals_unwind(received: list[int]):
    """While the command runs, SIGTERM raises :class:`Terminated` and SIGINT raises
    KeyboardInterrupt in the main thread, and each records its arrival in ``received``:
    a library that turns the exception into another one (NumPy makes an ImportError of
    a Ctrl-C during its import) still ends the run as interrupted. A SIGINT that is
    ignored (a background job of a non-interactive shell) stays ignored. Worker
    processes ignore both (:mod:`planner.search.parallel`)."""

    def on_term(signum, frame):
        received.append(signum)
        raise Terminated

    def on_int(signum, frame):
        received.append(signum)
        raise KeyboardInterrupt

    try:
        previous_term = signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not the main thread: leave the signals alone
        yield
        return
    previous_int = signal.getsignal(signal.SIGINT)
    if previous_int is signal.default_int_handler:
        signal.signal(signal.SIGINT, on_int)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous_term)
        if previous_int is signal.default_int_handler:
            signal.signal(signal.SIGINT, previous_int)


def run_guarded(prog: str, run: Callable[[list[str]], int], argv: Sequence[str] | None) -> int:
    """Call ``run(argv)`` and turn every exception into a message and an exit code.

    With ``argv`` None (the process's own command line, which exits next) the objects
    left are frozen out of the garbage collector (:func:`gc.freeze`) at the end: the
    interpreter's collections at exit would walk them all, about 60 ms after a plan.
    """
    if argv is None:
        try:
            return _run_guarded(prog, run, sys.argv[1:])
        finally:
            gc.freeze()
    return _run_guarded(prog, run, argv)


def _run_guarded(prog: str, run: Callable[[list[str]], int], argv: Sequence[str]) -> int:
    argv = list(argv)
    debug = "--debug" in argv
    received: list[int] = []
    try:
        with _signals_unwind(received), warnings.catch_warnings():
            # No warning text before the one-line error (NumPy's RuntimeWarnings on
            # absurd values, say); --debug shows each warning (once per place).
            warnings.simplefilter("default" if debug else "ignore")
            return run(argv)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; no file was left half-written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Terminated:
        print(f"{prog}: terminated; no file was left half-written", file=sys.stderr)
        return EXIT_TERMINATED
    except PlannerError as exc:
        if debug:
            traceback.print_exc()
        prefix = "" if isinstance(exc, NoFeasiblePlan) else "error: "
        print(f"{prog}: {prefix}{exc.cli_message()}", file=sys.stderr)
        return exc.exit_code
    except Exception as exc:  # noqa: BLE001 - last line of defence for users
        if debug:
            traceback.print_exc()
        if received:  # an interrupt that a library turned into another exception
            terminated = received[-1] == signal.SIGTERM
            word = "terminated" if terminated else "interrupted"
            print(f"{prog}: {word}; no file was left half-written", file=sys.stderr)
            return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
        print(
            f"{prog}: internal error: {type(exc).__name__}: {exc} (rerun with --debug for "
            "the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


def print_stdout(text: str, end: str = "\n") -> None:
    """Print to stdout; if the reader has gone (``plan ... | head``), carry on (the
    output files are still written) instead of dying on a broken pipe.

    Raises:
        ConfigError: stdout cannot be written otherwise (a full device, ``exec
            1>/dev/full``; an I/O error): exit 2 naming standard output.
    """
    try:
        print(text, end=end, flush=True)
    except BrokenPipeError:
        _stdout_to_devnull()
    except OSError as exc:
        _stdout_to_devnull()  # the interpreter's own flush at exit must not fail again
        raise ConfigError(
            f"cannot write the result to standard output ({exc.strerror or exc}); free "
            "space on its device or redirect it to another file"
        ) from None


def _stdout_to_devnull() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout closed or not a file
        pass
