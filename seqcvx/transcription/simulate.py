"""Independent nonlinear re-simulation of ZOH controls, and the constraints it reveals between nodes."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import ProblemDefinitionError
from ..evaluation.engine import EngineChoice, check_engine
from ..problem.clock import with_clock
from ..problem.phases import Phases, stacked_problem
from ..problem.problem import Problem
from .discretize import interval_note
from .flow_model import FlowModel
from .shooting import node_states, shooting_simulation

__all__ = ["Simulation", "simulate", "without_clock", "check_problem", "check_controls", "check_parameters",
           "check_final_time", "SIMULATION_METHODS"]

#: The ways :func:`simulate` can integrate.
SIMULATION_METHODS = ("shooting", "sequential")


@dataclass(frozen=True)
class Simulation:
    """A nonlinear re-simulation of piecewise-constant controls.

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        Node times [s].
    x : ndarray, shape (N + 1, n_x)
        Simulated states at the nodes.
    u : ndarray, shape (N, n_u)
        The controls that were simulated.
    t_fine : ndarray, shape (N * samples + 1,)
        A fine time grid, ``samples`` points per interval [s].
    x_fine : ndarray, shape (N * samples + 1, n_x)
        Simulated states on ``t_fine`` (dense output between nodes).
    node_error : ndarray, shape (N + 1, n_x) or None
        ``x - x_nodes`` where nodes were given, else None.
    terminal_error : ndarray, shape (n_x,)
        ``x[-1] - x_nodes[-1]``; zeros when no nodes were given.
    max_node_error : float
        Largest ``|node_error| / x_scale`` over nodes and states (0 without nodes).
    bound_violation : ndarray, shape (n_x,)
        Largest violation of ``x_bounds`` on the fine grid, per state (0 = none).
    bound_violation_time : ndarray, shape (n_x,)
        Time of each largest violation [s] (NaN where there is none).
    path_violation : ndarray, shape (n_g,)
        Largest value of each path constraint above 0 on the fine grid and at the nodes (with
        the control of the interval before and after each node), 0 where it holds.
    path_violation_time : ndarray, shape (n_g,)
        Time of each largest path violation [s] (NaN where there is none).
    final_time : float
        The final time simulated [s].
    parameters : ndarray, shape (n_p,)
        The static parameters simulated.
    node_bound_violation : ndarray, shape (n_x,) or None
        Largest violation of ``x_bounds`` at the nodes alone: those of ``x_nodes`` where they were
        given (a solution's nodes), else the simulated ones (None in a result saved before it existed).
    node_bound_violation_time : ndarray, shape (n_x,) or None
        Time of each [s] (NaN where there is none).
    node_path_violation : ndarray, shape (n_g,) or None
        Largest value above 0 of each path constraint at the N + 1 points where it is imposed: every
        node of ``x_nodes`` (else the simulated ones) with the control of the interval that starts there,
        the last node with the last control.
    node_path_violation_time : ndarray, shape (n_g,) or None
        Time of each [s] (NaN where there is none).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    t_fine: np.ndarray
    x_fine: np.ndarray
    node_error: np.ndarray | None
    terminal_error: np.ndarray
    max_node_error: float
    bound_violation: np.ndarray
    bound_violation_time: np.ndarray
    path_violation: np.ndarray
    path_violation_time: np.ndarray
    final_time: float
    parameters: np.ndarray
    node_bound_violation: np.ndarray | None = None
    node_bound_violation_time: np.ndarray | None = None
    node_path_violation: np.ndarray | None = None
    node_path_violation_time: np.ndarray | None = None

    @property
    def samples(self) -> int:
        """Points per interval on the fine grid."""
        return (self.t_fine.size - 1) // self.u.shape[0]


def check_problem(problem: Any, name: str = "problem", *, returned: bool = False) -> Problem:
    """Require a :class:`~seqcvx.Problem`: something with dynamics to simulate and an objective to solve.

    Parameters
    ----------
    problem : any
        The object passed as a problem.
    name : str
        Name of the argument (or, with ``returned``, of the function that made ``problem``), used in the error
        message.
    returned : bool
        Say "``name`` must return a seqcvx.Problem" instead of "``name`` must be a seqcvx.Problem".

    Returns
    -------
    Problem
        ``problem`` itself.

    Raises
    ------
    TypeError
        If ``problem`` is not a Problem; the message is the one its class's ``not_a_problem()`` gives where it
        has one (a :class:`~seqcvx.results.saved_problem.SavedProblem` says that it holds data, not code, and
        what to do instead).
    """
    if isinstance(problem, Problem):
        return problem
    explain = getattr(type(problem), "not_a_problem", None)
    reason = f": {explain(problem)}" if callable(explain) else ""
    raise TypeError(f"'{name}' must {'return' if returned else 'be'} a seqcvx.Problem, got "
                    f"{type(problem).__name__}{reason}")


def check_controls(problem: Problem, u: Any, name: str = "u") -> np.ndarray:
    """Validate controls for ``problem``.

    Parameters
    ----------
    problem : Problem
        Supplies N and n_u.
    u : array_like, shape (N, n_u)
        Controls; with one control, shape ``(N,)`` is accepted too.
    name : str
        Name of the argument, used in the error message.

    Returns
    -------
    ndarray, shape (N, n_u)
        ``u`` as a float array.

    Raises
    ------
    ProblemDefinitionError
        If ``u`` has another shape or a non-finite entry.
    """
    u = np.asarray(u, dtype=float)
    if problem.n_u == 1 and u.shape == (problem.N,):
        u = u[:, None]
    if u.shape != (problem.N, problem.n_u):
        raise ProblemDefinitionError(f"'{name}' must have shape ({problem.N}, {problem.n_u}), got {u.shape}.")
    if not np.all(np.isfinite(u)):
        raise ProblemDefinitionError(f"'{name}' must be finite.")
    return u


def check_parameters(problem: Problem, parameters: Any, name: str = "parameters", *,
                     within_bounds: bool = False) -> np.ndarray:
    """Validate static parameters for ``problem`` (its defaults when None).

    Parameters
    ----------
    problem : Problem
        Supplies n_p, the defaults and the parameter bounds.
    parameters : array_like, shape (n_p,), or None
        The parameters to check; None: the middle of their bounds.
    name : str
        Name of the argument, used in the error message.
    within_bounds : bool
        Also require ``p_bounds`` to hold.

    Returns
    -------
    ndarray, shape (n_p,)
    """
    if parameters is None:
        return problem.default_parameters()
    try:
        p = np.asarray(parameters, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ProblemDefinitionError(f"'{name}' must be {problem.n_p} numbers, got {parameters!r}.") from None
    if p.shape != (problem.n_p,):
        raise ProblemDefinitionError(f"'{name}' must have shape ({problem.n_p},), got {p.shape}.")
    if not np.all(np.isfinite(p)):
        raise ProblemDefinitionError(f"'{name}' must be finite.")
    lower, upper = problem.p_bounds
    outside = np.flatnonzero((p < lower) | (p > upper))
    if within_bounds and outside.size:
        j = outside[0]
        raise ProblemDefinitionError(
            f"'{name}' violates 'p_bounds' at parameter {j} ({problem.parameter_names[j]!r}): {p[j]} is outside "
            f"[{lower[j]}, {upper[j]}].")
    return p


def check_final_time(problem: Problem, final_time: Any, name: str = "final_time", *,
                     within_bounds: bool = False) -> float:
    """Validate a final time for ``problem``: its fixed horizon, or a free one (by default the middle).

    Parameters
    ----------
    problem : Problem
        Supplies the horizon or the final time's bounds.
    final_time : float or None
        The final time to check [s]; None: the fixed horizon, or the middle of the free one's bounds.
    name : str
        Name of the argument, used in the error message.
    within_bounds : bool
        Also require ``T_min <= final_time <= T_max``.

    Returns
    -------
    float
    """
    if final_time is None:
        return problem.default_final_time()
    try:
        T = float(final_time)
    except (TypeError, ValueError):
        raise ProblemDefinitionError(f"'{name}' must be a number of seconds, got {final_time!r}.") from None
    if not (math.isfinite(T) and T > 0):
        raise ProblemDefinitionError(f"'{name}' must be finite and positive, got {T}.")
    low, high = problem.final_time_bounds
    if not problem.free_final_time and T != low:
        raise ProblemDefinitionError(f"'{name}' must be the fixed horizon {low} s, got {T}.")
    if within_bounds and not low <= T <= high:
        raise ProblemDefinitionError(f"'{name}' must lie in the horizon [{low}, {high}] s, got {T}.")
    return T


def simulate(
    problem: Problem | Phases,
    u: Any,
    *,
    x_nodes: np.ndarray | None = None,
    final_time: float | None = None,
    parameters: Any = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    samples: int = 10,
    method: str = "shooting",
    engine: EngineChoice = "numpy",
    node_jacobians: np.ndarray | None = None,
) -> Simulation:
    """Re-simulate the nonlinear dynamics from ``x0`` under ZOH controls.

    Each interval is integrated separately with DOP853, so the control
    discontinuities at the nodes cost no accuracy.  By default all intervals are
    integrated at once and joined by Newton shooting (:mod:`seqcvx.transcription.shooting`),
    starting from ``x_nodes``; where that does not reach the tolerance, and with
    ``method="sequential"``, each interval is integrated in turn by ``solve_ivp``
    (DOP853, adaptive steps, dense output for the states between nodes).  The state
    bounds and path constraints are then checked on the fine grid.

    Parameters
    ----------
    problem : Problem or Phases
        Supplies the dynamics, ``x0``, the grid, the scales and the state bounds (phases: their stacked problem,
        ``u`` of shape (N, Σ n_u), then the stretches of phases on grids of their own, the free durations its
        ``parameters``).
    u : array_like, shape (N, n_u)
        Controls, ``u[k]`` held on ``[t_k, t_{k+1})``.
    x_nodes : ndarray, shape (N + 1, n_x), optional
        Node states to compare against (for example a solution's ``x``); the free components of ``x0``
        (``problem.free_start``) start at ``x_nodes[0]``, else at their guess ``problem.x0``.
    final_time : float, optional
        The final time [s] when it is free (by default the middle of its bounds).
    parameters : array_like, shape (n_p,), optional
        The static parameters (by default the middle of their bounds).
    rtol : float
        Relative tolerance per interval.
    atol : float
        Absolute tolerance per interval, in scaled units (multiplied by ``x_scale``).
    samples : int
        Points per interval on the fine grid used for between-node checks.
    method : {"shooting", "sequential"}
        Batched Newton shooting (falling back to ``"sequential"``), or ``solve_ivp``
        interval by interval.
    engine : {"numpy", "auto", "casadi"}
        What evaluates the Jacobians of the transcription's flow that steer Newton shooting (see
        :func:`~seqcvx.solve`'s ``engine``).  They only steer it: the states come from DOP853 on ``dynamics``
        whichever engine, to the same tolerances.  ``solve`` passes its own, already built (the numpy engine's
        complex step at every Runge-Kutta stage took 6 ms of the minimum-time double integrator's 26 ms solve).
    node_jacobians : ndarray, shape (N, n_x, n_x), optional
        The Jacobians ``∂Φ_k/∂x_k`` of the transcription's flow about ``x_nodes``, if known (``solve`` passes those
        of its last linearisation): they steer Newton shooting's first correction in place of a linearisation
        computed here (a 40-state chain's: 69 ms of a 228 ms re-simulation).  Steering only, as ``engine``'s; not
        used for a time-varying problem (whose clock adds a state).

    Returns
    -------
    Simulation

    Raises
    ------
    TypeError
        If ``problem`` is not a :class:`~seqcvx.Problem` (e.g. the data of one read back with
        :func:`~seqcvx.load_result`; see :func:`check_problem`).
    ProblemDefinitionError
        For controls, parameters, a final time, node states or options that do not fit ``problem``.
    """
    problem = stacked_problem(problem)  # phases: controls (N, Σ n_u), their free durations the parameters
    check_problem(problem)
    if getattr(problem, "time_varying", False):  # the same problem with a clock state, seen without it
        T = check_final_time(problem, final_time)
        clocked = simulate(problem.clocked, u, final_time=final_time, parameters=parameters, rtol=rtol, atol=atol,
                           samples=samples, method=method, engine=engine,
                           x_nodes=None if x_nodes is None else with_clock(_nodes(problem, x_nodes),
                                                                           problem.node_times(T)))
        return without_clock(clocked, problem.n_x)
    u = check_controls(problem, u)
    p = check_parameters(problem, parameters)
    T = check_final_time(problem, final_time)
    if node_jacobians is not None:
        if x_nodes is None:
            raise ProblemDefinitionError("'node_jacobians' are the flow's Jacobians about 'x_nodes': give both.")
        node_jacobians = np.asarray(node_jacobians, dtype=float)
        if node_jacobians.shape != (problem.N, problem.n_x, problem.n_x):
            raise ProblemDefinitionError(f"'node_jacobians' must have shape ({problem.N}, {problem.n_x}, "
                                         f"{problem.n_x}), got {node_jacobians.shape}.")
    if x_nodes is not None:
        x_nodes = _nodes(problem, x_nodes)
        if problem.free_start.any():  # the free components of x0 start where the nodes do
            problem = problem.with_initial_state(x_nodes[0])
    if method not in SIMULATION_METHODS:
        raise ProblemDefinitionError(f"'method' must be one of {SIMULATION_METHODS}, got {method!r}.")
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise ProblemDefinitionError(f"'samples' must be an integer >= 1, got {samples!r}.")
    check_engine(engine)
    model = FlowModel(problem, engine)
    w = model.controls(u, p, T)
    t = problem.node_times(T)
    shot = None
    if method == "shooting":
        guess = node_states(model, w)[0] if x_nodes is None else x_nodes
        try:
            shot = shooting_simulation(model, w, guess, rtol=rtol, atol=atol, samples=samples,
                                       jacobians=node_jacobians)
        except Exception:  # noqa: BLE001 - the interval-by-interval path reports the user's error precisely
            shot = None
    if shot is None:
        x, x_fine = _interval_by_interval(model, w, rtol, atol, samples)
    else:
        x, fine = shot
        x_fine = np.concatenate([x[:1], fine.transpose(1, 0, 2).reshape(-1, problem.n_x)])
    if problem.uniform_grid:
        offsets = (np.arange(1, samples + 1) * (T / (problem.N * samples)))[None, :]
    else:
        offsets = np.diff(t)[:, None] * (np.arange(1, samples + 1) / samples)[None, :]
    t_fine = np.concatenate([t[:1], (t[:-1, None] + offsets).ravel()])
    bound, bound_time = _bound_violation(problem, t_fine, x_fine)
    path, path_time = _path_violation(problem, u, p, t, x, t_fine, x_fine)
    nodes = x if x_nodes is None else x_nodes
    node_bound, node_bound_time = _bound_violation(problem, t, nodes)
    node_path, node_path_time = _node_path_violation(problem, u, p, t, nodes)
    if x_nodes is None:
        node_error, terminal, worst = None, np.zeros(problem.n_x), 0.0
    else:
        node_error = x - x_nodes
        terminal = node_error[-1]
        worst = float(np.max(np.abs(node_error) / problem.x_scale))
    return Simulation(t=t, x=x, u=u, t_fine=t_fine, x_fine=x_fine, node_error=node_error, terminal_error=terminal,
                      max_node_error=worst, bound_violation=bound, bound_violation_time=bound_time,
                      path_violation=path, path_violation_time=path_time, final_time=T, parameters=p,
                      node_bound_violation=node_bound, node_bound_violation_time=node_bound_time,
                      node_path_violation=node_path, node_path_violation_time=node_path_time)


def _nodes(problem: Problem, x_nodes: Any) -> np.ndarray:
    """``x_nodes`` as a float array of the problem's shape (N + 1, n_x)."""
    x_nodes = np.asarray(x_nodes, dtype=float)
    if x_nodes.shape != (problem.N + 1, problem.n_x):
        raise ProblemDefinitionError(
            f"'x_nodes' must have shape ({problem.N + 1}, {problem.n_x}), got {x_nodes.shape}.")
    return x_nodes


def without_clock(simulation: Simulation, n_x: int) -> Simulation:
    """A re-simulation of a clocked problem (:mod:`seqcvx.problem.clock`) as one of the user's ``n_x`` states.

    Parameters
    ----------
    simulation : Simulation
        Of the clocked problem: ``n_x + 1`` states, the clock last.
    n_x : int
        The user's states.

    Returns
    -------
    Simulation
        Every per-state array without the clock (its node error is in ``max_node_error`` still: 0 to rounding).
    """
    def cut(values: np.ndarray | None) -> np.ndarray | None:
        return None if values is None else values[..., :n_x]

    return replace(simulation, x=cut(simulation.x), x_fine=cut(simulation.x_fine),
                   node_error=cut(simulation.node_error), terminal_error=cut(simulation.terminal_error),
                   bound_violation=cut(simulation.bound_violation),
                   bound_violation_time=cut(simulation.bound_violation_time),
                   node_bound_violation=cut(simulation.node_bound_violation),
                   node_bound_violation_time=cut(simulation.node_bound_violation_time))


def _worst(violation: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per column of ``violation`` (M, n): its largest positive value (0 if none) and that row's time."""
    if violation.shape[0] == 0:
        return np.zeros(violation.shape[1]), np.full(violation.shape[1], np.nan)
    where = np.argmax(violation, axis=0)
    largest = violation[where, np.arange(violation.shape[1])].clip(min=0.0)
    return largest, np.where(largest > 0, times[where], np.nan)


def _bound_violation(problem: Problem, times: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The largest violation of each state's bounds over ``states`` (one row per time), and its time."""
    lower, upper = problem.x_bounds
    return _worst(np.fmax(lower - states, states - upper), times)


def _node_path_violation(problem: Problem, u: np.ndarray, p: np.ndarray, t: np.ndarray,
                         x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The largest value above 0 of each path constraint at the N + 1 points where it is imposed (every
    node with the control of the interval that starts there, the last with the last control), and its time."""
    if not problem.n_g:
        return np.zeros(0), np.zeros(0)
    controls = np.concatenate([u, u[-1:]])
    return _worst(problem.path(x, controls, np.tile(p, (x.shape[0], 1))), t)


def _path_violation(problem: Problem, u: np.ndarray, p: np.ndarray, t: np.ndarray, x: np.ndarray,
                    t_fine: np.ndarray, x_fine: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The largest value above 0 of each path constraint on the fine grid (each point with its
    interval's control) and at the nodes with the control of the interval that starts there."""
    if not problem.n_g:
        return np.zeros(0), np.zeros(0)
    N = problem.N
    samples = (t_fine.size - 1) // N
    interval = np.concatenate([[0], np.repeat(np.arange(N), samples)])
    states = np.concatenate([x_fine, x[:-1]])
    controls = np.concatenate([u[interval], u])
    g = problem.path(states, controls, np.tile(p, (states.shape[0], 1)))
    return _worst(g, np.concatenate([t_fine, t[:-1]]))


def _interval_by_interval(model: FlowModel, w: np.ndarray, rtol: float, atol: float,
                          samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Node states (N + 1, n_x) and the states at ``samples`` equal steps of every interval, from
    one ``solve_ivp`` call per interval (in the model's own time)."""
    x = np.empty((model.N + 1, model.n_x))
    x[0] = model.x0
    atol_scaled = atol * model.x_scale
    x_fine = [x[:1]]
    for k in range(model.N):
        wk, dt = w[k : k + 1], float(model.lengths[k])
        try:
            sol = solve_ivp(lambda _, y, wk=wk: model.f(y[None, :], wk, checked=False)[0],
                            (0.0, dt), x[k], method="DOP853", rtol=rtol, atol=atol_scaled,
                            t_eval=np.linspace(0.0, dt, samples + 1), first_step=dt)
        except Exception as exc:
            exc.add_note(interval_note(model, k, x[k], w))
            raise
        if not sol.success or not np.all(np.isfinite(sol.y)):
            raise RuntimeError(f"re-simulation failed on interval {k} (t = {model.node_times(w)[k]:.6g} s): "
                               f"{sol.message}")
        x[k + 1] = sol.y[:, -1]
        x_fine.append(sol.y[:, 1:].T)
    return x, np.concatenate(x_fine)
