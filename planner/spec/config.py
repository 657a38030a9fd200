"""Layers of a plan specification: robot task files, TOML configuration and CLI values.

Every setting has a dotted key such as ``controller.kp``. Values are merged in this
order, later ones winning: built-in defaults (:data:`planner.spec.defaults.DEFAULTS`), the
robot's default task file (``planner/tasks/<robot>.toml``), the ``--config`` file, then
command-line options. A TOML file uses the same sections and keys (see
``docs/configuration.md``).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from planner.core import budget
from planner.core.exceptions import ConfigError, UnknownName, option
from planner.spec.defaults import DEFAULTS

PACKAGE_DIR = Path(__file__).resolve().parents[1]  # the package's folder (task files)

_SECTIONS = sorted({k.split(".")[0] for k in DEFAULTS})


def read_toml_document(path: str | Path) -> dict[str, Any]:
    """A TOML file as nested tables.

    Raises:
        ConfigError: missing or not a regular file, or bad TOML.
    """
    from planner.core.io import InputFileError, read_input_file

    p = Path(path)
    try:
        data = read_input_file(p, budget.MAX_TOML_BYTES)
    except InputFileError as exc:
        state = {
            "missing": "does not exist",
            "folder": "is not a regular file (a folder)",
            "special": exc.reason.replace("this ", "", 1),
        }.get(exc.kind, exc.reason)
        raise ConfigError(f"configuration file '{p}' {state}") from None
    from planner.core.shape import MAX_TOML_DEPTH, toml_depth_problem

    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"configuration file '{p}' is not valid TOML: {exc}") from None
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        doc = None
    where = "an array or inline table" if doc is None else toml_depth_problem(doc)
    if where is not None:
        raise ConfigError(
            f"configuration file '{p}' nests arrays or tables more than {MAX_TOML_DEPTH} "
            f"deep (at {_cut(where)}); a planner configuration is at most 3 deep, so "
            "remove the nesting"
        )
    return doc


def _cut(text: str, keep: int = 60) -> str:
    return text if len(text) <= keep else text[:keep] + "..."


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML configuration into dotted keys.

    Raises:
        ConfigError: missing file, bad TOML, or an unknown section or key.
    """
    return flatten(read_toml_document(path), str(path))


def flatten(raw: Mapping[str, Any], source: str) -> dict[str, Any]:
    """Nested TOML tables to dotted keys, checking names against :data:`DEFAULTS`."""
    from planner.spec.options import expected_type, shown_value

    out: dict[str, Any] = {}
    for section, table in raw.items():
        if section == "segment":  # [[segment]]: the segments of a sequence
            if expected_type("task.segments", table):
                raise ConfigError(f"{source}: [[segment]] must be a list of tables")
            out["task.segments"] = [dict(t) for t in table]
            continue
        if section not in _SECTIONS:
            raise UnknownName(f"section in {source}", section, _SECTIONS)
        if section == "limits":
            if not isinstance(table, Mapping):
                raise ConfigError(f"{source}: [limits] must be a table of joints")
            for joint, values in table.items():
                if expected_type("limits", {joint: values}):
                    raise ConfigError(
                        f"{source}: [limits] {joint} = {shown_value(values)}: expected a "
                        "table of QUANTITY = number (lower, upper, velocity, effort)"
                    )
            out["limits"] = {j: dict(v) for j, v in table.items()}
            continue
        if not isinstance(table, Mapping):
            raise ConfigError(f"{source}: '{section}' must be a table")
        for key, value in table.items():
            dotted = f"{section}.{key}"
            if dotted not in DEFAULTS:
                valid = [k.split(".", 1)[1] for k in DEFAULTS if k.startswith(section + ".")]
                raise UnknownName(f"key in [{section}] of {source}", key, valid)
            expected = expected_type(dotted, value)
            if expected:
                raise ConfigError(
                    f"{source}: [{section}] {key} = {shown_value(value)}: expected {expected}"
                )
            out[dotted] = _relative_to(dotted, value, source)
    return out


