"""Defer the import of a dependency's dependency until one of its functions is called.

pymoo imports moocore (its hypervolume and IGD indicators, and with them moocore's
dataset downloader: urllib, ssl, email, platformdirs) at import time for every
algorithm, about 40 ms of a one-second ``plan``; a single-objective GA never calls it
(nor alive_progress, which pymoo's progress display imports: about 10 ms).
:func:`deferred_functions` lets pymoo import a stand-in instead: every name taken from
it is a function that imports the real module at its first call and calls through.
The stand-in is only in ``sys.modules`` while the ``with`` block runs, so any later
``import moocore`` (the user's, or pymoo's own in a module first loaded afterwards)
gets the real module.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import sys
import types
from collections.abc import Callable, Iterator
from typing import Any


class _StandIn(types.ModuleType):
    """A module whose every public attribute is a forwarding function."""

    def __getattr__(self, attr: str) -> Callable[..., Any]:
        if attr.startswith("__"):
            raise AttributeError(attr)
        name = self.__name__

        def forward(*args: Any, **kwargs: Any) -> Any:
            return getattr(importlib.import_module(name), attr)(*args, **kwargs)

        forward.__name__ = forward.__qualname__ = attr
        return forward


@contextlib.contextmanager
def deferred_functions(name: str) -> Iterator[None]:
    """While the block runs, ``from <name> import f`` gives a function that imports
    module ``name`` at its first call. Does nothing when the module is already imported
    or not installed (then the import in the block fails as it would anyway)."""
    if name in sys.modules or importlib.util.find_spec(name) is None:
        yield
        return
    sys.modules[name] = _StandIn(name)
    try:
        yield
    finally:
        if isinstance(sys.modules.get(name), _StandIn):
            del sys.modules[name]

