"""Exceptions raised by seqcvx, one class per kind of failure.

Every error that reports bad input subclasses :class:`ValueError`; errors that
arise while solving subclass :class:`RuntimeError`.  Messages name the argument
at fault and say what was expected.
"""

from __future__ import annotations

__all__ = [
    "ProblemDefinitionError",
    "DynamicsError",
    "NonFiniteError",
    "TracingError",
    "ConstraintError",
    "SolverUnavailableError",
]


class ProblemDefinitionError(ValueError):
    """An argument of a :class:`~seqcvx.Problem` or of :func:`~seqcvx.solve` is invalid."""


class DynamicsError(ValueError):
    """The user's dynamics or Jacobians returned something unusable.

    Raised for a wrong shape, a wrong dtype, or non-finite values; the message
    says which callable, which node and which state.
    """


class NonFiniteError(DynamicsError):
    """The user's dynamics, Jacobians or path constraints returned a non-finite value (overflow, NaN).

    Where the guess or the re-simulation meets one it is raised; where a trial step's does, the step is
    rejected as far too long and a shorter one is tried.
    """


class TracingError(DynamicsError):
    """The user's dynamics or path constraints did not return CasADi expressions when called on its symbols.

    Raised by ``solve(..., engine="casadi")``; with ``engine="auto"`` the solve evaluates them with numpy
    instead and says so in ``Result.message``.  The message names the function and what it raised.
    """


class ConstraintError(ValueError):
    """A user objective or constraint is not convex, not DPP, or has the wrong shape."""


class SolverUnavailableError(ValueError):
    """The requested convex solver is unknown or not installed."""
