"""The iteration log: one line per iteration as it happens, then a closing block.

Everything goes through ``logging`` at level INFO, so an application can route or
silence it: the header and the iteration lines through the logger ``"seqcvx"``
(:data:`LOGGER`), the closing block (status, cost, re-simulation verdict) through
its child ``"seqcvx.summary"`` (:data:`SUMMARY_LOGGER`), which a handler can leave
out by the record's logger name.  By default nothing is printed (Python's root
logger shows only warnings); ``solve(..., verbose=True)`` attaches a handler to
``"seqcvx"`` that prints both to standard output for the duration of the call.
"""

from __future__ import annotations

import contextlib
import logging
import math
import sys
from collections.abc import Iterator
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..problem.problem import Problem
    from .result import Iterate, Result

__all__ = ["LOGGER", "SUMMARY_LOGGER", "verbose_output", "log_header", "log_iterate", "log_note", "log_summary"]

#: The logger of the iteration log: the header and one line per iteration (and, through its child
#: :data:`SUMMARY_LOGGER`, the closing block).
LOGGER = logging.getLogger("seqcvx")

#: The child logger ``"seqcvx.summary"`` of :data:`LOGGER` that carries the log's closing block;
#: its records propagate to the handlers of ``"seqcvx"``.
SUMMARY_LOGGER = logging.getLogger(f"{LOGGER.name}.summary")

_COLUMNS = (("iter", 5), ("merit", 16), ("cost", 16), ("virtual", 9), ("defect", 9), ("step", 9),
            ("weight", 9), ("rho", 8), ("kkt", 9), ("acc", 4), ("ms", 8))


class _PipeAwareHandler(logging.StreamHandler):
    """A stream handler that lets a closed pipe (``... | head``) stop the program instead of
    printing a logging error for every later line."""

    def handleError(self, record: logging.LogRecord) -> None:  # noqa: N802 - logging's name
        if isinstance(sys.exc_info()[1], BrokenPipeError):
            raise
        super().handleError(record)


@contextlib.contextmanager
def verbose_output(enabled: bool, stream: object = None) -> Iterator[logging.Handler | None]:
    """Print the log to ``stream`` (default standard output) inside the block, if ``enabled``.

    The handler is attached to :data:`LOGGER`, so it prints the iteration lines and,
    propagated from :data:`SUMMARY_LOGGER`, the closing block.

    Parameters
    ----------
    enabled : bool
        Whether to print; if False the block runs with logging as configured.
    stream : file-like, optional
        Where to print; defaults to ``sys.stdout`` at the time of entry.

    Yields
    ------
    logging.Handler or None
        The handler that prints (add filters to it to leave records out, e.g. by
        ``record.name``), or None when not ``enabled``.
    """
    if not enabled:
        yield None
        return
    handler = _PipeAwareHandler(sys.stdout if stream is None else stream)
    handler.setFormatter(logging.Formatter("%(message)s"))
    previous_level, previous_propagate = LOGGER.level, LOGGER.propagate
    LOGGER.addHandler(handler)
    LOGGER.setLevel(logging.INFO)
    LOGGER.propagate = False  # the line is printed once, not again by a root handler
    try:
        yield handler
    finally:
        LOGGER.removeHandler(handler)
        LOGGER.setLevel(previous_level)
        LOGGER.propagate = previous_propagate


def _number(value: float, width: int, digits: int) -> str:
    return f"{'-':>{width}}" if not math.isfinite(value) else f"{value:>{width}.{digits}e}"


def log_header(problem: Problem, solver: str) -> None:
    """Log the problem's size and the column titles.

    Parameters
    ----------
    problem : Problem
        The problem being solved (its name, N and sizes head the log).
    solver : str
        Name of the convex solver.
    """
    LOGGER.info("seqcvx: %s, N = %d, n_x = %d, n_u = %d, solver %s",
                problem.name, problem.N, problem.n_x, problem.n_u, solver)
    LOGGER.info("".join(f"{title:>{width}}" for title, width in _COLUMNS))


def log_iterate(record: Iterate) -> None:
    """Log one iteration as a line under the columns of :func:`log_header`.

    Parameters
    ----------
    record : Iterate
        The iteration to log, one line.
    """
    if not LOGGER.isEnabledFor(logging.INFO):
        return  # quiet: spare the formatting on every iteration
    accepted = f"{'yes' if record.accepted else 'no':>4}"
    if record.subproblem_status != "optimal":
        accepted += f" ({record.subproblem_status})"
    rho = f"{'-':>8}" if not math.isfinite(record.rho) else f"{record.rho:>8.3f}"
    if len(rho) > 8:  # (a ratio beyond ±9999.999 in its eight columns, not run into the weight's)
        rho = f"{record.rho:>8.0e}"
    LOGGER.info(
        "%5d%s%s%s%s%s%s%s%s%s  %6.1f",
        record.iteration, _number(record.merit, 16, 8), _number(record.model_cost, 16, 8),
        _number(record.virtual_control, 9, 1), _number(record.defect, 9, 1), _number(record.step, 9, 1),
        _number(record.trust_weight, 9, 1), rho, _number(record.kkt, 9, 1), accepted, 1e3 * record.solver_time,
    )


def log_note(text: str) -> None:
    """Log a line between the iteration lines: an event of the solve (the flow made finer, say).

    Parameters
    ----------
    text : str
        What happened, without the leading ``"seqcvx: "``.
    """
    LOGGER.info("seqcvx: %s", text)


def log_summary(result: Result) -> None:
    """Log the closing block: status, cost (with a free final time and the parameters), counts, times and
    the re-simulation verdict.

    The lines go to :data:`SUMMARY_LOGGER` (``"seqcvx.summary"``), not to :data:`LOGGER` itself.  After a
    failed solve the cost and the re-simulation's errors are said to be those of the last iterate (or
    of the initial guess), not of a solution.

    Parameters
    ----------
    result : Result
        The finished solve.
    """
    simulation = result.simulation
    SUMMARY_LOGGER.info("status: %s (%s)", result.status.name, result.message)
    terminal = ", ".join(f"{name} {error:.2g}" for name, error in
                         zip(result.problem.state_names, simulation.terminal_error, strict=True))
    if result.success:
        problem = result.problem
        decided = ([f"final time {result.final_time:.10g} s"] if problem.free_final_time else []) + [
            f"{name} = {value:.10g}" for name, value in zip(problem.parameter_names, result.parameters, strict=True)]
        SUMMARY_LOGGER.info("cost: %.10g%s after %d iterations, %.3f s (%.3f s in %s)", result.cost,
                            "".join(f", {item}" for item in decided), result.iterations, result.solve_time,
                            result.solver_time, result.solver)
        SUMMARY_LOGGER.info("re-simulation: largest scaled node error %.3g, terminal error (%s): agrees with the nodes",
                            simulation.max_node_error, terminal)
        return
    # A failed solve has no solution: its cost and errors are those of the iterate it stopped at, and said to be.
    of = "the last iterate" if any(h.accepted for h in result.history) else "the initial guess"
    SUMMARY_LOGGER.info("no solution: %d iterations, %.3f s (%.3f s in %s); cost of %s %.10g (not a solution)",
                        result.iterations, result.solve_time, result.solver_time, result.solver, of, result.cost)
    SUMMARY_LOGGER.info("re-simulation of %s: largest scaled node error %.3g, terminal error (%s): does not confirm "
                        "a solution", of, simulation.max_node_error, terminal)
