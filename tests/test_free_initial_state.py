"""Issue 20, item 1: components of ``x0`` left free (``None``), decision variables at the first node.

References, independent of seqcvx: the KKT system of the discrete linear-quadratic problem solved by numpy, and
SciPy's SLSQP on a single-shooting transcription with the same Runge-Kutta flow for a nonlinear one.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import minimize

import seqcvx

N = 40


def _double_integrator(**options) -> seqcvx.Problem:
    # Start anywhere at rest, end at rest at x = 1, min x(0)² + ∫ u²: a trade between the start and the effort.
    return seqcvx.Problem(lambda x, u: np.stack([x[:, 1], u[:, 0]], axis=1), [None, 0.0], n_u=1, horizon=1.0, N=N,
                          objective=lambda X, U: cp.square(X[0, 0]) + cp.sum_squares(U) / N,
                          constraints=lambda X, U: [X[-1] == np.array([1.0, 0.0])], **options)


def _discrete_optimum(start: float | None = None) -> tuple[float, float]:
    """The exact ZOH problem's optimum ``(x0, cost)`` from its KKT system (``start`` fixes x0)."""
    dt = 1.0 / N
    gain = dt * dt * (N - np.arange(N) - 0.5)  # x_N = x0 + Σ gain_k u_k, v_N = Σ dt u_k
    H = 2.0 * np.diag(np.r_[1.0, np.full(N, dt)])
    rows = [np.r_[1.0, gain], np.r_[0.0, np.full(N, dt)]] + ([np.r_[1.0, np.zeros(N)]] if start is not None else [])
    A, b = np.array(rows), np.array([1.0, 0.0] + ([start] if start is not None else []))
    K = np.block([[H, A.T], [A, np.zeros((len(rows), len(rows)))]])
    z = np.linalg.solve(K, np.r_[np.zeros(N + 1), b])[: N + 1]
    return float(z[0]), float(z[0] ** 2 + dt * np.sum(z[1:] ** 2))


def test_a_free_start_is_chosen_with_the_controls():
    result = seqcvx.solve(_double_integrator())
    assert result.success, result.message
    start, cost = _discrete_optimum()
    assert start == pytest.approx(12.0 / 13.0, rel=2e-3)  # the continuous problem's 12/13
    assert result.x[0, 0] == pytest.approx(start, rel=1e-6)  # the cost is flat to second order in it
    assert abs(result.x[0, 1]) <= 1e-12  # the fixed component stays fixed
    assert result.cost == pytest.approx(cost, rel=1e-9)
    again = seqcvx.simulate(result.problem, result.u, x_nodes=result.x)  # starts at the solution's x0
    assert again.max_node_error <= 1e-9


def test_state_bounds_hold_at_the_first_node_on_a_free_start():
    result = seqcvx.solve(_double_integrator(x_bounds=([0.95, -np.inf], [np.inf, np.inf])))
    assert result.success, result.message
    assert result.x[0, 0] == pytest.approx(0.95, abs=1e-9)
    assert result.cost == pytest.approx(_discrete_optimum(0.95)[1], rel=1e-9)


def _slsqp(problem: seqcvx.Problem, T: float, n: int, objective, end) -> object:
    """SciPy's SLSQP on single shooting with the problem's own RK4 flow of ``x' = sin x + u`` from the free start
    ``z[0]`` (controls ``z[1:]``), the equality ``end(z[0], x(T)) = 0``."""
    steps, h = problem.substeps, T / n / problem.substeps

    def final(z: np.ndarray) -> float:  # the same RK4 flow, single shooting from the free start z[0]
        x = z[0]
        for k in range(n):
            def rate(y, k=k):
                return np.sin(y) + z[1 + k]
            for _ in range(steps):
                k1 = rate(x)
                k2 = rate(x + h / 2 * k1)
                k3 = rate(x + h / 2 * k2)
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + rate(x + h * k3))
        return x

    reference = minimize(objective, np.r_[0.5, np.zeros(n)], method="SLSQP",
                         constraints=[{"type": "eq", "fun": lambda z: end(z[0], final(z))}],
                         options=dict(ftol=1e-14, maxiter=500))
    assert reference.success
    return reference


