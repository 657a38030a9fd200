"""The shape of a structured input (XML, TOML) checked before it is walked: nesting
depth and element count within the budget (:mod:`planner.core.budget`), so that a deep
or huge document is refused with one line instead of reaching Python's recursion limit
or a memory peak of gigabytes (``docs/errors.md``)."""

from __future__ import annotations

import xml.parsers.expat
from collections.abc import Mapping
from typing import Any

from planner.core.exceptions import ConfigError

MAX_XML_DEPTH = 64
"""Nesting depth of a URDF or SRDF element tree; real ones are 4 to 6 deep."""

MAX_XML_ELEMENTS = 200_000
"""Elements of a URDF or SRDF; a 500-joint chain with meshes has about 10 000."""

MAX_TOML_DEPTH = 32
"""Nesting depth of arrays and tables in a TOML file; the planner's are 3 deep."""


class ShapeError(ConfigError):
    """A document nests too deeply or has too many elements (exit 2)."""


def check_xml(data: bytes | str, max_depth: int = MAX_XML_DEPTH,
              max_elements: int = MAX_XML_ELEMENTS) -> None:
    """Scan ``data`` with expat (no tree is built) and stop at the first element beyond
    ``max_depth`` levels or ``max_elements`` elements.

    Raises:
        ShapeError: too deep or too many elements, with the limit in the message (the
            caller adds the file name). Malformed XML is left to the caller's parser.
    """
    parser = xml.parsers.expat.ParserCreate()
    state = {"depth": 0, "count": 0}

    def start(name, attrs):
        state["depth"] += 1
        state["count"] += 1
        if state["depth"] > max_depth:
            raise ShapeError(
                f"elements are nested more than {max_depth} deep (<{name}> at line "
                f"{parser.CurrentLineNumber}); a URDF or SRDF is a few levels deep, so "
                "remove the nesting"
            )
        if state["count"] > max_elements:
            raise ShapeError(
                f"it has more than {max_elements} elements, beyond the budget; give a "
                "smaller file (a robot needs a few per link and joint)"
            )

    def end(name):
        state["depth"] -= 1

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError:
        return  # the caller's parser gives its own message


def toml_depth_problem(doc: Mapping[str, Any], max_depth: int = MAX_TOML_DEPTH) -> str | None:
    """The dotted place where ``doc`` nests deeper than ``max_depth``, or None (walked
    without recursion)."""
    stack: list[tuple[Any, int, str]] = [(doc, 1, "")]
    while stack:
        value, depth, where = stack.pop()
        if depth > max_depth:
            return where or "the top level"
        if isinstance(value, Mapping):
            items = value.items()
        elif isinstance(value, list):
            items = ((f"[{i}]", v) for i, v in enumerate(value))
        else:
            continue
        for key, child in items:
            if isinstance(child, (Mapping, list)):
                sep = "" if str(key).startswith("[") or not where else "."
                stack.append((child, depth + 1, f"{where}{sep}{key}"))
    return None
