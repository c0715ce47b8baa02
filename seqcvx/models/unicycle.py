"""The unicycle: turn as little as possible to arrive 10 m ahead after 12 s at 1 m/s, with or without keep-out zones.

States
``(x, y, theta)``: position [m] and heading [rad]; control the turn rate ``omega`` [rad/s];
constant speed ``v = 1 m/s``:

    x' = v cos(theta),   y' = v sin(theta),   theta' = omega,

``|omega| <= 1 rad/s``, from ``(0, 0, 0)`` to ``(10, 0, 0)`` at ``T = 12 s``, minimising
``(T / N) sum_k omega_k^2`` (the exact integral of ``omega^2`` under a zero-order hold).

**Known answer** (:func:`elastica_effort`).  Going straight overshoots by 2 m, so the path must
bend; with ``v = 1`` the cost is the bending energy ``integral of kappa^2 ds`` of a curve of
length 12 between two points 10 apart, clamped along the chord: Euler's elastica.  Its least
value, one arch to either side (two mirror-image optima), is ``J* = 1.1453972521`` in closed
form (elliptic integrals); the turn rate peaks at 0.442 rad/s, so its bound is inactive.  The
discrete optimum approaches ``J*`` from above as about ``3.8 / N^2``.

**Keep-out zones** (:func:`unicycle_keep_out`): two discs across the straight line, as nonconvex
path constraints ``r^2 - (x - c_x)^2 - (y - c_y)^2 <= 0`` at every node.  The path must then weave
below the first and above the second; the straight line through them is a fine guess (the zones
break the mirror symmetry).

**Guess** (:func:`arch_guess`).  seqcvx's default, ``omega = 0``, is the straight line, and it is
degenerate: the problem is symmetric under ``y -> -y`` and the straight line is its fixed point,
where ``x(T)`` does not change to first order with any control (``d cos(theta) = 0`` at
``theta = 0``), so the linearised terminal condition ``x(T) = 10`` cannot be met; IPOPT on the
same transcription stops there (``Restoration_Failed`` after one iteration).  The default guess of
:func:`obstacle_free_unicycle` is the arch: left, right, left at a quarter of the turn-rate bound.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk

from ..errors import ProblemDefinitionError
from ..problem.problem import Problem
from ..problem.validation import count
from .double_integrator import _positive

__all__ = ["obstacle_free_unicycle", "unicycle_keep_out", "KEEP_OUT_ZONES", "arch_guess", "elastica_effort"]

#: The two keep-out zones of :func:`unicycle_keep_out`: centre (x, y) and radius [m].
KEEP_OUT_ZONES: tuple[tuple[float, float, float], ...] = ((3.5, 0.4, 1.0), (6.5, -0.4, 1.0))

#: Speed v [m/s], duration T [s], turn-rate bound [rad/s] and target (x, y, theta) [m, m, rad] of P1.
_SPEED, _DURATION, _TURN_RATE = 1.0, 12.0, 1.0
_TARGET = np.array([10.0, 0.0, 0.0])


def _dynamics(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The unicycle at constant speed, vectorised: x of shape (K, 3), u of shape (K, 1), result (K, 3)."""
    heading = x[:, 2]
    return np.stack([_SPEED * np.cos(heading), _SPEED * np.sin(heading), u[:, 0]], axis=1)


def elastica_effort(length: float = 12.0, chord: float = 10.0) -> float:
    """The least bending energy ``integral of kappa^2 ds`` of a clamped planar curve: Euler's elastica.

    The curve has length ``length``, joins two points ``chord`` apart and is tangent to the
    chord at both ends.  The optimum is one full period of the pendulum equation
    ``theta'' = -k^2 sin(theta)`` (one arch): with ``sin(theta / 2) = sqrt(m) sn(k s | m)``,
    ``k = 4 K(m) / length`` and ``2 E(m) / K(m) - 1 = chord / length``, the energy is
    ``64 K(m) (E(m) - (1 - m) K(m)) / length`` (``K``, ``E``: complete elliptic integrals of
    parameter ``m``).  For the unicycle at 1 m/s it is the least ``integral of omega^2 dt``,
    provided the peak turn rate ``2 sqrt(m) k`` is within its bound.

    Parameters
    ----------
    length : float
        Length of the curve [m], finite and > ``chord``.
    chord : float
        Distance between its ends [m], finite and > 0.

    Returns
    -------
    float
        The least energy [1/m] (for the unicycle of :func:`obstacle_free_unicycle`,
        ``1.1453972521 rad^2/s``).
    """
    length = _positive(length, "length")
    chord = _positive(chord, "chord")
    if chord >= length:
        raise ProblemDefinitionError(f"'chord' must be < 'length' (a straight line bends nothing), "
                                     f"got chord={chord} and length={length}.")
    ratio = 0.5 * (1.0 + chord / length)
    m = brentq(lambda p: ellipe(p) / ellipk(p) - ratio, 0.0, 1.0 - 1e-15, xtol=1e-16, rtol=4 * np.finfo(float).eps)
    K, E = ellipk(m), ellipe(m)
    return float(64.0 * K * (E - (1.0 - m) * K) / length)


