"""The command-line contract under generated input (hypothesis): whatever the option
values and TOML documents, ``plan`` exits 0, 2 or 3, prints no traceback and at most one
error line, and leaves existing outputs untouched unless it succeeds (then the result is
whole). Values mix sensible ones with hostile ones (NaN, infinities, zero, negatives,
huge and tiny numbers, wrong types, unknown names, odd text)."""

from __future__ import annotations

import datetime
import json
import math
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.cli.plan import main
from planner.spec.options import BY_NAME
from tests.conftest import PLANAR3

GOOD = '{"earlier": "result"}\n'
# The GA stays tiny unless an example overrides it (and the budget bounds the rest).
BASE = ["--population", "3", "--generations", "1", "--elites", "1", "--quiet"]

HOSTILE = [math.nan, math.inf, -math.inf, 0.0, -1.0, 1e-300, 1e300, 1e6, -0.0]


def numbers(low: float, high: float) -> st.SearchStrategy[float]:
    return st.one_of(st.floats(low, high), st.sampled_from(HOSTILE))


def integers(low: int, high: int) -> st.SearchStrategy[int]:
    return st.one_of(st.integers(low, high), st.sampled_from([-1, 0, 2**32, 10**12]))


NAMES = st.sampled_from(["joint1", "joint2", "joint3", "tip", "link2", "world", "base_link",
                         "nope", "", "x,y", "x,y,rz", "x,y,z,rx,ry,rz", "rx", "é\u202e",
                         "a" * 300])

# Command-line values per option; each is the list of tokens after the flag.
CLI_VALUES = {
    "order": integers(3, 5).map(lambda v: [str(v)]),
    "q0": st.lists(numbers(-1.0, 1.0), max_size=4).map(lambda v: list(map(repr, v))),
    "goal": st.lists(numbers(-2.0, 2.0), max_size=4).map(lambda v: list(map(repr, v))),
    "goal_q": st.lists(numbers(-1.0, 1.0), max_size=4).map(lambda v: list(map(repr, v))),
    "v0": st.lists(numbers(-1.0, 1.0), max_size=4).map(lambda v: list(map(repr, v))),
    "kp": st.lists(numbers(1.0, 1000.0), min_size=1, max_size=3).map(
        lambda v: list(map(repr, v))),
    "kd": st.lists(numbers(1.0, 100.0), min_size=1, max_size=3).map(
        lambda v: list(map(repr, v))),
    "null_damping": numbers(0.0, 5.0).map(lambda v: [repr(v)]),
    "rate": numbers(100.0, 2000.0).map(lambda v: [repr(v)]),
    "substeps": integers(1, 3).map(lambda v: [str(v)]),
    "settle": numbers(0.0, 2.0).map(lambda v: [repr(v)]),
    "pos_tol": numbers(1e-4, 1e-1).map(lambda v: [repr(v)]),
    "t_min": numbers(0.1, 3.0).map(lambda v: [repr(v)]),
    "t_max": numbers(0.5, 5.0).map(lambda v: [repr(v)]),
    "population": integers(2, 6).map(lambda v: [str(v)]),
    "elites": integers(0, 3).map(lambda v: [str(v)]),
    "seed": integers(0, 2**32 - 1).map(lambda v: [str(v)]),
    "polish_resolution": numbers(0.0, 1e-2).map(lambda v: [repr(v)]),
    "workers": integers(1, 3).map(lambda v: [str(v)]),
    "frame": NAMES.map(lambda v: [v]),
    "base_frame": NAMES.map(lambda v: [v]),
    "components": NAMES.map(lambda v: [v]),
    "lock": st.tuples(NAMES, numbers(-1.0, 1.0)).map(lambda v: [f"{v[0]}={v[1]!r}"]),
    "limit": st.tuples(NAMES, st.sampled_from(["lower", "upper", "velocity", "effort", "x"]),
                       numbers(-5.0, 30.0)).map(lambda v: [f"{v[0]}.{v[1]}={v[2]!r}"]),
    "backend": st.sampled_from(["auto", "python", "compiled", "fast"]).map(lambda v: [v]),
    "objective": st.sampled_from(["arrival", "reference", "fastest"]).map(lambda v: [v]),
}

