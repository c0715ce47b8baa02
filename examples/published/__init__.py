"""The published set: problems written from published sources that seqcvx was not developed on (issue 18).

One module per problem, each with its :class:`~published.common.Case` (``CASE``): a seqcvx
:class:`~seqcvx.Problem`, CasADi + IPOPT's NLP on the same transcription, the source and, where one exists, the
published value.  :data:`VALIDATION` is a random third of them, drawn once before anything was tuned
(``sorted(random.Random(18).sample(sorted(NAMES), len(NAMES) // 3))``) and fixed: the held-out part, looked at
only to accept or reject a change made on the development part (:data:`DEVELOPMENT`).  The last three problems
of :data:`NAMES` came with issue 20 (nonlinear boundary conditions, several phases), after the draw, and are
development.

Import with ``examples/`` on ``sys.path``: ``import published; published.cases("validation")``.
"""

from __future__ import annotations

import importlib

from .common import Case

__all__ = ["NAMES", "VALIDATION", "DEVELOPMENT", "PARTS", "case", "cases", "part_of"]

#: Every problem of the set, by module name.
NAMES = ("alp_rider", "beam", "bioreactor", "bryson_denham", "cart_pendulum", "cart_pole",
         "dielectrophoretic_particle", "double_oscillator", "ducted_fan", "electrical_vehicle", "hang_glider",
         "hanging_chain", "hypersensitive", "insurance", "jackson", "moonlander", "orbit_raising",
         "planar_quadrotor", "quadrotor_ocp", "robbins", "space_shuttle", "ssto", "vanderpol_ocp", "zermelo",
         "orbit_raising_circular", "attitude_slew", "two_burn_orbit_raise")
#: The held-out third (seed 18) of the first 24, fixed before any tuning.
VALIDATION = ("bryson_denham", "cart_pole", "dielectrophoretic_particle", "double_oscillator", "hang_glider",
              "jackson", "moonlander", "ssto")
#: The part tuned on.
DEVELOPMENT = tuple(name for name in NAMES if name not in VALIDATION)
#: The parts by name.
PARTS = {"development": DEVELOPMENT, "validation": VALIDATION}


def part_of(name: str) -> str:
    """``"validation"`` or ``"development"``: the part the problem ``name`` belongs to."""
    if name not in NAMES:
        raise ValueError(f"'name' must be one of the published set {NAMES}, got {name!r}.")
    return "validation" if name in VALIDATION else "development"


def case(name: str) -> Case:
    """The :class:`Case` of the problem ``name`` (its module is imported now)."""
    part_of(name)
    return importlib.import_module(f"{__name__}.{name}").CASE


def cases(part: str | None = None) -> list[Case]:
    """The cases of ``part`` (``"development"``, ``"validation"``; None: all), in :data:`NAMES` order."""
    if part is not None and part not in PARTS:
        raise ValueError(f"'part' must be one of {tuple(PARTS)} or None, got {part!r}.")
    return [case(name) for name in (NAMES if part is None else PARTS[part])]
