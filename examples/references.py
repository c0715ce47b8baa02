"""Reference solvers for the problems shipped with seqcvx, on the SAME discretisation.

Each function returns a :class:`ReferenceResult` whose ``simulation`` is
``seqcvx.simulate(problem, u, x_nodes=x)``: every answer is judged by the same
independent nonlinear re-simulation as seqcvx's own.

``casadi_ipopt(kind, N)``
    Multiple shooting in CasADi, solved by IPOPT with the exact Hessian.  The
    one-interval flow is ONE CasADi function made of exactly the scheme of
    :func:`seqcvx.discretize.flow`: ``problem.substeps`` classical RK4 steps of
    length ``dt / substeps`` under a zero-order-hold control.  State bounds are
    imposed at the nodes (as seqcvx does), the initial guess is seqcvx's
    default (``problem.default_controls()`` and a forward rollout of the same
    flow), so at convergence both solve the same finite-dimensional NLP.

``gekko_car(N)``
    The seed's tool: GEKKO ``IMODE=6`` on ``N + 1`` time points, local APOPT/IPOPT
    executable (``remote=False``).  GEKKO discretises by its own collocation, so
    its optimum is not the optimum of our discretisation; its controls, taken
    as ZOH on our grid, are re-simulated by :func:`seqcvx.simulate`.

Import with ``examples/`` on ``sys.path``: ``from references import casadi_ipopt``.
"""

from __future__ import annotations

import importlib.util
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import seqcvx
from seqcvx.discretize import rollout
from seqcvx.models.car import CarParameters

__all__ = ["ReferenceResult", "ReferenceUnavailable", "PROBLEMS", "make_problem", "casadi_flow", "casadi_ipopt",
           "gekko_car", "have_casadi", "have_gekko"]

#: Problem kinds known to the references (and to compare_solvers.py).
PROBLEMS = ("car", "van_der_pol")


class ReferenceUnavailable(RuntimeError):
    """A reference solver (or its executable) is not installed or cannot run here."""


@dataclass
class ReferenceResult:
    """Outcome of one reference solve.

    Attributes
    ----------
    name : str
        ``"casadi"`` or ``"gekko"``.
    N : int
        Number of ZOH intervals of the seqcvx grid the answer is judged on.
    t : ndarray, shape (N + 1,)
    x : ndarray, shape (N + 1, n_x)
        The reference's own node states.
    u : ndarray, shape (N, n_u)
        ZOH controls on the seqcvx grid.
    cost : float
        The reference's own objective value.
    wall_time : float
        Wall time of the whole call as a user would run it [s]: building the
        model, creating the solver and solving (not the re-simulation).
    success : bool
    message : str
    simulation : seqcvx.Simulation
        ``seqcvx.simulate(problem, u, x_nodes=x)``.
    solve_time : float
        Wall time of the solver call alone [s].
    iterations : int
        Solver iterations (NaN-free: -1 when unknown).
    simulation_time : float
        Wall time of the re-simulation [s] (not part of ``wall_time``).
    details : dict
        Solver-specific extras (build time, status strings, ...).
    """

    name: str
    N: int
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    cost: float
    wall_time: float
    success: bool
    message: str
    simulation: seqcvx.Simulation
    solve_time: float = float("nan")
    iterations: int = -1
    simulation_time: float = float("nan")
    details: dict[str, Any] = field(default_factory=dict)


def have_casadi() -> bool:
    return importlib.util.find_spec("casadi") is not None


def have_gekko() -> bool:
    return importlib.util.find_spec("gekko") is not None


def _split_car_kwargs(kw: dict[str, Any]) -> tuple[dict[str, Any], dict[str, float]]:
    """Separate electric_car's own options from CarParameters overrides."""
    options = {k: kw[k] for k in ("distance", "duration", "current_limit", "substeps") if k in kw}
    parameters = {k: v for k, v in kw.items() if k not in options}
    return options, parameters


def make_problem(problem_kind: str, N: int, **kw: Any) -> seqcvx.Problem:
    """The seqcvx problem a reference is judged on (``"car"`` or ``"van_der_pol"``)."""
    if problem_kind == "car":
        return seqcvx.electric_car(N, **kw)
    if problem_kind == "van_der_pol":
        return seqcvx.van_der_pol(N, **kw)
    raise ValueError(f"'problem_kind' must be one of {PROBLEMS}, got {problem_kind!r}.")