def _drift(x, u):
    return (np.sin(x[:, 0]) + u[:, 0])[:, None]


def test_a_nonlinear_free_start_at_slsqps_optimum():
    T, n = 2.0, 10
    problem = seqcvx.Problem(_drift, [None], n_u=1, horizon=T, N=n,
                             objective=lambda X, U: cp.square(X[0, 0]) + cp.sum_squares(U) * T / n,
                             constraints=lambda X, U: [X[-1, 0] == 1.0])
    result = seqcvx.solve(problem)
    assert result.success, result.message
    reference = _slsqp(problem, T, n, lambda z: z[0] ** 2 + T / n * np.sum(z[1:] ** 2), lambda x0, xT: xT - 1.0)
    assert result.cost == pytest.approx(reference.fun, rel=1e-7)
    assert result.x[0, 0] == pytest.approx(reference.x[0], rel=1e-5)


def test_a_periodic_orbit_as_a_boundary_condition_on_a_free_start():
    # x(T)³ = x(0)³ (nonlinear, its only real root x(T) = x(0)), the start pulled towards 1 against the effort.
    T, n = 2.0, 10
    problem = seqcvx.Problem(_drift, [None], n_u=1, horizon=T, N=n,
                             objective=lambda X, U: cp.square(X[0, 0] - 1.0) + cp.sum_squares(U) * T / n,
                             boundary_constraints=lambda x0, xN: np.array([xN[0] ** 3 - x0[0] ** 3]),
                             boundary_names=("periodic",))
    assert problem.boundary.scale[0] == 1.0  # stationary at the probe x = 0: no scale from its derivative
    result = seqcvx.solve(problem)
    assert result.success, result.message
    reference = _slsqp(problem, T, n, lambda z: (z[0] - 1.0) ** 2 + T / n * np.sum(z[1:] ** 2),
                       lambda x0, xT: xT**3 - x0**3)
    assert result.cost == pytest.approx(reference.fun, rel=1e-9)
    assert result.x[-1, 0] == pytest.approx(result.x[0, 0], abs=1e-9)
    assert result.simulation.x[-1, 0] == pytest.approx(result.x[0, 0], abs=1e-8)  # the re-simulation closes it


def test_a_free_start_with_dynamics_in_time():
    # x' = u + sin t from a free start to x(1) = 1, min x(0)² + ∫ u²: the clocked problem keeps the start free.
    problem = seqcvx.Problem(lambda t, x, u: u + np.sin(t)[:, None], [None], n_u=1, horizon=1.0, N=N,
                             objective=lambda X, U: cp.square(X[0, 0]) + cp.sum_squares(U) / N,
                             constraints=lambda X, U: [X[-1, 0] == 1.0], time_varying=True)
    result = seqcvx.solve(problem)
    assert result.success, result.message
    # u constant = c, x(1) = x0 + c + 1 - cos 1 = 1: min x0² + c², so x0 = c = cos(1) / 2
    assert result.x[0, 0] == pytest.approx(np.cos(1.0) / 2.0, rel=1e-7)


def test_free_start_inputs_are_named():
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"'x0' must be finite \(None for a free component\)"):
        seqcvx.Problem(lambda x, u: u.copy(), [np.nan], n_u=1, horizon=1.0, N=5,
                       objective=lambda X, U: cp.sum_squares(U))
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"'x0' must be numbers or None"):
        seqcvx.Problem(lambda x, u: u.copy(), ["a"], n_u=1, horizon=1.0, N=5, objective=lambda X, U: cp.sum_squares(U))
    problem = _double_integrator()
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"must equal x0"):  # a guess changing a fixed start
        seqcvx.solve(problem, initial_guess=(np.ones((N + 1, 2)), np.zeros((N, 1))))
    guessed = seqcvx.solve(problem, initial_guess=(np.tile([0.5, 0.0], (N + 1, 1)), np.zeros((N, 1))))
    assert guessed.success and guessed.x[0, 0] == pytest.approx(_discrete_optimum()[0], rel=1e-6)
