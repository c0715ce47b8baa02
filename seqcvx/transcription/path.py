"""Nonconvex path constraints and state bounds between nodes: their points, linearisation and violation.

Every such constraint is an inequality ``c(z) <= 0`` in scaled units (a path constraint
divided by its ``path_scale``; a state bound divided by the state's scale) at a *point*
of the transcription, whose state is either a node state ``x_i`` or a state inside
interval ``k``, itself a function of ``(x_k, w_k)`` given by the Runge–Kutta flow with
its exact sensitivities (:mod:`seqcvx.transcription.discretize`).  Linearised about a reference
``z̄``, each becomes an *elastic row*

    c(z̄) + ∇c (z − z̄) <= s,   s >= 0,

whose buffer ``s`` carries the exact L1 penalty of the subproblem (the "virtual buffers"
of SCvx), so the convex subproblem stays feasible whatever the linearisation says.
The rows are laid out in a fixed order for a fixed set of points (:class:`ConstraintPoints`),
so the subproblem's sparsity pattern changes only when points are added.

The points:

- path constraints at the N + 1 nodes, each node ``i`` with the control of interval
  ``min(i, N - 1)``;
- with ``between_nodes``: state bounds and path constraints at the states after Runge–Kutta
  steps ``1 .. substeps - 1`` of every interval (with that interval's control), and at
  *extra* points ``(k, fraction)`` inside intervals, where a dense re-simulation found
  violations (:func:`worst_points`: the worst of every gap between imposed points, a gap where
  a limit rides its bound cut into equal pieces).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..problem.problem import Problem
from .discretize import Discretization, partial_flow
from .flow_model import FlowModel
from .simulate import Simulation

#: Extra points closer than this (a fraction of an interval) to one already imposed are not added again.
SAME_POINT = 1e-3
#: An active arc's gap is cut into pieces whose humps, shrinking as the square of the spacing, should fall below this
#: fraction of the tolerance ...
SPLIT_MARGIN = 0.5
#: ... in at most this many pieces per refinement.
MAX_PIECES = 16

__all__ = ["ConstraintPoints", "ElasticRows", "linearise_constraints", "worst_points", "constraint_names",
           "bounded_states", "row_counts", "boundary_row_count"]


@dataclass(frozen=True)
class ConstraintPoints:
    """The points where nonconvex constraints are imposed, beyond the nodes.

    Attributes
    ----------
    inner : bool
        At every Runge-Kutta substep inside each interval (``between_nodes``).
    extra_interval : ndarray of int, shape (E,)
        Intervals of the extra points.
    extra_fraction : ndarray, shape (E,)
        Where in those intervals, in (0, 1).
    """

    inner: bool = False
    extra_interval: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    extra_fraction: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def with_extra(self, interval: np.ndarray, fraction: np.ndarray) -> ConstraintPoints:
        """These points and the extra points ``(interval, fraction)``.

        Parameters
        ----------
        interval : ndarray of int, shape (M,)
            The interval of each extra point.
        fraction : ndarray, shape (M,)
            Where in its interval each extra point lies, 0 (start) to 1 (end).

        Returns
        -------
        ConstraintPoints
        """
        return ConstraintPoints(self.inner, np.concatenate([self.extra_interval, interval]).astype(int),
                                np.concatenate([self.extra_fraction, fraction]))


@dataclass(frozen=True)
class ElasticRows:
    """Linearised inequality rows ``value + coefficients · (ẑ - z̄̂) <= buffer`` in scaled units.

    Attributes
    ----------
    node : ndarray of int, shape (R,)
        The node whose state columns each row uses.
    interval : ndarray of int, shape (R,)
        The interval whose extended-control columns (controls, parameters, final time) it uses.
    coefficients : ndarray, shape (R, n_x + n_w)
        Derivatives with respect to the scaled node state, then the scaled extended control.
    value : ndarray, shape (R,)
        The scaled constraint value at the reference (feasible where <= 0).
    name : ndarray of int, shape (R,)
        Index into :func:`constraint_names` of the constraint each row imposes.
    position : ndarray, shape (R,)
        Where in time, in intervals: ``k + fraction`` (a node ``i`` is at ``i``).
    start : ndarray, shape (R_h, n_x), or None
        With a free start, the last ``R_h`` rows' (the boundary conditions') derivatives with respect to the scaled
        first node (zero along its fixed components); None otherwise.
    """

    node: np.ndarray
    interval: np.ndarray
    coefficients: np.ndarray
    value: np.ndarray
    name: np.ndarray
    position: np.ndarray
    start: np.ndarray | None = None

    def change(self, dx: np.ndarray, dw: np.ndarray) -> np.ndarray:
        """The rows' linear change ``coefficients · (scaled step)`` (with the first node's where ``start`` is set).

        Parameters
        ----------
        dx : ndarray, shape (N + 1, n_x)
            A scaled step of the node states.
        dw : ndarray, shape (N, n_w)
            A scaled step of the extended controls.

        Returns
        -------
        ndarray, shape (R,)
        """
        change = np.einsum("rj,rj->r", self.coefficients, np.concatenate([dx[self.node], dw[self.interval]], axis=1))
        if self.start is not None:
            change[change.size - self.start.shape[0] :] += self.start @ dx[0]
        return change

    @property
    def violation(self) -> float:
        """Sum of the positive parts of ``value`` (the rows' share of the merit)."""
        return float(np.sum(np.clip(self.value, 0.0, None)))

    @property
    def largest(self) -> float:
        """Largest ``value`` above 0 (0 when every row holds)."""
        return float(max(np.max(self.value, initial=0.0), 0.0))


def bounded_states(problem: Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The finite state bounds as ``(state, sign, bound)``: ``sign * (x[state] - bound) <= 0``, in the order of
    the rows they give inside the intervals.

    Parameters
    ----------
    problem : Problem
        Supplies the state bounds.

    Returns
    -------
    state : ndarray of int, shape (B,)
    sign : ndarray, shape (B,)
        1 for an upper bound, -1 for a lower one.
    bound : ndarray, shape (B,)
    """
    lower, upper = problem.x_bounds
    states, signs, values = [], [], []
    for j in range(problem.n_x):
        for sign, bound in ((1.0, upper[j]), (-1.0, lower[j])):
            if np.isfinite(bound):
                states.append(j)
                signs.append(sign)
                values.append(bound)
    return np.array(states, dtype=int), np.array(signs), np.array(values)


def constraint_names(problem: Problem) -> list[str]:
    """The names of the constraints :class:`ElasticRows` can impose: path constraints, state bounds, boundary
    conditions.

    Parameters
    ----------
    problem : Problem
        Supplies the path constraints' names and the state bounds.

    Returns
    -------
    list of str
        ``problem.path_names``, then ``"upper bound of <state>"`` / ``"lower bound of <state>"`` for
        every finite state bound, then ``"boundary condition <name>"`` for every boundary component.
    """
    states, signs, _ = bounded_states(problem)
    boundary = [] if problem.boundary is None else [f"boundary condition {name}" for name in problem.boundary.names]
    return list(problem.path_names) + [
        f"{'upper' if sign > 0 else 'lower'} bound of {problem.state_names[j]}" for j, sign in zip(states, signs,
                                                                                                    strict=True)] \
        + boundary


def _boundary_rows(problem: Problem, model: FlowModel, x: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, ...]:
    """The boundary conditions' rows at the last node: their scaled values (R_h,), coefficients (R_h, n_x + n_w)
    with respect to the scaled final state and last extended control, their names' indices (R_h,) and, with a free
    start, their coefficients (R_h, n_x) with respect to the scaled first node (else None)."""
    boundary = problem.boundary
    _, p_rows, T_rows = model.split(w[-1:])
    p = np.zeros(0) if p_rows is None else p_rows[0]
    T = model.final_time(w)
    h = boundary.value(x[0], x[-1], T, p) / boundary.scale
    free = problem.free_start
    H_0, H_N, H_T, H_p = boundary.derivatives(x[0], x[-1], T, p, start=bool(free.any()))
    Hw = np.zeros((boundary.n_h, model.n_w))
    if problem.n_p:
        Hw[:, problem.n_u : problem.n_u + problem.n_p] = H_p
    if T_rows is not None:
        Hw[:, -1] = H_T
    coefficients = np.concatenate([H_N * model.x_scale, Hw * model.w_scale], axis=1) / boundary.scale[:, None]
    component, sign = boundary.row_signs()
    first = len(constraint_names(problem)) - boundary.n_h
    start = None
    if free.any():
        H_0 = H_0 * np.where(free, model.x_scale, 0.0) / boundary.scale[:, None]
        start = sign[:, None] * H_0[component]
    return sign * h[component], sign[:, None] * coefficients[component], first + component, start


def _path_rows(problem: Problem, model: FlowModel, x: np.ndarray, u: np.ndarray, p: np.ndarray,
               Sx: np.ndarray | None, Sw: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Scaled path-constraint values (M, n_g) at states ``x`` (M, n_x) with controls ``u`` and their
    coefficients (M, n_g, n_x + n_w) with respect to the scaled start state and extended control,
    through the state sensitivities ``Sx`` (M, n_x, n_x), ``Sw`` (M, n_x, n_w) (None: a node state)."""
    sigma = problem.path_scale
    g = problem.path(x, u, p) / sigma
    Gx, Gu, *Gp = problem.path_jac(x, u, p)
    M, n_g = g.shape
    Gw = np.zeros((M, n_g, model.n_w))
    Gw[:, :, : problem.n_u] = Gu
    if Gp:
        Gw[:, :, problem.n_u : problem.n_u + problem.n_p] = Gp[0]
    if Sx is not None:
        Gw = Gw + Gx @ Sw
        Gx = Gx @ Sx
    coefficients = np.concatenate([Gx * model.x_scale, Gw * model.w_scale], axis=2) / sigma[None, :, None]
    return g, coefficients


def _bound_rows(problem: Problem, model: FlowModel, x: np.ndarray, Sx: np.ndarray,
                Sw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scaled bound values (M, n_b) at inner states ``x`` (M, n_x) and their coefficients (M, n_b, n_x + n_w)."""
    states, signs, values = bounded_states(problem)
    scale = model.x_scale[states]
    value = signs * (x[:, states] - values) / scale
    d = np.concatenate([Sx[:, states, :] * model.x_scale, Sw[:, states, :] * model.w_scale], axis=2)
    return value, d * (signs / scale)[None, :, None]


def linearise_constraints(problem: Problem, model: FlowModel, x: np.ndarray, w: np.ndarray,
                          linear: Discretization, points: ConstraintPoints) -> ElasticRows | None:
    """The elastic rows of every nonconvex constraint about the reference ``(x, w)``.

    Parameters
    ----------
    problem : Problem
        Supplies the path constraints, their scales and the state bounds.
    model : FlowModel
        The problem's dynamics on extended controls (controls, parameters, final time).
    x : ndarray, shape (N + 1, n_x)
        Reference node states.
    w : ndarray, shape (N, n_w)
        Reference extended controls.
    linear : Discretization
        The dynamics' linearisation about the reference (with ``inner`` states when
        ``points.inner``).
    points : ConstraintPoints
        Where the constraints are imposed besides the nodes.

    Returns
    -------
    ElasticRows or None
        None when there is nothing to impose.
    """
    N, n_g = problem.N, problem.n_g
    u, p_rows, _ = model.split(w)
    p = np.zeros((0,)) if p_rows is None else p_rows[0]
    n_bounds = len(bounded_states(problem)[0])
    parts: list[tuple[np.ndarray, ...]] = []  # (node, interval, coefficients, value, name, position)

    def add(node: np.ndarray, interval: np.ndarray, position: np.ndarray, coefficients: np.ndarray,
            value: np.ndarray, first_name: int) -> None:
        M, c = value.shape
        parts.append((np.repeat(node, c), np.repeat(interval, c), coefficients.reshape(M * c, -1), value.ravel(),
                      np.tile(np.arange(first_name, first_name + c), M), np.repeat(position, c)))

    def inside(interval: np.ndarray, position: np.ndarray, s: np.ndarray, Sx: np.ndarray, Sw: np.ndarray) -> None:
        if n_bounds:
            value, coefficients = _bound_rows(problem, model, s, Sx, Sw)
            add(interval, interval, position, coefficients, value, n_g)
        if n_g:
            value, coefficients = _path_rows(problem, model, s, u[interval], _rows(p, len(interval)), Sx, Sw)
            add(interval, interval, position, coefficients, value, 0)

    if n_g:
        nodes = np.arange(N + 1)
        intervals = np.minimum(nodes, N - 1)
        value, coefficients = _path_rows(problem, model, x, u[intervals], _rows(p, N + 1), None, None)
        add(nodes, intervals, nodes.astype(float), coefficients, value, 0)
    if points.inner and linear.inner is not None and linear.inner[0].shape[0]:
        states, Sx, Sw = linear.inner
        steps = states.shape[0]
        interval = np.tile(np.arange(N), steps)
        position = (interval + np.repeat(np.arange(1, steps + 1), N) / model.substeps).astype(float)
        inside(interval, position, states.reshape(-1, problem.n_x), Sx.reshape(-1, problem.n_x, problem.n_x),
               Sw.reshape(-1, problem.n_x, model.n_w))
    if points.extra_interval.size:
        k = points.extra_interval
        s, Sx, Sw = partial_flow(model, x[k], w[k], points.extra_fraction, k)
        inside(k, k + points.extra_fraction, s, Sx, Sw)
    start = None
    if problem.boundary is not None:  # last, so that the rows before keep their order
        value, coefficients, names, start = _boundary_rows(problem, model, x, w)
        R = value.size
        parts.append((np.full(R, N), np.full(R, N - 1), coefficients, value, names, np.full(R, float(N))))
    if not parts:
        return None
    node, interval, coefficients, value, name, position = (np.concatenate(column) for column in zip(*parts,
                                                                                                   strict=True))
    return ElasticRows(node=node, interval=interval, coefficients=coefficients, value=value, name=name,
                       position=position, start=start)


def row_counts(model: FlowModel, points: ConstraintPoints) -> tuple[int, int, int, int]:
    """How :func:`linearise_constraints` lays its rows out, in its order: those at the nodes (node by node, the path
    constraints), those at the states inside the intervals (point by point, step ``j`` of interval ``k`` the point
    ``j N + k``: the state bounds' rows, then the path constraints'), those at the extra points (the same way).

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (its problem, N and substeps).
    points : ConstraintPoints
        Where the constraints are imposed besides the nodes.

    Returns
    -------
    nodes, inside, extra : int
        The rows of each kind (the boundary conditions' rows, last, are :func:`boundary_row_count`'s).
    bounds : int
        The number of finite state bounds.
    """
    problem, N = model.problem, model.N
    n_g, n_bounds = problem.n_g, len(bounded_states(problem)[0])
    steps = (model.substeps - 1) * N if points.inner else 0
    return (N + 1) * n_g, steps * (n_bounds + n_g), points.extra_interval.size * (n_bounds + n_g), n_bounds


def boundary_row_count(problem: Problem) -> int:
    """The rows the boundary conditions give at the end of :func:`linearise_constraints`' (an equality's two).

    Parameters
    ----------
    problem : Problem
        Supplies the boundary conditions.

    Returns
    -------
    int
    """
    return 0 if problem.boundary is None else problem.boundary.row_signs()[0].size


def _rows(p: np.ndarray, count: int) -> np.ndarray:
    return np.tile(p, (count, 1))


def worst_points(problem: Problem, simulation: Simulation, tolerance: float,
                 points: ConstraintPoints) -> tuple[np.ndarray, np.ndarray]:
    """New extra points where the dense re-simulation violates a state bound or path constraint.

    Each interval is cut into *gaps* by the points already imposed in it (its start and end, its
    Runge-Kutta substeps with ``points.inner``, its extra points).  In every gap where some
    constraint exceeds ``tolerance`` (scaled), the fine-grid sample with the largest violation
    ``h`` of that constraint is located more precisely by a parabola through it and its
    neighbours (a sample at the interval's end, with the interval's control, is taken as it is)
    and becomes a point.  Where that parabola is positive over at least half the gap, the
    constraint rides its limit (an active arc, touching it at the gap's ends): a hump between
    imposed points grows as the square of their spacing, so the gap is cut into about
    ``sqrt(h / (SPLIT_MARGIN * tolerance))`` equal pieces (at most ``MAX_PIECES``) at once
    rather than halved round after round.  Points within ``SAME_POINT`` of an imposed one (of an
    interval) are not added again.

    Parameters
    ----------
    problem : Problem
        Supplies the path constraints, their scales, the state bounds and the substeps.
    simulation : Simulation
        A dense re-simulation of the iterate.
    tolerance : float
        Largest scaled violation accepted between nodes.
    points : ConstraintPoints
        The points already imposed.

    Returns
    -------
    interval : ndarray of int, shape (M,)
    fraction : ndarray, shape (M,)
    """
    violation = between_node_violation(problem, simulation)  # (N, samples + 1, c), scaled
    samples = violation.shape[1] - 1
    grid = np.arange(samples + 1) / samples
    inner = np.arange(1, problem.substeps) / problem.substeps if points.inner else np.zeros(0)
    found_k: list[int] = []
    found_f: list[float] = []
    for k in np.flatnonzero((violation[:, 1:] > tolerance).any(axis=(1, 2))):
        ends = np.unique(np.concatenate([[0.0, 1.0], inner, points.extra_fraction[points.extra_interval == k]]))
        # the gap of every sample (-1: on an imposed point, or the interval's start)
        gap = np.searchsorted(ends, grid, side="left") - 1
        gap[np.isclose(grid[:, None], ends[None, :], rtol=0.0, atol=1e-12).any(axis=1) & (grid < 1.0)] = -1
        for c in range(violation.shape[2]):
            v = violation[k, :, c]
            for g in np.unique(gap[(gap >= 0) & (v > tolerance)]):
                inside = np.flatnonzero(gap == g)
                j = int(inside[np.argmax(v[inside])])
                a, b = ends[g], ends[g + 1]
                peak, spread = grid[j], 0.0
                if j < samples:  # a parabola through the sample and its neighbours
                    left, mid, right = v[j - 1], v[j], v[j + 1]
                    curvature = left - 2.0 * mid + right
                    if curvature < 0:
                        peak += float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5)) / samples
                        spread = 2.0 * np.sqrt(-2.0 * mid / curvature) / samples  # where the parabola is > 0
                peak = float(np.clip(peak, a + 1e-6, min(b, 1.0 - 1e-6)))
                found_k.append(int(k))
                found_f.append(peak)
                pieces = min(math.ceil(math.sqrt(v[j] / (SPLIT_MARGIN * tolerance))), MAX_PIECES)
                if spread >= 0.5 * (b - a) and pieces > 2:  # an active arc: equal pieces on both sides of the peak
                    left = min(max(round(pieces * (peak - a) / (b - a)), 1), pieces - 1)
                    for lo, hi, count in ((a, peak, left), (peak, b, pieces - left)):
                        found_f.extend((lo + (hi - lo) * np.arange(1, count) / count).tolist())
                        found_k.extend([int(k)] * (count - 1))
    interval, fraction = np.array(found_k, dtype=int), np.array(found_f)
    if not interval.size:
        return interval, fraction
    order = np.lexsort((fraction, interval))
    interval, fraction = interval[order], fraction[order]
    keep = np.ones(interval.size, dtype=bool)
    existing = list(zip(points.extra_interval.tolist(), points.extra_fraction.tolist(), strict=True))
    existing += [(int(k), float(f)) for k in np.unique(interval) for f in inner]
    for r in range(interval.size):
        near = [(k, f) for k, f in existing if k == interval[r] and abs(f - fraction[r]) < SAME_POINT]
        if near:
            keep[r] = False
        else:
            existing.append((int(interval[r]), float(fraction[r])))
    return interval[keep], fraction[keep]


def between_node_violation(problem: Problem, simulation: Simulation) -> np.ndarray:
    """Scaled violation of every nonconvex constraint on each interval's fine samples.

    Parameters
    ----------
    problem : Problem
    simulation : Simulation

    Returns
    -------
    ndarray, shape (N, samples + 1, n_g + n_b)
        For sample ``j`` of interval ``k`` (``j = 0`` its start, ``j = samples`` its end, both with
        the interval's control): the path constraints over ``path_scale``, then the state bounds
        (in :func:`constraint_names` order) over the state scales; > 0 where violated.
    """
    N, samples = problem.N, simulation.samples
    fine = simulation.x_fine
    index = np.arange(N)[:, None] * samples + np.arange(samples + 1)[None, :]  # (N, samples + 1)
    states = fine[index.ravel()]
    columns = []
    if problem.n_g:
        controls = np.repeat(simulation.u, samples + 1, axis=0)
        g = problem.path(states, controls, np.tile(simulation.parameters, (states.shape[0], 1)))
        columns.append(g / problem.path_scale)
    bounded, signs, values = bounded_states(problem)
    if bounded.size:
        columns.append(signs * (states[:, bounded] - values) / problem.x_scale[bounded])
    if not columns:
        return np.zeros((N, samples + 1, 0))
    return np.concatenate(columns, axis=1).reshape(N, samples + 1, -1)
