"""The user's convex objective and constraints, canonicalised once: the only module that builds cvxpy problems.

The user writes ``objective(X, U)`` and ``constraints(X, U)`` (with ``T`` after ``U`` when the
final time is free and ``P`` last when there are static parameters) on cvxpy expressions in
physical units.  They are built on scaled variables (``X = X̂ diag(x_scale)``, ...), checked
for convexity (a failure is reported in the user's own terms, as it would print on plain
variables ``X``, ``U``, ``T``, ``P``), and canonicalised by cvxpy into Clarabel's conic form
once per solve; :mod:`seqcvx.iteration.subproblem` places that form beside the dynamics.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from ..errors import ConstraintError
from ..problem.problem import Problem

__all__ = ["UserProgram", "ConicForm"]

#: The start of cvxpy's warnings that it falls back from its C++ canonicalisation back-end to SCIPY.
_BACKEND_NOTE = r"The problem (includes expressions that don't support CPP backend|has an expression with dimension)"


@dataclass(frozen=True)
class ConicForm:
    """The user's objective and constraints as ``min ½ zᵀ P z + qᵀ z  s.t.  A z + s = b, s ∈ K``.

    Attributes
    ----------
    P : scipy.sparse.csc_array, shape (n, n)
        Upper triangle of the quadratic cost.
    q : ndarray, shape (n,)
        Linear cost.
    A : scipy.sparse.csc_array, shape (m, n)
        The constraints' rows: first the zero cone, then the non-negative cone, then the others.
    b : ndarray, shape (m,)
        Right-hand side.
    dims : object
        cvxpy's cone dimensions (``zero``, ``nonneg``, ``soc``, ``psd``, ``exp``, ``p3d``, ``pnd``).
    columns : dict
        The first column of each scaled variable: ``"X"`` (N + 1, n_x) and ``"U"`` (N, n_u)
        column-major, ``"P"`` (n_p,) and ``"T"`` (scalar) where present.
    """

    P: sp.csc_array
    q: np.ndarray
    A: sp.csc_array
    b: np.ndarray
    dims: object
    columns: dict[str, int]

    @property
    def width(self) -> int:
        """Number of variables ``n``."""
        return self.A.shape[1]

    def node_quadratic(self, original: np.ndarray) -> tuple[sp.csr_array, np.ndarray] | None:
        """The quadratic cost in the node variables alone, the auxiliary variables cvxpy introduced eliminated.

        cvxpy writes ``sum_squares(e)`` of an affine ``e`` as a quadratic in new variables ``t`` tied
        by equality rows ``t = e``; substituting them gives the same cost, on the rows, as a quadratic
        ``½ zᵀ P_z z + lᵀ z`` in the columns ``original`` (states, controls, parameters, final time).

        Parameters
        ----------
        original : ndarray of bool, shape (n,)
            The columns of the node variables.

        Returns
        -------
        (P_z, l) or None
            The symmetric quadratic, shape (n, n), and the linear term the substitution adds, shape (n,);
            None when an auxiliary variable in the quadratic is not one equality row's affine function of
            the node variables.
        """
        upper = sp.coo_array(self.P)
        full = sp.csr_array(upper + upper.T - sp.diags(upper.diagonal()))
        if not upper.nnz:
            return full, np.zeros(self.width)
        used = np.unique(np.concatenate([upper.row, upper.col]))
        auxiliary = used[~original[used]]
        if not auxiliary.size:
            return full, np.zeros(self.width)
        # An auxiliary variable's definition: the first equality row (A z = b on the zero cone) in which it is
        # the only entry outside the node variables.
        rows = sp.csr_array(self.A[: self.dims.zero])
        rows.sum_duplicates()
        rows.eliminate_zeros()
        entries = rows.tocoo()
        outside = ~original[entries.col]
        alone = np.bincount(entries.row[outside], minlength=rows.shape[0])[entries.row] == 1
        defines = alone & outside & np.isin(entries.col, auxiliary)
        candidate_rows, candidate_columns = entries.row[defines], entries.col[defines]
        order = np.lexsort((candidate_rows, candidate_columns))  # by auxiliary, then by row
        defined, first = np.unique(candidate_columns[order], return_index=True)
        if defined.size < auxiliary.size:
            return None
        row_of = candidate_rows[order][first]
        own = entries.data[defines][order][first]
        auxiliary_of_row = np.full(rows.shape[0], -1)
        auxiliary_of_row[row_of] = np.arange(defined.size)
        taken = (auxiliary_of_row[entries.row] >= 0) & ~outside
        which = auxiliary_of_row[entries.row[taken]]
        kept = np.flatnonzero(original)
        T = sp.csr_array((np.concatenate([np.ones(kept.size), -entries.data[taken] / own[which]]),
                          (np.concatenate([kept, defined[which]]), np.concatenate([kept, entries.col[taken]]))),
                         shape=(self.width, self.width))
        constant = np.zeros(self.width)
        constant[defined] = self.b[row_of] / own
        return sp.csr_array(T.T @ full @ T), T.T @ (full @ constant)


def _as_list(constraints: object) -> list:
    """The user's constraints as a list (one constraint alone is accepted)."""
    if isinstance(constraints, cp.Constraint):
        return [constraints]
    try:
        return list(constraints)
    except TypeError:
        raise ConstraintError(
            f"'constraints' must return a list of cvxpy constraints, got {type(constraints).__name__}.") from None


