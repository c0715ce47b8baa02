"""The outcome of a solve: the status it ends with, settled against the re-simulation, and the message saying why.

The iteration stops with a provisional status; :func:`conclusion` settles it: a convex solver that kept
failing turns an iteration limit into ``SUBPROBLEM_FAILED``, and that into ``INFEASIBLE`` when the history
shows the problem infeasible (:func:`~seqcvx.iteration.failure.persistent_infeasibility`); a converged
iterate whose re-simulation leaves the nodes, or breaks the constraints between them, is
``SIMULATION_MISMATCH`` or ``VIOLATED_BETWEEN_NODES``.  The message adds, where the iteration did not
converge, the virtual control and the violation the returned iterate still needs, a fixed
``virtual_weight`` that dwarfs the multipliers, controls the infeasible iteration never moved, and what the
derivative checks found.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..problem.problem import Problem
from ..results.result import Iterate, Status
from ..transcription.flow_model import FlowModel
from ..transcription.path import ElasticRows, constraint_names
from ..transcription.simulate import Simulation
from .derivative_check import DerivativeReport
from .failure import derivative_finding, persistent_infeasibility, unmoved_controls
from .penalty import Penalty
from .step import Reference

if TYPE_CHECKING:
    from .solve import Settings

__all__ = ["conclusion", "HEAVY_PENALTY"]

#: A penalty weight this many times the dynamics' multipliers is flagged as a likely cause of slow progress.
HEAVY_PENALTY = 20.0


def conclusion(status: Status, reference: Reference, simulation: Simulation, *, problem: Problem, model: FlowModel,
               settings: Settings, history: list[Iterate], penalty: Penalty, solver: str, contradiction: str | None,
               guess: np.ndarray, derivatives: DerivativeReport) -> tuple[Status, str]:
    """The status a solve ends with and its message.

    Parameters
    ----------
    status : Status
        The status the iteration stopped with.
    reference : Reference
        The iterate returned.
    simulation : Simulation
        Its re-simulation (dense with ``between_nodes``).
    problem : Problem
        The problem solved.
    model : FlowModel
        Its dynamics on extended controls (the iterate's node times and controls).
    settings : Settings
        The solve's options (its tolerances and ``virtual_weight``).
    history : list of Iterate
        Every iteration's record.
    penalty : Penalty
        The penalty weights at the end.
    solver : str
        The convex back-end's name.
    contradiction : str or None
        The convex constraints' contradiction, if one was found.
    guess : ndarray, shape (N, n_u)
        The controls of the initial guess.
    derivatives : DerivativeReport
        The derivative check made at the start.

    Returns
    -------
    status : Status
        The settled status.
    message : str
        Its message with the details.
    """
    unsolved = [h.subproblem_status for h in history[-10:] if h.subproblem_status != "optimal"]
    if status is Status.MAX_ITERATIONS and len(unsolved) >= 5:
        status = Status.SUBPROBLEM_FAILED  # the convex solver, not the problem, is what failed
    failed = (f"solver {solver!r} returned {sorted(set(unsolved))} on {len(unsolved)} of the last "
              f"{min(10, len(history))} subproblems")
    evidence = "" if status is not Status.SUBPROBLEM_FAILED else \
        persistent_infeasibility(history, penalty, settings.feasibility_tol)
    if evidence:
        status = Status.INFEASIBLE  # the solver failed because the problem is infeasible, not the reverse
    message = status.message
    between = _between_node_excess(problem, simulation, settings.verify_tol)
    boundary = _boundary_excess(problem, simulation, reference, model, settings.verify_tol) \
        if status is Status.CONVERGED else ""
    if status is Status.CONVERGED and simulation.max_node_error > settings.verify_tol:
        status = Status.SIMULATION_MISMATCH
        message = f"{status.message} (largest scaled node error {simulation.max_node_error:.3g})"
    elif status is Status.CONVERGED and boundary:
        status = Status.SIMULATION_MISMATCH
        message = f"{status.message}: {boundary}"
    elif status is Status.CONVERGED and problem.between_nodes and between:
        status = Status.VIOLATED_BETWEEN_NODES
        message = f"{status.message}: {between}"
    elif status is Status.SUBPROBLEM_FAILED:
        message = f"{status.message}: {failed}"
    elif evidence:
        message = (f"{status.message}: {evidence}; only then did the solver fail on the ill-conditioned "
                   f"programs ({failed})")
    elif status is Status.INFEASIBLE_CONSTRAINTS:
        message = f"{status.message}: {contradiction}"
    elif status is Status.WRONG_JACOBIANS:
        return status, f"{status.message}: {derivatives.message}"
    t = model.node_times(reference.w)
    u = model.split(reference.w)[0]
    if status not in (Status.CONVERGED, Status.SIMULATION_MISMATCH, Status.VIOLATED_BETWEEN_NODES,
                      Status.INFEASIBLE_CONSTRAINTS):
        message += "; " + _defect_summary(problem, t, reference.linear.defect, settings.feasibility_tol)
        if reference.rows is not None:
            message += "; " + _violation_summary(problem, t, reference.rows, settings.feasibility_tol)
    if status in (Status.MAX_ITERATIONS, Status.TIME_LIMIT) and settings.virtual_weight is not None:
        message += _weight_hint(history, settings.virtual_weight)
    hint = unmoved_controls(problem, guess, u) if status is Status.INFEASIBLE else ""
    message += f"; {hint}" if hint else ""
    message += derivative_finding(problem, derivatives, reference.x, reference.w, t, status,
                                  traced=model.engine.name == "casadi")
    return status, message


def _weight_hint(history: list[Iterate], virtual_weight: float) -> str:
    """A hint when ``virtual_weight`` dwarfs the dynamics' multipliers: the merit is then ruled by the
    steps' second-order defects, the trust region stays tight and the iteration creeps."""
    multipliers = [h.multiplier for h in history if math.isfinite(h.multiplier)]
    if not multipliers or virtual_weight <= HEAVY_PENALTY * multipliers[-1]:
        return ""
    largest = multipliers[-1]
    return (f"; virtual_weight = {virtual_weight:g} is {virtual_weight / largest:.0f} times the largest "
            f"multiplier of the linearised dynamics ({largest:.3g}), so second-order defects rule the merit: "
            f"a weight of a few times the multiplier (e.g. virtual_weight={4.0 * largest:.3g}) may converge faster")


def _defect_summary(problem: Problem, t: np.ndarray, defect: np.ndarray, tolerance: float) -> str:
    """Describe the virtual control the returned iterate still needs: its size and where it sits."""
    scaled = np.abs(defect / problem.x_scale)
    k, j = np.unravel_index(np.argmax(scaled), scaled.shape)
    where = np.flatnonzero(scaled.max(axis=1) > tolerance)
    if where.size == 0:
        return f"no virtual control needed (scaled defects <= {tolerance:.3g})"
    return (f"residual virtual control (nonlinear defect) largest {scaled[k, j]:.3g} (scaled) in state "
            f"{problem.state_names[j]!r} on interval {k} (t = {t[k]:.4g} to {t[k + 1]:.4g} s), "
            f"sum {scaled.sum():.3g}, above {tolerance:.3g} on {where.size} of {problem.N} intervals "
            f"between t = {t[where[0]]:.4g} and {t[where[-1] + 1]:.4g} s")


def _violation_summary(problem: Problem, t: np.ndarray, rows: ElasticRows, tolerance: float) -> str:
    """Describe the nonconvex constraints' violation the returned iterate still has: which, where, when."""
    if rows.largest <= tolerance:
        return f"the nonconvex constraints hold (scaled violations <= {tolerance:.3g})"
    r = int(np.argmax(rows.value))
    names = constraint_names(problem)
    where = "at node" if float(rows.position[r]).is_integer() else "between nodes, in interval"
    place = int(rows.position[r]) if where == "at node" else int(rows.interval[r])
    count = int(np.sum(rows.value > tolerance))
    time = np.interp(rows.position[r], np.arange(t.size), t)
    return (f"violated constraint: largest {rows.value[r]:.3g} (scaled) of '{names[rows.name[r]]}' {where} {place} "
            f"(t = {time:.4g} s), above {tolerance:.3g} at {count} of {rows.value.size} points")


def _boundary_excess(problem: Problem, simulation: Simulation, reference: Reference, model: FlowModel,
                     tolerance: float) -> str:
    """The boundary conditions the re-simulated final state violates by more than ``tolerance`` (scaled), or ''
    (also without boundary conditions)."""
    if problem.boundary is None:
        return ""
    _, p_rows, _ = model.split(reference.w[-1:])
    p = np.zeros(0) if p_rows is None else p_rows[0]
    violation = problem.boundary.violation(simulation.x[0], simulation.x[-1], model.final_time(reference.w), p)
    worst = np.flatnonzero(violation > tolerance)
    return "; ".join(f"boundary condition {problem.boundary.names[j]} violated by {violation[j]:.3g} (scaled) at "
                     f"the re-simulated final state" for j in worst)


def _between_node_excess(problem: Problem, simulation: Simulation, tolerance: float) -> str:
    """The constraints the dense re-simulation violates beyond ``tolerance`` (scaled), with their largest
    violations and times; an empty string when there are none."""
    excess = []
    for name, value, when, size in zip(problem.path_names, simulation.path_violation, simulation.path_violation_time,
                                       problem.path_scale, strict=True):
        if value > tolerance * size:
            excess.append(f"'{name}' by {value:.3g} at t = {when:.6g} s")
    for j, (value, when) in enumerate(zip(simulation.bound_violation, simulation.bound_violation_time,
                                          strict=True)):
        if value > tolerance * problem.x_scale[j]:
            unit = f" {problem.state_units[j]}" if problem.state_units[j] else ""
            excess.append(f"bound of {problem.state_names[j]!r} by {value:.3g}{unit} at t = {when:.6g} s")
    return "; ".join(excess)
