"""The second-order model: the curvature of the Lagrangian of the transcription, block by block, made convex.

The transcription's Lagrangian (scaled units, multipliers ``λ_k`` of the dynamics
``Φ̂_k(x̂_k, ŵ_k) − x̂_{k+1} = 0`` and ``μ_r >= 0`` of the nonconvex rows ``c_r <= 0``)

    L = J + Σ_k λ_kᵀ (Φ̂_k − x̂_{k+1}) + Σ_r μ_r c_r

has, beyond the objective's own (exact, in the user's convex program), a curvature made of
one block per node: block ``k < N`` over ``(x̂_k, ŵ_k)`` (the flow of interval ``k`` and the
rows at node ``k`` and inside interval ``k``), block ``N`` over ``(x̂_N, ŵ_{N−1})`` (the rows at
the last node).  Each block's gradient is what the linearisation already computes
(``Ŝ_kᵀ λ_k + Σ_r μ_r ∇c_r``); its Hessian is obtained by forward differences of that gradient,
moving every node and every interval along the same scaled direction at once (the blocks are
independent, so ``n_x + n_w`` linearisations, made in one batch, give all of them) or, where the evaluation
engine has second derivatives (CasADi's, :mod:`seqcvx.evaluation.casadi_flow`), exactly by one evaluation of
the Hessians of ``λ_kᵀ Φ̂_k`` and of the rows' ``μᵀ c`` (at the nodes, at the Runge-Kutta steps inside the
intervals and at the extra points).  Each block is then made
positive semidefinite by clipping its negative eigenvalues, so the subproblem stays convex:
``½ Δẑ_bᵀ H_b Δẑ_b`` summed over the blocks is the sequential-quadratic-programming term that
turns the linear convergence of the proximal iteration into a superlinear one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..transcription.discretize import Discretization
from ..transcription.flow_model import FlowModel
from ..transcription.path import ConstraintPoints, ElasticRows, boundary_row_count, bounded_states, row_counts

__all__ = ["Curvature", "block_gradients", "block_steps", "lagrangian_curvature", "exact_lagrangian_curvature",
           "exact_hessians_apply", "boundary_hessian", "FD_STEP"]

#: Forward-difference step of the curvature, in scaled units.
FD_STEP = 1e-6


@dataclass(frozen=True)
class Curvature:
    """The Lagrangian Hessian of every block, as computed and made convex block by block.

    Attributes
    ----------
    raw : ndarray, shape (N + 1, n_x + n_w, n_x + n_w)
        The symmetric, possibly indefinite blocks, scaled units: block ``k < N`` over
        ``(x̂_k, ŵ_k)``, block ``N`` over ``(x̂_N, ŵ_{N−1})``.
    blocks : ndarray, shape (N + 1, n_x + n_w, n_x + n_w)
        The same made positive semidefinite by clipping each block's negative eigenvalues (computed on first
        use: the Riccati convexification, where it applies, needs ``raw`` alone).
    clipped : float
        The most negative eigenvalue removed (0 when every block was already convex).
    """

    raw: np.ndarray

    @cached_property
    def _clipping(self) -> tuple[np.ndarray, float]:
        values, vectors = np.linalg.eigh(self.raw)
        clipped = float(min(values.min(initial=0.0), 0.0))
        return np.einsum("bij,bj,bkj->bik", vectors, np.clip(values, 0.0, None), vectors), clipped

    @property
    def blocks(self) -> np.ndarray:
        """``raw`` with each block's negative eigenvalues clipped to 0."""
        return self._clipping[0]

    @property
    def clipped(self) -> float:
        """The most negative eigenvalue clipped (0 when every block was convex)."""
        return self._clipping[1]

    def quadratic(self, dx: np.ndarray, dw: np.ndarray, blocks: np.ndarray | None = None) -> float:
        """``½ Σ_b Δẑ_bᵀ H_b Δẑ_b`` for a scaled step.

        Parameters
        ----------
        dx : ndarray, shape (N + 1, n_x)
            Scaled change of the node states.
        dw : ndarray, shape (N, n_w)
            Scaled change of the extended controls.
        blocks : ndarray, shape (N + 1, n_x + n_w, n_x + n_w), optional
            The blocks to use (by default the clipped ones).

        Returns
        -------
        float
        """
        z = block_steps(dx, dw)
        return 0.5 * float(np.einsum("bi,bij,bj->", z, self.blocks if blocks is None else blocks, z))


