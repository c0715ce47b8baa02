"""Unicycle around two keep-out zones: nonconvex path constraints, least turning effort, checked by re-simulation.

Usage::

    python examples/unicycle_keep_out.py [--nodes N] [--between-nodes] [--substeps K]
                                         [--solver auto|piqp|clarabel|osqp] [--out DIR]

Solves :func:`seqcvx.models.unicycle_keep_out` (1 m/s from (0, 0) heading east to (10, 0) heading
east in 12 s, turn rate within 1 rad/s, outside the discs of ``KEEP_OUT_ZONES``), prints a table of
the zones (which side the path passes, the least clearance at the nodes and, from a fresh dense
re-simulation, between them; whether it touches each), the obstacle-free least effort (Euler's
elastica, which the zones can only raise), compares the effort with CasADi + IPOPT on the same transcription
when casadi is installed (from the straight line, and from seqcvx's answer: a nonconvex problem has
local optima, and IPOPT staying at seqcvx's answer confirms it is one), and saves the path with
the zones in DIR.  ``--between-nodes`` keeps the zones out between the nodes too.

Exits with status 0 only if the solve succeeded, a fresh re-simulation ends within 1e-5 m of
(10, 0), the zones hold at the nodes to ``feasibility_tol`` (and, with ``--between-nodes``, on
the dense re-simulation to ``verify_tol``, both in units of ``path_scale``), and, with casadi
and without ``--between-nodes``, IPOPT started at seqcvx's answer stays at its effort (1e-6).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import references  # noqa: E402

import seqcvx  # noqa: E402
from seqcvx.models import KEEP_OUT_ZONES, elastica_effort, unicycle_keep_out  # noqa: E402
from seqcvx.results.plots import plot_path  # noqa: E402

GOAL = (10.0, 0.0)  # [m]
ARRIVAL_TOL = 1e-5  # [m]
FEASIBILITY_TOL = 1e-8  # seqcvx.solve's feasibility_tol (scaled by path_scale): the zones at the nodes
VERIFY_TOL = 1e-6  # seqcvx.solve's verify_tol (scaled by path_scale): the zones between the nodes
KKT_TOL = 1e-6  # relative: IPOPT from seqcvx's answer must stay at its effort
DENSE_SAMPLES = 50  # points per interval of the fresh re-simulation
TOUCH = 1e-3  # [m]: a zone the path comes this close to is "touched" (its constraint active)


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=50, metavar="N", help="ZOH intervals (default: 50)")
    parser.add_argument("--between-nodes", action="store_true", help="keep out of the zones between the nodes too")
    parser.add_argument("--substeps", type=int, default=None, metavar="K",
                        help="RK4 steps per interval, even (default: the Problem's, 2 * ceil(400 / N))")
    parser.add_argument("--solver", choices=("auto", "piqp", "clarabel", "osqp"), default="auto",
                        help="convex solver for the subproblems (default: auto, PIQP for a QP)")
    parser.add_argument("--out", type=Path, default=Path("out"), metavar="DIR",
                        help="directory for the figure (default: out/)")
    return parser.parse_args(argv)


def _clearance(x: np.ndarray, zone: tuple[float, float, float]) -> tuple[float, int]:
    """Least distance of the points ``x`` (M, >= 2) outside ``zone`` [m] (negative: inside), and where."""
    cx, cy, r = zone
    distance = np.hypot(x[:, 0] - cx, x[:, 1] - cy) - r
    k = int(np.argmin(distance))
    return float(distance[k]), k


def _side(x_fine: np.ndarray, zone: tuple[float, float, float]) -> str:
    """Whether the path passes below or above the zone's centre (its y where it crosses x = c_x)."""
    cx, cy, _ = zone
    crossing = int(np.argmin(np.abs(x_fine[:, 0] - cx)))
    return "below" if x_fine[crossing, 1] < cy else "above"


def _ipopt_from(result: seqcvx.Result, substeps: int):
    """IPOPT on the same transcription started at seqcvx's controls."""
    from shooting_nlp import solve_shooting

    spec = references.reference_problem("unicycle", result.problem.N, substeps=substeps)
    return solve_shooting(replace(spec, u_guess=result.u))


