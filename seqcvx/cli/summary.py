"""The summary the commands print of a :class:`~seqcvx.Result`, one string per line: ``seqcvx solve`` and
``seqcvx show`` print :func:`result_summary`, ``--verbose`` adds :func:`result_details`; ``seqcvx car`` prints
its own summary in the car's terms, with :func:`result_details` under ``--verbose`` too.

A result read back by :func:`~seqcvx.load_result` has the same summary as the solve that saved it: only data
is read (names, units, bounds, the re-simulation), never the problem's code.
"""

from __future__ import annotations

import numpy as np

from ..iteration.solve import solve
from ..results.result import Result
from .options import default

__all__ = ["VERIFY_TOL", "line", "result_summary", "result_details"]

#: The re-simulation tolerance of :func:`~seqcvx.solve`, which the summaries' verdict uses.
VERIFY_TOL: float = default(solve, "verify_tol")


def line(label: str, text: str) -> str:
    """One line of a summary's block: the label in a column of its own, then the text.

    Parameters
    ----------
    label : str
        What the line gives (``"iterations"``).
    text : str
        The value, with its ``=`` or ``:`` (``"= 12"``).

    Returns
    -------
    str
    """
    return f"  {label:<26}{text}"


def _with_unit(value: float, unit: str) -> str:
    return f"{value:.6g} {unit}".removesuffix(" -").rstrip()


def result_summary(result: Result, *, verify_tol: float = VERIFY_TOL) -> list[str]:
    """The summary of a solve of any problem.

    Parameters
    ----------
    result : Result
        A solve's result (or one read back by :func:`~seqcvx.load_result`).
    verify_tol : float
        The largest scaled re-simulation error that counts as agreement.

    Returns
    -------
    list of str
        The problem and its sizes; status; cost (the last iterate's, said so, when the solve failed), the
        final time when it is free, the parameters with their bounds, iterations and times; the
        re-simulation check (largest scaled node error, the state it is in, verdict); the largest bound
        violation between the nodes.
    """
    problem, simulation = result.problem, result.simulation
    names, units = list(problem.state_names), list(problem.state_units)
    # A failed solve has no solution: its figures are the last iterate's, and said to be.
    of = "" if result.success else " (the last iterate's: not a solution)"
    sizes = f"N = {problem.N}, n_x = {len(names)}, n_u = {len(problem.control_names)}"
    sizes += f", n_p = {len(problem.parameter_names)}" if len(problem.parameter_names) else ""
    lines = [f"{problem.name}: {sizes}, solver {result.solver}",
             line("status", f": {result.status.name}: {result.message}"),
             line("cost", f"= {result.cost:.10g}{of}")]
    if problem.free_final_time:
        lines.append(line("final time", f"= {result.final_time:.8g} s (free){of}"))
    for index, (name, unit) in enumerate(zip(problem.parameter_names, problem.parameter_units, strict=True)):
        low, high = problem.p_bounds[0][index], problem.p_bounds[1][index]
        lines.append(line(f"parameter {name}", f"= {_with_unit(result.parameters[index], unit)} "
                                               f"(free in [{low:g}, {high:g}]){of}"))
    worst = int(np.argmax(simulation.bound_violation))
    violation = float(simulation.bound_violation[worst])
    scaled = np.abs(simulation.node_error) / np.asarray(problem.x_scale)  # (N + 1, n_x)
    agrees = simulation.max_node_error <= verify_tol
    lines += [
        line("iterations", f"= {result.iterations}"),
        line("wall time", f"= {result.solve_time:.3f} s ({result.solver_time:.3f} s inside the convex solver)"),
        "Re-simulation check (DOP853 re-simulation of the controls from x0):",
        line("largest scaled node error", f"= {simulation.max_node_error:.3g} "
                                          f"(in {names[int(np.argmax(np.max(scaled, axis=0)))]})"),
        line("verdict", f": {'agrees' if agrees else 'disagrees'} with the nodes "
                        f"(tolerance {verify_tol:g} on the scaled error)"),
        line("bounds between the nodes", "= kept" if violation <= 0 else
             f"= exceeded by at most {_with_unit(violation, units[worst])} ({names[worst]})"),
    ]
    return lines


def result_details(result: Result) -> list[str]:
    """The lines ``--verbose`` adds to a summary.

    Parameters
    ----------
    result : Result
        A solve's result.

    Returns
    -------
    list of str
        The re-simulated minus node state at the final time and the largest bound violation between
        the nodes, for every state, and the time spent outside the convex solver.
    """
    problem, simulation = result.problem, result.simulation
    states = list(zip(problem.state_names, problem.state_units, strict=True))
    return [
        "Every state at T, re-simulated minus nodes: " + ", ".join(
            f"{name} {error:+.3e} {unit}" for (name, unit), error in zip(states, simulation.terminal_error,
                                                                         strict=True)),
        "Largest bound violation between nodes: " + ", ".join(
            f"{name} {violation:.3g} {unit}" for (name, unit), violation in zip(states, simulation.bound_violation,
                                                                                strict=True)),
        f"Time outside the convex solver (linearisation, re-simulation, set-up): "
        f"{result.solve_time - result.solver_time:.3f} s",
    ]
