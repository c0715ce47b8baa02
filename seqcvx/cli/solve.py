"""``seqcvx solve TARGET``: solve the problem a function of a file or a module returns, or a ready-made one,
with the solver and output options of ``seqcvx car``; print the iteration log and the summary.

TARGET's forms are those of :func:`seqcvx.cli.loading.find_function`; ``--set NAME=VALUE`` gives the function
a keyword argument; ``--refine TOL`` solves it on meshes refined until the cost is within TOL of the continuous
optimum (:func:`seqcvx.refine`: a line per mesh, then the last mesh's summary and files).  A file that cannot
be loaded, a function that cannot be called with the values set or that returns no problem, and a problem the
library rejects are usage errors (exit status 2).
"""

from __future__ import annotations

import argparse
import sys

from ..refinement.refine import refine
from .loading import LoadError, build_problem, find_function, parse_settings
from .options import add_output_options, add_solver_options, positive_float
from .running import (
    check_plot_path,
    exit_status,
    print_summary,
    rejected_input,
    solve_problem,
    write_outputs,
)
from .summary import VERIFY_TOL, result_details, result_summary

__all__ = ["configure", "run"]


def configure(parser: argparse.ArgumentParser) -> None:
    """Give ``seqcvx solve`` its description, its options (those of ``seqcvx car`` that apply, and ``--set``)
    and :func:`run` to run it.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    """
    parser.description = (
        "Solve the problem that TARGET's function returns, by successive convexification, then re-simulate "
        "the controls (DOP853) to verify the solution.  TARGET is FILE.py (its function 'problem', or its only "
        "function), FILE.py:FUNCTION, MODULE:FUNCTION (imported from the current directory first), or the "
        "name of a ready-made problem (see 'seqcvx list').")
    parser.epilog = (
        "Output: the iteration log (one line per iteration), then the summary: status, cost, iterations, "
        "times, the re-simulation check, the bounds between the nodes.  Exit status: 0 for a verified optimum; "
        "1 otherwise, with 'seqcvx: STATUS: message' on standard error; 2 for bad options, a TARGET that "
        "cannot be loaded, a function that returns no problem, or a problem the library rejects.")
    parser.add_argument("target", metavar="TARGET", help="FILE.py, FILE.py:FUNCTION, MODULE:FUNCTION or a "
                                                         "ready-made problem's name")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="settings",
                        help="a keyword argument of the function, repeatable: the value is read as a Python "
                             "literal (50, 0.5, (1, 2), True), else kept as text; e.g. --set N=50")
    parser.add_argument("--refine", type=positive_float, metavar="TOL",
                        help="refine the mesh until the estimated relative error of the cost is below TOL "
                             "(seqcvx.refine; the objective must not depend on the grid: a state or T)")
    add_solver_options(parser)
    add_output_options(parser, verbose="add every state's re-simulation error and bound violation, and the time "
                                       "outside the convex solver, to the summary")
    parser.set_defaults(run=run, parser=parser)


def run(args: argparse.Namespace) -> int:
    """Build the problem TARGET names with the ``--set`` values, solve it, print the log and the summary,
    write the files.

    Parameters
    ----------
    args : argparse.Namespace
        The options of ``seqcvx solve``.

    Returns
    -------
    int
        The exit status (see :mod:`seqcvx.cli.running`).
    """
    try:
        settings = parse_settings(args.settings)
        function, label = find_function(args.target)
        with rejected_input(args):
            problem = build_problem(function, label, settings)
    except LoadError as exc:
        args.parser.error(str(exc))
    check_plot_path(args, problem.state_names)
    inputs = {"command": "solve", "target": args.target, "set": args.settings, "solver": args.solver,
              "max_iterations": args.max_iterations}
    if args.refine is None:
        result = solve_problem(args, problem)
        print_summary(args, result_summary(result), result_details(result))
        return write_outputs(args, result, inputs) or exit_status(result)
    with rejected_input(args):
        refinement = refine(problem, args.refine, solver=args.solver, max_iterations=args.max_iterations,
                            verify_tol=VERIFY_TOL)
    for number, mesh in enumerate(refinement.meshes, 1):
        print(f"mesh {number}: N = {mesh.N}, cost {mesh.cost:.10g}, estimate {mesh.estimate:.3g}, "
              f"{mesh.iterations} iterations, {mesh.status.name}")
    print(f"refinement: {refinement.message}\n")
    result = refinement.result
    print_summary(args, result_summary(result), result_details(result))
    status = write_outputs(args, result, inputs | {"refine": args.refine}) or exit_status(result)
    if status == 0 and not refinement.converged:
        print(f"seqcvx: the refinement did not converge: {refinement.message}", file=sys.stderr)
        return 1
    return status
