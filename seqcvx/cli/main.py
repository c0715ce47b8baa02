"""The ``seqcvx`` command line (also ``python -m seqcvx``).

``seqcvx car`` solves the electric car (:func:`seqcvx.models.electric_car`) and
prints the iteration log, then a summary: energy, iterations, times, the
re-simulation check and the constraint margins.  Defaults are read from the
signatures of :func:`~seqcvx.models.electric_car` and :func:`~seqcvx.solve` and
from :class:`~seqcvx.models.car.CarParameters`, so the command line never holds
its own copy of them.

Exit status: 0 for a verified optimum; 1 when the solve ends otherwise, with
``seqcvx: STATUS: message`` as the last line on standard error; 2 for bad
options or a problem the library rejects, with an argparse-style message.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import inspect
import itertools
import json
import logging
import math
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..backends import available_solvers
from ..errors import ConstraintError, DynamicsError, ProblemDefinitionError, SolverUnavailableError
from ..iteration.solve import solve
from ..models.car import PARAMETER_UNITS, SEED_PANELS, CarParameters, electric_car
from ..results.iteration_log import SUMMARY_LOGGER, verbose_output
from ..results.result import Result
from ..results.result_json import result_to_dict
from ..sweeps.executors import local_cores
from ..sweeps.sweep import sweep
from ..sweeps.table import ERROR, LOST, SweepTable

__all__ = ["main", "build_parser", "car_summary", "car_details", "sweep_lines", "sweep_summary", "VERIFY_TOL"]

#: Errors by which the library rejects its input; the command line reports them as usage errors.
_INPUT_ERRORS = (ProblemDefinitionError, ConstraintError, SolverUnavailableError, DynamicsError)


def _default(function: Callable[..., Any], name: str) -> Any:
    """The default value of parameter ``name`` of ``function``."""
    return inspect.signature(function).parameters[name].default


#: The re-simulation tolerance of :func:`~seqcvx.solve`, which the summary's verdict uses.
VERIFY_TOL: float = _default(solve, "verify_tol")


def _number(text: str, kind: type[int] | type[float]) -> int | float:
    """``kind(text)``, or the argparse error saying what was expected."""
    try:
        return kind(text)
    except ValueError:
        expected = "an integer" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None


def _positive_int(text: str) -> int:
    value = _number(text, int)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    value = _number(text, float)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite positive number, got {text!r}")
    return value


def _car_parameter(name: str) -> Callable[[str], float]:
    """Parser of car parameter ``name``, checked by :class:`~seqcvx.models.car.CarParameters` itself."""

    def parse(text: str) -> float:
        value = _number(text, float)
        try:
            CarParameters(**{name: value})
        except ProblemDefinitionError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return value

    return parse


def _output_file(text: str) -> Path:
    path = Path(text)
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"directory '{path.parent}' does not exist")
    return path


def _figure_file(text: str) -> Path:
    from matplotlib.backend_bases import FigureCanvasBase

    path = _output_file(text)
    formats = FigureCanvasBase.get_supported_filetypes()
    suffix = path.suffix[1:].lower()
    if suffix and suffix not in formats:
        raise argparse.ArgumentTypeError(f"unknown figure format '{suffix}'; use one of {', '.join(sorted(formats))}")
    return path


def _values(parse: Callable[[str], float]) -> Callable[[str], list[float]]:
    """Parser of the values a sweep takes: one value, a list ``a,b,c`` or a range ``start:stop:count``,
    each value checked by ``parse``."""

    def values(text: str) -> list[float]:
        if text.count(":") == 2:
            start, stop, count = text.split(":")
            number = _number(count, int)
            if number < 1:
                raise argparse.ArgumentTypeError(f"the count of {text!r} must be an integer >= 1, got {number}")
            return [parse(f"{value!r}") for value in np.linspace(parse(start), parse(stop), number).tolist()]
        if ":" in text:
            raise argparse.ArgumentTypeError(f"a range is start:stop:count, got {text!r}")
        return [parse(item) for item in text.split(",")]

    return values


#: How a ``seqcvx sweep`` option takes its values.
_VALUES_HELP = "; one value, a list a,b,c or a range start:stop:count"


def _add_car_options(parser: argparse.ArgumentParser, *, swept: bool) -> None:
    """The options that make the car and its solve, shared by ``seqcvx car`` and ``seqcvx sweep car``.

    With ``swept``, the distance, duration, current limit and car parameters take several values
    (:func:`_values`) and default to None: not swept, the library's default.
    """
    def option(group, name: str, parse: Callable[[str], float], default: float, metavar: str, text: str) -> None:
        if swept:
            group.add_argument(f"--{name.replace('_', '-')}", dest=name, type=_values(parse), default=None,
                               metavar="VALUES", help=f"{text} (default: {default:g}){_VALUES_HELP}")
        else:
            group.add_argument(f"--{name.replace('_', '-')}", dest=name, type=parse, default=default,
                               metavar=metavar, help=f"{text} (default: %(default)g)")

    parser.add_argument("--nodes", type=_positive_int, default=_default(electric_car, "N"), metavar="N",
                        help="number of ZOH intervals (default: %(default)d)")
    for name, unit, meaning in (("distance", "m", "distance to cover"),
                                ("duration", "s", "time to cover it, T"),
                                ("current_limit", "A", "bound on the motor current |i|")):
        option(parser, name, _positive_float, _default(electric_car, name), name.upper(), f"{meaning} [{unit}]")

    solving = parser.add_argument_group("solver")
    solving.add_argument("--solver", choices=available_solvers(), default=_default(solve, "solver"),
                         help="convex solver for the subproblems (default: %(default)s)")
    solving.add_argument("--max-iterations", type=_positive_int, default=_default(solve, "max_iterations"),
                         metavar="K", help="largest number of subproblems (default: %(default)d)")

    transcription = parser.add_argument_group("transcription")
    transcription.add_argument("--substeps", type=_positive_int, default=None, metavar="K",
                               help="RK4 steps per interval, even (default: 2 * ceil(400 / N), at least 2)")
    transcription.add_argument("--complex-step", action="store_true",
                               help="differentiate the dynamics by complex step instead of the car's "
                                    "analytic Jacobians")
    transcription.add_argument("--between-nodes", action="store_true",
                               help="keep |i| <= CURRENT_LIMIT between the nodes too (at every RK4 substep and "
                                    "where a dense re-simulation finds it exceeded), not only at the nodes")
    if not swept:
        transcription.add_argument("--gear-ratio-bounds", type=_positive_float, nargs=2, metavar=("LOW", "HIGH"),
                                   default=None, help="make the gear ratio K_r a design variable within "
                                                      "[LOW, HIGH] (guessed at --K-r): which ratio needs the least "
                                                      "energy")

    physics = parser.add_argument_group("car parameters", "physical parameters (seqcvx.models.car.CarParameters)")
    for item in fields(CarParameters):
        unit, meaning = PARAMETER_UNITS[item.name]
        option(physics, item.name, _car_parameter(item.name), item.default, "VALUE", f"{meaning} [{unit}]")


def _add_car_command(commands: argparse._SubParsersAction) -> None:
    car = commands.add_parser(
        "car", help="solve the electric car: least battery energy to cover a distance in a given time",
        description=(
            "Drive the electric car from rest over DISTANCE metres in DURATION seconds on the least "
            "battery energy e(T), with |i| <= CURRENT_LIMIT at the nodes and |p| <= 1, by successive "
            "convexification; then re-simulate the controls (DOP853, independent of the RK4 "
            "transcription) to verify the solution."),
        epilog=(
            "Output: the iteration log (one line per iteration), then the summary. --quiet prints the "
            "summary only; --verbose adds the car parameters, the re-simulation error of every state, "
            "the bound violations between nodes and the time outside the convex solver.  Exit status: "
            "0 for a verified optimum; 1 otherwise, with 'seqcvx: STATUS: message' on standard error; "
            "2 for bad options or a car the library rejects (its message says why)."))
    _add_car_options(car, swept=False)
    output = car.add_argument_group("output")
    output.add_argument("--plot", type=_figure_file, metavar="FILE",
                        help="save the solution figure (states and control, nodes and re-simulation); "
                             "the format follows the extension (default PNG)")
    output.add_argument("--plot-convergence", type=_figure_file, metavar="FILE",
                        help="save the convergence figure (merit, defects, step, trust weight per iteration)")
    output.add_argument("--json", type=_output_file, metavar="FILE",
                        help="save the full result as JSON (schema: seqcvx.results.result_json.result_to_dict), "
                             "with the options of this run under 'inputs'")
    amount = output.add_mutually_exclusive_group()
    amount.add_argument("-q", "--quiet", action="store_true", help="print the summary only, without the iteration log")
    amount.add_argument("-v", "--verbose", action="store_true",
                        help="add the car parameters and per-state re-simulation details to the summary")
    car.set_defaults(run=_run_car, parser=car)


def _add_sweep_command(commands: argparse._SubParsersAction) -> None:
    sweeps = commands.add_parser(
        "sweep", help="solve a model for many values of its inputs (seqcvx.sweep)",
        description="Solve a model at every point of a grid of its inputs, in parallel, each point "
                    "warm-started from a solved neighbour; write the table as CSV and a figure.")
    models = sweeps.add_subparsers(title="models", metavar="MODEL", required=True)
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
    _add_car_options(car, swept=True)
    running = car.add_argument_group("sweep")
    where = running.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_positive_int, default=_default(sweep, "executor"), metavar="K",
                       help=f"local worker processes (default: one per core, {local_cores()} here); 1 runs "
                            "every point in this process")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on the Dask cluster of this scheduler, e.g. tcp://127.0.0.1:8786 "
                            "(pip install 'seqcvx[dask]')")
    running.add_argument("--no-warm-start", action="store_true",
                         help="start every point cold instead of from its nearest solved neighbour")
    running.add_argument("--run-length", type=_positive_int, default=_default(sweep, "run_length"), metavar="K",
                         help="most points per run of neighbours, one task of a worker (default: %(default)d)")
    output = car.add_argument_group("output")
    output.add_argument("--out", type=Path, default=Path("out/sweep"), metavar="DIR",
                        help="directory for sweep.csv and sweep.png, made if missing (default: %(default)s)")
    output.add_argument("-q", "--quiet", action="store_true",
                        help="no progress bar and no line per point: the summary only")
    car.set_defaults(run=_run_sweep_car, parser=car)


def build_parser() -> argparse.ArgumentParser:
    """The ``seqcvx`` argument parser, with one sub-command per model.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = argparse.ArgumentParser(
        prog="seqcvx",
        description="Nonlinear optimal control by successive convexification, verified by re-simulation.",
        epilog="Run 'seqcvx COMMAND --help' for the options of a command.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(title="commands", metavar="COMMAND", required=True)
    _add_car_command(commands)
    _add_sweep_command(commands)
    return parser


def _without_closing_block(record: logging.LogRecord) -> bool:
    """Handler filter: drop the log's closing block (logger "seqcvx.summary"); the summary says it with units."""
    return record.name != SUMMARY_LOGGER.name


@contextlib.contextmanager
def _iteration_log(enabled: bool) -> Iterator[None]:
    """Print the iteration log to standard output inside the block, if ``enabled``, without its closing block."""
    with verbose_output(enabled) as handler:
        if handler is not None:
            handler.addFilter(_without_closing_block)
        yield


def _line(label: str, text: str) -> str:
    return f"  {label:<26}{text}"


def _current_margin(largest: float, limit: float, tolerance: float) -> str:
    """``largest`` against ``limit`` [A]; an excess within ``tolerance`` [A] (what verification allows) says so."""
    if largest <= limit:
        return f"= {largest:.6f} A (limit {limit:g} A, margin {limit - largest:.3g} A)"
    within = f", within the verification tolerance {tolerance:.3g} A" if largest - limit <= tolerance else ""
    return f"= {largest:.6f} A (limit {limit:g} A, exceeded by {largest - limit:.3g} A{within})"


def car_summary(result: Result, *, distance: float, verify_tol: float = VERIFY_TOL) -> list[str]:
    """The summary of an electric-car solve, one string per line.

    Parameters
    ----------
    result : Result
        A solve of :func:`~seqcvx.models.electric_car`.
    distance : float
        The distance the car had to cover [m].
    verify_tol : float
        The largest scaled re-simulation error that counts as agreement.

    Returns
    -------
    list of str
        Status; energy (the last iterate's, said so, when the solve failed), the gear ratio
        when it is free, iterations and times; the re-simulation check (largest scaled
        node error, terminal errors of x and e, verdict); the constraint margins
        (largest |i| at the nodes and between them, x(T) - distance).
    """
    problem, simulation = result.problem, result.simulation
    names = problem.state_names
    current, position, energy = names.index("i"), names.index("x"), names.index("e")
    limit = float(problem.x_bounds[1][current])
    allowed = verify_tol * float(problem.x_scale[current])  # the excess a verified solve may keep
    agrees = simulation.max_node_error <= verify_tol
    miss = result.x[-1, position] - distance
    where = "between the nodes too" if problem.between_nodes else "at the nodes"
    # A failed solve has no solution: its figures are the last iterate's, and said to be.
    of = "" if result.success else " (the last iterate's: not a solution)"
    design = [] if not problem.n_p else [
        _line(f"gear ratio {problem.parameter_names[0]}", f"= {result.parameters[0]:.6g} "
                                                          f"(free in [{problem.p_bounds[0][0]:g}, "
                                                          f"{problem.p_bounds[1][0]:g}]){of}")]
    return [
        f"Electric car: {distance:g} m in {result.final_time:g} s, |i| <= {limit:g} A {where}, N = {problem.N}, "
        f"solver {result.solver}",
        _line("status", f": {result.status.name}: {result.message}"),
        _line("energy e(T)", f"= {result.cost:.10g} kJ{of}"),
        *design,
        _line("iterations", f"= {result.iterations}"),
        _line("wall time", f"= {result.solve_time:.3f} s ({result.solver_time:.3f} s inside the convex solver)"),
        "Re-simulation check (DOP853 re-simulation of the controls from rest):",
        _line("largest scaled node error", f"= {simulation.max_node_error:.3g}"),
        _line("x(T) minus nodes", f"= {simulation.terminal_error[position]:+.3e} m"),
        _line("e(T) minus nodes", f"= {simulation.terminal_error[energy]:+.3e} kJ"),
        _line("verdict", f": {'agrees' if agrees else 'disagrees'} with the nodes "
                         f"(tolerance {verify_tol:g} on the scaled error)"),
        "Constraint margins:",
        _line("max |i| at the nodes", _current_margin(float(np.max(np.abs(result.x[:, current]))), limit, allowed)),
        _line("max |i| between nodes", _current_margin(float(np.max(np.abs(simulation.x_fine[:, current]))), limit,
                                                       allowed)),
        _line("x(T) - distance", f"= {miss:+.3e} m at the nodes, "
                                 f"{miss + simulation.terminal_error[position]:+.3e} m re-simulated"),
    ]


def car_details(result: Result, parameters: CarParameters) -> list[str]:
    """The lines ``--verbose`` adds to :func:`car_summary`.

    Parameters
    ----------
    result : Result
        A solve of :func:`~seqcvx.models.electric_car`.
    parameters : CarParameters
        The car's physical parameters.

    Returns
    -------
    list of str
        The parameters with their units, the re-simulated minus node state at T and
        the largest bound violation between nodes for every state, and the time
        spent outside the convex solver.
    """
    problem, simulation = result.problem, result.simulation
    states = list(zip(problem.state_names, problem.state_units, strict=True))
    return [
        "Car parameters: " + ", ".join(f"{name} = {value:g} {PARAMETER_UNITS[name][0]}".removesuffix(" -")
                                       for name, value in asdict(parameters).items()),
        "Every state at T, re-simulated minus nodes: " + ", ".join(
            f"{name} {error:+.3e} {unit}" for (name, unit), error in zip(states, simulation.terminal_error,
                                                                         strict=True)),
        "Largest bound violation between nodes: " + ", ".join(
            f"{name} {violation:.3g} {unit}" for (name, unit), violation in zip(states, simulation.bound_violation,
                                                                                strict=True)),
        f"Time outside the convex solver (linearisation, re-simulation, set-up): "
        f"{result.solve_time - result.solver_time:.3f} s",
    ]


def _run_car(args: argparse.Namespace) -> int:
    """Solve the car of the parsed options, print the log and the summary, write the files; the exit status."""
    parameters = CarParameters(**{item.name: getattr(args, item.name) for item in fields(CarParameters)})
    bounds = args.gear_ratio_bounds
    if bounds is not None and bounds[0] > bounds[1]:
        args.parser.error(f"argument --gear-ratio-bounds: LOW must not exceed HIGH, got {bounds[0]:g} {bounds[1]:g}")
    if bounds is not None and not bounds[0] <= args.K_r <= bounds[1]:
        args.parser.error(f"argument --gear-ratio-bounds: the guess --K-r {args.K_r:g} must lie in "
                          f"[{bounds[0]:g}, {bounds[1]:g}]")
    try:
        problem = electric_car(args.nodes, distance=args.distance, duration=args.duration,
                               current_limit=args.current_limit, analytic_jacobians=not args.complex_step,
                               substeps=args.substeps, between_nodes=args.between_nodes,
                               gear_ratio_bounds=args.gear_ratio_bounds, **asdict(parameters))
        with _iteration_log(not args.quiet):
            result = solve(problem, solver=args.solver, max_iterations=args.max_iterations, verify_tol=VERIFY_TOL)
    except _INPUT_ERRORS as exc:
        notes = getattr(exc, "__notes__", ())
        args.parser.error(f"{exc} ({'; '.join(notes)})" if notes else str(exc))
    if not args.quiet:
        print()
    print("\n".join(car_summary(result, distance=args.distance)))
    if args.verbose:
        print("\n".join(car_details(result, parameters)))

    try:
        if args.plot is not None:
            result.plot(panels=SEED_PANELS).savefig(args.plot, dpi=120)
        if args.plot_convergence is not None:
            from ..results.plots import plot_convergence

            plot_convergence(result).savefig(args.plot_convergence, dpi=120)
        if args.json is not None:
            data = result_to_dict(result)
            data["inputs"] = {"command": "car", "nodes": args.nodes, "distance": args.distance,
                              "duration": args.duration, "current_limit": args.current_limit,
                              "parameters": asdict(parameters), "solver": args.solver,
                              "max_iterations": args.max_iterations, "substeps": problem.substeps,
                              "complex_step": args.complex_step, "between_nodes": args.between_nodes,
                              "gear_ratio_bounds": args.gear_ratio_bounds}
            args.json.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")
    except OSError as exc:
        print(f"seqcvx: cannot write the output: {exc}", file=sys.stderr)
        return 1

    if not result.success:
        print(f"seqcvx: {result.status.name}: {result.message}", file=sys.stderr)
        return 1
    return 0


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


def _run_sweep_car(args: argparse.Namespace) -> int:
    """Sweep the car over the values of the options given; print, write the CSV and the figure; the exit status."""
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


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name; defaults to ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0 for a verified optimum, 1 for a solve that ended otherwise.
        Bad options raise ``SystemExit(2)`` after printing an argparse-style message.
    """
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except BrokenPipeError:
        # The reader went away (``seqcvx car | head``): stop quietly, as Python's docs advise.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
