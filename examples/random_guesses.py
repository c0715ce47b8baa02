"""Solve the electric car from many random starting guesses and report how often, and how fast,
each back-end reaches the same optimum.

The guesses are seeded: half are independent uniform draws of the control p in [-1, 1] per
interval, half are smoothed random walks clipped to [-1, 1].  Every result is compared with
the optimum from the default guess (energy within ``--rtol`` relative); a run that does not
reach it must end with a status other than CONVERGED.

Run ``python examples/random_guesses.py`` (N = 100, 50 guesses, Clarabel and OSQP).
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

import seqcvx


@dataclass(frozen=True)
class Outcome:
    """One solve from one guess.

    Attributes
    ----------
    kind : str
        ``"uniform"`` or ``"walk"``.
    seed : int
        Seed of the guess.
    status : str
        Name of the result's status.
    iterations : int
        Iterations used.
    energy : float
        Final energy e(T) [kJ].
    same_optimum : bool
        Whether the result converged to the reference optimum within the tolerance.
    """

    kind: str
    seed: int
    status: str
    iterations: int
    energy: float
    same_optimum: bool


def random_guesses(N: int, count: int, seed: int = 0) -> list[tuple[str, int, np.ndarray]]:
    """Seeded control guesses for the car, half uniform and half smoothed random walks.

    Parameters
    ----------
    N : int
        Number of intervals.
    count : int
        Number of guesses.
    seed : int
        Seed of the first guess; guess ``j`` uses ``seed + j``.

    Returns
    -------
    list of (str, int, ndarray of shape (N, 1))
        The kind (``"uniform"`` or ``"walk"``), the seed and the controls p in [-1, 1].
    """
    guesses = []
    for j in range(count):
        rng = np.random.default_rng(seed + j)
        if j % 2 == 0:
            guesses.append(("uniform", seed + j, rng.uniform(-1.0, 1.0, (N, 1))))
        else:
            walk = np.cumsum(rng.normal(0.0, 0.2, N))
            smooth = np.convolve(walk, np.ones(5) / 5.0, mode="same")
            guesses.append(("walk", seed + j, np.clip(smooth, -1.0, 1.0)[:, None]))
    return guesses


def study(N: int, count: int, solver: str, *, rtol: float = 1e-5, seed: int = 0) -> tuple[float, list[Outcome]]:
    """Solve the car from ``count`` random guesses with one back-end.

    Parameters
    ----------
    N : int
        Number of intervals.
    count : int
        Number of guesses.
    solver : str
        Convex solver name.
    rtol : float
        Relative energy tolerance for "the same optimum".
    seed : int
        Seed of the first guess.

    Returns
    -------
    reference : float
        Energy of the optimum from the default guess [kJ].
    outcomes : list of Outcome
    """
    problem = seqcvx.electric_car(N)
    reference = seqcvx.solve(problem, solver=solver)
    if not reference.success:
        raise RuntimeError(f"the reference solve failed: {reference.message}")
    outcomes = []
    for kind, guess_seed, u in random_guesses(N, count, seed):
        result = seqcvx.solve(problem, solver=solver, initial_guess=u)
        same = result.success and abs(result.cost - reference.cost) <= rtol * abs(reference.cost)
        outcomes.append(Outcome(kind, guess_seed, result.status.name, result.iterations, float(result.cost), same))
    return float(reference.cost), outcomes


def summary(solver: str, reference: float, outcomes: Sequence[Outcome], elapsed: float) -> str:
    """A few lines describing one back-end's outcomes.

    Parameters
    ----------
    solver : str
    reference : float
        Energy of the reference optimum [kJ].
    outcomes : sequence of Outcome
    elapsed : float
        Wall time of the study [s].

    Returns
    -------
    str
    """
    iterations = np.array([o.iterations for o in outcomes if o.same_optimum])
    statuses = collections.Counter(o.status for o in outcomes)
    lines = [
        f"{solver}: {sum(o.same_optimum for o in outcomes)} of {len(outcomes)} guesses reached the optimum "
        f"{reference:.9f} kJ ({elapsed:.1f} s)",
        f"  statuses: {dict(sorted(statuses.items()))}",
    ]
    if iterations.size:
        lines.append(f"  iterations of those: min {iterations.min()}, median {np.median(iterations):g}, "
                     f"90th percentile {np.percentile(iterations, 90):g}, max {iterations.max()}")
        counts = np.bincount(np.minimum(iterations // 10, 10), minlength=11)
        bins = [f"{10 * k}-{10 * k + 9}: {c}" for k, c in enumerate(counts[:10]) if c] + \
            ([f">=100: {counts[10]}"] if counts[10] else [])
        lines.append("  histogram: " + ", ".join(bins))
    for o in outcomes:
        if not o.same_optimum:
            lines.append(f"  not the optimum: {o.kind} guess (seed {o.seed}): {o.status} after {o.iterations} "
                         f"iterations, e(T) = {o.energy:.9f} kJ")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the study; exit 0 if at least ``--required`` guesses per back-end reach the optimum
    and no other run claims success.

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=100, help="number of intervals N (default 100)")
    parser.add_argument("--count", type=int, default=50, help="number of random guesses (default 50)")
    parser.add_argument("--required", type=int, default=48, help="guesses that must reach the optimum")
    parser.add_argument("--solvers", nargs="+", default=["clarabel", "osqp"], help="back-ends to run")
    parser.add_argument("--rtol", type=float, default=1e-5, help="relative energy tolerance (default 1e-5)")
    args = parser.parse_args(argv)
    ok = True
    for solver in args.solvers:
        start = time.perf_counter()
        reference, outcomes = study(args.nodes, args.count, solver, rtol=args.rtol)
        print(summary(solver, reference, outcomes, time.perf_counter() - start))
        reached = sum(o.same_optimum for o in outcomes)
        false_success = [o for o in outcomes if o.status == "CONVERGED" and not o.same_optimum]
        ok = ok and reached >= args.required and not false_success
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
