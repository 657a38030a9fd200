"""Input files never block the run: a URDF or TOML path is checked to be a regular file
before any read, huge files are parsed in one pass (linear time), and a load can be
interrupted."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from planner.cli.plan import main
from planner.core import budget
from planner.core.exceptions import EXIT_BAD_INPUT, EXIT_INTERRUPTED
from planner.core.io import InputFileError, read_input_file
from planner.model.registry import _root_name, registered_name
from tests.conftest import PLANAR3, subprocess_env

TINY = ["--population", "2", "--generations", "1", "--elites", "0", "--quiet"]


@pytest.fixture
def fifo(tmp_path):
    """A named pipe nobody writes to: opening it for reading would block forever."""
    path = tmp_path / "pipe.urdf"
    os.mkfifo(path)
    yield path
    # Release a reader stuck in open() (only if a regression blocked it).
    with contextlib.suppress(OSError):  # ENXIO: no reader waiting
        os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))


def _returns_soon(fn, *args, deadline: float = 30.0):
    """Run fn in a daemon thread; fail (instead of hanging the suite) if it blocks."""
    box: dict = {}

    def run():
        try:
            box["value"] = fn(*args)
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            box["error"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(deadline)
    assert not t.is_alive(), f"{fn.__name__} blocked on its input"
    if "error" in box:
        raise box["error"]
    return box.get("value")


def test_reading_a_pipe_does_not_block(fifo):
    with pytest.raises(InputFileError, match="named pipe") as info:
        _returns_soon(read_input_file, fifo, 1000)
    assert info.value.kind == "special"


def test_task_file_lookup_does_not_read_a_pipe(fifo):
    """registered_name used to ET.parse the file before any check: a FIFO hung forever."""
    assert _returns_soon(registered_name, str(fifo)) is None


@pytest.mark.parametrize("flag", ["--urdf", "--config", "--limits"])
def test_pipe_as_input_is_refused(capsys, fifo, flag):
    argv = [flag, str(fifo)] if flag == "--urdf" else ["--robot", "planar3", flag, str(fifo)]
    code = _returns_soon(main, [*TINY, *argv])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT
    assert err.count("\n") == 1 and "is not a regular file (a named pipe)" in err
    assert str(fifo) in err


def test_character_device_is_named(capsys):
    assert main([*TINY, "--urdf", "/dev/zero"]) == EXIT_BAD_INPUT
    assert "not a regular file (a character device)" in capsys.readouterr().err


def test_too_large_files_are_refused_before_reading(capsys, tmp_path):
    urdf = tmp_path / "huge.urdf"
    with open(urdf, "wb") as f:  # sparse: no disk used
        f.truncate(budget.MAX_URDF_BYTES + 1)
    assert main([*TINY, "--urdf", str(urdf)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "MiB, beyond the limit of 512 MiB" in err
    toml = tmp_path / "huge.toml"
    with open(toml, "wb") as f:
        f.truncate(budget.MAX_TOML_BYTES + 1)
    assert main([*TINY, "--robot", "planar3", "--config", str(toml)]) == EXIT_BAD_INPUT
    assert "beyond the limit of 16 MiB" in capsys.readouterr().err


def _with_comment(tmp_path: Path, megabytes: int, before_root: bool = False) -> Path:
    """planar3.urdf with one huge comment, the case that used to be quadratic."""
    text = PLANAR3.read_text()
    i = text.index("<robot")
    j = i if before_root else text.index(">", i) + 1
    path = tmp_path / f"comment{megabytes}.urdf"
    path.write_text(text[:j] + "<!-- " + "x" * (megabytes * 10**6) + " -->" + text[j:])
    return path


def test_root_name_stops_at_the_root_element(tmp_path):
    assert _root_name(str(_with_comment(tmp_path, 1))) == "planar3"
    assert _root_name(str(_with_comment(tmp_path, 1, before_root=True))) == "planar3"
    (tmp_path / "bad.urdf").write_text("<robot")
    assert _root_name(str(tmp_path / "bad.urdf")) is None


def test_a_huge_comment_is_parsed_in_one_pass(tmp_path):
    """A 100 MB comment took minutes (expat re-scans an unfinished token on each 64 kB
    chunk that ET.parse feeds). Now the whole file goes to expat at once. The deadline
    is generous: this checks the outcome, not the speed."""
    path = _with_comment(tmp_path, 100)
    proc = subprocess.run(
        [sys.executable, "-m", "planner", "--urdf", str(path), "--t-min", "2.5", "--t-max",
         "3", *TINY],
        capture_output=True, text=True, timeout=120, env=subprocess_env(),
    )
    assert proc.returncode == 0, proc.stderr
    assert "T_f" in proc.stdout


def test_interrupt_while_loading_a_huge_urdf(tmp_path):
    """SIGINT while the file is read and parsed: exit 130, one line."""
    path = _with_comment(tmp_path, 150)
    proc = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, planner.model.robot; print('imported', file=sys.stderr, flush=True); "
         "from planner.cli.plan import main; sys.exit(main(sys.argv[1:]))",
         "--urdf", str(path), "--generations", "500"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=subprocess_env(),
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert proc.stderr.readline() == "imported\n"
        time.sleep(0.2)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == EXIT_INTERRUPTED, err
    assert err.strip().splitlines() == ["plan: interrupted; no file was left half-written"]
