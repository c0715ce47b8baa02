"""The time limit of :func:`~seqcvx.solve`: what is left of it once the end of the solve is provided for.

A solve ends with work that its ``time_limit`` covers too: the re-simulation of the returned iterate
(dense with ``between_nodes``) and the result built from it.  With a finite limit, :func:`~seqcvx.solve`
measures that work once, at the start, by re-simulating the guess in the same way, and holds back
:data:`RESERVE_FACTOR` times that duration.  The iteration then starts a piece of work (a subproblem, the
linearisation about its solution, a second-order correction, a backtracking step, the curvature) only while
the time left beyond that reserve holds the longest duration the same kind of work has taken so far in this
solve; the convex solver is given what is left less the building of its program and one linearisation (the
longest each has taken) as its own limit.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

__all__ = ["TimeBudget", "RESERVE_FACTOR"]

#: The end of a solve is provided for with this many times the measured re-simulation of the guess (the last
#: iterate's took 1.7 to 8 times as long on the development set's problems, 4 in the median: more Newton passes
#: from nodes with defects, more steps for sharper controls).
RESERVE_FACTOR = 4.0


@dataclass
class TimeBudget:
    """The clock of one solve: its limit, the reserve for its end, and how long each kind of work has taken.

    Attributes
    ----------
    limit : float
        Wall-clock limit of the solve [s] (``inf`` for none).
    start : float
        ``time.perf_counter()`` when the solve started [s].
    reserve : float
        Seconds held back for the end of the solve (0 until :meth:`provide_for_end` has measured it).
    longest : dict of str to float
        The longest duration measured so far of each kind of work [s], by the kinds' names.
    """

    limit: float
    start: float = field(default_factory=lambda: time.perf_counter())
    reserve: float = 0.0
    longest: dict[str, float] = field(default_factory=dict)

    @property
    def finite(self) -> bool:
        """Whether there is a limit at all."""
        return math.isfinite(self.limit)

    def elapsed(self) -> float:
        """Seconds since the solve started.

        Returns
        -------
        float
        """
        return time.perf_counter() - self.start

    def left(self) -> float:
        """Seconds left before the reserve for the end of the solve.

        Returns
        -------
        float
            ``inf`` without a limit; negative once the reserve is being spent.
        """
        return self.limit - self.reserve - self.elapsed()

    def expected(self, kind: str, default: float = 0.0) -> float:
        """The longest time work of ``kind`` has taken so far [s].

        Parameters
        ----------
        kind : str
            The name the work was measured under (see :meth:`measure`).
        default : float
            The estimate [s] before any such work was measured.

        Returns
        -------
        float
        """
        return self.longest.get(kind, default)

    def allows(self, seconds: float) -> bool:
        """Whether the time left beyond the reserve holds ``seconds`` more work.

        Parameters
        ----------
        seconds : float
            The work's expected duration [s] (see :meth:`expected`).

        Returns
        -------
        bool
            Always True without a limit.
        """
        return not self.finite or self.left() > seconds

    @contextlib.contextmanager
    def measure(self, kind: str) -> Iterator[None]:
        """Time the block as work of ``kind`` and keep the longest such duration.

        Parameters
        ----------
        kind : str
            A name for the kind of work, e.g. ``"linearisation"``.

        Yields
        ------
        None
        """
        began = time.perf_counter()
        yield
        self.record(kind, time.perf_counter() - began)

    def record(self, kind: str, seconds: float) -> None:
        """Keep ``seconds`` as the longest duration of ``kind`` if it is longer than the longest so far.

        Parameters
        ----------
        kind : str
            A name for the kind of work, e.g. ``"linearisation"``.
        seconds : float
            How long one piece of that work took [s].
        """
        self.longest[kind] = max(self.longest.get(kind, 0.0), seconds)

    @contextlib.contextmanager
    def provide_for_end(self) -> Iterator[None]:
        """Time the block, the same work as the solve's end, and hold back :data:`RESERVE_FACTOR` times it.

        Yields
        ------
        None
        """
        with self.measure("end"):
            yield
        self.reserve = RESERVE_FACTOR * self.expected("end")
