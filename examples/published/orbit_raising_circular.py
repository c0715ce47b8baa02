"""Bryson and Ho's maximum-radius orbit transfer in its own variables, the circular final orbit a nonlinear
boundary condition (issue 20).

The problem of :mod:`published.orbit_raising` (A. E. Bryson Jr. and Y.-C. Ho, *Applied Optimal Control* (1975),
§2.5, pp. 66-69; normalised units ``μ = r_0 = m_0 = 1``, thrust ``0.1405``, mass flow ``0.0749``, ``t_f = 3.32``)
without its change of variables: states radius ``r``, radial and tangential velocities ``u, v`` and mass ``m``,

    r' = u,   u' = v²/r - 1/r² + T sin φ / m,   v' = -u v / r + T cos φ / m,   m' = -ṁ,

from ``(1, 0, 1, 1)`` to a circular orbit, ``u(t_f) = 0`` (linear, a cvxpy constraint) and ``v(t_f) = sqrt(1 /
r(t_f))`` (``boundary_constraints``); maximise ``r(t_f)``.  N = 100, seqcvx's default guess (``φ = 0``).

Published value: ``r(t_f) ≈ 1.5187`` (see :mod:`published.orbit_raising`); IPOPT on this transcription 1.525253
at N = 100, as on the transformed one.  Added with issue 20, after the validation third was drawn: development.
"""

from __future__ import annotations

import numpy as np

import seqcvx
from published.common import Case, shooting_from
from published.orbit_raising import DURATION, MASS_FLOW, THRUST, final_radius


def dynamics(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``(r, u, v, m)'``, vectorised: x of shape (K, 4), u (the angle φ) of shape (K, 1)."""
    r, radial, v, m = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    acceleration = THRUST / m
    return np.stack([radial, v**2 / r - 1.0 / r**2 + acceleration * np.sin(u[:, 0]),
                     -radial * v / r + acceleration * np.cos(u[:, 0]), -MASS_FLOW + 0.0 * m], axis=1)


def circular(x0: np.ndarray, xN: np.ndarray) -> np.ndarray:
    """The circular final orbit's speed condition ``v - sqrt(1 / r) = 0``."""
    return np.array([xN[2] - np.sqrt(1.0 / xN[0])])


def problem(N: int = 100) -> seqcvx.Problem:
    """The orbit transfer on N intervals, seqcvx's default guess; the cost is ``-r(t_f)``."""
    return seqcvx.Problem(
        dynamics, np.array([1.0, 0.0, 1.0, 1.0]), n_u=1, horizon=DURATION, N=N,
        objective=lambda X, U: -X[-1, 0], constraints=lambda X, U: [X[-1, 1] == 0.0],
        boundary_constraints=circular, boundary_names=("circular orbit",),
        state_names=("r", "u", "v", "m"), control_names=("phi",), control_units=("rad",),
        name="orbit raising (circular orbit as a boundary condition)",
    )


def reference(N: int = 100):
    """IPOPT's NLP on the same transcription, the circular orbit an equality on the last node."""
    import casadi as ca

    return shooting_from(problem(N), lambda X, U, T, P: -X[0, -1], terminal={1: 0.0},
                         equalities=lambda X, U, T, P: [X[2, -1] - ca.sqrt(1.0 / X[0, -1])])


CASE = Case(
    "orbit_raising_circular", problem, reference, 100,
    source="Bryson & Ho, Applied Optimal Control (1975), §2.5 pp. 66-69 (untransformed, nonlinear boundary condition)",
    published=1.5187,
    published_note="final radius r(t_f) as attributed to Bryson & Ho / PSOPT, unverified here",
    value=final_radius,
)
