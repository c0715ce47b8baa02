"""What a saved :class:`~seqcvx.Result` keeps of its :class:`~seqcvx.Problem`: the data, not the code."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..problem.problem import Problem
from .archive import is_data

__all__ = ["SavedProblem"]


@dataclass(frozen=True, repr=False)
class SavedProblem:
    """The data of a :class:`~seqcvx.Problem` (names, units, bounds, scales, the grid), without its code.

    A result saved with :meth:`~seqcvx.Result.save` and read back with :func:`~seqcvx.load_result`
    has one as its ``problem``: each attribute of the original problem that is plain data is an
    attribute here too (``state_names``, ``x_bounds``, ``N``, ``horizon``, ``x0``, ``x_scale``, ...,
    and :attr:`t`, :attr:`dt`, :meth:`interval_lengths`), so the result's figures and summaries work.  The dynamics, the
    objective, the constraints and the methods that evaluate them are not kept: asking for one raises
    an AttributeError saying so (to simulate or solve again, build the Problem again).  The grid's
    :attr:`t`, :attr:`dt` and :meth:`node_times` are the Problem's own.

    Attributes
    ----------
    data : dict
        The problem's data attributes by name.
    """

    data: dict[str, Any]

    t = Problem.t
    dt = Problem.dt
    node_times = Problem.node_times
    interval_lengths = Problem.interval_lengths
    _fixed_horizon = Problem._fixed_horizon

    @classmethod
    def of(cls, problem: Problem | SavedProblem) -> SavedProblem:
        """The data of ``problem``: its public attributes, other than None, that
        :func:`seqcvx.results.archive.write_archive` can store (not the functions, nor the ``jacobians`` or
        ``constraints`` a problem was built without).

        Parameters
        ----------
        problem : Problem or SavedProblem
            A problem (a SavedProblem is returned as it is).

        Returns
        -------
        SavedProblem
        """
        if isinstance(problem, cls):
            return problem
        return cls({name: value for name, value in vars(problem).items()
                    if not name.startswith("_") and value is not None and is_data(value)})

    def not_a_problem(self) -> str:
        """Why this cannot be simulated or solved, and what to do instead: the message
        :func:`seqcvx.transcription.simulate.check_problem` gives when one is passed as a problem.

        Returns
        -------
        str
        """
        built_in = f"seqcvx.electric_car({self.data['N']})" if "N" in self.data else "seqcvx.electric_car(N)"
        return (f"this is a SavedProblem, the data of the problem {self.data.get('name', '?')!r} read back with "
                f"seqcvx.load_result (names, units, bounds, scales, the grid), not its code: it has no dynamics to "
                f"simulate and no objective to solve.  Build the problem again with the code that made it (e.g. "
                f"{built_in} for the electric car, or your own seqcvx.Problem(...)) and pass the loaded result's "
                f"controls: seqcvx.simulate(problem, result.u, final_time=result.final_time, "
                f"parameters=result.parameters), or seqcvx.solve(problem, initial_guess=result) to start from it.")

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name == "data":  # copy and pickle probe dunders before 'data' exists
            raise AttributeError(name)
        try:
            return self.data[name]
        except KeyError:
            raise AttributeError(
                f"'{name}' is not available: this problem comes from a saved result, which keeps the problem's "
                f"data ({', '.join(sorted(self.data))}) but not its code (dynamics, Jacobians, objective, "
                f"constraints); build the Problem again to simulate or solve it."
            ) from None

    def __repr__(self) -> str:
        sizes = ("n_x", "n_u", "N", "horizon")
        fields = ", ".join(f"{name}={self.data[name]!r}" for name in sizes if name in self.data)
        return f"SavedProblem({self.data.get('name', '?')!r}, {fields})"
