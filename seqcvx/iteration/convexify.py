"""The Riccati convexification: an indefinite stage-wise quadratic made convex without changing it on the dynamics.

The sparsity-preserving convexification of Verschueren, Zanon, Quirynen and Diehl (SIAM J. Optim.
27(3), 2017), as acados' ``CONVEXIFY``.  A quadratic ``Σ_b ½ δ_bᵀ G_b δ_b`` over the blocks of
:mod:`seqcvx.iteration.curvature` (block ``k < N`` over ``(δx_k, δu_k, δq)``, block ``N`` over
``(δx_N, δu_{N-1}, δq)``, ``q`` the variables shared by every interval: the parameters and a free
final time) is rewritten, wherever the linearised dynamics
``δx_{k+1} = A_k δx_k + B_k δw_k + d_k`` hold, as an equal sum of positive semidefinite blocks: a
backward Riccati recursion over the stages (the state augmented by ``q``, which stays constant)
moves each stage's cost-to-go ``½ ξᵀ P_k ξ`` from one block to the one before.  Provided every
stage's reduced Hessian ``M_uu`` (and finally ``P_0`` on ``q`` and a free start's components) is positive
definite, nothing else
changes: the convex quadratic program has the solution of the nonconvex one — the Newton step of
sequential quadratic programming, where clipping eigenvalues block by block would leave a
first-order step.  A stage whose ``M_uu`` is not positive definite gets its negative curvature
mirrored (its smallest eigenvalue raised to ``|λ|``, at least to a floor): the only change to the
quadratic, reported as :attr:`Convexified.regularisation`.  ``mirror`` scales that lift: 1 mirrors,
0 only lifts to the floor (the caller lowers it when the mirrored curvature, not the trust region, is
what holds the steps back); the same for ``P_0``'s (a free start's components are tied to the last node by the
links of :class:`~seqcvx.Phases`, which the recursion does not see: mirrored whole, their negative curvature held
two least-time phases around a disc at ρ = 0.2 for 100 iterations).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .riccati_kernel import MAX_CONTROLS, riccati_kernel

__all__ = ["Convexified", "riccati_convexify", "RELATIVE_FLOOR", "GROWTH"]

#: Smallest eigenvalue kept in a reduced Hessian, relative to its stage's largest entry.
RELATIVE_FLOOR = 1e-6
#: A cost-to-go this many times larger than the largest block means the recursion is blowing up.
GROWTH = 1e6


@dataclass(frozen=True)
class Convexified:
    """An equivalent convex form of a stage-wise quadratic on the linearised dynamics.

    Attributes
    ----------
    blocks : ndarray, shape (N + 1, n_b, n_b)
        Positive semidefinite blocks, ordered as the input's (block ``N`` is zero: it is folded
        into block ``N - 1``).
    regularisation : ndarray, shape (N + 1, n_b, n_b)
        What was added to the input's blocks where a reduced Hessian was not positive definite (zero
        elsewhere): on the dynamics the convex form equals the input plus this.
    cost_to_go : ndarray, shape (N + 1, n_x + n_q, n_x + n_q)
        The Riccati matrices ``P_k`` over the augmented state ``(x, q)`` (``P_N = 0``).
    terminal : ndarray, shape (n_b, n_b)
        The input's block ``N``, folded into block ``N - 1``.
    A : ndarray, shape (N, n_x, n_x)
        The dynamics' state matrices the form was built for.
    B : ndarray, shape (N, n_x, n_w)
        Their extended-control matrices, columns ``(u, q)``.
    """

    blocks: np.ndarray
    regularisation: np.ndarray
    cost_to_go: np.ndarray
    terminal: np.ndarray
    A: np.ndarray
    B: np.ndarray

    def linear(self, d: np.ndarray) -> np.ndarray:
        """The blocks' linear terms (in the steps) for the dynamics' constant terms ``d``.

        Moving ``½ ξ_{k+1}ᵀ P_{k+1} ξ_{k+1}`` into block ``k`` with ``ξ_{k+1} = E_k δ_k + (d_k, 0)``
        brings the linear term ``E_kᵀ P_{k+1} (d_k, 0)``; folding block ``N`` brings ``Tᵀ G_N (d_{N-1}, 0)``.

        Parameters
        ----------
        d : ndarray, shape (N, n_x)
            The constant terms of ``δx_{k+1} = A_k δx_k + B_k δw_k + d_k`` (the reference's scaled
            defects, plus a second-order correction where there is one).

        Returns
        -------
        ndarray, shape (N + 1, n_b)
        """
        N, n = d.shape
        P = self.cost_to_go[1:N]  # P_{k+1} for k = 0 .. N - 2 (P_N = 0)
        v = np.einsum("kij,kj->ki", P[:, :, :n], d[: N - 1])  # P_{k+1} (d_k, 0): (N - 1, n + n_q)
        linear = np.zeros((N + 1, n + self.B.shape[2]))
        linear[: N - 1, :n] = np.einsum("kji,kj->ki", self.A[: N - 1], v[:, :n])
        linear[: N - 1, n:] = np.einsum("kji,kj->ki", self.B[: N - 1], v[:, :n])
        n_q = P.shape[1] - n
        if n_q:
            linear[: N - 1, linear.shape[1] - n_q :] += v[:, n:]
        T = _fold(self.A[-1], self.B[-1])
        linear[N - 1] += T.T @ self.terminal @ np.r_[d[-1], np.zeros(self.B.shape[2])]
        return linear

    def multipliers(self, shifted: np.ndarray, dx: np.ndarray, dw: np.ndarray) -> np.ndarray:
        """The dynamics' multipliers of the original quadratic program from those of the convex form.

        Moving ``½ ξᵀ P_{k+1} ξ`` into block ``k`` shifts the multiplier of ``x_{k+1} = A_k x_k + ...`` by
        the cost-to-go's gradient at the solution: ``λ_k = λ̃_k + (P_{k+1} ξ_{k+1})_x`` (for the last
        interval, the folded block ``N``'s gradient in ``δx_N``).

        Parameters
        ----------
        shifted : ndarray, shape (N, n_x)
            The multipliers ``λ̃`` of the convex form.
        dx : ndarray, shape (N + 1, n_x)
            The solution's scaled state steps.
        dw : ndarray, shape (N, n_w)
            Its scaled extended-control steps.

        Returns
        -------
        ndarray, shape (N, n_x)
        """
        n = dx.shape[1]
        n_q = self.cost_to_go.shape[1] - n
        dq = dw[0, dw.shape[1] - n_q :]
        xi = np.concatenate([dx, np.tile(dq, (dx.shape[0], 1))], axis=1)  # ξ_k for k = 0..N
        gradient = np.einsum("kij,kj->ki", self.cost_to_go[1:], xi[1:])[:, :n]  # (P_{k+1} ξ_{k+1})_x
        gradient[-1] = (self.terminal @ np.concatenate([dx[-1], dw[-1]]))[:n]
        return shifted + gradient


def _fold(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The map from stage ``N - 1``'s variables ``(δx, δw)`` to block ``N``'s ``(δx_N, δw_{N-1})``."""
    n, n_w = B.shape
    T = np.zeros((n + n_w, n + n_w))
    T[:n, :n], T[:n, n:], T[n:, n:] = A, B, np.eye(n_w)
    return T


