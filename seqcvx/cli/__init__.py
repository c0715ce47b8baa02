"""The command line, ``seqcvx``: the top layer, it may import every other one.

One module per job: :mod:`~seqcvx.cli.main` (the parser and the dispatch), one per command
(:mod:`~seqcvx.cli.car`, :mod:`~seqcvx.cli.solve`, :mod:`~seqcvx.cli.listing`, :mod:`~seqcvx.cli.show`,
:mod:`~seqcvx.cli.sweep`), and what they share: :mod:`~seqcvx.cli.options` (the options and their parsers),
:mod:`~seqcvx.cli.summary` (the summary of a result), :mod:`~seqcvx.cli.running` (solving, the files, the
exit status) and :mod:`~seqcvx.cli.loading` (the problem ``seqcvx solve`` names).

Heavy libraries (cvxpy, matplotlib, dask) are imported only by the commands that need them, so that
``seqcvx --help`` and ``seqcvx list`` answer at once.
"""

__all__: list[str] = []
