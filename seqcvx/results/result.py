"""Outcome of a solve: :class:`Status`, one :class:`Iterate` per iteration, and :class:`Result`."""

from __future__ import annotations

import dataclasses
import enum
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..transcription.interval_error import IntervalErrors, interval_errors
from .archive import write_archive
from .phase_views import PhaseView, phase_views
from .saved_problem import SavedProblem

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..problem.problem import Problem
    from ..transcription.simulate import Simulation

__all__ = ["Status", "Iterate", "Result"]


class Status(enum.Enum):
    """Why a solve ended.  Each member's value is its message.

    Only :attr:`CONVERGED` is a success: the iteration stopped at a KKT point
    (residual below ``kkt_tol``) on a small step with negligible virtual control
    *and* an independent re-simulation of the controls agrees with the nodes.
    """

    CONVERGED = ("converged: KKT residual below kkt_tol on a small accepted step, no virtual control, re-simulation "
                 "agrees with the nodes")
    SIMULATION_MISMATCH = (
        "the iteration converged but the re-simulation disagrees with the nodes; "
        "increase 'substeps' or check the dynamics"
    )
    INFEASIBLE = (
        "the problem appears infeasible: the subproblems kept needing virtual control or buffers "
        "(a dynamics defect or a violated path constraint) and it stopped decreasing"
    )
    INFEASIBLE_CONSTRAINTS = (
        "the convex constraints contradict each other or x0, before any dynamics: no trajectory meets the "
        "constraints, bounds and initial state together"
    )
    MAX_ITERATIONS = "iteration limit reached before the step became small"
    SUBPROBLEM_FAILED = "the convex solver kept failing on the subproblem, even with a tighter trust region"
    TIME_LIMIT = "wall-clock time limit reached before convergence"
    STOPPED_BY_CALLBACK = "stopped by the callback (it raised StopIteration)"
    WRONG_JACOBIANS = (
        "the Jacobians given disagree with independent derivatives at the guess: nothing was solved; correct them, "
        "leave them out (complex step is used), or pass check_jacobians=False to solve with them"
    )
    VIOLATED_BETWEEN_NODES = (
        "the iteration converged and the re-simulation agrees with the nodes, but it violates a constraint "
        "between the nodes beyond 'verify_tol'"
    )

    @property
    def message(self) -> str:
        """The human-readable message of this status."""
        return self.value


@dataclass(frozen=True)
class Iterate:
    """Record of one successive-convexification iteration.

    Attributes
    ----------
    iteration : int
        Iteration number, starting at 1.
    merit : float
        Nonlinear merit of the candidate: objective + weight * sum |defects| (scaled).
    model_cost : float
        Value of the user's objective at the candidate (the convex model's cost).
    virtual_control : float
        Largest absolute scaled virtual control in the subproblem's solution.
    defect : float
        Largest absolute scaled nonlinear defect of the candidate.
    step : float
        Largest absolute scaled change of states or controls.
    trust_weight : float
        Proximal trust-region weight used in this subproblem.
    rho : float
        Ratio of actual to predicted merit reduction (``nan`` when not defined).
    accepted : bool
        Whether the candidate became the new reference.
    solver_time : float
        Wall time spent inside the convex solver for this subproblem [s].
    subproblem_status : str
        The convex solver's status, as cvxpy reports it (``"optimal"``, ...).
    multiplier : float
        Largest absolute multiplier of the linearised dynamics in the subproblem (scaled
        units): the size ``virtual_weight`` must exceed.  NaN when the back-end reports
        no dual variables or the subproblem was not solved.
    constraint_violation : float
        Largest scaled nonlinear violation of the nonconvex constraints (path constraints, and
        state bounds between nodes) at the candidate; 0 without them, NaN when not solved.
    buffer : float
        Largest buffer of the nonconvex constraints in the subproblem's solution (scaled); 0
        without them, NaN when not solved.
    kkt : float
        The scaled KKT residual of the transcribed problem at the candidate, with the subproblem's
        multipliers: the largest of its stationarity, its nonconvex constraints' complementarity (both
        relative to the objective's gradient) and its primal infeasibility (``defect`` and
        ``constraint_violation``); see :meth:`seqcvx.iteration.subproblem.Subproblem.kkt_residual`.  NaN
        when not solved or without dual variables.
    """

    iteration: int
    merit: float
    model_cost: float
    virtual_control: float
    defect: float
    step: float
    trust_weight: float
    rho: float
    accepted: bool
    solver_time: float
    subproblem_status: str
    multiplier: float = math.nan
    constraint_violation: float = 0.0
    buffer: float = 0.0
    kkt: float = math.nan


