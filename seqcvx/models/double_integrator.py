"""The minimum-energy double integrator: move a unit mass ``distance`` metres in ``duration`` seconds, rest to rest.

States ``(p, v)``: position [m] and velocity [m/s]; control ``a``: the
acceleration (force per unit mass) [m/s^2], unbounded:

    dp/dt = v,
    dv/dt = a.

The objective is the control energy ``integral of a^2 dt``, which for
zero-order-hold controls is exactly ``dt * sum_k a_k^2``.  The dynamics are
linear and the user's analytic Jacobians are passed to :class:`~seqcvx.Problem`
(constant matrices), so the convex subproblem is the exact problem and the
iteration only has to walk through its proximal trust region.

Known answers (:func:`double_integrator_energy`): the continuous optimum is
``a(t) = (6 d / T^2) (1 - 2 t / T)`` with energy ``J* = 12 d^2 / T^3``; the
optimum over N ZOH intervals, a least-norm problem, has energy
``J_N = J* N^2 / (N^2 - 1)``, so the transcription error is ``J* / (N^2 - 1)``.
"""

from __future__ import annotations

from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import ProblemDefinitionError
from ..problem.problem import Problem
from .oscillator import _finite

__all__ = ["double_integrator", "double_integrator_energy", "double_integrator_control", "min_time_double_integrator",
           "minimum_time"]


def _positive(value: Any, name: str) -> float:
    """Return ``value`` as a finite float > 0 or raise naming ``name``."""
    value = _finite(value, name)
    if value <= 0:
        raise ProblemDefinitionError(f"'{name}' must be > 0, got {value}.")
    return value


def _intervals(N: Any) -> int:
    """Return ``N`` as an int >= 2 or raise: one constant acceleration cannot move and stop at rest."""
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 2:
        raise ProblemDefinitionError(f"'N' must be an integer >= 2 (rest to rest needs two intervals), got {N!r}.")
    return int(N)


