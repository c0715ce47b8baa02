"""Default scales from the problem, not from the user (issue 18, item 7): ``solve(..., auto_scale=True)``.

The subproblem works in ``x / x_scale`` and ``u / u_scale``; its trust region, the penalty's weights and the
tolerances are measured in those units.  A scale the user gave is kept.  Otherwise :class:`~seqcvx.Problem` takes
the largest finite bound magnitude, else 1: a state bounded only by ``b >= 0.001`` gets the scale 0.001, and an
unbounded one that travels 1250 m gets 1.  Here a default scale is raised (never lowered) to the state's
(control's) magnitude along the guess, ``max_k |x_k|``; where that is zero, to the distance the guess's rates
would carry it over the horizon, ``T max_k |f(x_k, u_k)|``.  Once the iterate outgrows a derived scale
``OUTGROWN`` times, it is raised to the iterate's magnitude (at most ``RESCALINGS`` times a solve).

Only raised: a guess that barely moves a state (0.015 of the ducted fan's position) says little of the magnitude
the solution gives it, and scales derived that small slowed the problem set (the ducted fan from 83 iterations to
more than 100, Goddard's rocket from 80 to 94).  Only from iterates that meet their dynamics: the planar
quadrotor's first (infeasible) step reached 49 m/s, and the scales derived from it made it INFEASIBLE.  Even so,
a guess's rollout can overstate a magnitude (Zermelo's drifts to x = 19 where the crossing spans 3.7), and on the
published set's development part the scales derived here converged 10 of 16 against 11 of 16 with the bounds'
(845 iterations against 821): it is an option, not the default.
"""

from __future__ import annotations

import numpy as np

from ..problem.problem import Problem
from ..transcription.flow_model import FlowModel

__all__ = ["guess_scales", "outgrown_scales", "OUTGROWN", "RESCALINGS"]

#: A derived scale that the iterate's magnitude exceeds this many times is derived anew.
OUTGROWN = 10.0
#: At most this many re-derivations in one solve.
RESCALINGS = 3
#: Magnitudes at or below this are zero (the scale then stays the bounds', or 1).
NEGLIGIBLE = 1e-8


def guess_scales(problem: Problem, model: FlowModel, x: np.ndarray, w: np.ndarray) -> Problem:
    """``problem`` with its default state and control scales derived from the guess ``(x, w)``.

    Parameters
    ----------
    problem : Problem
        The problem; its given scales are kept.
    model : FlowModel
        Its dynamics on the extended controls.
    x : ndarray, shape (N + 1, n_x)
        The guess's node states.
    w : ndarray, shape (N, n_w)
        The guess's extended controls.

    Returns
    -------
    Problem
        ``problem`` itself when nothing changes, else a copy (:meth:`Problem.with_scales`).
    """
    x_given, u_given, _ = problem.scales_given
    x_scale, u_scale = problem.x_scale, problem.u_scale
    if not x_given:
        magnitude = np.max(np.abs(x), axis=0)
        # (in the model's time, whose horizon is its span: 1 with a free final time, whose f carries the factor T)
        rates = np.max(np.abs(model.f(x[:-1], w, checked=False)), axis=0) * model.span
        x_scale = np.fmax(x_scale, np.where(magnitude > NEGLIGIBLE, magnitude, rates))
    if not u_given:
        u_scale = np.fmax(u_scale, np.max(np.abs(w[:, : problem.n_u]), axis=0))
    if np.array_equal(x_scale, problem.x_scale) and np.array_equal(u_scale, problem.u_scale):
        return problem
    return problem.with_scales(x_scale, u_scale)


def outgrown_scales(problem: Problem, x: np.ndarray, w: np.ndarray) -> Problem | None:
    """``problem`` with the derived scales that the iterate ``(x, w)`` has outgrown ``OUTGROWN`` times raised to its
    magnitudes; None if none has been.

    Parameters
    ----------
    problem : Problem
        The problem with the scales in use.
    x : ndarray, shape (N + 1, n_x)
        The iterate's node states.
    w : ndarray, shape (N, n_w)
        Its extended controls.

    Returns
    -------
    Problem or None
    """
    x_given, u_given, _ = problem.scales_given
    x_magnitude = np.max(np.abs(x), axis=0)
    u_magnitude = np.max(np.abs(w[:, : problem.n_u]), axis=0)
    x_outgrown = (x_magnitude > OUTGROWN * problem.x_scale) & (not x_given)
    u_outgrown = (u_magnitude > OUTGROWN * problem.u_scale) & (not u_given)
    if not (x_outgrown.any() or u_outgrown.any()):
        return None
    return problem.with_scales(np.where(x_outgrown, x_magnitude, problem.x_scale),
                               np.where(u_outgrown, u_magnitude, problem.u_scale))
