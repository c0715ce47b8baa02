"""seqcvx: nonlinear optimal control by successive convexification, verified by re-simulation."""

from .errors import ConstraintError, DynamicsError, ProblemDefinitionError, SolverUnavailableError
from .iteration.derivative_check import check_derivatives
from .iteration.solve import solve
from .models import brachistochrone, double_integrator, electric_car, seed_pulse, van_der_pol
from .problem.problem import Problem
from .results.result import Iterate, Result, Status
from .results.result_file import load_result
from .sweeps.sweep import sweep
from .sweeps.table import SweepRow, SweepTable
from .transcription.simulate import Simulation, simulate

__all__ = [
    "Problem", "solve", "simulate", "check_derivatives", "Result", "Status", "Iterate", "Simulation", "load_result",
    "sweep", "SweepTable", "SweepRow",
    "electric_car", "seed_pulse", "van_der_pol", "double_integrator", "brachistochrone",
    "ProblemDefinitionError", "DynamicsError", "ConstraintError", "SolverUnavailableError",
]
__version__ = "0.1.0"
