"""A feasibility problem: move a double integrator to rest 1 m away in 3 s, nothing to minimise.

States ``(p, v)`` [m, m/s], control the acceleration ``a`` [m/s^2]:

    p' = v,   v' = a,   |a| <= 1,

from rest at 0 to rest at ``distance`` at the fixed time ``duration``, objective 0: every
feasible trajectory is optimal.  Feasible exactly when ``duration`` is at least the least time
``2 sqrt(distance / 1)`` (bang-bang; 2 s for 1 m, also on any even number of ZOH intervals),
so 3 s leaves room.

Its default guess, seqcvx's (``a = 0``, the middle of its bounds), is the mass at rest: the
forward rollout satisfies the dynamics exactly but not the terminal condition, and the objective
gives no direction.  The dynamics are linear (analytic Jacobians), so the first convex
subproblem is the exact problem: a method that accepts its answer is done in one step.
"""

from __future__ import annotations

import math

import numpy as np

from ..problem.problem import Problem
from .double_integrator import _dynamics as _double_integrator
from .double_integrator import _intervals, _jacobians, _positive

__all__ = ["double_integrator_feasibility"]


def double_integrator_feasibility(N: int = 20, *, distance: float = 1.0, duration: float = 3.0) -> Problem:
    """Reach rest at ``distance`` in ``duration`` with ``|a| <= 1``, zero objective, as a :class:`~seqcvx.Problem`.

    Minimise 0 subject to ``p' = v``, ``v' = a``, ``|a| <= 1``, from rest at 0 to
    ``p(T) = distance``, ``v(T) = 0``.  Analytic Jacobians.

    Parameters
    ----------
    N : int
        Number of ZOH intervals, >= 2.
    distance : float
        Distance d [m], finite and > 0.
    duration : float
        Fixed final time T [s], finite and > 0; feasible when ``T >= 2 sqrt(d)`` (N even).

    Returns
    -------
    Problem
        States ``(p, v)`` [m, m/s], control ``a`` [m/s^2]; default guess ``a = 0``.
    """
    N = _intervals(N)
    distance = _positive(distance, "distance")
    duration = _positive(duration, "duration")
    target = np.array([distance, 0.0])
    return Problem(
        _double_integrator, np.zeros(2), n_u=1, horizon=duration, N=N,
        objective=lambda X, U: 0.0,
        constraints=lambda X, U: [X[-1] == target],
        jacobians=_jacobians,
        u_bounds=([-1.0], [1.0]),
        # The peak speed of the bang-bang motion at |a| = 1: sqrt(d).
        x_scale=[distance, math.sqrt(distance)],
        state_names=("p", "v"),
        control_names=("a",),
        state_units=("m", "m/s"),
        control_units=("m/s^2",),
        name="double integrator feasibility",
    )
