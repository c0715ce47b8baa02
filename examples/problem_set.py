"""seqcvx on the whole problem set against CasADi + IPOPT on the same transcription: one table.

Usage::

    python examples/problem_set.py [--part tuned development validation] [--only NAME ...] [--repeat R]
                                   [--solver NAME] [--largest N] [--out DIR]

The set has three parts (the ``part`` column):

``tuned``
    Issue 10's set, the one the iteration was developed on: COPS 3.0's robot arm, particle steering, Goddard
    rocket and catalyst mixing; the pendulum swing-up in two variants; the obstacle-free unicycle; the minimum-time
    double integrator; a feasibility-only problem; issue 9's keep-out unicycle, rocket landing, car with a free gear
    ratio and car with its current bounded between the nodes; the four original problems; the car at N = 50 ... 5000.
``development`` and ``validation``
    Issue 18's published set (``examples/published/``): problems written from published sources nobody here had
    used, split once at random (seed 18) before anything was tuned; ``validation`` is the held-out third
    (:data:`published.VALIDATION`), looked at only to accept or reject a change made on ``development``.

Every problem runs with seqcvx's **default options** from its model's default guess, and CasADi + IPOPT solves
the same transcription from the same guess.  One row per problem and N: its part, seqcvx's status and
iterations, its cost, IPOPT's cost and iterations, the relative difference ``(seqcvx - IPOPT) / max(1, |IPOPT|)``
(negative: seqcvx found the lower local optimum), the value against its published or analytic yardstick where
one exists, the largest violation of the transcription's constraints at the nodes (defects, state bounds,
equalities, inequalities, path constraints: :func:`shooting_nlp.constraint_violations`, in the problem's units)
and between the nodes (the largest state-bound or path-constraint violation of the dense re-simulation,
:func:`seqcvx.simulate`), both for seqcvx's answer and IPOPT's, seqcvx's final scaled KKT residual, and the whole
calls' wall times (median of ``--repeat``, seqcvx and IPOPT interleaved in this process) with their ratio.

Writes ``problem_set.md`` and ``problem_set.csv`` into ``--out`` (default ``out/problem_set``) and prints the
table with a summary line per part.  Exit status 0 when every seqcvx row is ``CONVERGED`` at IPOPT's cost
(:data:`SAME_OPTIMUM` relative) or lower.  The tuned part with ``--repeat 1`` takes about ten minutes on 2 cores
(IPOPT's pendulum at 1130 iterations and the cars at N = 5000 are the long rows).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Callable, Collection
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import published  # noqa: E402
import references  # noqa: E402
import shooting_nlp  # noqa: E402
from report_files import write_report  # noqa: E402

import seqcvx  # noqa: E402
from seqcvx import models  # noqa: E402

#: Relative tolerance of "at IPOPT's optimum" (issue 10's target; issue 18 asks for 1e-6, see the rel. diff column).
SAME_OPTIMUM = 1e-5
#: The parts of the set (see the module docstring).
PARTS = ("tuned", "development", "validation")


@dataclass(frozen=True)
class Case:
    """One problem of the set at one N.

    Attributes
    ----------
    name : str
        Row label.
    kind : str
        The kind of ``references.casadi_ipopt`` (and of its seqcvx model).
    N : int
        Number of ZOH intervals.
    options : dict
        Options of the kind and its model.
    yardstick : float or None
        The published or analytic value of ``value`` (None: none exists).
    source : str
        Where the yardstick comes from.
    value : callable
        ``value(x, cost) -> float``: the quantity compared with the yardstick, from the node
        states (N + 1, n_x) and the cost.
    part : str
        One of :data:`PARTS`.
    published : published.Case or None
        The published set's case (its ``kind`` is then ``"published"``).
    """

    name: str
    kind: str
    N: int
    options: dict[str, Any] = field(default_factory=dict)
    yardstick: float | None = None
    source: str = ""
    value: Callable[[np.ndarray, float], float] = lambda x, cost: cost
    part: str = "tuned"
    published: published.Case | None = None


def _altitude(x: np.ndarray, cost: float) -> float:
    return float(x[-1, 0])


_COPS = "COPS 3.0"
#: The test set, in the order of the table.
CASES = (
    Case("robot_arm", "robot_arm", 100, yardstick=models.ROBOT_ARM_TIME, source=_COPS),
    Case("particle_steering", "particle_steering", 100, yardstick=models.PARTICLE_STEERING_TIME, source=_COPS),
    Case("goddard_rocket", "goddard_rocket", 100, yardstick=models.GODDARD_ALTITUDE, source=_COPS + " (h_f)",
         value=_altitude),
    Case("catalyst_mixing", "catalyst_mixing", 100, yardstick=models.CATALYST_MIXING_VALUE, source=_COPS),
    Case("pendulum 8 s, 3 Nm", "pendulum_swing_up", 100),
    Case("pendulum 10 s, 2 Nm", "pendulum_swing_up", 100, {"duration": 10.0, "torque_limit": 2.0}),
    Case("obstacle_free_unicycle", "obstacle_free_unicycle", 50, yardstick=models.elastica_effort(),
         source="Euler's elastica"),
    Case("min_time_double_integrator", "min_time_double_integrator", 20, yardstick=models.minimum_time(),
         source="2 sqrt(d / a_max)"),
    Case("feasibility", "double_integrator_feasibility", 20, yardstick=0.0, source="any feasible point"),
    Case("unicycle_keep_out", "unicycle", 50),
    Case("rocket_landing", "rocket_landing", 50),
    Case("car_gear_ratio", "car_gear_ratio", 100),
    Case("car_between_nodes", "car_between_nodes", 100),
    Case("car_between_nodes", "car_between_nodes", 1000),
    Case("van_der_pol", "van_der_pol", 100),
    Case("brachistochrone", "brachistochrone", 40, yardstick=models.brachistochrone_time(),
         source="cycloid (continuous)"),
    *(Case("car", "car", N) for N in (50, 100, 1000, 2000, 5000)),
)


def published_cases(part: str, names: Collection[str] | None = None) -> list[Case]:
    """The published set's ``part`` (``"development"`` or ``"validation"``) as rows of the table (only ``names``
    where given: the other modules are not imported)."""
    return [Case(c.name, "published", c.N, yardstick=c.published, source=c.source, value=c.value, part=part,
                 published=c)
            for c in (published.case(name) for name in published.PARTS[part] if names is None or name in names)]


def all_cases(parts: Collection[str] = PARTS, names: Collection[str] | None = None) -> list[Case]:
    """The cases of ``parts`` (only ``names`` where given), in the order of :data:`PARTS`."""
    chosen: list[Case] = []
    for part in PARTS:
        if part in parts:
            chosen.extend([case for case in CASES if names is None or case.name in names] if part == "tuned"
                          else published_cases(part, names))
    return chosen


def _dense_violation(simulation: seqcvx.Simulation) -> float:
    """The dense re-simulation's largest state-bound or path-constraint violation (0 when none)."""
    found = [np.max(simulation.bound_violation, initial=0.0), np.max(simulation.path_violation, initial=0.0)]
    return float(max(found))


