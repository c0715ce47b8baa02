"""Many solves at once: :func:`sweep` solves ``build(**point)`` for every point of a grid.

The points are cut into *runs* of neighbours, fixed by the grid alone: the grid is walked
in a snake order (the last name varies fastest, and every other line is walked backwards,
so that consecutive points are neighbours), and that walk is cut into runs of at most
``run_length`` points.  One run is one task for the executor: its points are solved in
order in one worker, and each starts from the solution of the nearest point of its run
already solved successfully (continuation: its states and controls carried over in normalised
time onto the point's own grid, :func:`warm_start_guess`).  A point whose warm-started solve does
not succeed is solved again from the cold guess; its row's ``start`` says which solve it holds
and its ``iterations`` count both.
Because the runs and the chain of warm starts inside them depend on the grid only, the
serial, local-process and Dask executors return the same rows, bit for bit, apart from
the measured times.

Problems hold the user's lambdas and do not pickle, so the workers receive ``build`` and
the points and build each problem themselves; a row pickles without its result's problem,
which :func:`sweep` re-attaches by calling ``build`` again when results are kept.
"""

from __future__ import annotations

import inspect
import itertools
import math
import pickle
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..iteration.solve import solve
from ..problem.phases import Phases, stacked_problem
from ..problem.problem import Problem
from ..results.result import Result
from ..transcription.regrid import resampled_controls, resampled_states
from ..transcription.simulate import check_problem
from .executors import LocalProcesses, TaskLost, make_executor
from .progress import ProgressBar
from .table import COLD, COLD_AFTER_WARM, ERROR, LOST, OUTCOME_COLUMNS, WARM, SweepRow, SweepTable

__all__ = ["sweep", "warm_start_guess", "DEFAULT_RUN_LENGTH"]

#: Points per run of neighbours (one task) unless ``run_length`` says otherwise.
DEFAULT_RUN_LENGTH = 4

#: What ``progress`` is called with after each point: the row, the points done, the points in all.
Progress = Callable[[SweepRow, int, int], None]


@dataclass(frozen=True)
class _Point:
    """A point of the grid: its index in the grid's order, its inputs and its coordinates.

    The coordinates are the indices of its values along each name of a dict grid, or its
    position in a list of points; the distance between two points is the sum of the
    absolute differences of their coordinates.
    """

    index: int
    values: dict[str, Any]
    coords: tuple[int, ...]


def _plain(value: Any) -> Any:
    """A numpy scalar as the Python scalar it holds (for ``build`` and for clean CSV cells)."""
    return value.item() if isinstance(value, np.generic) else value


def _check_names(names: Sequence[Any]) -> None:
    reserved = {"index", *OUTCOME_COLUMNS}
    for name in names:
        if not isinstance(name, str) or not name.isidentifier():
            raise ValueError(f"'grid' names must be identifiers, the keyword arguments of build; got {name!r}.")
        if name in reserved:
            raise ValueError(f"'grid' name {name!r} is also a column of the sweep's table; rename it.")


def _snake(shape: tuple[int, ...]) -> list[tuple[int, ...]]:
    """Every multi-index of ``shape``, the last varying fastest, every other line reversed."""
    if not shape:
        return [()]
    inner = _snake(shape[1:])
    return [(i, *rest) for i in range(shape[0]) for rest in (inner if i % 2 == 0 else inner[::-1])]


def _grid_points(grid: Any) -> tuple[list[str], list[_Point], list[int]]:
    """The names, the points in the grid's order, and the order of the snake walk (point indices)."""
    if isinstance(grid, Mapping):
        _check_names(list(grid))
        axes = []
        for name, values in grid.items():
            if isinstance(values, (str, bytes)) or not hasattr(values, "__len__") or np.ndim(values) != 1:
                raise ValueError(f"'grid[{name!r}]' must be a sequence of values (a list, a range or a 1-D "
                                 f"array; [value] for one), got {values!r}.")
            if len(values) == 0:
                raise ValueError(f"'grid[{name!r}]' has no values.")
            axes.append([_plain(value) for value in values])
        if not axes:
            raise ValueError("'grid' must name at least one input.")
        shape = tuple(len(values) for values in axes)
        points = [_Point(index, dict(zip(grid, values, strict=True)), coords) for index, (coords, values)
                  in enumerate(zip(itertools.product(*map(range, shape)), itertools.product(*axes), strict=True))]
        order = [int(np.ravel_multi_index(coords, shape)) for coords in _snake(shape)]
        return list(grid), points, order
    if isinstance(grid, Sequence) and not isinstance(grid, (str, bytes)):
        if not grid:
            raise ValueError("'grid' must hold at least one point.")
        names: dict[str, None] = {}
        for k, point in enumerate(grid):
            if not isinstance(point, Mapping):
                raise ValueError(f"'grid[{k}]' must be a dict of input name to value, got {point!r}.")
            names.update(dict.fromkeys(point))
        _check_names(list(names))
        points = [_Point(k, {name: _plain(value) for name, value in point.items()}, (k,))
                  for k, point in enumerate(grid)]
        return list(names), points, list(range(len(points)))
    raise TypeError(f"'grid' must be a dict of name to values (their product is swept) or a list of points "
                    f"(dicts of name to value), got {type(grid).__name__}.")


