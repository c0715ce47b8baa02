"""The judgement of a step: the merit reduction the subproblem's model predicts, the ratio ρ of the actual to it
and the step's acceptance, what the linear models missed for a second-order correction, and a rejected step
shortened for backtracking.

The merit of a point is ``J + Σ λ|defect| + Σ μ max(g, 0)`` (scaled, the weights of
:class:`~seqcvx.iteration.penalty.Penalty`); the subproblem's model of it at its solution replaces the
nonlinear defects and violations by the virtual control and the buffers and adds the curvature term.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..transcription.discretize import Discretization
from ..transcription.flow_model import FlowModel
from ..transcription.path import ElasticRows
from .curvature import Curvature
from .penalty import Penalty
from .subproblem import SubproblemSolution
from .trust import TrustWeight

__all__ = ["Reference", "SOC_BELOW", "BACKTRACK", "predicted_reduction", "poor", "judge", "linearisation_error",
           "shortened"]

#: A step whose ratio of actual to predicted merit reduction falls below this gets a second-order correction.
SOC_BELOW = 0.75
#: Fractions of a rejected step tried, in turn, before the trust region is tightened (empty: none).
BACKTRACK = (0.5, 0.25)


@dataclass
class Reference:
    """The iterate the next subproblem is built about, and a step is judged from.

    Attributes
    ----------
    x : ndarray, shape (N + 1, n_x)
        States at the nodes.
    w : ndarray, shape (N, n_w)
        Extended controls (controls, parameters, final time).
    linear : Discretization
        The dynamics' linear model about ``(x, w)`` (its ``defect`` is the nonlinear defect).
    rows : ElasticRows or None
        The nonconvex constraints linearised about ``(x, w)`` (their ``value`` is the violation).
    cost : float
        The user's objective at ``(x, w)``.
    merit : float
        ``cost + virtual_weight * (sum |defect| + sum max(value, 0))`` (scaled; in a feasibility restoration
        the cost weighs only :data:`~seqcvx.iteration.solve.RESTORATION_WEIGHT`).
    feasible : bool
        Whether ``(x, w)`` satisfies the convex constraints, so that its merit can be compared.
    curvature : Curvature or None
        The second-order model about ``(x, w)`` (None: first-order).
    """

    x: np.ndarray
    w: np.ndarray
    linear: Discretization
    rows: ElasticRows | None
    cost: float
    merit: float
    feasible: bool = True
    curvature: Curvature | None = None

    @property
    def violation(self) -> float:
        """The largest scaled violation of the nonconvex constraints (0 when they hold)."""
        return 0.0 if self.rows is None else self.rows.largest


def predicted_reduction(reference: Reference, candidate: SubproblemSolution, penalty: Penalty,
                        objective_weight: float = 1.0) -> float:
    """The merit reduction the subproblem's model predicts for ``candidate``.

    Parameters
    ----------
    reference : Reference
        The point the subproblem was built about (its merit and rows).
    candidate : SubproblemSolution
        The subproblem's solution (its cost, curvature term, virtual control and buffers).
    penalty : Penalty
        The weights the merits are measured with.
    objective_weight : float
        The objective's weight in the merit (1; a feasibility restoration's small one).

    Returns
    -------
    float
        The reference's merit less the model's merit at the candidate.
    """
    model_merit = objective_weight * candidate.cost + candidate.curvature + penalty.model(
        candidate.virtual, reference.rows, candidate.buffers)
    return reference.merit - model_merit


def poor(reference: Reference, new: Reference, predicted: float) -> bool:
    """Whether a step's actual merit reduction falls short of ``SOC_BELOW`` of a positive predicted one.

    Parameters
    ----------
    reference : Reference
        The point the step was taken from.
    new : Reference
        The step's point, linearised (its merit).
    predicted : float
        The reduction the model predicted (:func:`predicted_reduction`).

    Returns
    -------
    bool
        True: a candidate for a second-order correction.
    """
    return predicted > 0 and reference.merit - new.merit < SOC_BELOW * predicted


def judge(reference: Reference, candidate: SubproblemSolution, new: Reference, predicted: float,
          trust: TrustWeight, feasibility_tol: float) -> tuple[float, bool]:
    """The ratio ρ of the actual to the ``predicted`` merit reduction and whether the step is accepted.

    A step from a reference that breaks the convex constraints has no comparable merit and is accepted. A
    step with no predicted gain is accepted unless the merit got worse; if it still needed virtual control, the
    trust region is what held it back and is loosened.  Otherwise ``trust`` judges ρ.

    Parameters
    ----------
    reference : Reference
        The point the step was taken from.
    candidate : SubproblemSolution
        The step (the virtual control and buffers it needed).
    new : Reference
        The step's point, linearised (its merit).
    predicted : float
        The reduction the model predicted (:func:`predicted_reduction`).
    trust : TrustWeight
        The trust weight, adapted here.
    feasibility_tol : float
        The scaled virtual control or buffer below which a step met the linear models.

    Returns
    -------
    rho : float
        ``nan`` where it is not defined (an infeasible reference, no predicted gain).
    accepted : bool
    """
    if not reference.feasible:
        return math.nan, True
    actual = reference.merit - new.merit
    negligible = 1e-12 * (1.0 + abs(reference.merit))
    virtual = candidate.needed
    if predicted <= negligible:
        # No predicted gain: accept unless the merit got worse.  If virtual control remains,
        # the trust region is holding the step back (the solver prefers nu to moving): loosen it.
        accepted = actual >= -negligible
        if not accepted:
            trust.tighten(2.0)
        elif virtual > feasibility_tol:
            trust.tighten(0.5)
        return math.nan, accepted
    rho = actual / predicted
    return rho, trust.update(rho, held_back=virtual > 1e3 * feasibility_tol)


def linearisation_error(model: FlowModel, reference: Reference, solution: SubproblemSolution,
                        trial: Reference, applied: tuple[np.ndarray, np.ndarray] | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
    """What the linear models about a reference missed at a subproblem's solution (scaled units).

    The terms of a second-order correction: added to the linear models' constant terms, they make the
    corrected point's defects and violations of higher order (the remedy for the Maratos effect).  At a point
    that was itself solved with a correction ``applied``, the terms of the next one: the dynamics' rows met the
    shifted model there, so their miss is the defect plus the shift (the elastic rows' is measured against their
    unshifted model already).

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (its scales).
    reference : Reference
        The point the subproblem was built about (its nodes and elastic rows).
    solution : SubproblemSolution
        The subproblem's solution (the trial point).
    trial : Reference
        The trial point linearised: its ``linear.defect`` and rows' ``value`` are the nonlinear ones.
    applied : (ndarray, ndarray), optional
        The correction ``solution`` was solved with (shapes (N, n_x) and (R,)); none by default.

    Returns
    -------
    dynamics : ndarray, shape (N, n_x)
        The flow's nonlinear value minus its linear model: the trial's defect plus its virtual control.
    rows : ndarray, shape (R,)
        Each row's nonlinear value minus its linear model.
    """
    dynamics = trial.linear.defect / model.x_scale + solution.virtual
    if applied is not None:
        dynamics = dynamics + applied[0]
    if reference.rows is None:
        return dynamics, np.zeros(0)
    predicted = reference.rows.value + _row_change(model, reference.rows, solution.x - reference.x,
                                                   solution.w - reference.w)
    return dynamics, trial.rows.value - predicted


def shortened(reference: Reference, candidate: SubproblemSolution, fraction: float, model: FlowModel,
              evaluate: Callable[[np.ndarray, np.ndarray], tuple[float, float]]) -> SubproblemSolution:
    """``candidate``'s step from ``reference`` shortened to ``fraction``, with the subproblem's model there.

    The model along the step: the objective itself (evaluated), the curvature term times the fraction squared,
    and the linear models' residuals at that fraction in place of the virtual control and the buffers, so
    that :func:`predicted_reduction` gives the reduction the model predicts for the shorter step.

    Parameters
    ----------
    reference : Reference
        The point the step was taken from.
    candidate : SubproblemSolution
        The full step.
    fraction : float
        Its fraction, in (0, 1).
    model : FlowModel
        The problem's dynamics on extended controls (its scales).
    evaluate : callable
        ``evaluate(x, w) -> (cost, violation)``: the user's objective at a point
        (:meth:`~seqcvx.iteration.subproblem.Subproblem.evaluate`).

    Returns
    -------
    SubproblemSolution
        ``candidate`` with the shorter step's ``x``, ``w``, ``cost``, ``virtual`` (the dynamics' residual,
        shape (N, n_x)), ``buffers`` (the rows' linearised violations, shape (R,)), ``step`` and ``curvature``.
    """
    dx, dw = candidate.x - reference.x, candidate.w - reference.w
    x, w = reference.x + fraction * dx, reference.w + fraction * dw
    cost, _ = evaluate(x, w)
    residual = (1.0 - fraction) * (reference.linear.defect / model.x_scale) - fraction * candidate.virtual
    rows = reference.rows
    buffers = np.zeros(0) if rows is None else \
        np.clip(rows.value + fraction * _row_change(model, rows, dx, dw), 0.0, None)
    return replace(candidate, x=x, w=w, cost=cost, virtual=residual, buffers=buffers, step=fraction * candidate.step,
                   curvature=fraction**2 * candidate.curvature)


def _row_change(model: FlowModel, rows: ElasticRows, dx: np.ndarray, dw: np.ndarray) -> np.ndarray:
    """The elastic rows' linear change along the step ``(dx, dw)`` (physical units), shape (R,)."""
    return rows.change(dx / model.x_scale, dw / model.w_scale)
