"""The curvature a subproblem's program carries: the second-order model made convex, and what that changed.

Without virtual control and with a stage-wise user cost, the exact curvature of the Lagrangian plus the
user's quadratic cost and the proximal term is made convex by the Riccati recursion of
:mod:`seqcvx.iteration.convexify` (unchanged on the linearised dynamics wherever the reduced Hessians are
positive definite; the user's terminal equalities, which the recursion would not see, enter it as a multiple of
``‖C δ_N‖²``, a constant where they hold); the recursion is kept for a second-order correction about the same
reference.  Otherwise,
or when the recursion overflows, each block of :class:`~seqcvx.iteration.curvature.Curvature` clipped to be
convex is used.  What the convex form added to the exact curvature (its regularisation) is kept, for the
step's model of the merit and for the multipliers of the exact program.
"""

from __future__ import annotations

import numpy as np

from ..problem.problem import Problem
from ..transcription.discretize import Discretization
from ..transcription.flow_model import FlowModel
from .convexify import Convexified, riccati_convexify
from .curvature import Curvature
from .layout import Layout

__all__ = ["CurvatureTerms", "TERMINAL_WEIGHT"]

#: The weight of the user's terminal equalities' ``‖C δ_N‖²`` in the Riccati recursion where it would lift a stage
#: without them, relative to the largest entry of the blocks: a constant on the program's feasible set that lets the
#: recursion see the conditions (the electric vehicle's reduced Hessian is positive definite with its terminal
#: position and speed fixed, not without; 10 was too little for the hanging chain, 1000 too much for Goddard's).
TERMINAL_WEIGHT = 100.0


class _NotConvexifiable(ArithmeticError):
    """The Riccati recursion of the convexification overflowed."""


