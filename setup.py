"""Builds the optional compiled rollout kernel, planner/sim/kernel/rollout.cpp.

Everything else about the package is in pyproject.toml. The kernel needs a C++17
compiler, Python's headers and the Pinocchio, Boost and Eigen headers of the cmeel
wheels (``pin`` and ``cmeel-eigen``, build requirements in pyproject.toml). It is
optional: when any of that is missing, or PLANNER_NO_KERNEL is set, the install still
succeeds and the planner simulates with its Python path (planner/sim/kernel/__init__.py).
Building it takes about 2 minutes and 4 GB of memory (one file, heavy templates).

The project's own robot descriptions stay in ``urdf/`` at the top level; the build
copies them into the package (``planner/data/``, found by planner/robots.py), so a
wheel ships them. An editable install reads them from the checkout instead.
"""

import os
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_py import build_py

URDF_DIR = Path("urdf")
PACKAGED_URDF_DIR = Path("planner") / "data"


class BuildPyWithURDF(build_py):
    """build_py that also copies ``urdf/*.urdf`` into the built package."""

    def _urdf_targets(self) -> list[tuple[str, str]]:
        sources = sorted(URDF_DIR.glob("*.urdf"))
        if not sources:
            raise FileNotFoundError(f"no URDF files in {URDF_DIR.resolve()}")
        target = Path(self.build_lib) / PACKAGED_URDF_DIR
        return [(str(src), str(target / src.name)) for src in sources]

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        for src, dst in self._urdf_targets():
            self.mkpath(str(Path(dst).parent))
            self.copy_file(src, dst)

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        outputs = super().get_outputs(include_bytecode)
        if getattr(self, "editable_mode", False):
            return outputs
        return outputs + [dst for _, dst in self._urdf_targets()]


def cmeel_prefix() -> Path | None:
    """The cmeel.prefix folder that holds include/pinocchio and include/eigen3."""
    for entry in sys.path:
        prefix = Path(entry) / "cmeel.prefix"
        if (prefix / "include" / "pinocchio").is_dir() and (prefix / "include" / "eigen3").is_dir():
            return prefix
    return None


def kernel_extensions() -> list[Extension]:
    prefix = cmeel_prefix()
    if os.environ.get("PLANNER_NO_KERNEL") or prefix is None:
        print("planner: not building the compiled rollout kernel", file=sys.stderr)
        return []
    return [
        Extension(
            "planner.sim.kernel._rollout",
            sources=["planner/sim/kernel/rollout.cpp"],
            depends=["planner/sim/kernel/chain.hpp"],
            include_dirs=[str(prefix / "include"), str(prefix / "include" / "eigen3")],
            define_macros=[
                # as Pinocchio's own CMake targets (lib/cmake/pinocchio)
                ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
                ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
                ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
                ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
                ("NDEBUG", None),
            ],
            extra_compile_args=["-std=c++17", "-O3", "-g0", "-Wno-deprecated-declarations"],
            language="c++",
            optional=True,
        )
    ]


setup(ext_modules=kernel_extensions(), cmdclass={"build_py": BuildPyWithURDF})
