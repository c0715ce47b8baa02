"""A Newton step on the active set of a quadratic program's solution.

Where the proximal term and the convexified curvature hold the sequential steps short (a tail whose steps gain
twice what their model says, at the trust weight's floor, step after step), the step the exact second-order model
wants is the solution of the *equality-constrained* program

    minimise  ½ zᵀ H z + qᵀ z   subject to  A_a z = b_a,

``H`` the Lagrangian's exact curvature (not made convex, no proximal term) and ``A_a`` the rows the convex
program's solution holds active: its equalities and the inequalities at zero slack or with a positive multiplier.
This module solves that program by its KKT system, as a primal active-set method would: an inactive inequality
the step would break joins the set at the point where it blocks, for at most :data:`ROUNDS` solves; a step still
blocked at the end is cut at its blocking row.  The rows that join are bordered onto the first round's
factorisation (:class:`BorderedFactor`: a Schur complement of the joined rows) rather than factored again.  An
active inequality whose multiplier comes out negative stays in the set (measured: dropping it, as a primal
active-set method does, took Goddard's singular tail from 37 to 50 iterations, its Newton steps no longer taken);
the step then reports no multipliers.  The cones must be zero and non-negative ones (a QP).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["ActiveSetStep", "BorderedFactor", "BorderedMatrix", "KKTSystem", "active_set_step", "ROUNDS",
           "MIN_FRACTION", "REGULARISATION", "BORDER"]

#: Most KKT solves of one step (each after the active set changed).  The blocking rows of a singular arc join a few
#: at a time, the cut fraction growing round by round (Goddard's: 0.012, 0.042, 0.11, 0.32 ...): with 4, 16 of its
#: 28 steps were cut below MIN_FRACTION and not taken, 39 iterations; with 8, 22 (the tuned / development /
#: validation parts 330 / 639 / 234 -> 313 / 638 / 232 iterations, nothing else changed; 6: Goddard 24, 12 and 16:
#: 23).  Joining every broken row at once instead of the first to block: Goddard 50, the cart pendulum 60 -> 67.
ROUNDS = 8
#: A step cut to less than this fraction of its way by a blocking row is not taken (None).
MIN_FRACTION = 0.1
#: The KKT matrix's diagonal regularisation (+ on the variables, - on the rows): rank-deficient active rows
#: (a bound and a user's row on the same variable) still factor.
REGULARISATION = 1e-10
#: Most rows bordered onto a factorisation before the KKT matrix is factored whole again.
BORDER = 64
#: Rounds of iterative refinement of each KKT solve against the unregularised matrix.
REFINEMENTS = 2
#: A KKT solution is kept where it meets its system to this, relative to ``max(1, |rhs|)``.
RESIDUAL_TOL = 1e-9
#: A row is active where its slack is at most this, relative to ``1 + |b|``, ...
SLACK_TOL = 1e-9
#: ... or its multiplier at least this, relative to ``max(1, |y|)``; one below minus it has the wrong sign.
MULTIPLIER_TOL = 1e-8


class BorderedFactor:
    """A regularised KKT factorisation bordered by rows that joined the active set since it was factored.

    With ``K₀`` the factored matrix and ``E = [C, 0]`` the joined rows ``C`` (k of them) padded to its size, the
    regularised system ``[[K₀, Eᵀ], [E, -δI]]`` is solved through the Schur complement ``E K₀⁻¹ Eᵀ + δI``
    (k × k, dense): one solve with ``K₀``'s factors and one with the Schur complement's instead of a
    factorisation of the whole.

    Parameters
    ----------
    base : scipy.sparse.linalg.SuperLU
        ``K₀``'s factorisation, shape (s, s).
    border : scipy.sparse.csr_array, shape (k, n)
        The joined rows ``C`` (over the n variables, the first n of the s unknowns).

    Attributes
    ----------
    border : scipy.sparse.csr_array, shape (k, s)
        ``E``.
    finite : bool
        Whether the Schur complement's factors are finite (a singular one gives solutions the refinement rejects).
    """

    def __init__(self, base: spla.SuperLU, border: sp.csr_array) -> None:
        self.base = base
        self.size = base.shape[0]
        self.border = sp.csr_array((border.data, border.indices, border.indptr), shape=(border.shape[0], self.size))
        self.within = np.asarray(base.solve(self.border.T.toarray()))  # K₀⁻¹ Eᵀ, shape (s, k)
        schur = self.border @ self.within + REGULARISATION * np.eye(border.shape[0])  # (the rows' -δ moved across)
        with warnings.catch_warnings():  # (a singular one leaves its solutions to the refinement's check)
            warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
            self.schur = scipy.linalg.lu_factor(schur, check_finite=False)
        self.finite = bool(np.all(np.isfinite(self.schur[0])))

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """The regularised system's solution for ``rhs``.

        Parameters
        ----------
        rhs : ndarray, shape (s + k,) or (s + k, r)
            The right-hand side(s): the base system's rows, then the joined rows'.

        Returns
        -------
        ndarray, shape of ``rhs``
            The unknowns in the same order.
        """
        first = np.asarray(self.base.solve(rhs[: self.size]))
        joined = scipy.linalg.lu_solve(self.schur, self.border @ first - rhs[self.size:], check_finite=False)
        return np.concatenate([first - self.within @ joined, joined])


class BorderedMatrix:
    """``[[M₀, Eᵀ], [E, 0]]`` as a product only: the unregularised KKT matrix of a :class:`BorderedFactor`.

    Parameters
    ----------
    base : scipy.sparse.csc_array, shape (s, s)
        ``M₀``.
    border : scipy.sparse.csr_array, shape (k, s)
        ``E``.
    """

    def __init__(self, base: sp.csc_array, border: sp.csr_array) -> None:
        self.base, self.border, self.border_t = base, border, border.T.tocsr()
        self.shape = (base.shape[0] + border.shape[0],) * 2

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        size = self.base.shape[0]
        return np.concatenate([self.base @ x[:size] + self.border_t @ x[size:], self.border @ x[:size]])


@dataclass(frozen=True)
class KKTSystem:
    """A factored KKT matrix of the quadratic on one set of active rows, for further right-hand sides.

    Attributes
    ----------
    active : ndarray of bool, shape (m,)
        The rows it holds as equalities.
    rows : ndarray of int, shape (m_a,)
        Those rows in the order of the matrix's multipliers (a bordered factorisation's joined rows last).
    matrix : scipy.sparse.csc_array or BorderedMatrix, shape (n + m_a, n + m_a)
        ``[[H, A_aᵀ], [A_a, 0]]`` unregularised (the refinement's residuals are taken against it).
    factor : scipy.sparse.linalg.SuperLU or BorderedFactor
        Its regularised factorisation.
    root : KKTSystem or None
        The system factored whole that ``factor`` borders (None: this one is).
    """

    active: np.ndarray
    rows: np.ndarray
    matrix: sp.csc_array | BorderedMatrix
    factor: spla.SuperLU | BorderedFactor = field(repr=False)
    root: KKTSystem | None = field(default=None, repr=False)

    def solve(self, q: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """``(z, y)`` with ``H z + A_aᵀ y = -q``, ``A_a z = b_a`` (``b`` of all m rows), refined :data:`REFINEMENTS`
        times; None where the refined solution is not finite or does not meet the system to :data:`RESIDUAL_TOL`.

        Parameters
        ----------
        q : ndarray, shape (n,)
            The linear cost.
        b : ndarray, shape (m,)
            The right-hand sides of all rows (the active ones are used).

        Returns
        -------
        (ndarray, ndarray) or None
            The variables, shape (n,), and the active rows' multipliers, shape (m_a,), in the order of ``rows``.
        """
        rhs = np.concatenate([-q, b[self.rows]])
        with np.errstate(all="ignore"):
            solution = self.factor.solve(rhs)
            for _ in range(REFINEMENTS):  # the regularisation's error taken out where the system has a solution
                solution = solution + self.factor.solve(rhs - self.matrix @ solution)
            residual = np.max(np.abs(self.matrix @ solution - rhs), initial=0.0)
        if not np.all(np.isfinite(solution)) or residual > RESIDUAL_TOL * max(1.0, np.max(np.abs(rhs), initial=0.0)):
            return None
        return solution[: q.size], solution[q.size:]


@dataclass(frozen=True)
class ActiveSetStep:
    """The point an active-set Newton step reaches.

    Attributes
    ----------
    z : ndarray, shape (n,)
        The program's variables there.
    y : ndarray, shape (m,) or None
        Its multipliers in Clarabel's convention (``H z + q + Aᵀ y = 0``, zero on inactive rows); None where the
        step was cut at a blocking row (the point solves no KKT system) or an active inequality's is negative.
    fraction : float
        The fraction of the way from the program's solution to the equality-constrained one taken (1: whole).
    system : KKTSystem
        The last KKT system solved (its active rows and factorisation), where a second-order correction starts.
    """

    z: np.ndarray
    y: np.ndarray | None
    fraction: float
    system: KKTSystem = field(repr=False)


def active_set_step(H: sp.csc_array, q: np.ndarray, A: sp.csc_array, b: np.ndarray, cones: list[tuple],
                    z: np.ndarray, y: np.ndarray, ignored: np.ndarray, *,
                    start: KKTSystem | None = None) -> ActiveSetStep | None:
    """The equality-constrained minimiser of ``½ zᵀ H z + qᵀ z`` on the active set of the solution ``(z, y)``.

    Parameters
    ----------
    H : scipy.sparse.csc_array, shape (n, n)
        The upper triangle of the quadratic (any inertia).
    q : ndarray, shape (n,)
        The linear cost.
    A : scipy.sparse.csc_array, shape (m, n)
        The rows ``A z + s = b``, ``s`` in ``cones``.
    b : ndarray, shape (m,)
        Their right-hand side.
    cones : list of tuple
        ``("zero", size)`` and ``("nonneg", size)`` in row order.
    z : ndarray, shape (n,)
        A solution of the program (any quadratic) that meets every row.
    y : ndarray, shape (m,)
        Its multipliers (Clarabel's convention).
    ignored : ndarray of bool, shape (m,)
        Inequality rows neither made active nor enforced (a hard trust region's).
    start : KKTSystem, optional
        A system of the same ``H`` and ``A`` (another step's, whose ``b`` differed: a second-order correction's
        first), whose active rows and factorisation the first round takes instead of ``(z, y)``'s.

    Returns
    -------
    ActiveSetStep or None
        None where a cone is not a zero or non-negative one, the KKT system is singular or not finite, or a
        blocking row cut the step below :data:`MIN_FRACTION`.
    """
    if any(kind not in ("zero", "nonneg") for kind, *_ in cones):
        return None
    equality = np.zeros(b.size, dtype=bool)
    row = 0
    for kind, size, *_ in cones:
        equality[row: row + size] = kind == "zero"
        row += size
    inequality = ~equality & ~ignored
    slack = b - A @ z
    scale = max(1.0, float(np.max(np.abs(y), initial=0.0)))
    if start is None:
        active = equality | (inequality & ((slack <= SLACK_TOL * (1.0 + np.abs(b))) | (y > MULTIPLIER_TOL * scale)))
    else:
        active = start.active.copy()
    upper = H.tocoo()  # the whole quadratic as triplets: the upper triangle, and its strict part mirrored
    strict = upper.row != upper.col
    quadratic = (np.concatenate([upper.row, upper.col[strict]]), np.concatenate([upper.col, upper.row[strict]]),
                 np.concatenate([upper.data, upper.data[strict]]))
    rows_of = A.tocsr()
    system = start
    cut: tuple[np.ndarray, float] | None = None  # the last round's step, cut at its blocking row
    for _ in range(ROUNDS):
        if system is None or not np.array_equal(system.active, active):
            system = _kkt_system(quadratic, rows_of, active, base=system)
        solution = None if system is None else system.solve(q, b)
        if solution is None and system is not None and system.root is not None:  # the border failed: factor whole
            system = _kkt_system(quadratic, rows_of, active)
            solution = None if system is None else system.solve(q, b)
        if solution is None:  # (the diagonal pivots did not hold: partial pivoting)
            system = _kkt_system(quadratic, rows_of, active, pivoting=True)
            solution = None if system is None else system.solve(q, b)
        if solution is None:
            return None
        z_new, multipliers = solution
        y_new = np.zeros(b.size)
        y_new[system.rows] = multipliers
        slack_new = b - A @ z_new
        broken = inequality & ~active & (slack_new < 0.0)
        if not np.any(broken):
            # (Multipliers of the wrong sign: the point is no KKT point of the program, only of its active rows.)
            signed = not np.any(inequality & active & (y_new < -MULTIPLIER_TOL * scale))
            return ActiveSetStep(z_new, y_new if signed else None, 1.0, system)
        fractions = slack[broken] / (slack[broken] - slack_new[broken])
        fraction = float(np.min(fractions))
        cut = (z + fraction * (z_new - z), fraction)
        active[np.flatnonzero(broken)[fractions <= fraction * (1.0 + 1e-9)]] = True
    if cut is None or cut[1] < MIN_FRACTION:
        return None
    return ActiveSetStep(cut[0], None, cut[1], system)


def _kkt_system(quadratic: tuple[np.ndarray, np.ndarray, np.ndarray], A: sp.csr_array, active: np.ndarray, *,
                pivoting: bool = False, base: KKTSystem | None = None) -> KKTSystem | None:
    """The KKT system of the symmetric quadratic ``quadratic`` (its triplets: rows, columns, values, of shape (n, n))
    on the rows ``active`` of ``A`` (shape (m, n)), factored with :data:`REGULARISATION`; None where it is singular.

    The matrix is assembled from triplets once (its diagonal explicit, zeros included, so that the regularised
    matrix is the same pattern with its diagonal moved).  Without ``pivoting`` the factorisation pivots on the
    diagonal in a symmetric ordering (SuperLU's symmetric mode: the ducted fan's KKT matrices of 2000 rows in 1.4 ms
    and 26k entries, against 7 ms and 190k with threshold pivoting, the refined solutions as accurate); with it, by
    partial pivoting.  Given the ``base`` system of a subset of ``active`` (the round before, whose blocking rows
    have joined), at most :data:`BORDER` rows in all are bordered onto its factorisation (:class:`BorderedFactor`)
    instead (the cart pendulum's 200 factorisations in 40 steps took half its Newton steps' time).
    """
    n = A.shape[1]
    root = None if base is None else base.root or base
    if root is not None and not pivoting and np.all(active[root.active]):
        joined = np.flatnonzero(active & ~root.active)
        if joined.size <= BORDER:
            factor = BorderedFactor(root.factor, A[joined])
            if factor.finite:
                return KKTSystem(active.copy(), np.concatenate([root.rows, joined]),
                                 BorderedMatrix(root.matrix, factor.border), factor, root)
    rows = np.flatnonzero(active)
    matrix = _kkt_matrix(quadratic, A, rows)
    size = matrix.shape[0]
    on_diagonal = matrix.indices == np.repeat(np.arange(size), np.diff(matrix.indptr))
    regularised = matrix.copy()
    regularised.data[on_diagonal] += np.where(np.arange(size) < n, REGULARISATION, -REGULARISATION)
    options = {} if pivoting else {"diag_pivot_thresh": 0.0, "options": {"SymmetricMode": True}}
    try:
        return KKTSystem(active.copy(), rows, matrix, spla.splu(regularised, **options))
    except RuntimeError:  # (singular)
        return None


def _kkt_matrix(quadratic: tuple[np.ndarray, np.ndarray, np.ndarray], A: sp.csr_array,
                rows: np.ndarray) -> sp.csc_array:
    """``[[H, A_aᵀ], [A_a, 0]]`` with the rows ``rows`` of ``A`` in that order, its diagonal explicit (zeros
    included), unregularised."""
    n = A.shape[1]
    A_active = A[rows].tocoo()
    size = n + A_active.shape[0]
    diagonal = np.arange(size)
    entry_rows = np.concatenate([quadratic[0], A_active.row + n, A_active.col, diagonal])
    cols = np.concatenate([quadratic[1], A_active.col, A_active.row + n, diagonal])
    values = np.concatenate([quadratic[2], A_active.data, A_active.data, np.zeros(size)])
    matrix = sp.csc_array((values, (entry_rows, cols)), shape=(size, size))
    matrix.sum_duplicates()
    return matrix
