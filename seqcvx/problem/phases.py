"""Several phases solved as one problem: :class:`Phases`.

Each phase is a :class:`~seqcvx.Problem` with its own dynamics, states, controls, bounds, objective, constraints,
path constraints and duration (fixed, or free within its bounds).  They are stacked side by side on one
normalised time ``τ ∈ [0, 1]`` (the parallel form of a multi-phase transcription): phase ``i`` integrates its
dynamics dilated by its duration, ``dx_i/dτ = T_i f_i(x_i, u_i)``, each free duration a design parameter of the
stacked problem, so that one subproblem per iteration carries every phase (one block-structured program, one set of
penalties and one trust region).  A later phase starts free (its ``x0`` given as ``None`` where the link sets it) and
is tied to the end of the one before by its link: all states continuous by default, or any linear relation
``link(x_end, x_start) -> list of cvxpy constraints`` (a jump, a mass dropped).  The re-simulation verifies every
phase from its own start; :attr:`seqcvx.Result.phases` gives each phase's view in physical time, one after the
other.  A phase whose dynamics take the time (``time_varying``) sees its physical time, ``t = Σ_{j<i} T_j + τ T_i``.

**Grids of their own.**  Phases on the same grid (the same N and node fractions) share it.  Otherwise the stacked
grid is uniform with ``N = max N_i`` intervals and phase ``i`` takes its own ``N_i`` intervals, its fractions
``s^i``, on the first ``N_i`` of them: its dynamics are dilated further by a *stretch* ``σ_i`` (one more control of
the stacked problem, pinned by an equality on every interval to ``N (s^i_{k+1} - s^i_k)`` on the phase's intervals
and to 0 after them, where the phase's states stay at its end and its controls repeat its last one), so each
stacked interval is exactly one interval of each phase, or none.  Its objective, constraints and links see its own
``N_i + 1`` nodes and ``N_i`` controls.  Time-varying phases need the shared grid.
A phase's analytic ``jacobians`` and ``path_jacobians`` make the stacked problem's, block by block (the phases
without them differentiated by complex step).  In this version the phases take no design parameters or boundary
conditions of their own.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import ProblemDefinitionError
from .problem import Problem

__all__ = ["Phases", "stacked_problem"]

Link = Callable[[cp.Expression, cp.Expression], Sequence[cp.Constraint]]


class Phases:
    """A sequence of phases linked end to start, solved by :func:`seqcvx.solve` as one problem.

    Parameters
    ----------
    phases : sequence of Problem
        The phases in order, each with its dynamics, ``x0`` (the first phase's start; a later phase's ``x0`` is
        ``None`` where its link sets it, a number where it is fixed besides), grid, duration (``horizon``: fixed, or
        a pair for a free one), bounds, objective (called with the phase's ``X``, ``U`` and, for a free duration,
        ``T``) and constraints.  Each may have its own ``N`` and grid (see the module docstring).
    links : sequence of callable or None, optional
        One per junction (``len(phases) - 1``): ``None`` for continuity of every state (the phases on both sides
        then have the same states), or ``link(x_end, x_start) -> list of cvxpy constraints``, linear, on the last
        node of the phase before (a cvxpy vector of its ``n_x``) and the first node of the next.
    nonlinear_links : sequence of callable or None, optional
        One per junction, ``None`` or ``h(x_end, x_start) -> ndarray`` of equalities ``h = 0`` (numpy, complex-safe,
        not vectorised: ``x_end`` the last node of the phase before, ``x_start`` the first of the next), besides
        ``links``: a momentum kept through a change of mass, a state continuous up to a nonlinear map.  They become
        the stacked problem's boundary conditions (rows on its first and last nodes).
    name : str
        The name of the whole.

    Attributes
    ----------
    phases : tuple of Problem
        The phases.
    problem : Problem
        The stacked problem :func:`seqcvx.solve` solves (its ``phase_*`` attributes describe the stacking; its
        guess, built by :func:`seqcvx.solve` when none is given, is each phase's default controls and duration
        with its states simulated from where the phase before ends:
        :func:`seqcvx.transcription.phase_guess.phase_guess`).
    """

    def __init__(self, phases: Sequence[Problem], links: Sequence[Link | None] | None = None, *,
                 nonlinear_links: Sequence[Callable[..., Any] | None] | None = None, name: str = "phases") -> None:
        phases = tuple(phases)
        if not phases or not all(isinstance(phase, Problem) for phase in phases):
            raise ProblemDefinitionError(f"'phases' must be a non-empty sequence of seqcvx.Problem, got {phases!r}.")
        links = (None,) * (len(phases) - 1) if links is None else tuple(links)
        if len(links) != len(phases) - 1:
            raise ProblemDefinitionError(f"'links' must give one link per junction, {len(phases) - 1}, got "
                                         f"{len(links)}.")
        shared = _stretches(phases)[1] is None
        if any(phase.time_varying for phase in phases) and any(
                phase.jacobians is not None or phase.path_jacobians is not None for phase in phases):
            raise ProblemDefinitionError("analytic jacobians or path_jacobians in phases beside a time_varying one are "
                                         "not supported yet: leave them out (complex step, or CasADi's engine).")
        for i, phase in enumerate(phases):
            label = f"phase {i} ({phase.name!r})"
            if phase.time_varying and not shared:
                raise ProblemDefinitionError(f"{label} is time_varying: phases whose dynamics take the time need one "
                                             "grid for all (the same N and node fractions).")
            for what, present in (("design parameters (n_p)", phase.n_p), ("boundary_constraints", phase.n_h)):
                if present:
                    raise ProblemDefinitionError(f"{label} has {what}: not supported in a phase yet.")
        for i, link in enumerate(links):
            before, after = phases[i], phases[i + 1]
            if link is None and before.n_x != after.n_x:
                raise ProblemDefinitionError(
                    f"link {i} is continuity of every state, but phase {i} has {before.n_x} states and phase {i + 1} "
                    f"{after.n_x}: give a link(x_end, x_start) for phases of different states.")
            if link is not None and not callable(link):
                raise ProblemDefinitionError(f"link {i} must be None or callable as link(x_end, x_start), got "
                                             f"{link!r}.")
        nonlinear = (None,) * (len(phases) - 1) if nonlinear_links is None else tuple(nonlinear_links)
        if len(nonlinear) != len(phases) - 1 or not all(h is None or callable(h) for h in nonlinear):
            raise ProblemDefinitionError(f"'nonlinear_links' must give None or a callable h(x_end, x_start) per "
                                         f"junction, {len(phases) - 1}, got {nonlinear_links!r}.")
        self.phases, self.links, self.nonlinear_links, self.name = phases, links, nonlinear, str(name)
        self.problem = _stacked(phases, links, nonlinear, self.name)

    def with_grid(self, grid: Any) -> Phases:
        """The same phases, every one on the node fractions ``grid`` (:meth:`Problem.with_grid` of each).

        Parameters
        ----------
        grid : array_like, shape (M + 1,)
            Node fractions, ``0 = s_0 < ... < s_M = 1``.

        Returns
        -------
        Phases
            With the same links.
        """
        return Phases([phase.with_grid(grid) for phase in self.phases], self.links,
                      nonlinear_links=self.nonlinear_links, name=self.name)


def stacked_problem(problem: Problem | Phases) -> Problem:
    """The Problem that is solved and simulated: ``problem`` itself, or the stacked problem of phases.

    Parameters
    ----------
    problem : Problem or Phases
        A problem, or phases stacked into one (:attr:`Phases.problem`).

    Returns
    -------
    Problem
    """
    return problem.problem if isinstance(problem, Phases) else problem


def _labels(phases: tuple[Problem, ...]) -> list[str]:
    """A prefix per phase: its name where the names differ, ``phase<i>`` otherwise."""
    names = [phase.name for phase in phases]
    return names if len(set(names)) == len(names) else [f"phase{i}" for i in range(len(phases))]


def _stacked(phases: tuple[Problem, ...], links: tuple[Link | None, ...],
             nonlinear: tuple[Callable[..., Any] | None, ...], name: str) -> Problem:
    """The phases side by side on ``τ ∈ [0, 1]``, free durations as parameters (see the module docstring)."""
    x_at = np.cumsum([0] + [phase.n_x for phase in phases])
    u_at = np.cumsum([0] + [phase.n_u for phase in phases])
    free = [phase.free_final_time for phase in phases]
    duration_index = np.cumsum(free) - 1  # the parameter of each free duration
    fixed = np.array([np.nan if f else float(phase.horizon) for f, phase in zip(free, phases, strict=True)])
    n_p = int(sum(free))
    states = [slice(int(a), int(b)) for a, b in zip(x_at[:-1], x_at[1:], strict=True)]
    controls = [slice(int(a), int(b)) for a, b in zip(u_at[:-1], u_at[1:], strict=True)]
    N, stretches = _stretches(phases)
    stretched = stretches is not None
    stretch_at = int(u_at[-1])  # the stretch controls, one per phase, after every phase's own
    ends = [phase.N if stretched else N for phase in phases]  # each phase's last node in the stacked grid

    def durations(p: Any, i: int) -> Any:
        return p[:, duration_index[i]] if free[i] else fixed[i]

    timed = any(phase.time_varying for phase in phases)

    def own(i: int, phase: Problem, function: Callable[..., Any], tau: Any, x: np.ndarray, u: np.ndarray,
            p: tuple[np.ndarray, ...]) -> np.ndarray:
        """A phase's function on its own states and controls, with its physical time ``start_i + τ T_i`` first
        where it takes the time."""
        arguments = (x[:, states[i]], u[:, controls[i]])
        if not phase.time_varying:
            return np.asarray(function(*arguments))
        start = sum((durations(p[0], j) if p else fixed[j]) for j in range(i))
        return np.asarray(function(start + tau * (durations(p[0], i) if p else fixed[i]), *arguments))

    def split(arguments: tuple[Any, ...]) -> tuple[Any, np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        return (arguments[0], *arguments[1:3], arguments[3:]) if timed else (None, *arguments[:2], arguments[2:])

    def dynamics(*arguments: np.ndarray) -> np.ndarray:
        tau, x, u, p = split(arguments)
        parts = []
        for i, phase in enumerate(phases):
            T = durations(p[0], i) if p else fixed[i]
            rate = own(i, phase, phase.dynamics, tau, x, u, p)
            if stretched:
                rate = rate * stretch(u, i)[:, None]
            parts.append(rate * (T[:, None] if free[i] else T))
        return np.concatenate(parts, axis=1)

    def stretch(u: np.ndarray, i: int) -> Any:
        return u[:, stretch_at + i] if stretched else 1.0

    def jacobians(x: np.ndarray, u: np.ndarray, *p: np.ndarray) -> tuple[np.ndarray, ...]:
        """Block by block: each phase's own (``jacobians``, or complex step of its dynamics), dilated."""
        K, n = x.shape[0], int(x_at[-1])
        A, B = np.zeros((K, n, n)), np.zeros((K, n, u.shape[1]))
        C = np.zeros((K, n, n_p))
        for i, phase in enumerate(phases):
            rate, A_i, B_i = phase.f_and_jac(x[:, states[i]], u[:, controls[i]], checked=False)
            T = durations(p[0], i) if p else fixed[i]
            factor = np.broadcast_to(T * stretch(u, i), (K,))[:, None, None]
            A[:, states[i], states[i]] = factor * A_i
            B[:, states[i], controls[i]] = factor * B_i
            if stretched:
                B[:, states[i], stretch_at + i] = np.broadcast_to(T, (K,))[:, None] * rate
            if free[i]:
                C[:, states[i], duration_index[i]] = np.broadcast_to(stretch(u, i), (K,))[:, None] * rate
        return (A, B, C) if n_p else (A, B)

    with_paths = [i for i, phase in enumerate(phases) if phase.n_g]
    g_at = np.cumsum([0] + [phases[i].n_g for i in with_paths])

    def path_jacobians(x: np.ndarray, u: np.ndarray, *p: np.ndarray) -> tuple[np.ndarray, ...]:
        """Block by block: each phase's own (``path_jacobians``, or complex step); the durations do not enter."""
        K = x.shape[0]
        G_x, G_u = np.zeros((K, int(g_at[-1]), x.shape[1])), np.zeros((K, int(g_at[-1]), u.shape[1]))
        for row, i in enumerate(with_paths):
            rows = slice(int(g_at[row]), int(g_at[row + 1]))
            G_x[:, rows, states[i]], G_u[:, rows, controls[i]] = phases[i].path_jac(
                x[:, states[i]], u[:, controls[i]], checked=False)
        return (G_x, G_u, np.zeros((K, int(g_at[-1]), n_p))) if n_p else (G_x, G_u)

    def path(*arguments: np.ndarray) -> np.ndarray:
        tau, x, u, p = split(arguments)
        return np.concatenate([own(i, phases[i], phases[i].path_constraints, tau, x, u, p) for i in with_paths],
                              axis=1)

    def arguments(i: int, X: Any, U: Any, P: Any) -> tuple[Any, ...]:
        return (X[: ends[i] + 1, states[i]], U[: ends[i], controls[i]]) + ((P[duration_index[i]],) if free[i] else ())

    def objective(X: Any, U: Any, *P: Any) -> Any:
        return sum(phase.objective(*arguments(i, X, U, P[0] if P else None)) for i, phase in enumerate(phases))

    def constraints(X: Any, U: Any, *P: Any) -> list[Any]:
        found: list[Any] = []
        for i, phase in enumerate(phases):
            if phase.constraints is not None:
                found.extend(phase.constraints(*arguments(i, X, U, P[0] if P else None)))
        for i, link in enumerate(links):
            end, start = X[ends[i], states[i]], X[0, states[i + 1]]
            found.extend([start == end] if link is None else list(link(end, start)))
        if stretched:  # each stretch pinned; after its own intervals a phase repeats its last control
            for i, phase in enumerate(phases):
                found.append(U[:, stretch_at + i] == stretches[i])
                found.extend(U[k, controls[i]] == U[phase.N - 1, controls[i]] for k in range(phase.N, N))
        return found

    def joined(values: Sequence[Any]) -> np.ndarray:
        return np.concatenate([np.atleast_1d(np.asarray(v, dtype=float)) for v in values])

    junctions = [i for i, h in enumerate(nonlinear) if h is not None]

    def boundary(x0: np.ndarray, xN: np.ndarray, *rest: Any) -> np.ndarray:
        return np.concatenate([np.atleast_1d(nonlinear[i](xN[states[i]], x0[states[i + 1]])) for i in junctions])

    labels = _labels(phases)
    x0 = [None if phase.free_start[j] else float(phase.x0[j]) for phase in phases for j in range(phase.n_x)]
    widest = [] if not stretched else [float(np.max(stretch)) for stretch in stretches]
    stacked = Problem(
        dynamics, x0, n_u=stretch_at + len(widest), horizon=1.0, N=N, grid=None if stretched else phases[0].grid,
        objective=objective, constraints=constraints,
        jacobians=jacobians if any(phase.jacobians is not None for phase in phases) else None,
        path_jacobians=path_jacobians if any(phases[i].path_jacobians is not None for i in with_paths) else None,
        x_bounds=(joined([ph.x_bounds[0] for ph in phases]), joined([ph.x_bounds[1] for ph in phases])),
        u_bounds=(joined([ph.u_bounds[0] for ph in phases] + [np.zeros(len(widest))]),
                  joined([ph.u_bounds[1] for ph in phases] + [widest])),
        x_scale=joined([ph.x_scale for ph in phases]), u_scale=joined([ph.u_scale for ph in phases] + [widest]),
        substeps=max(phase.substeps for phase in phases),
        path_constraints=path if with_paths else None,
        path_names=[f"{labels[i]}.{n}" for i in with_paths for n in phases[i].path_names] if with_paths else None,
        path_scale=joined([phases[i].path_scale for i in with_paths]) if with_paths else None,
        between_nodes=any(phase.between_nodes for phase in phases), n_p=n_p,
        p_bounds=(joined([ph.final_time_bounds[0] for ph, f in zip(phases, free, strict=True) if f]),
                  joined([ph.final_time_bounds[1] for ph, f in zip(phases, free, strict=True) if f]))
        if n_p else None,
        p_scale=joined([ph.final_time_scale for ph, f in zip(phases, free, strict=True) if f]) if n_p else None,
        state_names=[f"{labels[i]}.{n}" for i, ph in enumerate(phases) for n in ph.state_names],
        control_names=[f"{labels[i]}.{n}" for i, ph in enumerate(phases) for n in ph.control_names]
        + [f"{labels[i]}.stretch" for i in range(len(widest))],
        parameter_names=[f"{labels[i]}.T" for i, f in enumerate(free) if f],
        state_units=[u for ph in phases for u in ph.state_units],
        control_units=[u for ph in phases for u in ph.control_units] + [""] * len(widest),
        parameter_units=["s"] * n_p, name=name,
        boundary_constraints=boundary if junctions else None, time_varying=timed)
    stacked.scales_given = tuple(any(phase.scales_given[k] for phase in phases) for k in range(3))
    stacked.phase_names = tuple(labels)
    stacked.phase_states = x_at
    stacked.phase_controls = u_at
    stacked.phase_durations = fixed
    stacked.phase_duration_index = np.where(free, duration_index, -1)
    stacked.phase_intervals = np.array(ends)
    # each phase's node fractions on the stacked nodes (1 after its own end)
    stacked.phase_fractions = np.stack([np.concatenate([phase.grid, np.ones(N - phase.N)]) if stretched
                                        else stacked.grid for phase in phases])
    stacked.phase_stretches = None if not stretched else np.stack(stretches)
    stacked.pinned_controls = np.arange(stretch_at, stretch_at + len(widest))
    return stacked


def _stretches(phases: tuple[Problem, ...]) -> tuple[int, list[np.ndarray] | None]:
    """The stacked N and, for phases on grids of their own, each phase's stretch on every stacked interval
    (``N Δs^i_k`` on its own intervals, 0 after them); None when they share one grid."""
    if all(phase.N == phases[0].N and np.array_equal(phase.grid, phases[0].grid) for phase in phases):
        return phases[0].N, None
    N = max(phase.N for phase in phases)
    return N, [np.concatenate([N * np.diff(phase.grid), np.zeros(N - phase.N)]) for phase in phases]
