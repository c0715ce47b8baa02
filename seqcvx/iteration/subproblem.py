"""The convex subproblem: the user's convex program beside the linearised dynamics, in fixed-pattern form.

In scaled units (``x̂ = x / x_scale``, ``ŵ = w / w_scale`` for the extended controls
``w = (u, p, T)`` of :mod:`seqcvx.transcription.flow_model`; ``q = (p, T)`` the variables constant over the
horizon) the subproblem about a reference ``(x̄, w̄)`` is

    minimise    J(X, U, T, P) + λ Σ (ν⁺ + ν⁻) + λ Σ s
                + (w / N) (‖x̂ − x̄̂‖² + ‖û − ū̂‖²) + w ‖q̂ − q̄̂‖²
    subject to  x̂_0 = x0 / x_scale,
                x̂_{k+1} = Â_k x̂_k + B̂_k ŵ_k + ĉ_k + ν⁺_k − ν⁻_k,   k = 0 .. N−1,
                c_r + ∇c_r (ẑ − z̄̂) <= s_r,  s >= 0   (the elastic rows of :mod:`seqcvx.transcription.path`),
                ν⁺, ν⁻ ≥ 0,  bounds on x̂ (nodes 1..N), û, p̂ and T̂,  the user's constraints,

with ``ĉ_k = Φ̂_k − Â_k x̄̂_k − B̂_k w̄̂_k`` from the nonlinear flow, ``ν = ν⁺ − ν⁻``
the virtual control and ``s`` the buffers of the nonconvex constraints (exact L1
penalties, weight λ) and ``w`` the proximal trust weight.

Each iteration first solves the program **without** ν (the linearised dynamics imposed
exactly: half the variables and rows, and far better conditioned for OSQP); only when
that program cannot be solved (infeasible linearisation, far from feasibility) is the
virtual control brought in.  The merit and the ratio test are the same either way.

The user's objective and constraints are canonicalised **once** into conic form
(:mod:`seqcvx.iteration.user_program`); the dynamics, bounds, elastic rows, penalties and trust
region are assembled here as sparse matrices whose sparsity patterns never change (until
constraint points are added between nodes), so each iteration only writes new values into
fixed positions and the solver back-end (:mod:`seqcvx.backends`) keeps its workspace.  This
keeps the build linear in N; cvxpy's DPP compilation of the same problem grows
quadratically (1.2–2.9 s at N = 1000 on the car).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..backends import SOLVED, BackendSolution, ConicProgram, choose_solver, make_backend
from ..errors import ConstraintError, SolverUnavailableError
from ..problem.problem import Problem
from ..transcription.discretize import Discretization
from ..transcription.flow_model import FlowModel
from ..transcription.path import ElasticRows
from .convexify import Convexified, riccati_convexify
from .curvature import Curvature, block_steps
from .user_program import UserProgram

__all__ = ["Subproblem", "SubproblemSolution", "linearisation_error"]


class _NotConvexifiable(ArithmeticError):
    """The Riccati recursion of the convexification overflowed."""


@dataclass(frozen=True)
class SubproblemSolution:
    """The solution of one convex subproblem.

    Attributes
    ----------
    x : ndarray, shape (N + 1, n_x)
        Candidate states (physical units); NaN if not solved.
    w : ndarray, shape (N, n_w)
        Candidate extended controls (controls, parameters, final time); NaN if not solved.
    virtual : ndarray, shape (N, n_x)
        Virtual control ν, scaled units.
    buffers : ndarray, shape (R,)
        The nonconvex constraints' buffers ``s``, scaled units.
    cost : float
        The user's objective at the candidate.
    step : float
        Largest absolute scaled change of states, controls, parameters and final time.
    status : str
        Normalised solver status (``"optimal"``, ``"optimal_inaccurate"``, ``"infeasible"``, ...).
    solver_time : float
        Time inside the convex solver [s].
    multiplier : float
        Largest absolute multiplier of the linearised dynamics (scaled units); NaN if the
        back-end reports no dual variables or the subproblem was not solved.
    curvature : float
        The second-order model's term ``½ Δẑᵀ H Δẑ`` of the step (0 without it).
    dynamics_multipliers : ndarray, shape (N, n_x), or None
        Multipliers ``λ`` of the scaled dynamics ``Φ̂_k − x̂_{k+1} = 0``; None without dual variables.
    rows_multipliers : ndarray, shape (R,), or None
        Multipliers ``μ >= 0`` of the elastic rows; None without them or without dual variables.
    """

    x: np.ndarray
    w: np.ndarray
    virtual: np.ndarray
    buffers: np.ndarray
    cost: float
    step: float
    status: str
    solver_time: float
    multiplier: float = math.nan
    curvature: float = 0.0
    dynamics_multipliers: np.ndarray | None = None
    rows_multipliers: np.ndarray | None = None

    @property
    def solved(self) -> bool:
        """Whether the solver returned a usable solution."""
        return self.status in SOLVED

    @property
    def needed(self) -> float:
        """The largest virtual control or buffer the step needed (scaled; 0: it met every linear model)."""
        return float(max(np.max(np.abs(self.virtual)), np.max(self.buffers, initial=0.0)))



@dataclass
class _Layout:
    """One fixed-pattern program and where each iteration writes into it."""

    A: sp.csc_array
    b: np.ndarray
    cones: list[tuple]
    P: sp.csc_array
    P_user: np.ndarray
    P_diag: np.ndarray
    q_user: np.ndarray
    A_pos: np.ndarray
    B_pos: np.ndarray
    E_pos: np.ndarray
    elastic_rows: slice
    prox_cols: np.ndarray
    prox_diag: np.ndarray
    nu: tuple[np.ndarray, np.ndarray] | None
    buffers: np.ndarray
    penalised: np.ndarray
    H_pos: np.ndarray | None
    H_mask: np.ndarray | None
    block_cols: np.ndarray
    user_blocks: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None
    node_quadratic: tuple[sp.csr_array, np.ndarray] | None


def _user_cones(dims: object) -> list[tuple]:
    """The cones after the zero and non-negative rows, in cvxpy's order for Clarabel."""
    cones: list[tuple] = [("soc", d) for d in dims.soc]
    cones += [("psd", d) for d in dims.psd]
    if dims.exp:
        cones.append(("exp", 3 * dims.exp))
    cones += [("pow", 3, alpha) for alpha in dims.p3d]
    if dims.pnd:
        raise ConstraintError("generalised power cones are not supported in constraints.")
    return cones


