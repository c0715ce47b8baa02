"""The brachistochrone: the fastest frictionless slide from rest at (0, 0) to (x_final, y_final), y downward.

States ``(x, y, v)``: horizontal position [m], depth [m] and speed [m/s];
controls ``(theta, t_f)``: the path angle from the downward vertical [rad] and
the final time [s].  In physical time ``t``

    dx/dt = v sin(theta),   dy/dt = v cos(theta),   dv/dt = g cos(theta).

**Free final time.**  The problem is posed on the normalised time
``tau = t / t_f`` in [0, 1] (``horizon = 1``), so every right-hand side is
multiplied by ``t_f``.  The textbook trick makes ``t_f`` an extra state with
zero derivative, but a :class:`~seqcvx.Problem` fixes the whole initial state
``x0``, so a state could never change its value.  ``t_f`` is therefore a second
control held equal on all intervals by the convex constraint
``U[1:, 1] == U[:-1, 1]``: the same discrete problem, a uniform grid in
physical time, with ``t_f`` a decision variable.

**Objective.**  ``COST_SCALE * t_f / t_line`` where ``t_line`` is the descent
time along the straight chord.  Being dimensionless, it makes the solve
behave the same for any size and gravity; its size matters because the merit
``J + virtual_weight * sum |defect|`` of :func:`~seqcvx.solve` needs
``virtual_weight`` above the dynamics' multipliers, which are about the size
of ``J``, yet not so far above that the merit ratio holds every step back.
Measured at N = 40 with the defaults (``virtual_weight = 300``) on five
geometries: ``COST_SCALE`` = 300 converges in 14-44 iterations, 100 needs
60-100+ and 1000 loses the exactness of the penalty (the iterate slides
to an infeasible, cheaper path).  The final time itself is ``result.u[0, 1]``.

No Jacobians are given: :class:`~seqcvx.Problem` differentiates the dynamics
by complex step (``np.sin``, ``np.cos`` and products are complex-safe).

**Known answer** (:func:`brachistochrone_time`): the cycloid
``x = R (phi - sin phi)``, ``y = R (1 - cos phi)`` through the end point, with
``phi = t sqrt(g / R)`` and ``theta = phi / 2``; the least time is
``T* = phi_f sqrt(R / g)`` where ``x_f / y_f = (phi_f - sin phi_f) / (1 - cos phi_f)``.
The discrete (ZOH) optimum approaches it from above as ``C / N^2``.
"""

from __future__ import annotations

import math
from typing import Any

import cvxpy as cp
import numpy as np
from scipy.optimize import brentq

from ..errors import ProblemDefinitionError
from ..problem import Problem
from .double_integrator import _positive

__all__ = ["COST_SCALE", "brachistochrone", "brachistochrone_time", "brachistochrone_trajectory"]

#: The objective is ``COST_SCALE * t_f / t_line`` (see the module docstring for why 300).
COST_SCALE = 300.0
#: Largest accepted ``x_final / y_final`` (the cycloid's end angle approaches 2 pi as the ratio grows).
_MAX_ASPECT = 1e6


