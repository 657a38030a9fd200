"""toppra, imported without its module-level imports of ``matplotlib``,
``scipy.interpolate`` and ``scipy.sparse``.

toppra imports at module level what the planner never uses: pyplot (and so the
matplotlib package) for its plotting helpers, ``scipy.interpolate`` for its spline
paths, which the planner replaces by its own
(:class:`planner.reference.spline.CubicPath`), and ``scipy.sparse`` for its ECOS solver
(the planner solves with seidel). Together about a second of start-up, most of a
``--timing topp`` plan's import time. While toppra is imported, stand-in modules take
their places: the stand-in of a module imports the real one on first use of an
attribute; that of ``scipy.interpolate`` hands out names that import the real module
when they are first called or read, so toppra's own splines still work. The stand-ins
leave ``sys.modules`` afterwards; a module already imported is used as it is.
"""

from __future__ import annotations

import importlib
import sys
import types


class _DeferredModule(types.ModuleType):
    """Stands in for a module; any attribute imports the real module (once the stand-in
    has left ``sys.modules``)."""

    def __getattr__(self, name: str):
        if name.startswith("__") or sys.modules.get(self.__name__) is self:
            raise AttributeError(name)
        return getattr(importlib.import_module(self.__name__), name)


class _DeferredName:
    """A name of a module not imported yet: imports it when called or read."""

    def __init__(self, module: str, name: str) -> None:
        self._where = (module, name)

    def _real(self):
        module, name = self._where
        return getattr(importlib.import_module(module), name)

    def __call__(self, *args, **kwargs):
        return self._real()(*args, **kwargs)

    def __getattr__(self, attr: str):
        if attr.startswith("__"):
            raise AttributeError(attr)
        return getattr(self._real(), attr)


class _DeferredNames(types.ModuleType):
    """Stands in for a module during an import: ``from M import X`` gets a deferred X."""

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        return _DeferredName(self.__name__, name)


# what toppra imports at module level and the planner does not use: its plots (pyplot
# and the matplotlib package, ~0.1 s), its splines, and the ECOS solver's sparse matrices
DEFERRED = (("matplotlib", _DeferredModule), ("matplotlib.pyplot", _DeferredModule),
            ("scipy.interpolate", _DeferredNames), ("scipy.sparse", _DeferredModule))


def _import_toppra():
    stubs = {}
    for name, kind in DEFERRED:
        if name not in sys.modules:
            stubs[name] = sys.modules[name] = kind(name)
    if "matplotlib" in stubs and "matplotlib.pyplot" in stubs:
        stubs["matplotlib"].pyplot = stubs["matplotlib.pyplot"]
    try:
        import toppra
        import toppra.algorithm
        import toppra.constraint
    finally:
        for name, stub in stubs.items():
            if sys.modules.get(name) is stub:
                del sys.modules[name]
    return toppra, toppra.algorithm, toppra.constraint


toppra, ta, tc = _import_toppra()
