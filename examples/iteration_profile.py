"""Where a solve spends its time: the convex solver, the flows, the Riccati convexification, the one-offs.

Usage::

    python examples/iteration_profile.py [--problems car van_der_pol] [--nodes 100 1000] [--repeat 7]
                                         [--out out/iteration_profile]

Each section's wall time is measured exclusively (what it calls itself is counted in its own
section) over ``--repeat`` solves of the problem from :mod:`references` (after one warm-up
solve), and reported per solve and per iteration.  The one-offs of a solve (the user's program
canonicalised, the fixed-pattern programs assembled, the guess rolled out, the derivative check,
the final re-simulation) are counted whole, flows included; the rest divided by the iterations
is the time per iteration outside the convex solver.  Writes ``iteration_profile.md``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import references  # noqa: E402

import seqcvx  # noqa: E402
from seqcvx.backends import clarabel_backend, osqp_backend, piqp_backend  # noqa: E402
from seqcvx.evaluation.casadi_flow import CasadiEngine  # noqa: E402
from seqcvx.iteration import curvature_terms, subproblem, user_program  # noqa: E402
from seqcvx.iteration import solve as scvx  # noqa: E402
from seqcvx.transcription import discretize  # noqa: E402

#: (object, attribute, section, one-off): the functions timed.  A one-off's time includes what it calls.
SECTIONS = (
    (piqp_backend.PIQPBackend, "solve", "convex solver", False),
    (clarabel_backend.ClarabelBackend, "solve", "convex solver", False),
    (osqp_backend.OSQPBackend, "solve", "convex solver", False),
    (discretize, "_linearise", "variational flows", False),
    (scvx, "exact_lagrangian_curvature", "exact second derivatives", False),
    (curvature_terms.CurvatureTerms, "_convexify", "Riccati convexification", False),
    (subproblem.Subproblem, "program", "program update", False),
    (subproblem.Subproblem, "solve", "subproblem (the rest)", False),
    (scvx._Solve, "run", "iteration (the rest)", False),
    (user_program.UserProgram, "__init__", "one-off: user's program canonicalised", True),
    (subproblem, "assemble", "one-off: programs assembled", True),
    (scvx, "initial_reference", "one-off: guess rolled out", True),
    (scvx, "check_at_points", "one-off: derivative check", True),
    (scvx, "simulate", "one-off: final re-simulation", True),
)
ONE_OFFS = {section for *_, section, one_off in SECTIONS if one_off}


class Profiler:
    """Exclusive wall time per section of the functions in :data:`SECTIONS`, patched while active."""

    def __init__(self) -> None:
        self.seconds: Counter[str] = Counter()
        self._stack: list[list[Any]] = []  # [section, time spent in nested sections, one-off]
        self._originals: list[tuple[Any, str, Callable]] = []

    def _timed(self, function: Callable, section: str, one_off: bool) -> Callable:
        def timed(*args: Any, **kwargs: Any) -> Any:
            if any(frame[2] for frame in self._stack):  # inside a one-off: counted there
                return function(*args, **kwargs)
            start = time.perf_counter()
            self._stack.append([section, 0.0, one_off])
            try:
                return function(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                _, nested, _ = self._stack.pop()
                self.seconds[section] += elapsed - nested
                if self._stack:
                    self._stack[-1][1] += elapsed
        return timed

    def __enter__(self) -> Profiler:
        for owner, name, section, one_off in SECTIONS:
            original = getattr(owner, name)
            self._originals.append((owner, name, original))
            setattr(owner, name, self._timed(original, section, one_off))
        return self

    def __exit__(self, *exc: object) -> None:
        for owner, name, original in reversed(self._originals):
            setattr(owner, name, original)
        self._originals.clear()


def profile(kind: str, N: int, repeat: int) -> tuple[list[tuple[str, float]], float, int]:
    """Sections' milliseconds per solve (largest first), the mean wall time [ms] and the iterations."""
    warm = references.make_problem(kind, N)
    result = seqcvx.solve(warm)  # warm-up: imports, caches, the engine's compiled C (waited for)
    if result.engine == "casadi":
        CasadiEngine.for_problem(result.problem).wait_compiled()
    walls, iterations = [], 0
    with Profiler() as profiler:
        for _ in range(repeat):
            problem = references.make_problem(kind, N)
            start = time.perf_counter()
            result = seqcvx.solve(problem)
            walls.append(time.perf_counter() - start)
            if not result.success:
                raise RuntimeError(f"{kind} at N = {N} did not converge: {result.message}")
            iterations = result.iterations
    wall = 1e3 * sum(walls) / repeat
    timed = {section: 1e3 * seconds / repeat for section, seconds in profiler.seconds.items()}
    timed["not in a section"] = wall - sum(timed.values())
    return sorted(timed.items(), key=lambda item: -item[1]), wall, iterations


def table(kind: str, N: int, sections: list[tuple[str, float]], wall: float, iterations: int) -> str:
    """The markdown table of one profile, with the time per iteration outside the convex solver."""
    lines = [f"{kind}, N = {N}: {iterations} iterations, {wall:.1f} ms a solve (mean)", "",
             "| section | ms per solve | ms per iteration | share |", "|---|---|---|---|"]
    for section, ms in sections:
        per_iteration = "-" if section in ONE_OFFS else f"{ms / iterations:.2f}"
        lines.append(f"| {section} | {ms:.2f} | {per_iteration} | {100.0 * ms / wall:.1f} % |")
    times = dict(sections)
    one_offs = sum(ms for section, ms in sections if section in ONE_OFFS)
    outside = (wall - times.get("convex solver", 0.0) - one_offs) / iterations
    lines += ["", f"outside the convex solver: {outside:.2f} ms per iteration (one-offs {one_offs:.1f} ms a solve)"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", nargs="+", default=["car", "van_der_pol"])
    parser.add_argument("--nodes", type=int, nargs="+", default=[100, 1000])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--out", type=Path, default=Path("out/iteration_profile"))
    args = parser.parse_args(argv)
    tables = []
    for kind in args.problems:
        for N in args.nodes:
            tables.append(table(kind, N, *profile(kind, N, args.repeat)))
            print(tables[-1], end="\n\n", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "iteration_profile.md").write_text("\n\n".join(tables) + "\n")
    print(f"Wrote {args.out / 'iteration_profile.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
