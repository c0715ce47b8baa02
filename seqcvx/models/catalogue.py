"""The catalogue of ready-made problems: one entry per builder of :mod:`seqcvx.models` that returns a
:class:`~seqcvx.Problem`, for ``seqcvx list`` and ``seqcvx solve NAME``.

It imports nothing heavy (no cvxpy, not even :mod:`dataclasses`): listing the problems is instant;
:meth:`CatalogueEntry.builder` imports the builder's module when a problem is to be built.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

if TYPE_CHECKING:
    from ..problem.problem import Problem

__all__ = ["CatalogueEntry", "CATALOGUE"]


class CatalogueEntry(NamedTuple):
    """A ready-made problem: its builder's name, what it is and its default size.

    Attributes
    ----------
    name : str
        The builder's name in :mod:`seqcvx.models` (``"robot_arm"``), which ``seqcvx solve`` takes.
    summary : str
        What the problem is, in one line.
    N : int
        The default number of intervals (the builder's default ``N``).
    n_x : int
        The number of states.
    n_u : int
        The number of controls.
    """

    name: str
    summary: str
    N: int
    n_x: int
    n_u: int

    def builder(self) -> Callable[..., Problem]:
        """The builder: the function of :mod:`seqcvx.models` named :attr:`name` (its module is imported now).

        Returns
        -------
        callable
            ``builder(N=..., **options)`` returns the :class:`~seqcvx.Problem`.
        """
        return getattr(importlib.import_module("seqcvx.models"), self.name)

    @property
    def size(self) -> str:
        """The default size in words: ``"N = 100, 4 states, 1 control"``."""
        return f"N = {self.N}, {_count(self.n_x, 'state')}, {_count(self.n_u, 'control')}"


def _count(number: int, noun: str) -> str:
    return f"{number} {noun}" + ("" if number == 1 else "s")


#: The ready-made problems in the order ``seqcvx list`` prints them, by builder name.
CATALOGUE: dict[str, CatalogueEntry] = {entry.name: entry for entry in (
    CatalogueEntry("electric_car", "the electric car: least battery energy over 100 m in 10 s (the flagship)",
                   100, 4, 1),
    CatalogueEntry("van_der_pol", "the Van der Pol oscillator regulated to the origin with a bounded force", 50, 2, 1),
    CatalogueEntry("double_integrator", "least-energy rest-to-rest double integrator (known optimum)", 20, 2, 1),
    CatalogueEntry("min_time_double_integrator", "least-time rest-to-rest double integrator, |a| <= 1, free final "
                                                 "time (known optimum)", 20, 2, 1),
    CatalogueEntry("double_integrator_feasibility", "a double integrator to rest 1 m away in 3 s, |a| <= 1: "
                                                    "feasibility only", 20, 2, 1),
    CatalogueEntry("brachistochrone", "the brachistochrone: least descent time, free final time (known optimum)",
                   40, 3, 1),
    CatalogueEntry("robot_arm", "COPS 3.0 robot arm: move a telescoping, rotating arm in least time", 100, 6, 3),
    CatalogueEntry("particle_steering", "COPS 3.0 particle steering: reach a height and a velocity in least time",
                   100, 4, 1),
    CatalogueEntry("goddard_rocket", "COPS 3.0 Goddard rocket: the greatest altitude of a vertical ascent",
                   100, 3, 1),
    CatalogueEntry("catalyst_mixing", "COPS 3.0 catalyst mixing: the mix of two catalysts that yields most product",
                   100, 2, 1),
    CatalogueEntry("pendulum_swing_up", "the pendulum swing-up from hanging to upright with least torque effort",
                   100, 2, 1),
    CatalogueEntry("obstacle_free_unicycle", "a unicycle 10 m ahead in 12 s with least turning, no obstacles",
                   50, 3, 1),
    CatalogueEntry("unicycle_keep_out", "a unicycle 10 m ahead in 12 s with least turning, around two keep-out "
                                        "zones", 50, 3, 1),
    CatalogueEntry("rocket_landing", "a rocket's powered descent on Mars on the least fuel, thrust between two "
                                     "bounds", 50, 7, 3),
)}