def _node_violation(spec: shooting_nlp.ShootingProblem, x: np.ndarray, u: np.ndarray, final_time: float,
                    parameters: np.ndarray) -> float:
    """The largest violation of the transcription's constraints at the nodes (its own units)."""
    found = shooting_nlp.constraint_violations(spec, x, u, final_time, parameters)
    return max(found[key] for key in ("defect", "state_bounds", "equalities", "inequalities", "path")
               if key in found)


def _problem(case: Case) -> seqcvx.Problem:
    """seqcvx's problem of ``case``."""
    if case.published is not None:
        return case.published.problem(case.N)
    return references.make_problem(case.kind, case.N, **case.options)


def _spec(case: Case) -> shooting_nlp.ShootingProblem:
    """IPOPT's NLP of ``case``."""
    if case.published is not None:
        return case.published.reference(case.N)
    return references.reference_problem(case.kind, case.N, **case.options)


def _reference(case: Case, substeps: int) -> tuple[references.ReferenceResult, shooting_nlp.ShootingProblem]:
    """CasADi + IPOPT's answer to ``case`` with ``substeps`` RK4 steps per interval, seqcvx's in the end (its
    ``simulation`` seqcvx's re-simulation of it) and the NLP it solved; its ``wall_time`` includes building that
    NLP."""
    if case.published is None and substeps == _problem(case).substeps:
        return references.casadi_ipopt(case.kind, case.N, **case.options), _spec(case)
    start = time.perf_counter()
    spec = replace(_spec(case), substeps=substeps)
    solution = shooting_nlp.solve_shooting(spec)
    wall = time.perf_counter() - start
    problem = _problem(case)
    simulation = seqcvx.simulate(problem, solution.u, x_nodes=solution.x,
                                 final_time=solution.final_time if problem.free_final_time else None,
                                 parameters=solution.parameters if problem.n_p else None)
    return references.ReferenceResult(
        name="casadi", N=case.N, t=np.linspace(0.0, solution.final_time, case.N + 1), x=solution.x, u=solution.u,
        cost=solution.cost, wall_time=wall, success=solution.success, message=solution.status,
        simulation=simulation, solve_time=solution.solve_time, iterations=solution.iterations,
        final_time=solution.final_time, parameters=solution.parameters), spec


