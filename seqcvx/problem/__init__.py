"""The problem and the user's functions: :class:`~seqcvx.Problem`, the checks of its arguments, and complex-step
derivatives of the user's dynamics and path constraints.

The lowest layer: it may import only :mod:`seqcvx.errors` (and numpy, scipy, cvxpy).
"""

__all__: list[str] = []
