"""Reference solvers for the problems of seqcvx, on the SAME discretisation.

``casadi_ipopt(kind, N)``
    Multiple shooting in CasADi, solved by IPOPT with the exact Hessian, built by
    :func:`shooting_nlp.solve_shooting` from a :class:`shooting_nlp.ShootingProblem`
    (:func:`reference_problem` gives the one of each kind).  The one-interval
    flow is ONE CasADi function made of exactly the scheme of
    :func:`seqcvx.transcription.discretize.flow`: ``substeps`` classical RK4 steps of length
    ``T / N / substeps`` under a zero-order-hold control, with the final time
    ``T`` and static parameters ``p`` as inputs (decision variables where the
    problem leaves them free).  State bounds hold at the nodes (and, for
    ``"car_between_nodes"``, at every RK4 substep state), path constraints at
    the N + 1 points of seqcvx; the initial guess is the controls (and ``T``,
    ``p``) of the problem's definition with node states rolled out by the same
    flow, as seqcvx's default, so at convergence both solve the same
    finite-dimensional NLP.  The problems (``/work/notes/specs_issue9.md``):

    ================================= ============================================================
    kind                              problem
    ================================= ============================================================
    ``car``                           the electric car, |i| <= 150 A at the nodes
    ``van_der_pol``                   the Van der Pol oscillator driven to the origin
    ``unicycle``                      P1: around two circular keep-out zones, least effort
    ``rocket_landing``                P2: 3-DoF powered descent, least fuel, free final time
    ``min_time_double_integrator``    P3: rest to rest over 1 m in least time, ``|a| <= 1``
    ``car_gear_ratio``                P4: the car with its gear ratio ``K_r`` free in [5, 20]
    ``car_between_nodes``             P5: the car with |i| <= 150 A also at every RK4 substep
    ``brachistochrone``               P6: the brachistochrone with a free final time
    ``robot_arm``                     issue 10: COPS 3.0's robot arm, least time
    ``particle_steering``             issue 10: COPS 3.0's particle steering, least time
    ``goddard_rocket``                issue 10: COPS 3.0's Goddard rocket, greatest altitude, free T
    ``catalyst_mixing``               issue 10: COPS 3.0's catalyst mixing
    ``pendulum_swing_up``             issue 10: the pendulum swing-up, least torque effort
    ``obstacle_free_unicycle``        issue 10: P1 without its keep-out zones
    ``double_integrator_feasibility`` issue 10: rest to rest in 3 s, ``|a| <= 1``, objective 0
    ================================= ============================================================

    The issue-10 kinds are written here from their sources (COPS 3.0's AMPL models, the
    issue), independently of the seqcvx models in ``seqcvx.models`` they are judged on; only
    the starting guesses are taken from there (``goddard_guess``, ``arch_guess``: the
    problems' own guesses where seqcvx's default is degenerate).

    Every answer of a kind that seqcvx has a model for (:data:`SEQCVX_MODELS`) is
    judged by the same re-simulation as seqcvx's own (``simulation``);
    :func:`shooting_nlp.dense_resimulation` integrates any kind's controls with
    DOP853 on a dense grid, independent of seqcvx.

``gekko_car(N)``
    The seed's tool: GEKKO ``IMODE=6`` on ``N + 1`` time points, local APOPT/IPOPT
    executable (``remote=False``).  GEKKO discretises by its own collocation, so
    its optimum is not the optimum of our discretisation; its controls, taken
    as ZOH on our grid, are re-simulated by :func:`seqcvx.simulate`.

Import with ``examples/`` on ``sys.path``: ``from references import casadi_ipopt``.
"""

from __future__ import annotations

import importlib.util
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

import seqcvx
from seqcvx import models
from seqcvx.models import arch_guess, goddard_guess
from seqcvx.models.car import CarParameters
from seqcvx.models.pendulum import pendulum_substeps

try:  # the CasADi reference is optional (pip install 'seqcvx[compare]'); GEKKO's works without it
    import casadi as ca
    from shooting_nlp import ShootingProblem, constraint_violations, shooting_flow, solve_shooting
