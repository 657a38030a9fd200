"""Nothing lost: outputs are written atomically, and a failed or interrupted run leaves
neither a half-written file nor a damaged earlier result."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import planner.run
from planner.cli.plan import main
from planner.core.exceptions import EXIT_INFEASIBLE, EXIT_INTERRUPTED, EXIT_TERMINATED, ConfigError
from planner.core.io import atomic_path, atomic_write_bytes, atomic_write_text
from planner.evaluation.evaluator import Evaluator
from tests.conftest import PLANAR3, group_gone, subprocess_env

GOOD = '{"earlier": "good result"}\n'


def leftovers(folder: Path, keep: set[str]) -> list[str]:
    """Files in ``folder`` other than ``keep`` (temporary files would show up here)."""
    return sorted(p.name for p in folder.iterdir() if p.name not in keep)


# ------------------------------------------------------------------ the helpers


def test_write_text_creates_and_replaces(tmp_path):
    target = tmp_path / "out.json"
    atomic_write_text(target, "first")
    atomic_write_text(target, "second, longer text")
    assert target.read_text() == "second, longer text"
    assert leftovers(tmp_path, {"out.json"}) == []


def test_write_bytes(tmp_path):
    target = tmp_path / "fig.png"
    data = bytes(range(256)) * 10
    atomic_write_bytes(target, data)
    assert target.read_bytes() == data
    assert leftovers(tmp_path, {"fig.png"}) == []


def test_written_file_follows_the_umask(tmp_path):
    """mkstemp creates 0600 files; the result must get the usual 0666 & ~umask."""
    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "out.json", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "out.json").stat().st_mode & 0o777 == 0o644


@pytest.mark.parametrize("error", [RuntimeError("exporter bug"), KeyboardInterrupt()])
def test_failure_half_way_keeps_the_earlier_file(tmp_path, error):
    target = tmp_path / "out.json"
    target.write_text(GOOD)
    with pytest.raises(type(error)), atomic_path(target) as tmp:
        tmp.write_text('{"partial": ')
        assert tmp.parent == tmp_path and tmp.exists()
        raise error
    assert target.read_text() == GOOD
    assert leftovers(tmp_path, {"out.json"}) == []


def test_failure_half_way_creates_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt), atomic_path(tmp_path / "new.html") as tmp:
        tmp.write_text("<html>")
        raise KeyboardInterrupt
    assert leftovers(tmp_path, set()) == []


def test_interrupt_while_flushing_keeps_the_earlier_file(tmp_path, monkeypatch):
    """Ctrl-C arriving inside atomic_write_text itself (here: during fsync)."""
    target = tmp_path / "out.json"
    target.write_text(GOOD)

    def interrupted(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_text(target, '{"new": "result"}' * 1000)
    assert target.read_text() == GOOD
    assert leftovers(tmp_path, {"out.json"}) == []


def test_disk_full_is_a_one_line_error_and_keeps_the_earlier_file(tmp_path, monkeypatch):
    target = tmp_path / "out.json"
    target.write_text(GOOD)

    def full(src, dst):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(ConfigError, match="No space left on device.*left unchanged"):
        atomic_write_text(target, "new")
    assert target.read_text() == GOOD
    assert leftovers(tmp_path, {"out.json"}) == []


def test_folder_removed_during_the_run(tmp_path):
    folder = tmp_path / "results"
    with pytest.raises(ConfigError, match=r"cannot write .*out\.json"):
        atomic_write_text(folder / "out.json", "x")
    assert not folder.exists()


# ------------------------------------------------------------------ the CLI


QUICK = ["--population", "4", "--generations", "1", "--elites", "1", "--quiet"]


def test_infeasible_run_does_not_touch_the_earlier_result(tmp_path, capsys):
    out = tmp_path / "out.json"
    out.write_text(GOOD)
    code = main(["--urdf", str(PLANAR3), "--t-min", "0.2", "--t-max", "0.3", "--json",
                 str(out), *QUICK])
    assert code == EXIT_INFEASIBLE
    assert out.read_text() == GOOD
    assert leftovers(tmp_path, {"out.json"}) == []


def test_bad_input_does_not_create_the_output(tmp_path, capsys):
    code = main(["--urdf", str(PLANAR3), "--kp", "-1", "--json", str(tmp_path / "out.json")])
    assert code == 2
    assert leftovers(tmp_path, set()) == []


def test_ctrl_c_during_the_search_in_process(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out.json"
    out.write_text(GOOD)

    def interrupted_solve(plan, *args, **kwargs):
        Evaluator(plan.problem).evaluate(plan.search.t_max)  # some real work first
        raise KeyboardInterrupt

    monkeypatch.setattr(planner.run, "solve", interrupted_solve)
    code = main(["--urdf", str(PLANAR3), "--json", str(out), *QUICK])
    assert code == EXIT_INTERRUPTED
    assert capsys.readouterr().err == "plan: interrupted; no file was left half-written\n"
    assert out.read_text() == GOOD
    assert leftovers(tmp_path, {"out.json"}) == []


def test_ctrl_c_during_the_json_rename_in_process(tmp_path, capsys, monkeypatch):
    """The interrupt lands at the last moment of writing the JSON: the earlier result
    survives whole."""
    out = tmp_path / "out.json"
    out.write_text(GOOD)
    real_replace = os.replace

    def interrupted_replace(src, dst):
        if Path(dst) == out:
            raise KeyboardInterrupt
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", interrupted_replace)
    code = main(["--urdf", str(PLANAR3), "--t-min", "2.5", "--t-max", "3", "--json", str(out),
                 *QUICK])
    assert code == EXIT_INTERRUPTED
    assert out.read_text() == GOOD
    assert leftovers(tmp_path, {"out.json"}) == []


# Runs ``plan`` in a fresh interpreter and says "imported" once the heavy modules are
# loaded. From there, building the plan and reaching the GA takes well under a second
# (measured: a whole 2-individual, 1-generation run takes 0.9 s), while 500 generations
# take minutes, so a SIGINT 3 s later lands in the middle of the search.
_RUNNER = (
    "import sys; import planner.run, planner.output.result, yourdfpy; "
    "from planner.cli.plan import main; "
    "print('imported', file=sys.stderr, flush=True); sys.exit(main(sys.argv[1:]))"
)


def _start_plan(tmp_path: Path, *argv: str) -> subprocess.Popen:
    # A non-interactive shell starts background jobs with SIGINT ignored, and children
    # inherit that; restore the default so Python turns SIGINT into KeyboardInterrupt.
    # The run gets its own process group, which a terminal's Ctrl-C signals as a whole.
    return subprocess.Popen(
        [sys.executable, "-c", _RUNNER, "--urdf", str(PLANAR3), *argv],
        cwd=tmp_path,
        env=subprocess_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )




@pytest.mark.parametrize(
    "workers, whole_group, signum",
    [("1", False, signal.SIGINT), ("2", True, signal.SIGINT), ("1", False, signal.SIGTERM),
     ("2", False, signal.SIGTERM)],
    ids=["serial, SIGINT to the process", "2 workers, Ctrl-C to the process group",
         "serial, SIGTERM to the process", "2 workers, SIGTERM to the process"],
)
def test_signal_mid_run_leaves_the_earlier_result_intact(tmp_path, workers, whole_group,
                                                         signum):
    """A real process, a long GA, SIGINT or SIGTERM in the middle of the search."""
    out = tmp_path / "out.json"
    out.write_text(GOOD)
    proc = _start_plan(tmp_path, "--generations", "500", "--stall-generations", "1000",
                       "--workers", workers, "--json", "out.json")
    try:
        assert proc.stderr.readline() == "imported\n"
        time.sleep(3.0)
        assert proc.poll() is None
        if whole_group:
            os.killpg(proc.pid, signum)
        else:
            proc.send_signal(signum)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    code, word = ((EXIT_INTERRUPTED, "interrupted") if signum == signal.SIGINT
                  else (EXIT_TERMINATED, "terminated"))
    assert proc.returncode == code
    lines = [line for line in stderr.splitlines() if not line.startswith("note: ")]
    assert lines == [f"plan: {word}; no file was left half-written"]
    assert stdout == ""
    assert group_gone(proc.pid), "worker processes outlived the run"
    assert out.read_text() == GOOD
    assert leftovers(tmp_path, {"out.json"}) == []


def test_completed_run_replaces_the_earlier_result(tmp_path, capsys):
    """The other half of the contract: a good run does replace the file, whole."""
    out = tmp_path / "out.json"
    out.write_text(GOOD)
    assert main(["--urdf", str(PLANAR3), "--t-min", "2.5", "--t-max", "3", "--json", str(out),
                 *QUICK]) == 0
    data = json.loads(out.read_text())
    assert data["result"]["feasible"] is True
    assert leftovers(tmp_path, {"out.json"}) == []