def _runs(points: list[_Point], order: list[int], run_length: int) -> list[list[_Point]]:
    """The snake walk cut into ``ceil(n / run_length)`` runs whose lengths differ by at most one."""
    count = math.ceil(len(order) / run_length)
    size, extra = divmod(len(order), count)
    bounds = np.cumsum([0] + [size + (k < extra) for k in range(count)])
    return [[points[i] for i in order[start:stop]] for start, stop in itertools.pairwise(bounds)]


def warm_start_guess(neighbour: Result, problem: Problem) -> dict[str, Any] | None:
    """The initial guess a solved neighbour gives ``problem``: its states and controls on the point's own grid.

    The neighbour's trajectory is carried over in normalised time ``t / T``, so that a neighbour on
    another horizon or another number of intervals gives a guess on the point's own grid:

    - its node states interpolated linearly at the point's node fractions (``k / N`` on a uniform grid), the
      first replaced by the point's own ``x0`` (the guess must start there); they are not simulated again,
      which on an unstable vehicle over another horizon would drift far from the neighbour's path;
    - its zero-order-hold controls averaged over each of the point's N intervals (the same controls
      when the N are equal), clipped into the point's ``u_bounds``;
    - a free final time: the neighbour's, clipped into the point's ``final_time_bounds`` (a fixed
      horizon is the point's own, so none is passed);
    - parameters: the neighbour's, clipped into the point's ``p_bounds``.

    Parameters
    ----------
    neighbour : Result
        A successful solve of a neighbouring point: ``x`` of shape (M + 1, n_x), ``u`` (M, n_u) on
        any M, ``final_time``, ``parameters`` (n_p,).
    problem : Problem
        The problem of the point to be solved (N intervals, ``x0`` of shape (n_x,)).

    Returns
    -------
    dict or None
        ``{"x": (N + 1, n_x), "u": (N, n_u)}`` with, where ``problem`` has them free, ``"final_time"``
        and ``"parameters"`` (the dict form :func:`~seqcvx.solve` accepts as ``initial_guess``); None
        when the neighbour has other numbers of states, controls or parameters (another model): then
        a cold start.
    """
    x, u = np.asarray(neighbour.x, dtype=float), np.asarray(neighbour.u, dtype=float)
    if (x.ndim != 2 or u.ndim != 2 or x.shape[1] != problem.n_x or u.shape[1] != problem.n_u
            or x.shape[0] != u.shape[0] + 1 or u.shape[0] < 1):
        return None
    if problem.n_p and np.shape(neighbour.parameters) != (problem.n_p,):
        return None
    old = np.asarray(neighbour.t, dtype=float) / float(neighbour.t[-1])  # its node fractions
    states = resampled_states(x, old, problem.grid)
    states[0] = problem.x0
    controls = np.clip(resampled_controls(u, old, problem.grid), *problem.u_bounds)
    guess: dict[str, Any] = {"x": states, "u": controls}
    if problem.free_final_time:
        low, high = problem.final_time_bounds
        guess["final_time"] = min(max(float(neighbour.final_time), low), high)
    if problem.n_p:
        guess["parameters"] = np.clip(np.asarray(neighbour.parameters, dtype=float), *problem.p_bounds)
    return guess


def _nearest(solved: list[tuple[_Point, Result]], point: _Point) -> tuple[_Point, Result] | None:
    """The solved point nearest ``point`` (the latest of equally near ones), or None."""
    best, distance = None, math.inf
    for candidate in solved:
        gap = sum(abs(a - b) for a, b in zip(candidate[0].coords, point.coords, strict=True))
        if gap <= distance:
            best, distance = candidate, gap
    return best


def _describe(exc: BaseException) -> str:
    """The exception as one line: type, message and the notes seqcvx adds (where it was raised)."""
    notes = "; ".join(getattr(exc, "__notes__", ()))
    return f"{type(exc).__name__}: {exc}" + (f" ({notes})" if notes else "")


def _failed_row(point: _Point, status: str, message: str, wall_time: float, seed: int | None,
                start: str | None = None) -> SweepRow:
    nan = math.nan
    return SweepRow(index=point.index, point=point.values, status=status, success=False, cost=nan,
                    final_time=nan, iterations=None, wall_time=wall_time, solver_time=0.0, max_node_error=nan,
                    max_bound_violation=nan, max_defect=nan, warm_start_from=seed, message=message, start=start)


