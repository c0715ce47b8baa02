"""A :class:`~seqcvx.Result` as a JSON-safe dictionary, for ``json.dump`` (see :func:`result_to_dict`)."""

from __future__ import annotations

import dataclasses
import math
import platform
from importlib import metadata
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .result import Result

__all__ = ["VERSIONED_PACKAGES", "result_to_dict"]

#: Distributions whose installed versions :func:`result_to_dict` records (with Python's).
VERSIONED_PACKAGES: tuple[str, ...] = ("seqcvx", "numpy", "scipy", "cvxpy", "piqp", "clarabel", "osqp")


def _plain(value: Any) -> Any:
    """``value`` with arrays as nested lists, numpy scalars as Python ones and non-finite floats as None."""
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, dict):
        return {str(key): _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def _version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def _violations(names: tuple[str, ...], nodes: np.ndarray | None, nodes_time: np.ndarray | None,
                between: np.ndarray, between_time: np.ndarray) -> dict[str, Any]:
    """One entry of ``constraints`` in :func:`result_to_dict`: names and violations at and between the nodes."""
    return {"names": names, "nodes": nodes, "nodes_time": nodes_time, "between_nodes": between,
            "between_nodes_time": between_time}


def result_to_dict(result: Result) -> dict[str, Any]:
    """The whole of a result as plain lists, numbers, strings and None: ``json.dumps(..., allow_nan=False)`` takes it.

    Non-finite numbers (the ``rho`` of a first step, the merit of a failed
    subproblem, ...) become ``None`` (JSON ``null``).  Arrays become nested lists,
    row by row.

    Parameters
    ----------
    result : Result
        A result from :func:`~seqcvx.solve`.

    Returns
    -------
    dict
        With the keys (N intervals, ``n_x`` states, ``n_u`` controls):

        ``t``
            Node times [s], N + 1 numbers (physical time, also when the final time is free).
        ``x``, ``u``
            States at the nodes, N + 1 lists of ``n_x`` numbers; controls, N lists of ``n_u``.
        ``cost`` : number
            The objective at ``(x, u)``.
        ``final_time`` : number
            The final time [s]: the optimal one when it is free, else the horizon.
        ``parameters`` : dict
            The static parameters by name (``{"K_r": 15.33}``; empty without parameters).
        ``success`` : bool
            True only for a verified optimum (status ``"CONVERGED"``).
        ``status``, ``message`` : str
            The :class:`~seqcvx.Status` member's name (``"CONVERGED"``, ``"INFEASIBLE"``, ...)
            and the message with its details.
        ``iterations`` : int
            Number of subproblems solved.
        ``solver`` : str
            The convex solver.
        ``engine`` : str
            What evaluated the flows and their derivatives (``"casadi"`` or ``"numpy"``).
        ``solve_time``, ``solver_time`` : number
            Wall time of the solve and the part of it inside the convex solver [s].
        ``history``
            One dict per iteration whose keys are the :class:`~seqcvx.Iterate` fields
            (``iteration``, ``merit``, ``model_cost``, ``virtual_control``, ``defect``,
            ``step``, ``trust_weight``, ``rho``, ``accepted``, ``solver_time``,
            ``subproblem_status``).
        ``simulation``
            The re-simulation check: ``max_node_error`` (largest scaled difference
            from the nodes), ``node_error`` (re-simulated minus nodes, N + 1 lists of
            ``n_x``), ``terminal_error`` (its last row) and ``bound_violation`` (largest
            violation of each state's bounds on the fine grid, ``n_x`` numbers, 0 = none).
        ``constraints``
            Where the state bounds and the path constraints are violated: ``bounds`` and ``path``,
            each with ``names`` (the states', the path constraints') and, one number per name,
            ``nodes`` (largest violation at the nodes, where the solve imposes them; 0 = none) with
            ``nodes_time`` [s], and ``between_nodes`` (largest violation on the re-simulation's fine grid
            between the nodes, nodes included) with ``between_nodes_time`` [s]; a time is None where
            there is no violation, ``nodes`` None for a result saved before it was recorded.
        ``problem``
            ``name``, ``N``, ``grid`` (the node fractions of the horizon, N + 1 numbers; None for a result
            saved before grids were kept), ``horizon`` [s] (a number, or ``[T_min, T_max]`` when the final time is
            free), ``free_final_time``, ``state_names``, ``state_units``, ``control_names``,
            ``control_units``, ``parameter_names``, ``parameter_units``, ``parameter_bounds``
            (``[lower, upper]``, ``n_p`` numbers each), ``path_names``, ``between_nodes``.
        ``versions``
            Installed version of each of :data:`VERSIONED_PACKAGES` (None if absent) and ``python``.
    """
    problem, simulation = result.problem, result.simulation
    return _plain({
        "t": result.t,
        "x": result.x,
        "u": result.u,
        "cost": result.cost,
        "final_time": result.final_time,
        "parameters": dict(zip(problem.parameter_names, result.parameters, strict=True)),
        "success": result.success,
        "status": result.status.name,
        "message": result.message,
        "iterations": result.iterations,
        "solver": result.solver,
        "engine": result.engine,
        "solve_time": result.solve_time,
        "solver_time": result.solver_time,
        "history": [dataclasses.asdict(record) for record in result.history],
        "simulation": {
            "max_node_error": simulation.max_node_error,
            "node_error": simulation.node_error,
            "terminal_error": simulation.terminal_error,
            "bound_violation": simulation.bound_violation,
        },
        "constraints": {
            "bounds": _violations(problem.state_names, simulation.node_bound_violation,
                                  simulation.node_bound_violation_time, simulation.bound_violation,
                                  simulation.bound_violation_time),
            "path": _violations(problem.path_names, simulation.node_path_violation,
                                simulation.node_path_violation_time, simulation.path_violation,
                                simulation.path_violation_time),
        },
        "problem": {
            "name": problem.name,
            "N": problem.N,
            "grid": getattr(problem, "grid", None),
            "horizon": problem.horizon,
            "free_final_time": problem.free_final_time,
            "state_names": problem.state_names,
            "state_units": problem.state_units,
            "control_names": problem.control_names,
            "control_units": problem.control_units,
            "parameter_names": problem.parameter_names,
            "parameter_units": problem.parameter_units,
            "parameter_bounds": problem.p_bounds,
            "path_names": problem.path_names,
            "between_nodes": problem.between_nodes,
        },
        "versions": {name: _version(name) for name in VERSIONED_PACKAGES} | {"python": platform.python_version()},
    })
