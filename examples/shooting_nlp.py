"""A generic multiple-shooting NLP in CasADi, solved by IPOPT, and an independent dense re-simulation.

The transcription is seqcvx's (see ``/work/notes/specs_issue9.md`` and the README):
``N`` uniform zero-order-hold intervals, node states ``x_0 .. x_N`` and controls
``u_0 .. u_{N-1}`` as variables, ``x_{k+1} = Phi(x_k, u_k, p, T)`` as equality
constraints where ``Phi`` is ``substeps`` classical RK4 steps of length
``T / N / substeps``.  A free final time ``T`` and static parameters ``p`` are
extra decision variables.  CasADi's fastest idiom: ONE SX flow function
``F(x, u, p, T)`` mapped over the intervals with ``F.map(N)`` inside an MX graph,
``nlpsol`` with IPOPT and its exact Hessian, no ``expand``.

:class:`ShootingProblem` describes a problem, :func:`solve_shooting` solves it,
:func:`constraint_violations` measures what the solution violates (at the nodes
and at the RK4 substep states), :func:`dense_resimulation` integrates its controls
again with DOP853 (not the RK4 flow) on a dense grid.

Import with ``examples/`` on ``sys.path``; needs casadi.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["ShootingProblem", "ShootingSolution", "DenseSimulation", "default_substeps", "shooting_flow",
           "solve_shooting", "constraint_violations", "dense_resimulation"]

#: RK4 steps over the whole horizon by default (seqcvx's ``2 * ceil(400 / N)`` per interval).
RK_STEPS_PER_HORIZON = 800


def default_substeps(N: int) -> int:
    """seqcvx's default RK4 steps per interval, ``max(2, 2 * ceil(400 / N))``.

    Parameters
    ----------
    N : int
        Number of intervals.

    Returns
    -------
    int
    """
    return max(2, 2 * math.ceil(RK_STEPS_PER_HORIZON / (2 * N)))


def _bounds(value: Any, size: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)`` as float vectors of length ``size`` (None: unbounded)."""
    if value is None:
        return np.full(size, -np.inf), np.full(size, np.inf)
    try:
        lower, upper = (np.asarray(v, dtype=float).reshape(-1) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"'{name}' must be a pair (lower, upper) of length-{size} vectors, got {value!r}.") from None
    if lower.shape != (size,) or upper.shape != (size,) or np.any(lower > upper):
        raise ValueError(f"'{name}' must be a pair (lower, upper) of length-{size} vectors with lower <= upper, "
                         f"got {value!r}.")
    return lower, upper


