"""The evaluation engines: the Runge-Kutta flow of one interval and its exact derivatives, batched over the
intervals, by numpy (the user's Jacobians or complex step at every stage) or by CasADi (the user's functions
traced once, derivatives and second derivatives generated); :func:`~seqcvx.evaluation.engine.engine_for` chooses.

It may import :mod:`seqcvx.problem` and :mod:`seqcvx.errors`; nothing of the transcription or above (the
flow model it evaluates is passed in).
"""

__all__: list[str] = []
