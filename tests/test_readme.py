"""The README's commands run, and the numbers it quotes are what they print.

Every indented code block of README.md is preceded by a marker comment:

- ``<!-- readme: run -->``: each line is a shell command, run in a temporary folder (which
  links the checkout's ``urdf/``, ``configs/`` and ``examples/``); it must exit 0;
- ``<!-- readme: slow -->``: the same, but only with ``README_SLOW=1`` (over a minute);
- ``<!-- readme: python -->``: Python code, run the same way;
- ``<!-- readme: output -->``: what the previous command printed: every number of every
  line (except lines with ``...``, a wall time or a simulation count, which vary) must
  appear in its output as printed, i.e. within the stated rounding;
- ``<!-- readme: skip REASON -->``: not run (installing, the test command itself, a
  cluster).

A block without a marker fails the test, so a new command cannot slip in unchecked.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT

MARKER = re.compile(r"<!-- readme: (run|slow|python|output|skip)\b.*?-->")
NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")
VARYING = ("...", "wall", "simulations", "sims")


def blocks() -> list[tuple[str, list[str], int]]:
    """(marker, lines, line number) of every indented code block of the README."""
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    out, i, marker = [], 0, None
    while i < len(lines):
        m = MARKER.search(lines[i])
        if m:
            marker = m.group(1)
        if lines[i].startswith("    ") and (i == 0 or not lines[i - 1].strip()):
            start, body = i, []
            while i < len(lines) and (lines[i].startswith("    ") or not lines[i].strip()):
                body.append(lines[i][4:])
                i += 1
            while body and not body[-1].strip():
                body.pop()
            out.append((marker or "none", body, start + 1))
            marker = None
            continue
        i += 1
    return out


def _workspace(tmp_path: Path) -> Path:
    for name in ("urdf", "configs", "examples"):
        (tmp_path / name).symlink_to(ROOT / name)
    return tmp_path


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return env


def _run(kind: str, body: list[str], cwd: Path) -> str:
    if kind == "python":
        cmds = [[sys.executable, "-c", "\n".join(body)]]
    else:
        cmds = []
        for line in body:
            argv = shlex.split(line)
            if argv[0] in ("plan", "plan-compare"):
                module = "planner" if argv[0] == "plan" else "planner.cli.compare"
                argv = [sys.executable, "-m", module, *argv[1:]]
            cmds.append(argv)
    printed = []
    for argv in cmds:
        done = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=600,
                              env=_env())
        assert done.returncode == 0, f"{argv}: exit {done.returncode}\n{done.stderr}"
        printed.append(done.stdout)
    return "".join(printed)


def test_every_code_block_is_marked():
    unmarked = [(n, body[0]) for kind, body, n in blocks() if kind == "none"]
    assert not unmarked, f"README blocks without a '<!-- readme: ... -->' marker: {unmarked}"


CASES = [(kind, body, n) for kind, body, n in blocks() if kind in ("run", "slow", "python")]


@pytest.mark.slow
@pytest.mark.parametrize("kind, body, line", CASES, ids=[f"line{n}" for _, _, n in CASES])
def test_readme_commands_print_what_it_quotes(kind, body, line, tmp_path):
    if kind == "slow" and not os.environ.get("README_SLOW"):
        pytest.skip("longer than a minute; set README_SLOW=1 to run it")
    printed = _run(kind, body, _workspace(tmp_path))
    all_blocks = blocks()
    k = next(i for i, (_, _, n) in enumerate(all_blocks) if n == line)
    if k + 1 < len(all_blocks) and all_blocks[k + 1][0] == "output":
        for quoted in all_blocks[k + 1][1]:
            if any(v in quoted for v in VARYING):
                continue
            for number in NUMBER.findall(quoted):
                assert number in printed, (
                    f"README line {all_blocks[k + 1][2]}: {number!r} of {quoted.strip()!r} is "
                    f"not in what the command printed:\n{printed}"
                )
