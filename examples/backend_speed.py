"""How fast each native convex back-end solves the electric car's subproblems, and the whole solve.

Usage::

    python examples/backend_speed.py [--nodes 100 1000] [--solvers piqp clarabel osqp] [--repeat 5]
                                     [--out out/backend_speed]

For every N:

1. *Recorded subproblems.*  One ``seqcvx.solve`` of the car with Clarabel records every
   program the iteration hands its back-end, in order, with the accuracy it asked for.
2. *Per subproblem.*  Each back-end replays that sequence as the iteration would: one
   back-end object per fixed pattern, its workspace kept, so a subproblem's time is the
   back-end's data update plus solve (``BackendSolution.solver_time``).  The back-ends take
   turns (one whole replay each, ``--repeat`` rounds) and the median over the rounds is kept
   for every subproblem; each solution's objective is checked against Clarabel's
   (relative 1e-6 for the subproblems asked to 1e-8; the iteration asks OSQP for less
   far from feasibility), and the solvers' own iterations (interior-point or ADMM) are
   counted, to show where the time goes.
3. *Whole solve.*  ``seqcvx.solve(electric_car(N), solver=...)`` for each back-end, again in
   turns, median of ``--repeat``; its iterations, cost and time inside the convex solver.

The machine's load average is printed and written with the tables (``backend_speed.md``,
``backend_speed.csv``): the timings are wall-clock and only the ratios measured side by side
are meaningful.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import os
import statistics
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import seqcvx
from seqcvx.backends import BackendSolution, ConicProgram, make_backend
from seqcvx.iteration import subproblem

#: The native back-ends compared, PIQP first (the ratios are to it).
SOLVERS = ("piqp", "clarabel", "osqp")
#: Relative agreement of a back-end's subproblem objective with Clarabel's ...
OBJECTIVE_RTOL = 1e-6
#: ... on the subproblems the iteration asks to this accuracy (its tightest).
FULL_ACCURACY = 1e-8
COLUMNS = ("N", "solver", "subproblems", "per_subproblem_ms", "per_subproblem_vs_piqp", "solver_iterations",
           "per_solver_iteration_ms", "objective_mismatches",
           "solve_s", "solve_vs_piqp", "iterations", "convex_s", "cost")


@dataclass(frozen=True)
class Recorded:
    """One program the iteration gave a back-end.

    Attributes
    ----------
    pattern : int
        Which back-end object solved it (one per fixed pattern).
    program : ConicProgram
        A copy of the program.
    accuracy : float
        The accuracy the iteration asked for.
    """

    pattern: int
    program: ConicProgram
    accuracy: float


@dataclass
class _Recorder:
    """Wraps a back-end and copies every program it is given into ``log``."""

    inner: object
    pattern: int
    log: list[Recorded] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.inner.name

    def solve(self, program: ConicProgram, *, accuracy: float, time_limit: float = float("inf")) -> BackendSolution:
        copy = ConicProgram(P=program.P.copy(), q=program.q.copy(), A=program.A.copy(), b=program.b.copy(),
                            cones=list(program.cones))
        self.log.append(Recorded(self.pattern, copy, accuracy))
        return self.inner.solve(program, accuracy=accuracy, time_limit=time_limit)


@contextlib.contextmanager
def recording(log: list[Recorded]) -> Iterator[None]:
    """Within the block, every back-end the subproblem makes records its programs into ``log``."""
    original = subproblem.make_backend
    made = []

    def make(name: str) -> _Recorder:
        made.append(_Recorder(original(name), len(made), log))
        return made[-1]

    subproblem.make_backend = make
    try:
        yield
    finally:
        subproblem.make_backend = original


def record(problem: seqcvx.Problem) -> list[Recorded]:
    """The subproblems of one Clarabel solve of ``problem``, in order."""
    log: list[Recorded] = []
    with recording(log):
        result = seqcvx.solve(problem, solver="clarabel")
    if not result.success:
        raise RuntimeError(f"the recording solve of {problem.name} at N = {problem.N} failed: {result.message}")
    return log


def objective(program: ConicProgram, z: np.ndarray) -> float:
    """``½ zᵀ P z + qᵀ z`` with ``P`` given by its upper triangle."""
    Pz = program.P @ z + program.P.T @ z - program.P.diagonal() * z
    return float(0.5 * z @ Pz + program.q @ z)


def replay(log: list[Recorded], solver: str) -> tuple[list[float], list[float], list[int]]:
    """Solve the recorded sequence with ``solver`` as the iteration would: times [s], objectives, solver iterations."""
    backends: dict[int, object] = {}
    times, values, iterations = [], [], []
    for item in log:
        backend = backends.setdefault(item.pattern, make_backend(solver))
        outcome = backend.solve(item.program, accuracy=item.accuracy)
        times.append(outcome.solver_time)
        values.append(objective(item.program, outcome.z) if outcome.z is not None else float("nan"))
        iterations.append(outcome.iterations)
    return times, values, iterations


def whole_solve(N: int, solver: str) -> tuple[float, seqcvx.Result]:
    """Wall time [s] of one ``seqcvx.solve`` of the car, and its result."""
    start = time.perf_counter()
    result = seqcvx.solve(seqcvx.electric_car(N), solver=solver)
    return time.perf_counter() - start, result


def measure(N: int, solvers: list[str], repeat: int) -> list[dict]:
    """The rows of one N (see the module docstring)."""
    log = record(seqcvx.electric_car(N))
    reference = replay(log, "clarabel")[1]  # the objectives to agree with
    times: dict[str, list[list[float]]] = {s: [] for s in solvers}
    mismatches: dict[str, int] = {}
    iterations: dict[str, list[int]] = {}
    for _ in range(repeat):
        for solver in solvers:
            spent, values, iterations[solver] = replay(log, solver)
            times[solver].append(spent)
            mismatches[solver] = sum(not abs(v - r) <= OBJECTIVE_RTOL * max(1.0, abs(r))
                                     for v, r, item in zip(values, reference, log, strict=True)
                                     if item.accuracy <= FULL_ACCURACY)
    solves: dict[str, list[tuple[float, seqcvx.Result]]] = {s: [] for s in solvers}
    for _ in range(repeat):
        for solver in solvers:
            solves[solver].append(whole_solve(N, solver))
    rows = []
    for solver in solvers:
        per = [statistics.median(column) for column in zip(*times[solver], strict=True)]
        wall = statistics.median(w for w, _ in solves[solver])
        result = solves[solver][-1][1]
        rows.append({"N": N, "solver": solver, "subproblems": len(log),
                     "per_subproblem_ms": 1e3 * statistics.mean(per),
                     "solver_iterations": statistics.mean(iterations[solver]),
                     "per_solver_iteration_ms": 1e3 * sum(per) / max(sum(iterations[solver]), 1),
                     "objective_mismatches": mismatches[solver],
                     "solve_s": wall, "iterations": result.iterations,
                     "convex_s": statistics.median(r.solver_time for _, r in solves[solver]),
                     "cost": result.cost if result.success else float("nan")})
    base = next((r for r in rows if r["solver"] == "piqp"), rows[0])
    for row in rows:
        row["per_subproblem_vs_piqp"] = row["per_subproblem_ms"] / base["per_subproblem_ms"]
        row["solve_vs_piqp"] = row["solve_s"] / base["solve_s"]
    return rows


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} / {five:.2f} / {fifteen:.2f} on {os.cpu_count()} cores"


def _markdown(rows: list[dict], before: str, after: str, repeat: int) -> str:
    lines = [f"Electric car, median of {repeat} interleaved repeats; {before} before, {after} after.", "",
             "| N | solver | subproblems | ms per subproblem | vs PIQP | solver iterations per subproblem "
             "| ms per solver iteration | objective mismatches | whole solve [s] | vs PIQP | iterations "
             "| convex [s] | e(T) [kJ] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['N']} | {r['solver']} | {r['subproblems']} | {r['per_subproblem_ms']:.2f} | "
                     f"{r['per_subproblem_vs_piqp']:.2f} | {r['solver_iterations']:.0f} | "
                     f"{r['per_solver_iteration_ms']:.3f} | {r['objective_mismatches']} | {r['solve_s']:.3f} | "
                     f"{r['solve_vs_piqp']:.2f} | {r['iterations']} | {r['convex_s']:.3f} | {r['cost']:.9f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; the exit status is 0 when every back-end agrees with Clarabel everywhere."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, nargs="+", default=[100, 1000], metavar="N")
    parser.add_argument("--solvers", nargs="+", choices=SOLVERS, default=list(SOLVERS))
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("out/backend_speed"))
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    before = _load()
    print(before, flush=True)
    rows = []
    for N in args.nodes:
        for row in measure(N, args.solvers, args.repeat):
            rows.append(row)
            print(f"N={N:5d} {row['solver']:9s} {row['per_subproblem_ms']:8.2f} ms/subproblem "
                  f"({row['per_subproblem_vs_piqp']:.2f}x PIQP; {row['solver_iterations']:.0f} solver iterations "
                  f"of {row['per_solver_iteration_ms']:.3f} ms; {row['objective_mismatches']} of "
                  f"{row['subproblems']} objectives off)  solve {row['solve_s']:.3f} s "
                  f"({row['solve_vs_piqp']:.2f}x PIQP, {row['iterations']} iterations, "
                  f"{row['convex_s']:.3f} s convex)  e(T) = {row['cost']:.9f}", flush=True)
    after = _load()
    print(after)
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "backend_speed.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    (args.out / "backend_speed.md").write_text(_markdown(rows, before, after, args.repeat))
    agree = all(r["objective_mismatches"] == 0 for r in rows)
    same = True
    for N in args.nodes:
        costs = [r["cost"] for r in rows if r["N"] == N]
        same = same and bool(np.allclose(costs, costs[0], rtol=1e-6))  # a failed solve (nan) disagrees
    return 0 if agree and same else 1


if __name__ == "__main__":
    raise SystemExit(main())
