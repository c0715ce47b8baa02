"""The successive-convexification loop: :func:`solve`, the one place that decides a :class:`Status`."""

from __future__ import annotations

import contextlib
import copy
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..backends import SOLVED
from ..errors import NonFiniteError, ProblemDefinitionError
from ..evaluation.engine import EngineChoice, check_engine
from ..problem.phases import Phases
from ..problem.problem import Problem
from ..results.iteration_log import log_header, log_iterate, log_note, log_summary, verbose_output
from ..results.result import Iterate, Result, Status
from ..transcription.discretize import DERIVATIVES, Derivatives, Discretization, discretize, discretize_many
from ..transcription.flow_model import FlowModel
from ..transcription.path import ConstraintPoints, constraint_names, linearise_constraints, worst_points
from ..transcription.phase_guess import phase_guess
from ..transcription.simulate import Simulation, check_problem, simulate, without_clock
from .convex_feasibility import contradiction
from .curvature import (
    Curvature,
    block_gradients,
    exact_hessians_apply,
    exact_lagrangian_curvature,
    lagrangian_curvature,
)
from .derivative_check import check_at_points, wrong_jacobians
from .guess import clocked_guess, initial_reference
from .outcome import conclusion
from .penalty import Penalty, SquaredInfeasibility
from .scaling import RESCALINGS, guess_scales, outgrown_scales
from .step import BACKTRACK, Reference, judge, linearisation_error, poor, predicted_reduction, shortened
from .subproblem import Subproblem, SubproblemSolution
from .time_budget import TimeBudget
from .trust import TrustRadius, TrustWeight

__all__ = ["solve", "Settings", "DENSE_SAMPLES", "REFINEMENTS", "DERIVATIVE_POINTS"]

#: Points per interval of the final re-simulation when constraints hold between nodes.
DENSE_SAMPLES = 50
#: After this many exact-dynamics steps rejected in a row, the virtual control may take part of the defect.
EXACT_REJECTIONS = 3
#: Multipliers this many times the last accepted step's are not used for the curvature (see :meth:`_Solve.iterate`).
MULTIPLIER_JUMP = 10.0
#: The mirrored fraction of negative curvature a rejected step restores at least (see :meth:`_Solve.adapt_mirror`).
MIRROR_RESTART = 0.01
#: A restoration whose last STATIONARY_WINDOW accepted steps predicted a reduction below STATIONARY_FALL of the squared
#: infeasibility, and whose model without the proximal term predicts none either (see :meth:`_Solve.probe`), has
#: found a stationary point of it: the problem is declared INFEASIBLE there.
STATIONARY_WINDOW = 3
STATIONARY_FALL = 1e-2
#: Fractions of the probe's step tried where its model is not stationary (see :meth:`_Solve.probe`).
PROBE_FRACTIONS = (1.0, 0.1, 0.01, 1e-3)
#: The trust weight of a probe's Gauss-Newton step: none, so that its model's predicted reduction measures the
#: stationarity of the infeasibility itself, not of it plus a proximal term whose floor (1e-9) a squared
#: infeasibility of 2e-7 does not dwarf (the bioreactor's with its controls' scales tenfold; the set's rows are the
#: same either way).
PROBE_WEIGHT = 0.0
#: A step accepted at the trust weight's floor with ρ at least EXTRAPOLATE_RHO is lengthened by these factors in turn
#: while the merit falls (see :meth:`_Solve.extrapolate`); CONVEX_SLACK is the convex constraints' violation allowed
#: (relative to 1 + |cost|) at a lengthened step.  (1.5 left Goddard's singular tail at ρ = 1.4-1.5 for 40 steps
#: unlengthened: 66 iterations, 50 with 1.2; the rest of the set unchanged but the ducted fan, 80 -> 79.)
EXTRAPOLATE_RHO = 1.2
EXTRAPOLATE = (2.0, 4.0, 8.0)
#: A second-order correction is not tried where the linear models missed by more than this many times the step's
#: length (scaled; see :meth:`_Solve.correct`).
CORRECTION_LIMIT = 1e3
#: A step accepted at the trust weight's floor with ρ at least NEWTON_RHO is followed by a Newton step on its active set
#: (see :meth:`_Solve.newton`): its model held, or understated the gain, and only the proximal term and the
#: convexified curvature held it short.  (From ρ >= 1.2 alone: development 682, the electrical vehicle's tail linear
#: at ρ = 1.00 with steps shrinking fourfold, 26 iterations, the hanging chain's 24; from 0.75: 669, 22 and 14,
#: the tuned and validation parts as they were.)
NEWTON_RHO = 0.75
#: Second-order corrections of a Newton step on the active set, each from the point the last one reached (see
#: :meth:`_Solve.newton`).  The ducted fan's tail crept 35 iterations at ρ = 2 with steps of 4e-3 where the Newton
#: step, 0.24 long, raised the merit by 0.96 (its second-order defects 3.6e-4 under weights of 1e3); corrected once
#: it still raised it (defects 1.1e-5), twice it lowered it by 6.7e-3, 28 times the program's step: 55 -> 18
#: iterations.  (Tuned / development / validation 305 / 637 / 231 with one, 300 / 601 / 230 with two, 300 / 602 /
#: 233 with three.)
NEWTON_CORRECTIONS = 2
#: A step accepted at a point whose scaled KKT residual is below this has converged whatever its length (the
#: guards of a small step or a small change in the cost are for the loose ``kkt_tol``): a Newton step's exact
#: multipliers leave the car's residual at 7e-13, and the next programs' steps, of no real gain, were rejected on
#: rounding.  (Tuned / development / validation 313 / 638 / 232 -> 305 / 637 / 231, the car 7 -> 6 at N = 100 to
#: 5000.)
KKT_SOLVED = 1e-9
#: The most chances to try a Newton step on the active set let pass after one that raised the merit (see
#: :meth:`_Solve.newton`).
NEWTON_WAIT = 8
CONVEX_SLACK = 1e-9
#: Most feasibility restorations in one solve (a stall after the last one ends it INFEASIBLE).
MAX_RESTORATIONS = 3
#: Largest number of rounds that add the dense re-simulation's worst points between nodes.
REFINEMENTS = 6
#: A step of no predicted gain is a null step (the reference a fixed point) only within this many step_tol: a longer one
#: is the curvature's or the rounding's, not a fixed point (the README's point mass stopped 1e-4 short on a 2.6e-3 one).
NULL_STEP = 100.0
#: The objective's weight in a feasibility restoration's subproblems and merit (small, not 0: it keeps cvxpy's epigraph
#: variables of the objective bounded; 1e-6 held the quadrotor's squared infeasibility at the balance of 1e-5).
RESTORATION_WEIGHT = 1e-10
#: A restoration's proximal weight may fall this far below the lower end of trust_bounds.
RESTORATION_FLOOR = 1e-6
#: A restoration ends once the scaled infeasibility is below this (or feasibility_tol, if larger): the exact-dynamics
#: steps of the optimality phase remove what is left (ending at 1e-2 of the infeasibility it began at, the
#: quadrotor's first exact-dynamics step out of it had to remove 0.12 at once and was 29 scaled units long).
RESTORED = 1e-6
#: A default flow whose re-simulation disagrees with the converged nodes gets the substeps that would bring the error
#: to FLOW_MARGIN times verify_tol, at most FLOW_GROWTH times more per round, in at most FLOW_ROUNDS rounds.
FLOW_MARGIN = 0.1
FLOW_GROWTH = 8.0
FLOW_ROUNDS = 2
#: A candidate where the user's functions are not finite is rejected and the next step boxed to half its length; after
#: this many in a row the last one's error is raised (NaN where the solution must lie is the user's to fix).
NOT_FINITE_TRIALS = 4
#: Random points within the bounds at which every solve checks the derivatives, beside the guess's nodes.
DERIVATIVE_POINTS = 2