except ImportError:  # pragma: no cover - exercised only where casadi is missing
    ca = None

__all__ = ["ReferenceResult", "ReferenceUnavailable", "KINDS", "PROBLEMS", "SEQCVX_MODELS", "make_problem",
           "reference_problem", "casadi_flow", "casadi_ipopt", "gekko_car", "have_casadi", "have_gekko",
           "UNICYCLE_ZONES", "ROCKET", "BRACHISTOCHRONE", "REFERENCE_ONLY", "GEAR_RATIO_BOUNDS"]

#: The seqcvx model each reference kind is judged on, called as ``make(N, **kw)``; None while seqcvx has none.
SEQCVX_MODELS: dict[str, Callable[..., seqcvx.Problem] | None] = {
    "car": seqcvx.electric_car,
    "van_der_pol": seqcvx.van_der_pol,
    "unicycle": models.unicycle_keep_out,
    "rocket_landing": models.rocket_landing,
    "min_time_double_integrator": models.min_time_double_integrator,
    "car_gear_ratio": lambda N, **kw: seqcvx.electric_car(N, gear_ratio_bounds=GEAR_RATIO_BOUNDS, **kw),
    "car_between_nodes": lambda N, **kw: seqcvx.electric_car(N, between_nodes=True, **kw),
    "brachistochrone": models.brachistochrone,
    "robot_arm": models.robot_arm,
    "particle_steering": models.particle_steering,
    "goddard_rocket": models.goddard_rocket,
    "catalyst_mixing": models.catalyst_mixing,
    "pendulum_swing_up": models.pendulum_swing_up,
    "obstacle_free_unicycle": models.obstacle_free_unicycle,
    "double_integrator_feasibility": models.double_integrator_feasibility,
}
#: Options of a reference that make it another problem than the seqcvx model (which then has no model).
REFERENCE_ONLY: dict[str, set[str]] = {"unicycle": {"final_x"}, "rocket_landing": {"time_guess"}}
#: The free gear ratio's bounds of the kind "car_gear_ratio".
GEAR_RATIO_BOUNDS = (5.0, 20.0)
#: Every problem kind of :func:`casadi_ipopt`.
KINDS = tuple(SEQCVX_MODELS)
#: compare_solvers.py's problems (its table and figures are the car's and the oscillator's).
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
        Node times [s] (uniform on ``[0, final_time]``).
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
        The solver's own verdict.
    message : str
        The solver's status string.
    simulation : seqcvx.Simulation or None
        ``seqcvx.simulate(problem, u, x_nodes=x)``; None for a kind seqcvx has no model for yet.
    solve_time : float
        Wall time of the solver call alone [s].
    iterations : int
        Solver iterations (NaN-free: -1 when unknown).
    simulation_time : float
        Wall time of the re-simulation [s] (not part of ``wall_time``).
    details : dict
        Solver-specific extras (build time, status strings, ...).
    final_time : float
        The final time T [s]: optimal where it is free, else the fixed horizon.
    parameters : ndarray, shape (n_p,)
        Optimal static parameters (empty when there are none).
    violations : dict of str to float
        What the answer violates on the transcription (CasADi only): see
        :func:`shooting_nlp.constraint_violations` (defects, state bounds and path
        constraints at the nodes and at the RK4 substep states, ...).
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
    simulation: seqcvx.Simulation | None
    solve_time: float = float("nan")
    iterations: int = -1
    simulation_time: float = float("nan")
    details: dict[str, Any] = field(default_factory=dict)
    final_time: float = float("nan")
    parameters: np.ndarray = field(default_factory=lambda: np.zeros(0))
    violations: dict[str, float] = field(default_factory=dict)


def have_casadi() -> bool:
    """Whether casadi can be imported."""
    return importlib.util.find_spec("casadi") is not None


def have_gekko() -> bool:
    """Whether gekko can be imported."""
    return importlib.util.find_spec("gekko") is not None


def _check_kind(problem_kind: str) -> None:
    if problem_kind not in SEQCVX_MODELS:
        raise ValueError(f"'problem_kind' must be one of {KINDS}, got {problem_kind!r}.")


