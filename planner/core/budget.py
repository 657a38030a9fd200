"""Resource budget of a plan, checked before anything is allocated or simulated.

A careless value (``--t-max 1e6``, ``--rate 1e9``, ``--population 100000``) would
otherwise ask for tens of GB and fail after a long wait with a MemoryError. The
estimate below is made from the options alone, in microseconds, and a plan beyond one
of the documented limits is refused with exit 2 (``docs/errors.md``, "Resource
budget"):

- :data:`MAX_TICKS` controller ticks per simulation: ``(t_max + settle) * rate``;
- :data:`MAX_STEPS` integrator steps per simulation: ticks times ``substeps``;
- :data:`MAX_SERIES_BYTES` of time series for one generation: every individual of a
  generation is simulated at once (lockstep), and each holds its reference and its
  joint series at every tick.

The GA's duplicate test no longer builds a population-by-population matrix
(:class:`planner.search.ga.NumpyDuplicateElimination` sorts instead), so the population
costs memory only through the series.
"""

from __future__ import annotations

import math
import os

from planner.core.exceptions import ConfigError, SearchSettingError, option

MAX_TICKS = 10**7
"""Controller ticks of one simulation (T_f = t_max plus the settle time): 10^7 is
2.8 hours of motion at 1 kHz, and about a minute of computing per simulation."""

MAX_STEPS = 10**8
"""Integrator steps of one simulation (ticks times substeps)."""

MAX_SERIES_BYTES = 2 * 1024**3
"""Time series of one generation, in [B] (2 GiB)."""

MAX_URDF_BYTES = 512 * 1024**2
"""Size of a URDF file, in [B]. Real URDFs are kilobytes (meshes are separate files);
one of 512 MiB is parsed in a few seconds."""

MAX_MESH_BYTES = 256 * 1024**2
"""Size of one mesh file read for ``--html``, in [B]; UR5's largest is 1.5 MB."""

MAX_OUTPUT_BYTES = 256 * 1024**2
"""Estimated size of one ``--json`` or ``--trajectory`` file, in [B] (256 MiB): a JSON of
327 MB took a 3 GB peak to write."""

MAX_TOML_BYTES = 16 * 1024**2
"""Size of a TOML configuration or limits file, in [B]."""

MAX_MODEL_DOF = 256
"""Degrees of freedom of a whole URDF: a 500-joint chain took 62 s and 12 GB before any
message."""

MAX_PLANNED_DOF = 64
"""Degrees of freedom left to plan after locking and chain selection (a 200-joint chain
ran past 60 s)."""

MIN_MOTION_TICKS = 20
"""Controller ticks over the slowest motion (T_f = t_max) at least: fewer samples
cannot follow a reference (``--rate 1e-10`` planned "feasible" with one sample)."""

_BYTES_PER_VALUE = 8


def values_per_tick(nq: int, nv: int, m: int) -> int:
    """Numbers held per tick and per simulation: the reference (position 3, rotation 9,
    controlled coordinates m, sampled and then copied: twice), the configuration (nq),
    velocity, torque and joint values (nv each) and the time (1)."""
    return 2 * (12 + m) + nq + 3 * nv + 1


def estimate(
    t_max: float, settle: float, rate: float, substeps: int, population: int,
    nq: int, nv: int, m: int,
) -> dict[str, float]:
    """The plan's cost from its options (floats: an absurd value gives inf, never an
    overflow).

    Args:
        t_max: upper bound of T_f in [s].
        settle: settle time in [s].
        rate: controller rate in [Hz].
        substeps: integrator steps per controller period.
        population: GA population size.
        nq, nv: configuration and velocity dimensions of the robot.
        m: task dimension.

    Returns:
        ``ticks`` per simulation, ``steps`` per simulation and ``series`` [B] of one
        generation.
    """
    ticks = (float(t_max) + float(settle)) * float(rate) + 1.0
    values = values_per_tick(nq, nv, m)
    return {
        "ticks": ticks,
        "steps": ticks * float(substeps),
        "series": ticks * float(population) * values * _BYTES_PER_VALUE,
        "values": values,
    }