def block_steps(dx: np.ndarray, dw: np.ndarray) -> np.ndarray:
    """The variables of every block: ``(x_k, w_k)`` for ``k < N`` and ``(x_N, w_{N-1})``.

    Parameters
    ----------
    dx : ndarray, shape (N + 1, n_x)
        Values (or steps) of the node states.
    dw : ndarray, shape (N, n_w)
        Values (or steps) of the extended controls.

    Returns
    -------
    ndarray, shape (N + 1, n_x + n_w)
    """
    return np.concatenate([dx, np.concatenate([dw, dw[-1:]])], axis=1)


def block_gradients(model: FlowModel, linear: Discretization, rows: ElasticRows | None, dynamics: np.ndarray,
                    rows_multipliers: np.ndarray | None) -> np.ndarray:
    """Each block's gradient of ``Σ_k λ_kᵀ Φ̂_k + Σ_r μ_r c_r`` with respect to its scaled variables.

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (its scales).
    linear : Discretization
        The dynamics' linearisation (physical units).
    rows : ElasticRows or None
        The nonconvex rows' linearisation (scaled units).
    dynamics : ndarray, shape (N, n_x)
        The multipliers ``λ`` of the scaled dynamics.
    rows_multipliers : ndarray, shape (R,), or None
        The multipliers ``μ`` of the rows.

    Returns
    -------
    ndarray, shape (N + 1, n_x + n_w)
    """
    sx, sw = model.x_scale, model.w_scale
    weighted = dynamics / sx  # λ_kᵀ Φ̂_k = (λ_k / x_scale)ᵀ Φ_k
    gradient = np.zeros((model.N + 1, model.n_x + model.n_w))
    gradient[:-1, : model.n_x] = np.einsum("ki,kij->kj", weighted, linear.A) * sx
    gradient[:-1, model.n_x :] = np.einsum("ki,kij->kj", weighted, linear.B) * sw
    if rows is not None and rows_multipliers is not None:
        np.add.at(gradient, rows.node, rows_multipliers[:, None] * rows.coefficients)
        if rows.start is not None:  # the boundary conditions' pull on a free start
            gradient[0, : model.n_x] += rows_multipliers[rows_multipliers.size - rows.start.shape[0] :] @ rows.start
    return gradient