def make_problem(problem_kind: str, N: int, **kw: Any) -> seqcvx.Problem | None:
    """The seqcvx problem a reference is judged on, or None while seqcvx has no model of that kind.

    Parameters
    ----------
    problem_kind : str
        One of :data:`KINDS`.
    N : int
        Number of ZOH intervals.
    **kw
        Passed to the model (:data:`SEQCVX_MODELS`).

    Returns
    -------
    seqcvx.Problem or None
        None for a kind without a model, or with one of its :data:`REFERENCE_ONLY` options.
    """
    _check_kind(problem_kind)
    make = SEQCVX_MODELS[problem_kind]
    if make is None or set(kw) & REFERENCE_ONLY.get(problem_kind, set()):
        return None  # no model, or a variant of the reference that the model does not have
    return make(N, **kw)


# --------------------------------------------------------------------------------------
# The problems (symbolic, CasADi), exactly those of seqcvx's models / specs_issue9.md
# --------------------------------------------------------------------------------------

def _split_car_kwargs(kw: dict[str, Any]) -> tuple[dict[str, Any], dict[str, float]]:
    """Separate electric_car's own options from CarParameters overrides."""
    options = {k: kw[k] for k in ("distance", "duration", "current_limit", "substeps") if k in kw}
    parameters = {k: v for k, v in kw.items() if k not in options}
    return options, parameters


def _car(N: int, *, free_gear_ratio: bool = False, between_nodes: bool = False, **kw: Any) -> ShootingProblem:
    """The electric car (README, design.md); with ``free_gear_ratio`` ``K_r`` is a parameter in [5, 20]."""
    options, overrides = _split_car_kwargs(kw)
    if free_gear_ratio and "K_r" in overrides:
        raise ValueError("'K_r' is the free parameter of 'car_gear_ratio' (guess 10, bounds [5, 20]); do not set it.")
    c = CarParameters(**overrides)
    distance = float(options.get("distance", 100.0))
    limit = float(options.get("current_limit", 150.0))

    def dynamics(x: Any, u: Any, p: Any) -> Any:
        K_r = p[0] if free_gear_ratio else c.K_r
        gain = K_r**2 / (c.M * c.r**2)
        drag = 0.5 * c.rho * c.S * c.C_x * c.r**2 / K_r**2
        i, w, v = x[0], x[1], u[0]
        return ca.vertcat(
            (v * c.V_b - c.R_m * i - c.K_m * w) / c.L_m,
            gain * (c.K_m * i - (c.r / K_r) * (c.M * c.g * c.K_f + drag * w**2)),
            w * c.r / K_r,
            (v * i * c.V_b + c.R_b * i**2) / 1000.0,
        )

    return ShootingProblem(
        name="electric car", x0=np.zeros(4), n_u=1, N=N, horizon=float(options.get("duration", 10.0)),
        dynamics=dynamics, objective=lambda X, U, T, P: X[3, N], substeps=options.get("substeps"),
        terminal={2: distance}, between_nodes=between_nodes,
        x_bounds=([-limit, -np.inf, -np.inf, -np.inf], [limit, np.inf, np.inf, np.inf]),
        u_bounds=([-1.0], [1.0]),
        n_p=1 if free_gear_ratio else 0,
        p_bounds=([GEAR_RATIO_BOUNDS[0]], [GEAR_RATIO_BOUNDS[1]]) if free_gear_ratio else None,
        p_guess=[c.K_r] if free_gear_ratio else None,
    )


def _van_der_pol(N: int, *, horizon: float = 4.0, mu: float = 1.0, x0: Any = (1.0, 0.0),
                 control_limit: float = 1.0) -> ShootingProblem:
    """seqcvx.van_der_pol: ``dt (sum_{k>=1} |x_k|^2 + sum_k u_k^2)``, ``x(T) = 0``, ``|u| <= control_limit``."""
    return ShootingProblem(
        name="Van der Pol", x0=np.asarray(x0, dtype=float), n_u=1, N=N, horizon=float(horizon),
        dynamics=lambda x, u, p: ca.vertcat(x[1], mu * (1.0 - x[0] * x[0]) * x[1] - x[0] + u[0]),
        objective=lambda X, U, T, P: (T / N) * (ca.sumsqr(X[:, 1:]) + ca.sumsqr(U)),
        terminal={0: 0.0, 1: 0.0}, u_bounds=([-control_limit], [control_limit]),
    )


