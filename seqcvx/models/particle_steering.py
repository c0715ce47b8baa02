"""The particle steering problem of COPS 3.0: reach a height and a horizontal velocity in least time.

COPS 3.0 problem 9 (E. D. Dolan, J. J. Moré and T. S. Munson, *Benchmarking Optimization
Software with COPS 3.0*, Argonne National Laboratory, ANL/MCS-TM-273, 2004, §9), after
Bryson and Ho, *Applied Optimal Control* (1975): a particle pushed by a thrust of constant
magnitude ``a`` whose direction ``u`` is the control.  Dimensionless, as in COPS.  States
``(x1, x2, x3, x4)``: horizontal and vertical position, horizontal and vertical velocity:

    x1' = x3,   x2' = x4,   x3' = a cos(u),   x4' = a sin(u),   a = 100,

``|u| <= pi/2``, from rest at the origin to ``x2 = 5``, ``x3 = 45``, ``x4 = 0`` (``x1`` free),
minimising the final time.

The formulation is COPS's AMPL model as transcribed in JuMP by MadNLP/COPSBenchmark.jl
(``ext/COPSBenchmarkJuMP/steering.jl``; the same in the mintOC wiki's "Particle steering
problem").  COPS leaves the final time free with ``t_f >= 0``; mintOC's TACO model bounds it by
10, and 0.1 is taken here as the lower bound (well below the optimum).  Published optimum
(:data:`PARTICLE_STEERING_TIME`): ``t_f = 0.554577`` on COPS's trapezoidal grid of 200 intervals.
"""

from __future__ import annotations

import math

import numpy as np

from ..problem.problem import Problem

__all__ = ["PARTICLE_STEERING_TIME", "particle_steering"]

#: COPS 3.0's published minimum time of particle steering (trapezoidal rule, nh = 200 intervals) [-].
PARTICLE_STEERING_TIME = 0.554577
#: Thrust magnitude a [-].
_THRUST = 100.0
#: Final height, horizontal and vertical velocity (x2, x3, x4) [-].
_TARGET = np.array([5.0, 45.0, 0.0])


def _dynamics(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """COPS's particle, vectorised: x of shape (K, 4), u of shape (K, 1), result (K, 4); complex-step safe."""
    angle = u[:, 0]
    return np.stack([x[:, 2], x[:, 3], _THRUST * np.cos(angle), _THRUST * np.sin(angle)], axis=1)


def particle_steering(N: int = 100, *, horizon: tuple[float, float] = (0.1, 10.0)) -> Problem:
    """COPS 3.0's minimum-time particle steering as a free-final-time :class:`~seqcvx.Problem`.

    Minimise ``T`` subject to ``x1' = x3``, ``x2' = x4``, ``x3' = 100 cos(u)``,
    ``x4' = 100 sin(u)``, ``|u| <= pi/2``, from rest at the origin to ``x2 = 5``,
    ``x3 = 45``, ``x4 = 0`` at ``T``.  Dimensionless.  No Jacobians (complex step).  The
    states are scaled by the target height (positions) and speed (velocities).

    Default guess (seqcvx's): ``u = 0`` (the middle of its bounds: full horizontal thrust)
    and ``T`` at the middle of ``horizon``.

    Parameters
    ----------
    N : int
        Number of ZOH intervals (validated by :class:`~seqcvx.Problem`).
    horizon : (float, float)
        Bounds ``(T_min, T_max)`` of the free final time [-].

    Returns
    -------
    Problem
        States ``(x1, x2, x3, x4)``, control ``u`` [rad], free final time.  The optimum tends
        to about 0.554571 as N grows; COPS publishes :data:`PARTICLE_STEERING_TIME` = 0.554577
        on its own grid.
    """
    height, speed = _TARGET[0], _TARGET[1]
    return Problem(
        _dynamics, np.zeros(4), n_u=1, horizon=horizon, N=N,
        objective=lambda X, U, T: T,
        constraints=lambda X, U, T: [X[-1, 1:] == _TARGET],
        u_bounds=([-0.5 * math.pi], [0.5 * math.pi]),
        x_scale=[height, height, speed, speed],
        state_names=("x1", "x2", "x3", "x4"),
        control_names=("u",),
        state_units=("-", "-", "-", "-"),
        control_units=("rad",),
        name="particle steering",
    )