def run(case: Case, repeat: int, solver: str, auto_scale: bool = False, engine: str = "auto") -> dict[str, Any]:
    """Solve one case with seqcvx and with CasADi + IPOPT, ``repeat`` times each, interleaved.

    Parameters
    ----------
    case : Case
    repeat : int
        Calls of each; the wall times are their medians.
    solver : str
        seqcvx's convex back-end.
    auto_scale : bool
        seqcvx's ``auto_scale`` option.
    engine : str
        seqcvx's ``engine`` option.

    Returns
    -------
    dict
        The row: ``name``, ``N``, ``status``, ``success``, ``iterations``, ``cost``,
        ``ipopt_status``, ``ipopt_success``, ``ipopt_iterations``, ``ipopt_cost``,
        ``difference`` (relative to IPOPT), ``value``, ``yardstick``, ``source``,
        ``nodes`` / ``ipopt_nodes`` and ``between`` / ``ipopt_between`` (largest violations),
        ``wall`` / ``ipopt_wall`` [s], ``ratio``, ``ok`` (converged at IPOPT's cost or lower).
    """
    seqcvx_walls, ipopt_walls = [], []
    for _ in range(repeat):
        start = time.perf_counter()
        result = seqcvx.solve(_problem(case), solver=solver, auto_scale=auto_scale, engine=engine)
        seqcvx_walls.append(time.perf_counter() - start)
        # (IPOPT on seqcvx's final transcription: a solve that raised the substeps is compared on its own flow.)
        reference, spec = _reference(case, result.problem.substeps)
        ipopt_walls.append(reference.wall_time)
    difference = (result.cost - reference.cost) / max(1.0, abs(reference.cost))
    wall, ipopt_wall = statistics.median(seqcvx_walls), statistics.median(ipopt_walls)
    return {
        "name": case.name, "part": case.part, "N": case.N, "status": result.status.name, "success": result.success,
        "iterations": result.iterations, "cost": result.cost,
        "ipopt_status": reference.message, "ipopt_success": reference.success,
        "ipopt_iterations": reference.iterations, "ipopt_cost": reference.cost, "difference": difference,
        "value": case.value(result.x, result.cost), "yardstick": case.yardstick, "source": case.source,
        "nodes": _node_violation(spec, result.x, result.u, result.final_time, result.parameters),
        "ipopt_nodes": _node_violation(spec, reference.x, reference.u, reference.final_time, reference.parameters),
        "between": _dense_violation(result.simulation), "ipopt_between": _dense_violation(reference.simulation),
        "kkt": result.kkt_residual,
        "wall": wall, "ipopt_wall": ipopt_wall, "ratio": wall / ipopt_wall,
        "ok": result.success and difference <= SAME_OPTIMUM,
    }


