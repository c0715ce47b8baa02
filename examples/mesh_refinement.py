"""Mesh refinement against uniform grids: continuous optima reached to a tolerance, and the nodes each needs.

Usage::

    python examples/mesh_refinement.py [--tolerance 1e-6] [--only NAME ...] [--out DIR]

For each problem, ``seqcvx.refine`` from a coarse uniform grid (``measure="cost"``, the tolerance on the estimated
relative error of the optimal cost) against the problem's continuous optimum, known from outside seqcvx:

- ``brachistochrone``: the cycloid's descent time (from N = 10);
- ``least_time``: the double integrator rest to rest, 2 sqrt(d / a) = 2 (from N = 15: the switch inside an
  interval); ``least_time_moving``: from a speed of 0.3, whose switch lies at no simple fraction of the horizon,
  ``2 v_m - v_0`` with ``v_m = sqrt(1 + v_0² / 2)`` (from N = 16);
- ``bryson_denham``: 4 / (9 l) = 4 (from N = 10);
- ``elastica``: Euler's elastica, a unit length from the origin clamped horizontal to (0.7, 0.3) clamped
  horizontal, least bending energy ∫ κ²/2 ds; its optimum the least of the extremals ``solve_bvp`` finds on the
  necessary conditions from 15 starting shapes (from N = 10);
- ``hyper_sensitive``: ``x' = -x³ + u`` over 50 s, its optimum from the Hamiltonian boundary-value problem by
  scipy's ``solve_bvp`` (tolerance 1e-10) integrated by ``quad`` (from N = 20);
- ``car``: the electric car with ``between_nodes=True`` (the current limit held between the nodes too), against
  its N = 20 000 energy (the issue's reference; from N = 20).

Then the uniform N that first reaches the same tolerance, measured: N doubled from the coarse grid until the
cost's actual error is within the tolerance, then bisected down to within 5 % (each a solve from the default
guess).  The table gives both N, their ratio, the refinement's total time over all meshes and the one uniform
solve's time at its N.  Exits with status 0 when every refinement converged and met the tolerance.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import cvxpy as cp  # noqa: E402
import numpy as np  # noqa: E402
from scipy.integrate import quad, solve_bvp  # noqa: E402

import seqcvx  # noqa: E402
from seqcvx.models.brachistochrone import brachistochrone_time  # noqa: E402
from seqcvx.models.double_integrator import min_time_double_integrator  # noqa: E402

HYPER_T = 50.0
START_SPEED = 0.3
ELASTICA_END = (0.7, 0.3, 0.0)


def bryson_denham(grid: np.ndarray) -> seqcvx.Problem:
    """Bryson and Denham (x <= 1/9 at the nodes, least ∫ u²/2, exact under the hold) on the node fractions."""
    lengths = np.diff(grid)
    return seqcvx.Problem(lambda x, u: np.stack([x[:, 1], u[:, 0]], axis=1), [0.0, 1.0], n_u=1, horizon=1.0,
                          grid=grid, x_bounds=([-np.inf, -np.inf], [1.0 / 9.0, np.inf]),
                          objective=lambda X, U: 0.5 * cp.sum(cp.multiply(lengths, cp.square(U[:, 0]))),
                          constraints=lambda X, U: [X[-1] == np.array([0.0, -1.0])], name="Bryson-Denham")


def hyper_sensitive(grid: np.ndarray) -> seqcvx.Problem:
    """The hyper-sensitive problem over 50 s, the x²/2 part of its cost a state, from x = 1, u = 0."""
    lengths, t = HYPER_T * np.diff(grid), HYPER_T * grid
    x = np.stack([np.ones(grid.size), 0.5 * t], axis=1)
    x[0, 0] = 1.5
    return seqcvx.Problem(lambda x, u: np.stack([-x[:, 0] ** 3 + u[:, 0], 0.5 * x[:, 0] ** 2], axis=1), [1.5, 0.0],
                          n_u=1, horizon=HYPER_T, grid=grid,
                          objective=lambda X, U: X[-1, 1] + 0.5 * cp.sum(cp.multiply(lengths, cp.square(U[:, 0]))),
                          constraints=lambda X, U: [X[-1, 0] == 1.0],
                          initial_guess={"x": x, "u": np.zeros((grid.size - 1, 1))}, name="hyper-sensitive")


def least_time_moving(grid: np.ndarray) -> seqcvx.Problem:
    """The double integrator from (0, 0.3) to rest at 1 in least time, |a| <= 1."""
    return seqcvx.Problem(lambda x, u: np.stack([x[:, 1], u[:, 0]], axis=1), [0.0, START_SPEED], n_u=1,
                          horizon=(0.5, 4.0), grid=grid, u_bounds=([-1.0], [1.0]), objective=lambda X, U, T: T,
                          constraints=lambda X, U, T: [X[-1] == np.array([1.0, 0.0])], name="least time, moving")


def elastica(grid: np.ndarray) -> seqcvx.Problem:
    """Euler's elastica: ``(x, y, θ)' = (cos θ, sin θ, κ)`` over the unit arc length, least ∫ κ²/2 (exact under the
    hold), clamped horizontal at both ends."""
    lengths = np.diff(grid)
    return seqcvx.Problem(lambda x, u: np.stack([np.cos(x[:, 2]), np.sin(x[:, 2]), u[:, 0]], axis=1),
                          [0.0, 0.0, 0.0], n_u=1, horizon=1.0, grid=grid,
                          objective=lambda X, U: 0.5 * cp.sum(cp.multiply(lengths, cp.square(U[:, 0]))),
                          constraints=lambda X, U: [X[-1] == np.array(ELASTICA_END)], name="elastica")


def elastica_optimum() -> float:
    """The least bending energy among the extremals of ``θ'' = λ_x sin θ - λ_y cos θ`` (the necessary conditions,
    ``κ = -λ_θ``) that ``solve_bvp`` reaches from ``θ = A sin(πs) + B sin(2πs)`` over a small set of A, B."""
    def rhs(s: np.ndarray, y: np.ndarray, p: np.ndarray) -> np.ndarray:
        return np.vstack([np.cos(y[2]), np.sin(y[2]), -y[3], p[0] * np.sin(y[2]) - p[1] * np.cos(y[2])])

    def ends(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
        return np.array([a[0], a[1], a[2], *(b[:3] - np.array(ELASTICA_END))])

    s, energies = np.linspace(0.0, 1.0, 201), []
    for A in (0.5, 1.0, 1.5):
        for B in (-1.0, -0.5, 0.0, 0.5, 1.0):
            start = np.vstack([0.7 * s, 0.3 * s, A * np.sin(np.pi * s) + B * np.sin(2 * np.pi * s), 0 * s])
            solution = solve_bvp(rhs, ends, s, start, p=[0.0, 0.0], tol=1e-10, max_nodes=200_000)
            if solution.status == 0:
                energies.append(quad(lambda t, sol=solution: 0.5 * sol.sol(t)[3] ** 2, 0.0, 1.0, epsabs=1e-13,
                                     epsrel=1e-13, limit=1000, points=np.linspace(0.0, 1.0, 51))[0])
    return min(energies)


def hyper_sensitive_optimum() -> float:
    """The continuous optimum from the necessary conditions x' = -x³ - λ, λ' = -x + 3x²λ (u = -λ)."""
    t = np.linspace(0.0, HYPER_T, 2001)
    start = np.vstack([np.where(t < HYPER_T / 2, 1.5 * np.exp(-t), np.exp(t - HYPER_T)), np.zeros_like(t)])
    solution = solve_bvp(lambda t, y: np.vstack([-y[0] ** 3 - y[1], -y[0] + 3 * y[0] ** 2 * y[1]]),
                         lambda a, b: np.array([a[0] - 1.5, b[0] - 1.0]), t, start, tol=1e-10, max_nodes=1_000_000)
    if solution.status != 0:
        raise RuntimeError(f"solve_bvp: {solution.message}")
    return quad(lambda s: 0.5 * np.sum(solution.sol(s) ** 2), 0.0, HYPER_T, limit=2000, epsabs=1e-13,
                epsrel=1e-13, points=np.linspace(0.0, HYPER_T, 101))[0]


def uniform(build: Callable[[np.ndarray], seqcvx.Problem]) -> Callable[[int], seqcvx.Problem]:
    """``N -> Problem`` on the uniform grid."""
    return lambda N: build(np.linspace(0.0, 1.0, N + 1))


def on_grid(problem: Callable[[int], seqcvx.Problem]) -> Callable[[np.ndarray], seqcvx.Problem]:
    """A grid-independent model's ``N -> Problem`` as ``grid -> Problem`` (its objective is a state or ``T``)."""
    return lambda grid: problem(grid.size - 1).with_grid(grid)


