"""Three-degree-of-freedom powered descent: land a rocket on the least fuel, its thrust between two bounds.

The classic convexification benchmark (Açıkmeşe and Ploen, JGCD 30(5), 2007; Blackmore,
Açıkmeşe and Scharf, JGCD 33(4), 2010), on Mars.  States ``(r_x, r_y, r_z, v_x, v_y, v_z, m)``:
position [m] (z up), velocity [m/s] and mass [kg]; control the thrust vector ``T_c`` [N]:

    r' = v,   v' = T_c / m + g,   m' = -alpha ||T_c||,

with ``g = (0, 0, -3.7114) m/s^2`` and ``alpha = 1 / (I_sp g_e)``, ``I_sp = 225 s``.  From
``r0 = (450, -330, 2400) m``, ``v0 = (-40, 10, -10) m/s``, ``m0 = 1905 kg`` to rest at the origin,
minimising the fuel ``m0 - m(T)``, with:

- the thrust's magnitude between ``rho_1 = 0.3 T_bar`` and ``rho_2 = 0.8 T_bar``
  (``T_bar = 6 x 3100 cos 27° N``): the upper bound is a second-order cone (convex, in the
  user's constraints); the **lower bound is the classic nonconvex constraint**, a path constraint
  ``rho_1 - ||T_c|| <= 0`` on every interval;
- a glide slope ``tan(30°) ||(r_x, r_y)|| <= r_z`` at every node (a second-order cone);
- the dry mass ``m >= 1505 kg`` (a state bound);
- a **free final time** ``T`` in ``[10, 100] s``.

Guess: ``T = 60 s`` and a vertical thrust that holds the wet mass against gravity
(``m0 |g|``), the states by forward simulation.  (With the first guess one might try,
``T = 50 s``, CasADi + IPOPT on the same transcription fails at N = 100.)  No Jacobians
(complex step: ``||T_c||`` is written ``sqrt(T_x^2 + T_y^2 + T_z^2)``, which is complex-safe).
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np

from ..problem.problem import Problem
from ..problem.validation import count

__all__ = ["ROCKET", "rocket_landing"]

#: The lander's constants: Mars gravity [m/s^2], fuel per newton-second [kg/(N s)], thrust bounds [N],
#: wet and dry masses [kg], glide-slope angle [rad], start position [m] and velocity [m/s], final-time bounds
#: and guess [s].
ROCKET: dict[str, object] = {
    "gravity": 3.7114,
    "alpha": 1.0 / (225.0 * 9.807),
    "rho_1": 0.3 * 6 * 3100 * math.cos(math.radians(27.0)),
    "rho_2": 0.8 * 6 * 3100 * math.cos(math.radians(27.0)),
    "wet_mass": 1905.0,
    "dry_mass": 1505.0,
    "glide_slope": math.radians(30.0),
    "position": (450.0, -330.0, 2400.0),
    "velocity": (-40.0, 10.0, -10.0),
    "horizon": (10.0, 100.0),
    "time_guess": 60.0,
}


class _Descent:
    """The 3-DoF dynamics, vectorised over rows; numpy arithmetic only (complex-step safe)."""

    def __init__(self, gravity: float, alpha: float) -> None:
        self.gravity = np.array([0.0, 0.0, -gravity])
        self.alpha = alpha

    def __call__(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        thrust = np.sqrt(u[:, 0] ** 2 + u[:, 1] ** 2 + u[:, 2] ** 2)
        return np.concatenate([x[:, 3:6], u / x[:, 6:7] + self.gravity, (-self.alpha * thrust)[:, None]], axis=1)


class _ThrustLowerBound:
    """``rho_1 - ||T_c|| <= 0``, one column, vectorised over rows (complex-step safe)."""

    def __init__(self, rho_1: float) -> None:
        self.rho_1 = rho_1

    def __call__(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return (self.rho_1 - np.sqrt(u[:, 0] ** 2 + u[:, 1] ** 2 + u[:, 2] ** 2))[:, None]


def rocket_landing(N: int = 50, *, substeps: int | None = None) -> Problem:
    """The least-fuel powered descent of the module docstring as a :class:`~seqcvx.Problem`.

    Parameters
    ----------
    N : int
        Number of ZOH intervals, >= 1.
    substeps : int, optional
        Runge-Kutta steps per interval (see :class:`~seqcvx.Problem`).

    Returns
    -------
    Problem
        States ``(r_x, r_y, r_z, v_x, v_y, v_z, m)`` [m, m, m, m/s, m/s, m/s, kg], controls
        ``(T_x, T_y, T_z)`` [N], free final time [s], the path constraint ``"thrust lower bound"``
        [N].  CasADi + IPOPT on the same transcription (``examples/references.py``): 188.0850 kg of
        fuel, ``T = 49.02 s`` at N = 50; the thrust is at its lower bound for the first 28 s.
    """
    N = count(N, "N", 1)
    c = ROCKET
    m0, rho_2 = float(c["wet_mass"]), float(c["rho_2"])
    slope = math.tan(float(c["glide_slope"]))

    def constraints(X: cp.Expression, U: cp.Expression, T: cp.Expression) -> list[cp.Constraint]:
        return [X[-1, :6] == 0.0, cp.norm(U, 2, axis=1) <= rho_2,
                slope * cp.norm(X[:, :2], 2, axis=1) <= X[:, 2]]

    x0 = np.r_[c["position"], c["velocity"], m0]
    hover = np.tile([0.0, 0.0, m0 * float(c["gravity"])], (N, 1))
    return Problem(
        _Descent(float(c["gravity"]), float(c["alpha"])), x0, n_u=3, horizon=tuple(c["horizon"]), N=N,
        objective=lambda X, U, T: m0 - X[-1, 6],
        constraints=constraints,
        x_bounds=([-np.inf] * 6 + [float(c["dry_mass"])], [np.inf] * 7),
        path_constraints=_ThrustLowerBound(float(c["rho_1"])),
        path_names=("thrust lower bound",),
        x_scale=[2400.0] * 3 + [100.0] * 3 + [m0],
        u_scale=[rho_2] * 3,
        initial_guess={"u": hover, "final_time": float(c["time_guess"])},
        substeps=substeps,
        state_names=("r_x", "r_y", "r_z", "v_x", "v_y", "v_z", "m"),
        control_names=("T_x", "T_y", "T_z"),
        state_units=("m", "m", "m", "m/s", "m/s", "m/s", "kg"),
        control_units=("N", "N", "N"),
        name="rocket landing",
    )
