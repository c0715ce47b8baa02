"""Mesh refinement above :func:`~seqcvx.solve`: :func:`~seqcvx.refine` solves on a grid, estimates each interval's
error (:mod:`seqcvx.transcription.interval_error`), splits and merges intervals (:mod:`.mesh`) and solves again from
the solution carried onto the new grid, until the estimate is below the tolerance.

It may import every layer below it (the problem, the transcription, the iteration, the results, the sweeps' warm
start); nothing imports it but the command line and :mod:`seqcvx` itself.
"""

__all__: list[str] = []
