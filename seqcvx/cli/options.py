"""The options the commands share and the parsers of their values (argparse ``type=`` functions).

``seqcvx car`` and ``seqcvx solve`` take the same solver and output options (:func:`add_solver_options`,
:func:`add_output_options`); ``seqcvx show`` takes the figure options (:func:`add_figure_options`).  Defaults
are read from the signature of :func:`~seqcvx.solve`, never copied.
"""

from __future__ import annotations

import argparse
import inspect
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["default", "number", "positive_int", "positive_float", "output_file", "figure_file", "archive_file",
           "values", "add_solver_options", "add_figure_options", "add_output_options"]


def default(function: Callable[..., Any], name: str) -> Any:
    """The default value of a parameter.

    Parameters
    ----------
    function : callable
        The function.
    name : str
        The name of one of its parameters.

    Returns
    -------
    object
        The parameter's default value.
    """
    return inspect.signature(function).parameters[name].default


def number(text: str, kind: type[int] | type[float]) -> int | float:
    """A number option's value.

    Parameters
    ----------
    text : str
        The text given.
    kind : type
        ``int`` or ``float``.

    Returns
    -------
    int or float
        ``kind(text)``.

    Raises
    ------
    argparse.ArgumentTypeError
        If ``text`` is not a number of that kind (the message says what was expected).
    """
    try:
        return kind(text)
    except ValueError:
        expected = "an integer" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None


def positive_int(text: str) -> int:
    """An integer option's value, at least 1.

    Parameters
    ----------
    text : str
        The text given.

    Returns
    -------
    int

    Raises
    ------
    argparse.ArgumentTypeError
        If ``text`` is not an integer >= 1.
    """
    value = number(text, int)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


def positive_float(text: str) -> float:
    """A number option's value, finite and positive.

    Parameters
    ----------
    text : str
        The text given.

    Returns
    -------
    float

    Raises
    ------
    argparse.ArgumentTypeError
        If ``text`` is not a finite positive number.
    """
    value = number(text, float)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite positive number, got {text!r}")
    return value


def output_file(text: str) -> Path:
    """A file to write, in a directory that exists.

    Parameters
    ----------
    text : str
        The path given.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    argparse.ArgumentTypeError
        If the file's directory does not exist.
    """
    path = Path(text)
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"directory '{path.parent}' does not exist")
    return path


def figure_file(text: str) -> Path:
    """A figure file to write: its directory exists and matplotlib writes its format (PNG without an extension).

    Parameters
    ----------
    text : str
        The path given.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    argparse.ArgumentTypeError
        If the directory does not exist or the extension is not a format matplotlib writes.
    """
    from matplotlib.backend_bases import FigureCanvasBase

    path = output_file(text)
    formats = FigureCanvasBase.get_supported_filetypes()
    suffix = path.suffix[1:].lower()
    if suffix and suffix not in formats:
        raise argparse.ArgumentTypeError(f"unknown figure format '{suffix}'; use one of {', '.join(sorted(formats))}")
    return path


def archive_file(text: str) -> Path:
    """A result file to write with :meth:`Result.save <seqcvx.Result.save>`: ``.npz``, in a directory that exists.

    Parameters
    ----------
    text : str
        The path given.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    argparse.ArgumentTypeError
        If the directory does not exist or the name does not end in ``.npz``.
    """
    path = output_file(text)
    if path.suffix != ".npz":
        raise argparse.ArgumentTypeError(f"must end in .npz (a NumPy archive), got '{text}'")
    return path


def values(parse: Callable[[str], float]) -> Callable[[str], list[float]]:
    """The parser of the values a swept option takes: one value, a list ``a,b,c`` or a range ``start:stop:count``.

    Parameters
    ----------
    parse : callable
        The parser of one value (raises :class:`argparse.ArgumentTypeError` for a bad one).

    Returns
    -------
    callable
        ``text -> list of float``; a range gives ``count`` values evenly spaced from ``start`` to ``stop``,
        each checked by ``parse``.
    """
    import numpy as np

    def parsed(text: str) -> list[float]:
        if text.count(":") == 2:
            start, stop, count = text.split(":")
            amount = number(count, int)
            if amount < 1:
                raise argparse.ArgumentTypeError(f"the count of {text!r} must be an integer >= 1, got {amount}")
            return [parse(f"{value!r}") for value in np.linspace(parse(start), parse(stop), amount).tolist()]
        if ":" in text:
            raise argparse.ArgumentTypeError(f"a range is start:stop:count, got {text!r}")
        return [parse(item) for item in text.split(",")]

    return parsed


def add_solver_options(parser: argparse.ArgumentParser) -> None:
    """Add the group "solver": ``--solver`` (the solvers that can solve a QP subproblem) and ``--max-iterations``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    """
    from ..backends import available_solvers
    from ..iteration.solve import solve

    solving = parser.add_argument_group("solver")
    solving.add_argument("--solver", choices=available_solvers(), default=default(solve, "solver"),
                         help="convex solver for the subproblems, one that takes a QP; a problem whose constraints "
                              "need second-order or other cones takes fewer, and the error lists them "
                              "(default: %(default)s)")
    solving.add_argument("--max-iterations", type=positive_int, default=default(solve, "max_iterations"),
                         metavar="K", help="largest number of subproblems (default: %(default)d)")


def add_figure_options(group: argparse._ArgumentGroup) -> None:
    """Add ``--plot FILE``, ``--plot-path X Y`` and ``--plot-convergence FILE`` to ``group``.

    Parameters
    ----------
    group : argparse argument group
        The command's output group.
    """
    group.add_argument("--plot", type=figure_file, metavar="FILE",
                       help="save the solution figure (states and controls, nodes and re-simulation; with "
                            "--plot-path, one state against another); the format follows the extension (default PNG)")
    group.add_argument("--plot-path", nargs=2, metavar=("X", "Y"),
                       help="make the --plot figure the path of state Y against state X (by name), e.g. a "
                            "vehicle's x-y path")
    group.add_argument("--plot-convergence", type=figure_file, metavar="FILE",
                       help="save the convergence figure (merit, defects, step, trust weight per iteration)")


def add_output_options(parser: argparse.ArgumentParser, *, verbose: str) -> argparse._ArgumentGroup:
    """Add the group "output" of a command that solves: the figures, ``--json``, ``--save``, ``-q`` and ``-v``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    verbose : str
        What ``--verbose`` adds to the summary, for its help.

    Returns
    -------
    argparse argument group
        The group, for options of the command's own.
    """
    output = parser.add_argument_group("output")
    add_figure_options(output)
    output.add_argument("--json", type=output_file, metavar="FILE",
                        help="save the full result as JSON (schema: seqcvx.results.result_json.result_to_dict), "
                             "with the options of this run under 'inputs'")
    output.add_argument("--save", type=archive_file, metavar="FILE",
                        help="save the result as a .npz file (seqcvx.load_result reads it; seqcvx show prints it)")
    amount = output.add_mutually_exclusive_group()
    amount.add_argument("-q", "--quiet", action="store_true", help="print the summary only, without the iteration log")
    amount.add_argument("-v", "--verbose", action="store_true", help=verbose)
    return output
