"""The Goddard rocket of COPS 3.0: the greatest altitude of a vertical ascent with a given propellant.

COPS 3.0 problem 10 (E. D. Dolan, J. J. Moré and T. S. Munson, *Benchmarking Optimization
Software with COPS 3.0*, Argonne National Laboratory, ANL/MCS-TM-273, 2004, §10), after
R. H. Goddard (1919): a rocket climbs vertically against gravity and drag; its thrust ``T`` is
the control; the optimum has full thrust, a singular arc (thrust between its bounds) and a
coast.  COPS's dimensionless units (``h_0 = m_0 = g_0 = 1``).  States ``(h, v, m)``: altitude,
velocity, mass:

    h' = v,   v' = (T - D(h, v)) / m - g(h),   m' = -T / c,
    D = D_c v^2 exp(-h_c (h - h_0) / h_0),   g = g_0 (h_0 / h)^2,
    c = 0.5 sqrt(g_0 h_0),   D_c = 0.5 v_c m_0 / g_0,   T_max = T_c m_0 g_0,   m_f = m_c m_0,
    T_c = 3.5,   h_c = 500,   v_c = 620,   m_c = 0.6,

``0 <= T <= T_max``, ``h >= 1``, ``v >= 0``, ``m_f <= m <= m_0`` at the nodes, from
``(h, v, m) = (1, 0, 1)`` to ``m(t_f) = m_f`` (all the propellant burnt), final time free;
maximise ``h(t_f)``, i.e. minimise ``-h(t_f)``.

The formulation is COPS's AMPL model as transcribed in JuMP by MadNLP/COPSBenchmark.jl
(``ext/COPSBenchmarkJuMP/rocket.jl``).  COPS leaves the final time free (``t_f >= 0``); the
bounds ``0.1 <= t_f <= 1`` are those of TOMLAB PROPT's "Goddard Rocket, Maximum Ascent" example
of the same problem.  Published optimum (:data:`GODDARD_ALTITUDE`): ``h_f = 1.01283`` on COPS's
trapezoidal grid of 400 intervals.
"""

from __future__ import annotations

import math

import numpy as np

from ..problem.problem import Problem
from ..problem.validation import count

__all__ = ["GODDARD_ALTITUDE", "goddard_rocket", "goddard_guess"]

#: COPS 3.0's published greatest final altitude of the Goddard rocket (trapezoidal rule, nh = 400) [-].
GODDARD_ALTITUDE = 1.01283
_H0, _V0, _M0, _G0 = 1.0, 0.0, 1.0, 1.0
_TC, _HC, _VC, _MC = 3.5, 500.0, 620.0, 0.6
_EXHAUST = 0.5 * math.sqrt(_G0 * _H0)        # c
_DRAG = 0.5 * _VC * _M0 / _G0                # D_c
_MAX_THRUST = _TC * _M0 * _G0                # T_max
_FINAL_MASS = _MC * _M0                      # m_f


def _dynamics(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """COPS's rocket, vectorised: x of shape (K, 3), u of shape (K, 1), result (K, 3); complex-step safe."""
    h, v, m = x[:, 0], x[:, 1], x[:, 2]
    thrust = u[:, 0]
    drag = _DRAG * v**2 * np.exp(-_HC * (h - _H0) / _H0)
    gravity = _G0 * (_H0 / h) ** 2
    return np.stack([v, (thrust - drag) / m - gravity, -thrust / _EXHAUST], axis=1)


def goddard_guess(N: int) -> dict[str, np.ndarray | float]:
    """The Goddard rocket's starting point: half thrust for exactly as long as the propellant lasts.

    seqcvx's default guess (thrust ``T_max / 2``, the middle of its bounds, for the middle of
    the horizon, 0.55) is degenerate: it burns the propellant in 0.114 and then drives the mass
    through 0, a singularity of the dynamics, to -0.9.  This guess keeps the thrust and shortens
    the final time to ``c (m_0 - m_f) / (T_max / 2) = 4/35 ≈ 0.1143``, so that the mass falls on a
    straight line from ``m_0`` to ``m_f`` (COPS's own guess for the mass) and meets the terminal
    condition; the rocket rises all along.

    Parameters
    ----------
    N : int
        Number of ZOH intervals, >= 1.

    Returns
    -------
    dict
        ``{"u": ndarray of shape (N, 1), "final_time": float}``, as ``initial_guess`` takes it.
    """
    N = count(N, "N", 1)
    thrust = 0.5 * _MAX_THRUST
    return {"u": np.full((N, 1), thrust), "final_time": _EXHAUST * (_M0 - _FINAL_MASS) / thrust}


def goddard_rocket(N: int = 100, *, horizon: tuple[float, float] = (0.1, 1.0)) -> Problem:
    """COPS 3.0's Goddard rocket (maximum final altitude, free final time) as a :class:`~seqcvx.Problem`.

    Minimise ``-h(t_f)`` subject to the dynamics of the module docstring,
    ``0 <= T <= 3.5``, ``h >= 1``, ``v >= 0``, ``0.6 <= m <= 1`` at the nodes, from
    ``(1, 0, 1)`` to ``m(t_f) = 0.6``.  Dimensionless.  No Jacobians (complex step).

    Default guess: :func:`goddard_guess` (seqcvx's own default is degenerate, see there).

    Parameters
    ----------
    N : int
        Number of ZOH intervals (validated by :class:`~seqcvx.Problem`).
    horizon : (float, float)
        Bounds ``(T_min, T_max)`` of the free final time [-]; PROPT's ``(0.1, 1)`` by default.

    Returns
    -------
    Problem
        States ``(h, v, m)``, control the thrust ``T``, free final time; the cost is
        ``-h(t_f)``.  The optimal ``h(t_f)`` tends to about 1.0128369 (``t_f`` about 0.19885)
        as N grows; COPS publishes :data:`GODDARD_ALTITUDE` = 1.01283 on its own grid.
    """
    return Problem(
        _dynamics, np.array([_H0, _V0, _M0]), n_u=1, horizon=horizon, N=N,
        objective=lambda X, U, T: -X[-1, 0],
        constraints=lambda X, U, T: [X[-1, 2] == _FINAL_MASS],
        x_bounds=([_H0, 0.0, _FINAL_MASS], [np.inf, np.inf, _M0]),
        u_bounds=([0.0], [_MAX_THRUST]),
        state_names=("h", "v", "m"),
        control_names=("T",),
        state_units=("-", "-", "-"),
        control_units=("-",),
        initial_guess=goddard_guess(N),
        name="Goddard rocket",
    )