#: P1's keep-out zones (centre x, centre y, radius) [m].
UNICYCLE_ZONES = models.KEEP_OUT_ZONES


def _unicycle(N: int, *, final_x: float | None = 10.0, substeps: int | None = None) -> ShootingProblem:
    """P1: constant speed 1 m/s, turn rate |omega| <= 1, (0, 0, 0) to (final_x, 0, 0) in 12 s, two keep-out zones.

    ``final_x=None`` leaves x(T) free.  With x(T) = 10 the straight-line guess (x(T) = 12) has
    rank-deficient linearised dynamics (x moves only to second order in theta there).
    """
    speed = 1.0
    terminal = {1: 0.0, 2: 0.0} if final_x is None else {0: float(final_x), 1: 0.0, 2: 0.0}
    return ShootingProblem(
        name="unicycle", x0=np.zeros(3), n_u=1, N=N, horizon=12.0, substeps=substeps,
        dynamics=lambda x, u, p: ca.vertcat(speed * ca.cos(x[2]), speed * ca.sin(x[2]), u[0]),
        objective=lambda X, U, T, P: (T / N) * ca.sumsqr(U),
        terminal=terminal, u_bounds=([-1.0], [1.0]),
        path=lambda x, u, p: ca.vertcat(*[r**2 - (x[0] - cx) ** 2 - (x[1] - cy) ** 2 for cx, cy, r in UNICYCLE_ZONES]),
        path_names=("zone 1", "zone 2"),
    )


#: P2's constants (the model's own: the reference solves the same problem, with its own dynamics and solver).
ROCKET = models.ROCKET


def _rocket_landing(N: int, *, time_guess: float = ROCKET["time_guess"],
                    substeps: int | None = None) -> ShootingProblem:
    """P2: 3-DoF powered descent, least fuel, ``rho_1 <= ||T_c|| <= rho_2``, glide slope, T in [10, 100] s.

    The glide slope ``tan(30 deg) ||(r_x, r_y)|| <= r_z`` is written as the equivalent smooth pair
    ``tan^2 (r_x^2 + r_y^2) - r_z^2 <= 0``, ``-r_z <= 0`` (no kink at the origin) on nodes 1..N-1:
    nodes 0 and N are fixed and satisfy it (node N is its apex, r = 0).  The thrust upper
    bound is ``||T_c||^2 <= rho_2^2``; the lower bound is the nonconvex path constraint
    ``rho_1 - ||T_c|| <= 0`` in newtons.  ``time_guess``: the guessed T (the specification's 50 s
    fails at N = 100, 60 s converges at N = 20, 50 and 100).
    """
    c = ROCKET
    x0 = np.r_[c["position"], c["velocity"], c["wet_mass"]]
    tan2 = math.tan(c["glide_slope"]) ** 2
    if not tan2 * (x0[0] ** 2 + x0[1] ** 2) <= x0[2] ** 2:
        raise ValueError("the rocket's initial position is outside its glide-slope cone")

    def dynamics(x: Any, u: Any, p: Any) -> Any:
        return ca.vertcat(x[3], x[4], x[5], u[0] / x[6], u[1] / x[6], u[2] / x[6] - c["gravity"],
                          -c["alpha"] * ca.norm_2(u))

    def inequalities(X: Any, U: Any, T: Any, P: Any) -> list[Any]:
        r = X[:3, 1:N]
        return [ca.sum1(U**2) - c["rho_2"] ** 2, tan2 * (r[0, :] ** 2 + r[1, :] ** 2) - r[2, :] ** 2, -r[2, :]]

    return ShootingProblem(
        name="rocket landing", x0=x0, n_u=3, N=N, horizon=tuple(c["horizon"]), substeps=substeps,
        dynamics=dynamics, objective=lambda X, U, T, P: x0[6] - X[6, N],
        terminal=dict.fromkeys(range(6), 0.0), inequalities=inequalities,
        path=lambda x, u, p: c["rho_1"] - ca.norm_2(u), path_names=("thrust lower bound",),
        x_bounds=([-np.inf] * 6 + [c["dry_mass"]], [np.inf] * 7),
        u_guess=np.tile([0.0, 0.0, x0[6] * c["gravity"]], (N, 1)), T_guess=time_guess,
    )


