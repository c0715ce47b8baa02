"""``seqcvx car``: solve the electric car (:func:`seqcvx.models.electric_car`), print the iteration log and
a summary in the car's terms (energy, the re-simulation check, the current's margins), write the files.

Defaults are read from the signatures of :func:`~seqcvx.models.electric_car` and :func:`~seqcvx.solve` and
from :class:`~seqcvx.models.car.CarParameters`, so the command line never holds its own copy of them.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import asdict, fields

import numpy as np

from ..errors import ProblemDefinitionError
from ..models.car import PARAMETER_UNITS, SEED_PANELS, CarParameters, electric_car
from ..results.result import Result
from .options import (
    add_output_options,
    add_solver_options,
    default,
    number,
    positive_float,
    positive_int,
    values,
)
from .running import (
    check_plot_path,
    exit_status,
    print_summary,
    rejected_input,
    solve_problem,
    write_outputs,
)
from .summary import VERIFY_TOL, line, result_details

__all__ = ["configure", "add_car_options", "car_summary", "car_details", "run"]

#: How a ``seqcvx sweep car`` option takes its values.
_VALUES_HELP = "; one value, a list a,b,c or a range start:stop:count"


def _car_parameter(name: str) -> Callable[[str], float]:
    """Parser of car parameter ``name``, checked by :class:`~seqcvx.models.car.CarParameters` itself."""

    def parse(text: str) -> float:
        value = number(text, float)
        try:
            CarParameters(**{name: value})
        except ProblemDefinitionError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return value

    return parse


def add_car_options(parser: argparse.ArgumentParser, *, swept: bool) -> None:
    """Add the options that make the car and its solve, shared by ``seqcvx car`` and ``seqcvx sweep car``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    swept : bool
        Whether the distance, duration, current limit and car parameters take several values
        (:func:`~seqcvx.cli.options.values`) and default to None: not swept, the library's default.
    """
    def option(group, name: str, parse: Callable[[str], float], value: float, metavar: str, text: str) -> None:
        if swept:
            group.add_argument(f"--{name.replace('_', '-')}", dest=name, type=values(parse), default=None,
                               metavar="VALUES", help=f"{text} (default: {value:g}){_VALUES_HELP}")
        else:
            group.add_argument(f"--{name.replace('_', '-')}", dest=name, type=parse, default=value,
                               metavar=metavar, help=f"{text} (default: %(default)g)")

    parser.add_argument("--nodes", type=positive_int, default=default(electric_car, "N"), metavar="N",
                        help="number of ZOH intervals (default: %(default)d)")
    for name, unit, meaning in (("distance", "m", "distance to cover"),
                                ("duration", "s", "time to cover it, T"),
                                ("current_limit", "A", "bound on the motor current |i|")):
        option(parser, name, positive_float, default(electric_car, name), name.upper(), f"{meaning} [{unit}]")

    add_solver_options(parser)

    transcription = parser.add_argument_group("transcription")
    transcription.add_argument("--substeps", type=positive_int, default=None, metavar="K",
                               help="RK4 steps per interval, even (default: 2 * ceil(400 / N), at least 2)")
    transcription.add_argument("--complex-step", action="store_true",
                               help="differentiate the dynamics by complex step instead of the car's "
                                    "analytic Jacobians")
    transcription.add_argument("--between-nodes", action="store_true",
                               help="keep |i| <= CURRENT_LIMIT between the nodes too (at every RK4 substep and "
                                    "where a dense re-simulation finds it exceeded), not only at the nodes")
    if not swept:
        transcription.add_argument("--gear-ratio-bounds", type=positive_float, nargs=2, metavar=("LOW", "HIGH"),
                                   default=None, help="make the gear ratio K_r a design variable within "
                                                      "[LOW, HIGH] (guessed at --K-r): which ratio needs the least "
                                                      "energy")

    physics = parser.add_argument_group("car parameters", "physical parameters (seqcvx.models.car.CarParameters)")
    for item in fields(CarParameters):
        unit, meaning = PARAMETER_UNITS[item.name]
        option(physics, item.name, _car_parameter(item.name), item.default, "VALUE", f"{meaning} [{unit}]")


def configure(parser: argparse.ArgumentParser) -> None:
    """Give ``seqcvx car`` its description and options, and :func:`run` to run it.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    """
    parser.description = (
        "Drive the electric car from rest over DISTANCE metres in DURATION seconds on the least "
        "battery energy e(T), with |i| <= CURRENT_LIMIT at the nodes and |p| <= 1, by successive "
        "convexification; then re-simulate the controls (DOP853, independent of the RK4 "
        "transcription) to verify the solution.")
    parser.epilog = (
        "Output: the iteration log (one line per iteration), then the summary. --quiet prints the "
        "summary only; --verbose adds the car parameters, the re-simulation error of every state, "
        "the bound violations between nodes and the time outside the convex solver.  Exit status: "
        "0 for a verified optimum; 1 otherwise, with 'seqcvx: STATUS: message' on standard error; "
        "2 for bad options or a car the library rejects (its message says why).")
    add_car_options(parser, swept=False)
    add_output_options(parser, verbose="add the car parameters and per-state re-simulation details to the summary")
    parser.set_defaults(run=run, parser=parser)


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
        line(f"gear ratio {problem.parameter_names[0]}", f"= {result.parameters[0]:.6g} "
                                                         f"(free in [{problem.p_bounds[0][0]:g}, "
                                                         f"{problem.p_bounds[1][0]:g}]){of}")]
    return [
        f"Electric car: {distance:g} m in {result.final_time:g} s, |i| <= {limit:g} A {where}, N = {problem.N}, "
        f"solver {result.solver}",
        line("status", f": {result.status.name}: {result.message}"),
        line("energy e(T)", f"= {result.cost:.10g} kJ{of}"),
        *design,
        line("iterations", f"= {result.iterations}"),
        line("wall time", f"= {result.solve_time:.3f} s ({result.solver_time:.3f} s inside the convex solver)"),
        "Re-simulation check (DOP853 re-simulation of the controls from rest):",
        line("largest scaled node error", f"= {simulation.max_node_error:.3g}"),
        line("x(T) minus nodes", f"= {simulation.terminal_error[position]:+.3e} m"),
        line("e(T) minus nodes", f"= {simulation.terminal_error[energy]:+.3e} kJ"),
        line("verdict", f": {'agrees' if agrees else 'disagrees'} with the nodes "
                        f"(tolerance {verify_tol:g} on the scaled error)"),
        "Constraint margins:",
        line("max |i| at the nodes", _current_margin(float(np.max(np.abs(result.x[:, current]))), limit, allowed)),
        line("max |i| between nodes", _current_margin(float(np.max(np.abs(simulation.x_fine[:, current]))), limit,
                                                      allowed)),
        line("x(T) - distance", f"= {miss:+.3e} m at the nodes, "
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
        The parameters with their units, then :func:`~seqcvx.cli.summary.result_details`: the
        re-simulated minus node state at T and the largest bound violation between nodes for every
        state, and the time spent outside the convex solver.
    """
    return ["Car parameters: " + ", ".join(f"{name} = {value:g} {PARAMETER_UNITS[name][0]}".removesuffix(" -")
                                           for name, value in asdict(parameters).items()),
            *result_details(result)]


