"""No behaviour change (issue 21, item 8): the same seed gives the same T_f bit for bit.

The values were recorded before the package was restructured (commit f1a3681), with
``planner.plan(robot, **case, backend=backend, seed=1)`` (``workers=1`` on the Python
backend), and are compared as ``float.hex``: planar3 with order 3 and 5 (jtpd), planar3
with the TOPP timing under osc, and the UR5 and Panda defaults, on both backends.
"""

from __future__ import annotations

import pytest

import planner
from planner.sim import kernel

CASES = {  # (robot, options) -> T_f [s] as float.hex, the same on both backends
    ("planar3", (("order", 3),)): "0x1.6396a51f8fdbdp+0",
    ("planar3", (("order", 5),)): "0x1.97269b5a888c3p+0",
    # Moved deliberately (issue 23, item 3): the nested shaped search (planner.search.shaped)
    # replaced the GA for --timing topp; the GA's 1.0021788783342216 s (w 0.0304) arrived
    # at 0.987 s, this 0.9916765 s (w 0.02137) arrived at 0.979 s. Moved again (issue 23,
    # item 5): the triangular smoothing of the TOPP-RA profile; 0.9848703 s (w 0.02137)
    # arrives at 0.971 s.
    ("planar3", (("controller", "osc"), ("timing", "topp"))): "0x1.f840ed1a10ed7p-1",
    ("ur5", ()): "0x1.4cadb3a114c12p-1",
    ("panda", ()): "0x1.ea087249c8d2fp-1",
}
# Over 10 s each on a loaded 2-core machine (the python osc/topp case about 110 s).
SLOW = {("python", "ur5"), ("python", "panda"), ("python", "planar3-order=3"),
        ("python", "planar3-controller=osc-timing=topp"),
        ("compiled", "planar3-controller=osc-timing=topp")}


def _params():
    for backend in ("compiled", "python"):
        for (robot, options), pinned in CASES.items():
            case = "-".join([robot, *(f"{k}={v}" for k, v in options)])
            marks = [pytest.mark.slow] if {(backend, robot), (backend, case)} & SLOW else []
            if backend == "compiled":
                marks.append(pytest.mark.skipif(not kernel.available(),
                                                reason="compiled kernel not built"))
            name = f"{robot}-{'-'.join(f'{k}={v}' for k, v in options) or 'default'}-{backend}"
            yield pytest.param(robot, dict(options), backend, pinned, marks=marks, id=name)


@pytest.mark.parametrize(("robot", "options", "backend", "pinned"), list(_params()))
def test_t_f_is_pinned_bit_for_bit(robot, options, backend, pinned):
    extra = {"workers": 1} if backend == "python" else {}
    result = planner.plan(robot, **options, backend=backend, seed=1, **extra)
    assert result.backend == backend
    assert result.t_f.hex() == pinned