# TOML values of every kind, for any key.
SCALARS = st.one_of(
    st.integers(-10, 10**6), numbers(-10.0, 10.0), st.booleans(),
    st.text(max_size=12), NAMES, st.just(datetime.date(1979, 5, 27)),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(NAMES, inner, max_size=3)),
    max_leaves=6,
)
KEYS = {
    "robot": ["frame", "base_frame", "components", "lock", "package_dirs", "urdf", "name",
              "nope"],
    "task": ["order", "q0", "goal", "goal_q", "v0", "vf", "a0", "af", "start_pose"],
    "controller": ["kp", "kd", "rate", "null_damping"],
    "simulation": ["substeps", "settle", "backend"],
    "arrival": ["position", "orientation", "velocity"],
    "search": ["t_min", "t_max", "population", "generations", "elites", "seed",
               "tolerance", "polish_resolution", "stall_generations", "objective"],
    "limits": ["joint1", "joint2", "nope"],
    "extra": ["x"],
}
DOCUMENTS = st.dictionaries(
    st.sampled_from(sorted(KEYS)),
    st.dictionaries(st.sampled_from(sorted({k for ks in KEYS.values() for k in ks})), VALUES,
                    max_size=3),
    max_size=3,
)


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, datetime.date):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"


def toml_document(doc: dict) -> str:
    lines = []
    for section, table in doc.items():
        lines.append(f"[{section}]")
        lines += [f"{json.dumps(k)} = {toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def check_contract(capsys, folder, argv) -> int:
    out = folder / "out.json"
    other = folder / "keep.txt"
    out.write_text(GOOD)
    other.write_text("keep")
    code = main([*argv, "--json", str(out)])
    stdout, stderr = capsys.readouterr()
    assert code in (0, 2, 3), (argv, stderr)
    assert "Traceback" not in stderr, (argv, stderr)
    errors = [line for line in stderr.splitlines() if line.startswith("plan:")]
    assert len(errors) <= 1, (argv, stderr)
    assert len(stderr.strip().splitlines()) <= 1, (argv, stderr)  # --quiet: nothing else
    if code == 0:
        assert json.loads(out.read_text())["result"]["feasible"] is True
    else:
        assert out.read_text() == GOOD, argv
        assert stdout == "" or code == 3, (argv, stdout)
    assert other.read_text() == "keep"
    assert sorted(os.listdir(folder)) >= ["keep.txt", "out.json"]
    assert not [n for n in os.listdir(folder) if n.endswith(".tmp")], argv
    return code


SETTINGS = settings(max_examples=int(os.environ.get("CONTRACT_EXAMPLES", "60")), deadline=None,
                    derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


@SETTINGS
@given(st.dictionaries(st.sampled_from(sorted(CLI_VALUES)), st.none(), max_size=4).flatmap(
    lambda keys: st.fixed_dictionaries({k: CLI_VALUES[k] for k in keys})))
def test_generated_options_keep_the_contract(capsys, tmp_path_factory, options):
    folder = tmp_path_factory.mktemp("run")
    argv = ["--urdf", str(PLANAR3), *BASE]
    for name, tokens in options.items():
        argv += [BY_NAME[name].flag, *tokens]
    check_contract(capsys, folder, argv)


@SETTINGS
@given(DOCUMENTS)
def test_generated_toml_documents_keep_the_contract(capsys, tmp_path_factory, document):
    folder = tmp_path_factory.mktemp("run")
    config = folder / "run.toml"
    config.write_text(toml_document(document))
    check_contract(capsys, folder, ["--robot", "planar3", *BASE, "--config", str(config)])


@pytest.mark.parametrize("document", [
    {"search": {"t_max": 1e300}}, {"limits": {"joint1": 5}}, {"robot": {"lock": []}},
    {"task": {"q0": [{"a": 1}]}}, {"extra": {"x": 1}}, {"robot": {"urdf": str(PLANAR3)}},
])
def test_toml_writer_covers_hostile_documents(capsys, tmp_path, document):
    """The writer and the contract on a few fixed documents (fast feedback)."""
    config = tmp_path / "run.toml"
    config.write_text(toml_document(document))
    check_contract(capsys, tmp_path, ["--robot", "planar3", *BASE, "--config", str(config)])