class _BrachistochroneDynamics:
    """The time-scaled right-hand side, vectorised over rows; numpy arithmetic only (complex-step safe)."""

    def __init__(self, gravity: float) -> None:
        self.gravity = gravity

    def __call__(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        v, theta, t_f = x[:, 2], u[:, 0], u[:, 1]
        return t_f[:, None] * np.stack(
            [v * np.sin(theta), v * np.cos(theta), self.gravity * np.cos(theta)], axis=1)


def _geometry(x_final: Any, y_final: Any, gravity: Any) -> tuple[float, float, float]:
    """Validate the end point and gravity; return them as floats."""
    x_final = _positive(x_final, "x_final")
    y_final = _positive(y_final, "y_final")
    gravity = _positive(gravity, "gravity")
    if x_final / y_final > _MAX_ASPECT:
        raise ProblemDefinitionError(
            f"'x_final' / 'y_final' must be <= {_MAX_ASPECT:g}, got {x_final / y_final:.3g}.")
    return x_final, y_final, gravity


def _phi_minus_sin(phi: float) -> float:
    """``phi - sin(phi)`` without cancellation for small ``phi`` (Taylor series below 0.1)."""
    if phi >= 0.1:
        return phi - math.sin(phi)
    p2 = phi * phi
    return phi * p2 / 6.0 * (1.0 - p2 / 20.0 * (1.0 - p2 / 42.0 * (1.0 - p2 / 72.0 * (1.0 - p2 / 110.0))))


def _cycloid(x_final: float, y_final: float) -> tuple[float, float]:
    """The cycloid through the end point: its end angle ``phi_f`` [rad] and radius ``R`` [m]."""
    aspect = x_final / y_final

    def mismatch(phi: float) -> float:  # (phi - sin phi) / (1 - cos phi) - x_f / y_f, increasing on (0, 2 pi)
        return _phi_minus_sin(phi) / (2.0 * math.sin(0.5 * phi) ** 2) - aspect

    # At phi = min(aspect, 0.01) the ratio is about phi / 3 < aspect; near 2 pi it is about 4 pi / (2 pi - phi)^2.
    phi = brentq(mismatch, min(aspect, 1e-2), 2.0 * math.pi - 1e-7, xtol=1e-15, rtol=1e-15, maxiter=200)
    return phi, y_final / (2.0 * math.sin(0.5 * phi) ** 2)


def brachistochrone_time(x_final: float = 2.0, y_final: float = 1.0, gravity: float = 9.81) -> float:
    """The least descent time from rest at (0, 0) to ``(x_final, y_final)``: the cycloid's.

    Parameters
    ----------
    x_final : float
        Horizontal distance of the end point [m], finite and > 0.
    y_final : float
        Depth of the end point (y downward) [m], finite and > 0.
    gravity : float
        Gravitational acceleration g [m/s^2], finite and > 0.

    Returns
    -------
    float
        ``T* = phi_f sqrt(R / g)`` [s], ``phi_f`` and ``R`` from
        ``x_f / y_f = (phi_f - sin phi_f) / (1 - cos phi_f)``, ``R = y_f / (1 - cos phi_f)``.
    """
    x_final, y_final, gravity = _geometry(x_final, y_final, gravity)
    phi, radius = _cycloid(x_final, y_final)
    return phi * math.sqrt(radius / gravity)


def brachistochrone_trajectory(
    t: Any, x_final: float = 2.0, y_final: float = 1.0, gravity: float = 9.81
) -> tuple[np.ndarray, np.ndarray]:
    """The optimal (cycloid) states and path angle at physical times ``t``.

    Parameters
    ----------
    t : array_like, shape (M,)
        Physical times in [0, T*] [s] (see :func:`brachistochrone_time`).
    x_final, y_final : float
        End point [m], finite and > 0 (y downward).
    gravity : float
        Gravitational acceleration [m/s^2], finite and > 0.

    Returns
    -------
    states : ndarray, shape (M, 3)
        ``(x, y, v)`` [m, m, m/s]: ``R (phi - sin phi)``, ``R (1 - cos phi)``,
        ``2 sqrt(g R) sin(phi / 2)`` with ``phi = t sqrt(g / R)``.
    theta : ndarray, shape (M,)
        Path angle from the downward vertical, ``phi / 2`` [rad].
    """
    x_final, y_final, gravity = _geometry(x_final, y_final, gravity)
    _, radius = _cycloid(x_final, y_final)
    phi = np.asarray(t, dtype=float) * math.sqrt(gravity / radius)
    states = np.stack([radius * (phi - np.sin(phi)), radius * (1.0 - np.cos(phi)),
                       2.0 * math.sqrt(gravity * radius) * np.sin(0.5 * phi)], axis=-1)
    return states, 0.5 * phi


def brachistochrone(N: int = 40, *, x_final: float = 2.0, y_final: float = 1.0, gravity: float = 9.81) -> Problem:
    """The brachistochrone as a free-final-time :class:`~seqcvx.Problem` on ``tau = t / t_f`` in [0, 1].

    Minimise ``COST_SCALE * t_f / t_line`` subject to the time-scaled dynamics
    from rest at the origin, ``(x, y)(1) = (x_final, y_final)``, ``t_f``
    equal on all intervals, ``0 <= theta <= pi`` and ``t_f >= 0``.  The initial
    guess is the straight chord (constant ``theta`` and its descent time
    ``t_line``), which reaches the end point exactly.  No Jacobians (complex step).

    Parameters
    ----------
    N : int
        Number of ZOH intervals (validated by :class:`~seqcvx.Problem`).
    x_final : float
        Horizontal distance of the end point [m], finite and > 0.
    y_final : float
        Depth of the end point, y downward [m], finite and > 0.
    gravity : float
        Gravitational acceleration g [m/s^2], finite and > 0.

    Returns
    -------
    Problem
        States ``(x, y, v)`` [m, m, m/s], controls ``(theta, t_f)`` [rad, s],
        horizon 1 (normalised time).  The optimal ``t_f`` tends to
        :func:`brachistochrone_time` ``(x_final, y_final, gravity)``.
    """
    x_final, y_final, gravity = _geometry(x_final, y_final, gravity)
    chord = math.hypot(x_final, y_final)
    t_line = chord * math.sqrt(2.0 / (gravity * y_final))  # chord = (g cos(theta) / 2) t^2
    target = np.array([x_final, y_final])
    size = max(x_final, y_final)

    def constraints(X: cp.Expression, U: cp.Expression) -> list[cp.Constraint]:
        same_time = [U[1:, 1] == U[:-1, 1]] if U.shape[0] > 1 else []
        return [X[-1, :2] == target, *same_time]

    problem = Problem(
        _BrachistochroneDynamics(gravity), np.zeros(3), n_u=2, horizon=1.0, N=N,
        objective=lambda X, U: (COST_SCALE / t_line) * U[0, 1],
        constraints=constraints,
        u_bounds=([0.0, 0.0], [math.pi, np.inf]),
        x_scale=[size, size, math.sqrt(2.0 * gravity * size)],
        u_scale=[1.0, t_line],
        state_names=("x", "y", "v"),
        control_names=("theta", "t_f"),
        state_units=("m", "m", "m/s"),
        control_units=("rad", "s"),
        name="brachistochrone",
    )
    problem.initial_guess = np.tile([math.atan2(x_final, y_final), t_line], (problem.N, 1))
    return problem