def check(settings, search, nq: int, nv: int, m: int) -> None:
    """Refuse a plan beyond the budget.

    Args:
        settings: :class:`planner.sim.simulator.SimulationSettings` (rate, substeps, settle).
        search: :class:`planner.search.ga.GASettings` (t_max, population).
        nq, nv: configuration and velocity dimensions of the robot.
        m: task dimension.

    Raises:
        ConfigError: too many ticks or steps per simulation, or too much series memory.
    """
    rate, t_max = float(settings.rate), float(search.t_max)
    if math.isfinite(rate) and rate > 0 and math.isfinite(t_max) and t_max > 0 and (
        t_max * rate < MIN_MOTION_TICKS
    ):
        raise ConfigError(
            f"{option('t_max')} = {t_max:g} s at {option('rate')} = {rate:g} Hz gives "
            f"{t_max * rate:.3g} controller ticks for the slowest motion; a motion needs at "
            f"least {MIN_MOTION_TICKS}: raise {option('rate')} to at least "
            f"{MIN_MOTION_TICKS / t_max:.3g} Hz or {option('t_max')} to at least "
            f"{MIN_MOTION_TICKS / rate:.3g} s"
        )
    cost = estimate(search.t_max, settings.settle, settings.rate, settings.substeps,
                    search.population, nq, nv, m)
    span = (
        f"{option('t_max')} = {search.t_max:g} s plus {option('settle')} = "
        f"{settings.settle:g} s at {option('rate')} = {settings.rate:g} Hz"
    )
    if not cost["ticks"] <= MAX_TICKS:
        raise ConfigError(
            f"{span} is {cost['ticks']:.3g} controller ticks per simulation, beyond the "
            f"budget of {MAX_TICKS:.0e}; lower {option('t_max')} or {option('rate')}"
        )
    if not cost["steps"] <= MAX_STEPS:
        raise ConfigError(
            f"{option('substeps')} = {settings.substeps} makes {cost['steps']:.3g} "
            f"integrator steps per simulation ({span}), beyond the budget of "
            f"{MAX_STEPS:.0e}; lower {option('substeps')}"
        )
    if not cost["series"] <= MAX_SERIES_BYTES:
        raise SearchSettingError(
            f"one generation of {option('population')} = {search.population} simulations "
            f"of {cost['ticks']:.3g} ticks ({span}) needs {_gib(cost['series'])} of time "
            f"series, beyond the budget of {_gib(MAX_SERIES_BYTES)}; lower "
            f"{option('population')}, {option('t_max')} or {option('rate')}"
        )


def _gib(n: float) -> str:
    return f"{n / 1024**3:.3g} GiB" if math.isfinite(n) else "inf GiB"


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def usable_workers(workers: int, population: int) -> tuple[int, str | None]:
    """Worker processes that can be used: at most one per individual of a generation
    and one per core.

    Args:
        workers: the requested number (already checked positive).
        population: GA population size.

    Returns:
        The number to start, and a note saying why it is lower than asked (None if not).
    """
    cores = usable_cores()
    n = min(workers, population, cores)
    if n == workers:
        return n, None
    why = (
        f"this machine gives the process {cores} core{'s' if cores != 1 else ''}"
        if n == cores
        else f"a generation has at most {option('population')} = {population} simulations"
    )
    return n, f"{option('workers')} {workers} capped at {n}: {why}"


_TEXT_BYTES_PER_NUMBER = 24  # a float in JSON or CSV text, with its separator


def check_output_sizes(settings, search, nv: int, m: int, json: str | None = None,
                       trajectory: str | None = None) -> None:
    """Refuse, before the search, a ``--json`` or ``--trajectory`` file whose largest
    possible size (the slowest motion, T_f = t_max, plus the settle time, at every
    controller tick) is beyond :data:`MAX_OUTPUT_BYTES`.

    Raises:
        ConfigError: naming the output, its estimate, the limit and the options.
    """
    ticks = (float(search.t_max) + float(settings.settle)) * float(settings.rate) + 1.0
    per_tick = {"json": 1 + 3 * nv + 2 * m, "trajectory": 1 + 4 * nv}
    for name, path in (("json", json), ("trajectory", trajectory)):
        if path is None:
            continue
        size = ticks * per_tick[name] * _TEXT_BYTES_PER_NUMBER
        if not size <= MAX_OUTPUT_BYTES:
            raise ConfigError(
                f"{option(name)} {path} would hold up to {ticks:.3g} ticks of "
                f"{per_tick[name]} values, about {_mib(size)}, beyond the budget of "
                f"{_mib(MAX_OUTPUT_BYTES)} for an output file; lower {option('t_max')} or "
                f"{option('rate')}, or drop {option(name)}"
            )


def _mib(n: float) -> str:
    return f"{n / 1024**2:.3g} MiB" if math.isfinite(n) else "inf MiB"