def main(argv: list[str] | None = None) -> int:
    """Solve the unicycle around the keep-out zones, print the table, save the path figure.

    Parameters
    ----------
    argv : list of str, optional
        ``--nodes N``, ``--between-nodes``, ``--substeps K``, ``--solver`` and ``--out DIR``;
        by default ``sys.argv[1:]``.

    Returns
    -------
    int
        Exit status: 0 for a verified answer (see the module docstring), 1 if not, 2 for bad options.
    """
    args = _arguments(argv)
    try:
        problem = unicycle_keep_out(args.nodes, between_nodes=args.between_nodes, substeps=args.substeps)
    except seqcvx.ProblemDefinitionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    N = problem.N
    result = seqcvx.solve(problem, solver=args.solver)
    fresh = seqcvx.simulate(problem, result.u, x_nodes=result.x, samples=DENSE_SAMPLES)
    miss = float(np.hypot(*(fresh.x[-1, :2] - GOAL)))
    where = "at the nodes and between them" if problem.between_nodes else "at the nodes"

    print(f"Unicycle around {len(KEEP_OUT_ZONES)} keep-out zones ({where}), N = {N}, {problem.substeps} RK4 steps "
          f"per interval, solver {result.solver}:")
    print(f"  status      : {result.status.name}: {result.message}")
    print(f"  iterations  = {result.iterations}   ({result.solve_time:.3f} s)")
    print(f"  effort      = {result.cost:.10f} rad^2/s   (integral of omega^2)")
    print(f"  end miss    = {miss:.3e} m   (fresh re-simulation; tolerance {ARRIVAL_TOL:g} m)")
    print(f"  obstacle-free least effort = {elastica_effort():.10f}   (Euler's elastica, continuous time: a bound the "
          "zones and the grid can only raise)")
    print(f"  {'zone':<8}{'centre [m]':>14}{'radius':>8}{'passes':>8}{'clearance at nodes [m]':>25}"
          f"{'between nodes [m]':>19}{'at t [s]':>10}{'touched':>9}")
    for j, zone in enumerate(KEEP_OUT_ZONES):
        at_nodes, _ = _clearance(result.x, zone)
        between, k = _clearance(fresh.x_fine, zone)
        print(f"  {problem.path_names[j]:<8}{f'({zone[0]:g}, {zone[1]:g})':>14}{zone[2]:>8g}"
              f"{_side(fresh.x_fine, zone):>8}{at_nodes:>+25.3e}{between:>+19.3e}{fresh.t_fine[k]:>10.3f}"
              f"{'yes' if min(at_nodes, between) < TOUCH else 'no':>9}")
    held_nodes = bool(np.all(fresh.node_path_violation <= FEASIBILITY_TOL * problem.path_scale))
    held_between = bool(np.all(fresh.path_violation <= VERIFY_TOL * problem.path_scale))

    confirmed = None
    if not references.have_casadi():
        print("  IPOPT: casadi is not installed (pip install 'seqcvx[compare]'); no comparison")
    elif problem.between_nodes:
        print("  IPOPT: its transcription holds the zones at the nodes only; no comparison with --between-nodes")
    else:
        reference = references.casadi_ipopt("unicycle", N, substeps=problem.substeps)
        from_answer = _ipopt_from(result, problem.substeps)
        confirmed = from_answer.success and abs(from_answer.cost / result.cost - 1.0) <= KKT_TOL
        if not reference.success:
            verdict = "no answer"
        elif abs(reference.cost / result.cost - 1.0) <= KKT_TOL:
            verdict = "the same optimum as seqcvx's"
        else:
            verdict = f"another local optimum, {'lower' if reference.cost < result.cost else 'higher'} than seqcvx's"
        print(f"  IPOPT from the straight line : effort {reference.cost:.10f} ({reference.message}; {verdict})")
        print(f"  IPOPT from seqcvx's answer   : effort {from_answer.cost:.10f} ({from_answer.status}; "
              f"{'stays there: a KKT point' if confirmed else 'moves away'})")

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "unicycle_keep_out.png"
    title = f"Unicycle around keep-out zones ({where}): effort {result.cost:.6f} (N = {N})"
    plot_path(problem, fresh, "x", "y", x_nodes=result.x, keep_out=KEEP_OUT_ZONES, goal=GOAL,
              title=title).savefig(path, dpi=120)
    print(f"Figure:\n  {path}")

    if not result.success:
        print(f"FAILED: the solve did not succeed ({result.status.name}).")
        return 1
    if not miss <= ARRIVAL_TOL:
        print(f"FAILED: the fresh re-simulation ends {miss:.3e} m from the goal.")
        return 1
    if not held_nodes:
        print("FAILED: a zone is entered at the nodes beyond feasibility_tol.")
        return 1
    if problem.between_nodes and not held_between:
        print("FAILED: a zone is entered between the nodes beyond verify_tol.")
        return 1
    if confirmed is False:
        print("FAILED: IPOPT started at seqcvx's answer moves away from it.")
        return 1
    print("OK: around both zones, confirmed by a fresh re-simulation"
          + (" and by IPOPT." if confirmed else "."))
    return 0


if __name__ == "__main__":
    sys.exit(main())