def _min_time_double_integrator(N: int, *, substeps: int | None = None) -> ShootingProblem:
    """P3: ``p' = v, v' = a``, ``|a| <= 1``, rest at 0 to rest at 1 m, least T in [0.1, 10] s (guess 5 s, a = 0)."""
    return ShootingProblem(
        name="minimum-time double integrator", x0=np.zeros(2), n_u=1, N=N, horizon=(0.1, 10.0), substeps=substeps,
        dynamics=lambda x, u, p: ca.vertcat(x[1], u[0]), objective=lambda X, U, T, P: T,
        terminal={0: 1.0, 1: 0.0}, u_bounds=([-1.0], [1.0]), T_guess=5.0,
    )


#: P6's end point [m] (y downward) and gravity [m/s^2].
BRACHISTOCHRONE = {"x_final": 2.0, "y_final": 1.0, "gravity": 9.81}


def _brachistochrone(N: int, *, substeps: int | None = None) -> ShootingProblem:
    """P6: least T in [0.1, 10] t_line from rest at (0, 0) to (2, 1), 0 <= theta <= pi (guess: the chord)."""
    b = BRACHISTOCHRONE
    t_line = models.straight_line_time(**b)
    g = b["gravity"]
    return ShootingProblem(
        name="brachistochrone", x0=np.zeros(3), n_u=1, N=N, horizon=(0.1 * t_line, 10.0 * t_line),
        substeps=substeps,
        dynamics=lambda x, u, p: ca.vertcat(x[2] * ca.sin(u[0]), x[2] * ca.cos(u[0]), g * ca.cos(u[0])),
        objective=lambda X, U, T, P: T, terminal={0: b["x_final"], 1: b["y_final"]},
        u_bounds=([0.0], [math.pi]),
        u_guess=np.full((N, 1), math.atan2(b["x_final"], b["y_final"])), T_guess=t_line,
    )


# --------------------------------------------------------------------------------------
# Issue 10's test set (seqcvx.models): each written here from its source, independently of the model
# --------------------------------------------------------------------------------------

def _robot_arm(N: int, *, horizon: tuple[float, float] = (0.1, 10.0)) -> ShootingProblem:
    """COPS 3.0's robot arm: least T, ``L rho'' = u_rho``, ``I_theta theta'' = u_theta``, ``I_phi phi'' = u_phi``."""
    L = 5.0

    def dynamics(x: Any, u: Any, p: Any) -> Any:
        rho, phi = x[0], x[2]
        inertia = ((L - rho) ** 3 + rho**3) / 3.0
        return ca.vertcat(x[3], x[4], x[5], u[0] / L, u[1] / (inertia * ca.sin(phi) ** 2), u[2] / inertia)

    return ShootingProblem(
        name="robot arm", x0=np.array([4.5, 0.0, math.pi / 4, 0.0, 0.0, 0.0]), n_u=3, N=N, horizon=horizon,
        dynamics=dynamics, objective=lambda X, U, T, P: T,
        terminal={0: 4.5, 1: 2 * math.pi / 3, 2: math.pi / 4, 3: 0.0, 4: 0.0, 5: 0.0},
        x_bounds=([0.0, -math.pi, 0.0, -np.inf, -np.inf, -np.inf], [L, math.pi, math.pi, np.inf, np.inf, np.inf]),
        u_bounds=([-1.0] * 3, [1.0] * 3), T_guess=0.5 * (horizon[0] + horizon[1]),
    )


