"""seqcvx: nonlinear optimal control by successive convexification, verified by re-simulation.

The public names are imported on first use (PEP 562), so that ``import seqcvx`` (and the command
line's ``seqcvx --help``) does not load cvxpy until a name that needs it is asked for.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .errors import ConstraintError, DynamicsError, ProblemDefinitionError, SolverUnavailableError, TracingError
    from .iteration.derivative_check import check_derivatives
    from .iteration.solve import solve
    from .models import brachistochrone, double_integrator, electric_car, seed_pulse, van_der_pol
    from .problem.phases import Phases
    from .problem.problem import Problem
    from .refinement.refine import Refinement, refine
    from .results.result import Iterate, Result, Status
    from .results.result_file import load_result
    from .sweeps.sweep import sweep
    from .sweeps.table import SweepRow, SweepTable
    from .transcription.simulate import Simulation, simulate

__all__ = [
    "Problem", "Phases", "solve", "simulate", "check_derivatives", "Result", "Status", "Iterate", "Simulation",
    "load_result", "sweep", "SweepTable", "SweepRow", "refine", "Refinement",
    "electric_car", "seed_pulse", "van_der_pol", "double_integrator", "brachistochrone",
    "ProblemDefinitionError", "DynamicsError", "ConstraintError", "SolverUnavailableError", "TracingError",
]
__version__ = "0.1.0"

#: The module (relative to this package) that defines each public name.
_SOURCES = {
    "Problem": ".problem.problem", "Phases": ".problem.phases", "solve": ".iteration.solve",
    "simulate": ".transcription.simulate",
    "check_derivatives": ".iteration.derivative_check", "Result": ".results.result", "Status": ".results.result",
    "Iterate": ".results.result", "Simulation": ".transcription.simulate", "load_result": ".results.result_file",
    "sweep": ".sweeps.sweep", "SweepTable": ".sweeps.table", "SweepRow": ".sweeps.table",
    "refine": ".refinement.refine", "Refinement": ".refinement.refine",
    "electric_car": ".models", "seed_pulse": ".models", "van_der_pol": ".models", "double_integrator": ".models",
    "brachistochrone": ".models",
    "ProblemDefinitionError": ".errors", "DynamicsError": ".errors", "ConstraintError": ".errors",
    "SolverUnavailableError": ".errors", "TracingError": ".errors",
}


def __getattr__(name: str) -> Any:
    """The public name ``name``, imported from its module on first use and kept here afterwards."""
    if name not in _SOURCES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_SOURCES[name], __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The module's names, the public ones not imported yet included."""
    return sorted(set(globals()) | set(__all__))