def riccati_convexify(G: np.ndarray, A: np.ndarray, B: np.ndarray, n_u: int, floor: float,
                      mirror: float = 1.0, free_start: np.ndarray | None = None) -> Convexified:
    """An equal convex form of ``Σ_b ½ δ_bᵀ G_b δ_b`` on ``δx_{k+1} = A_k δx_k + B_k δw_k + d_k`` (any ``d``).

    Parameters
    ----------
    G : ndarray, shape (N + 1, n_b, n_b)
        Symmetric blocks over ``(δx_k, δu_k, δq)`` (``k < N``) and ``(δx_N, δu_{N-1}, δq)``, ``n_b = n_x + n_w``.
    A : ndarray, shape (N, n_x, n_x)
        The linearised dynamics' state matrices (scaled).
    B : ndarray, shape (N, n_x, n_w)
        Their extended-control matrices, ``w = (u, q)``.
    n_u : int
        Number of controls (the rest of ``w`` is ``q``).
    floor : float
        Smallest eigenvalue kept in a reduced Hessian.
    mirror : float
        A negative smallest eigenvalue ``λ`` of a reduced Hessian (also of ``P_0`` on ``q`` and the free start) is
        raised to ``max(floor, mirror |λ|)``: 1 mirrors it, 0 lifts it to the floor only.
    free_start : ndarray of bool, shape (n_x,), optional
        The components of ``δx_0`` that are free (a free initial state); the others are 0.

    Returns
    -------
    Convexified
        Its linear terms depend on the dynamics' constant terms: :meth:`Convexified.linear`.

    Raises
    ------
    OverflowError
        If the cost-to-go grows beyond ``GROWTH`` times the largest block (then clip the blocks instead).
    """
    N, n, n_w = B.shape
    n_b, n_q = n + n_w, n_w - n_u
    n_xi = n + n_q
    # Work in the order (x, q, u): the augmented state is then the leading slice of every block.
    order = np.r_[np.arange(n), np.arange(n + n_u, n_b), np.arange(n, n + n_u)]
    back = np.argsort(order)
    blocks = G[:, order][:, :, order]
    terminal = blocks[N].copy()
    Bqu = B[:, :, order[n:] - n]  # columns (q, u)
    scale = max(float(np.abs(G).max(initial=0.0)), floor)
    T = np.zeros((n_b, n_b))  # stage N - 1's (x, q, u) -> block N's (x_N, q, u)
    T[:n, :n], T[:n, n:], T[n:, n:] = A[-1], Bqu[-1], np.eye(n_w)
    blocks[N - 1] += T.T @ terminal @ T
    blocks[N] = 0.0
    regularisation = np.zeros_like(blocks)
    cost_to_go = np.zeros((N + 1, n_xi, n_xi))
    E = np.zeros((N, n_xi, n_b))  # ξ_{k+1} = E_k (x, q, u)_k + (d_k, 0)
    E[:, :n, :n] = A
    E[:, :n, n:] = Bqu
    E[:, n:, n:n_xi] = np.eye(n_q)
    Et = E.transpose(0, 2, 1).copy()
    P = cost_to_go[N]
    eye_u = np.eye(n_u)
    if 1 <= n_u <= MAX_CONTROLS:  # the stage generated and compiled (the same values to rounding)
        with np.errstate(over="ignore", invalid="ignore"):
            kernel = riccati_kernel(n_xi, RELATIVE_FLOOR, n_u)
            blocks[:N], cost_to_go[:N], lift = kernel.recursion(blocks[:N], E, floor, mirror)
        regularisation[:N, n_xi:, n_xi:] = lift[:, None, None] * eye_u
    else:
        with np.errstate(over="ignore", invalid="ignore"):  # a blow-up is reported below, stage named
            for k in range(N - 1, -1, -1):
                M = blocks[k] + Et[k] @ P @ E[k]
                if not n_u:
                    P = cost_to_go[k] = blocks[k] = M
                    continue
                Muu, Mxu = M[n_xi:, n_xi:], M[:n_xi, n_xi:]
                lowest = np.linalg.eigvalsh(Muu)[0]
                least = max(floor, RELATIVE_FLOOR * float(np.abs(M).max()))
                if lowest < least:
                    least = max(least, -mirror * lowest)  # negative curvature: mirrored (mirror = 1), not only lifted
                    Muu += (least - lowest) * eye_u
                    regularisation[k, n_xi:, n_xi:] = (least - lowest) * eye_u
                P = cost_to_go[k] = M[:n_xi, :n_xi] - Mxu @ np.linalg.solve(Muu, Mxu.T)
                blocks[k] = M
    # The cost-to-go moved into each block is taken out of it again (the recursion's own bookkeeping); the
    # recursion keeps its matrices symmetric up to rounding, the results are made exactly so.
    cost_to_go = 0.5 * (cost_to_go + cost_to_go.transpose(0, 2, 1))
    blocks[:N, :n_xi, :n_xi] -= cost_to_go[:N]
    blocks = 0.5 * (blocks + blocks.transpose(0, 2, 1))
    growth = np.abs(cost_to_go).max(axis=(1, 2))
    blown = np.flatnonzero(~(growth <= GROWTH * scale))
    if blown.size:
        raise OverflowError(f"the Riccati recursion grew beyond {GROWTH:g} times the blocks at stage {blown[-1]}")
    start = np.r_[np.flatnonzero(np.zeros(n, bool) if free_start is None else free_start), np.arange(n, n_xi)]
    if start.size:  # what remains is ½ ξ_0ᵀ P_0 ξ_0, ξ_0 = (δx_0, δq), δx_0 zero but where free: their reduced Hessian
        values, vectors = np.linalg.eigh(cost_to_go[0][np.ix_(start, start)])
        least = max(floor, RELATIVE_FLOOR * float(np.abs(values).max(initial=0.0)))
        kept = np.where(values < -least, np.maximum(least, -mirror * values), np.maximum(values, least))
        blocks[0][np.ix_(start, start)] += (vectors * kept) @ vectors.T
        regularisation[0][np.ix_(start, start)] = (vectors * (kept - values)) @ vectors.T
    return Convexified(blocks=blocks[:, back][:, :, back], regularisation=regularisation[:, back][:, :, back],
                       cost_to_go=cost_to_go, terminal=G[N].copy(), A=A, B=B)