@dataclass(frozen=True)
class ShootingProblem:
    """An optimal-control problem on seqcvx's transcription, described for :func:`solve_shooting`.

    Symbolic callables receive CasADi expressions: ``dynamics`` and ``path`` the
    column vectors of one point (SX), ``objective``, ``equalities`` and
    ``inequalities`` the whole trajectory (MX): ``X`` of shape ``(n_x, N + 1)``,
    ``U`` of shape ``(n_u, N)``, ``T`` the final time (a float when fixed) and
    ``P`` the parameters, shape ``(n_p, 1)``.

    Attributes
    ----------
    name : str
        Label.
    x0 : ndarray, shape (n_x,)
        Fixed initial state.
    n_u : int
        Number of controls.
    N : int
        Number of ZOH intervals.
    horizon : float or tuple of float
        Fixed final time T, or ``(T_min, T_max)`` for a free final time.
    dynamics : callable
        ``f(x, u, p) -> dx/dt`` in physical time, each a column vector.
    objective : callable
        ``objective(X, U, T, P) -> scalar`` to minimise.
    n_p : int
        Number of static parameters.
    substeps : int or None
        RK4 steps per interval, even and >= 2; None: :func:`default_substeps`.
    terminal : dict of int to float
        Fixed final states ``{index: value}`` (bounds on the last node).
    equalities : callable or None
        ``equalities(X, U, T, P) -> list`` of expressions constrained to 0.
    inequalities : callable or None
        ``inequalities(X, U, T, P) -> list`` of expressions constrained to ``<= 0``.
    path : callable or None
        ``g(x, u, p) -> (n_g, 1)``, constrained to ``<= 0`` at the N + 1 points
        ``(x_k, u_k)``, k = 0..N-1, and ``(x_N, u_{N-1})``.  Points where ``g``
        does not depend on a decision variable are not imposed twice: without
        ``x`` the last point repeats interval N - 1 and is dropped; without ``u``
        the first point is the constant ``g(x0)`` and is checked instead.
    path_names : tuple of str
        One name per component of ``g``.
    between_nodes : bool
        Also impose the finite state bounds and ``path`` at the RK4 substep states
        inside every interval (after steps 1 .. substeps - 1, with ``u_k``).
    x_bounds, u_bounds, p_bounds : tuple of array_like or None
        ``(lower, upper)``; state bounds hold at nodes 1..N, control bounds on every interval.
    u_guess : array_like, shape (N, n_u), or None
        Initial controls (None: zeros).  The node states of the guess are the RK4 rollout from ``x0``
        unless ``x_guess`` gives them.
    p_guess : array_like, shape (n_p,), or None
        Initial parameters (None: zeros).
    T_guess : float or None
        Initial final time (None: the fixed horizon; required when it is free).
    x_guess : array_like, shape (N + 1, n_x), or None
        Initial node states (None: the rollout of ``u_guess``); its first row must be ``x0``.
    """

    name: str
    x0: np.ndarray
    n_u: int
    N: int
    horizon: float | tuple[float, float]
    dynamics: Callable[[Any, Any, Any], Any]
    objective: Callable[[Any, Any, Any, Any], Any]
    n_p: int = 0
    substeps: int | None = None
    terminal: Mapping[int, float] = field(default_factory=dict)
    equalities: Callable[[Any, Any, Any, Any], list[Any]] | None = None
    inequalities: Callable[[Any, Any, Any, Any], list[Any]] | None = None
    path: Callable[[Any, Any, Any], Any] | None = None
    path_names: tuple[str, ...] = ()
    between_nodes: bool = False
    x_bounds: tuple[Any, Any] | None = None
    u_bounds: tuple[Any, Any] | None = None
    p_bounds: tuple[Any, Any] | None = None
    u_guess: Any = None
    p_guess: Any = None
    T_guess: float | None = None
    x_guess: Any = None

    def __post_init__(self) -> None:
        def store(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        x0 = np.asarray(self.x0, dtype=float).reshape(-1)
        if x0.size == 0 or np.any(np.isinf(x0)):
            raise ValueError(f"'x0' must be a non-empty vector of finite numbers and NaN (free), got {self.x0!r}.")
        if np.any(np.isnan(x0)) and self.x_guess is None:
            raise ValueError("'x0' with free (NaN) components needs 'x_guess' (the rollout needs a start).")
        store("x0", x0)
        if not isinstance(self.N, (int, np.integer)) or self.N < 1:
            raise ValueError(f"'N' must be a positive integer, got {self.N!r}.")
        substeps = default_substeps(self.N) if self.substeps is None else self.substeps
        if not isinstance(substeps, (int, np.integer)) or substeps < 2 or substeps % 2:
            raise ValueError(f"'substeps' must be an even integer >= 2, got {substeps!r}.")
        store("substeps", int(substeps))
        if isinstance(self.horizon, tuple):
            t_min, t_max = (float(v) for v in self.horizon)
            if not 0 < t_min <= t_max < math.inf:
                raise ValueError(f"'horizon' (T_min, T_max) must satisfy 0 < T_min <= T_max < inf, got {self.horizon}.")
            if self.T_guess is None or not t_min <= self.T_guess <= t_max:
                raise ValueError(f"'T_guess' must lie in 'horizon' {self.horizon} for a free final time, "
                                 f"got {self.T_guess!r}.")
        elif not 0 < float(self.horizon) < math.inf:
            raise ValueError(f"'horizon' must be a finite positive time or a pair (T_min, T_max), "
                             f"got {self.horizon!r}.")
        for name, size in (("x_bounds", x0.size), ("u_bounds", self.n_u), ("p_bounds", self.n_p)):
            store(name, _bounds(getattr(self, name), size, name))
        u_guess = np.zeros((self.N, self.n_u)) if self.u_guess is None else np.asarray(self.u_guess, dtype=float)
        if u_guess.shape != (self.N, self.n_u):
            raise ValueError(f"'u_guess' must have shape ({self.N}, {self.n_u}), got {u_guess.shape}.")
        store("u_guess", u_guess)
        if self.x_guess is not None:
            x_guess = np.asarray(self.x_guess, dtype=float)
            fixed = ~np.isnan(x0)
            if x_guess.shape != (self.N + 1, x0.size) or not np.allclose(x_guess[0][fixed], x0[fixed]):
                raise ValueError(f"'x_guess' must have shape ({self.N + 1}, {x0.size}) and start at x0, "
                                 f"got shape {x_guess.shape}.")
            store("x_guess", x_guess)
        p_guess = np.zeros(self.n_p) if self.p_guess is None else np.asarray(self.p_guess, dtype=float).reshape(-1)
        lower, upper = self.p_bounds
        if p_guess.shape != (self.n_p,) or np.any(p_guess < lower) or np.any(p_guess > upper):
            raise ValueError(f"'p_guess' must be a length-{self.n_p} vector within 'p_bounds', got {self.p_guess!r}.")
        store("p_guess", p_guess)
        if any(not 0 <= j < x0.size for j in self.terminal):
            raise ValueError(f"'terminal' indices must lie in [0, {x0.size}), got {sorted(self.terminal)}.")

    @property
    def n_x(self) -> int:
        """Number of states."""
        return self.x0.size

    @property
    def free_time(self) -> bool:
        """Whether the final time is a decision variable."""
        return isinstance(self.horizon, tuple)

    @property
    def time_guess(self) -> float:
        """The final time of the initial guess [s]."""
        return float(self.T_guess) if self.free_time else float(self.horizon)


@dataclass
class ShootingSolution:
    """What IPOPT returned for a :class:`ShootingProblem`.

    Attributes
    ----------
    x : ndarray, shape (N + 1, n_x)
        Node states.
    u : ndarray, shape (N, n_u)
        ZOH controls.
    final_time : float
        Optimal (or fixed) final time T [s].
    parameters : ndarray, shape (n_p,)
        Optimal static parameters.
    cost : float
        Objective value.
    success : bool
        IPOPT's ``success``.
    status : str
        IPOPT's ``return_status``.
    iterations : int
        IPOPT iterations.
    build_time : float
        Guess rollout and NLP construction [s].
    nlpsol_time : float
        Creating the ``nlpsol`` object [s].
    solve_time : float
        The solver call alone [s].
    """

    x: np.ndarray
    u: np.ndarray
    final_time: float
    parameters: np.ndarray
    cost: float
    success: bool
    status: str
    iterations: int
    build_time: float
    nlpsol_time: float
    solve_time: float


def shooting_flow(spec: ShootingProblem, *, inner: bool = False) -> ca.Function:
    """ONE CasADi SX function ``F(x, u, p, T) -> x_next``: ``substeps`` RK4 steps of length ``T / N / substeps``.

    Exactly the scheme of :func:`seqcvx.transcription.discretize.flow` (same step length, same stages).

    Parameters
    ----------
    spec : ShootingProblem
    inner : bool
        Add a second output ``x_inner`` of shape ``(n_x, substeps - 1)``: the states
        after RK4 steps 1 .. substeps - 1.

    Returns
    -------
    casadi.Function
        Inputs ``x (n_x)``, ``u (n_u)``, ``p (n_p)``, ``T (1)``; outputs ``x_next`` [, ``x_inner``].
    """
    x = ca.SX.sym("x", spec.n_x)
    u = ca.SX.sym("u", spec.n_u)
    p = ca.SX.sym("p", spec.n_p)
    T = ca.SX.sym("T")
    f = spec.dynamics
    h = (T / spec.N) / spec.substeps
    y = x
    states = []
    for step in range(spec.substeps):
        k1 = f(y, u, p)
        k2 = f(y + 0.5 * h * k1, u, p)
        k3 = f(y + 0.5 * h * k2, u, p)
        k4 = f(y + h * k3, u, p)
        y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if step + 1 < spec.substeps:
            states.append(y)
    if inner:
        return ca.Function("flow", [x, u, p, T], [y, ca.horzcat(*states)],
                           ["x", "u", "p", "T"], ["x_next", "x_inner"])
    return ca.Function("flow", [x, u, p, T], [y], ["x", "u", "p", "T"], ["x_next"])


def _path_function(spec: ShootingProblem) -> tuple[ca.Function, tuple[bool, bool, bool]]:
    """``G(x, u, p) -> (n_g, 1)`` and whether it depends on ``x``, ``u`` and ``p``."""
    x = ca.SX.sym("x", spec.n_x)
    u = ca.SX.sym("u", spec.n_u)
    p = ca.SX.sym("p", spec.n_p)
    g = ca.vec(ca.SX(spec.path(x, u, p)))
    if spec.path_names and len(spec.path_names) != g.numel():
        raise ValueError(f"'path_names' must name the {g.numel()} components of 'path', got {spec.path_names}.")
    return ca.Function("path", [x, u, p], [g]), tuple(bool(ca.depends_on(g, v)) for v in (x, u, p))


def _path_points(N: int) -> tuple[np.ndarray, np.ndarray]:
    """Node and interval indices of the N + 1 path-constraint points."""
    return np.arange(N + 1), np.append(np.arange(N), N - 1)


def _inner_controls(spec: ShootingProblem) -> np.ndarray:
    """The interval index of every substep state, in the column order of ``F.map(N)``'s ``x_inner``."""
    return np.repeat(np.arange(spec.N), spec.substeps - 1)


def _stack(parts: list[Any]) -> Any:
    return ca.vertcat(*[ca.vec(part) for part in parts]) if parts else ca.MX(0, 1)


def _nlp_flow(spec: ShootingProblem) -> ca.Function:
    """The flow the NLP maps: ``F(x, u, p, T)``, or ``F(x, u, p)`` with a fixed T folded in.

    Folding a fixed T leaves no more instructions than a flow that never had a T input.
    """
    F = shooting_flow(spec, inner=spec.between_nodes)
    if spec.free_time:
        return F
    inputs = F.sx_in()[:3]
    return ca.Function("flow", inputs, F.call([*inputs, float(spec.horizon)]))


def _guess_states(spec: ShootingProblem, F: ca.Function) -> np.ndarray:
    """Node states of the guess, shape (N + 1, n_x): ``spec.x_guess``, else the same RK4 flow from x0 under the
    guessed u, p and T."""
    if spec.x_guess is not None:
        return spec.x_guess
    inputs = F.mx_in()
    step = F if not spec.between_nodes else ca.Function("step", inputs, [F(*inputs)[0]])
    guess = [spec.x0, spec.u_guess.T, np.tile(spec.p_guess[:, None], (1, spec.N))]
    if spec.free_time:
        guess.append(np.full((1, spec.N), spec.time_guess))
    return np.vstack([spec.x0, np.asarray(step.mapaccum("rollout", spec.N)(*guess)).T])


def _constraints(spec: ShootingProblem, X: Any, U: Any, P: Any, T: Any,
                 flows: Any) -> tuple[Any, np.ndarray, np.ndarray]:
    """All constraints ``lbg <= g <= ubg`` of the NLP, in the order of :func:`solve_shooting`'s docstring."""
    N, n_x = spec.N, spec.n_x
    x_next, x_inner = flows if spec.between_nodes else (flows, None)
    parts, lower, upper = [x_next - X[:, 1:]], [np.zeros(n_x * N)], [np.zeros(n_x * N)]

    def add(expression: Any, lo: float, hi: float) -> None:
        parts.append(expression)
        lower.append(np.full(expression.numel(), lo))
        upper.append(np.full(expression.numel(), hi))

    if spec.path is not None:
        G, (on_x, on_u, on_p) = _path_function(spec)
        nodes, intervals = _path_points(N)
        if not on_x:  # the last point (x_N, u_{N-1}) repeats interval N - 1
            nodes, intervals = nodes[:-1], intervals[:-1]
        if not on_u and not on_p and not np.any(np.isnan(spec.x0)):  # the first point is the constant g(x0)
            if np.any(np.asarray(G(spec.x0, spec.u_guess[0], spec.p_guess)) > 0):
                raise ValueError(f"'path' is violated at the fixed initial state x0 = {spec.x0}.")
            nodes, intervals = nodes[1:], intervals[1:]
        add(G.map(len(nodes))(X[:, nodes.tolist()], U[:, intervals.tolist()], P), -np.inf, 0.0)
    if spec.between_nodes:
        x_low, x_high = spec.x_bounds
        for j in np.flatnonzero(np.isfinite(x_low) | np.isfinite(x_high)):
            add(x_inner[int(j), :], x_low[j], x_high[j])
        if spec.path is not None:
            add(G.map(N * (spec.substeps - 1))(x_inner, U[:, _inner_controls(spec).tolist()], P), -np.inf, 0.0)
    for expression in (spec.equalities(X, U, T, P) if spec.equalities else []):
        add(ca.vec(expression), 0.0, 0.0)
    for expression in (spec.inequalities(X, U, T, P) if spec.inequalities else []):
        add(ca.vec(expression), -np.inf, 0.0)
    return _stack(parts), np.concatenate(lower), np.concatenate(upper)


def _variable_bounds(spec: ShootingProblem) -> tuple[np.ndarray, np.ndarray]:
    """``lbw, ubw`` on ``(vec(X), vec(U), T if free, P)``: x0 and the terminal states fixed."""
    N = spec.N
    lower_x = np.tile(spec.x_bounds[0], (N + 1, 1))
    upper_x = np.tile(spec.x_bounds[1], (N + 1, 1))
    fixed = ~np.isnan(spec.x0)  # a free (NaN) start component keeps its bounds
    lower_x[0, fixed] = upper_x[0, fixed] = spec.x0[fixed]
    for j, value in spec.terminal.items():
        lower_x[N, j] = upper_x[N, j] = value
    t_min, t_max = ([spec.horizon[0]], [spec.horizon[1]]) if spec.free_time else ([], [])
    # ca.vec is column-major on (n_x, N + 1): node after node, i.e. row-major on (N + 1, n_x).
    return (np.concatenate([lower_x.ravel(), np.tile(spec.u_bounds[0], N), t_min, spec.p_bounds[0]]),
            np.concatenate([upper_x.ravel(), np.tile(spec.u_bounds[1], N), t_max, spec.p_bounds[1]]))


def solve_shooting(
    spec: ShootingProblem,
    *,
    tol: float = 1e-10,
    max_iter: int = 3000,
    expand: bool = False,
    ipopt_options: dict[str, Any] | None = None,
) -> ShootingSolution:
    """Build the multiple-shooting NLP of ``spec`` and solve it with IPOPT (exact Hessian).

    Decision vector ``(vec(X), vec(U), T if free, P)``; constraints: the defects
    ``F(x_k, u_k, p, T) - x_{k+1}``, then the path constraints, then (between
    nodes) the substep bounds and path constraints, then ``equalities`` and
    ``inequalities``.  ``x_0`` and the terminal states are fixed by bounds.

    Parameters
    ----------
    spec : ShootingProblem
    tol : float
        IPOPT ``tol``.
    max_iter : int
        IPOPT ``max_iter``.
    expand : bool
        Expand the NLP to SX before creating the solver (CasADi ``expand``).
    ipopt_options : dict, optional
        Extra ``ipopt.*`` options (keys without the ``ipopt.`` prefix).

    Returns
    -------
    ShootingSolution
    """
    start = time.perf_counter()
    N, n_x, n_u = spec.N, spec.n_x, spec.n_u
    F = _nlp_flow(spec)
    x_guess = _guess_states(spec, F)

    X = ca.MX.sym("X", n_x, N + 1)
    U = ca.MX.sym("U", n_u, N)
    P = ca.MX.sym("P", spec.n_p)
    time_variable = [ca.MX.sym("T")] if spec.free_time else []
    T = time_variable[0] if spec.free_time else float(spec.horizon)
    g, lbg, ubg = _constraints(spec, X, U, P, T, F.map(N)(X[:, :N], U, P, *time_variable))
    nlp = {"x": ca.vertcat(ca.vec(X), ca.vec(U), *time_variable, P), "f": spec.objective(X, U, T, P), "g": g}
    lbw, ubw = _variable_bounds(spec)
    w0 = np.concatenate([x_guess.ravel(), spec.u_guess.ravel(), [spec.time_guess] * len(time_variable),
                         spec.p_guess])
    built = time.perf_counter()

    options = {"ipopt.tol": tol, "ipopt.max_iter": max_iter, "ipopt.print_level": 0,
               "ipopt.sb": "yes", "print_time": False, "expand": expand}
    for key, value in (ipopt_options or {}).items():
        options[f"ipopt.{key}"] = value
    solver = ca.nlpsol("solver", "ipopt", nlp, options)
    created = time.perf_counter()
    solution = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
    solved = time.perf_counter()

    stats = solver.stats()
    w_opt = np.asarray(solution["x"]).ravel()
    split = np.cumsum([n_x * (N + 1), n_u * N, len(time_variable)])
    x, u, t_opt, p_opt = np.split(w_opt, split)
    return ShootingSolution(
        x=x.reshape(N + 1, n_x), u=u.reshape(N, n_u), final_time=float(t_opt[0]) if spec.free_time else T,
        parameters=p_opt, cost=float(solution["f"]), success=bool(stats.get("success", False)),
        status=str(stats.get("return_status", "")), iterations=int(stats.get("iter_count", -1)),
        build_time=built - start, nlpsol_time=created - built, solve_time=solved - created,
    )


def _positive_part(values: Any) -> float:
    """Largest entry of ``values`` clipped below at 0 (0 for an empty array)."""
    values = np.asarray(values, dtype=float)
    return float(max(0.0, values.max())) if values.size else 0.0


def _bound_excess(x: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]) -> float:
    """Largest violation of ``lower <= x <= upper`` over the rows of ``x`` (shape (K, n))."""
    lower, upper = bounds
    return _positive_part(np.concatenate([(lower - x).ravel(), (x - upper).ravel()]))