# --------------------------------------------------------------------------------------
# CasADi + IPOPT
# --------------------------------------------------------------------------------------

def _casadi_dynamics(ca: Any, problem_kind: str, kw: dict[str, Any]):
    """Symbolic right-hand side f(x, u) -> dx/dt (CasADi SX), same values as seqcvx's models."""
    if problem_kind == "car":
        _, overrides = _split_car_kwargs(kw)
        c = CarParameters(**overrides)
        gain = c.K_r**2 / (c.M * c.r**2)
        drag = 0.5 * c.rho * c.S * c.C_x * c.r**2 / c.K_r**2

        def f(x, u):
            i, w, p = x[0], x[1], u[0]
            return ca.vertcat(
                (p * c.V_b - c.R_m * i - c.K_m * w) / c.L_m,
                gain * (c.K_m * i - (c.r / c.K_r) * (c.M * c.g * c.K_f + drag * w**2)),
                w * c.r / c.K_r,
                (p * i * c.V_b + c.R_b * i**2) / 1000.0,
            )
        return f
    if problem_kind == "van_der_pol":
        mu = float(kw.get("mu", 1.0))

        def f(x, u):
            x1, x2 = x[0], x[1]
            return ca.vertcat(x2, mu * (1.0 - x1 * x1) * x2 - x1 + u[0])
        return f
    raise ValueError(f"'problem_kind' must be one of {PROBLEMS}, got {problem_kind!r}.")


def casadi_flow(problem: seqcvx.Problem, problem_kind: str, **kw: Any):
    """ONE CasADi function ``F(x, u) -> x_next``: ``problem.substeps`` RK4 steps over ``dt``.

    Exactly the scheme of :func:`seqcvx.discretize.flow` (same step length, same stages).
    """
    import casadi as ca

    f = _casadi_dynamics(ca, problem_kind, kw)
    x = ca.SX.sym("x", problem.n_x)
    u = ca.SX.sym("u", problem.n_u)
    h = problem.dt / problem.substeps
    y = x
    for _ in range(problem.substeps):
        k1 = f(y, u)
        k2 = f(y + 0.5 * h * k1, u)
        k3 = f(y + 0.5 * h * k2, u)
        k4 = f(y + h * k3, u)
        y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return ca.Function("flow", [x, u], [y], ["x", "u"], ["x_next"])


def _casadi_objective(ca: Any, problem_kind: str, problem: seqcvx.Problem, X, U):
    """The objective of the seqcvx model, on CasADi node variables X (n_x, N+1), U (n_u, N)."""
    if problem_kind == "car":
        return X[3, problem.N]
    # van_der_pol: dt * (sum_{k>=1} |x_k|^2 + sum_k u_k^2)
    return problem.dt * (ca.sumsqr(X[:, 1:]) + ca.sumsqr(U))


def _terminal(problem_kind: str, problem: seqcvx.Problem, kw: dict[str, Any]) -> dict[int, float]:
    """Fixed terminal states {index: value} of the seqcvx model."""
    if problem_kind == "car":
        return {2: float(kw.get("distance", 100.0))}
    return {j: 0.0 for j in range(problem.n_x)}