@dataclass(frozen=True)
class Settings:
    """Options of :func:`solve`, validated on construction; the defaults live in :func:`solve`.

    Attributes
    ----------
    max_iterations : int
        Largest number of subproblems solved.
    step_tol : float
        Largest scaled step of a converged iteration.
    cost_tol : float
        Relative change of the objective below which an accepted step converges.
    feasibility_tol : float
        Largest scaled nonlinear defect and constraint violation at convergence.
    kkt_tol : float
        Largest scaled KKT residual at convergence (:attr:`~seqcvx.Iterate.kkt`).
    verify_tol : float
        Largest scaled difference between the re-simulation and the nodes for success (and, with
        ``between_nodes``, largest scaled constraint violation of the dense re-simulation).
    virtual_weight : float or None
        Fixed weight of the L1 penalties on the virtual control, the buffers, the defects and
        violations; None: adapted from the multipliers (:mod:`seqcvx.iteration.penalty`).
    trust_weight : float
        Initial proximal weight of the trust region.
    trust_bounds : (float, float)
        Limits of the adapted proximal weight.
    derivatives : {"variational", "magnus"}
        How the linear models are obtained.
    time_limit : float
        Wall-clock limit of the solve [s] (``inf`` for none; see :func:`solve`).
    second_order : bool
        Whether the subproblem carries the convexified curvature of the Lagrangian.
    check_jacobians : bool
        Whether Jacobians given that disagree with independent derivatives at the guess stop the solve
        before it iterates (:attr:`~seqcvx.Status.WRONG_JACOBIANS`).
    auto_scale : bool
        Whether default scales are derived from the guess and the iterate (:mod:`seqcvx.iteration.scaling`).
    engine : {"auto", "casadi", "numpy"}
        What evaluates the flows and their derivatives (:func:`seqcvx.evaluation.engine.engine_for`).
    """

    max_iterations: int
    step_tol: float
    cost_tol: float
    feasibility_tol: float
    kkt_tol: float
    verify_tol: float
    virtual_weight: float | None
    trust_weight: float
    trust_bounds: tuple[float, float]
    derivatives: Derivatives
    time_limit: float
    second_order: bool = True
    check_jacobians: bool = True
    auto_scale: bool = False
    engine: EngineChoice = "auto"

    def __post_init__(self) -> None:
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, int) \
                or self.max_iterations < 1:
            raise ProblemDefinitionError(
                f"'max_iterations' must be an integer >= 1, got {self.max_iterations!r}.")
        for name in ("step_tol", "cost_tol", "feasibility_tol", "kkt_tol", "verify_tol", "virtual_weight",
                     "trust_weight"):
            value = getattr(self, name)
            if name == "virtual_weight" and value is None:
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ProblemDefinitionError(f"'{name}' must be a finite positive number, got {value!r}.")
        low, high = self.trust_bounds
        if not (0 < low <= self.trust_weight <= high < math.inf):
            raise ProblemDefinitionError(
                f"'trust_bounds' must satisfy 0 < low <= trust_weight <= high < inf, "
                f"got {self.trust_bounds} with trust_weight={self.trust_weight}.")
        if not (isinstance(self.time_limit, (int, float)) and self.time_limit > 0):
            raise ProblemDefinitionError(
                f"'time_limit' must be a positive number of seconds (or None), got {self.time_limit!r}.")
        if self.derivatives not in DERIVATIVES:
            raise ProblemDefinitionError(
                f"'derivatives' must be one of {DERIVATIVES}, got {self.derivatives!r}.")
        if not isinstance(self.check_jacobians, bool):
            raise ProblemDefinitionError(f"'check_jacobians' must be True or False, got {self.check_jacobians!r}.")
        if not isinstance(self.auto_scale, bool):
            raise ProblemDefinitionError(f"'auto_scale' must be True or False, got {self.auto_scale!r}.")
        check_engine(self.engine)


@contextlib.contextmanager
def _annotate(note: str) -> Iterator[None]:
    """Add ``note`` to any exception raised in the block (the user's traceback is kept)."""
    try:
        yield
    except Exception as exc:
        exc.add_note(note)
        raise