def _particle_steering(N: int, *, horizon: tuple[float, float] = (0.1, 10.0)) -> ShootingProblem:
    """COPS 3.0's particle steering: least T, thrust 100 at the angle u, to x2 = 5, x3 = 45, x4 = 0."""
    return ShootingProblem(
        name="particle steering", x0=np.zeros(4), n_u=1, N=N, horizon=horizon,
        dynamics=lambda x, u, p: ca.vertcat(x[2], x[3], 100.0 * ca.cos(u[0]), 100.0 * ca.sin(u[0])),
        objective=lambda X, U, T, P: T, terminal={1: 5.0, 2: 45.0, 3: 0.0},
        u_bounds=([-math.pi / 2], [math.pi / 2]), T_guess=0.5 * (horizon[0] + horizon[1]),
    )


def _goddard_rocket(N: int, *, horizon: tuple[float, float] = (0.1, 1.0)) -> ShootingProblem:
    """COPS 3.0's Goddard rocket: greatest h(T) (cost -h(T)), m(T) = 0.6, from seqcvx's goddard_guess."""
    h_0, m_0, g_0 = 1.0, 1.0, 1.0
    c, D_c, T_max, m_f = 0.5 * math.sqrt(g_0 * h_0), 0.5 * 620.0 * m_0 / g_0, 3.5 * m_0 * g_0, 0.6 * m_0

    def dynamics(x: Any, u: Any, p: Any) -> Any:
        h, v, m = x[0], x[1], x[2]
        drag = D_c * v**2 * ca.exp(-500.0 * (h - h_0) / h_0)
        return ca.vertcat(v, (u[0] - drag) / m - g_0 * (h_0 / h) ** 2, -u[0] / c)

    guess = goddard_guess(N)
    return ShootingProblem(
        name="Goddard rocket", x0=np.array([h_0, 0.0, m_0]), n_u=1, N=N, horizon=horizon,
        dynamics=dynamics, objective=lambda X, U, T, P: -X[0, N], terminal={2: m_f},
        x_bounds=([h_0, 0.0, m_f], [np.inf, np.inf, m_0]), u_bounds=([0.0], [T_max]),
        u_guess=guess["u"], T_guess=guess["final_time"],
    )


def _catalyst_mixing(N: int) -> ShootingProblem:
    """COPS 3.0's catalyst mixing: least -1 + x1(1) + x2(1), 0 <= u <= 1 (guess 1/2)."""
    return ShootingProblem(
        name="catalyst mixing", x0=np.array([1.0, 0.0]), n_u=1, N=N, horizon=1.0,
        dynamics=lambda x, u, p: ca.vertcat(u[0] * (10.0 * x[1] - x[0]),
                                            u[0] * (x[0] - 10.0 * x[1]) - (1.0 - u[0]) * x[1]),
        objective=lambda X, U, T, P: -1.0 + X[0, N] + X[1, N], u_bounds=([0.0], [1.0]),
        u_guess=np.full((N, 1), 0.5),
    )


def _pendulum_swing_up(N: int, *, duration: float = 8.0, torque_limit: float = 3.0) -> ShootingProblem:
    """The pendulum swing-up: least (T / N) sum tau^2, theta'' = tau - 9.81 sin(theta), (0, 0) to (pi, 0)."""
    return ShootingProblem(
        name="pendulum swing-up", x0=np.zeros(2), n_u=1, N=N, horizon=float(duration),
        dynamics=lambda x, u, p: ca.vertcat(x[1], u[0] / (1.0 * 1.0**2) - (9.81 / 1.0) * ca.sin(x[0])),
        objective=lambda X, U, T, P: (T / N) * ca.sumsqr(U), terminal={0: math.pi, 1: 0.0},
        u_bounds=([-torque_limit], [torque_limit]), substeps=pendulum_substeps(N),
    )


def _obstacle_free_unicycle(N: int) -> ShootingProblem:
    """P1 without its keep-out zones, from seqcvx's arch_guess (the straight line is degenerate)."""
    spec = _unicycle(N)
    return replace(spec, name="obstacle-free unicycle", path=None, path_names=(), u_guess=arch_guess(N))


