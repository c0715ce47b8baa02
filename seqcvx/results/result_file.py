"""Read back a :class:`~seqcvx.Result` written by :meth:`Result.save <seqcvx.Result.save>`."""

from __future__ import annotations

import os

from ..transcription.simulate import Simulation
from .archive import read_archive
from .result import Iterate, Result, Status
from .saved_problem import SavedProblem

__all__ = ["RESULT_TYPES", "load_result"]

#: The classes a saved result is made of (a new dataclass or enum in a Result's fields is added here).
RESULT_TYPES: tuple[type, ...] = (Result, Status, Iterate, Simulation, SavedProblem)


def load_result(path: str | os.PathLike) -> Result:
    """The :class:`~seqcvx.Result` saved in ``path`` by :meth:`Result.save <seqcvx.Result.save>`.

    Arrays, history, status, message and the re-simulation come back as they were saved.  The
    problem comes back as its data only (a :class:`~seqcvx.results.saved_problem.SavedProblem`): the result's
    figures work, but what needs the dynamics or the objective raises an AttributeError saying so.

    Parameters
    ----------
    path : str or path-like
        A ``.npz`` file written by :meth:`Result.save <seqcvx.Result.save>`.

    Returns
    -------
    Result

    Raises
    ------
    ValueError
        If the file is not a saved seqcvx result.
    """
    result = read_archive(path, RESULT_TYPES)
    if not isinstance(result, Result):
        raise ValueError(f"{os.fspath(path)!r} holds a {type(result).__name__}, not a seqcvx Result.")
    return result