def solve(
    problem: Problem | Phases,
    *,
    solver: str = "auto",
    initial_guess: Any = None,
    max_iterations: int = 100,
    step_tol: float = 1e-6,
    cost_tol: float = 1e-8,
    feasibility_tol: float = 1e-8,
    kkt_tol: float = 1e-2,
    verify_tol: float = 1e-6,
    virtual_weight: float | None = None,
    trust_weight: float = 10.0,
    trust_bounds: tuple[float, float] = (1e-3, 1e6),
    derivatives: Derivatives = "variational",
    time_limit: float | None = None,
    second_order: bool = True,
    check_jacobians: bool = True,
    auto_scale: bool = False,
    engine: EngineChoice = "auto",
    callback: Callable[[Iterate, np.ndarray, np.ndarray], None] | None = None,
    verbose: bool = False,
) -> Result:
    """Solve a :class:`~seqcvx.Problem` by successive convexification.

    Each iteration linearises the dynamics and the nonconvex path constraints about the
    reference, solves the convex subproblem with a proximal trust region, an L1-penalised
    virtual control and L1-penalised buffers on the path constraints, and judges the
    candidate by the ratio of actual to predicted reduction of the nonlinear merit
    ``J + virtual_weight * (sum |defect| + sum max(g, 0))`` (scaled); a step accepted at the trust
    weight's lower bound that gained over ``EXTRAPOLATE_RHO`` times its prediction is lengthened while
    the merit falls, and a candidate where the user's functions are not finite is rejected.  Success is declared
    only on an accepted step at which the transcribed problem's scaled KKT residual (its
    Lagrangian's stationarity with the subproblem's multipliers, the nonconvex constraints'
    complementarity, the nonlinear defects and violations) is below ``kkt_tol``, the step or
    the objective's change is small (a guard), and an independent re-simulation of the
    controls agrees with the nodes (and, with ``between_nodes``, satisfies the constraints
    between them).  When the iteration stalls on infeasibility, a feasibility restoration
    minimises the squared scaled infeasibility alone (the first from the guess) and hands back to
    the objective once it is feasible; ``INFEASIBLE`` says that a restoration stopped where the
    infeasibility is stationary and positive (its model predicting no reduction, not even at the trust
    weight's floor).  A converged iterate whose re-simulation disagrees with its nodes gets a finer
    flow where ``Problem.substeps`` was left at its default, and the iteration goes on.

    Parameters
    ----------
    problem : Problem or Phases
        The problem to solve; several phases are stacked into one (:class:`~seqcvx.Phases`), their guess
        simulated phase after phase when ``initial_guess`` is None, the result's :attr:`~seqcvx.Result.phases`
        their views.
    solver : str
        Convex solver for the subproblems: ``"auto"`` (default: PIQP when the subproblems are
        QPs, Clarabel for a subproblem PIQP leaves at its iteration limit or with a numerical
        error; Clarabel when the user's constraints need other cones; the choice is in the log's
        header and ``Result.solver``), ``"piqp"``, ``"clarabel"`` or ``"osqp"`` through their
        native interfaces, or any other installed cvxpy solver that handles the subproblem
        (see :func:`seqcvx.backends.available_solvers`).
    initial_guess : array_like, pair, dict, Result or None
        Controls of shape (N, n_u) (states by forward simulation); a pair ``(x, u)`` of shapes
        (N + 1, n_x) and (N, n_u); a dict with any of ``"x"``, ``"u"``, ``"final_time"``,
        ``"parameters"``; or a previous :class:`Result` (a warm start).  None (the default):
        ``problem.initial_guess``, else the controls, parameters and a free final time at the
        middle of their bounds (see :mod:`seqcvx.iteration.guess`).
    max_iterations : int
        Largest number of subproblems solved.
    step_tol : float
        Converged when an accepted step's largest scaled change is below this,
        or (see ``cost_tol``) when the objective stops changing.
    cost_tol : float
        Converged when an accepted step changes the objective by less than
        ``cost_tol * max(1, |J|)`` (with the defects below ``feasibility_tol``).
    feasibility_tol : float
        Largest scaled nonlinear defect and path-constraint violation allowed at convergence.
    kkt_tol : float
        Largest scaled KKT residual allowed at convergence: the transcribed problem's Lagrangian
        gradient at the candidate with the subproblem's multipliers, and the nonconvex constraints'
        complementarity, both relative to the larger of 1, the objective's gradient and the
        constraints' term in scaled units, and the defects and violations (see
        :meth:`seqcvx.iteration.subproblem.Subproblem.kkt_residual`; ``Result.kkt_residual`` and the
        log's ``kkt`` column report it).  A back-end without dual
        variables gives no residual: then the step and change tests alone decide.
    verify_tol : float
        Largest scaled difference between re-simulation and nodes for success; with
        ``between_nodes``, also the largest scaled violation of a state bound or path
        constraint by the dense re-simulation.
    virtual_weight : float or None
        Weight of the exact L1 penalties on the virtual control and the buffers (and the
        defects and violations in the merit), scaled units.  None (the default): one weight per
        state and per nonconvex constraint, adapted from the subproblems' multipliers (see
        :mod:`seqcvx.iteration.penalty`).  A number: that weight for all of them throughout; it
        must exceed the multipliers (``Result.history[-1].multiplier``) for the penalty to be
        exact, and a ``MAX_ITERATIONS`` or ``TIME_LIMIT`` message names a better one when it is
        more than 20 times them.
    trust_weight : float
        Initial proximal weight ``w`` of the trust region
        ``(w / N) * (||dX||^2 + ||dU||^2) + w * ||dq||^2`` in scaled units (``q``: the
        parameters and a free final time).
    trust_bounds : (float, float)
        Limits of the adapted proximal weight.
    derivatives : {"variational", "magnus"}
        Exact derivatives of the Runge-Kutta flow, or midpoint Jacobians with a matrix
        exponential (see :mod:`seqcvx.transcription.discretize`; not with ``between_nodes``).
    time_limit : float or None
        Wall-clock limit of the whole solve [s], the final re-simulation and the result included;
        reaching it ends the solve with :attr:`Status.TIME_LIMIT`.  None (the default): no limit.
        With a limit the guess is re-simulated once, as the end re-simulates the last iterate, and
        four times that duration is held back for the end; the iteration then starts a subproblem,
        a linearisation, a second-order correction, a backtracking step or a curvature only while
        the time left beyond that holds the longest that kind of work has taken so far, and the
        convex solver gets what is left less the building of its program and one linearisation as
        its own limit (PIQP, which has none, gets its iterations capped to fit; see
        :mod:`seqcvx.iteration.time_budget`).  What can still exceed the limit: the set-up before the
        first iteration (the guess's validation and rollout, the derivative check, building the
        subproblem), a piece of work that takes longer than the longest of its kind so far (e.g. a
        convex solve that overruns the limit it was given), the callback, and a final
        re-simulation more than four times as slow as the guess's (one that falls back to
        integrating the intervals one by one, say).
    second_order : bool
        Give the subproblem the curvature of the Lagrangian (the multipliers of the last
        subproblem times the second derivatives of the flow and of the path constraints: CasADi's exact ones
        with ``engine`` CasADi, forward differences of their first derivatives with numpy or where a Hessian is
        not finite; see :mod:`seqcvx.iteration.curvature`), made convex
        by the Riccati recursion of :mod:`seqcvx.iteration.convexify`, exact on the linearised dynamics where
        the reduced Hessians are positive definite, negative curvature mirrored elsewhere (less
        after steps accepted at the trust weight's lower bound): a sequential-quadratic-programming
        step with a superlinear tail.  False: the first-order model (linearisation and proximal term).
    check_jacobians : bool
        The ``jacobians`` and ``path_jacobians`` the problem gives are compared with complex step (or
        central differences where complex step is not safe) at the guess's nodes and three random points
        within the bounds before the solve iterates (:func:`~seqcvx.check_derivatives`).  True (the
        default): a disagreement ends the solve at once with :attr:`Status.WRONG_JACOBIANS`, its message
        naming the entry, both values and the point; False: the solve iterates with them, and the message
        still reports the disagreement.  Without Jacobians given there is nothing to stop on.
    auto_scale : bool
        Derive the state and control scales the problem leaves at their defaults from the guess (raised, never
        lowered, to each one's largest magnitude along it), and raise them again, up to three times, once an
        iterate that meets its dynamics outgrows them tenfold (:mod:`seqcvx.iteration.scaling`); given scales
        are kept and ``result.problem`` has the scales in use.  False (the default): the problem's scales.  It
        helps problems whose unbounded states travel far from their scale of 1 (the hang glider's 1248 m:
        CONVERGED in 38 iterations instead of 100 without), but did not help the published set's development
        part as a whole, so it is not the default.
    engine : {"auto", "casadi", "numpy"}
        What evaluates the Runge-Kutta flows and their derivatives (:mod:`seqcvx.evaluation`).  ``"auto"`` (the
        default): CasADi where the dynamics and path constraints trace into its expressions when called once on
        symbols (the README's "Dynamics that trace"), else numpy, with a note in ``Result.message`` and the log;
        ``"casadi"``: CasADi, a :class:`~seqcvx.TracingError` where they do not trace; ``"numpy"``: the
        ``jacobians`` given or complex step at every stage.  CasADi differentiates the traced dynamics itself (the
        dynamics' ``jacobians`` go unused; the path constraints' are used) and gives the curvature exact second
        derivatives in one evaluation; its functions are compiled to C in the background where a C compiler is
        found, and cached on disk (:mod:`seqcvx.evaluation.compiled`).  ``Result.engine`` says which ran.
    callback : callable or None
        Called after every iteration as ``callback(iterate, x, u)`` with the
        :class:`Iterate` record and the reference after the step (shapes
        (N + 1, n_x) and (N, n_u)).  Raising ``StopIteration`` in it ends the
        solve with :attr:`Status.STOPPED_BY_CALLBACK`.  None (the default): no callback.
    verbose : bool
        Print the iteration log (one line per iteration, then a closing block) to
        standard output.  The log always goes to the ``logging`` logger
        ``"seqcvx"`` at level INFO (see :mod:`seqcvx.results.iteration_log`).

    Returns
    -------
    Result
        ``success`` is True only for a converged iteration whose re-simulation agrees
        with the nodes; otherwise ``status`` and ``message`` say why, and ``x``, ``u``
        are the last accepted iterate.

    Raises
    ------
    TypeError
        If ``problem`` is not a :class:`~seqcvx.Problem` (e.g. the data of one read back with
        :func:`~seqcvx.load_result`, which has no dynamics; see
        :func:`~seqcvx.transcription.simulate.check_problem`).
    ProblemDefinitionError
        For an option or an initial guess that is not valid, before anything is simulated.

    Notes
    -----
    An exception raised by the user's dynamics, Jacobians, path constraints, objective,
    constraints or callback propagates unchanged, with a note naming the iteration and,
    for the dynamics, the interval where it was raised.
    """
    if isinstance(problem, Phases):  # the phases stacked into one problem, guessed phase after phase
        initial_guess = phase_guess(problem) if initial_guess is None else initial_guess
        problem = problem.problem
    check_problem(problem)
    with verbose_output(verbose):
        settings = Settings(max_iterations=max_iterations, step_tol=step_tol, cost_tol=cost_tol,
                            feasibility_tol=feasibility_tol, kkt_tol=kkt_tol, verify_tol=verify_tol,
                            virtual_weight=virtual_weight, trust_weight=trust_weight,
                            trust_bounds=tuple(trust_bounds), derivatives=derivatives,
                            time_limit=math.inf if time_limit is None else time_limit,
                            second_order=bool(second_order), check_jacobians=check_jacobians,
                            auto_scale=auto_scale, engine=engine)
        if callback is not None and not callable(callback):
            raise ProblemDefinitionError(f"'callback' must be callable as callback(iterate, x, u), got {callback!r}.")
        if problem.between_nodes and settings.derivatives != "variational":
            raise ProblemDefinitionError("'derivatives' must be 'variational' when the problem has between_nodes=True "
                                         "(the states inside the intervals come from the variational flow).")
        if problem.time_varying:  # solved with time as a clock state, returned with the problem's own states
            n = problem.n_x
            seen = None if callback is None else (lambda iterate, x, u: callback(iterate, x[:, :n], u))
            clocked = _Solve(problem.clocked, solver, settings, seen).run(clocked_guess(problem, initial_guess))
            return replace(clocked, x=clocked.x[:, :n], defect=clocked.defect[:, :n],
                           costates=None if clocked.costates is None else clocked.costates[:, :n],
                           simulation=without_clock(clocked.simulation, n), problem=problem)
        return _Solve(problem, solver, settings, callback).run(initial_guess)


