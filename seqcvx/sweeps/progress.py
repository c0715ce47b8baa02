"""A text progress bar for :func:`~seqcvx.sweep` (``progress=True``, and ``seqcvx sweep``)."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from .table import SweepRow

__all__ = ["ProgressBar"]


class ProgressBar:
    """One line of text, ``sweep [#####.....] 12/29 points, 3 not solved, 4.1 s``, redrawn after each point.

    On a terminal the line is redrawn in place; into a file or a pipe a line is written
    at every tenth of the points and at the end.

    Parameters
    ----------
    stream : TextIO
        Where to write (standard error, say).
    width : int
        Characters of the bar itself.
    """

    def __init__(self, stream: TextIO, *, width: int = 30) -> None:
        self.stream, self.width = stream, width
        self.start = time.perf_counter()
        self.failed = 0
        self.tenths = -1
        self.in_place = bool(getattr(stream, "isatty", lambda: False)())

    def __call__(self, row: SweepRow, done: int, total: int) -> None:
        self.failed += not row.success
        tenths = 10 * done // total
        if not self.in_place and tenths == self.tenths and done < total:
            return
        self.tenths = tenths
        filled = self.width * done // total
        line = (f"sweep [{'#' * filled}{'.' * (self.width - filled)}] {done}/{total} points, "
                f"{self.failed} not solved, {time.perf_counter() - self.start:.1f} s")
        end = "\n" if done == total or not self.in_place else ""
        self.stream.write(("\r" if self.in_place else "") + line + end)
        self.stream.flush()