class UserProgram:
    """The user's objective and constraints of a :class:`~seqcvx.Problem` on scaled node variables.

    Parameters
    ----------
    problem : Problem
        Supplies the objective, the constraints, the scales and the sizes.

    Attributes
    ----------
    objective : cvxpy.Expression
        The objective, a convex scalar.
    constraints : list of cvxpy.Constraint
        The convex constraints.
    form : ConicForm
        Their conic form.
    """

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        N, n, m = problem.N, problem.n_x, problem.n_u
        self._variables = {"X": cp.Variable((N + 1, n), name="X"), "U": cp.Variable((N, m), name="U")}
        scaled = {"X": self._variables["X"] @ np.diag(problem.x_scale),
                  "U": self._variables["U"] @ np.diag(problem.u_scale)}
        if problem.free_final_time:
            self._variables["T"] = cp.Variable(name="T")
            scaled["T"] = problem.final_time_scale * self._variables["T"]
        if problem.n_p:
            self._variables["P"] = cp.Variable(problem.n_p, name="P")
            scaled["P"] = cp.multiply(problem.p_scale, self._variables["P"])
        self._arguments = [scaled[name] for name in self.names]
        self.objective = self._objective()
        self.constraints = self._constraints()
        self.form = self._conic_form()

    @property
    def names(self) -> tuple[str, ...]:
        """The arguments the user's callables receive: ``("X", "U")``, then ``"T"`` and ``"P"`` where present."""
        return ("X", "U") + tuple(name for name in ("T", "P") if name in self._variables)

    @property
    def variables(self) -> dict[str, cp.Variable]:
        """The scaled variables by name (``"X"`` (N + 1, n_x), ``"U"`` (N, n_u), ``"T"`` and ``"P"`` where
        present): the physical ones are ``X̂ diag(x_scale)``, ``Û diag(u_scale)``, ``final_time_scale T̂`` and
        ``p_scale * P̂``."""
        return dict(self._variables)

    def constraints_in_user_terms(self) -> list[str]:
        """Each of the user's constraints as it prints on plain variables ``X``, ``U``, ``T``, ``P`` (physical
        units), for messages.

        Returns
        -------
        list of str
            One entry per item of :attr:`constraints`.
        """
        if self.problem.constraints is None:
            return []
        return [str(c) for c in _as_list(self._in_user_terms(self.problem.constraints, "constraints"))]

    def _shapes(self) -> str:
        return ", ".join(f"{name} {self._variables[name].shape}" for name in self.names)

    def _call(self, function: Callable, label: str, arguments: Sequence[cp.Expression]) -> object:
        """Call the user's ``objective`` or ``constraints``: cvxpy's shape and index errors become a
        :class:`ConstraintError` naming ``label`` and the shapes; any other exception (a bug in the
        user's code) propagates unchanged, with a note saying where it was raised."""
        signature = f"{label}({', '.join(self.names)})"
        try:
            return function(*arguments)
        except TypeError as exc:
            if "positional argument" in str(exc):
                raise ConstraintError(f"'{label}' must accept {len(self.names)} arguments, {signature}: {exc}") from exc
            exc.add_note(f"seqcvx: raised by '{label}' while building the convex subproblem, called as "
                         f"{signature} with cvxpy expressions {self._shapes()}")
            raise
        except (ValueError, IndexError) as exc:
            N = self.problem.N
            raise ConstraintError(
                f"'{label}' failed on X of shape {(N + 1, self.problem.n_x)} (N + 1, n_x) and U of shape "
                f"{(N, self.problem.n_u)} (N, n_u) ({signature}): {exc}") from exc
        except Exception as exc:
            exc.add_note(f"seqcvx: raised by '{label}' while building the convex subproblem, called as "
                         f"{signature} with cvxpy expressions {self._shapes()}")
            raise

    def _in_user_terms(self, function: Callable, label: str) -> object:
        """The user's callable evaluated on plain variables named X, U, T, P (physical units), for messages."""
        plain = {"X": cp.Variable(self._variables["X"].shape, name="X"),
                 "U": cp.Variable(self._variables["U"].shape, name="U"), "T": cp.Variable(name="T")}
        if self.problem.n_p:
            plain["P"] = cp.Variable(self.problem.n_p, name="P")
        return self._call(function, label, [plain[name] for name in self.names])

    def _objective(self) -> cp.Expression:
        objective = self._call(self.problem.objective, "objective", self._arguments)
        if np.isscalar(objective):
            objective = cp.Constant(objective)
        if not isinstance(objective, cp.Expression) or objective.size != 1:
            raise ConstraintError(
                f"'objective' must return a scalar cvxpy expression, got {type(objective).__name__}"
                f"{'' if not isinstance(objective, cp.Expression) else f' of shape {objective.shape}'}.")
        if not (objective.is_convex() and objective.is_dcp(dpp=True)):
            kind = "convex" if not objective.is_convex() else "DPP"
            shown = self._in_user_terms(self.problem.objective, "objective")
            raise ConstraintError(
                f"'objective' is not {kind}: {shown}. The objective must be convex in the node variables; a "
                "nonconvex cost can often be carried by an extra state whose final value is minimised.")
        return objective

    def _constraints(self) -> list[cp.Constraint]:
        if self.problem.constraints is None:
            return []
        constraints = self._call(self.problem.constraints, "constraints", self._arguments)
        constraints = _as_list(constraints)
        for index, constraint in enumerate(constraints):
            if not isinstance(constraint, cp.Constraint):
                raise ConstraintError(
                    f"'constraints' item {index} is {type(constraint).__name__}, not a cvxpy constraint.")
            if not (constraint.is_dcp() and constraint.is_dcp(dpp=True)):
                kind = "convex" if not constraint.is_dcp() else "DPP"
                shown = _as_list(self._in_user_terms(self.problem.constraints, "constraints"))[index]
                advice = (" seqcvx linearises only the dynamics and the path constraints: write a nonconvex "
                          "constraint g(x, u) <= 0 as Problem(..., path_constraints=g), g vectorised over rows "
                          "like the dynamics." if kind == "convex" else "")
                raise ConstraintError(f"'constraints' item {index} is not {kind}: {shown}.{advice}")
        return constraints

    def _conic_form(self) -> ConicForm:
        """The objective and constraints in Clarabel's conic form, with a column block for every variable."""
        user = cp.Problem(cp.Minimize(self.objective), self.constraints)
        try:
            with warnings.catch_warnings():
                # cvxpy's note that it canonicalises with its SCIPY back-end instead of the C++ one (for a
                # broadcast such as X[1:, :2] - c, or an expression of more than two dimensions): the
                # outcome is the same, so the note is not the user's concern.
                warnings.filterwarnings("ignore", message=_BACKEND_NOTE, category=UserWarning)
                data, _, _ = user.get_problem_data(cp.CLARABEL)
        except cp.error.DCPError as exc:
            raise ConstraintError(f"the objective or constraints are not convex: {exc}") from exc
        ids = data["param_prob"].var_id_to_col
        width = data["A"].shape[1]
        columns = {}
        for name in self.names:
            variable = self._variables[name]
            if variable.id not in ids:  # not referenced by the user: columns of its own
                ids[variable.id] = width
                width += variable.size
            columns[name] = ids[variable.id]
        pad = width - data["A"].shape[1]
        P = data.get("P")
        if P is None:
            P = sp.csc_array((width, width))
        else:
            P = sp.csc_array(sp.triu(sp.block_diag([P, sp.csc_array((pad, pad))])))
        A = sp.csc_array(sp.hstack([data["A"], sp.csc_array((data["A"].shape[0], pad))]))
        q = np.concatenate([data["c"], np.zeros(pad)])
        return ConicForm(P=P, q=q, A=A, b=np.asarray(data["b"], dtype=float), dims=data["dims"], columns=columns)

    def set_scaled(self, x: np.ndarray, u: np.ndarray, q: np.ndarray) -> None:
        """Give the scaled variables the values ``x`` (N + 1, n_x), ``u`` (N, n_u), ``q`` (n_q,) (scaled units).

        Parameters
        ----------
        x : ndarray, shape (N + 1, n_x)
            States at the nodes, scaled.
        u : ndarray, shape (N, n_u)
            Controls, scaled.
        q : ndarray, shape (n_p + [1 if the final time is free],)
            The parameters, then the final time.
        """
        _set(self._variables["X"], x)
        _set(self._variables["U"], u)
        if "P" in self._variables:
            _set(self._variables["P"], q[: self.problem.n_p])
        if "T" in self._variables:
            _set(self._variables["T"], q[-1])

    def evaluate(self, x: np.ndarray, u: np.ndarray, q: np.ndarray) -> tuple[float, float]:
        """The objective at a point (physical units) and the largest violation of the convex constraints.

        Parameters
        ----------
        x : ndarray, shape (N + 1, n_x)
            States at the nodes.
        u : ndarray, shape (N, n_u)
            Controls.
        q : ndarray, shape (n_q,)
            The parameters, then the final time (physical units).

        Returns
        -------
        cost : float
        violation : float
            Largest violation of the user's constraints (0 if feasible).
        """
        problem = self.problem
        q_scale = np.concatenate([problem.p_scale, [problem.final_time_scale] if problem.free_final_time else []])
        self.set_scaled(x / problem.x_scale, u / problem.u_scale, q / q_scale)
        violations = [float(np.max(c.violation())) for c in self.constraints]
        return float(self.objective.value), max(violations, default=0.0)

    def magnitude(self) -> float:
        """The objective's typical size at the values last set: ``max(|J|, largest |dJ/dz|)`` in scaled units,
        or 1 where both vanish (the unit of the adaptive penalty weights).

        Returns
        -------
        float
        """
        value = abs(float(self.objective.value))
        try:
            gradient = [abs(g).max() for g in self.objective.grad.values() if g is not None and g.nnz]
        except (ValueError, TypeError, AttributeError):  # an atom without a gradient here
            gradient = []
        size = max([value, *gradient])
        return size if np.isfinite(size) and size > 1e-12 else 1.0

    def cost(self) -> float:
        """The objective at the values last set (:meth:`set_scaled`).

        Returns
        -------
        float
        """
        return float(self.objective.value)


def _set(variable: cp.Variable, value: np.ndarray) -> None:
    """Give the plain ``variable`` a copy of ``value`` (its shape), past cvxpy's validation of the value (0.1 ms a
    call, a third of the user's objective's evaluation on the car): the iteration's values are finite arrays of the
    variable's shape by construction."""
    value = np.array(value, dtype=float)
    if value.shape != variable.shape:
        raise ValueError(f"{variable.name()!r} has shape {variable.shape}, got a value of shape {value.shape}.")
    variable.save_value(value)
