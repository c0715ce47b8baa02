"""Cost per iteration against the state dimension: a chain of unit masses with cubic springs (issue 19).

Usage::

    python examples/chain_speed.py [--masses 2 5 10] [--engines numpy casadi] [--repeat 3] [--out out/chain_speed]

A chain of ``m`` unit masses on a line, each tied to the one before it (the first to a wall) by a spring of
force ``k (d + d³)`` for a stretch ``d``, ``k = m² / 10`` (a wave then crosses the chain in √10 s whatever
``m``; with ``k = 1`` the chain of 10 masses cannot be stopped in 12 s, and IPOPT fails on it too), a force
``u`` (``|u| <= 10``) on the last mass; from every spring stretched by ``0.5 / m`` and at rest, to rest at the
origin in 12 s with the least ``∫ u² dt``, on N = 60 intervals.  The dynamics are given without Jacobians
(complex step with ``engine="numpy"``), ``n_x = 2 m``.  For each ``m`` it runs seqcvx with each of
``--engines`` (``engine="casadi"`` after one solve whose generated C is compiled and cached, so that the timed
solves load it; 20 masses are beyond the compiled size, and take minutes a solve with ``engine="numpy"``:
``--masses 20 --engines casadi``) and CasADi + IPOPT on the same transcription from the same guess, taking
turns, and reports each one's iterations, wall time (fastest of ``--repeat``), time per iteration and cost
(IPOPT's on the flow seqcvx ends with: its substeps raised where the re-simulation asked for it).  Writes
``chain_speed.csv`` and ``chain_speed.md``; exits 0 when every run converged to IPOPT's cost (1e-6 relative).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cvxpy as cp
import numpy as np

import seqcvx
from seqcvx.evaluation.casadi_flow import CasadiEngine

sys.path.insert(0, str(Path(__file__).resolve().parent))
from published.common import shooting_from  # noqa: E402
from report_files import write_report  # noqa: E402
from shooting_nlp import solve_shooting  # noqa: E402

HORIZON, N, FORCE = 12.0, 60, 10.0


def chain(masses: int) -> seqcvx.Problem:
    """The chain of ``masses`` unit masses of the module docstring (states: positions, then velocities)."""

    stiffness = masses**2 / 10.0  # a wave crosses the chain in sqrt(10) s, whatever its length

    def dynamics(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        q, v = x[:, :masses], x[:, masses:]
        left = np.concatenate([np.zeros_like(q[:, :1]), q[:, :-1]], axis=1)
        stretch = q - left
        tension = stiffness * (stretch + stretch**3)
        pull = np.concatenate([tension[:, 1:], u], axis=1)  # the next spring's tension, the force on the last
        return np.concatenate([v, pull - tension], axis=1)

    x0 = np.concatenate([0.5 * np.arange(1, masses + 1) / masses, np.zeros(masses)])
    return seqcvx.Problem(
        dynamics, x0, n_u=1, horizon=HORIZON, N=N,
        objective=lambda X, U: (HORIZON / N) * cp.sum_squares(U),
        constraints=lambda X, U: [X[-1] == 0.0], u_bounds=([-FORCE], [FORCE]),
        name=f"chain of {masses} masses")


def measure(masses: int, repeat: int, engines: list[str]) -> list[dict]:
    """Time seqcvx (with each engine of ``engines``) and IPOPT on the chain of ``masses`` masses; one row each."""
    problem = chain(masses)
    warm = seqcvx.solve(problem, engine=engines[-1])  # builds the engines and compiles their C (waited for)
    if "casadi" in engines:
        for solved in (problem, warm.problem):  # (the flow it ended with may be finer: another engine)
            CasadiEngine.for_problem(solved).wait_compiled()
    # IPOPT on the flow seqcvx ends with (its substeps raised where the re-simulation asked for a finer one).
    spec = shooting_from(warm.problem, lambda X, U, T, P: (HORIZON / N) * sum(U[0, k] ** 2 for k in range(N)),
                         terminal={j: 0.0 for j in range(problem.n_x)})
    best: dict[str, tuple[float, object]] = {}
    for _ in range(repeat):
        for method in (*engines, "ipopt"):
            start = time.perf_counter()
            outcome = solve_shooting(spec) if method == "ipopt" else seqcvx.solve(problem, engine=method)
            wall = time.perf_counter() - start
            if method not in best or wall < best[method][0]:
                best[method] = (wall, outcome)
    ipopt_cost = best["ipopt"][1].cost
    rows = []
    for method, (wall, outcome) in best.items():
        iterations = outcome.iterations
        converged = outcome.success
        rows.append({"masses": masses, "n_x": problem.n_x, "method": method if method == "ipopt" else
                     f"seqcvx/{method}", "success": converged, "iterations": iterations, "wall_s": wall,
                     "per_iteration_s": wall / max(iterations, 1), "cost": outcome.cost,
                     "difference": (outcome.cost - ipopt_cost) / max(1.0, abs(ipopt_cost))})
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--masses", type=int, nargs="+", default=[2, 5, 10])
    parser.add_argument("--engines", nargs="+", choices=("numpy", "casadi"), default=["numpy", "casadi"])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("out/chain_speed"))
    args = parser.parse_args(argv)
    rows = [row for masses in args.masses for row in measure(masses, args.repeat, args.engines)]
    lines = ["| masses | n_x | method | converged | iterations | wall [s] | per iteration [s] | cost | vs IPOPT |",
             "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {row['masses']} | {row['n_x']} | {row['method']} | {row['success']} | {row['iterations']} "
                     f"| {row['wall_s']:.3f} | {row['per_iteration_s']:.4f} | {row['cost']:.8g} "
                     f"| {row['difference']:+.1e} |")
    text = "\n".join(lines)
    print(text)
    write_report(args.out, "chain_speed", text, rows)
    ok = all(row["success"] and row["difference"] <= 1e-6 for row in rows)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
