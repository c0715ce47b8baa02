"""What the commands that solve share: the iteration log, input errors as usage errors, the output files
and the exit status.

Exit status: 0 for a verified optimum; 1 when the solve ends otherwise, with ``seqcvx: STATUS: message`` as
the last line on standard error, or when an output file cannot be written; 2 (argparse's
``parser.error``) for bad options or a problem the library rejects.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from ..errors import ConstraintError, DynamicsError, ProblemDefinitionError, SolverUnavailableError
from ..iteration.solve import solve
from ..results.iteration_log import SUMMARY_LOGGER, verbose_output
from ..results.result import Result
from .summary import VERIFY_TOL

__all__ = ["INPUT_ERRORS", "rejected_input", "check_plot_path", "solve_problem", "print_summary",
           "write_figures", "write_outputs", "guarded_write", "exit_status"]

#: Errors by which the library rejects its input; the command line reports them as usage errors.
INPUT_ERRORS = (ProblemDefinitionError, ConstraintError, SolverUnavailableError, DynamicsError)


@contextlib.contextmanager
def rejected_input(args: argparse.Namespace) -> Iterator[None]:
    """Inside the block, an error by which the library rejects its input (:data:`INPUT_ERRORS`) is a usage error.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options (``args.parser`` is the command's parser).

    Yields
    ------
    None

    Raises
    ------
    SystemExit
        With status 2 and the error's message (and its notes) when the block raises one of :data:`INPUT_ERRORS`.
    """
    try:
        yield
    except INPUT_ERRORS as exc:
        notes = getattr(exc, "__notes__", ())
        args.parser.error(f"{exc} ({'; '.join(notes)})" if notes else str(exc))


def check_plot_path(args: argparse.Namespace, state_names: Sequence[str]) -> None:
    """Check ``--plot-path X Y`` before any solving: it needs ``--plot``, and X and Y must be states.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.
    state_names : sequence of str
        The problem's state names.

    Raises
    ------
    SystemExit
        With status 2 and a message naming the states, if the option is wrong.
    """
    if args.plot_path is None:
        return
    if args.plot is None:
        args.parser.error("argument --plot-path: give the figure's file with --plot FILE")
    unknown = [name for name in args.plot_path if name not in state_names]
    if unknown:
        args.parser.error(f"argument --plot-path: {', '.join(map(repr, unknown))} is not a state; the states are "
                              f"{', '.join(state_names)}")


def _without_closing_block(record: logging.LogRecord) -> bool:
    """Handler filter: drop the log's closing block (logger "seqcvx.summary"); the summary says it with units."""
    return record.name != SUMMARY_LOGGER.name


def solve_problem(args: argparse.Namespace, problem: Any) -> Result:
    """Solve ``problem`` with the options ``--solver`` and ``--max-iterations``, printing the iteration log
    to standard output unless ``--quiet``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.
    problem : Problem
        The problem.

    Returns
    -------
    Result

    Raises
    ------
    SystemExit
        With status 2 if the library rejects the problem or the options (:func:`rejected_input`).
    """
    with rejected_input(args), verbose_output(not args.quiet) as handler:
        if handler is not None:
            handler.addFilter(_without_closing_block)
        result = solve(problem, solver=args.solver, max_iterations=args.max_iterations, verify_tol=VERIFY_TOL)
    if not args.quiet:
        print()
    return result


def print_summary(args: argparse.Namespace, summary: Sequence[str], details: Sequence[str]) -> None:
    """Print the summary, and the details after it with ``--verbose``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.
    summary : sequence of str
        The summary's lines.
    details : sequence of str
        The lines ``--verbose`` adds (:func:`~seqcvx.cli.summary.result_details`, or the command's own).
    """
    print("\n".join(summary))
    if args.verbose:
        print("\n".join(details))


def write_figures(args: argparse.Namespace, result: Result, panels: Sequence[Sequence[str]] | None = None) -> None:
    """Draw the figures the options ask for: ``--plot`` (the path of ``--plot-path`` if given) and
    ``--plot-convergence``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.
    result : Result
        The result to draw.
    panels : sequence of sequence of str, optional
        The panels of the ``--plot`` figure (see :func:`seqcvx.results.plots.plot_result`); default one per
        state and control.

    Raises
    ------
    OSError
        If a file cannot be written.
    """
    if args.plot is not None:
        if args.plot_path is not None:
            figure = result.plot_path(*args.plot_path)
        else:
            figure = result.plot(**({} if panels is None else {"panels": panels}))
        figure.savefig(args.plot, dpi=120)
    if args.plot_convergence is not None:
        from ..results.plots import plot_convergence

        plot_convergence(result).savefig(args.plot_convergence, dpi=120)


def write_outputs(args: argparse.Namespace, result: Result, inputs: dict[str, Any],
                  panels: Sequence[Sequence[str]] | None = None) -> int:
    """Write the files the options ask for: the figures (:func:`write_figures`), ``--json`` and ``--save``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.
    result : Result
        The result.
    inputs : dict
        The options of the run, written under ``"inputs"`` in the JSON file.
    panels : sequence of sequence of str, optional
        The panels of the ``--plot`` figure.

    Returns
    -------
    int
        0, or 1 when a file cannot be written (with the reason on standard error).
    """
    from ..results.result_json import result_to_dict

    def write() -> None:
        write_figures(args, result, panels)
        if args.json is not None:
            data = result_to_dict(result)
            data["inputs"] = inputs
            args.json.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")
        if args.save is not None:
            result.save(args.save)

    return guarded_write(write)


def guarded_write(write: Callable[[], object]) -> int:
    """Write output files, and say so if they cannot be written.

    Parameters
    ----------
    write : callable
        Writes the files.

    Returns
    -------
    int
        0, or 1 when ``write`` raised an :class:`OSError` (with the reason on standard error).
    """
    try:
        write()
    except OSError as exc:
        print(f"seqcvx: cannot write the output: {exc}", file=sys.stderr)
        return 1
    return 0


def exit_status(result: Result) -> int:
    """The exit status of a solve: 0 for a verified optimum, else 1 after ``seqcvx: STATUS: message`` on
    standard error.

    Parameters
    ----------
    result : Result
        The result.

    Returns
    -------
    int
    """
    if result.success:
        return 0
    print(f"seqcvx: {result.status.name}: {result.message}", file=sys.stderr)
    return 1