def casadi_ipopt(
    problem_kind: str,
    N: int,
    *,
    tol: float = 1e-10,
    max_iter: int = 3000,
    expand: bool = False,
    ipopt_options: dict[str, Any] | None = None,
    **kw: Any,
) -> ReferenceResult:
    """Solve the seqcvx problem ``problem_kind`` on ``N`` ZOH intervals with CasADi + IPOPT.

    Multiple shooting: node states and controls are the variables, the
    defects ``F(x_k, u_k) - x_{k+1}`` are equality constraints (``F`` from
    :func:`casadi_flow`, mapped over the intervals), state bounds hold at the
    nodes, ``x_0`` is fixed and the terminal condition of the seqcvx model is a
    bound on the last node.  IPOPT with its exact Hessian.

    Parameters
    ----------
    problem_kind : {"car", "van_der_pol"}
    N : int
    tol : float
        IPOPT ``tol``.
    max_iter : int
        IPOPT ``max_iter``.
    expand : bool
        Expand the NLP to SX before creating the solver (CasADi ``expand``).
    ipopt_options : dict, optional
        Extra ``ipopt.*`` options (keys without the ``ipopt.`` prefix).
    **kw
        Passed to :func:`seqcvx.electric_car` (``distance``, parameter
        overrides, ...) or :func:`seqcvx.van_der_pol` (``mu``, ...).

    Returns
    -------
    ReferenceResult
        ``wall_time`` covers the whole call (initial guess, NLP construction,
        ``nlpsol`` creation and the solve), ``solve_time`` the solver call alone.
    """
    if not have_casadi():
        raise ReferenceUnavailable("casadi is not installed (pip install 'seqcvx[compare]' or casadi).")
    import casadi as ca  # imported before the clock starts: a one-time cost, not part of a solve

    start = time.perf_counter()
    problem = make_problem(problem_kind, N, **kw)
    n_x, n_u = problem.n_x, problem.n_u

    # Initial guess: exactly seqcvx's default (middle of the control bounds, forward rollout).
    u_guess = problem.default_controls()
    x_guess = rollout(problem, u_guess)
    guessed = time.perf_counter()

    # The NLP.
    F = casadi_flow(problem, problem_kind, **kw)
    X = ca.MX.sym("X", n_x, N + 1)
    U = ca.MX.sym("U", n_u, N)
    defects = F.map(N)(X[:, :N], U) - X[:, 1:]
    w = ca.vertcat(ca.vec(X), ca.vec(U))
    nlp = {"x": w, "f": _casadi_objective(ca, problem_kind, problem, X, U), "g": ca.vec(defects)}

    lower_x = np.tile(problem.x_bounds[0], (N + 1, 1))
    upper_x = np.tile(problem.x_bounds[1], (N + 1, 1))
    lower_x[0] = upper_x[0] = problem.x0
    for j, value in _terminal(problem_kind, problem, kw).items():
        lower_x[N, j] = upper_x[N, j] = value
    lower_u = np.tile(problem.u_bounds[0], (N, 1))
    upper_u = np.tile(problem.u_bounds[1], (N, 1))
    # ca.vec is column-major on (n_x, N + 1): node after node, i.e. row-major on (N + 1, n_x).
    lbw = np.concatenate([lower_x.ravel(), lower_u.ravel()])
    ubw = np.concatenate([upper_x.ravel(), upper_u.ravel()])
    w0 = np.concatenate([x_guess.ravel(), u_guess.ravel()])
    build_done = time.perf_counter()

    options = {"ipopt.tol": tol, "ipopt.max_iter": max_iter, "ipopt.print_level": 0,
               "ipopt.sb": "yes", "print_time": False, "expand": expand}
    for key, value in (ipopt_options or {}).items():
        options[f"ipopt.{key}"] = value
    solver = ca.nlpsol("solver", "ipopt", nlp, options)
    created = time.perf_counter()
    solution = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=0.0, ubg=0.0)
    solved = time.perf_counter()

    stats = solver.stats()
    w_opt = np.asarray(solution["x"]).ravel()
    x = w_opt[: n_x * (N + 1)].reshape(N + 1, n_x)
    u = w_opt[n_x * (N + 1):].reshape(N, n_u)
    cost = float(solution["f"])
    max_defect = float(np.max(np.abs(np.asarray(solution["g"])))) if N else 0.0

    sim_start = time.perf_counter()
    simulation = seqcvx.simulate(problem, u, x_nodes=x)
    sim_time = time.perf_counter() - sim_start
    return ReferenceResult(
        name="casadi", N=N, t=problem.t, x=x, u=u, cost=cost,
        wall_time=solved - start, success=bool(stats.get("success", False)),
        message=str(stats.get("return_status", "")), simulation=simulation,
        solve_time=solved - created, iterations=int(stats.get("iter_count", -1)),
        simulation_time=sim_time,
        details={"guess_time": guessed - start, "build_time": build_done - start,
                 "nlpsol_time": created - build_done,
                 "max_defect": max_defect, "substeps": problem.substeps},
    )


# --------------------------------------------------------------------------------------
# GEKKO (the seed's tool)
# --------------------------------------------------------------------------------------