@dataclass
class _Solve:
    """One call of :func:`solve`: the problem, its subproblem, the settings and what has happened so far."""

    problem: Problem
    solver: str
    settings: Settings
    callback: Callable[[Iterate, np.ndarray, np.ndarray], None] | None
    history: list[Iterate] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.budget = TimeBudget(self.settings.time_limit)
        self.model = self.flow_model(self.problem)
        self.points = ConstraintPoints(inner=self.problem.between_nodes)
        self.trust = TrustWeight(self.settings.trust_weight, self.settings.trust_bounds)
        self.radius = TrustRadius()
        self._dense: tuple[np.ndarray, Simulation] | None = None
        self._exact_rejected = 0
        self._newton_wait = 0  # chances to try a Newton step still to let pass (see newton)
        self._kkt = math.nan  # the KKT residual at the reference (NaN at the guess)
        self._costates: np.ndarray | None = None  # the last accepted optimality step's dynamics multipliers
        self._accepted: SubproblemSolution | None = None  # the subproblem solution of that step
        self.objective_weight = 1.0  # RESTORATION_WEIGHT while restoring feasibility
        self._restoration_predicted: list[float] = []  # each restoration step's predicted reduction, relative
        self._guess_reference: Reference | None = None  # the guess, where the first restoration starts
        self.restorations: list[list[int]] = []  # [first, last] iteration of each feasibility restoration
        self._last_multiplier: float | None = None
        self._infeasibility: list[tuple[float, float]] = []
        self._contradiction: str | None = None  # the convex constraints' contradiction, once looked for
        self.mirror = 1.0  # the mirrored fraction of negative curvature (see adapt_mirror)
        self.flow_rounds = 0  # rounds that raised the flow's substeps (see _finer_flow)
        self.substeps_raised: tuple[int, int] | None = None  # (first, last) substeps, once raised
        self.rescalings = 0  # re-derivations of the default scales (see rescale)
        self._not_finite: list[NonFiniteError] = []  # the errors of the trial points in a row that were not finite

    def flow_model(self, problem: Problem) -> FlowModel:
        """The dynamics of ``problem`` on extended controls, evaluated by the engine the settings choose."""
        return FlowModel(problem, self.settings.engine)

    def run(self, initial_guess: Any) -> Result:
        """Iterate from ``initial_guess`` to a status, then re-simulate and report."""
        x, w, linear = initial_reference(self.problem, self.model, initial_guess)  # (validation errors carry no note)
        problem = guess_scales(self.problem, self.model, x, w) if self.settings.auto_scale else self.problem
        if problem is not self.problem:  # (the rollout's linearisation does not depend on the scales)
            self.problem, self.model = problem, self.flow_model(problem)
        if self.settings.derivatives != "variational" or self.points.inner or self.budget.finite:
            linear = None  # the rollout's own is not the one the iteration uses (or, with a limit, it is timed anew)
        self._guess = w[:, : problem.n_u].copy()
        self._derivatives = check_at_points(problem, x, w, self.model.node_times(w), random_points=DERIVATIVE_POINTS,
                                            rng=np.random.default_rng(0))
        self.subproblem = Subproblem(problem, self.model, solver=self.solver, virtual_weight=1.0)
        log_header(problem, self.subproblem.choice.label)
        self.solver = self.subproblem.choice.name  # the back-end "auto" chose
        with _annotate("seqcvx: raised while linearising about the initial guess (iteration 0)"):
            cost, violation = self.subproblem.evaluate(x, w)
            self.penalty = self.fresh_penalty()
            # A guess that breaks the convex constraints has no comparable merit: its first step is taken.
            reference = self.reference(x, w, cost, feasible=violation <= 1e-9 * (1.0 + abs(cost)), linear=linear)
            self._guess_reference = reference
        if self.settings.check_jacobians and wrong_jacobians(self._derivatives):
            return self.finish(reference, Status.WRONG_JACOBIANS)  # no iteration on derivatives known to be wrong
        if self.budget.finite:
            with self.budget.provide_for_end():  # the end's re-simulation, done once on the guess (and kept)
                self.dense_simulation(reference)
        refinements = 0
        while True:
            status, reference = self.iterate(reference)
            if status is Status.CONVERGED and self._finer_flow(reference):
                pass  # the flow is now finer: the iteration goes on from the converged point
            elif not (status is Status.CONVERGED and problem.between_nodes and refinements < REFINEMENTS
                      and self._refine(reference)):
                return self.finish(reference, status)
            else:
                refinements += 1
            reference = self.reference(reference.x, reference.w, reference.cost)
            if self.settings.second_order and self._accepted is not None:
                # The same point on a finer flow or with more points between the nodes: the last multipliers'
                # curvature holds there too (without it the first step is first-order at the trust weight's
                # floor: the car on a refined grid had seven rejections in a row after its substeps were raised,
                # twelve after points were added between its nodes).  Where the rows moved, theirs are left out.
                accepted = self._accepted
                if _row_count(accepted.rows_multipliers) != _row_count(reference.rows):
                    accepted = replace(accepted, rows_multipliers=np.zeros(_row_count(reference.rows)))
                reference.curvature = self.curvature(reference, accepted)

    # -- the reference and its merit ---------------------------------------------------------

    def reference(self, x: np.ndarray, w: np.ndarray, cost: float, *, feasible: bool = True,
                  linear: Discretization | None = None) -> Reference:
        """The reference ``(x, w)`` with its linear models and merit."""
        with self.budget.measure("linearisation"):
            if linear is None:
                linear = discretize(self.model, x, w, derivatives=self.settings.derivatives,
                                    inner=self.points.inner)
            rows = linearise_constraints(self.problem, self.model, x, w, linear, self.points)
        merit = self.objective_weight * cost + self.penalty.merit(linear.defect / self.problem.x_scale, rows)
        return Reference(x, w, linear, rows, cost, merit, feasible)

    # -- the iteration -----------------------------------------------------------------------

    def iterate(self, reference: Reference) -> tuple[Status, Reference]:
        """Run iterations until a status is reached, appending to the history."""
        settings, problem = self.settings, self.problem
        while len(self.history) < settings.max_iterations:
            iteration = len(self.history) + 1
            if self.solver_time() <= 0:
                return Status.TIME_LIMIT, reference
            weight = self.trust.value
            candidate, exact_dynamics = self.propose(reference, weight)
            if not candidate.solved:
                self.history.append(_record(iteration, candidate, np.nan, np.nan, np.nan, weight, np.nan, False))
                if self.report(self.history[-1], reference):
                    return Status.STOPPED_BY_CALLBACK, reference
                if self.contradicted(candidate):
                    return Status.INFEASIBLE_CONSTRAINTS, reference
                if weight >= settings.trust_bounds[1]:
                    infeasible = _infeasibility(problem, reference) > settings.feasibility_tol
                    if self.restoring or not infeasible or len(self.restorations) >= MAX_RESTORATIONS:
                        return Status.SUBPROBLEM_FAILED, reference
                    # About an infeasible reference the penalties' program can defeat the convex solver at every
                    # weight (the car in 7.4 s at N = 20: PIQP's iteration limit on 9 of 10 subproblems): the
                    # restoration's program, which weighs the infeasibility alone, is another one.
                    reference = self.begin_restoration(reference, iteration)
                    continue
                self.trust.tighten(10.0)
                continue
            # Weights below the multipliers would make the penalty inexact and the predicted reduction
            # meaningless: raise them first, from this subproblem's multipliers, then compare merits.  Only an
            # accepted step's multipliers stay: a rejected step's (often wild) ones are forgotten.
            kept_penalty = copy.deepcopy(self.penalty)
            raised = self.penalty.update(candidate.dynamics_multipliers, exact_dynamics, reference.rows,
                                         candidate.rows_multipliers, candidate.buffers)
            raised |= self.penalty.steer(reference.linear.defect / problem.x_scale, candidate.virtual,
                                         reference.rows, candidate.buffers, settings.feasibility_tol)
            if raised:
                reference = self.remerit(reference)
                # The step was optimal for the old weights: judged by the new ones it may predict no gain.  (A
                # program that weighs nothing differently, e.g. exact dynamics without nonconvex rows, would
                # return the same step.)
                if self.penalty.weighs_differently(kept_penalty, not exact_dynamics, reference.rows):
                    resolved, resolved_exact = self.propose(reference, weight)
                    if resolved.solved:
                        candidate, exact_dynamics = resolved, resolved_exact
            with _annotate(f"seqcvx: raised while linearising about the candidate of iteration {iteration}"):
                new = self.trial(candidate)
                if new is None:  # the user's functions are not finite at the candidate: rejected outright
                    if len(self._not_finite) >= NOT_FINITE_TRIALS:
                        error = self._not_finite[-1]
                        error.add_note(f"seqcvx: the functions were not finite at the end of {len(self._not_finite)} "
                                       "steps in a row, each rejected and the trust region tightened after it")
                        raise error
                    self.history.append(_record(iteration, candidate, math.inf, math.nan, math.nan, weight,
                                                math.nan, False))
                    if raised:
                        self.penalty = kept_penalty
                        reference = self.remerit(reference)
                    self.trust.update(-math.inf)
                    self.radius.shrink(candidate.step)
                    if self.report(self.history[-1], reference):
                        return Status.STOPPED_BY_CALLBACK, reference
                    continue
                predicted = predicted_reduction(reference, candidate, self.penalty, self.objective_weight)
                if poor(reference, new, predicted) and reference.feasible and settings.second_order:
                    corrected = self.correct(reference, candidate, new, exact_dynamics, weight)
                    if corrected is not None and corrected[1].merit < new.merit:
                        candidate, new, applied = corrected
                        # A correction that left the step to be rejected is corrected once more, from where it ended.
                        if reference.merit - new.merit < TrustWeight.REJECT * predicted:
                            again = self.correct(reference, candidate, new, exact_dynamics, weight, applied=applied)
                            if again is not None and again[1].merit < new.merit:
                                candidate, new, _ = again
            rho, accepted = judge(reference, candidate, new, predicted, self.trust, settings.feasibility_tol)
            if not accepted and not math.isnan(rho) and settings.second_order and BACKTRACK:
                shorter = self.backtrack(reference, candidate)
                if shorter is not None:
                    candidate, new, rho = shorter
                    accepted = True
            if accepted and rho >= NEWTON_RHO and exact_dynamics and not self.restoring \
                    and weight <= settings.trust_bounds[0] * (1.0 + 1e-9):
                lengthened = self.extrapolate(reference, candidate, new) if rho >= EXTRAPOLATE_RHO else (candidate, new)
                candidate, new = self.newton(reference, candidate, lengthened)
                self.subproblem.evaluate(candidate.x, candidate.w)  # (the user's values at the step taken)
            self.adapt_mirror(accepted, weight)
            # A step the hard trust region held back is small because of the box, not because the point is
            # stationary: the small-change guard does not count it (a step below step_tol still does).
            boxed = settings.step_tol < candidate.step >= 0.9 * self.radius.value
            self.radius.update(accepted, rho, candidate.step)
            worst_defect = _scaled_max(problem, new.linear.defect)
            stationarity, complementarity = self.subproblem.kkt_residual(candidate, new.linear, new.rows)
            kkt = math.nan if math.isnan(stationarity) else max(stationarity, complementarity, worst_defect,
                                                                 new.violation)
            tolerance = settings.feasibility_tol
            # The KKT residual decides (NaN: the back-end gave no duals, and the guards alone decide).
            optimal = not kkt > settings.kkt_tol
            # A null step (no predicted gain) of the exact-dynamics program from a feasible reference: its
            # proximal term, which the predicted gain bounds from above, is zero, so the reference is a
            # fixed point of the subproblem.  It is taken (it changes nothing) when the KKT residual says the
            # point is optimal.  (With virtual control the penalty alone can make the gain negative, which
            # proves nothing.)
            null_step = (reference.feasible and exact_dynamics and math.isnan(rho) and not accepted and optimal
                         and candidate.step <= NULL_STEP * settings.step_tol
                         and worst_defect <= tolerance and new.violation <= tolerance)
            if null_step:
                accepted = True  # (recorded as accepted; the reference stays, the step being null)
            self.history.append(_record(iteration, candidate, new.merit, worst_defect, new.violation, weight, rho,
                                        accepted, kkt))
            # (Not on a step the convex solver solved only inaccurately unless it meets the convex constraints: the
            # rocket landing had converged on one whose thrust broke its bound by 2.5e-7 relative.)
            converged = (reference.feasible and accepted and optimal and not boxed and not self.restoring
                         and (candidate.status == "optimal" or self._meets_convex(candidate.x, candidate.w))
                         and worst_defect <= tolerance
                         and new.violation <= tolerance
                         and (null_step or candidate.step <= settings.step_tol or kkt <= KKT_SOLVED
                              or abs(candidate.cost - reference.cost) <= settings.cost_tol * max(1.0,
                                                                                                abs(reference.cost))))
            if not accepted and raised:
                self.penalty = kept_penalty
                reference = self.remerit(reference)
            self._exact_rejected = self._exact_rejected + 1 if exact_dynamics and not accepted else 0
            if accepted and not null_step:
                reference = new
            if accepted:
                self._kkt = kkt
                if not self.restoring and candidate.dynamics_multipliers is not None:  # physical: λ̂ / x_scale
                    self._costates = candidate.dynamics_multipliers / self.problem.x_scale
                    self._accepted = candidate
                # Multipliers that jump by an order of magnitude come from a step far from where they mean
                # anything: a curvature built from them would feed the next jump; take a first-order step.
                jump = (self._last_multiplier is not None and candidate.multiplier
                        > MULTIPLIER_JUMP * self._last_multiplier)
                if math.isfinite(candidate.multiplier):
                    self._last_multiplier = candidate.multiplier
                # (A converged reference needs none; nor does one the time left could not take a step from.)
                if settings.second_order and not jump and not converged and not self.restoring \
                        and self.budget.allows(self.curvature_time()):
                    with _annotate(f"seqcvx: raised while computing the curvature at iteration {iteration}"), \
                            self.budget.measure("curvature"):
                        reference.curvature = self.curvature(reference, candidate)
            stop = self.report(self.history[-1], reference)
            if converged:
                return Status.CONVERGED, reference
            if stop:
                return Status.STOPPED_BY_CALLBACK, reference
            # (The magnitudes of a trajectory that meets its dynamics: an infeasible iterate's say little, the
            # planar quadrotor's first step reached 49 m/s and its scales derived from it made it INFEASIBLE.)
            if settings.auto_scale and accepted and not self.restoring and self.rescalings < RESCALINGS \
                    and reference.feasible \
                    and _scaled_max(self.problem, reference.linear.defect) <= max(tolerance, RESTORED):
                reference = self.rescale(reference)
                problem = self.problem  # (the scaled measures below and in the next iterations: the new scales)
            infeasibility = _infeasibility(problem, reference)
            self._infeasibility.append((candidate.needed, infeasibility))
            if self.restoring:
                self.restorations[-1][1] = iteration
                if infeasibility <= max(tolerance, RESTORED):
                    # feasible again, or nearly: back to the objective
                    reference = self.restore(reference, restoring=False)
                    continue
                # How much the model of the squared infeasibility said this step could remove, relative to it.
                if accepted:
                    self._restoration_predicted.append(predicted / max(reference.merit, 1e-300))
                if _stationary(self._restoration_predicted):
                    probe = self.probe(reference, iteration + 1)
                    if probe is None:
                        return Status.INFEASIBLE, reference
                    if probe is not reference:  # (a step was taken and recorded)
                        reference = probe
                        if self.report(self.history[-1], reference):
                            return Status.STOPPED_BY_CALLBACK, reference
            # Not while a step has just made good progress (after a run of rejected ones, say).
            # (A restoration is judged by its stationarity alone: its squared infeasibility can fall steadily while
            # the largest defect does not halve, as the hang glider's did from 48 to 3.8 in 15 steps; and one that
            # neither becomes feasible nor stationary has shown nothing: it runs to max_iterations.)
            progressing = accepted and not math.isnan(rho) and rho >= TrustWeight.GOOD
            if not progressing and not self.restoring and _infeasibility_stalled(self._infeasibility, tolerance):
                if len(self.restorations) >= MAX_RESTORATIONS:
                    return Status.INFEASIBLE, reference
                reference = self.begin_restoration(reference, iteration)
        return Status.MAX_ITERATIONS, reference

    def begin_restoration(self, reference: Reference, iteration: int) -> Reference:
        """Start a feasibility restoration after ``iteration``: the first from the guess, the stalled iterate having
        often wandered far from it into the basin of an infeasible stationary point (the planar quadrotor's,
        restored from iteration 25, stopped at a squared infeasibility of 0.11; from the guess it became
        feasible), a later one from ``reference``."""
        start = reference if self.restorations or self._guess_reference is None else self._guess_reference
        return self.restore(start, restoring=True, iteration=iteration)

    @property
    def restoring(self) -> bool:
        """Whether a feasibility restoration is under way (the objective weighs ``RESTORATION_WEIGHT``)."""
        return self.objective_weight < 1.0

    def restore(self, reference: Reference, *, restoring: bool, iteration: int = 0) -> Reference:
        """Start (``restoring``) or end a feasibility restoration at ``reference``; return it with its new merit.

        The iteration stalled on infeasibility: the subproblems kept needing virtual control or buffers while
        the infeasibility stopped halving, the objective pulling against feasibility.  A restoration weighs the
        objective by ``RESTORATION_WEIGHT`` only, so that its subproblems (first order, the trust region reset,
        its floor lowered by ``RESTORATION_FLOOR``) minimise the infeasibility, the squared norm of the scaled
        defects and violations (:class:`~seqcvx.iteration.penalty.SquaredInfeasibility`), with the virtual
        control always in the program (an exact-dynamics step must remove the whole defect at once, whatever
        the trust region); IPOPT's restoration phase and SNOPT's elastic mode are the models.  The caller
        starts the first one from the guess, later ones (at most ``MAX_RESTORATIONS``) from where the iteration
        stalled.  It ends once the infeasibility is below ``max(feasibility_tol, RESTORED)``: the objective
        weighs 1 again, under fresh penalty weights, and the iteration goes on from the feasible point.  Only
        a restoration whose Gauss-Newton model sees no further reduction (:func:`_stationary`), i.e. a point
        where the infeasibility is stationary and positive, ends the solve ``INFEASIBLE``.
        """
        self.objective_weight = RESTORATION_WEIGHT if restoring else 1.0
        low, high = self.settings.trust_bounds
        # The squared infeasibility shrinks as it is restored: so must the proximal weight that may be needed
        # beside it (at the optimality phase's floor the proximal term held the car's restorations to 1 % per step).
        self.restart((low * RESTORATION_FLOOR, high) if restoring else (low, high))
        if restoring:
            self.restorations.append([iteration, iteration])
            # The squared infeasibility, unit weights (the optimality phase's weights, grown to exceed the
            # multipliers, would dwarf the proximal term and the steps would be unbounded).
            self.penalty = SquaredInfeasibility(self.problem.n_x, len(constraint_names(self.problem)))
        else:  # the optimality phase's weights start afresh: they had grown on the stalled iterates
            self.penalty = self.fresh_penalty()
        self._restoration_predicted = []
        reference.curvature = None
        return self.remerit(reference)

    def fresh_penalty(self) -> Penalty:
        """The optimality phase's adaptive L1 weights from scratch, in the unit of the objective's magnitude at the
        values last set (:meth:`~seqcvx.iteration.user_program.UserProgram.magnitude`)."""
        return Penalty(self.problem.n_x, len(constraint_names(self.problem)), self.settings.virtual_weight,
                       scale=self.subproblem.user.magnitude())

    def restart(self, bounds: tuple[float, float]) -> None:
        """Begin a phase (a restoration, its end, new scales): the trust weight at its initial value within
        ``bounds``, no box, the negative curvature mirrored whole, and no record of stalled subproblems or of
        rejected exact-dynamics steps."""
        self.trust = TrustWeight(self.settings.trust_weight, bounds)
        self.radius = TrustRadius()
        self.mirror = 1.0
        self._infeasibility.clear()
        self._exact_rejected = 0

    def probe(self, reference: Reference, iteration: int) -> Reference | None:
        """Before a restoration is declared stationary: the Gauss-Newton step without the proximal term
        (:data:`PROBE_WEIGHT`) or the box.  None where its model predicts a reduction below ``STATIONARY_FALL`` of
        the squared infeasibility even so: the infeasibility is stationary.  Otherwise the first of
        ``PROBE_FRACTIONS`` of the step whose actual reduction is at least ``TrustWeight.POOR`` of what the model
        predicts for it, recorded as iteration ``iteration``, and the reference after it; ``reference`` itself where
        none is (the model sees a way to feasibility that its steps cannot yet follow: the restoration goes on).

        The proximal weight is measured against nothing in the squared infeasibility, whose curvature can be
        tiny (the bioreactor's bacteria near their bound of 1e-3 feel the flow only as ``1e-3 u``: at weight 10
        its steps predicted 1e-3 of the infeasibility).  So a restoration whose accepted steps predict next to
        nothing may be held back by the weight, and the model without it decides.  (Judged by the steps' actual
        reductions instead, each to remove 1 % of the infeasibility, the electrical vehicle with its current scaled
        by 30 A was declared INFEASIBLE: its model at the weight's floor removed all of it, 0.001 of that step
        0.1 %, at ρ = 0.53.)  On success the trust weight starts from the floor over the fraction taken.
        """
        if len(self.history) >= self.settings.max_iterations:
            return None
        self._restoration_predicted = []  # (the next probe after as many accepted steps again)
        radius, self.radius = self.radius, TrustRadius()
        candidate, _ = self.propose(reference, PROBE_WEIGHT)
        self.radius = radius
        if not candidate.solved:
            return None
        if predicted_reduction(reference, candidate, self.penalty, self.objective_weight) \
                < STATIONARY_FALL * reference.merit:
            return None
        for fraction in PROBE_FRACTIONS:
            shorter = candidate if fraction == 1.0 else shortened(reference, candidate, fraction, self.model,
                                                                  self.subproblem.evaluate)
            new = self.trial(shorter)
            predicted = predicted_reduction(reference, shorter, self.penalty, self.objective_weight)
            if new is None or not predicted > 0 or reference.merit - new.merit < TrustWeight.POOR * predicted:
                continue
            rho = (reference.merit - new.merit) / predicted
            self.history.append(_record(iteration, shorter, new.merit, _scaled_max(self.problem, new.linear.defect),
                                        new.violation, PROBE_WEIGHT, rho, True))
            self.trust.value = min(self.trust.low / fraction, self.trust.high)
            self.radius = TrustRadius()
            self.restorations[-1][1] = iteration
            return new
        return reference

    def adapt_mirror(self, accepted: bool, weight: float) -> None:
        """Halve the mirrored negative curvature after a step accepted at the trust weight's lower bound (the
        trust region no longer holds the steps back: the mirrored curvature does, and the steps creep); double
        it back, up to 1, after a rejected step."""
        if accepted and weight <= self.settings.trust_bounds[0] * (1.0 + 1e-9):
            self.mirror *= 0.5
        elif not accepted:
            self.mirror = min(1.0, max(2.0 * self.mirror, MIRROR_RESTART))

    def contradicted(self, candidate: SubproblemSolution) -> bool:
        """Whether the convex constraints contradict each other or x0: looked for once, when no subproblem has
        been solved yet and even the program with virtual control (which any trajectory meets on the
        dynamics) failed."""
        if self._contradiction is not None or candidate.status == "time_limit" \
                or any(h.subproblem_status in SOLVED for h in self.history):
            return False
        self._contradiction = contradiction(self.problem, self.subproblem.user)
        return bool(self._contradiction)

    def remerit(self, reference: Reference) -> Reference:
        """``reference`` with its merit under the current penalty weights."""
        merit = self.objective_weight * reference.cost + self.penalty.merit(
            reference.linear.defect / self.problem.x_scale, reference.rows)
        return replace(reference, merit=merit)

    def propose(self, reference: Reference, weight: float) -> tuple[SubproblemSolution, bool]:
        """The subproblem's solution about ``reference`` and whether it imposes the linearised dynamics exactly.

        The exact-dynamics program comes first: half the size, and well conditioned for OSQP.  Only if
        it cannot be solved does the virtual control come in.  The convex solver gets the time left (see
        :meth:`solver_time`).
        """
        spent = 0.0
        # An exact-dynamics step must remove the reference's whole defect at once, whatever the trust
        # region: after such steps were rejected in a row, let the virtual control take the defect in part
        # (in a restoration, always).
        if not self.restoring and not (self._exact_rejected >= EXACT_REJECTIONS
                and _scaled_max(self.problem, reference.linear.defect) > self.settings.feasibility_tol):
            candidate = self.solve_subproblem(reference, weight, virtual=False)
            if candidate.solved or candidate.status == "time_limit":
                return candidate, candidate.solved
            spent = candidate.solver_time
        candidate = self.solve_subproblem(reference, weight, virtual=True)
        return replace(candidate, solver_time=candidate.solver_time + spent), False

    def solver_time(self) -> float:
        """The time the convex solver may take [s]: what is left of the limit beyond the reserve for the end, the
        longest time building a program and reading its solution has taken, and one linearisation about the
        solution (``inf`` without a limit)."""
        return self.budget.left() - self.budget.expected("program") - self.budget.expected("linearisation")

    def solve_subproblem(self, reference: Reference, weight: float, **options: Any) -> SubproblemSolution:
        """The subproblem about ``reference`` with trust weight ``weight`` (``options``: ``virtual`` and
        ``correction`` of :meth:`Subproblem.solve`), its convex solver given :meth:`solver_time`."""
        began = self.budget.elapsed()
        solution = self.subproblem.solve(reference.x, reference.w, reference.linear, reference.rows, weight,
                                         curvature=reference.curvature, mirror=self.mirror,
                                         weights=self.penalty.columns(self.problem.N, reference.rows),
                                         time_limit=max(self.solver_time(), 0.0),
                                         # (a box about a point that breaks the convex constraints may exclude
                                         # every point that meets them: the guess's, say)
                                         radius=self.radius.value if reference.feasible else math.inf,
                                         objective_weight=self.objective_weight, squared=self.penalty.squared,
                                         **options)
        self.budget.record("program", self.budget.elapsed() - began - solution.solver_time)
        return solution

    def curvature_time(self) -> float:
        """The time the curvature is expected to take [s]: its longest so far, at first one linearisation per
        direction of the forward differences (see :func:`~seqcvx.iteration.curvature.lagrangian_curvature`), or two
        for the exact second derivatives."""
        linearisation = self.budget.expected("linearisation")
        directions = 2 if self.model.engine.exact_hessians else self.model.n_x + self.model.n_w
        return self.budget.expected("curvature", directions * linearisation)

    def trial(self, solution: SubproblemSolution) -> Reference | None:
        """The reference at a trial point; None where the user's dynamics, Jacobians or path constraints are not
        finite there (the step is far too long: an electrical vehicle's unbounded current reached 7e5 A on a
        step at the restoration's lowest trust weight, and its speed squared overflowed)."""
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                new = self.reference(solution.x, solution.w, solution.cost)
        except NonFiniteError as error:
            self._not_finite.append(error)
            return None
        self._not_finite.clear()
        return new

    def correct(self, reference: Reference, candidate: SubproblemSolution, new: Reference, exact_dynamics: bool,
                weight: float, *, applied: tuple[np.ndarray, np.ndarray] | None = None
                ) -> tuple[SubproblemSolution, Reference, tuple[np.ndarray, np.ndarray]] | None:
        """A second-order correction of a poor step: the subproblem again, its linear models' constant terms
        moved by what they missed at the trial point, so that the corrected point's defects are of higher
        order (the remedy for the Maratos effect); with ``applied``, the correction ``candidate`` was itself solved
        with, the next one from the point it reached.  The corrected solution, the reference after it and the
        correction; None if it cannot be solved, or no time is left for it, or
        the linear models missed by more than :data:`CORRECTION_LIMIT` times the step's own length (scaled): what
        they missed is then no second-order term to correct (the robot arm's trial flows at its longest horizon
        missed by 1e23; PIQP spent its 250 iterations on each such program, 60 ms, and none was solved).

        A correction that leaves the step to be rejected (ρ < ``TrustWeight.REJECT``) is followed by one more (the
        caller's rule): the pendulums' swing-ups 39 -> 18 and 64 -> 28 iterations, the insurance model 42 -> 29; the
        three parts 300 / 601 / 230 -> 249 / 548 / 227 (the rocket landing, whose count follows its flows' last bits,
        23 -> 31).  (A second correction after every poor step: 259 / 621 / 233, the insurance model
        ``MAX_ITERATIONS``; two more after a rejected one: 232 / 553 / 232.)"""
        if self.solver_time() <= 0:
            return None
        correction = linearisation_error(self.model, reference, candidate, new, applied=applied)
        missed = max(float(np.max(np.abs(part), initial=0.0)) for part in correction)
        if not missed <= CORRECTION_LIMIT * max(candidate.step, 1.0):
            return None
        corrected = self.solve_subproblem(reference, weight, virtual=not exact_dynamics, correction=correction)
        if not corrected.solved:
            return None
        corrected = replace(corrected, solver_time=corrected.solver_time + candidate.solver_time)
        new = self.trial(corrected)
        return None if new is None else (corrected, new, correction)

    def extrapolate(self, reference: Reference, candidate: SubproblemSolution,
                    new: Reference) -> tuple[SubproblemSolution, Reference]:
        """A step accepted at the trust weight's floor whose merit fell far more than its model predicted,
        lengthened by the factors of ``EXTRAPOLATE`` while the merit keeps falling and the convex constraints
        hold; the longest such (or the step itself) and the reference after it (the user's program left at the last
        point tried: the caller sets it to the step taken).

        ρ ≈ 2 at the floor, step after step, says the merit is nearly linear along the step where the model
        curves: the ducted fan's and Goddard's singular tails, whose steps shrank by 12 % an iteration."""
        best = (candidate, new)
        for factor in EXTRAPOLATE:
            if not self.budget.allows(self.budget.expected("linearisation")):
                break
            x = reference.x + factor * (candidate.x - reference.x)
            w = reference.w + factor * (candidate.w - reference.w)
            if not self._meets_convex(x, w):
                break
            longer = shortened(reference, candidate, factor, self.model, self.subproblem.evaluate)
            after = self.trial(longer)
            if after is None or after.merit >= best[1].merit:
                break
            best = (longer, after)
        return best

    def newton(self, reference: Reference, candidate: SubproblemSolution,
               best: tuple[SubproblemSolution, Reference]) -> tuple[SubproblemSolution, Reference]:
        """The Newton step on the active set of ``candidate``'s program (:meth:`Subproblem.active_set_step`), and up
        to :data:`NEWTON_CORRECTIONS` second-order corrections, each from the point the last reached (the step's
        defects projected out with the same KKT factorisation, while the merit keeps falling), where one of them
        lowers the merit below ``best``'s (the step taken so far, and the reference after it); else ``best`` (the
        user's program left at the last point tried, as in :meth:`extrapolate`).

        Called after a step at the trust weight's floor whose model held (ρ >= :data:`NEWTON_RHO`; from
        ``EXTRAPOLATE_RHO`` on, after :meth:`extrapolate`): such a step was held short by the proximal term and the
        convexified curvature, not by the trust region.  The cart pendulum's
        least-time tail: its reduced Hessian on the active set is positive definite with eigenvalues 1e-5 to 6e-4
        where the program's steps were 4e-3 long and the Newton step 0.6; that step's second-order defects
        (4e-5) cost the merit more than its gain until corrected.

        A Newton point that raised the merit ``2^k`` times as much as the step taken lowered it is far outside its
        model's reach: the next ``k`` (at most :data:`NEWTON_WAIT`) chances to try one are let pass.  (The ducted
        fan's rose from 55 times to below once over 36 iterations before one was taken: 1.3 s against 2.7 s, the
        same iterations.)"""
        found = best
        if reference.curvature is None or self.solver_time() <= 0:  # (its KKT solves count as the convex solver's)
            return found
        if self._newton_wait > 0:
            self._newton_wait -= 1
            return found
        newton_best = math.inf  # the lowest merit a Newton point reached
        correction, system = None, None
        last = math.inf  # the merit of the point before
        for _ in range(1 + NEWTON_CORRECTIONS):  # the step, then its corrections (from the step's active rows)
            if not self.budget.allows(self.budget.expected("linearisation")):
                break
            found_step = self.subproblem.active_set_step(reference.x, reference.w, reference.linear, reference.rows,
                                                         candidate, reference.curvature,
                                                         weights=self.penalty.columns(self.problem.N, reference.rows),
                                                         objective_weight=self.objective_weight, correction=correction,
                                                         start=system)
            if found_step is None:
                break
            step, system = found_step
            after = self.trial(step) if self._meets_convex(step.x, step.w) else None
            if after is None:
                break
            newton_best = min(newton_best, after.merit)
            if after.merit < found[1].merit:
                found = (step, after)
            if correction is not None and not after.merit < last:
                break  # (the corrections no longer help)
            last = after.merit
            correction = linearisation_error(self.model, reference, step, after, applied=correction)
        if found is best and math.isfinite(newton_best):
            rise = (newton_best - reference.merit) / max(abs(reference.merit - best[1].merit), 1e-300)
            self._newton_wait = min(NEWTON_WAIT, int(math.log2(rise))) if rise >= 2.0 else 0
        return found

    def _meets_convex(self, x: np.ndarray, w: np.ndarray) -> bool:
        """Whether ``(x, w)`` meets the convex constraints and bounds to ``CONVEX_SLACK`` (relative to 1 + |cost|), the
        user's program left at it."""
        cost, violation = self.subproblem.evaluate(x, w)
        return violation <= CONVEX_SLACK * (1.0 + abs(cost))

    def backtrack(self, reference: Reference,
                  candidate: SubproblemSolution) -> tuple[SubproblemSolution, Reference, float] | None:
        """A rejected step's direction, shortened: the first of ``BACKTRACK`` fractions whose merit
        reduction is at least ``TrustWeight.POOR`` of what the model predicts for it (None if none is, or no
        time is left to linearise about one).
        The model along the step: the objective itself, the curvature term times the fraction squared,
        and the penalties of the linear models' residuals at that fraction."""
        for fraction in BACKTRACK:
            if not self.budget.allows(self.budget.expected("linearisation")):
                return None
            shorter = shortened(reference, candidate, fraction, self.model, self.subproblem.evaluate)
            predicted = predicted_reduction(reference, shorter, self.penalty, self.objective_weight)
            if predicted <= 0:
                continue
            new = self.trial(shorter)
            if new is None:
                continue
            rho = (reference.merit - new.merit) / predicted
            if rho >= TrustWeight.POOR:
                return shorter, new, rho
        return None

    def report(self, record: Iterate, reference: Reference) -> bool:
        """Log ``record`` and pass it, with the reference after the step, to the callback; True if the
        callback asks to stop."""
        log_iterate(record)
        if self.callback is None:
            return False
        try:
            with _annotate(f"seqcvx: raised by the callback at iteration {record.iteration}"):
                self.callback(record, reference.x.copy(), reference.w[:, : self.problem.n_u].copy())
        except StopIteration:
            return True
        return False

    def curvature(self, reference: Reference, solution: SubproblemSolution) -> Curvature | None:
        """The second-order model about ``reference`` with the multipliers of the subproblem that found it."""
        if solution.dynamics_multipliers is None:
            return None
        lam, mu = solution.dynamics_multipliers, solution.rows_multipliers
        model, problem, points = self.model, self.problem, self.points
        if exact_hessians_apply(model, reference.rows, points):
            exact = exact_lagrangian_curvature(model, reference.x, reference.w, lam, mu, points)
            if exact is not None:
                return _unpinned(exact, problem)  # (else not twice differentiable there, a norm at 0: differences)

        def gradients(xs: np.ndarray, ws: np.ndarray) -> np.ndarray:
            linears = discretize_many(model, xs, ws, derivatives=self.settings.derivatives, inner=points.inner)
            return np.stack([block_gradients(model, linear, linearise_constraints(problem, model, x, w, linear, points),
                                             lam, mu) for x, w, linear in zip(xs, ws, linears, strict=True)])

        base = block_gradients(model, reference.linear, reference.rows, lam, mu)
        return _unpinned(lagrangian_curvature(model, reference.x, reference.w, base, gradients), problem)

    # -- between nodes -----------------------------------------------------------------------

    def dense_simulation(self, reference: Reference) -> Simulation:
        """The re-simulation of ``reference`` (dense with ``between_nodes``), computed once per reference."""
        if self._dense is None or self._dense[0] is not reference.w:
            u, p, T = self.model.split(reference.w)
            samples = DENSE_SAMPLES if self.problem.between_nodes else 10
            with _annotate("seqcvx: raised while re-simulating the iterate"):
                # (the engine built: numpy where it fell back; the Jacobians of the reference's own linearisation)
                simulation = simulate(self.problem, u, x_nodes=reference.x, samples=samples,
                                      final_time=None if T is None else T[0], parameters=None if p is None else p[0],
                                      engine=self.model.engine.name, node_jacobians=reference.linear.A)
            self._dense = (reference.w, simulation)
        return self._dense[1]

    def _refine(self, reference: Reference) -> bool:
        """Add the points between nodes where the dense re-simulation of a converged reference violates a
        constraint beyond ``verify_tol``; True if any was added (the iteration then goes on)."""
        if len(self.history) >= self.settings.max_iterations:
            return False
        simulation = self.dense_simulation(reference)
        if simulation.max_node_error > self.settings.verify_tol:
            return False  # the nodes themselves do not verify: more points would not help
        interval, fraction = worst_points(self.problem, simulation, self.settings.verify_tol, self.points)
        if not interval.size:
            return False
        self.points = self.points.with_extra(interval, fraction)
        self.subproblem.reset()
        return True

    def rescale(self, reference: Reference) -> Reference:
        """``reference`` again under scales derived anew where the iterate has outgrown the derived ones
        (:func:`~seqcvx.iteration.scaling.outgrown_scales`); itself if it has not.

        The program, the penalty weights and the trust region are measured in the scaled units: all start
        afresh, as at the end of a restoration.
        """
        problem = outgrown_scales(self.problem, reference.x, reference.w)
        if problem is None:
            return reference
        log_note(f"the iterate outgrew the scales derived from the guess: x_scale {_vector(self.problem.x_scale)} -> "
                 f"{_vector(problem.x_scale)}, u_scale {_vector(self.problem.u_scale)} -> {_vector(problem.u_scale)}")
        self.rescalings += 1
        self._adopt(problem)
        self.subproblem.evaluate(reference.x, reference.w)  # (the objective's values, for its magnitude)
        self.penalty = self.fresh_penalty()
        self.restart(self.settings.trust_bounds)
        self._last_multiplier = None
        guess = self._guess_reference
        if guess is not None:
            self._guess_reference = self.reference(guess.x, guess.w, guess.cost, feasible=guess.feasible,
                                                   linear=guess.linear)
        return self.reference(reference.x, reference.w, reference.cost, linear=reference.linear)

    def _adopt(self, problem: Problem, *, same_program: bool = False) -> None:
        """Iterate on ``problem`` (the same problem with other scales or substeps) from now on; with
        ``same_program`` (other substeps only) the user's program is kept, not canonicalised again by cvxpy (the
        hyper-sensitive problem at N = 400: 156 -> 146 ms a solve)."""
        self.problem = problem
        self.model = self.flow_model(problem)
        self.subproblem = Subproblem(problem, self.model, solver=self.solver, virtual_weight=1.0,
                                     user=self.subproblem.user if same_program else None)
        self._dense = None

    def _finer_flow(self, reference: Reference) -> bool:
        """Raise a default ``substeps`` when the re-simulation of a converged reference disagrees with its nodes
        beyond ``verify_tol``; True if it was raised (the iteration then goes on with the finer flow).

        The disagreement of a converged reference, whose defects vanish, is the Runge-Kutta flow's truncation
        error, which falls as the fourth power of the step: the substeps are multiplied by the fourth root of
        the error over ``FLOW_MARGIN`` times the tolerance (at most ``FLOW_GROWTH`` times per round, at most
        ``FLOW_ROUNDS`` rounds).  Substeps the user gave are their transcription and are kept.
        """
        problem = self.problem
        if problem.substeps_given or self.flow_rounds >= FLOW_ROUNDS \
                or len(self.history) >= self.settings.max_iterations:
            return False
        error = self.dense_simulation(reference).max_node_error
        if not error > self.settings.verify_tol:
            return False
        factor = min((error / (FLOW_MARGIN * self.settings.verify_tol)) ** 0.25, FLOW_GROWTH)
        substeps = 2 * math.ceil(problem.substeps * factor / 2)
        if substeps <= problem.substeps:
            return False
        log_note(f"the re-simulation disagrees with the nodes by {error:.3g} (scaled): the flow's substeps "
                 f"raised from {problem.substeps} to {substeps}")
        self.flow_rounds += 1
        self.substeps_raised = (self.substeps_raised[0] if self.substeps_raised else problem.substeps, substeps)
        self._adopt(problem.with_substeps(substeps), same_program=True)
        return True

    # -- the end -----------------------------------------------------------------------------

    def finish(self, reference: Reference, status: Status) -> Result:
        """Re-simulate the final iterate, settle the status and its message, and build the :class:`Result`."""
        problem, history = self.problem, self.history
        simulation = self.dense_simulation(reference)
        status, message = conclusion(status, reference, simulation, problem=problem, model=self.model,
                                     settings=self.settings, history=history, penalty=self.penalty,
                                     solver=self.solver, contradiction=self._contradiction, guess=self._guess,
                                     derivatives=self._derivatives)
        if self.substeps_raised is not None:
            first, last = self.substeps_raised
            message += (f"; the flow's substeps were raised from {first} to {last} (the re-simulation of the "
                        f"converged nodes disagreed with them: see Problem.substeps; result.problem has {last})")
        if status is Status.INFEASIBLE and self.restoring:
            first, last = self.restorations[-1]
            message += (f"; a feasibility restoration (iterations {first + 1}-{last}) minimised the squared scaled "
                        f"infeasibility alone and stopped where it is stationary, at {reference.merit:.3g}")
        if self.model.engine.note is not None:  # why the flows were evaluated with numpy, CasADi allowed
            message += f"; {self.model.engine.note}"
            log_note(self.model.engine.note)
        t = self.model.node_times(reference.w)
        u, p, _ = self.model.split(reference.w)
        result = Result(
            t=t, x=reference.x, u=u.copy(), cost=reference.cost, status=status, message=message,
            iterations=len(history), history=history, simulation=simulation, solver=self.solver,
            solve_time=self.budget.elapsed(), solver_time=float(sum(h.solver_time for h in history)),
            final_time=self.model.final_time(reference.w),
            parameters=np.zeros(0) if p is None else p[0].copy(),
            problem=problem, defect=reference.linear.defect, kkt_residual=self._kkt, engine=self.model.engine.name,
            costates=None if self._costates is None else self._costates.copy(),
        )
        log_summary(result)
        return result


