"""The layout of the subproblem's fixed-pattern conic program: its columns, rows, cones and sparsity patterns.

:func:`assemble` places the user's canonical form (:class:`~seqcvx.iteration.user_program.ConicForm`) beside
the rows of the linearised dynamics, the initial state, the virtual control ``ν⁺, ν⁻ >= 0``, the elastic
rows of the nonconvex constraints with their buffers, and the finite bounds, and lays out the quadratic
cost: the user's, the proximal diagonal and, for a second-order model, every curvature block.  It
records where each value that changes between iterations sits in the matrices' ``data`` (CSC order), so
that :class:`~seqcvx.iteration.subproblem.Subproblem` only writes new values into fixed positions.

Columns ``z``, in order: the user's (the scaled node variables among them, see :class:`Columns`), then
``ν⁺`` and ``ν⁻`` (N n_x each, only with virtual control), then the R buffers.  Rows: the N n_x dynamics
rows and the n_x initial-state rows, the user's zero rows (the zero cone); then ``-ν <= 0``, ``-s <= 0``,
the R elastic rows, the bounds and the user's non-negative rows (the non-negative cone); then the user's
other cones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import ConstraintError
from ..problem.problem import Problem
from ..transcription.flow_model import FlowModel
from ..transcription.path import ElasticRows
from .user_program import ConicForm

__all__ = ["Columns", "Layout", "assemble", "user_cones", "user_blocks", "terminal_equalities", "positions",
           "on_pattern", "q_bounds"]


@dataclass(frozen=True)
class Columns:
    """Where the scaled node variables sit among the program's columns.

    Attributes
    ----------
    x : ndarray of int, shape (N + 1, n_x)
        The states' columns.
    u : ndarray of int, shape (N, n_u)
        The controls' columns.
    q : ndarray of int, shape (n_q,)
        The columns of the variables constant over the horizon: the parameters, then a free final time.
    w : ndarray of int, shape (N, n_w)
        The extended controls' columns on every interval: ``u``, then ``q``.
    """

    x: np.ndarray
    u: np.ndarray
    q: np.ndarray
    w: np.ndarray

    @classmethod
    def of(cls, problem: Problem, form: ConicForm) -> Columns:
        """The columns of ``problem``'s node variables in the user's canonical form.

        Parameters
        ----------
        problem : Problem
            Its N, n_x, n_u, n_p and whether the final time is free.
        form : ConicForm
            The user's canonical form, whose ``columns`` give each variable's first column (cvxpy
            stores matrices column-major).

        Returns
        -------
        Columns
        """
        N, n, m = problem.N, problem.n_x, problem.n_u
        first = form.columns
        x = first["X"] + np.arange(n)[None, :] * (N + 1) + np.arange(N + 1)[:, None]
        u = first["U"] + np.arange(m)[None, :] * N + np.arange(N)[:, None]
        parts = ([first["P"] + np.arange(problem.n_p)] if problem.n_p else []) + \
            ([[first["T"]]] if problem.free_final_time else [])
        q = np.concatenate(parts).astype(int) if parts else np.zeros(0, dtype=int)
        return cls(x=x, u=u, q=q, w=np.concatenate([u, np.tile(q, (N, 1))], axis=1))


@dataclass
class Layout:
    """One fixed-pattern program and where each iteration writes into it (``n_z`` columns, ``m`` rows).

    Attributes
    ----------
    A : scipy.sparse.csc_array, shape (m, n_z)
        The constraints' matrix, its sorted pattern fixed; the linear models' entries are rewritten.
    b : ndarray, shape (m,)
        The right-hand side; the dynamics' and the elastic rows' entries are rewritten.
    cones : list of tuple
        The cones of the rows in Clarabel's order: ``("zero", size)``, ``("nonneg", size)``, then the user's.
    P : scipy.sparse.csc_array, shape (n_z, n_z)
        The upper triangle of the quadratic cost on its fixed pattern (values written each iteration).
    P_user : ndarray, shape (nnz(P),)
        The user's quadratic cost on ``P``'s pattern.
    P_diag : ndarray, shape (nnz(P),)
        The proximal term's diagonal ``prox_diag`` on ``P``'s pattern.
    q_user : ndarray, shape (n_z,)
        The user's linear cost, with the penalised columns at the ``virtual_weight`` given to :func:`assemble`.
    A_pos : ndarray of int, shape (N, n_x, n_x)
        Where ``-Â_k`` sits in ``A.data``.
    B_pos : ndarray of int, shape (N, n_x, n_w)
        Where ``-B̂_k`` sits in ``A.data``.
    E_pos : ndarray of int, shape (R, n_x + n_w)
        Where the elastic rows' coefficients (over ``x_k`` and ``w_k`` of each row's point) sit in ``A.data``.
    start_pos : ndarray of int, shape (R_h, n_free), or None
        Where the boundary conditions' coefficients on a free start's columns sit (None without both).
    start_cols : ndarray of int, shape (n_free,)
        The free start's components (``problem.free_start``).
    elastic_rows : slice
        The elastic rows among the rows.
    prox_cols : ndarray of int, shape (n_prox,)
        The columns of the proximal term: the states, the controls, then ``q``.
    prox_diag : ndarray, shape (n_prox,)
        Its diagonal: 1 on the states and controls, N on ``q`` (weighted like a whole horizon of them).
    nu : (ndarray, ndarray) or None
        The columns of ``ν⁺`` and ``ν⁻``, shape (N, n_x) each; None without virtual control.
    buffers : ndarray of int, shape (R,)
        The buffers' columns.
    H_pos : ndarray of int, shape (n_H,), or None
        Where the curvature blocks' upper triangles (``H_mask``) sit in ``P.data``; None without curvature.
    H_mask : ndarray of bool, shape (N + 1, n_x + n_w, n_x + n_w), or None
        The upper triangle of each curvature block; None without curvature.
    block_cols : ndarray of int, shape (N + 1, n_x + n_w)
        The columns of each curvature block: ``(x_k, w_k)``, the last ``(x_N, w_{N-1})``.
    user_blocks : (ndarray, ndarray, ndarray, ndarray) or None
        The user's quadratic cost as entries of the curvature blocks (see :func:`user_blocks`), for the
        Riccati recursion; None without curvature, with virtual control, or if the cost lies outside the blocks.
    node_quadratic : (scipy.sparse.csr_array, ndarray) or None
        With ``user_blocks``: the user's cost in the node variables alone (see
        :meth:`~seqcvx.iteration.user_program.ConicForm.node_quadratic`), the quadratic of shape (n_z, n_z)
        and the linear term of shape (n_z,); else None.
    box_cols : ndarray of int, shape (n_b,)
        The columns a hard trust region bounds (states of nodes 1..N, controls, ``q``); empty without one.
    box_rows : slice
        Its rows: ``z <= z̄ + Δ`` for ``box_cols``, then ``-z <= -(z̄ - Δ)`` (empty without one).
    square_pos : ndarray of int, shape (2 N n_x + R,) or (R,)
        Where the diagonal of the penalised columns (``ν⁺``, ``ν⁻``, then the buffers) sits in ``P.data``: zero,
        but for a squared infeasibility (:class:`~seqcvx.iteration.penalty.SquaredInfeasibility`).
    terminal_rows : ndarray, shape (m_N, n_x + n_w)
        The user's linear equalities on the last block's variables alone (see :func:`terminal_equalities`), for
        the Riccati recursion; shape (0, n_x + n_w) without ``user_blocks`` (no Riccati recursion), with cones
        other than the zero and non-negative ones among the user's constraints, or without such equalities.
    """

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
    start_pos: np.ndarray | None
    start_cols: np.ndarray
    elastic_rows: slice
    prox_cols: np.ndarray
    prox_diag: np.ndarray
    nu: tuple[np.ndarray, np.ndarray] | None
    buffers: np.ndarray
    H_pos: np.ndarray | None
    H_mask: np.ndarray | None
    block_cols: np.ndarray
    user_blocks: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None
    node_quadratic: tuple[sp.csr_array, np.ndarray] | None
    box_cols: np.ndarray
    box_rows: slice
    square_pos: np.ndarray
    terminal_rows: np.ndarray


def assemble(problem: Problem, model: FlowModel, form: ConicForm, columns: Columns, *, virtual: bool,
             rows: ElasticRows | None, curved: bool, virtual_weight: float, boxed: bool = False) -> Layout:
    """Build the fixed-pattern program, with or without the virtual-control columns and the curvature blocks.

    Parameters
    ----------
    problem : Problem
        Its grid, bounds, scales and ``x0``.
    model : FlowModel
        The dynamics on extended controls (the scales of ``q``).
    form : ConicForm
        The user's objective and constraints in canonical form.
    columns : Columns
        Where the node variables sit in ``form``.
    virtual : bool
        With the virtual-control columns (always feasible), or with the linearised dynamics imposed exactly.
    rows : ElasticRows or None
        The elastic rows (only their number and points count: their values are written each iteration).
    curved : bool
        With the pattern of the curvature blocks in the quadratic cost.
    virtual_weight : float
        The L1 penalty weight the penalised columns get in ``q_user``.
    boxed : bool
        With the rows of a hard trust region ``|ẑ - z̄̂| <= Δ`` on the states of nodes 1..N (and node 0's free
        ones), the controls and ``q`` (their right-hand sides written each iteration, :attr:`Layout.box_rows`).

    Returns
    -------
    Layout
    """
    N, n, n_w = problem.N, problem.n_x, model.n_w
    dims = form.dims
    xcol, wcol = columns.x, columns.w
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
    fixed = np.flatnonzero(~problem.free_start)
    add(row + np.arange(fixed.size), xcol[0][fixed], 1.0)  # the initial state's fixed components
    row += fixed.size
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
    start_cols = np.flatnonzero(problem.free_start)
    first_S, n_S = placed(), 0  # the boundary conditions' coefficients on a free start's columns
    if R and rows.start is not None and start_cols.size:
        R_h = rows.start.shape[0]
        add(row + R - R_h + np.arange(R_h)[:, None], xcol[0][start_cols][None, :], 1.0)
        n_S = R_h
    row += R
    b_parts = []
    # The state bounds hold at nodes 1..N and at node 0 on the free components of x0 (-1: no column bounded there).
    bounded_x = np.where(np.concatenate([problem.free_start[None, :], np.ones((N, n), dtype=bool)]), xcol, -1)
    for variables, (lower, upper), scale in (
            (bounded_x, problem.x_bounds, problem.x_scale), (columns.u, problem.u_bounds, problem.u_scale),
            (columns.q[None, :], q_bounds(problem), model.w_scale[problem.n_u:])):
        for j in range(scale.size):
            for sign, bound in ((1.0, upper[j]), (-1.0, lower[j])):
                if np.isfinite(bound):
                    where = variables[:, j][variables[:, j] >= 0]
                    add(row + np.arange(where.size), where, sign)
                    b_parts.append(np.full(where.size, sign * bound / scale[j]))
                    row += where.size
    box_cols = np.concatenate([xcol[0][start_cols], xcol[1:].ravel(), columns.u.ravel(), columns.q]) if boxed \
        else np.zeros(0, int)
    box_rows = slice(row, row + 2 * box_cols.size)
    if boxed:  # z <= z̄ + Δ, then -z <= -(z̄ - Δ)
        add(row + np.arange(box_cols.size), box_cols, 1.0)
        add(row + box_cols.size + np.arange(box_cols.size), box_cols, -1.0)
        row += 2 * box_cols.size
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
    b[N * n : N * n + fixed.size] = (problem.x0 / problem.x_scale)[fixed]
    b[user_zero:zero_rows] = form.b[: dims.zero]
    if b_parts:
        b[elastic.stop : box_rows.start] = np.concatenate(b_parts)
    b[user_nonneg:user_rest] = form.b[dims.zero : dims.zero + dims.nonneg]
    b[user_rest:] = form.b[dims.zero + dims.nonneg :]
    cones = [("zero", zero_rows), ("nonneg", n_nu + 2 * R + n_box + dims.nonneg)] + user_cones(dims)

    # Quadratic cost: the user's upper triangle, the proximal diagonal on x, u and q columns and, with the
    # second-order model, the upper triangle of every curvature block over (x_k, w_k) (x_N, w_{N-1} last).
    prox_cols = np.concatenate([xcol.ravel(), columns.u.ravel(), columns.q])
    prox_diag = np.concatenate([np.ones(xcol.size + columns.u.size), np.full(columns.q.size, float(N))])
    P_full = sp.csc_array(sp.block_diag([form.P, sp.csc_array((n_nu + R, n_nu + R))]))
    diag = sp.csc_array((prox_diag, (prox_cols, prox_cols)), shape=(total, total))
    block_cols = np.concatenate([xcol, np.concatenate([wcol, wcol[-1:]])], axis=1)  # (N + 1, n + n_w)
    H_pos = H_mask = None
    # The penalised columns' diagonal, for a restoration's squared infeasibility (zero otherwise).
    penalised = np.concatenate([nu_plus.ravel(), nu_minus.ravel(), buffers]) if virtual else buffers
    structure = abs(P_full) + diag + sp.csc_array((np.ones(penalised.size), (penalised, penalised)),
                                                  shape=(total, total))
    if curved:
        first, second = block_cols[:, :, None], block_cols[:, None, :]
        H_mask = np.broadcast_to(first <= second, (N + 1, n + n_w, n + n_w))  # the upper triangle, once
        upper = (np.broadcast_to(first, H_mask.shape)[H_mask], np.broadcast_to(second, H_mask.shape)[H_mask])
        structure = structure + sp.csc_array((np.ones(upper[0].size), upper), shape=(total, total))
    pattern = structure.tocsc()
    pattern.sort_indices()
    entries, quadratic = None, None
    terminal_rows = np.zeros((0, n + n_w))
    if curved:
        H_pos = positions(upper, pattern)
        original = np.zeros(form.width, dtype=bool)
        original[prox_cols] = True
        quadratic = None if virtual else form.node_quadratic(original)
        if quadratic is not None:
            entries = user_blocks(sp.coo_array(sp.triu(quadratic[0])), block_cols)
        if entries is not None and not user_cones(dims):  # (for the Riccati recursion, which needs the entries)
            # (Not with the user's cones: the rocket landing's glide-slope cone has its apex at the fixed final
            # position, and Clarabel left it violated by 1e-3 with the terminal term in the program.)
            terminal_rows = terminal_equalities(form, block_cols[N])
    q = np.concatenate([form.q, np.zeros(n_nu + R)])
    q[penalised] = virtual_weight
    square_pos = positions((penalised, penalised), pattern)
    return Layout(
        A=A, b=b, cones=cones,
        P=sp.csc_array((np.zeros(pattern.nnz), pattern.indices.copy(), pattern.indptr.copy()),
                       shape=(total, total)),
        P_user=on_pattern(P_full, pattern), P_diag=on_pattern(diag, pattern), q_user=q,
        A_pos=position[first_A : first_A + N * n * n].reshape(N, n, n),
        B_pos=position[first_B : first_B + N * n * n_w].reshape(N, n, n_w),
        E_pos=position[first_E : first_E + R * (n + n_w)].reshape(R, n + n_w),
        start_pos=position[first_S : first_S + n_S * start_cols.size].reshape(n_S, start_cols.size) if n_S else None,
        start_cols=start_cols,
        elastic_rows=elastic, prox_cols=prox_cols, prox_diag=prox_diag, box_cols=box_cols, box_rows=box_rows,
        square_pos=square_pos, terminal_rows=terminal_rows,
        nu=(nu_plus, nu_minus) if virtual else None, buffers=buffers,
        H_pos=H_pos, H_mask=H_mask, block_cols=block_cols, user_blocks=entries,
        node_quadratic=None if entries is None else (
            sp.csr_array(sp.block_diag([quadratic[0], sp.csr_array((n_nu + R, n_nu + R))])),
            np.concatenate([quadratic[1], np.zeros(n_nu + R)])),
    )


def user_cones(dims: object) -> list[tuple]:
    """The cones after the zero and non-negative rows, in cvxpy's order for Clarabel.

    Parameters
    ----------
    dims : object
        cvxpy's cone dimensions (``soc``, ``psd``, ``exp``, ``p3d``, ``pnd``).

    Returns
    -------
    list of tuple
        ``("soc", size)``, ``("psd", size)``, ``("exp", 3 * count)``, ``("pow", 3, alpha)`` entries.

    Raises
    ------
    ConstraintError
        If the user's constraints need generalised power cones.
    """
    cones: list[tuple] = [("soc", d) for d in dims.soc]
    cones += [("psd", d) for d in dims.psd]
    if dims.exp:
        cones.append(("exp", 3 * dims.exp))
    cones += [("pow", 3, alpha) for alpha in dims.p3d]
    if dims.pnd:
        raise ConstraintError("generalised power cones are not supported in constraints.")
    return cones


def user_blocks(P: sp.coo_array, block_cols: np.ndarray) -> tuple[np.ndarray, ...] | None:
    """The user's quadratic cost as entries of the curvature blocks, for the Riccati recursion.

    Parameters
    ----------
    P : scipy.sparse.coo_array, shape (n_z, n_z)
        The upper triangle of the user's quadratic cost.
    block_cols : ndarray of int, shape (n_blocks, size)
        The columns of each block.

    Returns
    -------
    (ndarray, ndarray, ndarray, ndarray) or None
        ``(block, i, j, value)``, shape (nnz(P),) each: every entry in the first block that holds both its
        columns, at row ``i`` and column ``j`` of that block; None if an entry lies in no block (a cost coupling
        different intervals, or the user's auxiliary variables), so that it cannot join the Riccati recursion.
    """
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


def terminal_equalities(form: ConicForm, columns: np.ndarray) -> np.ndarray:
    """The user's equality rows on the last curvature block's variables alone, as unit rows over that block.

    A terminal condition such as ``X[-1, 0] == D`` fixes ``C δ_N`` in every subproblem, so that any multiple of
    ``‖C δ_N‖²`` is a constant on its feasible set: the Riccati recursion may add one to the last block (see
    :class:`~seqcvx.iteration.curvature_terms.CurvatureTerms`) to see the terminal conditions it otherwise ignores.

    Parameters
    ----------
    form : ConicForm
        The user's canonical form (its zero-cone rows come first).
    columns : ndarray of int, shape (n_b,)
        The last block's columns: ``(x_N, u_{N-1}, q)``.

    Returns
    -------
    ndarray, shape (m_N, n_b)
        One row of unit norm per equality whose entries all lie in ``columns`` (none: shape (0, n_b)).
    """
    rows = sp.csr_array(form.A[: form.dims.zero])
    rows.eliminate_zeros()
    place = np.full(form.width, -1)
    place[columns] = np.arange(columns.size)
    entries = rows.tocoo()
    outside = np.bincount(entries.row[place[entries.col] < 0], minlength=rows.shape[0])
    inside = np.flatnonzero((outside == 0) & (np.diff(rows.indptr) > 0))
    C = np.zeros((inside.size, columns.size))
    taken = np.isin(entries.row, inside)
    C[np.searchsorted(inside, entries.row[taken]), place[entries.col[taken]]] = entries.data[taken]
    return C / np.linalg.norm(C, axis=1, keepdims=True)


def positions(entries: tuple[np.ndarray, np.ndarray], pattern: sp.csc_array) -> np.ndarray:
    """Where the entries ``(rows, cols)`` sit in ``pattern.data`` (CSC order).

    Parameters
    ----------
    entries : (ndarray, ndarray)
        The entries' rows and columns, shape (n_e,) each; every one must be in the pattern.
    pattern : scipy.sparse.csc_array
        A matrix with sorted indices.

    Returns
    -------
    ndarray of int, shape (n_e,)
    """
    lookup = sp.csc_array((np.arange(1, pattern.nnz + 1, dtype=float), pattern.indices, pattern.indptr),
                          shape=pattern.shape)
    if not entries[0].size:
        return np.zeros(0, dtype=np.int64)
    return np.asarray(lookup[entries[0], entries[1]]).astype(np.int64) - 1


def on_pattern(matrix: sp.csc_array, pattern: sp.csc_array) -> np.ndarray:
    """Values of ``matrix`` laid out on ``pattern``'s CSC structure (zeros where absent).

    Parameters
    ----------
    matrix : scipy.sparse.csc_array
        Its entries must all lie in the pattern (duplicates are summed).
    pattern : scipy.sparse.csc_array
        A matrix of the same shape with sorted indices.

    Returns
    -------
    ndarray, shape (nnz(pattern),)
    """
    coo = sp.coo_array(matrix)
    out = np.zeros(pattern.nnz)
    np.add.at(out, positions((coo.row, coo.col), pattern), coo.data)
    return out


def q_bounds(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the variables constant over the horizon: the parameters, then a free final time.

    Parameters
    ----------
    problem : Problem
        Its ``p_bounds`` and ``final_time_bounds``.

    Returns
    -------
    lower, upper : ndarray, shape (n_q,)
    """
    lower, upper = problem.p_bounds
    if problem.free_final_time:
        low, high = problem.final_time_bounds
        lower, upper = np.append(lower, low), np.append(upper, high)
    return lower, upper