def gekko_car(N: int, *, solver: int = 3, max_iter: int = 1000, disp: bool = False,
              **kw: Any) -> ReferenceResult:
    """The electric car in GEKKO, ``IMODE=6`` on ``N + 1`` uniform time points (``remote=False``).

    The seed's model (its equations, parameters and the energy in kJ), made an
    optimal-control problem in GEKKO's usual way: ``p`` an MV (``STATUS=1``,
    bounds ±1), ``|i| <= current_limit`` as variable bounds at every time point,
    ``x(T) = distance`` by a final-point mask, objective ``e(T)``.  GEKKO's
    collocation (``NODES=2`` by default) is not our RK4 flow, so its own
    objective (``cost``) differs from the energy of its controls re-simulated
    by :func:`seqcvx.simulate` (``simulation.x[-1, 3]``).

    GEKKO's MV value at time point ``k`` acts on the interval ending there, so
    the ZOH control of our interval ``k`` is ``p[k + 1]``.

    Raises
    ------
    ReferenceUnavailable
        If gekko is not installed or its local solver cannot run (offline).
    """
    if not have_gekko():
        raise ReferenceUnavailable("gekko is not installed (pip install gekko).")
    from gekko import GEKKO

    start = time.perf_counter()
    options, overrides = _split_car_kwargs(kw)
    distance = float(options.get("distance", 100.0))
    duration = float(options.get("duration", 10.0))
    limit = float(options.get("current_limit", 150.0))
    problem = seqcvx.electric_car(N, **kw)
    c = CarParameters(**overrides)

    m = GEKKO(remote=False)
    try:
        m.time = np.linspace(0.0, duration, N + 1)
        p = m.MV(value=0.0, lb=-1.0, ub=1.0)
        p.STATUS = 1
        p.DCOST = 0.0
        i = m.Var(value=0.0, lb=-limit, ub=limit)
        omega = m.Var(value=0.0)
        x = m.Var(value=0.0)
        energy = m.Var(value=0.0)
        final = np.zeros(N + 1)
        final[-1] = 1.0
        last = m.Param(value=final)
        m.Equations([
            i.dt() == (p * c.V_b - c.R_m * i - c.K_m * omega) / c.L_m,
            omega.dt() == (c.K_r**2 / (c.M * c.r**2)) * (
                c.K_m * i - (c.r / c.K_r) * (c.M * c.g * c.K_f
                                             + 0.5 * c.rho * c.S * c.C_x * omega**2 * c.r**2 / c.K_r**2)),
            x.dt() == omega * c.r / c.K_r,
            energy.dt() == (p * i * c.V_b + c.R_b * i**2) / 1000.0,
            last * (x - distance) == 0,
        ])
        m.Minimize(last * energy)
        m.options.IMODE = 6
        m.options.SOLVER = solver
        m.options.MAX_ITER = max_iter
        solve_start = time.perf_counter()
        try:
            m.solve(disp=disp)
        except Exception as exc:  # GEKKO raises a bare Exception for solver failures
            text = str(exc)
            if "apm" in text.lower() and ("not found" in text.lower() or "no such file" in text.lower()):
                raise ReferenceUnavailable(f"GEKKO's local solver cannot run here: {text}") from exc
            wall = time.perf_counter() - start
            u = np.zeros((N, 1))
            simulation = seqcvx.simulate(problem, u)
            return ReferenceResult(name="gekko", N=N, t=problem.t, x=simulation.x, u=u,
                                   cost=float("nan"), wall_time=wall, success=False,
                                   message=f"GEKKO failed: {text.strip()[:200]}",
                                   simulation=simulation)
        solved = time.perf_counter()
        states = np.column_stack([np.array(list(v.value), dtype=float) for v in (i, omega, x, energy)])
        controls = np.array(list(p.value), dtype=float)[1:, None]
        cost = float(states[-1, 3])
        status = int(m.options.APPSTATUS)
        iterations = int(getattr(m.options, "ITERATIONS", 0)) or -1  # 0: GEKKO did not report it
        objective = float(m.options.OBJFCNVAL)
        gekko_solvetime = float(m.options.SOLVETIME)
    finally:
        m.cleanup()

    sim_start = time.perf_counter()
    simulation = seqcvx.simulate(problem, np.clip(controls, -1.0, 1.0), x_nodes=states)
    sim_time = time.perf_counter() - sim_start
    return ReferenceResult(
        name="gekko", N=N, t=problem.t, x=states, u=controls, cost=cost,
        wall_time=solved - start, success=status == 1,
        message="APPSTATUS=1 (successful)" if status == 1 else f"APPSTATUS={status}",
        simulation=simulation, solve_time=solved - solve_start, iterations=iterations,
        simulation_time=sim_time,
        details={"objective": objective, "solver": solver, "time_points": N + 1,
                 "gekko_solvetime": gekko_solvetime},
    )