@dataclass
class Result:
    """Solution of a :class:`~seqcvx.Problem` by :func:`~seqcvx.solve`.

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        Node times [s] (physical time, also when the final time is free).
    x : ndarray, shape (N + 1, n_x)
        States at the nodes.
    u : ndarray, shape (N, n_u)
        Zero-order-hold controls, ``u[k]`` held on ``[t[k], t[k + 1])``.
    cost : float
        The user's objective at ``(x, u)``.
    success : bool
        True only for :attr:`Status.CONVERGED`.
    status : Status
        Why the solve ended.
    message : str
        ``status.message``, with details where there are any.
    iterations : int
        Number of subproblems solved.
    history : list of Iterate
        One record per iteration.
    simulation : Simulation
        Independent nonlinear re-simulation of ``u`` from ``x0``.
    solver : str
        Name of the convex solver used.
    solve_time : float
        Wall time of the whole :func:`~seqcvx.solve` call [s].
    solver_time : float
        Wall time spent inside the convex solver, summed over iterations [s].
    final_time : float
        The final time [s]: the optimal one when it is free, else the horizon.
    parameters : ndarray, shape (n_p,)
        The static parameters (optimal ones; empty without parameters).
    problem : Problem or SavedProblem
        The problem that was solved (names, units and bounds for :meth:`plot`); in a result read by
        :func:`~seqcvx.load_result`, its data without its code (a :class:`~seqcvx.results.saved_problem.SavedProblem`).
    defect : ndarray, shape (N, n_x)
        Nonlinear dynamics defect of ``(x, u)``: the transcription's flow over interval ``k``
        minus ``x[k + 1]``, i.e. the virtual control the iterate still needs.
    kkt_residual : float
        The scaled KKT residual of the transcribed problem at ``(x, u)`` (:attr:`Iterate.kkt` of the step that
        reached it; NaN for the initial guess or without dual variables).  ``CONVERGED`` needs it below
        ``kkt_tol``.
    engine : str
        What evaluated the flows and their derivatives: ``"casadi"`` or ``"numpy"`` (see ``solve``'s ``engine``;
        where CasADi could not trace the problem, ``message`` says why).
    costates : ndarray, shape (N, n_x), or None
        The discrete costates: the multipliers of the dynamics ``x_{k+1} = Φ_k(x_k, u_k)`` in the last accepted
        subproblem (outside a feasibility restoration), in the objective's units per state unit, row k the
        sensitivity of the cost to the state reached at node k + 1 (up to sign, to first order); None where the
        back-end gave no dual variables or no step was accepted.  The cost error estimate of
        :meth:`interval_errors` weighs the intervals' state errors with them.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    cost: float
    status: Status
    message: str
    iterations: int
    history: list[Iterate]
    simulation: Simulation
    solver: str
    solve_time: float
    solver_time: float
    final_time: float
    parameters: np.ndarray
    problem: Problem = field(repr=False)
    defect: np.ndarray = field(repr=False)
    kkt_residual: float = math.nan
    engine: str = "numpy"
    costates: np.ndarray | None = field(default=None, repr=False)
    success: bool = field(init=False)

    def __post_init__(self) -> None:
        self.success = self.status is Status.CONVERGED

    def __repr__(self) -> str:
        return (
            f"Result(success={self.success}, status={self.status.name}, cost={float(self.cost):.8g}, "
            f"iterations={self.iterations}, solve_time={self.solve_time:.3f} s, "
            f"max_node_error={self.simulation.max_node_error:.3g})"
        )

    @property
    def phases(self) -> list[PhaseView]:
        """Each phase of a solve of :class:`~seqcvx.Phases` in its own states and physical time, one after the
        other (:mod:`seqcvx.results.phase_views`); empty for a single problem."""
        return phase_views(self)

    def interval_errors(self) -> IntervalErrors:
        """The error estimate of each interval against the continuous problem
        (:mod:`seqcvx.transcription.interval_error`): the control's representation and the flow's integration.

        Returns
        -------
        IntervalErrors
            ``control``, ``flow`` and ``total``, each of shape (N,), in scaled state units, and ``cost`` (the
            objective's units) weighed by :attr:`costates` where there are any.

        Raises
        ------
        TypeError
            For a result read back with :func:`seqcvx.load_result`, whose problem has no code to simulate.
        """
        if isinstance(self.problem, SavedProblem):
            raise TypeError(self.problem.not_a_problem())
        return interval_errors(self.problem, self.x, self.u,
                               final_time=self.final_time if self.problem.free_final_time else None,
                               parameters=self.parameters, costates=self.costates)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the result to a portable ``.npz`` file; :func:`seqcvx.load_result` reads it back.

        Every field is kept (arrays exactly, the history, the status, the message, the
        re-simulation) except the problem's code: of the problem, only its data (names, units,
        bounds, scales, the grid) is kept, so a problem holding lambdas saves too.  Any NumPy reads
        the file: ``np.load(path)`` gives one array per field (``x``, ``simulation/x_fine``,
        ``history/merit``, ...); see :mod:`seqcvx.results.archive`.

        Parameters
        ----------
        path : str or path-like
            The file to write, ending in ``.npz``; it is replaced if it exists.

        Returns
        -------
        pathlib.Path
            ``path``.
        """
        return write_archive(path, dataclasses.replace(self, problem=SavedProblem.of(self.problem)))

    def plot(self, *, panels: Sequence[Sequence[str]] | None = None, title: str | None = None,
             wrap_angles: bool | str | Sequence[str] | None = None) -> Figure:
        """Figure of the solution: states and controls against time, with their bounds,
        the nodes, and the re-simulated curves between them (see :func:`seqcvx.results.plots.plot_result`); a
        multi-phase solution's phases on one time axis (:func:`seqcvx.results.plots.plot_phases`) unless
        ``panels`` names the stacked problem's own.

        Parameters
        ----------
        panels : sequence of sequence of str, optional
            The names drawn in each panel, top to bottom; by default one panel per control, then
            one per state (see :func:`seqcvx.results.plots.plot_panels`).
        title : str, optional
            Figure title; defaults to the problem name, the cost and the status.
        wrap_angles : bool, str, sequence of str or None
            Which angle states (unit ``"rad"`` or ``"deg"``) are drawn wrapped into (−π, π] (or
            (−180, 180]), the line broken where it wraps.  None (the default): those whose drawn
            range exceeds one turn; True: all; False: none; names: those.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plots import plot_phases, plot_result

        views = self.phases
        if views and panels is None:  # several phases: on one time axis, each in its own names
            return plot_phases(views, title=title or f"{self.problem.name}: cost {float(self.cost):.6g} "
                                                     f"({self.status.name.lower()})")
        return plot_result(self, self.problem, panels=panels, title=title, wrap_angles=wrap_angles)

    def plot_path(self, x: str | int, y: str | int, **options: object) -> Figure:
        """Figure of one state against another (e.g. a vehicle's x-y path): the re-simulated
        curve, the nodes, the start and the end, and any keep-out zones.

        Parameters
        ----------
        x : str or int
            The state on the horizontal axis: its name or its index.
        y : str or int
            The state on the vertical axis.
        **options
            Passed to :func:`seqcvx.results.plots.plot_path` (``keep_out``, a list of circles
            ``(cx, cy, r)``; ``goal``; ``title``).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plots import plot_path

        return plot_path(self.problem, self.simulation, x, y, x_nodes=self.x, **options)