def _dynamics(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``(v, a)`` for every row: x of shape (K, 2), u of shape (K, 1), result (K, 2)."""
    return np.stack([x[:, 1], u[:, 0]], axis=1)


def _jacobians(x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The constant ``A = [[0, 1], [0, 0]]`` and ``B = [[0], [1]]``, shapes (K, 2, 2) and (K, 2, 1)."""
    K = x.shape[0]
    A = np.zeros((K, 2, 2))
    A[:, 0, 1] = 1.0
    B = np.zeros((K, 2, 1))
    B[:, 1, 0] = 1.0
    return A, B


def double_integrator_energy(distance: float = 1.0, duration: float = 1.0, N: int | None = None) -> float:
    """The optimal control energy of the rest-to-rest double integrator, in closed form.

    Parameters
    ----------
    distance : float
        Distance d to travel [m], finite and > 0.
    duration : float
        Time T to travel it [s], finite and > 0.
    N : int, optional
        Number of ZOH intervals (>= 2).  Without it, the continuous optimum.

    Returns
    -------
    float
        ``12 d^2 / T^3`` [m^2/s^3] (continuous), or ``12 d^2 / T^3 * N^2 / (N^2 - 1)``,
        the exact optimum of :func:`double_integrator` with N intervals.
    """
    distance = _positive(distance, "distance")
    duration = _positive(duration, "duration")
    energy = 12.0 * distance**2 / duration**3
    if N is None:
        return energy
    N = _intervals(N)
    return energy * N**2 / (N**2 - 1.0)


def double_integrator_control(t: Any, distance: float = 1.0, duration: float = 1.0) -> np.ndarray:
    """The continuous optimal acceleration ``a(t) = (6 d / T^2) (1 - 2 t / T)``.

    Parameters
    ----------
    t : array_like, shape (M,)
        Times in [0, T] [s].
    distance : float
        Distance d [m], finite and > 0.
    duration : float
        Duration T [s], finite and > 0.

    Returns
    -------
    ndarray, shape (M,)
        The acceleration [m/s^2].
    """
    distance = _positive(distance, "distance")
    duration = _positive(duration, "duration")
    return 6.0 * distance / duration**2 * (1.0 - 2.0 * np.asarray(t, dtype=float) / duration)


def double_integrator(N: int = 20, *, distance: float = 1.0, duration: float = 1.0) -> Problem:
    """The minimum-energy rest-to-rest double integrator as a :class:`~seqcvx.Problem`.

    Minimise ``dt * sum_k a_k^2`` (the exact ``integral of a^2 dt`` for ZOH
    controls) subject to ``p' = v``, ``v' = a`` from rest at 0, and
    ``p(T) = distance``, ``v(T) = 0``.  Analytic Jacobians are given.

    Parameters
    ----------
    N : int
        Number of ZOH intervals, >= 2.
    distance : float
        Distance d to travel [m], finite and > 0.
    duration : float
        Time T to travel it [s], finite and > 0.

    Returns
    -------
    Problem
        States ``(p, v)`` [m, m/s], control ``a`` [m/s^2]; the optimum is
        :func:`double_integrator_energy` ``(distance, duration, N)``.
    """
    N = _intervals(N)
    distance = _positive(distance, "distance")
    duration = _positive(duration, "duration")
    target = np.array([distance, 0.0])

    def objective(X: cp.Expression, U: cp.Expression) -> cp.Expression:
        return (duration / N) * cp.sum_squares(U)

    return Problem(
        _dynamics, np.zeros(2), n_u=1, horizon=duration, N=N,
        objective=objective,
        constraints=lambda X, U: [X[-1] == target],
        jacobians=_jacobians,
        # Peak speed 1.5 d / T (at t = T / 2) and peak acceleration 6 d / T^2 (at both ends).
        x_scale=[distance, 1.5 * distance / duration],
        u_scale=[6.0 * distance / duration**2],
        state_names=("p", "v"),
        control_names=("a",),
        state_units=("m", "m/s"),
        control_units=("m/s^2",),
        name="double integrator",
    )


def minimum_time(distance: float = 1.0, acceleration: float = 1.0) -> float:
    """The least time to move ``distance`` rest to rest with ``|a| <= acceleration``: ``2 sqrt(d / a_max)``.

    Bang-bang: full acceleration for half the time, full deceleration for the other half.  With
    a zero-order hold on an even number of intervals it is also the exact discrete optimum
    (the switch falls on the middle node).

    Parameters
    ----------
    distance : float
        Distance d [m], finite and > 0.
    acceleration : float
        Bound a_max on ``|a|`` [m/s^2], finite and > 0.

    Returns
    -------
    float
        [s]
    """
    distance = _positive(distance, "distance")
    acceleration = _positive(acceleration, "acceleration")
    return 2.0 * float(np.sqrt(distance / acceleration))


def min_time_double_integrator(N: int = 20, *, distance: float = 1.0, acceleration: float = 1.0) -> Problem:
    """The minimum-time rest-to-rest double integrator as a free-final-time :class:`~seqcvx.Problem`.

    Minimise the final time ``T`` subject to ``p' = v``, ``v' = a`` from rest at 0,
    ``p(T) = distance``, ``v(T) = 0`` and ``|a| <= acceleration``, with ``T`` free in
    ``(0.05, 5)`` times the analytic optimum :func:`minimum_time`.  Analytic Jacobians.  The
    guess: ``a = 0`` (seqcvx's default, no motion) and ``T`` 2.5 times the optimum.

    Parameters
    ----------
    N : int
        Number of ZOH intervals, >= 2 (even for the exact bang-bang optimum).
    distance : float
        Distance d to travel [m], finite and > 0.
    acceleration : float
        Bound a_max on ``|a|`` [m/s^2], finite and > 0.

    Returns
    -------
    Problem
        States ``(p, v)`` [m, m/s], control ``a`` [m/s^2], free final time [s]; the optimum is
        :func:`minimum_time` ``(distance, acceleration)`` (N even).
    """
    N = _intervals(N)
    best = minimum_time(distance, acceleration)
    target = np.array([distance, 0.0])
    return Problem(
        _dynamics, np.zeros(2), n_u=1, horizon=(0.05 * best, 5.0 * best), N=N,
        objective=lambda X, U, T: T,
        constraints=lambda X, U, T: [X[-1] == target],
        jacobians=_jacobians,
        u_bounds=([-acceleration], [acceleration]),
        # Peak speed sqrt(d a_max), at the switch.
        x_scale=[distance, float(np.sqrt(distance * acceleration))],
        initial_guess={"final_time": 2.5 * best},
        state_names=("p", "v"),
        control_names=("a",),
        state_units=("m", "m/s"),
        control_units=("m/s^2",),
        name="minimum-time double integrator",
    )
