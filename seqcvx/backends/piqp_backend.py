"""PIQP's proximal interior-point QP solver through its native interface, data updated in place.

PIQP solves ``min ½ zᵀ P z + cᵀ z  s.t.  A_eq z = b_eq,  G z <= h,  x_l <= z <= x_u``.  A
:class:`~seqcvx.backends.ConicProgram` that is a QP maps onto it by its fixed sparsity pattern,
worked out once: the zero-cone rows are the equalities, each non-negative row with a single
entry (``a z_j <= b``) is a bound on variable ``j`` (``z_j <= b / a`` for ``a > 0``, ``z_j >= b / a``
for ``a < 0``; several bounds on one variable combine to the tightest), and the other
non-negative rows are ``G``.  The dual variables come back row by row in Clarabel's convention:
a bound's multiplier goes to the row that binds (shared equally, in ``y |a|``, among rows that
tie, as on the central path's limit), the other rows of that variable get 0.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from .program import OPTIMAL, SOLVED, BackendSolution, ConicProgram, require_qp
from .stage_order import kkt_pattern, median_reach, permuted_columns, permuted_upper, stage_order

__all__ = ["PIQPBackend"]


def _rows_of(A: sp.csc_array, selected: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
    """The rows of ``A`` where ``selected`` is True, and the position in ``A.data`` of each of its entries."""
    positions = np.flatnonzero(selected[A.indices])
    columns = np.repeat(np.arange(A.shape[1]), np.diff(A.indptr))[positions]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(columns, minlength=A.shape[1]))])
    new_row = np.cumsum(selected) - 1
    rows = sp.csc_matrix((A.data[positions], new_row[A.indices[positions]], indptr),
                         shape=(int(selected.sum()), A.shape[1]))
    return rows, positions


@dataclass
class _Split:
    """Where a program's rows go in PIQP's form (from the fixed pattern), with PIQP's data as buffers.

    The pattern gives the rows (``equalities``, ``inequalities``, ``bound_rows``) and the positions
    in ``A.data`` of their entries; :meth:`load` writes each program's values (the bound rows'
    ``coefficients``, their ``limits`` and the variables' bounds ``x_l``, ``x_u`` as well).
    """

    rows: int
    P: sp.csc_matrix
    P_positions: np.ndarray
    equalities: np.ndarray
    A_eq: sp.csc_matrix
    A_eq_positions: np.ndarray
    inequalities: np.ndarray
    G: sp.csc_matrix
    G_positions: np.ndarray
    bound_rows: np.ndarray
    bound_columns: np.ndarray
    bound_positions: np.ndarray
    order: np.ndarray | None = None
    inverse: np.ndarray | None = None
    coefficients: np.ndarray = field(default_factory=lambda: np.zeros(0))
    limits: np.ndarray = field(default_factory=lambda: np.zeros(0))
    x_l: np.ndarray = field(default_factory=lambda: np.zeros(0))
    x_u: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def of(cls, program: ConicProgram, order: np.ndarray | None = None) -> _Split:
        """Split ``program``'s rows by cone kind and number of entries; with ``order`` (the old column of each new
        one, :func:`~seqcvx.backends.stage_order.stage_order`) PIQP's variables are the program's in that order."""
        A = program.A
        zero = np.zeros(A.shape[0], dtype=bool)
        row = 0
        for kind, size, *_ in program.cones:
            zero[row : row + size] = kind == "zero"
            row += size
        single = np.bincount(A.indices, minlength=A.shape[0]) == 1
        bound = ~zero & single
        A_eq, A_eq_positions = _rows_of(A, zero)
        G, G_positions = _rows_of(A, ~zero & ~bound)
        positions = np.flatnonzero(bound[A.indices])
        columns = np.repeat(np.arange(A.shape[1]), np.diff(A.indptr))[positions]
        upper = sp.csc_matrix((program.P.data.copy(), program.P.indices, program.P.indptr), shape=program.P.shape)
        P_positions = np.arange(upper.nnz)
        inverse = None
        if order is not None:
            inverse = np.empty_like(order)
            inverse[order] = np.arange(order.size)
            A_eq, moved = permuted_columns(A_eq, order)
            A_eq_positions = A_eq_positions[moved]
            G, moved = permuted_columns(G, order)
            G_positions = G_positions[moved]
            upper, P_positions = permuted_upper(upper, order)
            columns = inverse[columns]
        return cls(rows=A.shape[0], P=upper, P_positions=P_positions, equalities=np.flatnonzero(zero), A_eq=A_eq,
                   A_eq_positions=A_eq_positions, inequalities=np.flatnonzero(~zero & ~bound), G=G,
                   G_positions=G_positions, bound_rows=A.indices[positions], bound_columns=columns,
                   bound_positions=positions, order=order, inverse=inverse)

    def load(self, program: ConicProgram) -> dict[str, Any]:
        """Write ``program``'s values into the buffers; PIQP's data as keyword arguments of ``setup``/``update``."""
        np.take(program.P.data, self.P_positions, out=self.P.data)
        np.take(program.A.data, self.A_eq_positions, out=self.A_eq.data)
        np.take(program.A.data, self.G_positions, out=self.G.data)
        a = program.A.data[self.bound_positions]
        if np.any(a == 0.0):
            rows = self.bound_rows[a == 0.0]
            raise ValueError(f"PIQP back-end: the single entry of non-negative rows {rows[:5].tolist()} is zero; "
                             "a bound row's coefficient must not vanish after the first program.")
        self.coefficients, self.limits = a, program.b[self.bound_rows] / a
        upper = a > 0
        self.x_l, self.x_u = np.full(program.q.size, -np.inf), np.full(program.q.size, np.inf)
        np.maximum.at(self.x_l, self.bound_columns[~upper], self.limits[~upper])
        np.minimum.at(self.x_u, self.bound_columns[upper], self.limits[upper])
        c = program.q if self.order is None else program.q[self.order]
        return dict(P=self.P, c=c, A=self.A_eq, b=program.b[self.equalities], G=self.G,
                    h_u=program.b[self.inequalities], x_l=self.x_l, x_u=self.x_u)

    def duals(self, result: Any) -> np.ndarray:
        """The multipliers of the program last loaded, one per row of its ``A`` (Clarabel's convention), shape (m,)."""
        y = np.zeros(self.rows)
        y[self.equalities] = result.y
        y[self.inequalities] = result.z_u - result.z_l
        a, columns = self.coefficients, self.bound_columns
        upper = (a > 0).astype(int)
        binding = self.limits == np.where(upper, self.x_u[columns], self.x_l[columns])
        ties = np.zeros((2, self.x_l.size))
        np.add.at(ties, (upper[binding], columns[binding]), 1.0)
        multiplier = np.where(upper, result.z_bu[columns], result.z_bl[columns])
        y[self.bound_rows] = np.where(binding, multiplier / (np.maximum(ties[upper, columns], 1.0) * np.abs(a)), 0.0)
        return y

    def solution(self, result: Any) -> np.ndarray:
        """The primal solution of the program last loaded, in its own column order, shape (n,)."""
        x = np.array(result.x)
        return x if self.inverse is None else x[self.inverse]


class PIQPBackend:
    """PIQP through its native interface: its workspace kept, the data updated in place.

    PIQP has no time limit of its own: with a finite ``time_limit`` the back-end caps PIQP's
    iterations at as many as fit in the time left, at the speed of its previous solve (before
    the first, of its setup), and reports ``"time_limit"`` when that cap ends the solve.  Programs with wide
    dense stage blocks are solved by PIQP's multistage KKT solver on their columns in stage order
    (:attr:`MULTISTAGE_REACH`).

    Attributes
    ----------
    max_iterations : int
        PIQP's iteration limit: :attr:`MAX_ITERATIONS`, or :attr:`BEFORE_FALLBACK` where another back-end takes
        the programs this one leaves unsolved (set by its owner).
    kkt_solver : str
        PIQP's KKT solver for this back-end's programs, ``"sparse_ldlt"`` or ``"sparse_multistage"`` (chosen at the
        first program; the general one from a multistage solve that failed numerically on).
    """

    name = "piqp"
    STATUS_MAP = {
        "PIQP_SOLVED": OPTIMAL,
        "PIQP_MAX_ITER_REACHED": "max_iterations",
        "PIQP_PRIMAL_INFEASIBLE": "infeasible",
        "PIQP_DUAL_INFEASIBLE": "unbounded",
        "PIQP_NUMERICS": "numerical_error",
    }
    #: PIQP's own iteration limit (its default), kept unless the time limit needs fewer ...
    MAX_ITERATIONS = 250
    #: ... or another back-end takes the programs PIQP leaves unsolved: PIQP's solves of the test set's programs took
    #: at most 78 iterations but one (179, the insurance model's, whose fallback reaches the same iterates), and the
    #: attitude slew's 27 programs that PIQP never solved cost 250 iterations each (1.7 s of its 2.3 s).
    BEFORE_FALLBACK = 100
    # The first program's scaling serves its updates (car N = 1000: 8 % faster, same optima on the test set).
    SETTINGS = dict(verbose=False, eps_abs=1e-9, eps_rel=1e-10, preconditioner_reuse_on_update=True)
    #: Programs whose columns' median reach (:func:`~seqcvx.backends.stage_order.median_reach`) is at least this,
    #: dense stage blocks of about 10 variables and more, are solved on their columns in stage order
    #: (:func:`~seqcvx.backends.stage_order.stage_order`) by PIQP's ``sparse_multistage`` KKT solver, the others by its
    #: general sparse LDLᵀ.  Measured on programs of the test set and of the chains: the multistage solver took 0.5 to
    #: 0.2 of the general one's time on chains of 5 to 20 masses (reach 144 to 1764; 40 states: 155 -> 30 ms a
    #: solve), 0.25 on the two-burn orbit raise (502), 0.8 on quadrotor_ocp's exact program (169), and 1.2 to 3.4
    #: times it on the other problems (reach 9 to 58; the space shuttle, 81: 0.6).  Decided by the pattern, not by
    #: timing both, the iterates are the same from one run to the next.
    MULTISTAGE_REACH = 120

    def __init__(self) -> None:
        import piqp

        self.max_iterations = self.MAX_ITERATIONS
        self._piqp = piqp
        self._solver: Any = None
        self._split: _Split | None = None
        self._seconds_per_iteration = math.nan
        self.kkt_solver = "sparse_ldlt"  # PIQP's KKT solver for this back-end's programs (chosen at the first)

    def solve(self, program: ConicProgram, *, accuracy: float, time_limit: float = math.inf) -> BackendSolution:
        """Solve ``program`` to 1e-9 absolute, 1e-10 relative (ten times tighter than PIQP's defaults: a parameter in
        a flat direction of the cost, as the car's gear ratio, is found to about the square root of it).

        Parameters
        ----------
        program : ConicProgram
            A QP; after the first call, only its values may change (same patterns, same cones).
        accuracy : float
            Unused: an interior-point method solves to its own tolerances at about the same cost.
        time_limit : float
            Bound on the solve [s] (status ``"time_limit"`` when reached; see the class's notes).

        Returns
        -------
        BackendSolution
            With the dual variables of every row of ``program.A``; the time reported includes
            PIQP's setup or data update.

        Raises
        ------
        SolverUnavailableError
            If ``program`` needs cones other than zero and non-negative ones.
        """
        require_qp(self.name, program)
        start = time.perf_counter()
        if self._solver is None:
            wide = median_reach(program.P, program.A) >= self.MULTISTAGE_REACH
            self.kkt_solver = "sparse_multistage" if wide else "sparse_ldlt"
            order = stage_order(kkt_pattern(program.P, program.A)) if wide else None
            self._solver, self._split = self._workspace(program, order, self.kkt_solver)
            self._seconds_per_iteration = time.perf_counter() - start
        else:
            self._solver.update(**self._split.load(program))
        solution = self._run(program, start, time_limit)
        if self.kkt_solver == "sparse_multistage" and solution.status in ("numerical_error", "max_iterations"):
            # (Not seen on the test set; the general factorisation from then on, as robust as PIQP gets.)
            self.kkt_solver = "sparse_ldlt"
            self._solver, self._split = self._workspace(program, None, self.kkt_solver)
            solution = self._run(program, start, time_limit)
        return solution

    def _workspace(self, program: ConicProgram, order: np.ndarray | None, kkt_solver: str) -> tuple[Any, _Split]:
        """A PIQP workspace set up with ``program`` (its columns in ``order``), factorising with ``kkt_solver``."""
        split = _Split.of(program, order)
        solver = self._piqp.SparseSolver()
        for option, value in self.SETTINGS.items():
            setattr(solver.settings, option, value)
        solver.settings.kkt_solver = getattr(self._piqp.KKTSolver, kkt_solver)
        solver.setup(**split.load(program))
        return solver, split

    def _run(self, program: ConicProgram, start: float, time_limit: float) -> BackendSolution:
        """Solve the program loaded in the workspace (``start``: when this call to :meth:`solve` began)."""
        iterations = self.max_iterations
        if math.isfinite(time_limit):
            left = time_limit - (time.perf_counter() - start)
            iterations = min(iterations, math.floor(left / self._seconds_per_iteration))
            if iterations < 1:
                return BackendSolution("time_limit", None, time.perf_counter() - start)
        self._solver.settings.max_iter = iterations
        solving = time.perf_counter()
        status = self._solver.solve()
        result = self._solver.result
        elapsed = time.perf_counter() - start
        self._seconds_per_iteration = (time.perf_counter() - solving) / max(result.info.iter, 1)
        normalised = self.STATUS_MAP.get(status.name, f"error: {status.name}")
        if normalised == "max_iterations" and iterations < self.max_iterations:
            normalised = "time_limit"
        if normalised not in SOLVED:
            return BackendSolution(normalised, None, elapsed, iterations=result.info.iter)
        return BackendSolution(normalised, self._split.solution(result), elapsed, self._split.duals(result),
                               result.info.iter)