def _double_integrator_feasibility(N: int, *, distance: float = 1.0, duration: float = 3.0) -> ShootingProblem:
    """Rest to rest over ``distance`` in ``duration``, ``|a| <= 1``, objective 0 (guess a = 0)."""
    return ShootingProblem(
        name="double integrator feasibility", x0=np.zeros(2), n_u=1, N=N, horizon=float(duration),
        dynamics=lambda x, u, p: ca.vertcat(x[1], u[0]), objective=lambda X, U, T, P: 0.0,
        terminal={0: distance, 1: 0.0}, u_bounds=([-1.0], [1.0]),
    )


_DEFINITIONS: dict[str, Callable[..., ShootingProblem]] = {
    "car": _car,
    "van_der_pol": _van_der_pol,
    "unicycle": _unicycle,
    "rocket_landing": _rocket_landing,
    "min_time_double_integrator": _min_time_double_integrator,
    "car_gear_ratio": lambda N, **kw: _car(N, free_gear_ratio=True, **kw),
    "car_between_nodes": lambda N, **kw: _car(N, between_nodes=True, **kw),
    "brachistochrone": _brachistochrone,
    "robot_arm": _robot_arm,
    "particle_steering": _particle_steering,
    "goddard_rocket": _goddard_rocket,
    "catalyst_mixing": _catalyst_mixing,
    "pendulum_swing_up": _pendulum_swing_up,
    "obstacle_free_unicycle": _obstacle_free_unicycle,
    "double_integrator_feasibility": _double_integrator_feasibility,
}


def reference_problem(problem_kind: str, N: int, **kw: Any) -> ShootingProblem:
    """The NLP that :func:`casadi_ipopt` solves for ``problem_kind``, as a :class:`shooting_nlp.ShootingProblem`.

    Parameters
    ----------
    problem_kind : str
        One of :data:`KINDS`.
    N : int
        Number of ZOH intervals.
    **kw
        The car kinds: ``distance``, ``duration``, ``current_limit``, ``substeps`` and
        :class:`seqcvx.models.CarParameters` overrides (not ``K_r`` for
        ``"car_gear_ratio"``); ``"van_der_pol"``: ``horizon``, ``mu``, ``x0``,
        ``control_limit``; ``"unicycle"``: ``final_x`` (None: x(T) free) and
        ``substeps``; ``"rocket_landing"``: ``time_guess`` and ``substeps``; ``"robot_arm"``,
        ``"particle_steering"``, ``"goddard_rocket"``: ``horizon`` (the bounds of T);
        ``"pendulum_swing_up"``: ``duration``, ``torque_limit``; ``"double_integrator_feasibility"``:
        ``distance``, ``duration``; ``"catalyst_mixing"`` and ``"obstacle_free_unicycle"``: none
        (the issue-10 kinds take exactly their seqcvx model's options); the others: ``substeps``.

    Returns
    -------
    ShootingProblem
    """
    _check_kind(problem_kind)
    if ca is None:
        raise ReferenceUnavailable("casadi is not installed (pip install 'seqcvx[compare]' or casadi).")
    return _DEFINITIONS[problem_kind](N, **kw)


def casadi_flow(problem: seqcvx.Problem, problem_kind: str, **kw: Any):
    """ONE CasADi function ``F(x, u) -> x_next``: ``problem.substeps`` RK4 steps over ``problem.dt``.

    Exactly the scheme of :func:`seqcvx.transcription.discretize.flow` (same step length, same stages): the flow of
    :func:`shooting_nlp.shooting_flow` at the problem's horizon (fixed-horizon kinds without parameters).

    Parameters
    ----------
    problem : seqcvx.Problem
        The seqcvx problem (its ``N``, ``substeps`` and ``horizon`` are used).
    problem_kind : str
        Its kind (``"car"``, ``"van_der_pol"``, ...).
    **kw
        As for :func:`reference_problem`.

    Returns
    -------
    casadi.Function
    """
    spec = reference_problem(problem_kind, problem.N, **kw)
    if spec.free_time or spec.n_p:
        raise ValueError(f"casadi_flow is for fixed-horizon kinds without parameters, not {problem_kind!r}; "
                         "use shooting_nlp.shooting_flow(reference_problem(...)).")
    spec = replace(spec, substeps=problem.substeps, horizon=float(problem.horizon))
    F = shooting_flow(spec)
    x, u = ca.SX.sym("x", problem.n_x), ca.SX.sym("u", problem.n_u)
    return ca.Function("flow", [x, u], [F(x, u, ca.SX(0, 1), spec.horizon)], ["x", "u"], ["x_next"])


