"""Dymos's two-burn orbit raise: burn, coast, burn from a circular orbit of radius 1 to one of radius 3 on the least
Δv, three phases of free duration (issue 20).

Source: OpenMDAO/dymos, ``dymos/examples/finite_burn_orbit_raise`` (``finite_burn_eom.py``,
``finite_burn_orbit_raise_problem.py``; the test ``test_ex_two_burn_orbit_raise.py`` asserts the final Δv 0.3995 to
2e-3, Gauss-Lobatto, 5 segments of order 3).  Canonical units (DU = Earth's radius, TU its circular period / 2π).
States radius ``r``, anomaly ``θ``, radial and tangential speeds ``v_r, v_t``, the thrust's acceleration ``a`` and
the Δv spent; control the thrust angle ``u`` above the local horizontal; exhaust speed ``c = 1.5``:

    r' = v_r,  θ' = v_t / r,  v_r' = v_t²/r - 1/r² + a sin u,  v_t' = -v_r v_t / r + a cos u,  a' = a²/c,  Δv' = a,

from ``(1, 0, 0, 1, 0.1, 0)``.  Burn 1 (duration in [0.5, 10] TU, ``|u| <= 30°``), a coast without thrust (the same
equations with ``a`` held and not applied, duration in [0.5, 50]), burn 2 (duration in [0.5, 10], ``|u| <= 180°``)
ending at ``r = 3``, ``v_r = 0``, ``v_t = sqrt(1/3)``; every state continuous at the junctions (the coast carries
the acceleration from burn 1 to burn 2, as Dymos links ``accel`` between the burns).  Minimise Δv at the end.
Guess as Dymos's: durations 2.25, 3 and 1.75 TU, burn 1's angle from -3.5° to 13°, burn 2's 0.  N = 30 per phase.
Bounds on the states (0.5 <= r <= 10, 0 <= v_t, a, Δv) keep the guess's coast clear of the planet.
"""

from __future__ import annotations

import numpy as np

import seqcvx
from published.common import Case, shooting_from

EXHAUST = 1.5
TARGET = 3.0
PUBLISHED = 0.3995
STATE_BOUNDS = ([0.5, -np.inf, -np.inf, 0.0, 0.0, 0.0], [10.0, np.inf, np.inf, 10.0, 1.0, 10.0])
NAMES = ("r", "theta", "vr", "vt", "accel", "deltav")


def burning(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The equations of a burn, vectorised: x of shape (K, 6), u (the thrust angle) of shape (K, 1)."""
    r, vr, vt, a = x[:, 0], x[:, 2], x[:, 3], x[:, 4]
    return np.stack([vr, vt / r, vt**2 / r - 1.0 / r**2 + a * np.sin(u[:, 0]), -vr * vt / r + a * np.cos(u[:, 0]),
                     a**2 / EXHAUST, a], axis=1)


def coasting(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The coast: no thrust, the acceleration held for the next burn and no Δv spent (u enters nothing)."""
    r, vr, vt, a = x[:, 0], x[:, 2], x[:, 3], x[:, 4]
    return np.stack([vr, vt / r, vt**2 / r - 1.0 / r**2, -vr * vt / r, 0.0 * a, 0.0 * a], axis=1)


def phases(N: int = 30) -> seqcvx.Phases:
    """The three phases, each on N intervals."""
    def nothing(X, U, T):
        return 0.0 * T

    free = [None] * 6
    first = seqcvx.Problem(
        burning, [1.0, 0.0, 0.0, 1.0, 0.1, 0.0], n_u=1, horizon=(0.5, 10.0), N=N, objective=nothing,
        u_bounds=([-np.deg2rad(30.0)], [np.deg2rad(30.0)]), x_bounds=STATE_BOUNDS, state_names=NAMES,
        initial_guess={"u": np.deg2rad(np.linspace(-3.5, 13.0, N))[:, None], "final_time": 2.25}, name="burn1")
    coast = seqcvx.Problem(coasting, free, n_u=1, horizon=(0.5, 50.0), N=N, objective=nothing,
                           u_bounds=([-1.0], [1.0]), x_bounds=STATE_BOUNDS, state_names=NAMES,
                           initial_guess={"final_time": 3.0}, name="coast")
    second = seqcvx.Problem(
        burning, free, n_u=1, horizon=(0.5, 10.0), N=N, objective=lambda X, U, T: X[-1, 5],
        constraints=lambda X, U, T: [X[-1, 0] == TARGET, X[-1, 2] == 0.0, X[-1, 3] == np.sqrt(1.0 / TARGET)],
        u_bounds=([-np.pi], [np.pi]), x_bounds=STATE_BOUNDS, state_names=NAMES, initial_guess={"final_time": 1.75},
        name="burn2")
    return seqcvx.Phases([first, coast, second], name="two-burn orbit raise")


def problem(N: int = 30) -> seqcvx.Problem:
    """The phases stacked, with the guess :func:`seqcvx.solve` gives them (each phase simulated from the last)."""
    from seqcvx.transcription.phase_guess import phase_guess

    whole = phases(N)
    stacked = whole.problem
    stacked.initial_guess = phase_guess(whole)
    return stacked


def reference(N: int = 30):
    """IPOPT's NLP on the same (stacked) transcription: the links and the final orbit as equalities."""
    def links(X, U, T, P):
        return [X[6:12, 0] - X[0:6, -1], X[12:18, 0] - X[6:12, -1]]

    return shooting_from(problem(N), lambda X, U, T, P: X[17, -1],
                         terminal={12: TARGET, 14: 0.0, 15: float(np.sqrt(1.0 / TARGET))}, equalities=links)


CASE = Case("two_burn_orbit_raise", problem, reference, 30,
            source="OpenMDAO/dymos dymos/examples/finite_burn_orbit_raise (test_ex_two_burn_orbit_raise.py)",
            published=PUBLISHED,
            published_note="final Δv, Gauss-Lobatto with 5 segments of order 3, asserted to 2e-3")