def _relative_to(key: str, value: Any, source: str) -> Any:
    """A scene file, or an inline obstacle's mesh file, named relative to the TOML file
    that names it."""
    base = Path(source).parent
    if key == "scene.file" and isinstance(value, str) and not Path(value).is_absolute():
        return str(base / value)
    if key == "scene.obstacle":
        out = []
        for entry in value:
            f = entry.get("file")
            if isinstance(f, str) and not Path(f).is_absolute():
                entry = {**entry, "file": str(base / f)}
            out.append(entry)
        return out
    return value


def task_file(robot_name: str) -> Path | None:
    """The default task file shipped for ``robot_name``, if any."""
    ref = PACKAGE_DIR / "tasks" / f"{robot_name}.toml"
    return Path(str(ref)) if ref.is_file() else None


_ALTERNATIVES = (("task.q0", "task.start_pose"), ("task.goal", "task.goal_q"))


def merge(*layers: Mapping[str, Any]) -> dict[str, Any]:
    """Later layers override earlier ones; ``limits`` and ``robot.lock`` merge per joint.

    A start (or goal) given one way in a later layer replaces one given the other way in an
    earlier layer: a ``--start-pose`` on the command line wins over a task file's ``q0``.
    """
    out: dict[str, Any] = {}
    for layer in layers:
        for a, b in _ALTERNATIVES:
            if layer.get(a) is not None and layer.get(b) is None:
                out.pop(b, None)
            elif layer.get(b) is not None and layer.get(a) is None:
                out.pop(a, None)
        for key, value in layer.items():
            if value is None:
                continue
            if key == "limits":
                merged = {j: dict(v) for j, v in out.get("limits", {}).items()}
                for j, v in value.items():
                    merged.setdefault(j, {}).update(v)
                out["limits"] = merged
            elif key == "robot.lock":
                out[key] = {**out.get(key, {}), **value}
            else:
                out[key] = value
    return out


def as_floats(
    value: Any, key: str, n: int | None = None, labels: Sequence[str] = ()
) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"{key} = {value!r} must be a list of numbers") from None
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{key} = {arr.tolist()} must be finite numbers")
    if n is not None and arr.size != n:
        named = f" ({', '.join(labels)})" if labels else ""
        raise ConfigError(f"{key} needs {n} values{named}, got {arr.size}")
    return arr


_INT64 = 2**63 - 1


def as_number(spec: Mapping[str, Any], key: str, kind: type = float) -> Any:
    value = spec[key]
    name = _option_of(key)
    try:
        x = kind(value)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name} = {_short(value)} is not a number") from None
    # NaN passes here: each setting's own check rejects it and names the valid range.
    if kind is int and not isinstance(value, int) and float(value) != x:
        raise ConfigError(f"{name} = {_short(value)} must be an integer")
    if kind is int and abs(x) > _INT64:
        raise ConfigError(
            f"{name} = {_short(value)} is beyond the 64-bit integer range (at most "
            f"{_INT64}); give a smaller value"
        )
    return x


def _option_of(key: str) -> str:
    """The option (shown as its flag or keyword) of a specification key, else the key."""
    from planner.spec.options import OPTIONS

    return next((option(o.name) for o in OPTIONS if o.key == key), key)


def _short(value: Any) -> str:
    return _cut(repr(value), 40)


def locked_values(spec: Mapping[str, Any]) -> dict[str, float]:
    """The ``robot.lock`` values in [rad] or [m], checked finite.

    Raises:
        ConfigError: a value that is not a finite number.
    """
    out = {}
    for joint, value in spec.get("robot.lock", {}).items():
        try:
            x = float(value)
        except (TypeError, ValueError):
            x = math.nan
        if not math.isfinite(x):
            raise ConfigError(
                f"{option('lock', f'{joint}=VALUE')}: {value!r} must be a finite number [rad or m]"
            )
        out[joint] = x
    return out
