"""``seqcvx show FILE``: the summary of a result saved with ``--save`` (or :meth:`Result.save
<seqcvx.Result.save>`), the same as the solve printed, and its figures.
"""

from __future__ import annotations

import argparse
import os
import zipfile

from ..results.result_file import load_result
from .options import add_figure_options
from .running import check_plot_path, exit_status, guarded_write, print_summary, write_figures
from .summary import result_details, result_summary

__all__ = ["configure", "run"]


def configure(parser: argparse.ArgumentParser) -> None:
    """Give ``seqcvx show`` its description, its options and :func:`run` to run it.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    """
    parser.description = ("Print the summary of a result saved by 'seqcvx solve --save FILE' or 'seqcvx car "
                          "--save FILE' (or seqcvx.Result.save): status, cost, iterations, times, the "
                          "re-simulation check; draw its figures.")
    parser.epilog = ("Exit status: 0 when the saved result is a verified optimum; 1 otherwise, with "
                     "'seqcvx: STATUS: message' on standard error; 2 for bad options or a file that is missing "
                     "or not a saved result.")
    parser.add_argument("file", metavar="FILE", help="a .npz file written by --save or seqcvx.Result.save")
    output = parser.add_argument_group("output")
    add_figure_options(output)
    output.add_argument("-v", "--verbose", action="store_true",
                        help="add every state's re-simulation error and bound violation to the summary")
    parser.set_defaults(run=run, parser=parser)


def run(args: argparse.Namespace) -> int:
    """Read the saved result, print its summary, draw the figures asked for.

    Parameters
    ----------
    args : argparse.Namespace
        The options of ``seqcvx show``.

    Returns
    -------
    int
        The exit status: that of the solve that saved the result (0 for a verified optimum, else 1), or 1
        when a figure cannot be written.
    """
    if not os.path.isfile(args.file):
        args.parser.error(f"no such file: '{args.file}'")
    if not zipfile.is_zipfile(args.file):
        args.parser.error(f"'{args.file}' is not a saved seqcvx result: not a .npz archive")
    try:
        result = load_result(args.file)
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile) as exc:
        args.parser.error(f"'{args.file}' is not a saved seqcvx result: {exc}")
    check_plot_path(args, result.problem.state_names)
    print_summary(args, result_summary(result), result_details(result))
    return guarded_write(lambda: write_figures(args, result)) or exit_status(result)