def run(args: argparse.Namespace) -> int:
    """Solve the car of the parsed options, print the log and the summary, write the files.

    Parameters
    ----------
    args : argparse.Namespace
        The options of ``seqcvx car``.

    Returns
    -------
    int
        The exit status (see :mod:`seqcvx.cli.running`).
    """
    parameters = CarParameters(**{item.name: getattr(args, item.name) for item in fields(CarParameters)})
    bounds = args.gear_ratio_bounds
    if bounds is not None and bounds[0] > bounds[1]:
        args.parser.error(f"argument --gear-ratio-bounds: LOW must not exceed HIGH, got {bounds[0]:g} {bounds[1]:g}")
    if bounds is not None and not bounds[0] <= args.K_r <= bounds[1]:
        args.parser.error(f"argument --gear-ratio-bounds: the guess --K-r {args.K_r:g} must lie in "
                              f"[{bounds[0]:g}, {bounds[1]:g}]")
    with rejected_input(args):
        problem = electric_car(args.nodes, distance=args.distance, duration=args.duration,
                               current_limit=args.current_limit, analytic_jacobians=not args.complex_step,
                               substeps=args.substeps, between_nodes=args.between_nodes,
                               gear_ratio_bounds=args.gear_ratio_bounds, **asdict(parameters))
    check_plot_path(args, problem.state_names)
    result = solve_problem(args, problem)
    print_summary(args, car_summary(result, distance=args.distance), car_details(result, parameters))
    inputs = {"command": "car", "nodes": args.nodes, "distance": args.distance, "duration": args.duration,
              "current_limit": args.current_limit, "parameters": asdict(parameters), "solver": args.solver,
              "max_iterations": args.max_iterations, "substeps": problem.substeps,
              "complex_step": args.complex_step, "between_nodes": args.between_nodes,
              "gear_ratio_bounds": args.gear_ratio_bounds}
    return write_outputs(args, result, inputs, panels=SEED_PANELS) or exit_status(result)
