"""The :class:`Problem`: an optimal-control problem on a zero-order-hold grid (uniform, or the node fractions given).

The horizon is fixed or free (a pair ``(T_min, T_max)``); static design parameters, constant
over the horizon, may enter the dynamics; nonconvex path constraints ``g(x, u) <= 0`` are
linearised like the dynamics, at the nodes and, with ``between_nodes=True``, between them.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import ProblemDefinitionError
from .boundary import BoundaryConditions
from .clock import clocked
from .complex_step import complex_step_jacobians, complex_step_value_and_jacobians
from .probe import check_dynamics, path_constraint_count, path_scale_in_use
from .return_checks import check_path_values, checked_dynamics, checked_jacobians
from .validation import bounds, count, labels, scale, substep_count
from .validation import grid as parse_grid
from .validation import horizon as parse_horizon

__all__ = ["Problem"]

Dynamics = Callable[..., np.ndarray]
Jacobians = Callable[..., tuple[np.ndarray, ...]]
Objective = Callable[..., cp.Expression]
Constraints = Callable[..., Sequence[cp.Constraint]]

#: Default number of Runge-Kutta steps over the whole horizon (spread over the intervals).
_RK_STEPS_PER_HORIZON = 800


class Problem:
    """A continuous-time optimal-control problem, discretised on N ZOH intervals (uniform, or on ``grid``).

    The dynamics and the path constraints are nonlinear and linearised by
    :func:`~seqcvx.solve`; the objective and the other constraints must be convex in
    the node variables, written with cvxpy.  The validated parameters are kept as
    attributes of the same name (``x0`` as a float array; the normalised ones are
    listed under Attributes); :meth:`node_times` gives the grid.

    Parameters
    ----------
    dynamics : callable
        ``f(x, u) -> dx/dt`` (``f(x, u, p)`` with static parameters), vectorised over a
        leading axis: ``x`` of shape ``(K, n_x)``, ``u`` of shape ``(K, n_u)`` and ``p`` of
        shape ``(K, n_p)`` give shape ``(K, n_x)``, in physical time also when the final
        time is free.  Without ``jacobians`` it must also accept complex arrays (it is
        differentiated by complex step: use ``numpy`` arithmetic, not ``abs`` or ``maximum``).
    x0 : array_like, shape (n_x,)
        Initial state, fixed; ``None`` for a component left free (a decision variable at the first
        node, within ``x_bounds``, which then hold at node 0 too; guessed at the middle of its
        bounds, 0 where unbounded, or from ``initial_guess``'s states; ``boundary_constraints``
        may tie it to the final state, a periodic orbit say).
    n_u : int
        Number of controls.
    horizon : float or (float, float)
        Duration T of the problem [s], the grid being ``t_k = k T / N`` (``s_k T`` on ``grid``); or a pair
        ``(T_min, T_max)``, ``0 < T_min <= T_max``, that makes the final time a decision
        variable within those bounds (time dilation on the fixed normalised grid).
    N : int
        Number of zero-order-hold intervals (N + 1 nodes); may be left out when ``grid`` is given.
    grid : array_like, shape (N + 1,), optional
        Node fractions of the horizon, ``0 = s_0 < s_1 < ... < s_N = 1``: the nodes are at ``t_k = s_k T``
        (also with a free final time); uniform (``s_k = k / N``) by default.  An objective that integrates
        over the grid takes the interval lengths from :meth:`interval_lengths` (or, with a free final
        time, ``T * numpy.diff(grid)``).
    objective : callable
        ``objective(X, U) -> cvxpy scalar expression`` to minimise, convex, where
        ``X`` is a cvxpy expression of shape ``(N + 1, n_x)`` (states at the
        nodes) and ``U`` one of shape ``(N, n_u)`` (the controls).  With a free
        final time it is called as ``objective(X, U, T)``, ``T`` a cvxpy scalar in
        seconds; with parameters ``P`` (a cvxpy vector of shape ``(n_p,)``) comes last:
        ``objective(X, U, P)`` or ``objective(X, U, T, P)``.
    constraints : callable, optional
        ``constraints(X, U) -> list of cvxpy constraints``, convex; called with the same
        arguments as ``objective``.
    jacobians : callable, optional
        ``jacobians(x, u) -> (A, B)`` with ``A`` of shape ``(K, n_x, n_x)`` and
        ``B`` of shape ``(K, n_x, n_u)``: the partial derivatives of ``f``; with
        parameters ``jacobians(x, u, p) -> (A, B, C)``, ``C = df/dp`` of shape
        ``(K, n_x, n_p)``.  Complex-step differentiation is used when omitted.
    x_bounds, u_bounds : pair of array_like, optional
        ``(lower, upper)`` bounds, shape ``(n_x,)`` and ``(n_u,)``; ``±inf`` for
        none.  State bounds hold at the nodes 1..N (and between them with
        ``between_nodes``); the re-simulation also reports them between nodes.
    x_scale, u_scale : array_like, optional
        Typical magnitudes of the states and controls, shape ``(n_x,)`` and
        ``(n_u,)``.  The subproblem works in ``x / x_scale``; the trust region
        and defect tolerances are measured in these units.  By default the
        largest finite bound magnitude, else 1.
    initial_guess : array_like, pair, dict or Result, optional
        Default starting point for :func:`~seqcvx.solve` (see its ``initial_guess``).
        By default, controls at the middle of their bounds (0 where unbounded), the
        parameters at the middle of theirs, the final time at the middle of
        ``horizon``, and the states by forward simulation.
    substeps : int, optional
        Runge-Kutta 4 steps per interval for the nonlinear flow (even, >= 2).
        By default ``max(2, 2 * ceil(400 / N))`` (about 800 steps over the horizon).
    path_constraints : callable, optional
        ``g(x, u) -> (K, n_g)`` (``g(x, u, p)`` with parameters), vectorised like the
        dynamics, feasible where every component is ``<= 0``; nonconvex constraints
        (keep-out zones, a thrust lower bound).  They are imposed at the N + 1 points
        ``(x_k, u_k)``, k = 0..N-1, and ``(x_N, u_{N-1})`` — every node with the
        control of the interval that starts there (the last node with the last
        control) — so a state-only constraint holds at every node and a mixed or
        control-only one on every interval; with ``between_nodes`` also inside every
        interval.  Each iteration linearises them about the reference with a
        non-negative buffer under the exact L1 penalty.  Differentiated by complex step
        unless ``path_jacobians`` is given.
    path_jacobians : callable, optional
        ``path_jacobians(x, u) -> (G_x, G_u)`` of shapes ``(K, n_g, n_x)`` and
        ``(K, n_g, n_u)`` (with parameters ``(G_x, G_u, G_p)``, ``G_p`` of shape
        ``(K, n_g, n_p)``).
    path_names : sequence of str, optional
        A name for each component of ``path_constraints`` (messages, the re-simulation's
        report); by default ``g[0], g[1], ...``.
    path_scale : array_like, optional
        Typical change of each path constraint, shape ``(n_g,)``: violations are measured
        in ``g / path_scale``.  By default the largest change of ``g_j`` per scaled unit of
        the states, controls and parameters, at ``x0`` with the default controls (1 where
        that is 0).
    boundary_constraints : callable, optional
        Nonlinear boundary conditions ``h(x0, xN) -> (n_h,)`` (``h(x0, xN, T)`` with a free final
        time, parameters ``p`` last, as ``objective`` takes them), not vectorised: ``x0`` and ``xN``
        of shape ``(n_x,)``; a circular final orbit, a unit quaternion reached up to sign, a final
        position on a curve.  Each component is an equality ``h_j = 0`` or an inequality
        ``h_j <= 0`` (``boundary_kinds``), linearised each iteration with buffers under the exact
        L1 penalty like the path constraints, and checked again at the re-simulated final state.
        Differentiated by complex step unless ``boundary_jacobians`` is given.
    boundary_kinds : str or sequence of str, optional
        ``"eq"`` or ``"le"`` for each component of ``boundary_constraints`` (one string for all);
        all ``"eq"`` by default.
    boundary_jacobians : callable, optional
        ``boundary_jacobians(x0, xN[, T][, p]) -> (H_0, H_N[, H_T][, H_p])``, shapes
        ``(n_h, n_x)``, ``(n_h, n_x)``, ``(n_h,)`` and ``(n_h, n_p)``.
    boundary_names : sequence of str, optional
        A name for each component (messages); ``h[0], h[1], ...`` by default.
    boundary_scale : array_like, optional
        Typical change of each component, shape ``(n_h,)``: violations are measured in
        ``h / boundary_scale``.  By default the largest change of ``h_j`` per scaled unit of the
        final state, final time and parameters, at ``xN = x0`` (1 where that is 0).
    time_varying : bool
        The dynamics, their Jacobians and the path constraints take the time ``t`` [s] first:
        ``f(t, x, u[, p])`` with ``t`` of shape ``(K,)``, ``jacobians`` then returning
        ``∂f/∂t`` of shape ``(K, n_x)`` last, ``path_constraints`` ``g(t, x, u[, p])`` and
        ``path_jacobians`` ``G_t`` of shape ``(K, n_g)`` last.  Solved and simulated as the same
        problem with time as a clock state (:mod:`seqcvx.problem.clock`), also with a free final
        time; results have the problem's own ``n_x`` states.
    between_nodes : bool
        Also impose the state bounds and the path constraints at every Runge-Kutta
        substep inside each interval, and at the points between nodes where the
        converged trajectory's dense re-simulation violates them (the worst point of every
        gap between imposed points, a gap along which a limit rides its bound cut into
        pieces at once: :func:`~seqcvx.transcription.path.worst_points`); success then also
        needs the dense re-simulation within the tolerance between nodes.
    n_p : int
        Number of static design parameters (decision variables constant over the
        horizon that enter the dynamics), default 0.
    p_bounds : pair of array_like, optional
        ``(lower, upper)`` bounds of the parameters, shape ``(n_p,)`` each.
    p_scale : array_like, optional
        Typical magnitudes of the parameters, shape ``(n_p,)``; by default from the bounds.
    state_names, control_names, parameter_names : sequence of str, optional
        Labels used in plots, logs and messages; by default ``x[0], x[1], ...``,
        ``u[0], ...`` and ``p[0], ...``.
    state_units, control_units, parameter_units : sequence of str, optional
        Units used in plot labels.
    name : str, optional
        Name of the problem.

    Attributes
    ----------
    n_x : int
        Number of states, the length of ``x0``.
    grid : ndarray, shape (N + 1,)
        The node fractions of the horizon in use (``k / N`` on the uniform grid).
    uniform_grid : bool
        Whether the grid is uniform (no ``grid`` given, or one uniform to 1e-15).
    pinned_controls : ndarray of int
        Controls the constraints pin to given values on every interval, whose curvature the second-order model
        leaves out (the stretches of phases on grids of their own, :mod:`seqcvx.problem.phases`); none by default.
    n_g : int
        Number of path constraints (0 without them).
    free_start : ndarray of bool, shape (n_x,)
        The components of ``x0`` left free (``x0`` holds their guess).
    n_h : int
        Number of boundary conditions (0 without them).
    clocked : Problem or None
        With ``time_varying``, the same problem with the clock as a last state (what is solved); else None.
    boundary : BoundaryConditions or None
        The validated boundary conditions (:mod:`seqcvx.problem.boundary`): kinds, names, scales.
    free_final_time : bool
        Whether ``horizon`` was a pair.
    final_time_bounds : (float, float)
        ``(T_min, T_max)``; both equal to ``horizon`` when it is fixed.
    x_bounds, u_bounds, p_bounds : tuple of (ndarray, ndarray)
        The validated ``(lower, upper)`` bounds, shapes ``(n_x,)``, ``(n_u,)``, ``(n_p,)``,
        ``-inf``/``inf`` where there are none.
    x_scale, u_scale, p_scale : ndarray
        The scales in use, shapes ``(n_x,)``, ``(n_u,)``, ``(n_p,)`` (given or by default).
    final_time_scale : float
        The scale of a free final time, ``T_max``.
    path_scale : ndarray, shape (n_g,)
        The path constraints' scales in use.
    substeps : int
        Runge-Kutta 4 steps per interval in use (given or by default).
    scales_given : tuple of bool
        Whether ``x_scale``, ``u_scale`` and ``path_scale`` were given (:func:`~seqcvx.solve` derives the
        others from the guess, see :mod:`seqcvx.iteration.scaling`).
    substeps_given : bool
        Whether ``substeps`` was given (:func:`~seqcvx.solve` raises a default one until the re-simulation
        verifies the flow).
    state_names, control_names, parameter_names, path_names : tuple of str
        Labels: the given ones, by default ``("x[0]", "x[1]", ...)``, ``("u[0]", ...)``, ``("p[0]", ...)``,
        ``("g[0]", ...)``.
    state_units, control_units, parameter_units : tuple of str
        Units; empty strings by default.
    """

    def __init__(
        self,
        dynamics: Dynamics,
        x0: Any,
        *,
        n_u: int,
        horizon: float | tuple[float, float],
        N: int | None = None,
        objective: Objective,
        constraints: Constraints | None = None,
        jacobians: Jacobians | None = None,
        x_bounds: Any = None,
        u_bounds: Any = None,
        x_scale: Any = None,
        u_scale: Any = None,
        initial_guess: Any = None,
        substeps: int | None = None,
        path_constraints: Dynamics | None = None,
        path_jacobians: Jacobians | None = None,
        path_names: Sequence[str] | None = None,
        path_scale: Any = None,
        between_nodes: bool = False,
        grid: Any = None,
        boundary_constraints: Callable[..., Any] | None = None,
        boundary_kinds: str | Sequence[str] | None = None,
        boundary_jacobians: Callable[..., Any] | None = None,
        boundary_names: Sequence[str] | None = None,
        boundary_scale: Any = None,
        time_varying: bool = False,
        n_p: int = 0,
        p_bounds: Any = None,
        p_scale: Any = None,
        state_names: Sequence[str] | None = None,
        control_names: Sequence[str] | None = None,
        parameter_names: Sequence[str] | None = None,
        state_units: Sequence[str] | None = None,
        control_units: Sequence[str] | None = None,
        parameter_units: Sequence[str] | None = None,
        name: str = "problem",
    ) -> None:
        for label, function in (("dynamics", dynamics), ("objective", objective), ("constraints", constraints),
                                ("jacobians", jacobians), ("path_constraints", path_constraints),
                                ("path_jacobians", path_jacobians)):
            if function is not None and not callable(function):
                raise ProblemDefinitionError(f"'{label}' must be callable, got {function!r}.")
        if dynamics is None or objective is None:
            raise ProblemDefinitionError("'dynamics' and 'objective' must be callable.")
        if path_jacobians is not None and path_constraints is None:
            raise ProblemDefinitionError("'path_jacobians' needs 'path_constraints'.")
        if not isinstance(between_nodes, (bool, np.bool_)):
            raise ProblemDefinitionError(f"'between_nodes' must be True or False, got {between_nodes!r}.")
        if not isinstance(time_varying, (bool, np.bool_)):
            raise ProblemDefinitionError(f"'time_varying' must be True or False, got {time_varying!r}.")
        self.time_varying = bool(time_varying)
        given_x0 = x0
        items = list(np.asarray(x0, dtype=object)) if np.ndim(x0) == 1 else None
        free_start = np.array([item is None for item in items], dtype=bool) if items is not None else None
        try:
            x0 = np.asarray(x0 if items is None else [0.0 if item is None else item for item in items], dtype=float)
        except (TypeError, ValueError) as error:
            raise ProblemDefinitionError(f"'x0' must be numbers or None (a free component), got {given_x0!r}.") \
                from error
        if x0.ndim != 1 or x0.size == 0:
            raise ProblemDefinitionError(f"'x0' must only have one dimension, got shape {x0.shape}.")
        if not np.all(np.isfinite(x0)):
            raise ProblemDefinitionError(f"'x0' must be finite (None for a free component), got {given_x0!r}.")
        self.n_u = count(n_u, "n_u", 1)
        fractions, self.N = parse_grid(grid, N)
        self.uniform_grid = fractions is None
        self.grid = np.linspace(0.0, 1.0, self.N + 1) if fractions is None else fractions
        self.pinned_controls = np.zeros(0, dtype=int)
        self.n_p = count(n_p, "n_p", 0)
        low, high, self.free_final_time = parse_horizon(horizon)
        self.final_time_bounds = (low, high)
        self.horizon = (low, high) if self.free_final_time else low
        self.final_time_scale = high
        self.substeps_given = substeps is not None
        if substeps is None:
            substeps = _default_substeps(self.N)

        self.dynamics = dynamics
        self.n_x = x0.size
        self.objective = objective
        self.constraints = constraints
        self.jacobians = jacobians
        self.x_bounds = bounds(x_bounds, "x_bounds", self.n_x)
        self.free_start = free_start
        x0 = np.where(free_start, _middle(self.x_bounds), x0)  # a free component's guess: its bounds' middle
        self.x0 = x0
        self.u_bounds = bounds(u_bounds, "u_bounds", self.n_u)
        self.p_bounds = bounds(p_bounds, "p_bounds", self.n_p)
        outside = np.flatnonzero(((x0 < self.x_bounds[0]) | (x0 > self.x_bounds[1])) & ~free_start)
        if outside.size:
            raise ProblemDefinitionError(f"'x0' violates 'x_bounds' at state {outside[0]}: {x0[outside[0]]}.")
        self.x_scale = scale(x_scale, "x_scale", self.x_bounds)
        self.u_scale = scale(u_scale, "u_scale", self.u_bounds)
        self.scales_given = (x_scale is not None, u_scale is not None, path_scale is not None)
        self.p_scale = scale(p_scale, "p_scale", self.p_bounds)
        self.initial_guess = initial_guess
        self.substeps = substep_count(substeps)
        self.between_nodes = bool(between_nodes)
        self.state_names = labels(state_names, "state_names", self.n_x, "x")
        self.control_names = labels(control_names, "control_names", self.n_u, "u")
        self.parameter_names = labels(parameter_names, "parameter_names", self.n_p, "p")
        self.state_units = labels(state_units, "state_units", self.n_x, None)
        self.control_units = labels(control_units, "control_units", self.n_u, None)
        self.parameter_units = labels(parameter_units, "parameter_units", self.n_p, None)
        self.name = str(name)
        self.path_constraints = path_constraints
        self.path_jacobians = path_jacobians
        if self.time_varying:  # solved and simulated as the same problem with a clock state, which checks them
            self.clocked: Problem | None = clocked(self, dict(
                dynamics=dynamics, jacobians=jacobians, path_constraints=path_constraints,
                path_jacobians=path_jacobians, path_names=path_names, path_scale=path_scale,
                substeps=substeps if self.substeps_given else None,
                boundary_constraints=boundary_constraints, boundary_kinds=boundary_kinds,
                boundary_jacobians=boundary_jacobians, boundary_names=boundary_names, boundary_scale=boundary_scale))
            self.n_g, self.path_names, self.path_scale = self.clocked.n_g, self.clocked.path_names, \
                self.clocked.path_scale
            self.boundary, self.n_h = self.clocked.boundary, self.clocked.n_h
            return
        self.clocked = None
        check_dynamics(self)
        self.n_g = 0 if path_constraints is None else path_constraint_count(self)
        self.path_names = labels(path_names, "path_names", self.n_g, "g")
        self.path_scale = path_scale_in_use(self, path_scale)
        if boundary_constraints is None:
            for label, given in (("boundary_kinds", boundary_kinds), ("boundary_jacobians", boundary_jacobians),
                                 ("boundary_names", boundary_names), ("boundary_scale", boundary_scale)):
                if given is not None:
                    raise ProblemDefinitionError(f"'{label}' needs 'boundary_constraints'.")
            self.boundary: BoundaryConditions | None = None
        else:
            self.boundary = BoundaryConditions(
                boundary_constraints, boundary_kinds, boundary_jacobians, boundary_names, boundary_scale, x0=x0,
                free_final_time=self.free_final_time, n_p=self.n_p,
                probe=(self.default_final_time(), self.default_parameters()),
                scales=(self.x_scale, self.final_time_scale, self.p_scale))
        self.n_h = 0 if self.boundary is None else self.boundary.n_h

    def with_scales(self, x_scale: np.ndarray, u_scale: np.ndarray) -> Problem:
        """A copy of the problem with other state and control scales, its default path and boundary scales derived anew.

        Parameters
        ----------
        x_scale : ndarray, shape (n_x,)
            The states' scales, finite and positive.
        u_scale : ndarray, shape (n_u,)
            The controls' scales, finite and positive.

        Returns
        -------
        Problem
            A shallow copy: the same functions, bounds and names.
        """
        rescaled = copy.copy(self)
        rescaled.x_scale = scale(x_scale, "x_scale", self.x_bounds)
        rescaled.u_scale = scale(u_scale, "u_scale", self.u_bounds)
        if not self.scales_given[2]:
            rescaled.path_scale = path_scale_in_use(rescaled, None)
        if self.boundary is not None:
            rescaled.boundary = self.boundary.rescaled((rescaled.x_scale, self.final_time_scale, self.p_scale))
        return rescaled

    def with_initial_state(self, x0: np.ndarray) -> Problem:
        """A copy of the problem whose free initial components (``free_start``) take the values of ``x0``.

        Parameters
        ----------
        x0 : ndarray, shape (n_x,)
            An initial state (its fixed components are ignored).

        Returns
        -------
        Problem
            A shallow copy: the same functions, bounds, scales and names.
        """
        started = copy.copy(self)
        started.x0 = np.where(self.free_start, np.asarray(x0, dtype=float), self.x0)
        if self.clocked is not None:  # (what is solved and simulated: the clock starts at 0 still)
            started.clocked = self.clocked.with_initial_state(np.append(started.x0, 0.0))
        return started

    def with_substeps(self, substeps: int) -> Problem:
        """A copy of the problem whose flow takes another number of Runge-Kutta 4 steps per interval.

        Parameters
        ----------
        substeps : int
            Steps per interval, even and >= 2.

        Returns
        -------
        Problem
            A shallow copy: the same functions, bounds, scales and names.
        """
        finer = copy.copy(self)
        finer.substeps = substep_count(substeps)
        return finer

    def with_grid(self, grid: Any) -> Problem:
        """A copy of the problem on other node fractions (what :func:`~seqcvx.refine` solves on each mesh).

        The objective, the constraints and every function are the same: they must not depend on the grid (an
        integral cost written as a state, ``c' = L(x, u)``, does not; one summed over the intervals with their
        lengths does, and needs the problem built again instead).  A default ``substeps`` is derived for the new
        N; the copy has no ``initial_guess`` (its arrays were for the old grid).

        Parameters
        ----------
        grid : array_like, shape (M + 1,)
            Node fractions of the horizon, ``0 = s_0 < ... < s_M = 1``.

        Returns
        -------
        Problem
            A shallow copy with ``N = M``.
        """
        fractions, N = parse_grid(grid, None)
        moved = copy.copy(self)
        moved.N, moved.uniform_grid = N, fractions is None
        moved.grid = np.linspace(0.0, 1.0, N + 1) if fractions is None else fractions
        moved.initial_guess = None
        if not self.substeps_given:
            moved.substeps = _default_substeps(N)
        if self.clocked is not None:
            moved.clocked = self.clocked.with_grid(moved.grid)
        return moved

    # -- the grid ----------------------------------------------------------------------------

    @property
    def dt(self) -> float:
        """Interval length T / N [s] of a fixed horizon on the uniform grid (see :meth:`interval_lengths`)."""
        if not getattr(self, "uniform_grid", True):  # (a result saved before grids were kept: uniform)
            raise ProblemDefinitionError(
                f"the grid of {self.name!r} is not uniform: its intervals differ in length (use interval_lengths()).")
        return self._fixed_horizon("dt") / self.N

    def interval_lengths(self, final_time: float | None = None) -> np.ndarray:
        """The intervals' lengths ``t_{k+1} - t_k`` [s].

        Parameters
        ----------
        final_time : float, optional
            T; needed when the final time is free, else the fixed horizon.

        Returns
        -------
        ndarray, shape (N,)
        """
        return np.diff(self.node_times(final_time))

    @property
    def t(self) -> np.ndarray:
        """Node times of a fixed horizon, shape (N + 1,) [s] (see :meth:`node_times` for a free one)."""
        return self.node_times()

    def node_times(self, final_time: float | None = None) -> np.ndarray:
        """Node times ``t_k = s_k T`` [s] (``k T / N`` on the uniform grid).

        Parameters
        ----------
        final_time : float, optional
            T; needed when the final time is free, else the fixed horizon.

        Returns
        -------
        ndarray, shape (N + 1,)
        """
        T = self._fixed_horizon("node_times()") if final_time is None else float(final_time)
        return np.linspace(0.0, T, self.N + 1) if getattr(self, "uniform_grid", True) else T * self.grid

    def _fixed_horizon(self, what: str) -> float:
        if self.free_final_time:
            raise ProblemDefinitionError(
                f"the final time of {self.name!r} is free: {what} needs it (use node_times(final_time), "
                "or the solution's Result.t and Result.final_time).")
        return self.final_time_bounds[0]

    # -- default guesses ---------------------------------------------------------------------

    def default_controls(self) -> np.ndarray:
        """Controls at the middle of their bounds, the same on every interval.

        An infinite bound is replaced by 0 (or by the finite bound, if that lies beyond 0):
        bounds ``(-inf, inf)`` give 0, ``(-inf, 5)`` give 2.5 and ``(-inf, -3)`` give -3.

        Returns
        -------
        ndarray, shape (N, n_u)
        """
        return np.tile(_middle(self.u_bounds), (self.N, 1))

    def default_parameters(self) -> np.ndarray:
        """Parameters at the middle of their bounds (as :meth:`default_controls` does for controls).

        Returns
        -------
        ndarray, shape (n_p,)
        """
        return _middle(self.p_bounds)

    def default_final_time(self) -> float:
        """The middle of ``final_time_bounds`` (the horizon itself when it is fixed).

        Returns
        -------
        float
        """
        return 0.5 * (self.final_time_bounds[0] + self.final_time_bounds[1])

    # -- the user's functions ----------------------------------------------------------------

    def _arguments(self, x: np.ndarray, u: np.ndarray, p: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """The arguments of the user's functions: ``(x, u)``, or ``(x, u, p)`` with parameters."""
        if not self.n_p:
            return (x, u)
        if p is None:
            p = np.tile(self.default_parameters(), (x.shape[0], 1))
        return (x, u, p)

    def f(self, x: np.ndarray, u: np.ndarray, p: np.ndarray | None = None, *, checked: bool = True) -> np.ndarray:
        """Evaluate the dynamics, checking the shape and finiteness of the result.

        Parameters
        ----------
        x : ndarray, shape (K, n_x)
            States, one evaluation per row.
        u : ndarray, shape (K, n_u)
            Controls, one evaluation per row.
        p : ndarray, shape (K, n_p), optional
            Parameters (ignored without them; the defaults when omitted).
        checked : bool
            Check the result (False: the caller checks what it computes from it).

        Returns
        -------
        ndarray, shape (K, n_x)
            ``dx/dt`` at each row.

        Raises
        ------
        DynamicsError
            If ``dynamics`` returns the wrong shape or a non-finite value.
        """
        return checked_dynamics(self.dynamics(*self._arguments(x, u, p)), x, u, self.state_names, checked)

    def jac(self, x: np.ndarray, u: np.ndarray, p: np.ndarray | None = None, *,
            checked: bool = True) -> tuple[np.ndarray, ...]:
        """Partial derivatives of the dynamics, from ``jacobians`` or by complex step.

        Parameters
        ----------
        x : ndarray, shape (K, n_x)
            States, one evaluation per row.
        u : ndarray, shape (K, n_u)
            Controls, one evaluation per row.
        p : ndarray, shape (K, n_p), optional
            Parameters (ignored without them; the defaults when omitted).
        checked : bool
            Check the results' shapes and finiteness (False: the caller checks what it
            computes from them).

        Returns
        -------
        A : ndarray, shape (K, n_x, n_x)
            ``df/dx``.
        B : ndarray, shape (K, n_x, n_u)
            ``df/du``.
        C : ndarray, shape (K, n_x, n_p)
            ``df/dp``; returned only when the problem has parameters.
        """
        arguments = self._arguments(x, u, p)
        if self.jacobians is None:
            return tuple(complex_step_jacobians(
                lambda *z: self.f(*z[:2], *z[2:], checked=checked), arguments, label="dynamics",
                output_names=[f"state {j} ({name!r})" for j, name in enumerate(self.state_names)], checked=checked))
        names = ("A", "B", "C")[: len(arguments)]
        shapes = [(x.shape[0], self.n_x, a.shape[1]) for a in arguments]
        return checked_jacobians(self.jacobians(*arguments), "jacobians", names, shapes, checked)

    def f_and_jac(self, x: np.ndarray, u: np.ndarray, p: np.ndarray | None = None, *,
                  checked: bool = True) -> tuple[np.ndarray, ...]:
        """The dynamics and their partial derivatives together: :meth:`f`, then :meth:`jac`.

        By complex step, unchecked, the values come from the derivatives' own evaluation (one
        call of ``dynamics`` instead of two).

        Parameters
        ----------
        x : ndarray, shape (K, n_x)
            States, one evaluation per row.
        u : ndarray, shape (K, n_u)
            Controls, one evaluation per row.
        p : ndarray, shape (K, n_p), optional
            Parameters (ignored without them; the defaults when omitted).
        checked : bool
            Check the results (see :meth:`f` and :meth:`jac`).

        Returns
        -------
        dx : ndarray, shape (K, n_x)
        A : ndarray, shape (K, n_x, n_x)
        B : ndarray, shape (K, n_x, n_u)
        C : ndarray, shape (K, n_x, n_p)
            Returned only when the problem has parameters.
        """
        if checked or self.jacobians is not None:
            return (self.f(x, u, p, checked=checked), *self.jac(x, u, p, checked=checked))
        arguments = self._arguments(x, u, p)
        value, jacobians = complex_step_value_and_jacobians(
            lambda *z: self.f(*z[:2], *z[2:], checked=False), arguments, label="dynamics",
            output_names=self.state_names, checked=False)
        return (value, *jacobians)

    def path(self, x: np.ndarray, u: np.ndarray, p: np.ndarray | None = None, *,
             checked: bool = True) -> np.ndarray:
        """Evaluate the path constraints ``g`` (feasible where ``<= 0``).

        Parameters
        ----------
        x : ndarray, shape (K, n_x)
            States, one evaluation per row.
        u : ndarray, shape (K, n_u)
            Controls, one evaluation per row.
        p : ndarray, shape (K, n_p), optional
            Parameters (ignored without them; the defaults when omitted).
        checked : bool
            Check the shape and finiteness of the result.

        Returns
        -------
        ndarray, shape (K, n_g)
        """
        g = np.asarray(self.path_constraints(*self._arguments(x, u, p)))
        if checked:
            check_path_values(g, x.shape[0], self.n_g, self.path_names)
        return g

    def path_jac(self, x: np.ndarray, u: np.ndarray, p: np.ndarray | None = None, *,
                 checked: bool = True) -> tuple[np.ndarray, ...]:
        """Partial derivatives of the path constraints, from ``path_jacobians`` or by complex step.

        Parameters
        ----------
        x : ndarray, shape (K, n_x)
            States, one evaluation per row.
        u : ndarray, shape (K, n_u)
            Controls, one evaluation per row.
        p : ndarray, shape (K, n_p), optional
            Parameters (ignored without them; the defaults when omitted).
        checked : bool
            Check the results' shapes and finiteness.

        Returns
        -------
        G_x : ndarray, shape (K, n_g, n_x)
        G_u : ndarray, shape (K, n_g, n_u)
        G_p : ndarray, shape (K, n_g, n_p)
            Returned only when the problem has parameters.
        """
        arguments = self._arguments(x, u, p)
        if self.path_jacobians is None:
            return tuple(complex_step_jacobians(
                lambda *z: self.path(*z[:2], *z[2:], checked=checked), arguments, label="path_constraints",
                output_names=[f"constraint {j} ({name!r})" for j, name in enumerate(self.path_names)],
                checked=checked))
        names = ("G_x", "G_u", "G_p")[: len(arguments)]
        shapes = [(x.shape[0], self.n_g, a.shape[1]) for a in arguments]
        return checked_jacobians(self.path_jacobians(*arguments), "path_jacobians", names, shapes, checked)

    def __repr__(self) -> str:
        return (f"Problem({self.name!r}, n_x={self.n_x}, n_u={self.n_u}, N={self.N}, "
                f"horizon={self.horizon})")


def _middle(limits: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The middle of each ``(lower, upper)`` pair, infinite bounds replaced by 0 or the finite bound."""
    lower, upper = limits
    low = np.where(np.isfinite(lower), lower, np.minimum(upper, 0.0))
    high = np.where(np.isfinite(upper), upper, np.maximum(lower, 0.0))
    return np.where(np.isfinite(low) & np.isfinite(high), 0.5 * (low + high), 0.0)


def _default_substeps(N: int) -> int:
    """The default Runge-Kutta steps per interval of N intervals: ``max(2, 2 ceil(400 / N))``."""
    return max(2, 2 * math.ceil(_RK_STEPS_PER_HORIZON / (2 * N)))
