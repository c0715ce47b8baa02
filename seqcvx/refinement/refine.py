""":func:`refine`: solve on a coarse grid, estimate every interval's error, refine, and solve again until the
estimate is below a tolerance.

Each mesh is solved by :func:`~seqcvx.solve` (verified by its re-simulation as always), from the previous mesh's
solution carried onto the new grid in normalised time (:func:`~seqcvx.sweeps.sweep.warm_start_guess`; from the cold
guess again if that solve fails); where that solve raised a default ``substeps`` (the re-simulation found the flow
too coarse: the long intervals a refinement leaves on smooth arcs need more), the next mesh keeps its Runge-Kutta
step on the longest interval.  Its estimate is the sum over the intervals of
:class:`~seqcvx.transcription.interval_error.IntervalErrors` (the control's representation and the flow's
integration), by default ``.cost`` over ``max(|J|, 1)``: the estimated error of the optimal cost, relative
(absolute for a cost below 1); with ``measure="state"`` (or where the back-end gives no costates) ``.total``, in
scaled state units, which the intervals' state errors add to along the trajectory.  The next grid cuts the
intervals above their share of the tolerance and merges neighbours far below it (:mod:`seqcvx.refinement.mesh`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import NonFiniteError, ProblemDefinitionError
from ..iteration.solve import solve
from ..problem.phases import Phases, stacked_problem
from ..problem.problem import Problem
from ..results.result import Result, Status
from ..sweeps.sweep import warm_start_guess
from ..transcription.interval_error import IntervalErrors, flow_setting
from .mesh import next_grid

__all__ = ["refine", "Refinement", "Mesh", "MEASURES", "DEFAULT_START", "DEFAULT_MAX_MESHES",
           "DEFAULT_MAX_INTERVALS", "GRID_DEPENDENCE"]

#: What a refinement's tolerance bounds (see the module docstring).
MEASURES = ("cost", "state")

#: The intervals of the first, uniform mesh when a build function is given without ``N``.
DEFAULT_START = 20
#: The most meshes solved.
DEFAULT_MAX_MESHES = 12
#: The most intervals a mesh may have.
DEFAULT_MAX_INTERVALS = 20000
#: The most coarsenings once the tolerance is met.
COARSENINGS = 4
#: A coarsening is tried only when it removes at least this fraction of the intervals.
COARSEN_FRACTION = 0.1
#: How far (relative, absolute below 1) a Problem's objective may move when the same trajectory is carried onto the
#: next grid before it counts as depending on the grid (see :func:`refine`).
GRID_DEPENDENCE = 1e-3


@dataclass(frozen=True)
class Mesh:
    """One mesh of a refinement and what its solve gave.

    Attributes
    ----------
    N : int
        Its intervals.
    grid : ndarray, shape (N + 1,)
        Its node fractions.
    cost : float
        The solve's cost.
    estimate : float
        The sum of its intervals' error estimates (relative cost, or scaled state units: ``measure``).
    measure : str
        ``"cost"`` or ``"state"``: what ``estimate`` measures.
    coarsened : bool
        Whether it was a coarsening once the tolerance was met (neighbours merged, nothing cut); one that missed
        the tolerance is recorded but not kept.
    iterations : int
        The solve's iterations.
    solve_time : float
        The solve's wall time [s].
    status : Status
        The solve's status.
    warm : bool
        Whether the kept solve started from the previous mesh's solution (else from the cold guess).
    """

    N: int
    grid: np.ndarray
    cost: float
    estimate: float
    iterations: int
    solve_time: float
    status: Status
    warm: bool
    measure: str
    coarsened: bool


@dataclass(frozen=True)
class Refinement:
    """What :func:`refine` returns.

    Attributes
    ----------
    result : Result
        The last kept mesh's solve (its ``problem`` on its grid): the last that met the tolerance, or the last
        solved when none did.
    errors : IntervalErrors
        Its error estimate per interval.
    estimate : float
        Its estimate (:attr:`Mesh.estimate`).
    meshes : list of Mesh
        Every mesh solved, in order.
    converged : bool
        Whether the last mesh's estimate is below the tolerance and its solve succeeded.
    message : str
        Why the refinement stopped.
    tolerance : float
        The tolerance asked for.
    total_time : float
        The wall time of all the meshes [s] (solves, estimates and new grids).
    """

    result: Result
    errors: IntervalErrors
    estimate: float
    meshes: list[Mesh]
    converged: bool
    message: str
    tolerance: float
    total_time: float

    def plot(self, path: Any = None) -> Any:
        """The last grid's node density over time, and each mesh's intervals and estimate.

        Parameters
        ----------
        path : str or Path, optional
            Where to save the figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..results.plots import plot_refinement

        return plot_refinement(self, path)


