"""What every problem of the published set shares: its :class:`Case` record and :func:`shooting_from`, which builds
IPOPT's NLP on seqcvx's own transcription of a :class:`seqcvx.Problem`.

The reference of each problem is CasADi + IPOPT (exact Hessian) on the *same* finite-dimensional problem seqcvx
solves: the same RK4 flow with the same substeps under a zero-order hold, the same bounds at the same nodes, the
same path-constraint points, from the same guess.  The dynamics and path constraints are the problem's own numpy
functions, traced into CasADi SX by calling them on object arrays of SX scalars (so they must use numpy arithmetic
and ufuncs that SX implements: ``+ - * / **``, ``np.sin``, ``np.cos``, ``np.exp``, ``np.sqrt``, ``np.tanh``,
``np.arctan``, ... but not ``np.arctan2``, ``np.maximum`` or ``abs`` of a branch).  Only the objective and the
convex constraints, which seqcvx takes as cvxpy expressions, are written again for CasADi by each problem.  What
makes the model itself trustworthy is the published value each case is compared with (:attr:`Case.published`).

Import with ``examples/`` on ``sys.path``: ``from published.common import Case, shooting_from``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

import seqcvx
from seqcvx.iteration.guess import initial_reference
from seqcvx.transcription.flow_model import FlowModel

__all__ = ["Case", "shooting_from", "traced", "cost_value"]


def cost_value(x: np.ndarray, cost: float) -> float:
    """The quantity compared with the published value by default: the cost itself."""
    return float(cost)


@dataclass(frozen=True)
class Case:
    """One problem of the published set.

    Attributes
    ----------
    name : str
        Its label (the module's name).
    problem : callable
        ``problem(N) -> seqcvx.Problem``, with its default guess.
    reference : callable
        ``reference(N) -> shooting_nlp.ShootingProblem``: IPOPT's NLP on the same transcription (see
        :func:`shooting_from`), from the same guess.
    N : int
        The number of intervals the set solves it on.
    source : str
        Where the problem is written from (paper, book, repository file).
    published : float or None
        A value published for it (None: none is), compared with :attr:`value` of the answer.
    published_note : str
        What the published value is (its grid, its discretisation): the tolerance it can be held to.
    value : callable
        ``value(x, cost) -> float`` from the node states (N + 1, n_x) and the cost: the quantity the published
        value gives (the cost by default).
    feasible : bool
        False for a problem built to be infeasible (seqcvx must say ``INFEASIBLE``).
    """

    name: str
    problem: Callable[[int], seqcvx.Problem]
    reference: Callable[[int], Any]
    N: int
    source: str
    published: float | None = None
    published_note: str = ""
    value: Callable[[np.ndarray, float], float] = cost_value
    feasible: bool = True


def traced(function: Callable[..., np.ndarray]) -> Callable[..., Any]:
    """``function`` (numpy, vectorised over a leading axis of K points) as a function of CasADi column vectors.

    Parameters
    ----------
    function : callable
        ``function(x, u[, p]) -> (K, n_out)`` on arrays ``(K, n_x)``, ``(K, n_u)``, ``(K, n_p)``.

    Returns
    -------
    callable
        ``call(x, u[, p]) -> casadi.SX`` of shape ``(n_out, 1)`` on SX column vectors (K = 1).
    """
    import casadi as ca

    def call(*columns: Any) -> Any:
        rows = [np.array([[column[i] for i in range(column.shape[0])]], dtype=object) for column in columns]
        out = np.asarray(function(*rows), dtype=object).reshape(-1)
        return ca.vertcat(*[ca.SX(value) if isinstance(value, (int, float)) else value for value in out])

    return call


def shooting_from(problem: seqcvx.Problem, objective: Callable[[Any, Any, Any, Any], Any], *,
                  terminal: Mapping[int, float] | None = None,
                  equalities: Callable[[Any, Any, Any, Any], list[Any]] | None = None,
                  inequalities: Callable[[Any, Any, Any, Any], list[Any]] | None = None) -> Any:
    """IPOPT's multiple-shooting NLP of ``problem`` on seqcvx's transcription, from seqcvx's starting point.

    Taken from ``problem``: ``x0``, ``N``, the horizon (fixed or free), ``substeps``, the bounds, the parameters,
    the dynamics and path constraints (traced into SX, :func:`traced`) and the guess (``problem.initial_guess``
    or seqcvx's default, resolved by seqcvx itself: controls, final time, parameters and, where the guess gives
    them, node states).  Given here: what seqcvx takes as cvxpy expressions.

    Parameters
    ----------
    problem : seqcvx.Problem
        The problem (without ``between_nodes``).
    objective : callable
        ``objective(X, U, T, P) -> casadi scalar``: the problem's objective on ``X`` (n_x, N + 1), ``U``
        (n_u, N), ``T`` (the final time, a float when fixed) and ``P`` (n_p, 1), CasADi MX.
    terminal : dict of int to float, optional
        Final states fixed by the problem's constraints, ``{index: value}``.
    equalities, inequalities : callable, optional
        The problem's other convex constraints as lists of expressions ``== 0`` and ``<= 0``.

    Returns
    -------
    shooting_nlp.ShootingProblem
    """
    from shooting_nlp import ShootingProblem

    if problem.between_nodes:
        raise ValueError("shooting_from does not carry 'between_nodes'; write the ShootingProblem directly.")
    model = FlowModel(problem)
    x, w, _ = initial_reference(problem, model, None)
    u, p, T = model.split(w)
    given = problem.initial_guess
    has_states = isinstance(given, tuple) or (isinstance(given, dict) and "x" in given)
    dynamics = traced(problem.dynamics)
    path = None if problem.path_constraints is None else traced(problem.path_constraints)
    arguments = (lambda f: (lambda x_, u_, p_: f(x_, u_, p_))) if problem.n_p else \
        (lambda f: (lambda x_, u_, p_: f(x_, u_)))
    return ShootingProblem(
        name=problem.name, x0=np.where(problem.free_start, np.nan, problem.x0), n_u=problem.n_u, N=problem.N,
        horizon=tuple(problem.final_time_bounds) if problem.free_final_time else float(problem.horizon),
        dynamics=arguments(dynamics), objective=objective, n_p=problem.n_p, substeps=problem.substeps,
        terminal=dict(terminal or {}), equalities=equalities, inequalities=inequalities,
        path=None if path is None else arguments(path), path_names=tuple(problem.path_names),
        x_bounds=problem.x_bounds, u_bounds=problem.u_bounds, p_bounds=problem.p_bounds if problem.n_p else None,
        u_guess=u, p_guess=None if p is None else p[0], T_guess=None if T is None else float(T[0]),
        x_guess=x if has_states else None,
    )