class Subproblem:
    """The convex subproblem of one :class:`~seqcvx.Problem`, assembled once, updated in place.

    Parameters
    ----------
    problem : Problem
        Supplies the bounds, the scales, the grid and the user's objective and constraints.
    model : FlowModel
        The problem's dynamics on extended controls.
    solver : str
        Back-end name (see :func:`seqcvx.backends.available_solvers`); ``"auto"`` is resolved
        on the user's cones (:func:`seqcvx.backends.choose_solver`, the result in ``choice``).
    virtual_weight : float
        Weight λ of the L1 penalty on the virtual control and the buffers.
    """

    def __init__(self, problem: Problem, model: FlowModel, *, solver: str, virtual_weight: float) -> None:
        self.problem = problem
        self.model = model
        self.user = UserProgram(problem)
        self.choice = choose_solver(solver, [kind for kind, *_ in _user_cones(self.user.form.dims)])
        self.backend = make_backend(self.choice.name)
        self._spare = self.backend  # the first program solved takes it; the others make their own
        self.virtual_weight = float(virtual_weight)
        N, n, m = problem.N, problem.n_x, problem.n_u
        columns = self.user.form.columns
        # Column indices of the node variables (cvxpy stores matrices column-major).
        self._xcol = columns["X"] + np.arange(n)[None, :] * (N + 1) + np.arange(N + 1)[:, None]  # (N+1, n)
        self._ucol = columns["U"] + np.arange(m)[None, :] * N + np.arange(N)[:, None]  # (N, m)
        q = ([columns["P"] + np.arange(problem.n_p)] if problem.n_p else []) + \
            ([[columns["T"]]] if problem.free_final_time else [])
        self._qcol = np.concatenate(q).astype(int) if q else np.zeros(0, dtype=int)
        self._wcol = np.concatenate([self._ucol, np.tile(self._qcol, (N, 1))], axis=1)  # (N, n_w)
        self._layouts: dict[tuple, _Layout] = {}
        self._regularisation: np.ndarray | None = None
        self._convexified: Convexified | None = None
        self._riccati: tuple[tuple, Convexified] | None = None
        self._backends: dict[tuple, object] = {}

    def reset(self) -> None:
        """Forget the assembled programs and solver workspaces (the elastic rows' pattern changed)."""
        self._layouts.clear()
        self._backends.clear()

    # -- assembly ----------------------------------------------------------------------------

    def _assemble(self, virtual: bool, rows: ElasticRows | None, curved: bool) -> _Layout:
        """Build the fixed-pattern program, with or without the virtual-control columns and the curvature blocks."""
        problem, model, form = self.problem, self.model, self.user.form
        N, n, n_w = problem.N, problem.n_x, model.n_w
        dims = form.dims
        xcol, wcol = self._xcol, self._wcol
        R = 0 if rows is None else rows.value.size
        n_nu = 2 * N * n if virtual else 0
        nu_plus = form.width + np.arange(N * n).reshape(N, n)
        nu_minus = nu_plus + N * n
        buffers = form.width + n_nu + np.arange(R)
        total = form.width + n_nu + R

        rows_, cols, vals = [], [], []

        def add(r, c, v):
            r, c = np.broadcast_arrays(r, c)
            rows_.append(r.ravel())
            cols.append(c.ravel())
            vals.append(np.broadcast_to(v, r.shape).ravel().astype(float))

        def placed() -> int:
            return sum(r.size for r in rows_)

        # Dynamics rows r = k n + i: x_{k+1,i} - sum_j A[k,i,j] x_{k,j} - sum_l B[k,i,l] w_{k,l} - nu+ + nu-.
        dyn_row = (np.arange(N)[:, None] * n + np.arange(n)[None, :])  # (N, n)
        add(dyn_row, xcol[1:], 1.0)
        if virtual:
            add(dyn_row, nu_plus, -1.0)
            add(dyn_row, nu_minus, 1.0)
        first_A = placed()
        add(dyn_row[:, :, None], xcol[:-1][:, None, :], 1.0)  # placeholders for -A (N, n, n)
        first_B = placed()
        add(dyn_row[:, :, None], wcol[:, None, :], 1.0)  # placeholders for -B (N, n, n_w)
        row = N * n
        add(row + np.arange(n), xcol[0], 1.0)  # initial state
        row += n
        user_zero = row
        row += dims.zero
        zero_rows = row
        # Non-negative rows: -nu <= 0, -s <= 0, the elastic rows, then finite bounds.
        if virtual:
            add(row + np.arange(n_nu), np.concatenate([nu_plus.ravel(), nu_minus.ravel()]), -1.0)
        row += n_nu
        add(row + np.arange(R), buffers, -1.0)
        row += R
        first_E = placed()
        elastic = slice(row, row + R)
        if R:
            state_cols = xcol[rows.node]  # (R, n)
            add(row + np.arange(R)[:, None], np.concatenate([state_cols, wcol[rows.interval]], axis=1), 1.0)
            add(row + np.arange(R), buffers, -1.0)
        row += R
        b_parts = []
        for columns, (lower, upper), scale in (
                (xcol[1:], problem.x_bounds, problem.x_scale), (self._ucol, problem.u_bounds, problem.u_scale),
                (self._qcol[None, :], self._q_bounds(), model.w_scale[problem.n_u:])):
            for j in range(scale.size):
                for sign, bound in ((1.0, upper[j]), (-1.0, lower[j])):
                    if np.isfinite(bound):
                        add(row + np.arange(columns.shape[0]), columns[:, j], sign)
                        b_parts.append(np.full(columns.shape[0], sign * bound / scale[j]))
                        row += columns.shape[0]
        n_box = row - elastic.stop
        user_nonneg = row
        row += dims.nonneg
        user_rest = row
        row += form.A.shape[0] - dims.zero - dims.nonneg
        n_rows = row

        own = sp.coo_array((np.concatenate(vals), (np.concatenate(rows_), np.concatenate(cols))),
                           shape=(n_rows, total))
        # Place the user's rows into their cone blocks.
        user = sp.coo_array(form.A)
        block = np.where(user.row < dims.zero, user_zero + user.row,
                         np.where(user.row < dims.zero + dims.nonneg, user_nonneg + user.row - dims.zero,
                                  user_rest + user.row - dims.zero - dims.nonneg))
        # Track where each placeholder lands in CSC order: build the pattern with entry ids.
        ids = sp.coo_array((np.arange(1, own.nnz + user.nnz + 1, dtype=float),
                            (np.concatenate([own.row, block]), np.concatenate([own.col, user.col]))),
                           shape=(n_rows, total)).tocsc()
        ids.sort_indices()
        order = ids.data.astype(np.int64) - 1  # CSC position -> entry id
        values = np.concatenate([own.data, user.data])
        A = sp.csc_array((values[order], ids.indices.copy(), ids.indptr.copy()), shape=(n_rows, total))
        position = np.empty_like(order)
        position[order] = np.arange(order.size)

        b = np.zeros(n_rows)
        b[N * n : N * n + n] = problem.x0 / problem.x_scale
        b[user_zero:zero_rows] = form.b[: dims.zero]
        if b_parts:
            b[elastic.stop : user_nonneg] = np.concatenate(b_parts)
        b[user_nonneg:user_rest] = form.b[dims.zero : dims.zero + dims.nonneg]
        b[user_rest:] = form.b[dims.zero + dims.nonneg :]
        cones = [("zero", zero_rows), ("nonneg", n_nu + 2 * R + n_box + dims.nonneg)] + _user_cones(dims)

        # Quadratic cost: the user's upper triangle, the proximal diagonal on x, u and q columns and, with the
        # second-order model, the upper triangle of every curvature block over (x_k, w_k) (x_N, w_{N-1} last).
        prox_cols = np.concatenate([xcol.ravel(), self._ucol.ravel(), self._qcol])
        prox_diag = np.concatenate([np.ones(xcol.size + self._ucol.size), np.full(self._qcol.size, float(N))])
        P_full = sp.csc_array(sp.block_diag([form.P, sp.csc_array((n_nu + R, n_nu + R))]))
        diag = sp.csc_array((prox_diag, (prox_cols, prox_cols)), shape=(total, total))
        block_cols = np.concatenate([xcol, np.concatenate([wcol, wcol[-1:]])], axis=1)  # (N + 1, n + n_w)
        H_pos = H_mask = None
        structure = abs(P_full) + diag
        if curved:
            first, second = block_cols[:, :, None], block_cols[:, None, :]
            H_mask = np.broadcast_to(first <= second, (N + 1, n + n_w, n + n_w))  # the upper triangle, once
            upper = (np.broadcast_to(first, H_mask.shape)[H_mask], np.broadcast_to(second, H_mask.shape)[H_mask])
            structure = structure + sp.csc_array((np.ones(upper[0].size), upper), shape=(total, total))
        pattern = structure.tocsc()
        pattern.sort_indices()
        user_blocks, quadratic = None, None
        if curved:
            H_pos = self._positions(upper, pattern)
            original = np.zeros(form.width, dtype=bool)
            original[prox_cols] = True
            quadratic = None if virtual else form.node_quadratic(original)
            if quadratic is not None:
                user_blocks = self._user_blocks(sp.coo_array(sp.triu(quadratic[0])), block_cols)
        q = np.concatenate([form.q, np.zeros(n_nu + R)])
        penalised = np.concatenate([nu_plus.ravel(), nu_minus.ravel(), buffers]) if virtual else buffers
        q[penalised] = self.virtual_weight
        return _Layout(
            A=A, b=b, cones=cones,
            P=sp.csc_array((np.zeros(pattern.nnz), pattern.indices.copy(), pattern.indptr.copy()),
                           shape=(total, total)),
            P_user=self._on_pattern(P_full, pattern), P_diag=self._on_pattern(diag, pattern), q_user=q,
            A_pos=position[first_A : first_A + N * n * n].reshape(N, n, n),
            B_pos=position[first_B : first_B + N * n * n_w].reshape(N, n, n_w),
            E_pos=position[first_E : first_E + R * (n + n_w)].reshape(R, n + n_w),
            elastic_rows=elastic, prox_cols=prox_cols, prox_diag=prox_diag,
            nu=(nu_plus, nu_minus) if virtual else None, buffers=buffers, penalised=penalised,
            H_pos=H_pos, H_mask=H_mask, block_cols=block_cols, user_blocks=user_blocks,
            node_quadratic=None if user_blocks is None else (
                sp.csr_array(sp.block_diag([quadratic[0], sp.csr_array((n_nu + R, n_nu + R))])),
                np.concatenate([quadratic[1], np.zeros(n_nu + R)])),
        )

    def _q_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the parameters, then of a free final time."""
        problem = self.problem
        lower, upper = problem.p_bounds
        if problem.free_final_time:
            low, high = problem.final_time_bounds
            lower, upper = np.append(lower, low), np.append(upper, high)
        return lower, upper

    @staticmethod
    def _user_blocks(P: sp.coo_array, block_cols: np.ndarray) -> tuple[np.ndarray, ...] | None:
        """The user's quadratic cost as entries of the curvature blocks: ``(block, i, j, value)``, each entry
        in the first block holding both its columns; None if an entry lies in no block (a cost coupling
        different intervals, or the user's auxiliary variables), so that it cannot join the Riccati recursion."""
        n_blocks, size = block_cols.shape
        if not P.nnz:
            empty = np.zeros(0, dtype=int)
            return empty, empty, empty, np.zeros(0)
        # member[c, b]: 1 + the place of column c in block b (0: not in it)
        member = sp.csr_array((np.tile(np.arange(1.0, size + 1.0), n_blocks),
                               (block_cols.ravel(), np.repeat(np.arange(n_blocks), size))),
                              shape=(max(int(block_cols.max()) + 1, P.shape[0]), n_blocks))
        row_places, col_places = member[P.row], member[P.col]
        shared = sp.csr_array((row_places != 0).multiply(col_places != 0))
        shared.sort_indices()
        if np.any(np.diff(shared.indptr) == 0):
            return None
        b = shared.indices[shared.indptr[:-1]]  # the first block holding both columns
        entries = np.arange(P.nnz)
        i = np.asarray(row_places[entries, b]).ravel() - 1.0
        j = np.asarray(col_places[entries, b]).ravel() - 1.0
        return b.astype(int), i.astype(int), j.astype(int), np.asarray(P.data, dtype=float)

    @staticmethod
    def _positions(entries: tuple[np.ndarray, np.ndarray], pattern: sp.csc_array) -> np.ndarray:
        """Where the entries ``(rows, cols)`` sit in ``pattern.data`` (CSC order)."""
        lookup = sp.csc_array((np.arange(1, pattern.nnz + 1, dtype=float), pattern.indices, pattern.indptr),
                              shape=pattern.shape)
        if not entries[0].size:
            return np.zeros(0, dtype=np.int64)
        return np.asarray(lookup[entries[0], entries[1]]).astype(np.int64) - 1

    @classmethod
    def _on_pattern(cls, matrix: sp.csc_array, pattern: sp.csc_array) -> np.ndarray:
        """Values of ``matrix`` laid out on ``pattern``'s CSC structure (zeros where absent)."""
        coo = sp.coo_array(matrix)
        out = np.zeros(pattern.nnz)
        np.add.at(out, cls._positions((coo.row, coo.col), pattern), coo.data)
        return out

    # -- evaluation --------------------------------------------------------------------------

    def evaluate(self, x: np.ndarray, w: np.ndarray) -> tuple[float, float]:
        """The user's objective at ``(x, w)`` and the largest violation of the convex constraints and bounds.

        Parameters
        ----------
        x : ndarray, shape (N + 1, n_x)
            States at the nodes.
        w : ndarray, shape (N, n_w)
            Extended controls (controls, parameters, final time).

        Returns
        -------
        cost : float
        violation : float
            Largest violation of the bounds and the user's constraints (0 if feasible).
        """
        problem, n_u = self.problem, self.problem.n_u
        u, q = w[:, :n_u], w[0, n_u:]
        cost, violation = self.user.evaluate(x, u, q)
        violations = [violation]
        for values, (lower, upper) in ((x[1:], problem.x_bounds), (u, problem.u_bounds), (q, self._q_bounds())):
            violations.append(float(np.max(np.fmax(lower - values, values - upper), initial=0.0)))
        return cost, max(violations)

    # -- solve -------------------------------------------------------------------------------

    def program(self, x: np.ndarray, w: np.ndarray, linear: Discretization, rows: ElasticRows | None,
                trust_weight: float, *, virtual: bool = True,
                weights: tuple[np.ndarray, np.ndarray] | None = None,
                curvature: Curvature | None = None,
                correction: tuple[np.ndarray, np.ndarray] | None = None, mirror: float = 1.0) -> ConicProgram:
        """Write the linear model, elastic rows and trust region about ``(x, w)`` into the fixed-pattern data.

        Parameters
        ----------
        x : ndarray, shape (N + 1, n_x)
            Reference states.
        w : ndarray, shape (N, n_w)
            Reference extended controls.
        linear : Discretization
            The linear model about ``(x, w)``.
        rows : ElasticRows or None
            The nonconvex constraints linearised about ``(x, w)``.
        trust_weight : float
            Proximal weight of the trust region.
        virtual : bool
            With the virtual control (always feasible), or with the linearised dynamics
            imposed exactly (a smaller program).
        weights : (ndarray, ndarray), optional
            The L1 penalty weights of the virtual control of every interval and state, shape (N, n_x),
            and of every buffer, shape (R,) (see :meth:`seqcvx.iteration.penalty.Penalty.columns`); by default all
            equal to the ``virtual_weight`` given at construction.
        curvature : Curvature, optional
            The second-order model's blocks (the quadratic ``½ Δẑᵀ H Δẑ`` about the reference).
        correction : (ndarray, ndarray), optional
            A second-order correction: what the linearisation missed at a trial step, shapes
            (N, n_x) for the scaled dynamics and (R,) for the elastic rows, added to the linear
            models' constant terms (see :func:`linearisation_error`).
        mirror : float
            How much of a negative reduced-Hessian eigenvalue the Riccati convexification mirrors
            (``riccati_convexify``'s ``mirror``: 1 mirrors it, 0 lifts it to the floor only).

        Returns
        -------
        ConicProgram
        """
        key = self._key(virtual, rows, curvature)
        if key not in self._layouts:
            self._layouts[key] = self._assemble(virtual, rows, curvature is not None)
        layout = self._layouts[key]
        self._regularisation = self._convexified = None
        sx, sw, N, n = self.model.x_scale, self.model.w_scale, self.problem.N, self.problem.n_x
        A_hat = linear.A * sx[None, None, :] / sx[None, :, None]
        B_hat = linear.B * sw[None, None, :] / sx[None, :, None]
        xs, ws = x / sx, w / sw
        c_hat = linear.flow / sx - np.einsum("kij,kj->ki", A_hat, xs[:-1]) - np.einsum("kij,kj->ki", B_hat, ws)
        layout.A.data[layout.A_pos] = -A_hat
        layout.A.data[layout.B_pos] = -B_hat
        layout.b[: N * n] = c_hat.ravel() if correction is None else (c_hat + correction[0]).ravel()
        if rows is not None:
            layout.A.data[layout.E_pos] = rows.coefficients
            reference = np.concatenate([xs[rows.node], ws[rows.interval]], axis=1)
            layout.b[layout.elastic_rows] = np.einsum("rj,rj->r", rows.coefficients, reference) - rows.value
            if correction is not None:
                layout.b[layout.elastic_rows] -= correction[1]
        weight = 2.0 * trust_weight / N  # (w / N) ||z - r||^2 = ½ zᵀ (2w/N) z - (2w/N) rᵀ z + const
        layout.P.data[:] = layout.P_user + weight * layout.P_diag
        q = layout.q_user.copy()
        q_ref = ws[0, self.problem.n_u:]
        q[layout.prox_cols] -= weight * layout.prox_diag * np.concatenate([xs.ravel(), ws[:, :self.problem.n_u].ravel(),
                                                                          q_ref])
        if curvature is not None:
            try:
                blocks, linear_terms = self._curvature_blocks(layout, curvature, A_hat, B_hat, linear, trust_weight,
                                                              mirror)
                riccati = layout.user_blocks is not None
            except _NotConvexifiable:  # the recursion overflowed: clip the blocks instead
                blocks, linear_terms, riccati = curvature.blocks, np.zeros(curvature.blocks.shape[:2]), False
                self._regularisation = self._convexified = None
            if riccati:  # the blocks already hold the user's cost and the proximal term
                reference = np.zeros(layout.P.shape[0])
                reference[layout.prox_cols] = np.concatenate([xs.ravel(), ws[:, :self.problem.n_u].ravel(), q_ref])
                layout.P.data[:] = 0.0
                quadratic, linear_part = layout.node_quadratic
                q = layout.q_user + linear_part + quadratic @ reference
            # ½ (z - r)ᵀ H (z - r) + gᵀ (z - r) = ½ zᵀ H z - (H r - g)ᵀ z + const, block by block
            np.add.at(layout.P.data, layout.H_pos, blocks[layout.H_mask])
            np.add.at(q, layout.block_cols, linear_terms - np.einsum("bij,bj->bi", blocks, block_steps(xs, ws)))
        if weights is not None:
            if layout.nu is not None:
                q[layout.nu[0]] = q[layout.nu[1]] = weights[0]
            q[layout.buffers] = weights[1]
        return ConicProgram(P=layout.P, q=q, A=layout.A, b=layout.b, cones=layout.cones)

    def _curvature_blocks(self, layout: _Layout, curvature: Curvature, A_hat: np.ndarray, B_hat: np.ndarray,
                          linear: Discretization, trust_weight: float,
                          mirror: float) -> tuple[np.ndarray, np.ndarray]:
        """The curvature blocks and linear terms the program gets: without virtual control and with a
        stage-wise user cost, the exact curvature with the user's cost and the proximal term made convex by
        the Riccati recursion (:func:`~seqcvx.iteration.convexify.riccati_convexify`, kept for a second-order
        correction about the same reference); otherwise each block clipped to be convex."""
        if layout.user_blocks is None:
            return curvature.blocks, np.zeros(curvature.blocks.shape[:2])
        key = (id(curvature), id(linear), id(layout), trust_weight, mirror)
        if self._riccati is None or self._riccati[0] != key:
            self._riccati = (key, self._convexify(layout, curvature, A_hat, B_hat, trust_weight, mirror))
        convex = self._riccati[1]
        # The linear terms follow the reference's own defects, also in a second-order correction: the corrected
        # program then minimises the first one's convex model (measured better on the test set than recomputing
        # the terms for the corrected constants, which lets the correction wander from the first step).
        linear_terms = convex.linear(linear.defect / self.model.x_scale)
        if not np.all(np.isfinite(linear_terms)):
            raise _NotConvexifiable
        self._regularisation, self._convexified = convex.regularisation, convex
        return convex.blocks, linear_terms

    def _convexify(self, layout: _Layout, curvature: Curvature, A_hat: np.ndarray, B_hat: np.ndarray,
                   trust_weight: float, mirror: float) -> Convexified:
        """The exact curvature plus the user's cost and the proximal term, made convex by the Riccati recursion."""
        N, n, n_u = self.problem.N, self.problem.n_x, self.problem.n_u
        G = curvature.raw.copy()
        b, i, j, v = layout.user_blocks
        np.add.at(G, (b, i, j), v)
        off = i != j
        np.add.at(G, (b[off], j[off], i[off]), v[off])
        prox = 2.0 * trust_weight / N
        states, controls = np.arange(n), np.arange(n, n + n_u)
        G[:, states, states] += prox
        G[:-1, controls, controls] += prox
        q = np.arange(n + n_u, G.shape[1])
        G[:-1, q, q] += prox  # w ||dq||^2 = sum over the N intervals of (w / N) ||dq||^2
        try:
            with np.errstate(all="ignore"):
                convex = riccati_convexify(G, A_hat, B_hat, n_u, prox, mirror)
        except (OverflowError, np.linalg.LinAlgError) as exc:
            raise _NotConvexifiable from exc
        if not np.all(np.isfinite(convex.blocks)):
            raise _NotConvexifiable
        return convex

    def solve(self, x: np.ndarray, w: np.ndarray, linear: Discretization, rows: ElasticRows | None,
              trust_weight: float, *, virtual: bool = True, time_limit: float = math.inf,
              weights: tuple[np.ndarray, np.ndarray] | None = None,
              curvature: Curvature | None = None,
              correction: tuple[np.ndarray, np.ndarray] | None = None, mirror: float = 1.0) -> SubproblemSolution:
        """Solve the subproblem about the reference ``(x, w)``.

        Parameters
        ----------
        x : ndarray, shape (N + 1, n_x)
            Reference states.
        w : ndarray, shape (N, n_w)
            Reference extended controls.
        linear : Discretization
            The linear model about ``(x, w)``.
        rows : ElasticRows or None
            The nonconvex constraints linearised about ``(x, w)``.
        trust_weight : float
            Proximal weight ``w``.
        virtual : bool
            Include the virtual control; without it the program is smaller but may be
            infeasible (reported as the status ``"infeasible"``).
        time_limit : float
            Wall-clock limit of the convex solver [s] (status ``"time_limit"`` when reached).
        weights : (ndarray, ndarray), optional
            The L1 penalty weights (see :meth:`program`).
        curvature : Curvature, optional
            The second-order model about the reference.
        correction : (ndarray, ndarray), optional
            A second-order correction of the linear models (see :meth:`program`).
        mirror : float
            The mirrored fraction of negative curvature (see :meth:`program`).

        Returns
        -------
        SubproblemSolution
        """
        problem, model = self.problem, self.model
        N, n = problem.N, problem.n_x
        # A first-order solver need only resolve the step to a fraction of the reference's defect.
        defect = float(np.max(np.abs(linear.defect / model.x_scale)))
        accuracy = float(np.clip(0.01 * defect, 1e-8, 1e-4))
        program = self.program(x, w, linear, rows, trust_weight, virtual=virtual, weights=weights,
                               curvature=curvature, correction=correction, mirror=mirror)
        key = self._key(virtual, rows, curvature)
        if key not in self._backends:
            spare, self._spare = self._spare, None
            self._backends[key] = spare or make_backend(self.backend.name)
        try:
            outcome = self._backends[key].solve(program, accuracy=accuracy, time_limit=time_limit)
        except SolverUnavailableError:
            raise
        except Exception as exc:  # noqa: BLE001 - a solver fault is a failed subproblem, handled by the loop
            del self._backends[key]  # its state is unknown: start afresh next time
            outcome = BackendSolution(f"error: {type(exc).__name__}: {exc}", None, 0.0)
        R = 0 if rows is None else rows.value.size
        if outcome.status not in SOLVED:
            nan = math.nan
            return SubproblemSolution(x=np.full_like(x, nan), w=np.full_like(w, nan), virtual=np.full((N, n), nan),
                                      buffers=np.full(R, nan), cost=nan, step=nan, status=outcome.status,
                                      solver_time=outcome.solver_time)
        z = outcome.z
        layout = self._layouts[key]
        x_hat, u_hat, q_hat = z[self._xcol], z[self._ucol], z[self._qcol]
        w_hat = np.concatenate([u_hat, np.tile(q_hat, (N, 1))], axis=1)
        x_new, w_new = x_hat * model.x_scale, w_hat * model.w_scale
        virtual_control = np.zeros((N, n)) if layout.nu is None else z[layout.nu[0]] - z[layout.nu[1]]
        step = float(max(np.max(np.abs(x_hat - x / model.x_scale)), np.max(np.abs(w_hat - w / model.w_scale))))
        self.user.set_scaled(x_hat, u_hat, q_hat)
        # The solvers' duals y of the rows A z - b: the dynamics rows are -(Φ̂ - x̂_{k+1}) linearised, so the
        # multipliers of Φ̂_k - x̂_{k+1} = 0 are -y; the elastic rows' are y >= 0 as they are.
        dynamics = None if outcome.y is None else -outcome.y[: N * n].reshape(N, n)
        if dynamics is not None and curvature is not None and self._convexified is not None:
            dynamics = self._convexified.multipliers(dynamics, x_hat - x / model.x_scale, w_hat - w / model.w_scale)
        rows_multipliers = None if outcome.y is None or not R else outcome.y[layout.elastic_rows].copy()
        multiplier = math.nan if dynamics is None else float(np.max(np.abs(dynamics)))
        quadratic = 0.0
        if curvature is not None:  # the curvature the program actually minimised on its linearised dynamics
            blocks = curvature.blocks if self._regularisation is None else curvature.raw + self._regularisation
            quadratic = curvature.quadratic(x_hat - x / model.x_scale, w_hat - w / model.w_scale, blocks)
        return SubproblemSolution(x=x_new, w=w_new, virtual=virtual_control, buffers=z[layout.buffers],
                                  cost=self.user.cost(), step=step, status=outcome.status,
                                  solver_time=outcome.solver_time, multiplier=multiplier, curvature=quadratic,
                                  dynamics_multipliers=dynamics, rows_multipliers=rows_multipliers)

    @staticmethod
    def _key(virtual: bool, rows: ElasticRows | None, curvature: Curvature | None) -> tuple[bool, int, bool]:
        """Which fixed-pattern program: with virtual control or not, how many elastic rows, curved or not."""
        return (virtual, 0 if rows is None else rows.value.size, curvature is not None)


def linearisation_error(model: FlowModel, reference_x: np.ndarray, reference_w: np.ndarray, rows: ElasticRows | None,
                        solution: SubproblemSolution, linear: Discretization,
                        trial_rows: ElasticRows | None) -> tuple[np.ndarray, np.ndarray]:
    """What the linear models about a reference missed at a subproblem's solution (scaled units).

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (its scales).
    reference_x : ndarray, shape (N + 1, n_x)
        The node states of the reference the subproblem was built about.
    reference_w : ndarray, shape (N, n_w)
        Its extended controls.
    rows : ElasticRows or None
        Its elastic rows.
    solution : SubproblemSolution
        The subproblem's solution (the trial point).
    linear : Discretization
        The dynamics' linearisation about the trial point (its ``defect`` is the nonlinear one).
    trial_rows : ElasticRows or None
        The nonconvex rows at the trial point (their ``value`` is the nonlinear one).

    Returns
    -------
    dynamics : ndarray, shape (N, n_x)
        The flow's nonlinear value minus its linear model: the trial's defect plus its virtual control.
    rows : ndarray, shape (R,)
        Each row's nonlinear value minus its linear model.
    """
    dynamics = linear.defect / model.x_scale + solution.virtual
    if rows is None:
        return dynamics, np.zeros(0)
    dx, dw = (solution.x - reference_x) / model.x_scale, (solution.w - reference_w) / model.w_scale
    step_rows = np.concatenate([dx[rows.node], dw[rows.interval]], axis=1)
    predicted = rows.value + np.einsum("rj,rj->r", rows.coefficients, step_rows)
    return dynamics, trial_rows.value - predicted
