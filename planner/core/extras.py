"""Optional parts of the planner and the pip extra that installs each.

The core (build, search, JSON, plots, trajectory export) needs none of them; the HTML
export needs meshcat (``cl-planner[html]``, with pycollada for multi-colour Collada
meshes) and a dask cluster needs dask.distributed (``cl-planner[dask]``). A feature that
needs a missing one fails with one line naming the extra (exit 2 on the command line).
"""

from __future__ import annotations

import importlib
import warnings

from planner.core.exceptions import ConfigError, option

# feature (a keyword/flag name) -> (module imported, package named, extra)
NEEDS = {
    "html": ("meshcat", "meshcat", "html"),
    "scheduler": ("distributed", "dask", "dask"),
}


class MissingExtra(ConfigError):
    """A feature needs an optional dependency that is not installed.

    Attributes:
        feature: the option that needs it (``html``, ``scheduler``).
        extra: the pip extra that installs it.
    """

    def __init__(self, feature: str, package: str, extra: str):
        self.feature, self.package, self.extra = feature, package, extra
        super().__init__(f"{option(feature)} needs {package}: pip install 'cl-planner[{extra}]'")


def require(feature: str) -> None:
    """Raise :class:`MissingExtra` unless the optional dependency of ``feature`` imports."""
    module, package, extra = NEEDS[feature]
    try:
        with warnings.catch_warnings():
            # meshcat 0.3.2 imports its server module, which uses a deprecated pyzmq API.
            warnings.simplefilter("ignore", DeprecationWarning)
            importlib.import_module(module)
    except ImportError:
        raise MissingExtra(feature, package, extra) from None