def _number(value: float | None, spec: str) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, spec)


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table.

    Parameters
    ----------
    rows : list of dict
        As :func:`run` returns them.

    Returns
    -------
    str
    """
    lines = ["| problem | part | N | seqcvx status | it | cost | IPOPT cost (it) | rel. diff | value vs yardstick "
             "| violation at nodes (IPOPT) | between nodes (IPOPT) | KKT | wall [s] | IPOPT [s] | ratio |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        ipopt = f"{row['ipopt_cost']:.10g} ({row['ipopt_iterations']})" + ("" if row["ipopt_success"] else " failed")
        yardstick = "-" if row["yardstick"] is None else (
            f"{row['value']:.6g} vs {row['yardstick']:.6g} ({row['source']})")
        lines.append(
            f"| {row['name']} | {row['part']} | {row['N']} | {row['status']} | {row['iterations']} "
            f"| {row['cost']:.10g} | {ipopt} "
            f"| {row['difference']:+.1e} | {yardstick} | {_number(row['nodes'], '.1e')} "
            f"({_number(row['ipopt_nodes'], '.1e')}) | {_number(row['between'], '.1e')} "
            f"({_number(row['ipopt_between'], '.1e')}) | {_number(row['kkt'], '.1e')} | {row['wall']:.3f} "
            f"| {row['ipopt_wall']:.3f} "
            f"| {row['ratio']:.2f} |")
    lines.append("")
    for part in PARTS:
        chosen = [row for row in rows if row["part"] == part]
        if chosen:
            lines.append(summary(chosen, part))
    return "\n".join(lines)


def summary(rows: list[dict[str, Any]], part: str) -> str:
    """One line on ``rows`` (one part of the set): converged at IPOPT's cost, iterations, the wall ratio."""
    iterations = [row["iterations"] for row in rows]
    return (f"{part}: {sum(row['ok'] for row in rows)} of {len(rows)} converged at IPOPT's cost or lower; "
            f"iterations: total {sum(iterations)}, median {statistics.median(iterations):g}, largest "
            f"{max(iterations)}; median wall ratio {statistics.median(row['ratio'] for row in rows):.2f}.")


def main(argv: list[str] | None = None) -> int:
    """Run the set and print (and write) the table.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 when every seqcvx row converged at IPOPT's cost or lower, else 1.
    """
    names = sorted({case.name for case in CASES} | set(published.NAMES))
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--part", nargs="+", choices=PARTS, default=list(PARTS), metavar="PART",
                        help=f"parts of the set (default: all of {', '.join(PARTS)})")
    parser.add_argument("--only", nargs="+", choices=names, default=None, metavar="NAME",
                        help=f"problems (default: every problem of the parts: {', '.join(names)})")
    parser.add_argument("--largest", type=int, default=None, metavar="N",
                        help="skip the cases with more than N intervals (default: none skipped)")
    parser.add_argument("--repeat", type=int, default=1, help="calls of each solver per case (default: 1)")
    parser.add_argument("--solver", default="auto", help="seqcvx's convex back-end (default: auto, as seqcvx.solve)")
    parser.add_argument("--auto-scale", action="store_true",
                        help="solve with seqcvx's auto_scale=True (scales from the guess and the iterate)")
    parser.add_argument("--engine", choices=("auto", "casadi", "numpy"), default="auto",
                        help="seqcvx's evaluation engine (default: auto)")
    parser.add_argument("--out", type=Path, default=Path("out/problem_set"), help="output directory")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat must be >= 1, got {args.repeat}")
    cases = [case for case in all_cases(args.part, args.only) if args.largest is None or case.N <= args.largest]
    if not cases:
        parser.error("no problem of the chosen parts is named by --only")
    rows = []
    for case in cases:
        rows.append(run(case, args.repeat, args.solver, args.auto_scale, args.engine))
        print(f"{case.name} ({case.part}) N={case.N}: {rows[-1]['status']} in {rows[-1]['iterations']} iterations, "
              f"{rows[-1]['difference']:+.1e} from IPOPT", flush=True)
    text = table(rows)
    print(text)
    write_report(args.out, "problem_set", text, rows)
    return 0 if all(row["ok"] for row in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