def refine(problem: Problem | Phases | Callable[[np.ndarray], Problem | Phases], tolerance: float, *,
           N: int | None = None,
           measure: str = "cost", max_meshes: int = DEFAULT_MAX_MESHES, max_intervals: int = DEFAULT_MAX_INTERVALS,
           merge: bool = True, initial_guess: Any = None, **solve_options: Any) -> Refinement:
    """Solve ``problem`` on meshes refined until the error estimate is below ``tolerance``.

    Parameters
    ----------
    problem : Problem, Phases or callable
        A Problem whose objective and constraints do not depend on the grid (integral costs written as states),
        solved on other grids by :meth:`~seqcvx.Problem.with_grid` (checked: an objective that moves by more than
        :data:`GRID_DEPENDENCE` when the same trajectory is carried onto the next grid is an error); Phases on one
        grid for all, every phase moved onto each grid (:meth:`~seqcvx.Phases.with_grid`, checked alike); or
        ``build(grid) -> Problem`` (or Phases on that grid) taking the node fractions, shape (M + 1,), for a
        problem whose objective sums over the intervals' lengths.
    tolerance : float
        The tolerance on the mesh's estimate, > 0: with ``measure="cost"`` the optimal cost's estimated error
        over ``max(|J|, 1)``; with ``"state"`` the sum of the intervals' state errors (scaled state units; see
        :mod:`seqcvx.transcription.interval_error`).
    N : int, optional
        Intervals of the first, uniform mesh: by default the Problem's own grid, or :data:`DEFAULT_START` for a
        build function.
    measure : {"cost", "state"}
        What the tolerance bounds (the module docstring); ``"cost"`` falls back on ``"state"`` for a mesh whose
        solve has no costates (a back-end without dual variables).
    max_meshes : int
        The most meshes solved.
    max_intervals : int
        The most intervals a mesh may have.
    merge : bool
        Also merge neighbouring intervals far below their share (:mod:`seqcvx.refinement.mesh`).
    initial_guess : optional
        The first mesh's guess (as :func:`~seqcvx.solve` takes it).
    **solve_options
        Passed to every :func:`~seqcvx.solve` (``solver``, ``max_iterations``, ...).

    Returns
    -------
    Refinement

    Raises
    ------
    ProblemDefinitionError
        For a tolerance that is not a positive number, counts below 1, a build function that does not
        return a Problem on the grid it was given, or a Problem whose objective depends on the grid.
    """
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not (
            math.isfinite(tolerance) and tolerance > 0):
        raise ProblemDefinitionError(f"'tolerance' must be a positive number, got {tolerance!r}.")
    for label, value in (("max_meshes", max_meshes), ("max_intervals", max_intervals)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ProblemDefinitionError(f"'{label}' must be an integer >= 1, got {value!r}.")
    if measure not in MEASURES:
        raise ProblemDefinitionError(f"'measure' must be one of {MEASURES}, got {measure!r}.")
    if "initial_guess" in solve_options:
        raise ProblemDefinitionError("pass 'initial_guess' to refine itself (it is the first mesh's).")
    build = _builder(problem)
    moved = isinstance(problem, (Problem, Phases))  # moved onto other grids by with_grid: its objective must not change
    if N is not None:
        grid = np.linspace(0.0, 1.0, _count(N) + 1)
    elif isinstance(problem, (Problem, Phases)):
        grid = stacked_problem(problem).grid
    else:
        grid = np.linspace(0.0, 1.0, DEFAULT_START + 1)
    started = time.perf_counter()
    meshes: list[Mesh] = []
    previous: _Solved | None = None
    while True:
        current = _with_raised_substeps(build(grid), previous)
        carried = None if previous is None else warm_start_guess(previous.result, stacked_problem(current))
        if moved and previous is not None:
            _check_grid_independent(current, previous.result, carried)
        solved = _solved_mesh(current, carried, initial_guess if previous is None else None, measure, solve_options)
        meshes.append(solved.mesh)
        result, estimate = solved.result, solved.mesh.estimate
        message, converged = None, False
        if not result.success:
            message = (f"mesh {len(meshes)} (N = {stacked_problem(current).N}) did not solve: {result.status.name}: "
                       f"{result.message}")
        elif estimate <= tolerance:
            message, converged = (f"the estimate {estimate:.3g} is below the tolerance {tolerance:.3g} on mesh "
                                  f"{len(meshes)} (N = {stacked_problem(current).N})"), True
        elif len(meshes) >= max_meshes:
            message = f"max_meshes = {max_meshes} reached with the estimate {estimate:.3g} above {tolerance:.3g}"
        if message is None:
            new = _next_grid(solved, tolerance, merge)
            if new.size - 1 > max_intervals:
                message = (f"the next mesh would have {new.size - 1} intervals, above max_intervals = "
                           f"{max_intervals} (the estimate {estimate:.3g} is above {tolerance:.3g})")
        if message is not None:
            if converged and merge:
                solved, message = _coarsened(solved, build, moved, tolerance, measure, solve_options, meshes,
                                             message)
            return Refinement(result=solved.result, errors=solved.errors, estimate=solved.mesh.estimate,
                              meshes=meshes, converged=converged,
                              message=message, tolerance=float(tolerance), total_time=time.perf_counter() - started)
        previous, grid = solved, new


@dataclass(frozen=True)
class _Solved:
    """A mesh's solve with its error estimate: per interval in the measure's units (``each``) and its record;
    ``given`` the Runge-Kutta substeps the mesh was given (its solve may have raised them)."""

    result: Result
    errors: IntervalErrors
    each: np.ndarray
    mesh: Mesh
    given: int


def _solved_mesh(problem: Problem | Phases, carried: dict[str, Any] | None, guess: Any, measure: str,
                 options: dict[str, Any]) -> _Solved:
    """Solve ``problem`` (warm from ``carried``, see :func:`_solved`) and estimate its intervals' errors."""
    result, warm = _solved(problem, carried, guess, options)
    given = stacked_problem(problem)  # (the solve may have raised its substeps: the result's problem has them)
    errors = result.interval_errors()
    used = measure if errors.cost is not None else "state"
    each = errors.cost / max(abs(float(result.cost)), 1.0) if used == "cost" else errors.total
    mesh = Mesh(N=given.N, grid=given.grid, cost=float(result.cost), estimate=float(np.sum(each)),
                iterations=result.iterations, solve_time=result.solve_time, status=result.status, warm=warm,
                measure=used, coarsened=False)
    return _Solved(result=result, errors=errors, each=each, mesh=mesh, given=given.substeps)


def _next_grid(solved: _Solved, tolerance: float, merge: bool) -> np.ndarray:
    """The next mesh's node fractions after ``solved`` (:func:`seqcvx.refinement.mesh.next_grid`)."""
    result = solved.result
    model, x, w = flow_setting(result.problem, result.x, result.u, final_time=result.final_time
                               if result.problem.free_final_time else None, parameters=result.parameters)
    weights = None if solved.mesh.measure == "state" else result.costates / max(abs(float(result.cost)), 1.0)
    return next_grid(model, x, w, solved.each, tolerance, merge=merge, weights=weights)


def _coarsened(solved: _Solved, build: Callable[[np.ndarray], Problem | Phases], moved: bool, tolerance: float,
               measure: str, options: dict[str, Any], meshes: list[Mesh], message: str) -> tuple[_Solved, str]:
    """Once the tolerance is met, merge neighbours far below their share (the next grid with nothing to cut) and
    solve again while that removes at least :data:`COARSEN_FRACTION` of the intervals and the estimate stays below
    the tolerance (at most :data:`COARSENINGS` times); the last mesh that met it, and the message."""
    for _ in range(COARSENINGS):
        grid = _next_grid(solved, tolerance, merge=True)
        if grid.size - 1 > (1.0 - COARSEN_FRACTION) * solved.result.problem.N:
            break
        current = _with_raised_substeps(build(grid), solved)
        carried = warm_start_guess(solved.result, stacked_problem(current))
        if moved:
            _check_grid_independent(current, solved.result, carried)
        trial = _solved_mesh(current, carried, None, measure, options)
        meshes.append(replace(trial.mesh, coarsened=True))
        if not (trial.result.success and trial.mesh.estimate <= tolerance):
            message += (f"; a coarser mesh of {trial.mesh.N} intervals did not meet it (estimate "
                        f"{trial.mesh.estimate:.3g})")
            break
        message += f"; coarsened to {trial.mesh.N} intervals (estimate {trial.mesh.estimate:.3g})"
        solved = trial
    return solved, message


def _with_raised_substeps(problem: Problem | Phases, previous: _Solved | None) -> Problem | Phases:
    """``problem``, or a copy with more substeps where the previous mesh's solve raised its own: as many as keep
    the Runge-Kutta step that solve ended with on the longest interval."""
    if previous is None or isinstance(problem, Phases) or problem.substeps_given \
            or previous.result.problem.substeps <= previous.given:
        return problem
    solved = previous.result.problem
    step = float(np.max(np.diff(solved.grid))) / solved.substeps
    needed = 2 * math.ceil(float(np.max(np.diff(problem.grid))) / step / 2)
    return problem.with_substeps(needed) if needed > problem.substeps else problem


def _check_grid_independent(problem: Problem | Phases, previous: Result, guess: dict[str, Any] | None) -> None:
    """Raise if ``problem``'s objective, at the previous mesh's solution carried onto its grid (``guess``), differs
    from that solution's cost by more than :data:`GRID_DEPENDENCE` (relative, absolute below 1): an objective that
    sums over the intervals with lengths or counts of the first grid would otherwise be minimised wrongly,
    silently."""
    problem = stacked_problem(problem)
    if guess is None:
        return
    X, U = cp.Variable(guess["x"].shape), cp.Variable(guess["u"].shape)
    X.value, U.value = guess["x"], guess["u"]
    arguments: list[Any] = [X, U]
    if problem.free_final_time:
        T = cp.Variable()
        T.value = guess["final_time"]
        arguments.append(T)
    if problem.n_p:
        P = cp.Variable(problem.n_p)
        P.value = guess["parameters"]
        arguments.append(P)
    try:
        value = problem.objective(*arguments)
        value = float(value.value if isinstance(value, cp.Expression) else value)
    except Exception as error:  # noqa: BLE001 - an objective built for the first grid's shapes
        raise ProblemDefinitionError(
            f"the objective of {problem.name!r} depends on the grid: called on the next mesh's {problem.N} "
            f"intervals it raised {type(error).__name__}: {error}. Pass refine a build(grid) -> Problem, or write "
            "the integral as a state.") from error
    if abs(value - previous.cost) > GRID_DEPENDENCE * max(abs(float(previous.cost)), 1.0):
        raise ProblemDefinitionError(
            f"the objective of {problem.name!r} depends on the grid: at the solution on {previous.problem.N} "
            f"intervals it is {float(previous.cost):.10g}, at the same trajectory on the next mesh's "
            f"{problem.N} intervals {value:.10g}. Pass refine a build(grid) -> Problem whose objective sums with "
            "the grid's interval lengths (numpy.diff(grid) times the horizon), or write the integral as a state.")


def _count(N: Any) -> int:
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
        raise ProblemDefinitionError(f"'N' must be an integer >= 1, got {N!r}.")
    return int(N)


def _builder(problem: Problem | Phases | Callable[[np.ndarray], Problem | Phases],
             ) -> Callable[[np.ndarray], Problem | Phases]:
    """``grid -> Problem`` (or Phases): moved onto each grid, or the build function checked on each call."""
    if isinstance(problem, Problem):  # (itself on its own grid: with its own initial guess)
        return lambda grid: problem if np.array_equal(grid, problem.grid) else problem.with_grid(grid)
    if isinstance(problem, Phases):  # on one grid for all (each phase moved onto it)
        if problem.problem.phase_stretches is not None:
            raise ProblemDefinitionError("refine takes Phases on one grid for all (the same N and node fractions); "
                                         "these have grids of their own.")
        return lambda grid: problem if np.array_equal(grid, problem.problem.grid) else problem.with_grid(grid)
    if not callable(problem):
        raise ProblemDefinitionError(f"'problem' must be a seqcvx.Problem or a function of the grid returning one, "
                                     f"got {problem!r}.")

    def build(grid: np.ndarray) -> Problem | Phases:
        built = problem(grid)
        stacked = stacked_problem(built) if isinstance(built, (Problem, Phases)) else None
        if stacked is None or stacked.N != grid.size - 1 or not np.allclose(stacked.grid, grid, rtol=0, atol=1e-15):
            raise ProblemDefinitionError(
                f"the build function must return a seqcvx.Problem (or Phases) on the grid it is given "
                f"({grid.size - 1} intervals, Problem(grid=grid, ...)), got {built!r}.")
        return built

    return build


def _solved(problem: Problem | Phases, carried: dict[str, Any] | None, guess: Any,
            options: dict[str, Any]) -> tuple[Result, bool]:
    """The mesh's solve: from the previous mesh's solution carried over (``carried``), or from the cold guess if
    that fails (or its iterates leave where the dynamics are finite: an error the cold start would raise again, if
    it is the problem's own)."""
    if carried is not None:
        try:
            result = solve(problem, initial_guess=carried, **options)
        except NonFiniteError:
            result = None
        if result is not None and result.success:
            return result, True
    return solve(problem, initial_guess=guess, **options), False