def _vector(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3g}" for v in values) + "]"


def _unpinned(curvature: Curvature, problem: Problem) -> Curvature:
    """``curvature`` without the rows and columns of the problem's pinned controls (``Problem.pinned_controls``: a
    stretch multiplies the dynamics, so its cross terms with the states are large, though it never moves)."""
    if problem.pinned_controls.size:
        columns = problem.n_x + problem.pinned_controls
        curvature.raw[:, columns, :] = 0.0
        curvature.raw[:, :, columns] = 0.0
    return curvature


def _row_count(rows: Any) -> int:
    """The number of elastic rows of ``rows`` (ElasticRows, or their multipliers), 0 for None."""
    if rows is None:
        return 0
    return int(np.size(rows)) if isinstance(rows, np.ndarray) else int(rows.value.size)


def _scaled_max(problem: Problem, defect: np.ndarray) -> float:
    return float(np.max(np.abs(defect / problem.x_scale)))


def _infeasibility(problem: Problem, reference: Reference) -> float:
    """The reference's infeasibility: its largest scaled dynamics defect or nonconvex constraint violation."""
    return max(_scaled_max(problem, reference.linear.defect), reference.violation)


def _stationary(predicted: list[float], window: int = STATIONARY_WINDOW) -> bool:
    """True when each of a restoration's last ``window`` accepted steps had its model of the squared
    infeasibility predict a reduction below ``STATIONARY_FALL`` of it: the Gauss-Newton model sees no way to
    reduce the infeasibility further within the trust region, although it is positive.  (Rejected steps between
    them do not count: at the alternating weights of a stationary point, Zermelo's crossing within T <= 4, every
    other step is rejected.)

    ``predicted`` holds, per accepted restoration step, the predicted reduction relative to the squared
    infeasibility after it."""
    return len(predicted) >= window and all(value <= STATIONARY_FALL for value in predicted[-window:])


