"""Which back-end a ``solver`` name stands for: the names accepted, the automatic choice, the construction."""

from __future__ import annotations

import functools
from collections.abc import Iterable
from dataclasses import dataclass

from ..errors import SolverUnavailableError
from .clarabel_backend import ClarabelBackend
from .cvxpy_backend import CvxpyBackend
from .osqp_backend import OSQPBackend
from .piqp_backend import PIQPBackend
from .program import QP_CONES

__all__ = ["AUTO", "UNRELIABLE", "SolverChoice", "available_solvers", "choose_solver", "make_backend"]

#: The name that lets seqcvx pick the fastest verified back-end for the program's cones.
AUTO = "auto"

#: Every cone kind a :class:`~seqcvx.backends.ConicProgram` may hold.
_ALL_CONES = frozenset({"zero", "nonneg", "soc", "exp", "psd", "pow"})

#: The cone kinds :class:`~seqcvx.backends.cvxpy_backend.CvxpyBackend` hands to a cvxpy solver.
_CVXPY_CONES = frozenset({"zero", "nonneg", "soc"})

#: cvxpy solvers that take the subproblems' class on paper but fail on the project's own subproblems, with what
#: was measured; they are not offered (``tests/test_cli_solvers.py`` checks that each still fails so).
UNRELIABLE = {
    "highs": "its active-set QP solver fails on the electric car's first subproblem at N = 100 (it claims "
             "optimality with primal infeasibilities up to 4.9e-5 and ends 'Solve error') where PIQP, Clarabel "
             "and OSQP solve it",
}

#: The native back-ends: name -> (module that must import, class, the cone kinds it takes).
_NATIVE = {"piqp": ("piqp", PIQPBackend, QP_CONES), "clarabel": ("clarabel", ClarabelBackend, _ALL_CONES),
           "osqp": ("osqp", OSQPBackend, QP_CONES)}


def _importable(module: str) -> bool:
    try:
        __import__(module)
    except ImportError:
        return False
    return True


def _cvxpy_cones(solver: str) -> frozenset[str]:
    """The cone kinds the cvxpy solver named ``solver`` (cvxpy's upper-case name) can take under the
    subproblems' quadratic objective: a QP solver those of a QP; a cone solver with second-order cones
    (into which cvxpy turns a quadratic objective) those of its cones the cvxpy back-end hands it; a
    linear-programming solver (``"SCIPY"``, HiGHS's LP interface) none."""
    from cvxpy.constraints import SOC
    from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC, SOLVER_MAP_QP

    kinds = set(QP_CONES) if solver in SOLVER_MAP_QP else set()
    conic = SOLVER_MAP_CONIC.get(solver)
    if conic is not None and SOC in conic.SUPPORTED_CONSTRAINTS:
        kinds |= _CVXPY_CONES
    return frozenset(kinds)


@functools.cache
def _installed() -> dict[str, frozenset[str]]:
    """The installed back-ends that can solve a QP and the cone kinds each takes, found once per process
    (asking cvxpy takes milliseconds)."""
    import cvxpy as cp

    native = {name: cones for name, (module, _, cones) in _NATIVE.items() if _importable(module)}
    others = {name.lower(): _cvxpy_cones(name) for name in cp.installed_solvers()
              if name.lower() not in _NATIVE and name.lower() not in UNRELIABLE}
    return {AUTO: _ALL_CONES, **native, **{name: others[name] for name in sorted(others) if QP_CONES <= others[name]}}


def available_solvers(cones: Iterable[str] = QP_CONES) -> list[str]:
    """Names accepted by the ``solver`` argument of :func:`~seqcvx.solve` for subproblems with the cone kinds ``cones``.

    A solver is offered when it can take the subproblems' class: a quadratic objective under linear
    constraints (a QP), with the other cones the user's constraints need.

    Parameters
    ----------
    cones : iterable of str
        The cone kinds the subproblems need (``"zero"``, ``"nonneg"``, ``"soc"``, ...); the zero and
        non-negative cones of every subproblem are added.  The default is a QP's.

    Returns
    -------
    list of str
        ``"auto"`` (PIQP when the subproblems are QPs, Clarabel when the constraints need
        other cones; see :func:`choose_solver`), the native back-ends that import and take the
        cones (``"piqp"``, ``"clarabel"``, ``"osqp"``; only Clarabel takes other cones than a
        QP's), then, sorted and in lower case, every other installed cvxpy solver that takes a
        quadratic objective and the cones: its cone solvers with second-order cones (``"scs"``),
        its QP solvers for a QP; never a linear-programming solver (``"scipy"``), nor one of
        :data:`UNRELIABLE` (``"highs"``: measured to fail on the subproblems).
    """
    needed = QP_CONES | set(cones)
    return [name for name, kinds in _installed().items() if needed <= kinds]


