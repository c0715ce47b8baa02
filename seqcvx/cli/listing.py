"""``seqcvx list``: the ready-made problems of :data:`seqcvx.models.catalogue.CATALOGUE`, one line each.

It imports neither cvxpy nor NumPy: the catalogue is data.
"""

from __future__ import annotations

import argparse

from ..models.catalogue import CATALOGUE

__all__ = ["configure", "catalogue_lines", "run"]


def configure(parser: argparse.ArgumentParser) -> None:
    """Give ``seqcvx list`` its description and :func:`run` to run it.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    """
    parser.description = ("List the ready-made problems of seqcvx.models: name, what it is, its default size. "
                          "'seqcvx solve NAME' solves one, '--set N=50' and the like change its arguments.")
    parser.set_defaults(run=run, parser=parser)


def catalogue_lines() -> list[str]:
    """The lines of ``seqcvx list``.

    Returns
    -------
    list of str
        One line per ready-made problem: its name, its default size and what it is, in columns.
    """
    name = max(len(entry.name) for entry in CATALOGUE.values())
    size = max(len(entry.size) for entry in CATALOGUE.values())
    return [f"{entry.name:<{name}}  {entry.size:<{size}}  {entry.summary}" for entry in CATALOGUE.values()]


def run(args: argparse.Namespace) -> int:
    """Print the ready-made problems.

    Parameters
    ----------
    args : argparse.Namespace
        The options of ``seqcvx list`` (none of its own).

    Returns
    -------
    int
        0.
    """
    print("\n".join(catalogue_lines()))
    return 0
