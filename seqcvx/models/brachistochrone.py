"""The brachistochrone: the fastest frictionless slide from rest at (0, 0) to (x_final, y_final), y downward.

States ``(x, y, v)``: horizontal position [m], depth [m] and speed [m/s];
control ``theta``: the path angle from the downward vertical [rad].  In physical time ``t``

    dx/dt = v sin(theta),   dy/dt = v cos(theta),   dv/dt = g cos(theta).

**Free final time.**  The horizon is the pair ``(0.1 t_line, 10 t_line)`` (``t_line`` the
descent time along the straight chord), so the final time ``T`` is a decision variable
(time dilation on the normalised grid, see :mod:`seqcvx.transcription.flow_model`) and the objective is
``T`` itself, in seconds: ``Result.final_time`` is the descent time and ``Result.t`` the
physical node times.  The initial guess is the straight chord (constant ``theta``) with its
own descent time ``t_line``, which reaches the end point exactly.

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

import numpy as np
from scipy.optimize import brentq

from ..errors import ProblemDefinitionError
from ..problem.problem import Problem
from .double_integrator import _positive

__all__ = ["brachistochrone", "brachistochrone_time", "brachistochrone_trajectory", "straight_line_time"]

#: Largest accepted ``x_final / y_final`` (the cycloid's end angle approaches 2 pi as the ratio grows).
_MAX_ASPECT = 1e6


class _BrachistochroneDynamics:
    """The right-hand side in physical time, vectorised over rows; numpy arithmetic only (complex-step safe)."""

    def __init__(self, gravity: float) -> None:
        self.gravity = gravity

    def __call__(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        v, theta = x[:, 2], u[:, 0]
        return np.stack([v * np.sin(theta), v * np.cos(theta), self.gravity * np.cos(theta)], axis=1)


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
    """The brachistochrone as a free-final-time :class:`~seqcvx.Problem`: minimise the descent time ``T``.

    Subject to the dynamics from rest at the origin, ``(x, y)(T) = (x_final, y_final)`` and
    ``0 <= theta <= pi``, with ``T`` free in ``(0.1 t_line, 10 t_line)``.  The initial guess is
    the straight chord (constant ``theta`` and its descent time ``t_line``), which reaches the
    end point exactly.  No Jacobians (complex step).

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
        States ``(x, y, v)`` [m, m, m/s], control ``theta`` [rad], free final time [s]; the
        optimal final time tends to :func:`brachistochrone_time` ``(x_final, y_final, gravity)``.
    """
    x_final, y_final, gravity = _geometry(x_final, y_final, gravity)
    t_line = straight_line_time(x_final, y_final, gravity)
    target = np.array([x_final, y_final])
    size = max(x_final, y_final)
    problem = Problem(
        _BrachistochroneDynamics(gravity), np.zeros(3), n_u=1, horizon=(0.1 * t_line, 10.0 * t_line), N=N,
        objective=lambda X, U, T: T,
        constraints=lambda X, U, T: [X[-1, :2] == target],
        u_bounds=([0.0], [math.pi]),
        x_scale=[size, size, math.sqrt(2.0 * gravity * size)],
        state_names=("x", "y", "v"),
        control_names=("theta",),
        state_units=("m", "m", "m/s"),
        control_units=("rad",),
        name="brachistochrone",
    )
    problem.initial_guess = {"u": np.full((problem.N, 1), math.atan2(x_final, y_final)), "final_time": t_line}
    return problem


def straight_line_time(x_final: float = 2.0, y_final: float = 1.0, gravity: float = 9.81) -> float:
    """The descent time along the straight chord from rest: ``chord = (g cos(theta) / 2) t^2``.

    Parameters
    ----------
    x_final : float
        Horizontal distance of the end point [m], finite and > 0.
    y_final : float
        Depth of the end point, y downward [m], finite and > 0.
    gravity : float
        Gravitational acceleration g [m/s^2], finite and > 0.

    Returns
    -------
    float
        ``hypot(x_final, y_final) * sqrt(2 / (gravity * y_final))`` [s].
    """
    x_final, y_final, gravity = _geometry(x_final, y_final, gravity)
    return math.hypot(x_final, y_final) * math.sqrt(2.0 / (gravity * y_final))