def arch_guess(N: int, *, turn_rate: float = 0.25) -> np.ndarray:
    """Turn left, right, left: ``+turn_rate``, then ``-turn_rate`` over the middle half of the horizon, then ``+``.

    Each interval takes the value at its midpoint.  With N divisible by 4 the heading is a
    triangle wave that ends at 0 and the path an arch that ends on the x axis (only ``x(T)``
    is off: 10.9 m with the default rate); it breaks the mirror symmetry of the straight line.

    Parameters
    ----------
    N : int
        Number of ZOH intervals, >= 1.
    turn_rate : float
        The turn rate of the guess [rad/s], finite and > 0.

    Returns
    -------
    ndarray, shape (N, 1)
        Controls, as ``initial_guess`` takes them.
    """
    N = count(N, "N", 1)
    turn_rate = _positive(turn_rate, "turn_rate")
    middle = (np.arange(N) + 0.5) / N
    return np.where((middle >= 0.25) & (middle < 0.75), -turn_rate, turn_rate)[:, None]


def _unicycle(N: int, *, name: str, **options: object) -> Problem:
    """The unicycle problem both models share: dynamics, effort, target, bound, scales and labels."""

    def objective(X: cp.Expression, U: cp.Expression) -> cp.Expression:
        return (_DURATION / N) * cp.sum_squares(U)

    return Problem(
        _dynamics, np.zeros(3), n_u=1, horizon=_DURATION, N=N,
        objective=objective,
        constraints=lambda X, U: [X[-1] == _TARGET],
        u_bounds=([-_TURN_RATE], [_TURN_RATE]),
        x_scale=[_TARGET[0], _TARGET[0], 1.0],
        state_names=("x", "y", "theta"),
        control_names=("omega",),
        state_units=("m", "m", "rad"),
        control_units=("rad/s",),
        name=name,
        **options,
    )


class _KeepOut:
    """The keep-out constraints ``r^2 - |(x, y) - c|^2 <= 0`` of discs ``(c_x, c_y, r)``, vectorised over rows."""

    def __init__(self, zones: tuple[tuple[float, float, float], ...]) -> None:
        self.zones = zones

    def __call__(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.stack([r * r - (x[:, 0] - cx) ** 2 - (x[:, 1] - cy) ** 2 for cx, cy, r in self.zones], axis=1)


def unicycle_keep_out(N: int = 50, *, zones: tuple[tuple[float, float, float], ...] = KEEP_OUT_ZONES,
                      between_nodes: bool = False, substeps: int | None = None) -> Problem:
    """The unicycle around circular keep-out zones, least turning effort, fixed time, as a :class:`~seqcvx.Problem`.

    As :func:`obstacle_free_unicycle` (``(0, 0, 0)`` to ``(10, 0, 0)`` in 12 s at 1 m/s,
    ``|omega| <= 1``, least ``(12 / N) sum_k omega_k^2``), with the nonconvex path constraints
    ``r^2 - (x - c_x)^2 - (y - c_y)^2 <= 0`` of every zone at every node (named ``"zone 1"``, ...).
    Default guess: seqcvx's, ``omega = 0`` (the straight line, through the zones).

    Parameters
    ----------
    N : int
        Number of ZOH intervals (validated by :class:`~seqcvx.Problem`).
    zones : sequence of (float, float, float)
        The discs to keep out of: centre ``(c_x, c_y)`` [m] and radius ``r`` > 0 [m].
    between_nodes : bool
        Keep out of the zones between the nodes too, in continuous time (see :class:`~seqcvx.Problem`).
    substeps : int, optional
        Runge-Kutta steps per interval (see :class:`~seqcvx.Problem`).

    Returns
    -------
    Problem
        States ``(x, y, theta)`` [m, m, rad], control ``omega`` [rad/s], one path constraint per zone
        [m^2].  CasADi + IPOPT on the same transcription: 2.2044356726 at N = 50 (``examples/references.py``).
    """
    try:
        zones = tuple((float(cx), float(cy), float(r)) for cx, cy, r in zones)
    except (TypeError, ValueError):
        raise ProblemDefinitionError(f"'zones' must be (x, y, radius) triples, got {zones!r}.") from None
    if not zones or not all(np.isfinite(z).all() and z[2] > 0 for z in map(np.array, zones)):
        raise ProblemDefinitionError(f"'zones' must be one or more finite (x, y, radius > 0) triples, got {zones!r}.")
    return _unicycle(N, name="unicycle around keep-out zones", path_constraints=_KeepOut(zones),
                     path_names=[f"zone {j + 1}" for j in range(len(zones))], between_nodes=between_nodes,
                     substeps=substeps)


def obstacle_free_unicycle(N: int = 50) -> Problem:
    """The unicycle of P1 without keep-out zones, least turning effort, as a :class:`~seqcvx.Problem`.

    Minimise ``(12 / N) sum_k omega_k^2`` subject to ``x' = cos(theta)``,
    ``y' = sin(theta)``, ``theta' = omega``, ``|omega| <= 1``, from ``(0, 0, 0)`` to
    ``(10, 0, 0)`` at ``T = 12 s``.  No Jacobians (complex step); positions scaled by the
    10 m to travel.

    Default guess: :func:`arch_guess` (seqcvx's default, the straight line, is degenerate; see
    the module docstring).

    Parameters
    ----------
    N : int
        Number of ZOH intervals (validated by :class:`~seqcvx.Problem`).

    Returns
    -------
    Problem
        States ``(x, y, theta)`` [m, m, rad], control ``omega`` [rad/s].  The optimum
        approaches :func:`elastica_effort` ``() = 1.1453972521`` from above as N grows.
    """
    return _unicycle(N, name="obstacle-free unicycle", initial_guess=arch_guess(N))
