"""Convex-solver back-ends: one small adapter per solver, each with a ``STATUS_MAP``.

A back-end receives the subproblem as a conic program in Clarabel's form

    minimise ½ zᵀ P z + qᵀ z   subject to   A z + s = b,  s ∈ K,

with ``K`` a product of cones listed in row order (``("zero", m)``,
``("nonneg", m)``, ``("soc", m)``, ...).  The sparsity patterns of ``P``
(upper triangle) and ``A`` never change between iterations, so the native
back-ends keep their workspace and only update values:

``"clarabel"``
    Clarabel's interior-point solver, data updated in place.
``"osqp"``
    OSQP (ADMM) with its workspace kept, primal and dual warm start from the
    previous subproblem, solution polishing, and tolerances tied to the
    reference's defect (loose far from feasibility, tight near convergence).
any other name
    An installed cvxpy solver (``"scs"``, ``"highs"``, ...), given the same
    program through cvxpy each iteration: slower, for comparisons.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from .errors import SolverUnavailableError

__all__ = ["ConicProgram", "BackendSolution", "available_solvers", "make_backend"]

#: Normalised statuses every back-end reports.
OPTIMAL, INACCURATE = "optimal", "optimal_inaccurate"
SOLVED = (OPTIMAL, INACCURATE)


@dataclass
class ConicProgram:
    """Numerical data of one subproblem (shapes: n variables, m rows).

    Attributes
    ----------
    P : scipy.sparse.csc_array, shape (n, n)
        Upper triangle of the quadratic cost.
    q : ndarray, shape (n,)
        Linear cost.
    A : scipy.sparse.csc_array, shape (m, n)
        Constraint matrix.
    b : ndarray, shape (m,)
        Constraint right-hand side: ``A z + s = b`` with ``s`` in the cones.
    cones : list of (str, int)
        Cone kinds (``"zero"``, ``"nonneg"``, ``"soc"``, ``"exp"``, ``"psd"``, ``"pow"``) and
        sizes, in row order; ``"pow"`` entries carry their exponent as a third item.
    """

    P: sp.csc_array
    q: np.ndarray
    A: sp.csc_array
    b: np.ndarray
    cones: list[tuple[Any, ...]]

    @property
    def is_qp(self) -> bool:
        """True when every cone is a zero or non-negative cone (a QP)."""
        return all(kind in ("zero", "nonneg") for kind, *_ in self.cones)


@dataclass(frozen=True)
class BackendSolution:
    """What a back-end returns for one :class:`ConicProgram`.

    Attributes
    ----------
    status : str
        Normalised status: ``"optimal"``, ``"optimal_inaccurate"``, ``"infeasible"``,
        ``"unbounded"``, ``"max_iterations"``, ... or ``"error: <solver's status>"``.
    z : ndarray, shape (n,) or None
        Primal solution; None unless the status is ``"optimal"`` or ``"optimal_inaccurate"``.
    solver_time : float
        Time in the back-end's setup or data update and solve [s].
    y : ndarray, shape (m,) or None
        Dual variables of the rows of ``A`` (None when not solved, or from a back-end that
        does not report them).
    """

    status: str
    z: np.ndarray | None
    solver_time: float
    y: np.ndarray | None = None


class ClarabelBackend:
    """Clarabel through its native interface, the solver object kept between iterations."""

    name = "clarabel"
    STATUS_MAP = {
        "Solved": OPTIMAL,
        "AlmostSolved": INACCURATE,
        "PrimalInfeasible": "infeasible",
        "AlmostPrimalInfeasible": "infeasible",
        "DualInfeasible": "unbounded",
        "AlmostDualInfeasible": "unbounded",
        "MaxIterations": "max_iterations",
        "MaxTime": "time_limit",
        "NumericalError": "numerical_error",
        "InsufficientProgress": "insufficient_progress",
    }

    def __init__(self) -> None:
        import clarabel

        self._clarabel = clarabel
        self._solver: Any = None

    def _cones(self, program: ConicProgram) -> list[Any]:
        c = self._clarabel
        out = []
        for kind, size, *extra in program.cones:
            if kind == "zero":
                out.append(c.ZeroConeT(size))
            elif kind == "nonneg":
                out.append(c.NonnegativeConeT(size))
            elif kind == "soc":
                out.append(c.SecondOrderConeT(size))
            elif kind == "exp":
                out.extend(c.ExponentialConeT() for _ in range(size // 3))
            elif kind == "psd":
                out.append(c.PSDTriangleConeT(size))
            elif kind == "pow":
                out.append(c.PowerConeT(extra[0]))
        return out

    def solve(self, program: ConicProgram, *, accuracy: float, time_limit: float = math.inf) -> BackendSolution:
        """Solve ``program`` to Clarabel's default tolerances (1e-8); ``accuracy`` is not needed.

        The time reported includes Clarabel's data update (its re-equilibration of the program).
        ``time_limit`` [s] bounds the solve (status ``"time_limit"`` when reached).
        """
        start = time.perf_counter()
        if self._solver is None:
            settings = self._clarabel.DefaultSettings()
            settings.verbose = False
            settings.presolve_enable = False  # required for in-place data updates
            settings.time_limit = time_limit
            self._solver = self._clarabel.DefaultSolver(
                program.P, program.q, program.A, program.b, self._cones(program), settings)
        else:
            self._solver.update(P=program.P.data, q=program.q, A=program.A.data, b=program.b)
            settings = self._solver.get_settings()
            if settings.time_limit != time_limit:
                settings.time_limit = time_limit
                self._solver.update(settings=settings)
        solution = self._solver.solve()
        elapsed = time.perf_counter() - start
        status = self.STATUS_MAP.get(str(solution.status), f"error: {solution.status}")
        if status not in SOLVED:
            return BackendSolution(status, None, elapsed)
        return BackendSolution(status, np.asarray(solution.x), elapsed, np.asarray(solution.z))


def _int32(matrix: sp.csc_array) -> sp.csc_matrix:
    """A CSC copy with 32-bit indices, as OSQP requires."""
    return sp.csc_matrix((matrix.data, matrix.indices.astype(np.int32), matrix.indptr.astype(np.int32)),
                         shape=matrix.shape)


class OSQPBackend:
    """OSQP through its native interface: factorisation kept, warm-started, polished."""

    name = "osqp"
    STATUS_MAP = {
        "solved": OPTIMAL,
        "solved inaccurate": INACCURATE,
        "primal infeasible": "infeasible",
        "primal infeasible inaccurate": "infeasible",
        "dual infeasible": "unbounded",
        "dual infeasible inaccurate": "unbounded",
        "maximum iterations reached": "max_iterations",
        "run time limit reached": "time_limit",
        "problem non convex": "numerical_error",
        "interrupted": "interrupted",
    }
    # A fixed rho-adaptation interval: OSQP's default (0) times its own setup to choose one, which
    # makes the iteration depend on the machine's load (not deterministic) and, on long horizons,
    # adapts rho far too rarely (measured at N = 1000: 3.5x the ADMM iterations of 100).
    SETTINGS = dict(verbose=False, rho=10.0, polishing=True,
                    polish_refine_iter=10, max_iter=20_000, adaptive_rho=True, adaptive_rho_interval=100,
                    scaling=10, warm_starting=True, check_termination=25)
    #: ADMM's tolerance is never set below this: polishing then recovers the exact solution.
    LOOSEST = 1e-5
    #: OSQP's own value for "no time limit" [s].
    NO_TIME_LIMIT = 1e10

    def __init__(self) -> None:
        import osqp

        self._osqp = osqp
        self._solver: Any = None
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    @staticmethod
    def _limits(program: ConicProgram) -> tuple[np.ndarray, np.ndarray]:
        lower = np.full(program.b.size, -np.inf)
        row = 0
        for kind, size, *_ in program.cones:
            if kind == "zero":
                lower[row : row + size] = program.b[row : row + size]
            row += size
        return lower, program.b

    def solve(self, program: ConicProgram, *, accuracy: float, time_limit: float = math.inf) -> BackendSolution:
        """Solve ``program`` to absolute and relative tolerance ``accuracy`` within ``time_limit`` [s].

        ADMM runs to ``max(accuracy, LOOSEST)`` and polishing (a solve of the KKT system on
        the identified active set) makes the solution exact; if polishing fails, ADMM goes on,
        warm-started, to ``accuracy``.  The time reported includes OSQP's setup or data
        update, as for Clarabel.
        """
        if not program.is_qp:
            kinds = sorted({kind for kind, *_ in program.cones} - {"zero", "nonneg"})
            raise SolverUnavailableError(
                f"solver 'osqp' handles only linear constraints, but the constraints need {kinds} "
                "cones; use solver='clarabel'.")
        lower, upper = self._limits(program)
        start = time.perf_counter()
        eps = max(accuracy, self.LOOSEST)
        limit = min(time_limit, self.NO_TIME_LIMIT)
        if self._solver is None:
            self._solver = self._osqp.OSQP()
            self._solver.setup(_int32(program.P), program.q, _int32(program.A), lower, upper,
                               eps_abs=eps, eps_rel=eps, time_limit=limit, **self.SETTINGS)
        else:
            self._solver.update(q=program.q, l=lower, u=upper, Px=program.P.data, Ax=program.A.data)
            self._solver.update_settings(eps_abs=eps, eps_rel=eps, time_limit=limit)
            if self._last is not None:
                self._solver.warm_start(x=self._last[0], y=self._last[1])
        result = self._solver.solve(raise_error=False)
        if eps > accuracy and result.info.status_polish != 1 and result.info.status == "solved":
            # Polishing did not find the active set: continue ADMM to the accuracy asked for.
            self._solver.update_settings(eps_abs=accuracy, eps_rel=accuracy)
            self._solver.warm_start(x=result.x, y=result.y)
            result = self._solver.solve(raise_error=False)
        status = self.STATUS_MAP.get(result.info.status, f"error: {result.info.status}")
        elapsed = time.perf_counter() - start
        if status not in SOLVED:
            return BackendSolution(status, None, elapsed)
        self._last = (result.x.copy(), result.y.copy())
        return BackendSolution(status, result.x, elapsed, self._last[1])


class CvxpyBackend:
    """Any other installed cvxpy solver, given the numeric program through cvxpy each time."""

    def __init__(self, name: str) -> None:
        import cvxpy as cp

        self._cp = cp
        self.name = name
        self._solver_name = name.upper()

    def solve(self, program: ConicProgram, *, accuracy: float, time_limit: float = math.inf) -> BackendSolution:
        """Solve ``program`` with the cvxpy solver at its default tolerances (``accuracy`` and
        ``time_limit`` unused: solvers name these options differently; the loop checks the time
        between subproblems)."""
        cp = self._cp
        z = cp.Variable(program.q.size)
        P = program.P + program.P.T - sp.diags(program.P.diagonal())
        constraints, row = [], 0
        for kind, size, *_ in program.cones:
            rows = slice(row, row + size)
            residual = program.b[rows] - program.A[rows] @ z
            if kind == "zero":
                constraints.append(residual == 0)
            elif kind == "nonneg":
                constraints.append(residual >= 0)
            elif kind == "soc":
                constraints.append(cp.SOC(residual[0], residual[1:]))
            else:
                raise SolverUnavailableError(
                    f"solver {self.name!r} via cvxpy supports zero, nonneg and soc cones, not {kind!r}; "
                    "use solver='clarabel'.")
            row += size
        objective = 0.5 * cp.quad_form(z, sp.csc_array(P), assume_PSD=True) + program.q @ z
        problem = cp.Problem(cp.Minimize(objective), constraints)
        start = time.perf_counter()
        try:
            problem.solve(solver=self._solver_name)
        except cp.error.SolverError as exc:
            return BackendSolution(f"error: {exc}", None, time.perf_counter() - start)
        elapsed = time.perf_counter() - start
        status = {cp.OPTIMAL: OPTIMAL, cp.OPTIMAL_INACCURATE: INACCURATE, cp.INFEASIBLE: "infeasible",
                  cp.UNBOUNDED: "unbounded"}.get(problem.status, f"error: {problem.status}")
        if status not in SOLVED:
            return BackendSolution(status, None, elapsed)
        return BackendSolution(status, np.asarray(z.value), elapsed)


_NATIVE = {"clarabel": ("clarabel", ClarabelBackend), "osqp": ("osqp", OSQPBackend)}


def _importable(module: str) -> bool:
    try:
        __import__(module)
    except ImportError:
        return False
    return True


def available_solvers() -> list[str]:
    """Names accepted by the ``solver`` argument of :func:`~seqcvx.solve`.

    Returns
    -------
    list of str
        The native back-ends that import (``"clarabel"``, ``"osqp"``), then every
        other installed cvxpy solver that can solve a QP (not a pure LP solver such as
        ``"scipy"``), sorted, in lower case.
    """
    import cvxpy as cp

    native = [name for name, (module, _) in _NATIVE.items() if _importable(module)]
    others = sorted(s.lower() for s in cp.installed_solvers() if s.lower() not in _NATIVE and _handles_qp(s))
    return native + others


def _handles_qp(solver: str) -> bool:
    """Whether the cvxpy solver named ``solver`` can solve a QP: natively, or as a cone
    program with second-order cones (a linear-programming solver cannot)."""
    from cvxpy.constraints import SOC
    from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC, SOLVER_MAP_QP

    conic = SOLVER_MAP_CONIC.get(solver)
    return solver in SOLVER_MAP_QP or (conic is not None and SOC in conic.SUPPORTED_CONSTRAINTS)


def make_backend(name: str) -> ClarabelBackend | OSQPBackend | CvxpyBackend:
    """The back-end for solver ``name``.

    Parameters
    ----------
    name : str
        Solver name, case-insensitive; one of :func:`available_solvers`.

    Returns
    -------
    ClarabelBackend or OSQPBackend or CvxpyBackend
        A new back-end, with a ``solve(program, *, accuracy, time_limit)`` method returning
        a :class:`BackendSolution`.

    Raises
    ------
    SolverUnavailableError
        If ``name`` is not a string or not an available solver (the message lists those that are).
    """
    if not isinstance(name, str):
        raise SolverUnavailableError(f"'solver' must be a string, got {name!r}.")
    key = name.lower()
    if key not in available_solvers():
        raise SolverUnavailableError(
            f"'solver' must be one of the installed solvers {available_solvers()}, got {name!r}.")
    if key in _NATIVE:
        return _NATIVE[key][1]()
    return CvxpyBackend(key)