class CurvatureTerms:
    """The curvature blocks and linear terms of the programs of one subproblem, and what they regularised.

    Parameters
    ----------
    problem : Problem
        Its N, n_x and n_u.
    model : FlowModel
        The dynamics on extended controls (the states' scales).

    Attributes
    ----------
    regularisation : ndarray, shape (N + 1, n_b, n_b), or None
        What the last Riccati convexification added to the exact curvature; None when the last blocks were
        clipped instead (their own ``blocks`` are what the program minimised).
    convexified : Convexified or None
        The last Riccati convexification; None when the last blocks were clipped.
    """

    def __init__(self, problem: Problem, model: FlowModel) -> None:
        self.problem = problem
        self.model = model
        self.regularisation: np.ndarray | None = None
        self.convexified: Convexified | None = None
        self._riccati: tuple[tuple, Convexified] | None = None

    def terms(self, layout: Layout, curvature: Curvature, A_hat: np.ndarray, B_hat: np.ndarray,
              linear: Discretization, trust_weight: float, mirror: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """The curvature blocks and linear terms the program gets, and whether they come from the Riccati recursion.

        With the Riccati recursion (``layout.user_blocks`` present) the blocks already hold the user's cost
        and the proximal term; its result is kept for a second-order correction about the same reference
        (the same ``curvature``, ``linear``, ``layout``, ``trust_weight`` and ``mirror``).  If the recursion
        overflows, the clipped blocks are used instead.

        Parameters
        ----------
        layout : Layout
            The program's layout (its ``user_blocks``: whether the Riccati recursion applies).
        curvature : Curvature
            The second-order model about the reference.
        A_hat : ndarray, shape (N, n_x, n_x)
            The scaled linearised dynamics' state matrices.
        B_hat : ndarray, shape (N, n_x, n_w)
            Their extended-control matrices.
        linear : Discretization
            The linear model about the reference (its ``defect`` gives the linear terms).
        trust_weight : float
            The proximal weight ``w``.
        mirror : float
            The mirrored fraction of negative curvature (``riccati_convexify``'s ``mirror``).

        Returns
        -------
        blocks : ndarray, shape (N + 1, n_b, n_b)
            Convex blocks over ``(x_k, w_k)`` (``(x_N, w_{N-1})`` last).
        linear_terms : ndarray, shape (N + 1, n_b)
            Their linear terms in the steps (zero for clipped blocks).
        riccati : bool
            Whether they come from the Riccati recursion (they then hold the user's cost and the proximal term).
        """
        self.regularisation = self.convexified = None
        if layout.user_blocks is None:
            return curvature.blocks, np.zeros(curvature.blocks.shape[:2]), False
        try:
            key = (id(curvature), id(linear), id(layout), trust_weight, mirror)
            if self._riccati is None or self._riccati[0] != key:
                self._riccati = (key, self._convexify(layout, curvature, A_hat, B_hat, trust_weight, mirror))
            convex = self._riccati[1]
            # The linear terms follow the reference's own defects, also in a second-order correction: the
            # corrected program then minimises the first one's convex model (measured better on the test set than
            # recomputing the terms for the corrected constants, which lets the correction wander from the step).
            linear_terms = convex.linear(linear.defect / self.model.x_scale)
            if not np.all(np.isfinite(linear_terms)):
                raise _NotConvexifiable
        except _NotConvexifiable:  # the recursion overflowed: clip the blocks instead
            return curvature.blocks, np.zeros(curvature.blocks.shape[:2]), False
        self.regularisation, self.convexified = convex.regularisation, convex
        return convex.blocks, linear_terms, True

    def multipliers(self, dynamics: np.ndarray, dx: np.ndarray, dw: np.ndarray) -> np.ndarray:
        """The multipliers of the scaled dynamics in the exact program, from those of the last program solved.

        Parameters
        ----------
        dynamics : ndarray, shape (N, n_x)
            The multipliers of ``Φ̂_k − x̂_{k+1} = 0`` the solver returned.
        dx : ndarray, shape (N + 1, n_x)
            The step's scaled states.
        dw : ndarray, shape (N, n_w)
            The step's scaled extended controls.

        Returns
        -------
        ndarray, shape (N, n_x)
            ``dynamics`` unchanged after clipped blocks; after the Riccati recursion, plus the gradient of the
            cost-to-go it moved between the blocks (:meth:`~seqcvx.iteration.convexify.Convexified.multipliers`).
        """
        return dynamics if self.convexified is None else self.convexified.multipliers(dynamics, dx, dw)

    def quadratic(self, curvature: Curvature, dx: np.ndarray, dw: np.ndarray) -> float:
        """The curvature term ``½ Δẑᵀ H Δẑ`` the last program minimised, on its linearised dynamics.

        Parameters
        ----------
        curvature : Curvature
            The second-order model the program was built with.
        dx : ndarray, shape (N + 1, n_x)
            The step's scaled states.
        dw : ndarray, shape (N, n_w)
            The step's scaled extended controls.

        Returns
        -------
        float
            With the exact curvature plus the Riccati recursion's regularisation, else with the clipped blocks.
        """
        blocks = curvature.blocks if self.regularisation is None else curvature.raw + self.regularisation
        return curvature.quadratic(dx, dw, blocks)

    def _convexify(self, layout: Layout, curvature: Curvature, A_hat: np.ndarray, B_hat: np.ndarray,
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
        free = self.problem.free_start
        convex = _recursion(G, A_hat, B_hat, n_u, prox, mirror, free)
        C = layout.terminal_rows
        if C.size and (convex is None or np.any(convex.regularisation)):
            # The recursion had to lift a stage (or overflowed) without the terminal equalities, which it does not
            # see: their ‖C δ_N‖², a constant where they hold (see terminal_equalities), may make it exact, and is
            # kept where it does (only then: the large term costs an interior-point solver accuracy, Clarabel's on
            # the car at N = 20 1e-6; and one that still lifts is no better measured on the development part).
            G[N] += TERMINAL_WEIGHT * float(np.abs(G).max()) * (C.T @ C)
            terminal = _recursion(G, A_hat, B_hat, n_u, prox, mirror, free)
            if terminal is not None and not np.any(terminal.regularisation):
                convex = terminal
        if convex is None:
            raise _NotConvexifiable
        return convex


def _recursion(G: np.ndarray, A_hat: np.ndarray, B_hat: np.ndarray, n_u: int, floor: float,
               mirror: float, free_start: np.ndarray) -> Convexified | None:
    """:func:`~seqcvx.iteration.convexify.riccati_convexify`, or None where it overflows or is not finite."""
    try:
        with np.errstate(all="ignore"):
            convex = riccati_convexify(G, A_hat, B_hat, n_u, floor, mirror, free_start)
    except (OverflowError, np.linalg.LinAlgError):
        return None
    return convex if np.all(np.isfinite(convex.blocks)) else None