def _infeasibility_stalled(trace: list[tuple[float, float]], tolerance: float, window: int = 10) -> bool:
    """True when each of the last ``window`` subproblems needed virtual control or buffers beyond
    ``tolerance`` and the reference's infeasibility (its largest scaled defect or violation) stayed above
    ``tolerance`` without halving over them: the constraints cannot be met.

    ``trace`` holds, per solved subproblem, what it needed and the infeasibility of the reference after it."""
    if len(trace) < window:
        return False
    recent = trace[-window:]
    now, then = recent[-1][1], recent[0][1]
    return all(needed > tolerance for needed, _ in recent) and now > tolerance and now > 0.5 * then


def _record(iteration: int, candidate: SubproblemSolution, merit: float, defect: float, violation: float,
            weight: float, rho: float, accepted: bool, kkt: float = math.nan) -> Iterate:
    solved = candidate.solved
    virtual = float(np.max(np.abs(candidate.virtual))) if solved else math.nan
    buffer = float(np.max(candidate.buffers, initial=0.0)) if solved else math.nan
    return Iterate(iteration=iteration, merit=merit, model_cost=candidate.cost,
                   virtual_control=virtual, defect=defect, step=candidate.step,
                   trust_weight=weight, rho=rho, accepted=accepted,
                   solver_time=candidate.solver_time, subproblem_status=candidate.status,
                   multiplier=candidate.multiplier, constraint_violation=violation, buffer=buffer, kkt=kkt)
