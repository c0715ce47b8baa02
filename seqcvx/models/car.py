"""The electric car: drive ``distance`` metres in ``duration`` seconds on the least battery energy.

States ``(i, omega, x, e)``: motor current [A], wheel angular speed [rad/s],
position [m] and consumed battery energy [kJ]; control ``p`` in [-1, 1] scales
the battery voltage.  The model and parameters are those of the seed document.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..errors import ProblemDefinitionError
from ..problem.problem import Problem

__all__ = ["CarParameters", "PARAMETER_UNITS", "SEED_PANELS", "electric_car", "seed_pulse"]

#: The seed document's figure layout: p; i and omega; x; e (for :func:`seqcvx.results.plots.plot_panels`).
SEED_PANELS: tuple[tuple[str, ...], ...] = (("p",), ("i", "omega"), ("x",), ("e",))

#: Unit and meaning of every car parameter.
PARAMETER_UNITS: dict[str, tuple[str, str]] = {
    "R_b": ("Ohm", "battery internal resistance"),
    "V_b": ("V", "battery voltage"),
    "R_m": ("Ohm", "motor resistance"),
    "K_m": ("N m/A", "motor torque constant"),
    "L_m": ("H", "motor inductance"),
    "r": ("m", "wheel radius"),
    "K_r": ("-", "gear reduction ratio"),
    "M": ("kg", "mass"),
    "g": ("m/s^2", "gravity"),
    "K_f": ("-", "rolling friction coefficient"),
    "rho": ("kg/m^3", "air density"),
    "S": ("m^2", "frontal area"),
    "C_x": ("-", "drag coefficient"),
}


@dataclass(frozen=True)
class CarParameters:
    """Physical parameters of the car; the defaults are the seed document's.

    Voltage, motor constant, inductance, radius, ratio, mass and gravity must be
    positive; the resistances, friction and aerodynamic terms non-negative.  The
    units and meanings are also in :data:`PARAMETER_UNITS`.

    Attributes
    ----------
    R_b : float
        Battery internal resistance [Ohm], >= 0.
    V_b : float
        Battery voltage [V], > 0.
    R_m : float
        Motor resistance [Ohm], >= 0.
    K_m : float
        Motor torque constant [N m/A], > 0.
    L_m : float
        Motor inductance [H], > 0.
    r : float
        Wheel radius [m], > 0.
    K_r : float
        Gear reduction ratio [-], > 0.
    M : float
        Mass [kg], > 0.
    g : float
        Gravity [m/s^2], > 0.
    K_f : float
        Rolling friction coefficient [-], >= 0.
    rho : float
        Air density [kg/m^3], >= 0.
    S : float
        Frontal area [m^2], >= 0.
    C_x : float
        Drag coefficient [-], >= 0.

    Raises
    ------
    ProblemDefinitionError
        If a parameter is not a finite number or is out of its range.
    """

    R_b: float = 0.05
    V_b: float = 150.0
    R_m: float = 0.03
    K_m: float = 0.27
    L_m: float = 0.05
    r: float = 0.33
    K_r: float = 10.0
    M: float = 250.0
    g: float = 9.81
    K_f: float = 0.03
    rho: float = 1.293
    S: float = 2.0
    C_x: float = 0.4

    def __post_init__(self) -> None:
        non_negative = {"R_b", "R_m", "K_f", "rho", "S", "C_x"}
        for item in fields(self):
            value = getattr(self, item.name)
            unit, meaning = PARAMETER_UNITS[item.name]
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ProblemDefinitionError(f"car parameter '{item.name}' ({meaning}) must be a finite number.")
            if item.name in non_negative and value < 0:
                raise ProblemDefinitionError(
                    f"car parameter '{item.name}' ({meaning}) must be >= 0 {unit}, got {value}.")
            if item.name not in non_negative and value <= 0:
                raise ProblemDefinitionError(
                    f"car parameter '{item.name}' ({meaning}) must be > 0 {unit}, got {value}.")


class _CarDynamics:
    """The car's right-hand side and its analytic Jacobians, vectorised over rows."""

    def __init__(self, c: CarParameters) -> None:
        self.c = c

    def _rates(self, x: np.ndarray, u: np.ndarray, K: np.ndarray | float) -> np.ndarray:
        """``dx/dt`` of every row with the gear ratio ``K`` (a number, or one per row)."""
        c = self.c
        gain, drag = K**2 / (c.M * c.r**2), 0.5 * c.rho * c.S * c.C_x * c.r**2 / K**2
        i, w, p = x[:, 0], x[:, 1], u[:, 0]
        dx = np.empty_like(x, dtype=np.result_type(x, u, K))
        dx[:, 0] = (p * c.V_b - c.R_m * i - c.K_m * w) / c.L_m
        dx[:, 1] = gain * (c.K_m * i - (c.r / K) * (c.M * c.g * c.K_f + drag * w * w))
        dx[:, 2] = w * (c.r / K)
        dx[:, 3] = (p * i * c.V_b + c.R_b * i * i) / 1000.0
        return dx

    def _derivatives(self, x: np.ndarray, u: np.ndarray, K: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of every row with the gear ratio ``K`` (a number, or one per row)."""
        c = self.c
        gain, drag = K**2 / (c.M * c.r**2), 0.5 * c.rho * c.S * c.C_x * c.r**2 / K**2
        i, w, p = x[:, 0], x[:, 1], u[:, 0]
        A = np.zeros((x.shape[0], 4, 4))
        A[:, 0, 0] = -c.R_m / c.L_m
        A[:, 0, 1] = -c.K_m / c.L_m
        A[:, 1, 0] = gain * c.K_m
        A[:, 1, 1] = -gain * (c.r / K) * 2.0 * drag * w
        A[:, 2, 1] = c.r / K
        A[:, 3, 0] = (p * c.V_b + 2.0 * c.R_b * i) / 1000.0
        B = np.zeros((x.shape[0], 4, 1))
        B[:, 0, 0] = c.V_b / c.L_m
        B[:, 3, 0] = i * c.V_b / 1000.0
        return A, B

    def __call__(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self._rates(x, u, self.c.K_r)

    def jacobians(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of the car with its fixed gear ratio, shapes (K, 4, 4) and (K, 4, 1)."""
        return self._derivatives(x, u, self.c.K_r)


class _FreeGearCar(_CarDynamics):
    """The car with its gear ratio ``K_r`` a static parameter: ``f(x, u, p)``, ``p = (K_r,)`` per row."""

    def __call__(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self._rates(x, u, p[:, 0])

    def jacobians(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C)``, ``C = df/dK_r`` of shape (K, 4, 1).

        With ``a = r M g K_f``, ``b = ½ rho S C_x r^3`` and ``c_1 = 1 / (M r^2)``,
        ``dω/dt = c_1 K_m K^2 i - c_1 a K - c_1 b ω^2 / K`` and ``dx/dt = ω r / K``.
        """
        c, K, i, w = self.c, p[:, 0], x[:, 0], x[:, 1]
        A, B = self._derivatives(x, u, K)
        c1, a, b = 1.0 / (c.M * c.r**2), c.r * c.M * c.g * c.K_f, 0.5 * c.rho * c.S * c.C_x * c.r**3
        C = np.zeros((x.shape[0], 4, 1))
        C[:, 1, 0] = c1 * (2.0 * c.K_m * K * i - a + b * w * w / K**2)
        C[:, 2, 0] = -w * c.r / K**2
        return A, B, C


def seed_pulse(N: int = 100, *, duration: float = 10.0) -> np.ndarray:
    """The seed's initial voltage pulse on N ZOH intervals: ``p = 100/150`` on 1-1.9 s, else 0.

    Interval k carries the pulse when its start time ``k * duration / N`` lies in [1, 1.9) s.

    Parameters
    ----------
    N : int
        Number of ZOH intervals.
    duration : float
        Horizon T [s]; the intervals are ``duration / N`` long.

    Returns
    -------
    ndarray, shape (N, 1)
        The control ``p`` [-] on each interval.
    """
    start = np.arange(N) * (duration / N)
    on = (start >= 1.0 - 1e-9) & (start < 1.9 - 1e-9)
    return np.where(on, 100.0 / 150.0, 0.0)[:, None]


def electric_car(
    N: int = 100,
    *,
    distance: float = 100.0,
    duration: float = 10.0,
    current_limit: float = 150.0,
    analytic_jacobians: bool = True,
    substeps: int | None = None,
    between_nodes: bool = False,
    gear_ratio_bounds: tuple[float, float] | None = None,
    **parameters: float,
) -> Problem:
    """The electric-car minimum-energy problem as a :class:`~seqcvx.Problem`.

    Minimise ``e(T)`` subject to the car dynamics from rest, ``x(T) = distance``,
    ``|i| <= current_limit`` at the nodes and ``|p| <= 1``.

    Parameters
    ----------
    N : int
        Number of ZOH intervals.
    distance : float
        Distance to cover [m], > 0.
    duration : float
        Time to cover it, T [s], > 0.
    current_limit : float
        Bound on the motor current [A], > 0.
    analytic_jacobians : bool
        Give the exact Jacobians to the problem (else complex step).
    substeps : int, optional
        Runge-Kutta steps per interval (see :class:`~seqcvx.Problem`).
    between_nodes : bool
        Keep ``|i| <= current_limit`` between the nodes too (see :class:`~seqcvx.Problem`): the
        hardware limit in continuous time, not only at the nodes.
    gear_ratio_bounds : (float, float), optional
        Make the gear ratio ``K_r`` a static design parameter within these bounds (``0 <`` low
        ``<=`` high), guessed at ``K_r`` (the default 10 or the override): which ratio drives the
        distance on the least energy.
    **parameters : float
        Overrides of :class:`CarParameters` fields (``M=300.0``, ...).

    Returns
    -------
    Problem
        States ``(i, omega, x, e)``, control ``p``.
    """
    unknown = sorted(set(parameters) - set(PARAMETER_UNITS))
    if unknown:
        raise ProblemDefinitionError(
            f"unknown car parameter(s) {unknown}; known: {sorted(PARAMETER_UNITS)}.")
    for name, value in (("distance", distance), ("duration", duration),
                        ("current_limit", current_limit)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ProblemDefinitionError(f"'{name}' must be a finite positive number, got {value!r}.")
    car = CarParameters(**parameters)
    free = _gear_ratio_bounds(gear_ratio_bounds, car.K_r)
    dynamics = _CarDynamics(car) if free is None else _FreeGearCar(car)
    speed = distance / duration
    omega_scale = 2.0 * speed * dynamics.c.K_r / dynamics.c.r
    design = {} if free is None else {
        "n_p": 1, "p_bounds": ([free[0]], [free[1]]), "parameter_names": ("K_r",), "parameter_units": ("-",),
        "initial_guess": {"parameters": [car.K_r]}}
    return Problem(
        dynamics, np.zeros(4), n_u=1, horizon=duration, N=N,
        objective=(lambda X, U: X[-1, 3]) if free is None else (lambda X, U, P: X[-1, 3]),
        constraints=(lambda X, U: [X[-1, 2] == distance]) if free is None else (lambda X, U, P: [X[-1, 2] == distance]),
        jacobians=dynamics.jacobians if analytic_jacobians else None,
        between_nodes=between_nodes,
        **design,
        x_bounds=([-current_limit, -np.inf, -np.inf, -np.inf],
                  [current_limit, np.inf, np.inf, np.inf]),
        u_bounds=([-1.0], [1.0]),
        x_scale=[current_limit, omega_scale, distance, 0.001 * current_limit * dynamics.c.V_b],
        u_scale=[1.0],
        substeps=substeps,
        state_names=("i", "omega", "x", "e"),
        control_names=("p",),
        state_units=("A", "rad/s", "m", "kJ"),
        control_units=("-",),
        name="electric car" if free is None else "electric car, free gear ratio",
    )


def _gear_ratio_bounds(value: object, guess: float) -> tuple[float, float] | None:
    """Validate ``gear_ratio_bounds``: None, or ``0 < low <= guess <= high`` finite."""
    if value is None:
        return None
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ProblemDefinitionError(f"'gear_ratio_bounds' must be a pair (low, high), got {value!r}.") from None
    if not (math.isfinite(low) and math.isfinite(high) and 0 < low <= high):
        raise ProblemDefinitionError(f"'gear_ratio_bounds' must satisfy 0 < low <= high, finite, got {value!r}.")
    if not low <= guess <= high:
        raise ProblemDefinitionError(f"the gear ratio K_r = {guess} (its guess) must lie in 'gear_ratio_bounds' "
                                     f"({low}, {high}).")
    return low, high
