"""The transcription: the dynamics on extended controls (a free final time and the parameters beside the controls),
the batched Runge–Kutta flow and its exact derivatives, Newton shooting, the independent re-simulation
(:func:`~seqcvx.simulate`), and the path constraints' linearisation and the points between nodes they hold at.

It may import :mod:`seqcvx.problem` and :mod:`seqcvx.errors`; nothing of the iteration or the results.
"""

__all__: list[str] = []
