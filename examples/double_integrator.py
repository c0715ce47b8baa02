"""Double integrator: minimum control energy rest to rest, checked against the closed-form optimum.

Usage::

    python examples/double_integrator.py [--nodes N] [--distance D] [--duration T]
                                         [--solver auto|piqp|clarabel|osqp] [--out DIR]

Solves ``min dt * sum a_k^2`` for ``p' = v, v' = a`` from rest at 0 to rest at
D in T seconds on N zero-order-hold intervals, with the user's analytic
Jacobians, and compares the energy with the exact discrete optimum
``12 D^2 / T^3 * N^2 / (N^2 - 1)`` and the continuous one ``12 D^2 / T^3``.
Saves the solution's figure, with the continuous optimal acceleration drawn
over the ZOH steps, in DIR.  Exits with status 0 only if the solve succeeded,
the energy matches the discrete optimum to 1e-8 (relative) and a fresh
re-simulation ends at rest at D to 1e-8 D.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

import seqcvx  # noqa: E402
from seqcvx.models import double_integrator_control, double_integrator_energy  # noqa: E402
from seqcvx.results.plots import plot_result  # noqa: E402

ENERGY_RTOL = 1e-8  # relative, against the exact discrete optimum
ARRIVAL_RTOL = 1e-8  # of the distance: final position and final speed x duration


def _parse(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=20, metavar="N", help="ZOH intervals, >= 2 (default: 20)")
    parser.add_argument("--distance", type=float, default=1.0, metavar="D", help="distance [m] (default: 1)")
    parser.add_argument("--duration", type=float, default=1.0, metavar="T", help="duration [s] (default: 1)")
    parser.add_argument("--solver", choices=("auto", "piqp", "clarabel", "osqp"), default="auto",
                        help="convex solver for the subproblems (default: auto, PIQP for a QP)")
    parser.add_argument("--out", type=Path, default=Path("out"), metavar="DIR",
                        help="directory for the figure (default: out/)")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Solve the double integrator, compare it with the closed form, save the figure.

    Parameters
    ----------
    argv : list of str, optional
        ``--nodes N`` (>= 2), ``--distance D`` [m], ``--duration T`` [s], ``--solver``
        and ``--out DIR``; by default ``sys.argv[1:]``.

    Returns
    -------
    int
        Exit status: 0 if the solve converged, its energy [m^2/s^3] is the exact discrete
        optimum to ``ENERGY_RTOL`` and the re-simulation ends at rest at D; 1 if not;
        2 if D, T or N is invalid.
    """
    args = _parse(argv)
    N, d, T = args.nodes, args.distance, args.duration
    try:
        problem = seqcvx.double_integrator(N, distance=d, duration=T)
    except seqcvx.ProblemDefinitionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    result = seqcvx.solve(problem, solver=args.solver)
    discrete, continuous = double_integrator_energy(d, T, N), double_integrator_energy(d, T)
    energy_error = (result.cost - discrete) / discrete

    print(f"Double integrator, {d:g} m in {T:g} s on N = {N} intervals ({result.solver}):")
    print(f"  status        : {result.status.name}: {result.message}")
    print(f"  iterations    = {result.iterations}   ({result.solve_time:.3f} s)")
    print(f"  energy        = {result.cost:.12f} m^2/s^3")
    print(f"  discrete opt. = {discrete:.12f}   (relative error {energy_error:+.2e}, tolerance {ENERGY_RTOL:g})")
    print(f"  continuous    = {continuous:.12f}   (discrete excess {(result.cost - continuous) / continuous:.4e}, "
          f"theory 1/(N^2-1) = {1.0 / (N * N - 1):.4e})")

    fresh = seqcvx.simulate(problem, result.u)
    miss = fresh.x[-1] - np.array([d, 0.0])
    print("Re-simulation check (fresh re-simulation of the optimal controls):")
    print(f"  p(T) - D      = {miss[0]:+.3e} m,  v(T) = {miss[1]:+.3e} m/s")

    fig = plot_result(result, problem, title=f"Double integrator: energy {result.cost:.6f} "
                                             f"(discrete optimum {discrete:.6f}, continuous {continuous:.6f})")
    t = np.linspace(0.0, T, 201)
    control_axes = fig.get_axes()[0]
    control_axes.plot(t, double_integrator_control(t, d, T), color="k", linewidth=0.8,
                      label="a [m/s^2], continuous")
    control_axes.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", borderaxespad=0.0)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "double_integrator.png"
    fig.savefig(path, dpi=120)
    print(f"Figure: {path}")

    if not result.success:
        print(f"FAILED: the solve did not succeed ({result.status.name}).")
        return 1
    if not abs(energy_error) <= ENERGY_RTOL:
        print(f"FAILED: the energy is {energy_error:+.2e} from the discrete optimum (> {ENERGY_RTOL:g}).")
        return 1
    if not np.all(np.abs(miss * [1.0, T]) <= ARRIVAL_RTOL * d):
        print(f"FAILED: the re-simulation does not end at rest at {d:g} m.")
        return 1
    print("OK: the discrete optimum, confirmed by re-simulation.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