def _path_values(spec: ShootingProblem, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``g`` at the rows of ``x`` (K, n_x) with the controls ``u`` (K, n_u): shape (K, n_g)."""
    G, _ = _path_function(spec)
    return np.asarray(G.map(len(x))(x.T, u.T, p)).T.reshape(len(x), -1)


def constraint_violations(spec: ShootingProblem, x: np.ndarray, u: np.ndarray, final_time: float,
                          parameters: np.ndarray) -> dict[str, float]:
    """What a trajectory violates, measured numerically on the transcription (nodes and RK4 substeps).

    Parameters
    ----------
    spec : ShootingProblem
    x : ndarray, shape (N + 1, n_x)
        Node states.
    u : ndarray, shape (N, n_u)
        ZOH controls.
    final_time : float
        Final time T [s].
    parameters : ndarray, shape (n_p,)
        Static parameters.

    Returns
    -------
    dict of str to float
        ``"defect"``: largest ``|F(x_k, u_k) - x_{k+1}|``; ``"state_bounds"``: largest
        state-bound violation at nodes 1..N; ``"state_bounds_substeps"``: the same at the
        RK4 substep states; ``"equalities"``: largest ``|equality|``;
        ``"inequalities"``: largest positive inequality.  With ``path``: ``"path"``, its
        largest positive value at the N + 1 points, ``"path_substeps"`` at the substep
        states, and ``"max <name>"``, each component's largest (signed) value at the
        N + 1 points (about 0: active; negative: slack).
    """
    N = spec.N
    p = np.asarray(parameters, dtype=float).reshape(-1)
    x_next, x_inner = (np.asarray(v) for v in shooting_flow(spec, inner=True).map(N)(x[:-1].T, u.T, p, final_time))
    x_inner = x_inner.T
    X, U, P = ca.MX.sym("X", spec.n_x, N + 1), ca.MX.sym("U", spec.n_u, N), ca.MX.sym("P", spec.n_p)
    T = ca.MX.sym("T")

    def evaluate(make: Callable[..., list[Any]] | None) -> np.ndarray:
        if make is None:
            return np.zeros(0)
        value = ca.Function("c", [X, U, T, P], [_stack(list(make(X, U, T, P)))])(x.T, u.T, final_time, p)
        return np.asarray(value).ravel()

    found = {
        "defect": float(np.max(np.abs(x_next.T - x[1:]))),
        "state_bounds": _bound_excess(x[1:], spec.x_bounds),
        "state_bounds_substeps": _bound_excess(x_inner, spec.x_bounds),
        "equalities": float(np.max(np.abs(evaluate(spec.equalities)), initial=0.0)),
        "inequalities": _positive_part(evaluate(spec.inequalities)),
    }
    if spec.path is not None:
        nodes, intervals = _path_points(N)
        g = _path_values(spec, x[nodes], u[intervals], p)
        names = spec.path_names or tuple(f"g{j}" for j in range(g.shape[1]))
        found["path"] = _positive_part(g)
        found["path_substeps"] = _positive_part(_path_values(spec, x_inner, u[_inner_controls(spec)], p))
        found.update({f"max {name}": float(g[:, j].max()) for j, name in enumerate(names)})
    return found


@dataclass(frozen=True)
class DenseSimulation:
    """Controls re-integrated by DOP853 from ``x0``, interval by interval, on a dense grid.

    Attributes
    ----------
    t : ndarray, shape (N, M + 1)
        Times [s], ``M + 1`` points on each interval (both ends included).
    x : ndarray, shape (N, M + 1, n_x)
        States at ``t``.
    x_nodes : ndarray, shape (N + 1, n_x)
        States at the nodes.
    state_bound_violation : float
        Largest violation of the state bounds on the grid (0: none).
    path_violation : float
        Largest positive path-constraint value on the grid, each interval with its own control
        (0: none, or no path constraint).
    """

    t: np.ndarray
    x: np.ndarray
    x_nodes: np.ndarray
    state_bound_violation: float
    path_violation: float


def dense_resimulation(spec: ShootingProblem, u: np.ndarray, final_time: float, parameters: np.ndarray, *,
                       points_per_interval: int = 64, rtol: float = 1e-10, atol: float = 1e-12,
                       start: np.ndarray | None = None) -> DenseSimulation:
    """Integrate ``dx/dt = f(x, u_k, p)`` from ``x0`` with DOP853 (``solve_ivp``), independent of the RK4 flow.

    Parameters
    ----------
    spec : ShootingProblem
    u : ndarray, shape (N, n_u)
        ZOH controls, ``u[k]`` held on ``[k T / N, (k + 1) T / N)``.
    final_time : float
        Final time T [s].
    parameters : ndarray, shape (n_p,)
        Static parameters.
    points_per_interval : int
        ``M``: the grid has ``M + 1`` points on every interval (dense output).
    rtol, atol : float
        ``solve_ivp`` tolerances.
    start : ndarray, shape (n_x,), optional
        The initial state where ``x0`` leaves components free (NaN): the solution's first node.

    Returns
    -------
    DenseSimulation
    """
    N = spec.N
    p = np.asarray(parameters, dtype=float).reshape(-1)
    xs, us, ps = ca.SX.sym("x", spec.n_x), ca.SX.sym("u", spec.n_u), ca.SX.sym("p", spec.n_p)
    rhs = ca.Function("f", [xs, us, ps], [spec.dynamics(xs, us, ps)])
    dt = final_time / N
    t = np.empty((N, points_per_interval + 1))
    x = np.empty((N, points_per_interval + 1, spec.n_x))
    state = spec.x0.copy() if start is None else np.where(np.isnan(spec.x0), start, spec.x0)
    for k in range(N):
        t[k] = np.linspace(k * dt, (k + 1) * dt, points_per_interval + 1)
        uk = u[k]
        solution = solve_ivp(lambda _, y, uk=uk: np.asarray(rhs(y, uk, p)).ravel(), (t[k, 0], t[k, -1]), state,
                             method="DOP853", t_eval=t[k], rtol=rtol, atol=atol)
        if not solution.success:
            raise RuntimeError(f"DOP853 failed on interval {k}: {solution.message}")
        x[k] = solution.y.T
        state = x[k, -1]
    x_nodes = np.vstack([x[0, 0], x[:, -1]])
    flat = x.reshape(-1, spec.n_x)
    path = 0.0
    if spec.path is not None:
        path = _positive_part(_path_values(spec, flat, np.repeat(u, points_per_interval + 1, axis=0), p))
    return DenseSimulation(t=t, x=x, x_nodes=x_nodes, state_bound_violation=_bound_excess(flat, spec.x_bounds),
                           path_violation=path)