def cost_of(result: seqcvx.Result) -> float:
    """The compared quantity: the cost (the descent or final time for the least-time problems)."""
    return float(result.cost)


def relative(value: float, optimum: float) -> float:
    return (value - optimum) / max(abs(optimum), 1.0)


def first_uniform(problem: Callable[[int], seqcvx.Problem], start: int, optimum: float,
                  tolerance: float) -> tuple[int, float, float]:
    """The smallest uniform N (to 5 %) whose solve is within ``tolerance`` of the optimum: (N, error, time)."""
    def error(N: int) -> tuple[float, float]:
        result = seqcvx.solve(problem(N))
        if not result.success:
            return math.inf, result.solve_time
        return relative(cost_of(result), optimum), result.solve_time

    low, high = start, start
    found = error(high)
    while abs(found[0]) > tolerance:
        low, high = high, 2 * high
        found = error(high)
    best = (high, *found)
    while high - low > max(1, 0.05 * high):
        middle = (low + high) // 2
        trial = error(middle)
        if abs(trial[0]) <= tolerance:
            high, best = middle, (middle, *trial)
        else:
            low = middle
    return best


def cases() -> dict[str, tuple[Callable[[np.ndarray], seqcvx.Problem], int, Callable[[], float], str]]:
    """name -> (build on a grid, first N, the continuous optimum, where it comes from)."""
    moving_peak = math.sqrt(1.0 + 0.5 * START_SPEED**2)

    def car_reference() -> float:
        return float(seqcvx.solve(seqcvx.electric_car(20000)).cost)

    return {
        "brachistochrone": (on_grid(seqcvx.brachistochrone), 10, brachistochrone_time, "the cycloid"),
        "least_time": (on_grid(min_time_double_integrator), 15, lambda: 2.0, "2 sqrt(d / a)"),
        "least_time_moving": (least_time_moving, 16, lambda: 2.0 * moving_peak - START_SPEED,
                              "2 v_m - v_0, v_m = sqrt(1 + v_0²/2)"),
        "bryson_denham": (bryson_denham, 10, lambda: 4.0, "4 / (9 l)"),
        "elastica": (elastica, 10, elastica_optimum, "the least extremal of solve_bvp on the necessary conditions"),
        "hyper_sensitive": (hyper_sensitive, 20, hyper_sensitive_optimum, "solve_bvp on the necessary conditions"),
        "car": (on_grid(lambda N: seqcvx.electric_car(N, between_nodes=True)), 20, car_reference,
                "seqcvx at N = 20 000 (the issue's reference)"),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tolerance", type=float, default=1e-6)
    parser.add_argument("--only", nargs="*", help="problems to run (default: all)")
    parser.add_argument("--out", type=Path, default=Path("out/mesh_refinement"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows, ok = [], True
    for name, (build, start, optimum_of, source) in cases().items():
        if args.only and name not in args.only:
            continue
        optimum = optimum_of()
        began = time.perf_counter()
        refinement = seqcvx.refine(build, args.tolerance, N=start)
        elapsed = time.perf_counter() - began
        error = relative(cost_of(refinement.result), optimum)
        print(f"\n{name}: optimum {optimum:.10g} ({source}); {refinement.message}")
        for i, mesh in enumerate(refinement.meshes, 1):
            print(f"  mesh {i}: N = {mesh.N:6d}  cost {mesh.cost:.12g}  error {relative(mesh.cost, optimum):+.2e}  "
                  f"estimate {mesh.estimate:.2e}  {mesh.iterations:3d} its  {mesh.solve_time:6.2f} s  "
                  f"{'warm' if mesh.warm else 'cold'}")
        refinement.plot(args.out / f"{name}.png")
        met = refinement.converged and abs(error) <= args.tolerance
        ok &= met
        N_uniform, uniform_error, uniform_time = first_uniform(uniform(build), start, optimum, args.tolerance)
        print(f"  uniform: N = {N_uniform} first within {args.tolerance:g} (error {uniform_error:+.2e}, "
              f"{uniform_time:.2f} s)")
        rows.append((name, refinement.result.problem.N, len(refinement.meshes), error, elapsed, N_uniform,
                     uniform_time, met))
    print(f"\ntolerance {args.tolerance:g} (relative cost error, absolute below 1)\n")
    print("| problem | refined N | meshes solved | error | all meshes [s] | uniform N | uniform solve [s] | N ratio | "
          "met |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|")
    for name, N, meshes, error, elapsed, N_uniform, uniform_time, met in rows:
        print(f"| {name} | {N} | {meshes} | {error:+.1e} | {elapsed:.2f} | {N_uniform} | {uniform_time:.2f} | "
              f"{N / N_uniform:.2f} | {'yes' if met else 'NO'} |")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
