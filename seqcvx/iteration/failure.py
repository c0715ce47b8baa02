"""What a failed solve's history says about the failure: the problem's infeasibility or the solver's, a guess
the iteration never left.

:func:`~seqcvx.solve` ends ``SUBPROBLEM_FAILED`` when the convex solver keeps failing.  On an
infeasible problem that happens for a reason of the problem's own: the subproblems keep needing
virtual control or buffers, the adaptive penalty weights climb to their ceiling (and the multipliers
beyond it), the programs become ill-conditioned and the solver gives up.  :func:`persistent_infeasibility`
recognises that history, so that the status says what failed.  :func:`unmoved_controls` names the
controls an ``INFEASIBLE`` iteration never moved from the guess: from a guess on a symmetry of the
problem (a straight line through the middle of a symmetric obstacle) the linearisation offers no side
to move to, and another ``initial_guess`` may find a way.
"""

from __future__ import annotations

import numpy as np

from ..backends import SOLVED
from ..problem.problem import Problem
from ..results.result import Iterate, Status
from .derivative_check import DerivativeReport, check_at_points
from .penalty import Penalty

__all__ = ["persistent_infeasibility", "unmoved_controls", "derivative_finding", "WINDOW", "UNMOVED", "FAILURES"]

#: The last this many solved subproblems must all have needed virtual control or buffers.
WINDOW = 5
#: A control whose largest scaled change from the guess is below this never left it.
UNMOVED = 1e-9
#: The statuses after which the derivatives are also checked at the returned iterate.
FAILURES = (Status.INFEASIBLE, Status.SUBPROBLEM_FAILED, Status.MAX_ITERATIONS)


def persistent_infeasibility(history: list[Iterate], penalty: Penalty, tolerance: float) -> str:
    """Evidence that a solve whose subproblems failed is infeasible, or an empty string.

    The evidence: the adaptive penalty weights reached their ceiling (raised by the multipliers or
    by steps that could not halve what they penalise), each of the last :data:`WINDOW` solved
    subproblems still needed virtual control or buffers beyond ``tolerance``, and the largest
    scaled defect or constraint violation of the accepted iterates stopped decreasing: its least
    value over the last :data:`WINDOW` accepted iterates is above ``tolerance`` and above half its
    least value before them (or, without earlier ones, half the first of them).

    Parameters
    ----------
    history : list of Iterate
        The solve's iterations.
    penalty : Penalty
        The penalty weights at the end.
    tolerance : float
        The feasibility tolerance (scaled).

    Returns
    -------
    str
        What shows the problem infeasible, for the message; empty when the history does not.
    """
    if not penalty.adaptive or penalty.largest < penalty.ceiling:
        return ""
    solved = [h for h in history if h.subproblem_status in SOLVED]
    accepted = [h for h in history if h.accepted]
    if len(solved) < WINDOW or len(accepted) < WINDOW:
        return ""
    if not all(max(h.virtual_control, h.buffer) > tolerance for h in solved[-WINDOW:]):
        return ""
    for name, measure in (("constraint violation", "constraint_violation"), ("dynamics defect", "defect")):
        values = np.array([getattr(h, measure) for h in accepted])
        recent, before = values[-WINDOW:].min(), values[:-WINDOW].min(initial=values[-WINDOW])
        if recent > tolerance and recent > 0.5 * before:
            return (f"each of the last {WINDOW} solved subproblems still needed virtual control or buffers although "
                    f"the penalty weights had reached {penalty.largest:.3g} (their ceiling is {penalty.ceiling:.3g}), "
                    f"and the largest {name} of the accepted iterates stopped decreasing at {recent:.3g} (scaled)")
    return ""


def unmoved_controls(problem: Problem, guess: np.ndarray, u: np.ndarray) -> str:
    """A hint naming the controls the iteration never moved from the guess, or an empty string.

    Parameters
    ----------
    problem : Problem
        Supplies the control scales and names.
    guess : ndarray, shape (N, n_u)
        The controls of the initial guess.
    u : ndarray, shape (N, n_u)
        The controls of the returned iterate.

    Returns
    -------
    str
    """
    change = np.max(np.abs(u - guess), axis=0) / problem.u_scale
    still = [problem.control_names[j] for j in np.flatnonzero(change <= UNMOVED)]
    if not still:
        return ""
    names = ", ".join(repr(name) for name in still)
    return (f"the control{'s' if len(still) > 1 else ''} {names} never left the initial guess (scaled change "
            f"<= {UNMOVED:g}): from a guess on a symmetry of the problem (e.g. a straight line through the middle "
            f"of a symmetric obstacle, or along a line the dynamics leave only to second order) the linearisation "
            f"offers no side to move to; try another initial_guess (one that bends to one side) before concluding "
            f"that the problem is infeasible")


def derivative_finding(problem: Problem, report: DerivativeReport, x: np.ndarray, w: np.ndarray, t: np.ndarray,
                       status: Status, traced: bool = False) -> str:
    """What the derivative checks found, for the message; an empty string when the derivatives agree.

    Parameters
    ----------
    problem : Problem
        The problem solved.
    report : DerivativeReport
        The check at the guess, made when the solve started.
    x : ndarray, shape (N + 1, n_x)
        The returned iterate's node states, checked too after one of the :data:`FAILURES`.
    w : ndarray, shape (N, n_w)
        Its extended controls.
    t : ndarray, shape (N + 1,)
        Its node times [s].
    status : Status
        How the solve ended.
    traced : bool
        The flows' derivatives came from CasADi's differentiation of the traced dynamics: then neither the
        ``jacobians`` given nor complex step of the dynamics were used, and a disagreement of theirs is reported
        as such.

    Returns
    -------
    str
        ``"; ..."`` to append to the message, or an empty string.
    """
    if report.ok and status in FAILURES:
        report = check_at_points(problem, x, w, t, random_points=0, rng=np.random.default_rng(0),
                                 label="the last iterate")
    if report.ok:
        return ""
    if traced and all(mismatch.function == "dynamics" for mismatch in report.mismatches):
        return (f"; the dynamics' derivatives by the Jacobians given or by complex step disagree with independent "
                f"ones, but the solve did not use them (CasADi differentiated the traced dynamics): {report.message}")
    if status in FAILURES:
        return f"; the derivatives seqcvx uses are wrong, which alone can cause this: {report.message}"
    return f"; but the derivatives seqcvx uses are wrong, so the iterate may not be optimal: {report.message}"
