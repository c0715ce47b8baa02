"""``seqcvx sweep MODEL``: solve a model for many values of its inputs with :func:`seqcvx.sweep`, print a line
per point and a summary, write the table as CSV and a figure.  One model so far: ``seqcvx sweep car``.
"""

from __future__ import annotations

import argparse
import functools
import itertools
import sys
from dataclasses import fields
from pathlib import Path

from ..models.car import PARAMETER_UNITS, CarParameters, electric_car
from ..sweeps.executors import local_cores
from ..sweeps.sweep import sweep
from ..sweeps.table import ERROR, LOST, SweepTable
from .car import add_car_options
from .options import default, positive_int

__all__ = ["configure", "sweep_lines", "sweep_summary", "run_car"]


def configure(parser: argparse.ArgumentParser) -> None:
    """Give ``seqcvx sweep`` its description and its models (``seqcvx sweep car``), each with its options.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    """
    parser.description = ("Solve a model at every point of a grid of its inputs, in parallel, each point "
                          "warm-started from a solved neighbour; write the table as CSV and a figure.")
    models = parser.add_subparsers(title="models", metavar="MODEL", required=True)
    car = models.add_parser(
        "car", help="the electric car: least energy for every combination of the values given",
        description=(
            "Solve the electric car (see 'seqcvx car --help') for every combination of the values of "
            "the options given (VALUES: one value, a list a,b,c or a range start:stop:count, e.g. "
            "--duration 6:20:29); the options not given keep the library's defaults."),
        epilog=(
            "Output: a progress bar on standard error, then one line per point and a summary; "
            "OUT/sweep.csv (one row per point: inputs, status, energy, iterations, times, "
            "re-simulation figures) and OUT/sweep.png (energy against the first input swept, one line "
            "per value of the others, unsolved points as crosses).  Exit status: 0 when every point "
            "was solved or ended with a status of its own (INFEASIBLE, ...); 1 when a point raised, "
            "was lost or none succeeded, or an output file cannot be written; 2 for bad options."))
    add_car_options(car, swept=True)
    running = car.add_argument_group("sweep")
    where = running.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, default=default(sweep, "executor"), metavar="K",
                       help=f"local worker processes (default: one per core, {local_cores()} here); 1 runs "
                            "every point in this process")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on the Dask cluster of this scheduler, e.g. tcp://127.0.0.1:8786 "
                            "(pip install 'seqcvx[dask]')")
    running.add_argument("--no-warm-start", action="store_true",
                         help="start every point cold instead of from its nearest solved neighbour")
    running.add_argument("--run-length", type=positive_int, default=default(sweep, "run_length"), metavar="K",
                         help="most points per run of neighbours, one task of a worker (default: %(default)d)")
    output = car.add_argument_group("output")
    output.add_argument("--out", type=Path, default=Path("out/sweep"), metavar="DIR",
                        help="directory for sweep.csv and sweep.png, made if missing (default: %(default)s)")
    output.add_argument("-q", "--quiet", action="store_true",
                        help="no progress bar and no line per point: the summary only")
    car.set_defaults(run=run_car, parser=car)


def _input_label(name: str) -> str:
    """Axis label of a car input of ``seqcvx sweep car``: its name and unit."""
    units = {"distance": "m", "duration": "s", "current_limit": "A"} | {
        key: unit for key, (unit, _) in PARAMETER_UNITS.items()}
    unit = units[name]
    return f"{name} [{unit}]" if unit != "-" else name


def sweep_lines(table: SweepTable) -> list[str]:
    """One line per point of a car sweep: its inputs, status, energy, iterations and wall time.

    Parameters
    ----------
    table : SweepTable
        A sweep of :func:`~seqcvx.models.electric_car`.

    Returns
    -------
    list of str
        A header, then one line per row.
    """
    widths = [max(len(name), 10) for name in table.names]
    lines = ["  ".join(f"{name:>{width}}" for name, width in zip(table.names, widths, strict=True))
             + f"  {'status':<19} {'energy [kJ]':>12} {'iterations':>10} {'wall [s]':>8}"]
    for row in table:
        energy = f"{row.cost:12.6f}" if row.success else f"{'-':>12}"
        iterations = "-" if row.iterations is None else str(row.iterations)
        lines.append("  ".join(f"{row.point[name]:>{width}g}" for name, width in zip(table.names, widths, strict=True))
                     + f"  {row.status:<19} {energy} {iterations:>10} {row.wall_time:8.3f}")
    return lines


