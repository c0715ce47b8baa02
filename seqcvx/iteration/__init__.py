"""The iteration: :func:`~seqcvx.solve`'s loop and the parts it judges with — the initial guess, the convex
subproblem and the user's cvxpy program inside it, the adaptive L1 penalties, the Lagrangian's curvature and its
Riccati convexification, the proximal trust weight, the derivative checks and the diagnosis of a failed solve.

It may import :mod:`seqcvx.problem`, :mod:`seqcvx.transcription`, :mod:`seqcvx.backends`, :mod:`seqcvx.results`
and :mod:`seqcvx.errors`; never :mod:`seqcvx.sweeps`, :mod:`seqcvx.models` or :mod:`seqcvx.cli`.
"""

__all__: list[str] = []
