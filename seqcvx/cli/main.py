"""The ``seqcvx`` command line (also ``python -m seqcvx``): the parser and the dispatch to the commands.

Each command is a module of :mod:`seqcvx.cli` (:data:`COMMANDS`) with a ``configure(parser)`` that adds its
options and sets ``run``.  Only the command being run is configured and imported, so that ``seqcvx --help``
and ``seqcvx list`` import neither cvxpy nor matplotlib and answer at once.

Exit status: 0 for a verified optimum; 1 when the solve ends otherwise, with ``seqcvx: STATUS: message`` as
the last line on standard error; 2 for bad options or a problem the library rejects, with an argparse-style
message (see :mod:`seqcvx.cli.running`).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Collection, Sequence

from .. import __version__

__all__ = ["COMMANDS", "build_parser", "main"]

#: The commands in the order ``seqcvx --help`` lists them: name -> (its module in seqcvx.cli, one-line help).
COMMANDS: dict[str, tuple[str, str]] = {
    "car": ("car", "solve the electric car: least battery energy to cover a distance in a given time"),
    "solve": ("solve", "solve your problem (FILE.py, FILE.py:FUNCTION, MODULE:FUNCTION) or a ready-made one"),
    "list": ("listing", "list the ready-made problems that 'seqcvx solve NAME' solves"),
    "show": ("show", "print the summary of a result saved with --save, and draw it"),
    "sweep": ("sweep", "solve a model for many values of its inputs (seqcvx.sweep)"),
}


def build_parser(commands: Collection[str] | None = None) -> argparse.ArgumentParser:
    """The parser of ``seqcvx``.

    Parameters
    ----------
    commands : collection of str, optional
        Configure only these commands' parsers, importing only their modules (the others are listed with
        their help, without their options); None configures them all.

    Returns
    -------
    argparse.ArgumentParser
        Every command's parser sets ``run`` (a function of the parsed options returning the exit
        status) and ``parser`` (its own parser, for its usage errors).
    """
    parser = argparse.ArgumentParser(
        prog="seqcvx",
        description="Nonlinear optimal control by successive convexification, verified by re-simulation.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(title="commands", metavar="COMMAND", required=True)
    for name, (module, text) in COMMANDS.items():
        subparser = subparsers.add_parser(name, help=text, description=text)
        if commands is None or name in commands:
            importlib.import_module(f".{module}", __package__).configure(subparser)
    return parser


def _command(argv: Sequence[str]) -> str | None:
    """The command ``argv`` runs: its first word that is not an option (``seqcvx`` itself has no option with a
    value), if it is one of :data:`COMMANDS`."""
    word = next((word for word in argv if not word.startswith("-")), None)
    return word if word in COMMANDS else None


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
    argv = sys.argv[1:] if argv is None else list(argv)
    command = _command(argv)
    args = build_parser([] if command is None else [command]).parse_args(argv)
    try:
        return args.run(args)
    except BrokenPipeError:
        # The reader went away (``seqcvx car | head``): stop quietly, as Python's docs advise.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1

