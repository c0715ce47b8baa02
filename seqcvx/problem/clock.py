"""Dynamics that depend on time: a problem with ``f(t, x, u)`` solved as one with a clock state.

With ``time_varying=True`` the dynamics, the path constraints and their Jacobians take the time ``t`` [s] first.
:func:`clocked` writes the same problem with time as a last state, ``t' = 1`` from ``t(0) = 0``: the Runge-Kutta
flow integrates it exactly (its right-hand side is constant), so every stage of every interval sees its own
physical time, also with a free final time, where the dilated dynamics give ``t = τ T`` and the flow's sensitivity
to ``T`` carries ``∂f/∂t τ`` exactly through the same variational equations.  :func:`~seqcvx.solve` and
:func:`~seqcvx.simulate` work on the clocked problem and return what the user's problem has: its ``n_x`` states.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ProblemDefinitionError

__all__ = ["clocked", "with_clock", "CLOCK_NAME"]

#: The name of the clock state inside the clocked problem (its unit: seconds).
CLOCK_NAME = "t"


def with_clock(x: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Node states with the clock as a last column, the node times ``t_k``.

    Parameters
    ----------
    x : ndarray, shape (N + 1, n_x)
        The user's states at the nodes.
    times : ndarray, shape (N + 1,)
        The node times [s] (``Problem.node_times(T)``).

    Returns
    -------
    ndarray, shape (N + 1, n_x + 1)
    """
    x = np.asarray(x, dtype=float)
    return np.concatenate([x, np.asarray(times, dtype=float)[:, None]], axis=1)


def _timed(function: Any, label: str, symbol: str, *arguments: Any) -> Any:
    """``function(t, x, u[, p])``, a TypeError (a function that does not take the time first) named."""
    try:
        return function(*arguments)
    except TypeError as error:
        called = ", ".join(["t", "x", "u", "p"][: len(arguments)])
        raise ProblemDefinitionError(f"'{label}' raised a TypeError when called as {symbol}({called}) "
                                     f"(time_varying=True passes the time first, shape (K,)): {error}") from error


def _pad(matrix: Any, columns: int = 1) -> np.ndarray:
    """A Jacobian with zero columns appended for the clock (which the function does not see as a state)."""
    matrix = np.asarray(matrix)
    return np.concatenate([matrix, np.zeros(matrix.shape[:-1] + (columns,), dtype=matrix.dtype)], axis=-1)


def clocked(problem: Any, given: dict[str, Any]) -> Any:
    """The time-varying ``problem`` with time as its last state.

    Parameters
    ----------
    problem : Problem
        The user's problem, validated up to its functions (its sizes, bounds, scales, names, grid).
    given : dict
        The user's functions and what describes them, as given to the Problem: ``dynamics`` ``f(t, x, u[, p])``
        (vectorised, ``t`` of shape ``(K,)``), ``jacobians`` (``(A, B[, C], F_t)``, ``F_t = ∂f/∂t`` of shape
        ``(K, n_x)``), ``path_constraints`` ``g(t, x, u[, p])``, ``path_jacobians`` (``(G_x, G_u[, G_p], G_t)``,
        ``G_t`` of shape ``(K, n_g)``), ``path_names``, ``path_scale``, ``substeps`` and the ``boundary_*``
        arguments (the boundary function taking the user's states).

    Returns
    -------
    Problem
        ``n_x + 1`` states, the clock last (named :data:`CLOCK_NAME`, unbounded, scale the final time's).
    """
    dynamics, jacobians = given["dynamics"], given["jacobians"]
    path_constraints, path_jacobians = given["path_constraints"], given["path_jacobians"]
    boundary = {key: value for key, value in given.items() if key.startswith("boundary_")}
    from .problem import Problem  # the module that calls this one

    n = problem.n_x
    T_scale = problem.final_time_scale

    def clocked_dynamics(x: np.ndarray, u: np.ndarray, *p: np.ndarray) -> np.ndarray:
        dx = np.asarray(_timed(dynamics, "dynamics", "f", x[:, n], x[:, :n], u, *p))
        return np.concatenate([dx, np.ones_like(x[:, n:])], axis=1)

    def clocked_jacobians(x: np.ndarray, u: np.ndarray, *p: np.ndarray) -> tuple[np.ndarray, ...]:
        *parts, F_t = jacobians(x[:, n], x[:, :n], u, *p)
        A = np.concatenate([np.asarray(parts[0]), np.asarray(F_t)[:, :, None]], axis=2)
        A = np.concatenate([A, np.zeros((A.shape[0], 1, n + 1))], axis=1)
        return (A, *(np.concatenate([np.asarray(B), np.zeros((np.shape(B)[0], 1, np.shape(B)[2]))], axis=1)
                     for B in parts[1:]))

    def clocked_path(x: np.ndarray, u: np.ndarray, *p: np.ndarray) -> np.ndarray:
        return _timed(path_constraints, "path_constraints", "g", x[:, n], x[:, :n], u, *p)

    def clocked_path_jacobians(x: np.ndarray, u: np.ndarray, *p: np.ndarray) -> tuple[np.ndarray, ...]:
        *parts, G_t = path_jacobians(x[:, n], x[:, :n], u, *p)
        return (np.concatenate([np.asarray(parts[0]), np.asarray(G_t)[:, :, None]], axis=2), *parts[1:])

    h, H = boundary.get("boundary_constraints"), boundary.get("boundary_jacobians")
    clocked_boundary = dict(boundary)
    if h is not None:
        clocked_boundary["boundary_constraints"] = lambda x0, xN, *rest: h(x0[:n], xN[:n], *rest)
    if H is not None:
        def clocked_boundary_jacobians(x0: np.ndarray, xN: np.ndarray, *rest: Any) -> tuple[np.ndarray, ...]:
            H_0, H_N, *others = H(x0[:n], xN[:n], *rest)
            return (_pad(H_0), _pad(H_N), *others)
        clocked_boundary["boundary_jacobians"] = clocked_boundary_jacobians
    objective, constraints = problem.objective, problem.constraints
    lower, upper = problem.x_bounds
    result = Problem(
        clocked_dynamics, [*(None if free else value for value, free in zip(problem.x0, problem.free_start,
                                                                          strict=True)), 0.0],
        n_u=problem.n_u, horizon=problem.horizon, N=problem.N, grid=problem.grid,
        objective=lambda X, U, *rest: objective(X[:, :n], U, *rest),
        constraints=None if constraints is None else (lambda X, U, *rest: constraints(X[:, :n], U, *rest)),
        jacobians=None if jacobians is None else clocked_jacobians,
        x_bounds=(np.append(lower, -np.inf), np.append(upper, np.inf)), u_bounds=problem.u_bounds,
        x_scale=np.append(problem.x_scale, T_scale), u_scale=problem.u_scale, initial_guess=None,
        substeps=given["substeps"],
        path_constraints=None if path_constraints is None else clocked_path,
        path_jacobians=None if path_jacobians is None else clocked_path_jacobians,
        path_names=given["path_names"], path_scale=given["path_scale"],
        between_nodes=problem.between_nodes, n_p=problem.n_p,
        p_bounds=problem.p_bounds if problem.n_p else None, p_scale=problem.p_scale if problem.n_p else None,
        state_names=(*problem.state_names, CLOCK_NAME), control_names=problem.control_names,
        parameter_names=problem.parameter_names, state_units=(*problem.state_units, "s"),
        control_units=problem.control_units, parameter_units=problem.parameter_units, name=problem.name,
        **clocked_boundary)
    result.scales_given = problem.scales_given  # the user's own: the clock's scale is the final time's
    return result
