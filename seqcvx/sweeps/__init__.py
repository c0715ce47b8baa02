"""Sweeps above :func:`~seqcvx.solve`: :func:`~seqcvx.sweep` (the grid, runs of neighbours, warm starts), its
table (:class:`~seqcvx.SweepRow`, :class:`~seqcvx.SweepTable`: CSV, pandas, figure), the executors (serial, local
processes that survive a dead worker, Dask) and the text progress bar.

It may import every layer below it (the problem, the iteration, the results); nothing imports it but the command
line and :mod:`seqcvx` itself.
"""

__all__: list[str] = []
