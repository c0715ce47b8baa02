"""The convex subproblem: built once in cvxpy with Parameters (DPP), re-solved by updating values.

In scaled units (``x / x_scale``, ``u / u_scale``) and deviation form about the
reference ``(x_ref, u_ref)``, the subproblem is

    minimise    J(X, U) + lambda * sum |V| + (w / N) * (||dX||^2 + ||dU||^2)
    subject to  dX_0 = 0,
                dX_{k+1} = A_k dX_k + B_k dU_k + d_k + V_k,     k = 0 .. N-1
                bounds on X, U and the user's convex constraints,

with ``X = x_ref + dX``, ``U = u_ref + dU``, ``d_k`` the reference's nonlinear
defect, ``V`` the virtual control (exact L1 penalty) and ``w`` the proximal
trust weight.  ``A_k, B_k, d_k, x_ref, u_ref, w`` are cvxpy Parameters.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from .discretize import Discretization
from .errors import ConstraintError, SolverUnavailableError
from .problem import Problem

__all__ = ["SOLVERS", "Subproblem", "SubproblemSolution", "available_solvers"]

#: Back-ends by name: the cvxpy solver and the options passed to it.
SOLVERS: dict[str, tuple[str, dict[str, Any]]] = {
    "clarabel": ("CLARABEL", {}),
    "osqp": ("OSQP", {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 200_000,
                      "polishing": True, "scaling": 10}),
}
_SOLVED = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)


def available_solvers() -> list[str]:
    """Names of the back-ends whose cvxpy solver is installed."""
    installed = set(cp.installed_solvers())
    return [name for name, (cvxpy_name, _) in SOLVERS.items() if cvxpy_name in installed]


@dataclass(frozen=True)
class SubproblemSolution:
    """The solution of one convex subproblem.

    Attributes
    ----------
    x : ndarray, shape (N + 1, n_x)
        Candidate states (physical units).
    u : ndarray, shape (N, n_u)
        Candidate controls.
    virtual : ndarray, shape (N, n_x)
        Virtual control, scaled units.
    cost : float
        The user's objective at the candidate.
    step : float
        Largest absolute scaled change of states or controls.
    status : str
        cvxpy's status string.
    solver_time : float
        Time inside the convex solver [s].
    """

    x: np.ndarray
    u: np.ndarray
    virtual: np.ndarray
    cost: float
    step: float
    status: str
    solver_time: float

    @property
    def solved(self) -> bool:
        """Whether the solver returned a usable solution."""
        return self.status in _SOLVED


class Subproblem:
    """The parametrised convex subproblem of one :class:`~seqcvx.Problem`.

    Parameters
    ----------
    problem : Problem
    solver : str
        A key of :data:`SOLVERS`.
    virtual_weight : float
        Weight ``lambda`` of the L1 penalty on the virtual control.
    """

    def __init__(self, problem: Problem, *, solver: str, virtual_weight: float) -> None:
        if solver not in SOLVERS:
            raise SolverUnavailableError(
                f"'solver' must be one of {sorted(SOLVERS)}, got {solver!r}; "
                f"installed: {available_solvers()}."
            )
        if solver not in available_solvers():
            raise SolverUnavailableError(
                f"solver {solver!r} is not installed; installed: {available_solvers()}."
            )
        self.problem = problem
        self.solver = solver
        self._cvxpy_solver, self._options = SOLVERS[solver]
        N, n, m = problem.N, problem.n_x, problem.n_u
        self._sx, self._su = problem.x_scale, problem.u_scale

        self.x_ref = cp.Parameter((N + 1, n), name="x_ref")
        self.u_ref = cp.Parameter((N, m), name="u_ref")
        self.A = cp.Parameter((N, n * n), name="A")
        self.B = cp.Parameter((N, n * m), name="B")
        self.d = cp.Parameter((N, n), name="defect")
        self.weight = cp.Parameter(nonneg=True, name="trust_weight")
        self.dX = cp.Variable((N + 1, n), name="dX")
        self.dU = cp.Variable((N, m), name="dU")
        self.V = cp.Variable((N, n), name="virtual")

        X = (self.x_ref + self.dX) @ np.diag(self._sx)
        U = (self.u_ref + self.dU) @ np.diag(self._su)
        self.objective = self._user_objective(X, U)
        self.user_constraints = self._user_constraints(X, U)
        self.bounds = self._bound_constraints()

        # Row k of A holds A_k column-major: column j of A_k is A[:, j*n:(j+1)*n].
        linear = self.d + self.V
        for j in range(n):
            linear = linear + cp.multiply(self.A[:, j * n : (j + 1) * n], self.dX[:-1, j : j + 1])
        for j in range(m):
            linear = linear + cp.multiply(self.B[:, j * n : (j + 1) * n], self.dU[:, j : j + 1])
        dynamics = [self.dX[0] == 0, self.dX[1:] == linear]

        penalty = virtual_weight * cp.sum(cp.abs(self.V))
        proximal = self.weight * (cp.sum_squares(self.dX) + cp.sum_squares(self.dU)) / N
        self.cvxpy_problem = cp.Problem(
            cp.Minimize(self.objective + penalty + proximal),
            dynamics + self.bounds + self.user_constraints,
        )
        if not self.cvxpy_problem.is_dpp():
            raise ConstraintError("the subproblem is not DPP; this is a bug in seqcvx.")

    def _user_objective(self, X: cp.Expression, U: cp.Expression) -> cp.Expression:
        """Build and check the user's objective."""
        objective = self.problem.objective(X, U)
        if not isinstance(objective, cp.Expression):
            objective = cp.Constant(objective) if np.isscalar(objective) else objective
        if not isinstance(objective, cp.Expression) or objective.size != 1:
            raise ConstraintError("'objective' must return a scalar cvxpy expression.")
        if not objective.is_convex():
            raise ConstraintError(f"'objective' is not convex: {objective}.")
        if not objective.is_dpp():
            raise ConstraintError(f"'objective' is not DPP (do not use cvxpy Parameters): {objective}.")
        return objective

    def _user_constraints(self, X: cp.Expression, U: cp.Expression) -> list[cp.Constraint]:
        """Build and check the user's constraints."""
        if self.problem.constraints is None:
            return []
        constraints = self.problem.constraints(X, U)
        if isinstance(constraints, cp.Constraint):
            constraints = [constraints]
        constraints = list(constraints)
        for index, constraint in enumerate(constraints):
            if not isinstance(constraint, cp.Constraint):
                raise ConstraintError(
                    f"'constraints' item {index} is {type(constraint).__name__}, "
                    "not a cvxpy constraint."
                )
            if not constraint.is_dcp():
                raise ConstraintError(f"'constraints' item {index} is not convex: {constraint}.")
            if not constraint.is_dcp(dpp=True):
                raise ConstraintError(f"'constraints' item {index} is not DPP: {constraint}.")
        return constraints

    def _bound_constraints(self) -> list[cp.Constraint]:
        """Box bounds on the scaled node variables, finite entries only."""
        out = []
        for variable, ref, (lower, upper), scale, rows in (
            (self.dX, self.x_ref, self.problem.x_bounds, self._sx, slice(1, None)),
            (self.dU, self.u_ref, self.problem.u_bounds, self._su, slice(None)),
        ):
            value = ref[rows] + variable[rows]
            for j in range(scale.size):
                if np.isfinite(lower[j]):
                    out.append(value[:, j] >= lower[j] / scale[j])
                if np.isfinite(upper[j]):
                    out.append(value[:, j] <= upper[j] / scale[j])
        return out

    def _set_reference(self, x: np.ndarray, u: np.ndarray) -> None:
        self.x_ref.value = x / self._sx
        self.u_ref.value = u / self._su

    def evaluate(self, x: np.ndarray, u: np.ndarray) -> tuple[float, float]:
        """The user's objective at ``(x, u)`` and the largest violation of the convex constraints.

        Parameters
        ----------
        x : ndarray, shape (N + 1, n_x)
        u : ndarray, shape (N, n_u)

        Returns
        -------
        cost : float
        violation : float
            Largest violation of the bounds and user constraints (0 if feasible).
        """
        self._set_reference(x, u)
        self.dX.value = np.zeros(self.dX.shape)
        self.dU.value = np.zeros(self.dU.shape)
        violations = [float(np.max(c.violation())) for c in self.bounds + self.user_constraints]
        return float(self.objective.value), max(violations, default=0.0)

    def solve(
        self, x: np.ndarray, u: np.ndarray, model: Discretization, trust_weight: float
    ) -> SubproblemSolution:
        """Solve the subproblem about the reference ``(x, u)``.

        Parameters
        ----------
        x : ndarray, shape (N + 1, n_x)
            Reference states.
        u : ndarray, shape (N, n_u)
            Reference controls.
        model : Discretization
            The linear model about ``(x, u)``.
        trust_weight : float
            Proximal weight ``w``.

        Returns
        -------
        SubproblemSolution
        """
        self._set_reference(x, u)
        sx, su = self._sx, self._su
        # Scaled model: A_hat = Sx^-1 A Sx, B_hat = Sx^-1 B Su, d_hat = Sx^-1 d.
        A_hat = model.A * sx[None, None, :] / sx[None, :, None]
        B_hat = model.B * su[None, None, :] / sx[None, :, None]
        self.A.value = A_hat.transpose(0, 2, 1).reshape(self.problem.N, -1)
        self.B.value = B_hat.transpose(0, 2, 1).reshape(self.problem.N, -1)
        self.d.value = model.defect / sx
        self.weight.value = trust_weight
        start = time.perf_counter()
        try:
            with warnings.catch_warnings():
                # An inaccurate solution is reported through its status, and judged by the ratio test.
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                self.cvxpy_problem.solve(solver=self._cvxpy_solver, warm_start=True, **self._options)
            status = self.cvxpy_problem.status
        except cp.error.SolverError as exc:
            status = f"solver error: {exc}"
        wall = time.perf_counter() - start
        stats = self.cvxpy_problem.solver_stats
        solver_time = stats.solve_time if stats is not None and stats.solve_time else wall
        if status not in _SOLVED:
            nan = np.full_like
            return SubproblemSolution(x=nan(x, np.nan), u=nan(u, np.nan),
                                      virtual=np.full(self.V.shape, np.nan), cost=np.nan,
                                      step=np.nan, status=status, solver_time=solver_time)
        dX, dU = self.dX.value, self.dU.value
        step = float(max(np.max(np.abs(dX)), np.max(np.abs(dU))))
        return SubproblemSolution(
            x=x + dX * sx, u=u + dU * su, virtual=self.V.value.copy(),
            cost=float(self.objective.value), step=step, status=status, solver_time=solver_time,
        )
