"""Whether the convex constraints admit a point at all, whatever the dynamics, and which of them contradict.

With its virtual control the subproblem meets the linearised dynamics by any trajectory, and its
buffers meet the linearised path constraints: if even that program is infeasible, only the convex
part can be at fault — the user's ``constraints``, the bounds and ``x0``.  :func:`contradiction`
confirms it with a feasibility program of its own (cvxpy with Clarabel, on the same scaled node
variables, without the dynamics) and then finds a subset that contradicts itself and every one of
whose members is needed for the contradiction (a deletion filter: each group is left out in turn
and stays out while the rest is still infeasible).  Each member is named as the user wrote it:
the constraint item as it prints, a bound with its state and the nodes where it cannot hold, x0
with its state.  It runs only when the first subproblems have failed, so it costs nothing on
problems that solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from ..problem.problem import Problem
from .user_program import UserProgram

__all__ = ["contradiction"]

#: cvxpy statuses that prove the feasibility program infeasible.
_INFEASIBLE = (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)
#: How many nodes (or intervals) a message lists before it counts the rest.
_LISTED = 5


@dataclass
class _Group:
    """Constraints that are named together: one item of the user's, one side of one bound, one state of x0."""

    label: str
    constraints: list[cp.Constraint]
    variable: cp.Expression | None = None  # a bound's variable (a vector over nodes or intervals) ...
    limit: float = 0.0  # ... its scaled limit ...
    sign: float = 0.0  # ... and side: sign * (variable - limit) <= 0
    first: int = 0  # the index of the first node (1 for the state bounds) or interval (0)
    where: str = "node"


def contradiction(problem: Problem, user: UserProgram) -> str:
    """Describe a contradiction among the convex constraints, bounds and ``x0``, if there is one.

    Parameters
    ----------
    problem : Problem
        Supplies ``x0``, the bounds, the scales and the names.
    user : UserProgram
        The user's constraints on the scaled node variables.

    Returns
    -------
    str
        Empty when the convex constraints admit a point (the failure lies elsewhere); otherwise the
        members of a contradiction, each named, e.g. ``"'constraints' item 0 (1.0 <= X[10, 0]) and
        'constraints' item 1 (X[10, 0] <= 0.0)"``.
    """
    groups = _groups(problem, user)
    if not _infeasible(groups):
        return ""
    needed = list(groups)
    for group in groups:
        rest = [g for g in needed if g is not group]
        if rest and _infeasible(rest):
            needed = rest
    labels = [_located(group, needed) for group in needed]
    if len(labels) == 1:
        return f"{labels[0]} cannot hold by itself"
    return f"{', '.join(labels[:-1])} and {labels[-1]} cannot hold together"


def _infeasible(groups: list[_Group]) -> bool:
    """Whether the constraints of ``groups`` together admit no point."""
    constraints = [c for group in groups for c in group.constraints]
    program = cp.Problem(cp.Minimize(0), constraints)
    try:
        program.solve(solver=cp.CLARABEL)
    except cp.error.SolverError:
        return False  # no proof either way: do not claim a contradiction
    return program.status in _INFEASIBLE


def _located(group: _Group, needed: list[_Group]) -> str:
    """The group's label and, for a bound, the nodes (or intervals) where it cannot hold with the others."""
    if group.variable is None:
        return group.label
    slack = cp.Variable(group.variable.shape, nonneg=True)
    others = [c for g in needed if g is not group for c in g.constraints]
    program = cp.Problem(cp.Minimize(cp.sum(slack)), [*others, group.sign * (group.variable - group.limit) <= slack])
    try:
        program.solve(solver=cp.CLARABEL)
    except cp.error.SolverError:
        return group.label
    if program.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or slack.value is None:
        return group.label
    where = group.first + np.flatnonzero(slack.value > 1e-6 * max(1.0, float(np.max(slack.value))))
    if not where.size:
        return group.label
    listed = ", ".join(str(k) for k in where[:_LISTED]) + (f" and {where.size - _LISTED} more" if where.size > _LISTED
                                                           else "")
    return f"{group.label} at {group.where}{'s' if where.size > 1 else ''} {listed}"


def _groups(problem: Problem, user: UserProgram) -> list[_Group]:
    """Every convex constraint of the subproblem apart from the dynamics, in named groups."""
    variables = user.variables
    X, U = variables["X"], variables["U"]
    texts = user.constraints_in_user_terms()
    groups = [_Group(f"'constraints' item {i} ({text})", [constraint])
              for i, (text, constraint) in enumerate(zip(texts, user.constraints, strict=True))]
    for j, name in enumerate(problem.state_names):
        if problem.free_start[j]:
            continue
        value = problem.x0[j]
        groups.append(_Group(f"x0[{j}] = {value:g} (state {name!r}, X[0, {j}] is fixed to it)",
                             [X[0, j] == value / problem.x_scale[j]]))
    sides = (("lower", -1.0, 0), ("upper", 1.0, 1))
    for label, bounds, scales, names, variable, first, where in (
            ("x_bounds", problem.x_bounds, problem.x_scale, problem.state_names, X[1:], 1, "node"),
            ("u_bounds", problem.u_bounds, problem.u_scale, problem.control_names, U, 0, "interval")):
        for j, name in enumerate(names):
            for side, sign, which in sides:
                bound = bounds[which][j]
                if np.isfinite(bound):
                    limit = bound / scales[j]
                    groups.append(_Group(f"the {side} bound {label}[{which}][{j}] = {bound:g} of {name!r}",
                                         [sign * (variable[:, j] - limit) <= 0], variable[:, j], limit, sign, first,
                                         where))
    if "P" in variables:
        for j, name in enumerate(problem.parameter_names):
            for side, sign, which in sides:
                bound = problem.p_bounds[which][j]
                if np.isfinite(bound):
                    limit = bound / problem.p_scale[j]
                    groups.append(_Group(f"the {side} bound p_bounds[{which}][{j}] = {bound:g} of {name!r}",
                                         [sign * (variables["P"][j] - limit) <= 0]))
    if "T" in variables:
        low, high = problem.final_time_bounds
        T = variables["T"]
        groups.append(_Group(f"the final time's bounds horizon = ({low:g}, {high:g})",
                             [T >= low / problem.final_time_scale, T <= high / problem.final_time_scale]))
    return groups
