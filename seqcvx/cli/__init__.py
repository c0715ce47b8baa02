"""The command line, ``seqcvx``: the top layer, it may import every other one.

Heavy libraries (cvxpy, matplotlib, dask) are imported only by the commands that need them, so that
``seqcvx --help`` answers at once.
"""

__all__: list[str] = []