def lagrangian_curvature(model: FlowModel, x: np.ndarray, w: np.ndarray, base: np.ndarray,
                         gradients: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> Curvature:
    """The convexified curvature of the Lagrangian about ``(x, w)`` by forward differences of the block gradients.

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (its sizes and scales).
    x : ndarray, shape (N + 1, n_x)
        The reference's node states (physical units).
    w : ndarray, shape (N, n_w)
        Its extended controls.
    base : ndarray, shape (N + 1, n_x + n_w)
        The block gradients at ``(x, w)`` (:func:`block_gradients`).
    gradients : callable
        ``gradients(x, w) -> (M, N + 1, n_x + n_w)``: the block gradients, with the same multipliers,
        at M moved trajectories, states of shape (M, N + 1, n_x) and controls (M, N, n_w), in one call.

    Returns
    -------
    Curvature
    """
    n, n_w = model.n_x, model.n_w
    size = n + n_w
    moved_x = np.repeat(x[None], size, axis=0)
    moved_w = np.repeat(w[None], size, axis=0)
    first = np.where(model.problem.free_start, 0, 1)  # a fixed x0 component never moves
    for j in range(n):
        moved_x[j, first[j]:, j] += FD_STEP * model.x_scale[j]
    for j in range(n_w):
        moved_w[n + j, :, j] += FD_STEP * model.w_scale[j]
    hessian = ((gradients(moved_x, moved_w) - base) / FD_STEP).transpose(1, 2, 0)  # column j: direction j
    return _fixed_start(0.5 * (hessian + hessian.transpose(0, 2, 1)), model.problem.free_start)


def exact_hessians_apply(model: FlowModel, rows: ElasticRows | None, points: ConstraintPoints) -> bool:
    """Whether :func:`exact_lagrangian_curvature` can give the curvature: the engine has second derivatives and the
    rows are laid out as :func:`~seqcvx.transcription.path.linearise_constraints` lays them.

    Parameters
    ----------
    model : FlowModel
        The dynamics on extended controls (its engine, sizes and problem).
    rows : ElasticRows or None
        The nonconvex rows' linearisation.
    points : ConstraintPoints
        Where the rows are imposed besides the nodes.

    Returns
    -------
    bool
    """
    if not model.engine.exact_hessians:
        return False
    if rows is None:
        return True
    N, n_g = model.N, model.problem.n_g
    nodes, inside, extra, _ = row_counts(model, points)
    return rows.value.size == nodes + inside + extra + boundary_row_count(model.problem) \
        and np.array_equal(rows.node[:nodes], np.repeat(np.arange(N + 1), n_g)) \
        and np.array_equal(rows.name[:nodes], np.tile(np.arange(n_g), N + 1))


def _point_weights(model: FlowModel, multipliers: np.ndarray, count: int, n_bounds: int) -> tuple[np.ndarray, ...]:
    """The weights of ``count`` points' states (their bounds' multipliers times ``sign / scale``) and path
    constraints (multipliers over the scales) from the multipliers of their rows, bounds' first."""
    problem = model.problem
    states, signs, _ = bounded_states(problem)
    bounds = multipliers[: count * n_bounds].reshape(count, n_bounds)
    weights = np.zeros((count, model.n_x))
    np.add.at(weights.T, states, (bounds * (signs / model.x_scale[states])).T)
    path = multipliers[count * n_bounds :].reshape(count, problem.n_g) / problem.path_scale
    return weights, path


def exact_lagrangian_curvature(model: FlowModel, x: np.ndarray, w: np.ndarray, dynamics: np.ndarray,
                               rows_multipliers: np.ndarray | None,
                               points: ConstraintPoints | None = None) -> Curvature | None:
    """The convexified curvature of the Lagrangian about ``(x, w)`` from the engine's exact second derivatives.

    Block ``k < N`` is the Hessian of ``λ_kᵀ Φ̂_k`` plus those of the rows at node ``k`` and inside interval ``k``
    (at its Runge-Kutta steps and its extra points), block ``N`` that of the rows at node ``N`` (see
    :func:`exact_hessians_apply` for when it applies).

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls, with an engine that has ``exact_hessians``.
    x : ndarray, shape (N + 1, n_x)
        The reference's node states (physical units).
    w : ndarray, shape (N, n_w)
        Its extended controls.
    dynamics : ndarray, shape (N, n_x)
        The multipliers ``λ`` of the scaled dynamics.
    rows_multipliers : ndarray, shape (R,), or None
        The multipliers ``μ`` of the rows, in their order.
    points : ConstraintPoints, optional
        Where the rows are imposed besides the nodes (none by default).

    Returns
    -------
    Curvature or None
        None where a second derivative is not finite (the dynamics not twice differentiable there: a norm at 0).
    """
    points = ConstraintPoints() if points is None else points
    N, n, problem, engine = model.N, model.n_x, model.problem, model.engine
    h = model.step_lengths(None, model.substeps)
    hessian = np.zeros((N + 1, n + model.n_w, n + model.n_w))
    nodes, inside, extra, n_bounds = row_counts(model, points)
    boundary = boundary_row_count(problem)
    mu = np.zeros(nodes + inside + extra + boundary) if rows_multipliers is None else rows_multipliers
    with np.errstate(all="ignore"):
        if inside:
            steps = model.substeps - 1
            weights, path = _point_weights(model, mu[nodes : nodes + inside], steps * N, n_bounds)
            hessian[:-1] = engine.interval_hessians(
                x[:-1], w, h, dynamics / model.x_scale, weights.reshape(steps, N, n).transpose(1, 0, 2),
                path.reshape(steps, N, problem.n_g).transpose(1, 0, 2))
        else:
            hessian[:-1] = engine.dynamics_hessians(x[:-1], w, h, dynamics / model.x_scale)
        if problem.n_g:
            weights = mu[:nodes].reshape(N + 1, problem.n_g) / problem.path_scale  # μᵀ (g / σ)
            hessian += engine.path_hessians(x, w[np.minimum(np.arange(N + 1), N - 1)], weights)
        if extra:
            k = points.extra_interval
            weights, path = _point_weights(model, mu[nodes + inside :], k.size, n_bounds)
            steps = points.extra_fraction[:, None] * model.step_lengths(k, model.substeps)
            np.add.at(hessian, k, engine.point_hessians(x[k], w[k], steps, weights, path))
        if boundary:
            last, first = boundary_hessian(model, x[0], x[-1], w, mu[mu.size - boundary :])
            hessian[N] += last
            hessian[0] += first
    if not np.all(np.isfinite(hessian)):
        return None
    scale = np.concatenate([model.x_scale, model.w_scale])
    return _fixed_start(hessian * scale[None, :, None] * scale[None, None, :], problem.free_start)


def boundary_hessian(model: FlowModel, x0: np.ndarray, xN: np.ndarray, w: np.ndarray,
                     multipliers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Hessian of the boundary rows' ``Σ_r μ_r c_r`` over block ``N``'s physical variables ``(x_N, w_{N-1})``
    and, with a free start, over block 0's ``x_0``, by central differences of their derivatives (``FD_STEP`` of each
    variable's scale; the rows are few).  The terms coupling ``x_0`` and ``x_N`` lie outside the blocks and are left
    out.

    Parameters
    ----------
    model : FlowModel
        The dynamics on extended controls (the problem's boundary conditions, sizes and scales).
    x0, xN : ndarray, shape (n_x,)
        The first and last node states.
    w : ndarray, shape (N, n_w)
        The extended controls (the final time and parameters).
    multipliers : ndarray, shape (R_h,)
        The boundary rows' multipliers, in their order.

    Returns
    -------
    last : ndarray, shape (n_x + n_w, n_x + n_w)
        Over block N's variables, zero along the controls.
    first : ndarray, shape (n_x + n_w, n_x + n_w)
        Over block 0's, nonzero only between the free start's components.
    """
    problem, n, n_u, n_p = model.problem, model.n_x, model.problem.n_u, model.problem.n_p
    boundary = problem.boundary
    component, sign = boundary.row_signs()
    omega = np.zeros(boundary.n_h)
    np.add.at(omega, component, multipliers * sign)
    omega /= boundary.scale
    size = n + model.n_w
    scale = np.concatenate([model.x_scale, model.w_scale, model.x_scale])  # (x_N, w_{N-1}, x_0)

    def gradient(z: np.ndarray) -> np.ndarray:
        xN_, p_, start = z[:n], z[n + n_u : n + n_u + n_p], z[size:]
        T_ = z[size - 1] if model.free_time else model.final_time(w)
        H_0, H_N, H_T, H_p = boundary.derivatives(start, xN_, T_, p_, start=bool(problem.free_start.any()))
        full = np.zeros(size + n)
        full[:n], full[n + n_u : n + n_u + n_p], full[size:] = omega @ H_N, omega @ H_p, omega @ H_0
        if model.free_time:
            full[size - 1] = omega @ H_T
        return full

    moving = list(range(n)) + list(range(n + n_u, size)) + [size + j for j in np.flatnonzero(problem.free_start)]
    z = np.concatenate([xN, w[-1], x0])
    hessian = np.zeros((size + n, size + n))
    for j in moving:
        step = FD_STEP * scale[j]
        up, down = z.copy(), z.copy()
        up[j] += step
        down[j] -= step
        hessian[:, j] = (gradient(up) - gradient(down)) / (2.0 * step)
    hessian = 0.5 * (hessian + hessian.T)
    first = np.zeros((size, size))
    free = np.flatnonzero(problem.free_start)
    first[np.ix_(free, free)] = hessian[np.ix_(size + free, size + free)]
    return hessian[:size, :size], first


def _fixed_start(hessian: np.ndarray, free_start: np.ndarray) -> Curvature:
    """The symmetric blocks ``hessian`` (N + 1, n_b, n_b) with no curvature along x̂_0's fixed components (made
    positive semidefinite by :attr:`Curvature.blocks` where needed)."""
    fixed = np.flatnonzero(~free_start)
    hessian[0, fixed, :] = hessian[0, :, fixed] = 0.0  # x̂_0 = x0 / x_scale is fixed there: no curvature along it
    return Curvature(raw=hessian)
