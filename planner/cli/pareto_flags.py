"""The ``plan`` flags of :mod:`planner.search.pareto`: ``--minimise``, ``--max-*``, ``--pareto``,
``--optimise-gains``, ``--scheduler`` and ``--csv`` (``docs/pareto.md``).

Without them (or with ``--minimise time`` alone) ``plan`` runs the minimum-time search
unchanged.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from planner.core.exceptions import EXIT_OK, ConfigError
from planner.evaluation.objectives import LABELS, NAMES, UNITS

BOUNDS = tuple(f"max_{n}" for n in NAMES)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the group "objectives and Pareto front" to the ``plan`` parser."""
    g = parser.add_argument_group("objectives and Pareto front (docs/pareto.md)")
    g.add_argument("--minimise", choices=NAMES, metavar="NAME",
                   help=f"criterion to minimise, one of {', '.join(NAMES)} "
                   "(docs/modelling.md; time: the --objective's, arrival by default) "
                   "[default: time]")
    g.add_argument("--pareto", metavar="LIST",
                   help="the Pareto front of two or three criteria, e.g. time,energy "
                   "(NSGA-II; NSGA-III for three), over T_f and the --timing shape")
    for n in NAMES:
        what = LABELS["time"] if n == "time" else n
        g.add_argument("--max-" + n.replace("_", "-"), type=float, metavar="X",
                       dest=f"max_{n}", help=f"bound on {what} [{UNITS[n]}]")
    g.add_argument("--optimise-gains", action="store_true",
                   help="Kp and Kd scale factors (0.5 to 2) become decision variables, "
                   "within the stability budget of the automatic gains")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="simulate the population on a dask.distributed cluster "
                   "(tcp://HOST:PORT); for a robust plan, its sample runs "
                   "(docs/robustness.md)")
    g.add_argument("--csv", metavar="PATH", help="write the Pareto front as CSV")


def wanted(args: argparse.Namespace, robust: bool = False) -> bool:
    """True when the arguments ask for more than the plain minimum-time search (with
    ``robust``, a robust plan, ``--scheduler`` takes the sample runs instead)."""
    ns = vars(args)
    return bool(
        ns.get("pareto") or ns.get("minimise", "time") != "time"
        or any(ns.get(b) is not None for b in BOUNDS) or ns.get("optimise_gains")
        or (ns.get("scheduler") and not robust) or ns.get("csv")
    )


def bounds_of(args: argparse.Namespace) -> dict[str, float]:
    """{criterion: bound} of the ``--max-*`` flags given."""
    ns = vars(args)
    return {b[4:]: ns[b] for b in BOUNDS if ns.get(b) is not None}


def run(args: argparse.Namespace, plan, workers: int | None, json_path, html_path,
        plots_dir, quiet: bool) -> int:
    """Run ``--minimise`` or ``--pareto`` on a resolved plan and write the outputs."""
    from planner import run as pareto
    from planner.cli.errors import print_stdout
    from planner.cli.progress import ga_progress

    ns = vars(args)
    common: dict[str, Any] = {
        "bounds": bounds_of(args),
        "optimise_gains": bool(ns.get("optimise_gains")),
        "workers": workers,
        "scheduler": ns.get("scheduler"),
    }
    csv_path = ns.get("csv")
    if csv_path:
        from planner.core.io import check_writable

        check_writable(csv_path, "--csv")
    if ns.get("pareto"):
        if ns.get("minimise"):
            raise ConfigError("give either --minimise or --pareto, not both")
        names = ns["pareto"].split(",")
        with ga_progress(plan.search.generations, quiet=quiet) as progress:
            result = pareto.front(plan, names, progress=progress, **common)
        print_stdout(result.summary())
        _write_front(result, json_path, csv_path, html_path, plots_dir, args, quiet)
        return EXIT_OK
    if csv_path:
        raise ConfigError("--csv writes a Pareto front; give --pareto too")
    with ga_progress(plan.search.generations, quiet=quiet) as progress:
        best = pareto.minimise(plan, ns.get("minimise") or "time", progress=progress,
                               **common)
    print_stdout(best.summary(cli=True))
    written = []
    if json_path:
        best.write_json(json_path)
        written.append(json_path)
    if html_path:
        from planner.output.html import export_html

        export_html(best.result, html_path, geometry=ns.get("html_geometry"))
        written.append(html_path)
    if plots_dir:
        from planner.output.plots import export_plots

        export_plots(best.result, plots_dir)
        written.append(plots_dir)
    _report(written, quiet)
    return EXIT_OK


def _write_front(result, json_path, csv_path, html_path, plots_dir, args, quiet) -> None:
    from planner.output import front as out

    written: list = []
    if json_path:
        result.write_json(json_path)
        written.append(json_path)
    if csv_path:
        out.write_csv(result, csv_path)
        written.append(csv_path)
    if plots_dir:
        written += out.export_front_plot(result, plots_dir)
    if html_path:
        written += out.export_extreme_pages(result, html_path,
                                            geometry=vars(args).get("html_geometry"))
    _report(written, quiet)


def _report(written, quiet: bool) -> None:
    if not quiet:
        for path in written:
            print(f"wrote {path}", file=sys.stderr)
