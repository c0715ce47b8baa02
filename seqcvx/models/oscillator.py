"""The Van der Pol oscillator, regulated to the origin with a bounded force.

States ``(x1, x2)``: position and velocity of the oscillator (dimensionless);
control ``u``, a bounded force added to the velocity equation:

    dx1/dt = x2,
    dx2/dt = mu (1 - x1^2) x2 - x1 + u.

No Jacobians are given, so :class:`~seqcvx.Problem` differentiates the
dynamics by complex step (a different code path from the electric car, which
gives analytic Jacobians).
"""

from __future__ import annotations

import math
from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import ProblemDefinitionError
from ..problem.problem import Problem

__all__ = ["van_der_pol"]


class _VanDerPolDynamics:
    """The right-hand side, vectorised over rows; plain numpy arithmetic (complex-step safe)."""

    def __init__(self, mu: float) -> None:
        self.mu = mu

    def __call__(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        x1, x2 = x[:, 0], x[:, 1]
        return np.stack([x2, self.mu * (1.0 - x1 * x1) * x2 - x1 + u[:, 0]], axis=1)


def _finite(value: Any, name: str) -> float:
    """Return ``value`` as a finite float or raise naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value):
        raise ProblemDefinitionError(f"'{name}' must be a finite number, got {value!r}.")
    return float(value)


def van_der_pol(
    N: int = 50,
    *,
    horizon: float = 4.0,
    mu: float = 1.0,
    x0: Any = (1.0, 0.0),
    control_limit: float = 1.0,
) -> Problem:
    """The Van der Pol regulation problem as a :class:`~seqcvx.Problem`.

    Minimise the discrete quadratic cost

        ``dt * (sum_{k=1..N} (x1_k^2 + x2_k^2) + sum_{k=0..N-1} u_k^2)``

    subject to the Van der Pol dynamics from ``x0``, ``|u| <= control_limit``
    and the terminal constraint ``x(T) = 0`` (both states).

    With the defaults (``x0 = (1, 0)``, ``mu = 1``, ``|u| <= 1``) the
    terminal constraint is reachable in ``horizon = 4``: seqcvx and an
    independent SLSQP single-shooting solve (``tests/test_van_der_pol.py``)
    both reach the origin, cost about 2.842 for ``N = 50``, with the control
    at its upper bound only for ``t`` in about [1, 1.4] and interior elsewhere.
    Shorter horizons, larger ``mu`` or ``x0`` farther out can make it
    unreachable (``horizon = 2`` already is), in which case
    :func:`~seqcvx.solve` reports :attr:`~seqcvx.Status.INFEASIBLE`.

    Parameters
    ----------
    N : int
        Number of ZOH intervals (validated by :class:`~seqcvx.Problem`).
    horizon : float
        Duration T [-] (dimensionless time), finite and > 0.
    mu : float
        Nonlinear damping parameter [-], finite and >= 0 (0 is the
        harmonic oscillator).
    x0 : array_like, shape (2,)
        Initial state ``(x1, x2)`` [-], finite.
    control_limit : float
        Bound on ``|u|`` [-], finite and > 0.

    Returns
    -------
    Problem
        States ``(x1, x2)``, control ``u``; no analytic Jacobians.
    """
    horizon = _finite(horizon, "horizon")
    if horizon <= 0:
        raise ProblemDefinitionError(f"'horizon' must be > 0, got {horizon}.")
    mu = _finite(mu, "mu")
    if mu < 0:
        raise ProblemDefinitionError(f"'mu' must be >= 0, got {mu}.")
    control_limit = _finite(control_limit, "control_limit")
    if control_limit <= 0:
        raise ProblemDefinitionError(f"'control_limit' must be > 0, got {control_limit}.")
    try:
        start = np.asarray(x0, dtype=float)
    except (TypeError, ValueError):
        raise ProblemDefinitionError(f"'x0' must be a pair of numbers, got {x0!r}.") from None
    if start.shape != (2,):
        raise ProblemDefinitionError(f"'x0' must have shape (2,), got {start.shape}.")
    if not np.all(np.isfinite(start)):
        raise ProblemDefinitionError(f"'x0' must be finite, got {start}.")

    def objective(X: cp.Expression, U: cp.Expression) -> cp.Expression:
        dt = horizon / N
        return dt * (cp.sum_squares(X[1:]) + cp.sum_squares(U))

    return Problem(
        _VanDerPolDynamics(mu), start, n_u=1, horizon=horizon, N=N,
        objective=objective,
        constraints=lambda X, U: [X[-1] == 0],
        u_bounds=([-control_limit], [control_limit]),
        state_names=("x1", "x2"),
        control_names=("u",),
        state_units=("-", "-"),
        control_units=("-",),
        name="Van der Pol",
    )