def _result_row(point: _Point, result: Result, wall_time: float, seed: int | None, keep: bool, start: str,
                failed: Result | None = None, failure: str = "") -> SweepRow:
    """The row of ``result``; ``failed`` (a failed warm-started solve, or None) adds its iterations and solver
    time, and ``failure`` (how the warm start ended) is appended to the message."""
    scale = result.problem.x_scale
    iterations = result.iterations + (0 if failed is None else failed.iterations)
    solver_time = result.solver_time + (0.0 if failed is None else failed.solver_time)
    message = f"{result.message} ({failure})" if failure else result.message
    return SweepRow(index=point.index, point=point.values, status=result.status.name, success=result.success,
                    cost=float(result.cost), final_time=float(result.final_time),
                    iterations=iterations, wall_time=wall_time,
                    solver_time=solver_time, max_node_error=float(result.simulation.max_node_error),
                    max_bound_violation=float(np.max(result.simulation.bound_violation / scale)),
                    max_defect=float(np.max(np.abs(result.defect / scale))), warm_start_from=seed,
                    message=message, start=start, result=result if keep else None)


def _solve_point(problem: Problem | Phases, solve_options: dict[str, Any], guess: dict[str, Any] | None,
                 seed: int | None) -> tuple[Result, str, Result | None, str]:
    """Solve one point: warm from ``guess`` if there is one, then cold if that did not succeed.

    Returns the kept result, its ``start``, the failed warm-started result (or None) and how the warm
    start failed (empty when it did not).  An exception the warm-started solve raises is a failure
    like any other; one the cold solve raises propagates.
    """
    if guess is None:
        return solve(problem, **solve_options), COLD, None, ""
    try:
        warm = solve(problem, **{**solve_options, "initial_guess": guess})
    except Exception as exc:  # noqa: BLE001 - a guess that makes the solve raise is a failed warm start
        warm, failure = None, f"the warm start from point {seed} raised {_describe(exc)}"
    else:
        if warm.success:
            return warm, WARM, None, ""
        failure = f"the warm start from point {seed} ended {warm.status.name} after {warm.iterations} iterations"
    try:
        cold = solve(problem, **solve_options)
    except Exception as exc:
        exc.add_note(failure)  # the ERROR row's message says the warm start failed first
        raise
    kept = "kept the cold solve" if cold.success else "both failed: kept the cold solve"
    return cold, COLD_AFTER_WARM, warm, f"{failure}; {kept}"


def _solve_run(build: Callable[..., Problem], run: list[_Point], solve_options: dict[str, Any],
               warm_start: bool, keep_results: bool) -> Iterator[SweepRow]:
    """Solve the points of one run in order, each from its nearest solved predecessor: one row per point.

    This is the task a worker runs.  A point whose warm-started solve does not succeed is solved again
    from the cold guess (``solve_options``' ``initial_guess``, else the problem's own); the row holds
    that cold solve and counts the iterations of both.  Whatever ``build`` or the cold ``solve``
    raises becomes the point's row.
    """
    solved: list[tuple[_Point, Result]] = []
    for point in run:
        begin = time.perf_counter()
        neighbour = _nearest(solved, point) if warm_start else None
        seed, start = None, None
        try:
            built = build(**point.values)
            problem = check_problem(stacked_problem(built), "build", returned=True)
            guess = None if neighbour is None else warm_start_guess(neighbour[1], problem)
            if guess is not None:
                seed = neighbour[0].index
            start = COLD if guess is None else COLD_AFTER_WARM  # the row's start if the (cold) solve raises
            result, start, failed, failure = _solve_point(built, solve_options, guess, seed)
        except Exception as exc:  # noqa: BLE001 - a raising point is a row, not the end of the sweep
            yield _failed_row(point, ERROR, _describe(exc), time.perf_counter() - begin, seed, start)
            continue
        if result.success:
            solved.append((point, result))
        yield _result_row(point, result, time.perf_counter() - begin, seed, keep_results, start, failed, failure)


def _check_solve_options(solve_options: Mapping[str, Any] | None) -> dict[str, Any]:
    if solve_options is None:
        return {}
    if not isinstance(solve_options, Mapping):
        raise TypeError(f"'solve_options' must be a dict of keyword options of seqcvx.solve, got {solve_options!r}.")
    known = [name for name in inspect.signature(solve).parameters if name != "problem"]
    unknown = [name for name in solve_options if name not in known]
    if unknown:
        raise ValueError(f"'solve_options' has {', '.join(map(repr, unknown))}, not options of seqcvx.solve; "
                         f"they are {', '.join(known)}.")
    return dict(solve_options)


