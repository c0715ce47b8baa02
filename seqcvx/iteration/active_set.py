"""A Newton step on the active set of a quadratic program's solution.

Where the proximal term and the convexified curvature hold the sequential steps short (a tail whose steps gain
twice what their model says, at the trust weight's floor, step after step), the step the exact second-order model
wants is the solution of the *equality-constrained* program

    minimise  ½ zᵀ H z + qᵀ z   subject to  A_a z = b_a,

``H`` the Lagrangian's exact curvature (not made convex, no proximal term) and ``A_a`` the rows the convex
program's solution holds active: its equalities and the inequalities at zero slack or with a positive multiplier.
This module solves that program by its KKT system, as a primal active-set method would: an inactive inequality
the step would break joins the set at the point where it blocks, for at most :data:`ROUNDS` solves; a step still
blocked at the end is cut at its blocking row.  An active inequality whose multiplier comes out negative stays
in the set (measured: dropping it, as a primal active-set method does, took Goddard's singular tail from 37 to
50 iterations, its Newton steps no longer taken); the step then reports no multipliers.  The
cones must be zero and non-negative ones (a QP).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["ActiveSetStep", "active_set_step", "ROUNDS", "MIN_FRACTION", "REGULARISATION"]

#: Most KKT solves of one step (each after the active set changed).
ROUNDS = 4
#: A step cut to less than this fraction of its way by a blocking row is not taken (None).
MIN_FRACTION = 0.1
#: The KKT matrix's diagonal regularisation (+ on the variables, - on the rows): rank-deficient active rows
#: (a bound and a user's row on the same variable) still factor.
REGULARISATION = 1e-10
#: Rounds of iterative refinement of each KKT solve against the unregularised matrix.
REFINEMENTS = 2
#: A row is active where its slack is at most this, relative to ``1 + |b|``, ...
SLACK_TOL = 1e-9
#: ... or its multiplier at least this, relative to ``max(1, |y|)``; one below minus it has the wrong sign.
MULTIPLIER_TOL = 1e-8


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
    """

    z: np.ndarray
    y: np.ndarray | None
    fraction: float


def active_set_step(H: sp.csc_array, q: np.ndarray, A: sp.csc_array, b: np.ndarray, cones: list[tuple],
                    z: np.ndarray, y: np.ndarray, ignored: np.ndarray) -> ActiveSetStep | None:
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

    Returns
    -------
    ActiveSetStep or None
        None where a cone is not a zero or non-negative one, the KKT system is singular or not finite, the
        active set did not settle, or a blocking row cut the step below :data:`MIN_FRACTION`.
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
    active = equality | (inequality & ((slack <= SLACK_TOL * (1.0 + np.abs(b))) | (y > MULTIPLIER_TOL * scale)))
    symmetric = (H + H.T - sp.diags_array(H.diagonal())).tocsc()
    cut: tuple[np.ndarray, float] | None = None  # the last round's step, cut at its blocking row
    for _ in range(ROUNDS):
        rows = np.flatnonzero(active)
        solution = _kkt_solution(symmetric, q, A[rows], b[rows])
        if solution is None:
            return None
        z_new, multipliers = solution
        y_new = np.zeros(b.size)
        y_new[rows] = multipliers
        slack_new = b - A @ z_new
        broken = inequality & ~active & (slack_new < 0.0)
        if not np.any(broken):
            # (Multipliers of the wrong sign: the point is no KKT point of the program, only of its active rows.)
            signed = not np.any(inequality & active & (y_new < -MULTIPLIER_TOL * scale))
            return ActiveSetStep(z_new, y_new if signed else None, 1.0)
        fractions = slack[broken] / (slack[broken] - slack_new[broken])
        fraction = float(np.min(fractions))
        cut = (z + fraction * (z_new - z), fraction)
        active[np.flatnonzero(broken)[fractions <= fraction * (1.0 + 1e-9)]] = True
    if cut is None or cut[1] < MIN_FRACTION:
        return None
    return ActiveSetStep(cut[0], None, cut[1])


def _kkt_solution(H: sp.csc_array, q: np.ndarray, A: sp.csc_array,
                  b: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``(z, y)`` with ``H z + Aᵀ y = -q`` and ``A z = b`` (factored with :data:`REGULARISATION`, refined
    :data:`REFINEMENTS` times), or None."""
    n, m = H.shape[0], A.shape[0]
    K = sp.block_array([[H, A.T], [A, None]], format="csc")
    regularised = (K + sp.diags_array(np.concatenate([np.full(n, REGULARISATION), np.full(m, -REGULARISATION)])))
    rhs = np.concatenate([-q, b])
    try:
        factor = spla.splu(regularised.tocsc())
    except RuntimeError:  # (singular)
        return None
    solution = factor.solve(rhs)
    for _ in range(REFINEMENTS):  # the regularisation's error taken out, where the unregularised system has a solution
        solution = solution + factor.solve(rhs - K @ solution)
    if not np.all(np.isfinite(solution)):
        return None
    return solution[:n], solution[n:]