@dataclass(frozen=True)
class SolverChoice:
    """The back-end a ``solver`` name stands for on a program.

    Attributes
    ----------
    name : str
        The back-end's name, in lower case (never ``"auto"``).
    reason : str
        Why ``"auto"`` chose it (empty when the user named it).
    fallback : str
        The back-end that takes a subproblem this one returns unsolved at its iteration limit or with a numerical
        error (``"auto"``'s PIQP: Clarabel); empty for none (a solver the user named is used alone).
    """

    name: str
    reason: str = ""
    fallback: str = ""

    @property
    def label(self) -> str:
        """The name, with the reason in parentheses when there is one (for the log)."""
        return f"{self.name} ({self.reason})" if self.reason else self.name


def choose_solver(name: str, cones: Iterable[str] = QP_CONES) -> SolverChoice:
    """The back-end ``name`` stands for on programs with the cone kinds ``cones``.

    Parameters
    ----------
    name : str
        Solver name, case-insensitive; one of :func:`available_solvers` of ``cones``.
    cones : iterable of str
        The cone kinds the programs need (``"zero"``, ``"nonneg"``, ``"soc"``, ...); the
        default is a QP's.

    Returns
    -------
    SolverChoice
        ``name`` itself in lower case; for ``"auto"``, PIQP when every cone is a zero or
        non-negative one (a QP: PIQP is the fastest native back-end that solves it to the
        interior-point tolerances), Clarabel its fallback for a subproblem it does not solve, else
        Clarabel (the one that handles every cone).

    Raises
    ------
    SolverUnavailableError
        If ``name`` is not a string, not an installed solver, or one that cannot take ``cones``
        (the message lists those that can).
    """
    if not isinstance(name, str):
        raise SolverUnavailableError(f"'solver' must be a string, got {name!r}.")
    key, cones = name.lower(), set(cones)
    available = available_solvers(cones)
    installed = _installed()
    if key in UNRELIABLE:
        raise SolverUnavailableError(f"solver {name!r} is not offered: {UNRELIABLE[key]}; use one of {available}.")
    if key not in installed:
        raise SolverUnavailableError(f"'solver' must be one of the installed solvers {available} (those that can "
                                     f"solve these subproblems), got {name!r}.")
    if key not in available:
        kinds = installed[key]
        handles = "only linear constraints" if kinds == QP_CONES else \
            f"only {', '.join(sorted(kinds - QP_CONES))} cones besides linear constraints"
        raise SolverUnavailableError(f"solver {name!r} handles {handles}, but the constraints need "
                                     f"{sorted(cones - kinds)} cones; use solver='clarabel' (the solvers that "
                                     f"take them: {available}).")
    if key != AUTO:
        return SolverChoice(key)
    others = sorted(cones - QP_CONES)
    if others:
        return SolverChoice("clarabel", f"auto: the constraints need {', '.join(others)} cones")
    if "piqp" in available:
        return SolverChoice("piqp", "auto: the subproblems are QPs", fallback="clarabel" if "clarabel" in available
                            else "")
    return SolverChoice("clarabel", "auto: the subproblems are QPs, piqp is not installed")


def make_backend(name: str) -> PIQPBackend | ClarabelBackend | OSQPBackend | CvxpyBackend:
    """The back-end for solver ``name``.

    Parameters
    ----------
    name : str
        Solver name, case-insensitive; one of :func:`available_solvers` (``"auto"`` stands
        for the choice on a QP; see :func:`choose_solver` for programs with other cones).

    Returns
    -------
    PIQPBackend or ClarabelBackend or OSQPBackend or CvxpyBackend
        A new back-end, with a ``name`` and a ``solve(program, *, accuracy, time_limit)``
        method returning a :class:`~seqcvx.backends.BackendSolution`.

    Raises
    ------
    SolverUnavailableError
        If ``name`` is not a string or not an available solver (the message lists those that are).
    """
    key = choose_solver(name).name
    if key in _NATIVE:
        return _NATIVE[key][1]()
    return CvxpyBackend(key)
