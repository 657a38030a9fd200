"""SIGTERM and SIGINT sent to the whole process group of a ``plan`` run with workers, at
any moment, end it with 143 or 130: no stray process, no temporary file, the earlier
output intact, no traceback.

Each backend runs a loop of trials with seeded random moments, from the interpreter's
start through the imports, the plan, the workers' start and the GA. These are result
tests with a generous deadline, not timed tests: a hang fails them, a slow machine does
not. (The measured times are in docs/errors.md.)
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from planner.core.exceptions import EXIT_INTERRUPTED, EXIT_TERMINATED
from tests.conftest import PLANAR3, group_gone, subprocess_env

GOOD = '{"earlier": "result"}\n'
TRIALS = 20
DEADLINE = 30.0  # [s] for the run to end after the signal; it takes well under 2 s
# From process start: the interpreter starts (up to ~0.1 s; Python's own start-up is
# out of the planner's reach), the heavy imports run inside main() (~0.7 s), then the
# plan, the workers, and a GA of 500 generations (no stall window) that never ends on its
# own in time.
EARLIEST, LATEST = 0.3, 3.0




def _trial(folder: Path, backend: str, signum: int, delay: float) -> dict:
    out = folder / "out.json"
    out.write_text(GOOD)
    proc = subprocess.Popen(
        [sys.executable, "-m", "planner", "--urdf", str(PLANAR3), "--workers", "2",
         "--generations", "500", "--stall-generations", "1000", "--backend", backend,
         "--json", "out.json", "--quiet"],
        cwd=folder, env=subprocess_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, start_new_session=True,
        # a non-interactive shell starts jobs with SIGINT ignored; a terminal does not
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        time.sleep(delay)
        os.killpg(proc.pid, signum)
        sent = time.monotonic()
        stdout, stderr = proc.communicate(timeout=DEADLINE)
        ended = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return {"code": proc.returncode, "stdout": stdout, "stderr": stderr, "ended": ended,
            "gone": group_gone(proc.pid, 10.0, poll=0.02), "out": out.read_text(),
            "left": sorted(n for n in os.listdir(folder) if n != "out.json")}


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_group_signal_at_any_moment_with_workers(tmp_path, backend):
    rng = random.Random(15)
    ended = []
    for k in range(TRIALS):
        signum = (signal.SIGTERM, signal.SIGINT)[k % 2]
        delay = rng.uniform(EARLIEST, LATEST)
        r = _trial(tmp_path, backend, signum, delay)
        what = f"trial {k}: {signal.Signals(signum).name} after {delay:.2f} s: {r}"
        code, word = ((EXIT_TERMINATED, "terminated") if signum == signal.SIGTERM
                      else (EXIT_INTERRUPTED, "interrupted"))
        # Before the interpreter has installed its handlers the default action ends the
        # process by the signal itself, which a shell reports as the same 143 or 130.
        assert r["code"] in (code, -signum), what
        if r["code"] == code:
            assert r["stderr"].strip().splitlines() == [
                f"plan: {word}; no file was left half-written"], what
        assert "Traceback" not in r["stderr"], what
        assert r["stdout"] == "", what
        assert r["gone"], f"a process of the run outlived it; {what}"
        assert r["out"] == GOOD, what
        assert r["left"] == [], what
        ended.append(r["ended"])
    assert max(ended) < DEADLINE


@pytest.mark.slow
def test_parent_killed_takes_its_workers_along(tmp_path):
    """SIGKILL to the parent alone (no cleanup can run): the kernel ends the workers
    (PR_SET_PDEATHSIG), and the earlier result is intact."""
    out = tmp_path / "out.json"
    out.write_text(GOOD)
    proc = subprocess.Popen(
        [sys.executable, "-m", "planner", "--urdf", str(PLANAR3), "--workers", "2",
         "--generations", "500", "--stall-generations", "1000", "--backend", "python",
         "--json", "out.json", "--quiet"],
        cwd=tmp_path, env=subprocess_env(), stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL, start_new_session=True,
    )
    try:
        time.sleep(3.0)
        assert proc.poll() is None
        children = _children(proc.pid)
        assert len(children) == 2, children
        proc.kill()
        proc.wait(timeout=DEADLINE)
        assert group_gone(proc.pid, 10.0, poll=0.02), "a worker outlived its parent"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert out.read_text() == GOOD


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    if not path.exists():  # pragma: no cover - not Linux
        pytest.skip("needs /proc")
    return [int(c) for c in path.read_text().split()]


def test_completed_run_with_workers_leaves_no_process(tmp_path):
    """The normal end: the workers are asked to stop and are gone, the file complete."""
    proc = subprocess.run(
        [sys.executable, "-m", "planner", "--urdf", str(PLANAR3), "--workers", "2",
         "--population", "6", "--generations", "2", "--elites", "1", "--t-min", "2.5",
         "--t-max", "3", "--backend", "python", "--json", "out.json", "--quiet"],
        cwd=tmp_path, env=subprocess_env(), capture_output=True, text=True, timeout=120,
        start_new_session=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "out.json").read_text())["result"]["feasible"] is True
    assert sorted(os.listdir(tmp_path)) == ["out.json"]
