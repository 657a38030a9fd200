"""Output targets: collisions and non-regular targets are refused before planning, names
fit with their temporary names, a missing mesh is a warning whatever its path form, and
temporary files left by a killed run are removed by the next one."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from planner.cli.plan import main
from planner.core import io
from planner.core.exceptions import EXIT_BAD_INPUT, ConfigError
from tests.conftest import PLANAR3, plan_refuses, subprocess_env

QUICK = ["--population", "4", "--generations", "2", "--elites", "1", "--t-min", "1",
         "--t-max", "3", "--quiet"]
GOOD = '{"earlier": "result"}\n'


def refused(capsys, *argv: str) -> str:
    """Run ``plan``; check exit 2, nothing planned (stdout empty), one stderr line."""
    return plan_refuses(capsys, ["--urdf", str(PLANAR3), *QUICK, *argv])


def listing(folder: Path) -> list[str]:
    return sorted(os.listdir(folder))


# ------------------------------------------------------------------ collisions


def test_json_and_html_on_one_path(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    line = refused(capsys, "--json", "x.json", "--html", "./x.json")
    assert "--json and --html both write 'x.json'" in line
    (tmp_path / "out.json").write_text(GOOD)
    (tmp_path / "link.json").symlink_to("out.json")
    assert "--html link.json is a symbolic link" in refused(
        capsys, "--json", "out.json", "--html", "link.json"
    )
    os.link(tmp_path / "out.json", tmp_path / "hard.json")
    assert "both write" in refused(capsys, "--json", "hard.json", "--html", "out.json")
    assert (tmp_path / "out.json").read_text() == GOOD


def test_output_file_and_plots_folder(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    line = refused(capsys, "--plots", "figs", "--json", "figs")
    assert "--json 'figs' is also the --plots folder" in line
    (tmp_path / "figs").mkdir()
    line = refused(capsys, "--plots", "figs", "--html",
                   "figs/planar3-quintic-joint-torques.svg")
    assert "is also a file that --plots writes into 'figs'" in line


def test_output_on_an_input_file(capsys, tmp_path):
    config = tmp_path / "task.toml"
    config.write_text("[task]\norder = 5\n")
    line = refused(capsys, "--config", str(config), "--json", str(config))
    assert "is the --config file; writing the result would replace it" in line
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(PLANAR3.read_text())
    code = main(["--urdf", str(urdf), *QUICK, "--html", str(urdf)])
    assert code == EXIT_BAD_INPUT and "is the --urdf file" in capsys.readouterr().err
    assert urdf.read_text() == PLANAR3.read_text()


# ------------------------------------------------------------------ non-regular targets


@pytest.fixture
def specials(tmp_path):
    """A named pipe, a socket and a device, each of which the rename would replace."""
    os.mkfifo(tmp_path / "pipe")
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(tmp_path / "sock"))
    yield {"pipe": tmp_path / "pipe", "sock": tmp_path / "sock", "dev": Path("/dev/null")}
    sock.close()


@pytest.mark.parametrize("flag", ["--json", "--html"])
@pytest.mark.parametrize(("node", "kind"), [("pipe", "named pipe"), ("sock", "socket"),
                                            ("dev", "character device")])
def test_special_file_targets_are_refused(capsys, specials, flag, node, kind):
    line = refused(capsys, flag, str(specials[node]))
    assert f"is a {kind}, not a regular file" in line
    assert specials["pipe"].exists() and not specials["pipe"].is_file()
    assert Path("/dev/null").is_char_device()


def test_plots_on_a_pipe_is_refused(capsys, specials):
    assert "is a named pipe, not a folder" in refused(capsys, "--plots", str(specials["pipe"]))


def test_atomic_write_never_replaces_a_special_file(specials):
    """The last line of defence, for files named only at write time (plots, compare)."""
    with pytest.raises(ConfigError, match="now a named pipe"):
        io.atomic_write_text(specials["pipe"], "x")
    assert not specials["pipe"].is_file() and specials["pipe"].exists()
    assert [n for n in listing(specials["pipe"].parent) if n.endswith(".tmp")] == []


def test_compare_refuses_a_special_file_in_its_folder(capsys, tmp_path):
    from planner.cli.compare import main as compare_main

    os.mkfifo(tmp_path / "compare.csv")
    code = compare_main(["--robots", "planar3", "--orders", "5", "--out", str(tmp_path)])
    assert code == EXIT_BAD_INPUT
    assert "is a named pipe, not a regular file" in capsys.readouterr().err


def test_symlinked_target_is_refused(tmp_path):
    """An output never writes through a link to its target (issue 27): a link to a
    system file would have it replaced."""
    (tmp_path / "real.json").write_text(GOOD)
    link = tmp_path / "out.json"
    link.symlink_to("real.json")
    for call in (io.check_writable, lambda p, *a: io.atomic_write_text(p, "new")):
        with pytest.raises(ConfigError, match="is a symbolic link; give the target path"):
            call(link, "--json")
    assert link.is_symlink() and (tmp_path / "real.json").read_text() == GOOD


def test_empty_output_name(capsys):
    assert "--json needs a file name" in refused(capsys, "--json", "")


# ------------------------------------------------------------------ name lengths


def test_longest_name_is_written_with_a_shortened_temporary_name(tmp_path):
    """255 bytes is the most a name may have; its temporary name would be longer, so it
    is shortened (and stays unique by PID and random part)."""
    target = tmp_path / ("a" * 250 + ".json")
    io.check_writable(target)
    io.atomic_write_text(target, "x")
    assert target.read_text() == "x" and listing(tmp_path) == [target.name]


def test_too_long_name_is_refused_before_planning(capsys, tmp_path):
    line = refused(capsys, "--json", str(tmp_path / ("a" * 251 + ".json")))
    assert "too long" in line
    line = refused(capsys, "--plots", str(tmp_path / ("b" * 256)))
    assert "too long" in line


def test_path_too_long_for_the_temporary_file(capsys, tmp_path):
    deep = tmp_path
    while len(os.fsencode(str(deep))) < 4096 - 300:
        deep = deep / ("d" * 200)
    deep.mkdir(parents=True)
    name = "f" * (4096 - len(os.fsencode(str(deep))) - 20) + ".json"
    assert len(os.fsencode(str(deep / name))) < 4095  # the file itself would fit
    line = refused(capsys, "--json", str(deep / name))
    assert "with its temporary file it needs" in line


# ------------------------------------------------------------------ meshes


@pytest.mark.parametrize(
    "form",
    ["/nonexistent/base.stl", "file:///nonexistent/base.stl", "file://meshes/base.stl",
     "package://no_such_package/base.stl", "meshes/base.stl", "{folder}"],
)
def test_missing_mesh_is_a_warning_whatever_its_form(capsys, caplog, tmp_path, form):
    filename = form.format(folder=tmp_path)
    box = '<geometry><box size="0.2 0.2 0.1"/></geometry>'
    text = PLANAR3.read_text()
    assert box in text
    urdf = tmp_path / "mesh.urdf"
    urdf.write_text(text.replace(box, f'<geometry><mesh filename="{filename}"/></geometry>'))
    code = main(["--urdf", str(urdf), *QUICK, "--html", str(tmp_path / "page.html")])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "error" not in err
    lines = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len(lines) == 1, lines
    # one counted warning since the ros26 merge (559907e), the first name cut to fit
    assert lines[0].startswith("warning: 1 of 1 visual meshes of planar3 were not found "
                               f"(first: '{filename[:40]}")
    assert "the page shows its visual geometry without them" in lines[0]
    assert (tmp_path / "page.html").stat().st_size > 0


# ------------------------------------------------------------------ stale temporaries


def _aged(path: Path, seconds: float) -> Path:
    t = time.time() - seconds
    os.utime(path, (t, t))
    return path


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_temporaries_are_removed_and_live_ones_kept(tmp_path):
    out = tmp_path / "out.json"
    dead = _dead_pid()
    stale = tmp_path / f".out.json.{dead}.abcd1234.json.tmp"
    stale.write_text("partial")
    _aged(stale, 60)
    old_form = tmp_path / ".out.json.k2j4h5g6.json.tmp"  # before PIDs were in the name
    old_form.write_text("partial")
    _aged(old_form, 2 * io.STALE_AGE)
    fresh = tmp_path / f".out.json.{dead}.zzzz9999.json.tmp"  # may still be renamed
    fresh.write_text("partial")
    live = tmp_path / f".out.json.{os.getppid()}.live0000.json.tmp"  # its writer runs
    live.write_text("partial")
    _aged(live, 60)
    other = tmp_path / f".other.json.{dead}.abcd1234.json.tmp"  # another target's
    other.write_text("partial")
    _aged(other, 60)
    os.mkfifo(tmp_path / f".out.json.{dead}.fifo0000.json.tmp")
    io.atomic_write_text(out, "new")
    assert out.read_text() == "new"
    left = set(listing(tmp_path))
    assert stale.name not in left and old_form.name not in left
    assert {fresh.name, live.name, other.name, f".out.json.{dead}.fifo0000.json.tmp"} <= left


def test_temporary_file_of_a_killed_run_is_removed_by_the_next(tmp_path):
    """SIGKILL in the middle of a write leaves the hidden temporary file (nothing can
    clean up); the earlier result survives, and the next run removes the leftover."""
    out = tmp_path / "out.json"
    out.write_text(GOOD)
    code = (
        "import os, signal, sys; from planner.core.io import atomic_path\n"
        "with atomic_path(sys.argv[1]) as tmp:\n"
        "    tmp.write_text('half a res')\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code, str(out)], env=subprocess_env(),
                          timeout=60)
    assert proc.returncode == -signal.SIGKILL
    (leftover,) = [tmp_path / n for n in listing(tmp_path) if n.endswith(".tmp")]
    assert out.read_text() == GOOD
    _aged(leftover, 2 * io.STALE_GRACE)
    io.atomic_write_text(out, "next run")
    assert listing(tmp_path) == ["out.json"] and out.read_text() == "next run"