def _resimulate(problem: seqcvx.Problem | None, x: np.ndarray, u: np.ndarray, final_time: float,
                parameters: np.ndarray) -> seqcvx.Simulation | None:
    """seqcvx's own re-simulation of a reference answer (at its final time and parameters where they are free);
    None while seqcvx has no model of its kind."""
    if problem is None:
        return None
    return seqcvx.simulate(problem, u, x_nodes=x, final_time=final_time if problem.free_final_time else None,
                           parameters=parameters if problem.n_p else None)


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
    """Solve the problem ``problem_kind`` on ``N`` ZOH intervals with CasADi + IPOPT.

    Multiple shooting (:func:`shooting_nlp.solve_shooting` on
    :func:`reference_problem`): node states, controls, a free final time and
    parameters are the variables, the defects ``F(x_k, u_k, p, T) - x_{k+1}``
    are equality constraints (``F`` mapped over the intervals), state bounds
    hold at the nodes, path constraints at the N + 1 points, ``x_0`` is fixed
    and the terminal conditions are bounds on the last node.  IPOPT with its
    exact Hessian.

    Parameters
    ----------
    problem_kind : str
        One of :data:`KINDS`.
    N : int
        Number of ZOH intervals.
    tol : float
        IPOPT ``tol``.
    max_iter : int
        IPOPT ``max_iter``.
    expand : bool
        Expand the NLP to SX before creating the solver (CasADi ``expand``).
    ipopt_options : dict, optional
        Extra ``ipopt.*`` options (keys without the ``ipopt.`` prefix).
    **kw
        As for :func:`reference_problem` (and passed to the seqcvx model).

    Returns
    -------
    ReferenceResult
        ``wall_time`` covers the whole call (problem definition, initial guess,
        NLP construction, ``nlpsol`` creation and the solve), ``solve_time`` the
        solver call alone; ``simulation`` is None for kinds seqcvx has no model
        of yet.
    """
    if not have_casadi():
        raise ReferenceUnavailable("casadi is not installed (pip install 'seqcvx[compare]' or casadi).")
    start = time.perf_counter()
    spec = reference_problem(problem_kind, N, **kw)
    solution = solve_shooting(spec, tol=tol, max_iter=max_iter, expand=expand, ipopt_options=ipopt_options)
    wall = time.perf_counter() - start

    violations = constraint_violations(spec, solution.x, solution.u, solution.final_time, solution.parameters)
    sim_start = time.perf_counter()
    simulation = _resimulate(make_problem(problem_kind, N, **kw), solution.x, solution.u, solution.final_time,
                             solution.parameters)
    sim_time = time.perf_counter() - sim_start
    return ReferenceResult(
        name="casadi", N=N, t=np.linspace(0.0, solution.final_time, N + 1), x=solution.x, u=solution.u,
        cost=solution.cost, wall_time=wall, success=solution.success, message=solution.status,
        simulation=simulation, solve_time=solution.solve_time, iterations=solution.iterations,
        simulation_time=sim_time if simulation is not None else float("nan"),
        details={"build_time": solution.build_time, "nlpsol_time": solution.nlpsol_time,
                 "max_defect": violations["defect"], "substeps": spec.substeps},
        final_time=solution.final_time, parameters=solution.parameters, violations=violations,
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
                                   simulation=simulation, final_time=duration)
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
        final_time=duration,
    )
