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
region are assembled beside it (:mod:`seqcvx.iteration.layout`) as sparse matrices whose sparsity
patterns never change (until constraint points are added between nodes), so each iteration only
writes new values into fixed positions (the curvature's from :mod:`seqcvx.iteration.curvature_terms`)
and the solver back-end (:mod:`seqcvx.backends`) keeps its workspace.  This
keeps the build linear in N; cvxpy's DPP compilation of the same problem grows
quadratically (1.2–2.9 s at N = 1000 on the car).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..backends import SOLVED, BackendSolution, ConicProgram, choose_solver, make_backend
from ..backends.piqp_backend import PIQPBackend
from ..errors import SolverUnavailableError
from ..problem.problem import Problem
from ..transcription.discretize import Discretization
from ..transcription.flow_model import FlowModel
from ..transcription.path import ElasticRows
from .active_set import KKTSystem, active_set_step
from .curvature import Curvature, block_steps
from .curvature_terms import CurvatureTerms
from .layout import Columns, Layout, assemble, q_bounds, user_cones
from .user_program import UserProgram

#: The statuses of a subproblem the solver choice's fallback back-end is asked to solve again (the first back-end's
#: own iteration limit or numerical trouble, not an infeasible program: that one the restoration takes).
FALLBACK_STATUSES = ("max_iterations", "numerical_error")

__all__ = ["Subproblem", "SubproblemSolution"]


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
    z : ndarray, shape (n,), or None
        The program's primal solution (scaled columns of :mod:`seqcvx.iteration.layout`); None if not solved.
    y : ndarray, shape (m,), or None
        Its dual solution, the dynamics rows' replaced by ``-dynamics_multipliers`` (the multipliers of the exact
        program, see :meth:`~seqcvx.iteration.curvature_terms.CurvatureTerms.multipliers`); None without duals.
    key : tuple or None
        Which fixed-pattern program produced it (see :meth:`Subproblem.kkt_residual`).
    gradient : ndarray, shape (n,), or None
        The gradient of the user's objective at ``z`` as the program wrote it (its columns).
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
    z: np.ndarray | None = None
    y: np.ndarray | None = None
    key: tuple | None = None
    gradient: np.ndarray | None = None

    @property
    def solved(self) -> bool:
        """Whether the solver returned a usable solution."""
        return self.status in SOLVED

    @property
    def needed(self) -> float:
        """The largest virtual control or buffer the step needed (scaled; 0: it met every linear model)."""
        return float(max(np.max(np.abs(self.virtual)), np.max(self.buffers, initial=0.0)))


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
    user : UserProgram, optional
        The user's program of a problem with the same objective, constraints, sizes and scales (``problem`` with
        other substeps), kept rather than canonicalised again; by default made from ``problem``.
    """

    def __init__(self, problem: Problem, model: FlowModel, *, solver: str, virtual_weight: float,
                 user: UserProgram | None = None) -> None:
        self.problem = problem
        self.model = model
        self.user = UserProgram(problem) if user is None else user
        self.choice = choose_solver(solver, [kind for kind, *_ in user_cones(self.user.form.dims)])
        self.backend = self._primary()
        self._spare = self.backend  # the first program solved takes it; the others make their own
        self._fallbacks: dict[tuple, Any] = {}  # the fallback back-end's, by program pattern
        self.virtual_weight = float(virtual_weight)
        self.columns = Columns.of(problem, self.user.form)
        self.curvature_terms = CurvatureTerms(problem, model)
        self._layouts: dict[tuple, Layout] = {}
        self._backends: dict[tuple, object] = {}
        self._kkt_rows: dict[tuple, Any] = {}  # each layout's A, its linear models' entries rewritten per residual
        self._scaled: tuple[Discretization, np.ndarray, np.ndarray] | None = None  # the last scaled Jacobians

    def reset(self) -> None:
        """Forget the assembled programs and solver workspaces (the elastic rows' pattern changed)."""
        self._layouts.clear()
        self._backends.clear()
        self._kkt_rows.clear()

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
        for values, (lower, upper) in ((x[1:], problem.x_bounds), (u, problem.u_bounds), (q, q_bounds(problem))):
            violations.append(float(np.max(np.fmax(lower - values, values - upper), initial=0.0)))
        return cost, max(violations)

    # -- solve -------------------------------------------------------------------------------

    def program(self, x: np.ndarray, w: np.ndarray, linear: Discretization, rows: ElasticRows | None,
                trust_weight: float, *, virtual: bool = True,
                weights: tuple[np.ndarray, np.ndarray] | None = None,
                curvature: Curvature | None = None,
                correction: tuple[np.ndarray, np.ndarray] | None = None, mirror: float = 1.0,
                radius: float = math.inf, objective_weight: float = 1.0, squared: bool = False) -> ConicProgram:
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
            models' constant terms (see :func:`seqcvx.iteration.step.linearisation_error`).
        mirror : float
            How much of a negative reduced-Hessian eigenvalue the Riccati convexification mirrors
            (``riccati_convexify``'s ``mirror``: 1 mirrors it, 0 lifts it to the floor only).
        radius : float
            The hard trust region's radius Δ: ``|ẑ - z̄̂| <= Δ`` on every scaled state (nodes 1..N), control,
            parameter and free final time; ``inf`` for none (the proximal term alone).
        objective_weight : float
            The weight of the user's objective (1; small in a feasibility restoration, which minimises the
            penalised infeasibility; not with ``curvature``, whose Riccati form carries the objective whole).
        squared : bool
            Penalise the virtual control and the buffers by ``½ Σ weight × value²`` instead of
            ``Σ weight × value`` (a restoration's squared infeasibility).

        Returns
        -------
        ConicProgram
        """
        key = self._key(virtual, rows, curvature, radius)
        if key not in self._layouts:
            self._layouts[key] = assemble(self.problem, self.model, self.user.form, self.columns, virtual=virtual,
                                          rows=rows, curved=curvature is not None,
                                          virtual_weight=self.virtual_weight, boxed=math.isfinite(radius))
        layout = self._layouts[key]
        sx, sw, N = self.model.x_scale, self.model.w_scale, self.problem.N
        A_hat, B_hat = self._write_rows(layout, x, w, linear, rows, correction, radius)
        xs, ws = x / sx, w / sw
        weight = 2.0 * trust_weight / N  # (w / N) ||z - r||^2 = ½ zᵀ (2w/N) z - (2w/N) rᵀ z + const
        layout.P.data[:] = objective_weight * layout.P_user + weight * layout.P_diag
        q = layout.q_user.copy()
        q[: self.user.form.width] *= objective_weight  # the user's columns (the penalties' keep their weights)
        q_ref = ws[0, self.problem.n_u:]
        q[layout.prox_cols] -= weight * layout.prox_diag * np.concatenate([xs.ravel(), ws[:, :self.problem.n_u].ravel(),
                                                                          q_ref])
        if curvature is not None:
            blocks, linear_terms, riccati = self.curvature_terms.terms(layout, curvature, A_hat, B_hat, linear,
                                                                       trust_weight, mirror)
            if riccati:  # the blocks already hold the user's cost and the proximal term
                reference = np.zeros(layout.P.shape[0])
                reference[layout.prox_cols] = np.concatenate([xs.ravel(), ws[:, :self.problem.n_u].ravel(), q_ref])
                layout.P.data[:] = 0.0
                quadratic, linear_part = layout.node_quadratic
                q = layout.q_user + linear_part + quadratic @ reference
            _add_blocks(layout, layout.P.data, q, blocks, linear_terms, xs, ws)
        if weights is not None and squared:  # ½ Σ weight × value², on the diagonal (ν⁺, ν⁻, then the buffers)
            if layout.nu is not None:
                q[layout.nu[0]] = q[layout.nu[1]] = 0.0
            q[layout.buffers] = 0.0
            virtual_weights = np.tile(weights[0].ravel(), 2) if layout.nu is not None else np.zeros(0)
            layout.P.data[layout.square_pos] += np.concatenate([virtual_weights, weights[1]])
        elif weights is not None:
            if layout.nu is not None:
                q[layout.nu[0]] = q[layout.nu[1]] = weights[0]
            q[layout.buffers] = weights[1]
        return ConicProgram(P=layout.P, q=q, A=layout.A, b=layout.b, cones=layout.cones)

    def _write_rows(self, layout: Layout, x: np.ndarray, w: np.ndarray, linear: Discretization,
                    rows: ElasticRows | None, correction: tuple[np.ndarray, np.ndarray] | None,
                    radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Write the linearised dynamics, the elastic rows and the trust box about ``(x, w)`` into ``layout``'s ``A``
        and ``b`` (see :meth:`program`); return the scaled Jacobians ``Â`` (N, n_x, n_x) and ``B̂`` (N, n_x, n_w)."""
        sx, sw, N, n = self.model.x_scale, self.model.w_scale, self.problem.N, self.problem.n_x
        A_hat, B_hat = self._scaled_jacobians(linear)
        xs, ws = x / sx, w / sw
        c_hat = linear.flow / sx - np.einsum("kij,kj->ki", A_hat, xs[:-1]) - np.einsum("kij,kj->ki", B_hat, ws)
        _write_linear_rows(layout, layout.A.data, A_hat, B_hat, rows)
        layout.b[: N * n] = c_hat.ravel() if correction is None else (c_hat + correction[0]).ravel()
        if rows is not None:
            layout.b[layout.elastic_rows] = rows.change(xs, ws) - rows.value  # (the coefficients at the reference)
            if correction is not None:
                layout.b[layout.elastic_rows] -= correction[1]
        if math.isfinite(radius):
            centre = np.concatenate([xs[0][self.problem.free_start], xs[1:].ravel(), ws[:, : self.problem.n_u].ravel(),
                                     ws[0, self.problem.n_u:]])
            layout.b[layout.box_rows] = np.concatenate([centre + radius, radius - centre])
        return A_hat, B_hat

    def solve(self, x: np.ndarray, w: np.ndarray, linear: Discretization, rows: ElasticRows | None,
              trust_weight: float, *, virtual: bool = True, time_limit: float = math.inf,
              weights: tuple[np.ndarray, np.ndarray] | None = None,
              curvature: Curvature | None = None,
              correction: tuple[np.ndarray, np.ndarray] | None = None, mirror: float = 1.0,
              radius: float = math.inf, objective_weight: float = 1.0, squared: bool = False) -> SubproblemSolution:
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
        radius : float
            The hard trust region's radius (see :meth:`program`).
        objective_weight : float
            The weight of the user's objective (see :meth:`program`).
        squared : bool
            Penalise the infeasibility squared (see :meth:`program`).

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
                               curvature=curvature, correction=correction, mirror=mirror, radius=radius,
                               objective_weight=objective_weight, squared=squared)
        key = self._key(virtual, rows, curvature, radius)
        if key not in self._backends:
            spare, self._spare = self._spare, None
            self._backends[key] = spare or self._primary()
        try:
            outcome = self._backends[key].solve(program, accuracy=accuracy, time_limit=time_limit)
        except SolverUnavailableError:
            raise
        except Exception as exc:  # noqa: BLE001 - a solver fault is a failed subproblem, handled by the loop
            del self._backends[key]  # its state is unknown: start afresh next time
            outcome = BackendSolution(f"error: {type(exc).__name__}: {exc}", None, 0.0)
        if outcome.status in FALLBACK_STATUSES and self.choice.fallback:
            outcome = self._fallback(key, program, accuracy, time_limit, outcome)
        R = 0 if rows is None else rows.value.size
        if outcome.status not in SOLVED:
            nan = math.nan
            return SubproblemSolution(x=np.full_like(x, nan), w=np.full_like(w, nan), virtual=np.full((N, n), nan),
                                      buffers=np.full(R, nan), cost=nan, step=nan, status=outcome.status,
                                      solver_time=outcome.solver_time)
        return self._solution(self._layouts[key], key, outcome.z, outcome.y, x, w, curvature, outcome.status,
                              outcome.solver_time, riccati=curvature is not None and
                              self.curvature_terms.convexified is not None)

    def active_set_step(self, x: np.ndarray, w: np.ndarray, linear: Discretization, rows: ElasticRows | None,
                        solution: SubproblemSolution, curvature: Curvature, *,
                        weights: tuple[np.ndarray, np.ndarray], objective_weight: float = 1.0,
                        correction: tuple[np.ndarray, np.ndarray] | None = None,
                        start: KKTSystem | None = None) -> tuple[SubproblemSolution, KKTSystem] | None:
        """A Newton step on the active set of ``solution`` (:mod:`seqcvx.iteration.active_set`): the program
        ``solution`` solved, with the exact curvature ``curvature.raw`` in place of its convex form and no proximal
        term, minimised on the rows ``solution`` holds active (a hard trust region's left out).

        Parameters
        ----------
        x : ndarray, shape (N + 1, n_x)
            The reference states ``solution``'s program was built about.
        w : ndarray, shape (N, n_w)
            Its extended controls.
        linear : Discretization
            The linear model about ``(x, w)``.
        rows : ElasticRows or None
            The nonconvex constraints linearised about ``(x, w)``.
        solution : SubproblemSolution
            A solved exact-dynamics program with duals (its ``z``, ``y`` and ``key``).
        curvature : Curvature
            The second-order model that program was built with.
        weights : (ndarray, ndarray)
            The L1 penalty weights (see :meth:`program`; the buffers' are used).
        objective_weight : float
            The weight of the user's objective.
        correction : (ndarray, ndarray), optional
            A second-order correction of the linear models (see :meth:`program`).
        start : KKTSystem, optional
            The system the step before this correction ended with (same reference and curvature), to start from.

        Returns
        -------
        (SubproblemSolution, KKTSystem) or None
            The step's point (``status`` ``"optimal"``, no solver time; its multipliers where the whole step was
            taken, else ``solution``'s) and the KKT system it ended with, or None where the program is not a QP or
            the step could not be made (:func:`~seqcvx.iteration.active_set.active_set_step`).
        """
        layout = self._layouts.get(solution.key)
        if layout is None or layout.nu is not None or solution.z is None or solution.y is None \
                or layout.H_pos is None:
            return None
        self._write_rows(layout, x, w, linear, rows, correction, math.inf)
        P = layout.P.copy()
        P.data[:] = objective_weight * layout.P_user
        q = layout.q_user.copy()
        q[: self.user.form.width] *= objective_weight
        _add_blocks(layout, P.data, q, curvature.raw, 0.0, x / self.model.x_scale, w / self.model.w_scale)
        q[layout.buffers] = weights[1]
        ignored = np.zeros(layout.b.size, dtype=bool)
        ignored[layout.box_rows] = True
        step = active_set_step(P, q, layout.A, layout.b, layout.cones, solution.z, solution.y, ignored, start=start)
        if step is None:
            return None
        found = self._solution(layout, solution.key, step.z, step.y, x, w, None, "optimal", 0.0, riccati=False)
        if step.y is None:
            found = replace(found, multiplier=solution.multiplier, dynamics_multipliers=solution.dynamics_multipliers,
                            rows_multipliers=solution.rows_multipliers, y=solution.y)
        quadratic = curvature.quadratic(found.x / self.model.x_scale - x / self.model.x_scale,
                                        found.w / self.model.w_scale - w / self.model.w_scale, curvature.raw)
        return replace(found, curvature=quadratic), step.system

    def _solution(self, layout: Layout, key: tuple, z: np.ndarray, y: np.ndarray | None, x: np.ndarray,
                  w: np.ndarray, curvature: Curvature | None, status: str, solver_time: float, *,
                  riccati: bool) -> SubproblemSolution:
        """The :class:`SubproblemSolution` of a program's solution ``z`` (duals ``y``, Clarabel's convention) about
        the reference ``(x, w)``; the user's program set to it.  ``curvature``: the model the program was built
        with (its multipliers and quadratic term follow its convex form), None for the exact model's."""
        model, N, n = self.model, self.problem.N, self.problem.n_x
        x_hat, u_hat, q_hat = z[self.columns.x], z[self.columns.u], z[self.columns.q]
        w_hat = np.concatenate([u_hat, np.tile(q_hat, (N, 1))], axis=1)
        x_new, w_new = x_hat * model.x_scale, w_hat * model.w_scale
        virtual_control = np.zeros((N, n)) if layout.nu is None else z[layout.nu[0]] - z[layout.nu[1]]
        dx, dw = x_hat - x / model.x_scale, w_hat - w / model.w_scale
        step = float(max(np.max(np.abs(dx)), np.max(np.abs(dw))))
        self.user.set_scaled(x_hat, u_hat, q_hat)
        # The solvers' duals y of the rows A z - b: the dynamics rows are -(Φ̂ - x̂_{k+1}) linearised, so the
        # multipliers of Φ̂_k - x̂_{k+1} = 0 are -y; the elastic rows' are y >= 0 as they are.
        dynamics = None if y is None else -y[: N * n].reshape(N, n)
        if dynamics is not None and curvature is not None:
            dynamics = self.curvature_terms.multipliers(dynamics, dx, dw)
        R = layout.buffers.size
        rows_multipliers = None if y is None or not R else y[layout.elastic_rows].copy()
        multiplier = math.nan if dynamics is None else float(np.max(np.abs(dynamics)))
        quadratic = 0.0
        if curvature is not None:  # the curvature the program actually minimised on its linearised dynamics
            quadratic = self.curvature_terms.quadratic(curvature, dx, dw)
        duals = None
        if dynamics is not None:
            duals = y.copy()
            duals[: N * n] = -dynamics.ravel()
        return SubproblemSolution(x=x_new, w=w_new, virtual=virtual_control, buffers=z[layout.buffers],
                                  cost=self.user.cost(), step=step, status=status, solver_time=solver_time,
                                  multiplier=multiplier, curvature=quadratic, dynamics_multipliers=dynamics,
                                  rows_multipliers=rows_multipliers, z=z.copy(), y=duals,
                                  key=key, gradient=self._objective_gradient(layout, z, riccati))

    def _primary(self) -> Any:
        """A new back-end of the solver chosen; PIQP stopping at :attr:`PIQPBackend.BEFORE_FALLBACK` iterations
        where a fallback takes the programs it leaves."""
        backend = make_backend(self.choice.name)
        if self.choice.fallback and isinstance(backend, PIQPBackend):
            backend.max_iterations = PIQPBackend.BEFORE_FALLBACK
        return backend

    def _fallback(self, key: tuple, program: ConicProgram, accuracy: float, time_limit: float,
                  failed: BackendSolution) -> BackendSolution:
        """The same program by the choice's fallback back-end (its own state per program pattern), its time added to
        the failed solve's; the failed outcome where the fallback does not solve it either."""
        if key not in self._fallbacks:
            self._fallbacks[key] = make_backend(self.choice.fallback)
        left = time_limit - failed.solver_time
        try:
            outcome = self._fallbacks[key].solve(program, accuracy=accuracy, time_limit=left)
        except Exception:  # noqa: BLE001 - the fallback failing leaves the first failure standing
            del self._fallbacks[key]
            return failed
        if outcome.status not in SOLVED:
            return failed
        return replace(outcome, solver_time=outcome.solver_time + failed.solver_time)

    @staticmethod
    def _objective_gradient(layout: Layout, z: np.ndarray, riccati: bool) -> np.ndarray:
        """The gradient at ``z`` of the user's objective as the program wrote it: on its own columns (the
        user's conic form), or with the Riccati recursion on the node columns (:attr:`Layout.node_quadratic`:
        the auxiliary columns then carry no cost, and their rows' multipliers are zero)."""
        if riccati and layout.node_quadratic is not None:
            quadratic, linear = layout.node_quadratic
            return quadratic @ z + linear + layout.q_user
        P = layout.P.copy()
        P.data[:] = layout.P_user
        return P @ z + P.T @ z - P.diagonal() * z + layout.q_user  # P holds the upper triangle

    def kkt_residual(self, solution: SubproblemSolution, linear: Discretization,
                     rows: ElasticRows | None) -> tuple[float, float]:
        """The stationarity and complementarity residuals of the transcribed NLP at a subproblem's solution.

        The NLP is the subproblem without its trust region, curvature, virtual control and buffers, with the
        dynamics and the nonconvex constraints nonlinear.  Its Lagrangian's gradient at the solution ``z``, with
        the subproblem's multipliers ``y``, is ``∇J(z) + A(z)ᵀ y`` on the user's columns (states, controls,
        parameters, final time and the user program's own), ``A(z)`` the program's rows with the dynamics'
        and elastic rows' derivatives taken at ``z`` itself (``linear`` and ``rows``, the linearisation about
        the solution): at a fixed point of the iteration it vanishes, as the subproblem's own stationarity does.
        Every other condition of the NLP the convex program meets exactly at ``z`` (its convex constraints, their
        complementarity, ``y`` in the dual cones) except the nonconvex constraints' complementarity
        ``μ_r g_r(z) = 0``, returned second.  Primal feasibility (the defects, the violations) is measured by the
        caller.  Both are in the scaled units of the program, divided by ``max(1, ‖∇J(z)‖∞, ‖A(z)ᵀ y‖∞)``: a
        residual small against the two terms that cancel in it.

        Parameters
        ----------
        solution : SubproblemSolution
            A solved subproblem with duals (``solution.y`` not None).
        linear : Discretization
            The linear model about the solution's ``(x, w)``.
        rows : ElasticRows or None
            The nonconvex constraints linearised about the solution.

        Returns
        -------
        stationarity : float
            ``‖∇J(z) + A(z)ᵀ y‖∞`` over the user's columns, relative (NaN without duals).
        complementarity : float
            ``max_r μ_r max(-g_r(z), 0)``, relative (0 without nonconvex constraints; NaN without duals).
        """
        if solution.y is None or solution.gradient is None or solution.key not in self._layouts:
            return math.nan, math.nan
        layout = self._layouts[solution.key]
        if solution.key not in self._kkt_rows:  # (its fixed entries once; the linear models' rewritten each time)
            self._kkt_rows[solution.key] = layout.A.copy()
        A = self._kkt_rows[solution.key]
        _write_linear_rows(layout, A.data, *self._scaled_jacobians(linear), rows)
        y, gradient = solution.y, solution.gradient
        width = self.user.form.width
        constraints = (A.T @ y)[:width]
        scale = max(1.0, float(np.max(np.abs(gradient[:width]), initial=0.0)),
                    float(np.max(np.abs(constraints), initial=0.0)))
        stationarity = float(np.max(np.abs(gradient[:width] + constraints), initial=0.0)) / scale
        complementarity = 0.0
        if rows is not None and rows.value.size:
            mu = y[layout.elastic_rows]
            complementarity = float(np.max(mu * np.clip(-rows.value, 0.0, None), initial=0.0)) / scale
        return stationarity, complementarity

    def _scaled_jacobians(self, linear: Discretization) -> tuple[np.ndarray, np.ndarray]:
        """The linear model's Jacobians in the program's scaled units: ``Â`` (N, n_x, n_x), ``B̂`` (N, n_x, n_w).

        The last model's are kept: the KKT residual at a step's end and the next program are both about it."""
        if self._scaled is not None and self._scaled[0] is linear:
            return self._scaled[1], self._scaled[2]
        sx, sw = self.model.x_scale, self.model.w_scale
        A_hat = linear.A * sx[None, None, :] / sx[None, :, None]
        B_hat = linear.B * sw[None, None, :] / sx[None, :, None]
        self._scaled = (linear, A_hat, B_hat)
        return A_hat, B_hat

    @staticmethod
    def _key(virtual: bool, rows: ElasticRows | None, curvature: Curvature | None,
             radius: float) -> tuple[bool, int, bool, bool]:
        """Which fixed-pattern program: with virtual control or not, how many elastic rows, curved or not, with a
        hard trust region or not."""
        return (virtual, 0 if rows is None else rows.value.size, curvature is not None, math.isfinite(radius))


def _add_blocks(layout: Layout, P_data: np.ndarray, q: np.ndarray, blocks: np.ndarray, linear_terms: Any,
                xs: np.ndarray, ws: np.ndarray) -> None:
    """Add the curvature ``blocks`` (N + 1, n_b, n_b) about the reference ``(xs, ws)`` (scaled) with their
    ``linear_terms`` (N + 1, n_b, or 0) to the values ``P_data`` of a matrix of ``layout``'s ``P`` pattern and to ``q``:
    ``½ (z - r)ᵀ H (z - r) + gᵀ (z - r) = ½ zᵀ H z - (H r - g)ᵀ z + const``, block by block."""
    np.add.at(P_data, layout.H_pos, blocks[layout.H_mask])
    np.add.at(q, layout.block_cols, linear_terms - np.einsum("bij,bj->bi", blocks, block_steps(xs, ws)))


def _write_linear_rows(layout: Layout, data: np.ndarray, A_hat: np.ndarray, B_hat: np.ndarray,
                       rows: ElasticRows | None) -> None:
    """Write the linearised dynamics ``-Â``, ``-B̂`` (shapes (N, n_x, n_x), (N, n_x, n_w)) and the elastic rows'
    coefficients into ``data``, the values of a matrix of ``layout``'s ``A`` pattern."""
    data[layout.A_pos] = -A_hat
    data[layout.B_pos] = -B_hat
    if rows is not None:
        data[layout.E_pos] = rows.coefficients
        if layout.start_pos is not None:
            data[layout.start_pos] = rows.start[:, layout.start_cols]
