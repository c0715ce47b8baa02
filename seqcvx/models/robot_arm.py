"""The robot arm of COPS 3.0: move a telescoping, rotating arm between two points in least time.

COPS 3.0 problem 8 (E. D. Dolan, J. J. Moré and T. S. Munson, *Benchmarking Optimization
Software with COPS 3.0*, Argonne National Laboratory, ANL/MCS-TM-273, 2004, §8), after
Monika Mössner-Beigel's robot: a rigid bar of length ``L`` whose gripping end protrudes
``rho`` from the pivot, turned by the angles ``theta`` (horizontal) and ``phi`` (from the
vertical).  All quantities are COPS's, dimensionless.  States
``(rho, theta, phi, rho', theta', phi')``, controls ``(u_rho, u_theta, u_phi)``:

    L rho'' = u_rho,   I_theta theta'' = u_theta,   I_phi phi'' = u_phi,
    I_phi = ((L - rho)^3 + rho^3) / 3,   I_theta = I_phi sin(phi)^2,   L = 5,

``|u| <= 1`` componentwise, ``0 <= rho <= L``, ``|theta| <= pi``, ``0 <= phi <= pi``, from
``(4.5, 0, pi/4)`` at rest to ``(4.5, 2 pi/3, pi/4)`` at rest, minimising the final time.

The formulation (dynamics, parameters, bounds, boundary conditions, objective) is COPS's AMPL
model as transcribed in JuMP by MadNLP/COPSBenchmark.jl (``ext/COPSBenchmarkJuMP/robot.jl``);
COPS leaves the final time free with ``t_f >= 0``; the bounds ``0.1 <= t_f <= 10`` are those of
TOMLAB PROPT's "Robot Arm Movement" example of the same problem.  Published optimum
(:data:`ROBOT_ARM_TIME`): ``t_f = 9.14138`` on COPS's trapezoidal grid of 200 intervals (the
value COPSBenchmark.jl's tests check against the report).
"""

from __future__ import annotations

import math

import numpy as np

from ..problem.problem import Problem

__all__ = ["ROBOT_ARM_TIME", "robot_arm"]

#: COPS 3.0's published minimum time of the robot arm (trapezoidal rule, nh = 200 intervals) [-].
ROBOT_ARM_TIME = 9.14138
#: Length of the arm L [-].
_LENGTH = 5.0
#: Start and end: (rho, theta, phi) at rest [-, rad, rad].
_START = np.array([4.5, 0.0, math.pi / 4, 0.0, 0.0, 0.0])
_END = np.array([4.5, 2.0 * math.pi / 3, math.pi / 4, 0.0, 0.0, 0.0])


def _dynamics(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """COPS's arm, vectorised: x of shape (K, 6), u of shape (K, 3), result (K, 6); complex-step safe."""
    rho, phi = x[:, 0], x[:, 2]
    inertia_phi = ((_LENGTH - rho) ** 3 + rho**3) / 3.0
    inertia_theta = inertia_phi * np.sin(phi) ** 2
    return np.stack([x[:, 3], x[:, 4], x[:, 5], u[:, 0] / _LENGTH, u[:, 1] / inertia_theta,
                     u[:, 2] / inertia_phi], axis=1)


def robot_arm(N: int = 100, *, horizon: tuple[float, float] = (0.1, 10.0)) -> Problem:
    """COPS 3.0's minimum-time robot arm as a free-final-time :class:`~seqcvx.Problem`.

    Minimise ``T`` subject to ``L rho'' = u_rho``, ``I_theta theta'' = u_theta``,
    ``I_phi phi'' = u_phi`` (see the module docstring), ``|u| <= 1``, ``0 <= rho <= 5``,
    ``|theta| <= pi``, ``0 <= phi <= pi`` at the nodes, from ``(4.5, 0, pi/4)`` at rest to
    ``(4.5, 2 pi/3, pi/4)`` at rest.  Dimensionless, as in COPS.  No Jacobians (complex step).

    Default guess (seqcvx's): zero controls (the middle of their bounds), the arm at rest at its
    start, and ``T`` at the middle of ``horizon``.

    Parameters
    ----------
    N : int
        Number of ZOH intervals (validated by :class:`~seqcvx.Problem`).
    horizon : (float, float)
        Bounds ``(T_min, T_max)`` of the free final time [-]; PROPT's ``(0.1, 10)`` by default.

    Returns
    -------
    Problem
        States ``(rho, theta, phi, rho_dot, theta_dot, phi_dot)``, controls
        ``(u_rho, u_theta, u_phi)``, free final time.  The optimum tends to about
        9.1409 as N grows; COPS publishes :data:`ROBOT_ARM_TIME` = 9.14138 on its own grid.
    """
    return Problem(
        _dynamics, _START, n_u=3, horizon=horizon, N=N,
        objective=lambda X, U, T: T,
        constraints=lambda X, U, T: [X[-1] == _END],
        x_bounds=([0.0, -math.pi, 0.0, -np.inf, -np.inf, -np.inf], [_LENGTH, math.pi, math.pi, np.inf, np.inf, np.inf]),
        u_bounds=(-np.ones(3), np.ones(3)),
        state_names=("rho", "theta", "phi", "rho_dot", "theta_dot", "phi_dot"),
        control_names=("u_rho", "u_theta", "u_phi"),
        state_units=("-", "rad", "rad", "-", "-", "-"),
        control_units=("-", "-", "-"),
        name="robot arm",
    )

