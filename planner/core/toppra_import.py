"""toppra, imported without its module-level import of ``matplotlib.pyplot``.

toppra imports pyplot at module level for its plotting helpers, which the planner never
calls, and pyplot costs about a second of start-up (a third of a ``--timing topp``
plan). While toppra is imported, a stand-in module takes pyplot's place; it imports the
real one on first use, and is removed from ``sys.modules`` afterwards.
"""

from __future__ import annotations

import importlib
import sys
import types


class _DeferredPyplot(types.ModuleType):
    """Stands in for ``matplotlib.pyplot``; any attribute imports the real module."""

    def __getattr__(self, name: str):
        return getattr(importlib.import_module("matplotlib.pyplot"), name)


def _import_toppra():
    stub = None
    if "matplotlib.pyplot" not in sys.modules:
        stub = sys.modules["matplotlib.pyplot"] = _DeferredPyplot("matplotlib.pyplot")
    try:
        import toppra
        import toppra.algorithm
        import toppra.constraint
    finally:
        if stub is not None and sys.modules.get("matplotlib.pyplot") is stub:
            del sys.modules["matplotlib.pyplot"]
    return toppra, toppra.algorithm, toppra.constraint


toppra, ta, tc = _import_toppra()
