"""Electric car: the seed's voltage pulse, then the minimum-energy solution, checked by re-simulation.

Usage::

    python examples/electric_car.py [--nodes N] [--solver auto|piqp|clarabel|osqp] [--between-nodes] [--out DIR]

Prints the pulse's outcome, then the summary of the solve that ``seqcvx car``
prints (status, energy, iterations, times, the solve's re-simulation check and
the constraint margins), and saves three figures in DIR.  ``--between-nodes``
keeps the current limit between the nodes too (``seqcvx car --between-nodes``).
Exits with status 0 only if the solve succeeded and a fresh re-simulation
confirms the energy to 1e-6 kJ and the final position to 1e-6 m (and, with
``--between-nodes``, |i| within 1 mA of the limit on 50 points per interval).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

import seqcvx  # noqa: E402
from seqcvx.cli.car import car_summary  # noqa: E402
from seqcvx.models import SEED_PANELS, electric_car, seed_pulse  # noqa: E402
from seqcvx.results.plots import plot_convergence, plot_panels  # noqa: E402

DISTANCE = 100.0  # [m]
DURATION = 10.0  # [s]
ENERGY_TOL = 1e-6  # [kJ]
POSITION_TOL = 1e-6  # [m]
CURRENT_TOL = 1e-3  # [A]: how far |i| may exceed its limit between the nodes with --between-nodes (issue 9)
DENSE_SAMPLES = 50  # points per interval of the fresh re-simulation with --between-nodes
CURRENT, SPEED, X, E = range(4)  # state indices: i, omega, x, e


def _parse(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=100, metavar="N",
                        help="number of ZOH intervals (default: 100)")
    parser.add_argument("--solver", choices=("auto", "piqp", "clarabel", "osqp"), default="auto",
                        help="convex solver for the subproblems (default: auto, PIQP for a QP)")
    parser.add_argument("--between-nodes", action="store_true",
                        help="keep the current limit between the nodes too (default: at the nodes)")
    parser.add_argument("--out", type=Path, default=Path("out"), metavar="DIR",
                        help="directory for the figures (default: out/)")
    args = parser.parse_args(argv)
    if args.nodes < 1:
        parser.error("--nodes must be >= 1")
    return args


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=120)
    return path


def main(argv: list[str] | None = None) -> int:
    """Run the example; return the process exit status (0 = verified optimum)."""
    args = _parse(argv)
    N = args.nodes
    problem = electric_car(N, distance=DISTANCE, duration=DURATION, between_nodes=args.between_nodes)
    args.out.mkdir(parents=True, exist_ok=True)

    # 1. The seed's pulse.
    pulse = seqcvx.simulate(problem, seed_pulse(N, duration=DURATION))
    current = pulse.x_fine[:, CURRENT]
    print(f"Seed pulse (N = {N}):")
    print(f"  x(T)          = {pulse.x[-1, X]:12.6f} m   (target {DISTANCE:g} m)")
    print(f"  e(T)          = {pulse.x[-1, E]:12.6f} kJ")
    print(f"  peak current  = {current.max():12.6f} A   (min {current.min():.6f} A; "
          f"limit ±{problem.x_bounds[1][CURRENT]:g} A)")

    # 2. The minimum-energy solution, and the command line's summary of it (`seqcvx car` prints the same).
    result = seqcvx.solve(problem, solver=args.solver)
    print()
    print("\n".join(car_summary(result, distance=DISTANCE)))

    # 3. Independent check: a fresh re-simulation of the optimal controls.
    fresh = seqcvx.simulate(problem, result.u, samples=DENSE_SAMPLES if args.between_nodes else 10)
    e_diff = fresh.x[-1, E] - result.x[-1, E]
    limit = problem.x_bounds[1][CURRENT]
    excess = float(np.abs(fresh.x_fine[:, CURRENT]).max()) - limit
    x_diff, x_miss = fresh.x[-1, X] - result.x[-1, X], fresh.x[-1, X] - DISTANCE

    # 4. Figures.
    paths = [
        _save(plot_panels(problem, pulse, panels=SEED_PANELS,
                          title=f"Electric car: seed pulse (N = {N})"),
              args.out / "electric_car_pulse.png"),
        _save(plot_panels(problem, fresh, panels=SEED_PANELS, x_nodes=result.x,
                          title=f"Electric car: minimum energy e(T) = {result.x[-1, E]:.6f} kJ "
                                f"(N = {N}, {result.solver})"),
              args.out / "electric_car_optimum.png"),
        _save(plot_convergence(result), args.out / "electric_car_convergence.png"),
    ]
    print("\nFigures:")
    for path in paths:
        print(f"  {path}")

    if not result.success:
        print(f"FAILED: the solve did not succeed ({result.status.name}).")
        return 1
    if not abs(e_diff) <= ENERGY_TOL:
        print(f"FAILED: a fresh re-simulation's energy differs from the nodes by {e_diff:.3e} kJ "
              f"(> {ENERGY_TOL:g} kJ).")
        return 1
    if not (abs(x_diff) <= POSITION_TOL and abs(x_miss) <= POSITION_TOL):
        print(f"FAILED: a fresh re-simulation's x(T) differs from the nodes by {x_diff:.3e} m and from the "
              f"target by {x_miss:.3e} m (> {POSITION_TOL:g} m).")
        return 1
    if args.between_nodes and not excess <= CURRENT_TOL:
        print(f"FAILED: a fresh re-simulation's |i| exceeds {limit:g} A by {excess:.3e} A between the nodes "
              f"(> {CURRENT_TOL:g} A).")
        return 1
    between = (f"; |i| at most {limit + excess:.6f} A between the nodes ({DENSE_SAMPLES} points per interval)"
               if args.between_nodes else "")
    print(f"OK: optimum confirmed by a fresh re-simulation (e(T) {e_diff:+.3e} kJ and x(T) {x_diff:+.3e} m "
          f"from the nodes, x(T) {x_miss:+.3e} m from the target{between}).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
