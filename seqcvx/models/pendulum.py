"""The pendulum swing-up: from hanging at rest to upright at rest with the least torque effort.

A point mass ``m`` on a massless rod of length ``l``, driven by a bounded torque ``tau`` at the
pivot.  States ``(theta, omega)``: the angle from the downward vertical [rad] and the angular
velocity [rad/s]; control ``tau`` [N m]:

    theta' = omega,   omega' = tau / (m l^2) - (g / l) sin(theta),   m = 1 kg, l = 1 m, g = 9.81 m/s^2,

``|tau| <= torque_limit``, from ``(0, 0)`` (hanging at rest) to ``(pi, 0)`` (upright at rest)
at the fixed time ``T``, minimising ``(T / N) sum_k tau_k^2`` (the exact integral of
``tau^2`` under a zero-order hold).  The torque bound is far below the ``m g l = 9.81 N m``
needed to lift the mass directly, so the optimum pumps energy in over several swings; the
problem has many local optima (the number and direction of the swings).

The problem as posed in the project's issue 10 (its two variants: ``T = 8 s``, ``|tau| <= 3``
and ``T = 10 s``, ``|tau| <= 2``, both on N = 100 intervals); no published optimum.
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np

from ..problem.problem import Problem
from ..problem.validation import count
from .double_integrator import _positive

__all__ = ["pendulum_swing_up", "pendulum_substeps"]

#: Gravitational acceleration g [m/s^2], mass m [kg] and rod length l [m].
_GRAVITY, _MASS, _LENGTH = 9.81, 1.0, 1.0


def _dynamics(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The torque-driven pendulum, vectorised: x of shape (K, 2), u of shape (K, 1), result (K, 2)."""
    return np.stack([x[:, 1], u[:, 0] / (_MASS * _LENGTH**2) - (_GRAVITY / _LENGTH) * np.sin(x[:, 0])], axis=1)


def pendulum_substeps(N: int) -> int:
    """The Runge-Kutta steps per interval of the swing-up: ``2 ceil(800 / N)``, twice the default.

    The swing-up amplifies small errors: with the default 800 steps over the horizon the
    transcription's nodes differ from an accurate re-simulation by 1.6e-6 (8 s) and 9e-6 (10 s) at
    N = 100, beyond the 1e-6 of verification; with 1600 by 9e-8 and 5e-7.

    Parameters
    ----------
    N : int
        Number of ZOH intervals, >= 1.

    Returns
    -------
    int
    """
    return 2 * math.ceil(800 / N)


def pendulum_swing_up(N: int = 100, *, duration: float = 8.0, torque_limit: float = 3.0) -> Problem:
    """The least-effort pendulum swing-up as a fixed-horizon :class:`~seqcvx.Problem`.

    Minimise ``(T / N) sum_k tau_k^2`` subject to ``theta'' = tau - 9.81 sin(theta)``
    (``m = l = 1``), ``|tau| <= torque_limit``, from ``(theta, omega) = (0, 0)`` to
    ``(pi, 0)`` at ``T = duration``.  No Jacobians (complex step).  The two variants of
    issue 10: ``pendulum_swing_up()`` (8 s, 3 N m) and
    ``pendulum_swing_up(duration=10.0, torque_limit=2.0)``.

    Default guess (seqcvx's): ``tau = 0`` (the middle of its bounds), so the pendulum hangs at
    rest all along: feasible for the dynamics, not for the terminal condition.

    Parameters
    ----------
    N : int
        Number of ZOH intervals (validated by :class:`~seqcvx.Problem`).
    duration : float
        The fixed final time T [s], finite and > 0.
    torque_limit : float
        Bound on ``|tau|`` [N m], finite and > 0.

    Returns
    -------
    Problem
        States ``(theta, omega)`` [rad, rad/s], control ``tau`` [N m].
    """
    duration = _positive(duration, "duration")
    torque_limit = _positive(torque_limit, "torque_limit")
    upright = np.array([math.pi, 0.0])

    def objective(X: cp.Expression, U: cp.Expression) -> cp.Expression:
        return (duration / N) * cp.sum_squares(U)

    return Problem(
        _dynamics, np.zeros(2), n_u=1, horizon=duration, N=N,
        objective=objective,
        constraints=lambda X, U: [X[-1] == upright],
        substeps=pendulum_substeps(count(N, "N", 1)),
        u_bounds=([-torque_limit], [torque_limit]),
        state_names=("theta", "omega"),
        control_names=("tau",),
        state_units=("rad", "rad/s"),
        control_units=("N m",),
        name="pendulum swing-up",
    )