def _progress(progress: bool | Progress | None) -> Progress | None:
    if progress is None or progress is False:
        return None
    if progress is True:
        return ProgressBar(sys.stderr)
    if not callable(progress):
        raise TypeError(f"'progress' must be None, True (a bar on standard error) or callable as "
                        f"progress(row, done, total), got {progress!r}.")
    return progress


def sweep(
    build: Callable[..., Problem | Phases],
    grid: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]],
    *,
    solve_options: Mapping[str, Any] | None = None,
    warm_start: bool = True,
    executor: Any = None,
    progress: bool | Progress | None = None,
    keep_results: bool = False,
    run_length: int = DEFAULT_RUN_LENGTH,
) -> SweepTable:
    """Solve ``build(**point)`` for every point of ``grid``; one row per point, nothing lost.

    Parameters
    ----------
    build : callable
        ``build(**point) -> Problem`` (or :class:`~seqcvx.Phases`: warm starts then pass their stacked
        states, controls and durations).  For local processes it must pickle: a function
        defined at module level (or a ``functools.partial`` of one), not a lambda.
    grid : dict of str to sequence, or sequence of dict
        A dict of name to values sweeps their product (the last name varies fastest);
        a list of points (dicts of name to value) sweeps those, in that order.
    solve_options : dict, optional
        Keyword options of :func:`~seqcvx.solve` for every point (``initial_guess`` among
        them is the guess of the points that start cold).
    warm_start : bool
        Start each point from the solution of the nearest successfully solved point of its
        run (:func:`warm_start_guess`), and solve it again from the cold guess if that solve
        does not succeed (the row's ``start`` is then ``"cold after warm failed"`` and its
        ``iterations`` count both solves); False: every point starts cold, once.
    executor : None, "serial", int, distributed.Client or str
        None: local processes, one per core; ``"serial"``: this process; an integer: that many
        local processes; a ``dask.distributed.Client`` or a scheduler address
        (``"tcp://host:8786"``): a Dask cluster (``pip install 'seqcvx[dask]'``).  See
        :func:`seqcvx.sweeps.executors.make_executor`.
    progress : bool or callable, optional
        True: a progress bar on standard error; a callable is called as
        ``progress(row, done, total)`` after each point.
    keep_results : bool
        Keep each point's whole :class:`~seqcvx.Result` in its row (``row.result``).
    run_length : int
        Most points per run of neighbours (one task, one chain of warm starts); the runs
        depend on the grid only, never on the executor.

    Returns
    -------
    SweepTable
        One :class:`~seqcvx.sweeps.table.SweepRow` per point, in the grid's order.  A point
        that could not be solved is a row too: its status (``"INFEASIBLE"``, ...), or
        ``"ERROR"`` with the exception that ``build`` or ``solve`` raised, or ``"LOST"`` when
        its worker died on every attempt.

    Raises
    ------
    ValueError
        For a malformed grid, an unknown solve option or a bad ``run_length`` or ``executor``.
    TypeError
        For a ``build`` that is not callable (or does not pickle for local processes) or a bad ``progress``.
    """
    if not callable(build):
        raise TypeError(f"'build' must be callable as build(**point) -> Problem, got {build!r}.")
    if isinstance(run_length, bool) or not isinstance(run_length, int) or run_length < 1:
        raise ValueError(f"'run_length' must be an integer >= 1, got {run_length!r}.")
    names, points, order = _grid_points(grid)
    options = _check_solve_options(solve_options)
    report = _progress(progress)
    chosen = make_executor(executor)
    runs = _runs(points, order, run_length)
    tasks = [(_solve_run, (build, run, options, bool(warm_start), bool(keep_results))) for run in runs]
    if isinstance(chosen, LocalProcesses):
        try:
            pickle.dumps(tasks)
        except Exception as exc:  # noqa: BLE001 - pickling fails in many ways; all mean the same here
            raise TypeError(f"'build', the grid's values and 'solve_options' must pickle to run on local "
                            f"processes ({_describe(exc)}): define build at module level, not as a lambda "
                            f"or a local function, or use executor='serial'.") from None

    start = time.perf_counter()
    rows: dict[int, SweepRow] = {}
    for task, item in chosen.run(tasks):
        if isinstance(item, TaskLost):
            new = [_failed_row(point, LOST, f"not solved: {item.reason}", math.nan, None)
                   for point in runs[task] if point.index not in rows]
        else:
            new = [item]
        for row in new:
            rows[row.index] = row
            if report is not None:
                report(row, len(rows), len(points))
    wall_time = time.perf_counter() - start
    if keep_results:
        for index, row in rows.items():
            if row.result is not None and row.result.problem is None:  # it came from another process
                rows[index] = replace(row, result=replace(row.result, problem=build(**row.point)))
    return SweepTable([rows[point.index] for point in points], names=names, executor=chosen.description,
                      wall_time=wall_time)