def _edges(table: SweepTable, name: str) -> list[str]:
    """Where success begins or ends along ``name``, the only input swept: the feasible region's edges."""
    rows = sorted(table, key=lambda row: row.point[name])
    unit = _input_label(name).removeprefix(name).strip(" []")
    lines = []
    for before, after in itertools.pairwise(rows):
        if before.success == after.success:
            continue
        edge, other = (after, before) if after.success else (before, after)
        extreme = "smallest" if edge is after else "largest"
        lines.append(f"{extreme} {name} solved: {edge.point[name]:g} {unit} "
                     f"(next, {other.point[name]:g} {unit}: {other.status})".replace("  ", " "))
    return lines


def sweep_summary(table: SweepTable) -> list[str]:
    """The closing lines of ``seqcvx sweep``: counts of each status, time, iterations and, along the one
    input swept, where the solved points begin and end.

    Parameters
    ----------
    table : SweepTable
        A sweep of :func:`~seqcvx.models.electric_car`.

    Returns
    -------
    list of str
    """
    counts = ", ".join(f"{count} {status}" for status, count in table.status_counts().items())
    lines = [f"{len(table)} points in {table.wall_time:.2f} s ({table.executor}): {counts}; "
             f"{table.total_iterations} iterations in all"]
    swept = [name for name in table.names if len(set(table.column(name))) > 1]
    if len(swept) == 1:
        lines += _edges(table, swept[0])
    return lines


def run_car(args: argparse.Namespace) -> int:
    """Sweep the car over the values of the options given; print, write the CSV and the figure.

    Parameters
    ----------
    args : argparse.Namespace
        The options of ``seqcvx sweep car``.

    Returns
    -------
    int
        The exit status: 0 when every point was solved or ended with a status of its own; 1 when a point
        raised, was lost or none succeeded, or an output file cannot be written.
    """
    names = ["distance", "duration", "current_limit", *(item.name for item in fields(CarParameters))]
    grid = {name: getattr(args, name) for name in names if getattr(args, name) is not None}
    if not grid:
        args.parser.error("give the values to sweep of at least one input, e.g. --duration 6:20:29")
    build = functools.partial(electric_car, args.nodes, analytic_jacobians=not args.complex_step,
                              substeps=args.substeps, between_nodes=args.between_nodes)
    executor = args.scheduler or ("serial" if args.workers == 1 else args.workers)
    try:
        table = sweep(build, grid, solve_options={"solver": args.solver, "max_iterations": args.max_iterations},
                      warm_start=not args.no_warm_start, executor=executor, progress=not args.quiet,
                      run_length=args.run_length)
    except ImportError as exc:
        args.parser.error(str(exc))
    except OSError as exc:  # the Dask scheduler cannot be reached
        print(f"seqcvx: cannot run the sweep on {args.scheduler or 'local processes'}: {exc}", file=sys.stderr)
        return 1
    if not args.quiet:
        print("\n".join(sweep_lines(table)))
    print("\n".join(sweep_summary(table)))

    swept = [name for name in table.names if len(set(table.column(name))) > 1] or list(table.names[:1])
    csv_path, figure_path = args.out / "sweep.csv", args.out / "sweep.png"
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        table.to_csv(csv_path)
        table.plot(swept[0], "cost", by=swept[1:], xlabel=_input_label(swept[0]), ylabel="energy e(T) [kJ]",
                   title=f"Electric car, N = {args.nodes}: least energy").savefig(figure_path, dpi=120)
    except OSError as exc:
        print(f"seqcvx: cannot write the output: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {csv_path} and {figure_path}")

    broken = [row for row in table if row.status in (ERROR, LOST)]
    if broken:
        print(f"seqcvx: {len(broken)} of {len(table)} points raised or were lost; first: point "
              f"{broken[0].point}: {broken[0].status}: {broken[0].message}", file=sys.stderr)
        return 1
    if not any(row.success for row in table):
        print(f"seqcvx: no point of the {len(table)} was solved", file=sys.stderr)
        return 1
    return 0


