"""Brachistochrone: the fastest slide under gravity, a free-final-time problem checked against the cycloid.

Usage::

    python examples/brachistochrone.py [--nodes N] [--x-final X] [--y-final Y]
                                       [--solver auto|piqp|clarabel|osqp] [--out DIR]

Solves the minimum-time descent from rest at (0, 0) to (X, Y), y downward,
on N zero-order-hold intervals with a free final time ``t_f`` (``horizon`` a pair;
the objective is ``t_f`` in seconds), with complex-step Jacobians, and compares
``t_f`` with the cycloid's time ``T*``.  Saves the
solution's figure and the path (nodes, cycloid and straight chord) in DIR.
Exits with status 0 only if the solve succeeded, a fresh re-simulation
reaches (X, Y) to 1e-6 m, and ``0 <= t_f / T* - 1 <= 0.5 / N^2`` (the ZOH
optimum approaches ``T*`` from above as ``C / N^2``: C measured 0.128 for the
default end point, 0.015 to 0.30 for end points with X / Y from 0.2 to 17).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

import seqcvx  # noqa: E402
from seqcvx.models import brachistochrone_time, brachistochrone_trajectory, straight_line_time  # noqa: E402
from seqcvx.results.plots import plot_result  # noqa: E402

GRAVITY = 9.81  # [m/s^2]
ORDER_CONSTANT = 0.5  # allowed t_f / T* - 1 is ORDER_CONSTANT / N^2
BELOW_TOL = 1e-9  # relative: how far below T* the discrete optimum may land (solver tolerance)
ARRIVAL_TOL = 1e-6  # [m]


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=40, metavar="N", help="ZOH intervals (default: 40)")
    parser.add_argument("--x-final", type=float, default=2.0, metavar="X", help="end point x [m] (default: 2)")
    parser.add_argument("--y-final", type=float, default=1.0, metavar="Y",
                        help="end point depth y, downward [m] (default: 1)")
    parser.add_argument("--solver", choices=("auto", "piqp", "clarabel", "osqp"), default="auto",
                        help="convex solver for the subproblems (default: auto, PIQP for a QP)")
    parser.add_argument("--out", type=Path, default=Path("out"), metavar="DIR",
                        help="directory for the figures (default: out/)")
    return parser.parse_args(argv)


def _path_figure(x_nodes: np.ndarray, cycloid: np.ndarray, end: tuple[float, float], title: str) -> Figure:
    """The solution's nodes over the cycloid and the chord, y pointing down; shapes (M, 2)."""
    fig = Figure(figsize=(7.0, 4.5))
    ax = fig.add_subplot()
    ax.plot(cycloid[:, 0], cycloid[:, 1], color="k", linewidth=0.8, label="cycloid (exact)")
    ax.plot([0.0, end[0]], [0.0, end[1]], color="0.5", linestyle="--", linewidth=1.0, label="straight chord")
    ax.plot(x_nodes[:, 0], x_nodes[:, 1], "o", markersize=3, label="seqcvx nodes")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m] (downward)")
    ax.invert_yaxis()
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.4)
    ax.legend(fontsize="small")
    ax.set_title(title)
    fig.tight_layout()
    return fig


def main(argv: list[str] | None = None) -> int:
    """Solve the brachistochrone, compare its final time with the cycloid's, save two figures.

    Parameters
    ----------
    argv : list of str, optional
        ``--nodes N``, ``--x-final X`` [m], ``--y-final Y`` [m, downward], ``--solver`` and
        ``--out DIR``; by default ``sys.argv[1:]``.

    Returns
    -------
    int
        Exit status: 0 if the solve converged, the re-simulation reaches (X, Y) to
        ``ARRIVAL_TOL`` and ``t_f / T* - 1`` lies in ``[-BELOW_TOL, ORDER_CONSTANT / N^2]``;
        1 if not; 2 if X, Y or N is invalid.
    """
    args = _arguments(argv)
    N, end = args.nodes, (args.x_final, args.y_final)
    try:
        problem = seqcvx.brachistochrone(N, x_final=end[0], y_final=end[1], gravity=GRAVITY)
    except seqcvx.ProblemDefinitionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    result = seqcvx.solve(problem, solver=args.solver)
    t_f, exact = result.final_time, brachistochrone_time(*end, GRAVITY)
    excess = t_f / exact - 1.0
    t_line = straight_line_time(*end, GRAVITY)
    on_cycloid, _ = brachistochrone_trajectory(result.t, *end, GRAVITY)
    path_error = float(np.max(np.hypot(*(result.x[:, :2] - on_cycloid[:, :2]).T)))

    print(f"Brachistochrone to ({end[0]:g}, {end[1]:g}) m on N = {N} intervals ({result.solver}):")
    print(f"  status        : {result.status.name}: {result.message}")
    print(f"  iterations    = {result.iterations}   ({result.solve_time:.3f} s)")
    print(f"  final time    = {t_f:.12f} s")
    print(f"  cycloid T*    = {exact:.12f} s   (t_f / T* - 1 = {excess:.4e}, times N^2: {excess * N * N:.4f}; "
          f"allowed {ORDER_CONSTANT:g})")
    print(f"  straight line = {t_line:.12f} s   (the optimum is {100.0 * (1.0 - t_f / t_line):.2f} % faster)")
    print(f"  node distance to the cycloid at the same times: {path_error:.3e} m")

    fresh = seqcvx.simulate(problem, result.u, final_time=t_f)
    miss = float(np.max(np.abs(fresh.x[-1, :2] - end)))
    print("Re-simulation check (fresh re-simulation of the optimal controls):")
    print(f"  end point miss = {miss:.3e} m   (tolerance {ARRIVAL_TOL:g} m)")

    args.out.mkdir(parents=True, exist_ok=True)
    fig = plot_result(result, problem, title=f"Brachistochrone: t_f = {t_f:.6f} s (cycloid {exact:.6f} s, N = {N})")
    paths = [args.out / "brachistochrone.png", args.out / "brachistochrone_path.png"]
    fig.savefig(paths[0], dpi=120)
    cycloid, _ = brachistochrone_trajectory(np.linspace(0.0, exact, 201), *end, GRAVITY)
    _path_figure(result.x, cycloid, end, f"Path: seqcvx (N = {N}) and the cycloid").savefig(paths[1], dpi=120)
    print("Figures:\n" + "\n".join(f"  {path}" for path in paths))

    if not result.success:
        print(f"FAILED: the solve did not succeed ({result.status.name}).")
        return 1
    if not miss <= ARRIVAL_TOL:
        print(f"FAILED: the re-simulation misses the end point by {miss:.3e} m.")
        return 1
    if not -BELOW_TOL <= excess <= ORDER_CONSTANT / N**2:
        print(f"FAILED: t_f / T* - 1 = {excess:.3e} is outside [-{BELOW_TOL:g}, {ORDER_CONSTANT:g} / N^2].")
        return 1
    print("OK: the cycloid's time to O(1/N^2), confirmed by re-simulation.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
