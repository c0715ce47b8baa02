"""Issue 20, item 2: dynamics and path constraints that take the time first, ``f(t, x, u)``, ``g(t, x, u)``.

References: analytic optima (a drift ``sin t`` under least effort; a least time against that drift, the root of
``T + 1 - cos T = 3``) and IPOPT on the same transcription for a floor that moves with time.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import brentq

import seqcvx

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

N = 40


def _drift(t, x, u):
    return (u[:, 0] + np.sin(t))[:, None]


def _drift_jacobians(t, x, u):
    K = x.shape[0]
    return np.zeros((K, 1, 1)), np.ones((K, 1, 1)), np.cos(t)[:, None]


def _least_effort(**options) -> seqcvx.Problem:
    # x' = u + sin t, x(0) = 0, x(2) = 1, min ∫ u²: the drift brings 1 - cos 2, the constant control the rest.
    return seqcvx.Problem(_drift, [0.0], n_u=1, horizon=2.0, N=N, objective=lambda X, U: cp.sum_squares(U) * 2.0 / N,
                          constraints=lambda X, U: [X[-1, 0] == 1.0], time_varying=True, **options)


def test_a_drift_in_time_is_integrated_exactly_under_the_least_effort():
    result = seqcvx.solve(_least_effort())
    assert result.success, result.message
    u = np.cos(2.0) / 2.0  # (1 - (1 - cos 2)) / 2
    np.testing.assert_allclose(result.u, u, rtol=1e-7)
    assert result.cost == pytest.approx(2.0 * u**2, rel=1e-7)
    assert result.x.shape == (N + 1, 1) and result.simulation.x.shape == (N + 1, 1)
    assert result.simulation.x_fine.shape[1] == 1
    np.testing.assert_allclose(result.x[:, 0], result.t * u + 1.0 - np.cos(result.t), atol=1e-7)  # RK4 nodes


def test_given_jacobians_with_the_time_derivative_give_the_complex_step_iterates():
    by_complex_step = seqcvx.solve(_least_effort(), engine="numpy")
    given = seqcvx.solve(_least_effort(jacobians=_drift_jacobians), engine="numpy")
    assert given.success and given.iterations == by_complex_step.iterations
    np.testing.assert_allclose(given.u, by_complex_step.u, rtol=1e-10)


def test_the_least_time_against_a_drift_with_a_free_final_time():
    # |u| <= 1, x' = u + sin t to x(T) = 3: full control, T + 1 - cos T = 3 (t = τ T in the dilated dynamics).
    problem = seqcvx.Problem(_drift, [0.0], n_u=1, horizon=(0.5, 4.0), N=N, objective=lambda X, U, T: T,
                             constraints=lambda X, U, T: [X[-1, 0] == 3.0], u_bounds=([-1.0], [1.0]),
                             time_varying=True)
    result = seqcvx.solve(problem)
    assert result.success, result.message
    assert result.final_time == pytest.approx(brentq(lambda T: T + 1.0 - np.cos(T) - 3.0, 0.5, 4.0), rel=1e-7)
    again = seqcvx.simulate(problem, result.u, final_time=result.final_time)
    assert again.x[-1, 0] == pytest.approx(3.0, abs=1e-7)


def test_a_floor_that_moves_with_time_at_ipopts_optimum():
    import casadi as ca
    import shooting_nlp
    from published.common import shooting_from

    def floor(t, x, u):  # x >= 0.5 - 2 (t - 1)²: a bump that rises and falls
        return (0.5 - 2.0 * (t - 1.0) ** 2 - x[:, 0])[:, None]

    problem = seqcvx.Problem(lambda t, x, u: u.copy(), [0.0], n_u=1, horizon=2.0, N=N,
                             objective=lambda X, U: cp.sum_squares(U) * 2.0 / N,
                             constraints=lambda X, U: [X[-1, 0] == 0.0], path_constraints=floor, path_names=("floor",),
                             time_varying=True)
    result = seqcvx.solve(problem)
    assert result.success, result.message
    assert result.engine == "casadi"  # the clocked problem traces
    reference = shooting_nlp.solve_shooting(shooting_from(problem.clocked, lambda X, U, T, P: ca.sumsqr(U) * 2.0 / N,
                                                          terminal={0: 0.0}))
    assert reference.success
    assert result.cost == pytest.approx(reference.cost, rel=1e-6)
    assert np.all(0.5 - 2.0 * (result.t - 1.0) ** 2 - result.x[:, 0] <= 1e-8)
    assert result.cost > 0.5  # the floor binds: without it the optimum is u = 0


def test_time_varying_inputs_are_named():
    called = r"'dynamics' raised a TypeError when called as f\(t, x, u\)"
    with pytest.raises(seqcvx.ProblemDefinitionError, match=called):
        seqcvx.Problem(lambda x, u: u.copy(), [0.0], n_u=1, horizon=1.0, N=5, objective=lambda X, U: cp.sum_squares(U),
                       time_varying=True)
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"'time_varying' must be True or False"):
        seqcvx.Problem(lambda x, u: u.copy(), [0.0], n_u=1, horizon=1.0, N=5, objective=lambda X, U: cp.sum_squares(U),
                       time_varying="yes")
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"'path_constraints' raised a TypeError when called as"):
        seqcvx.Problem(lambda t, x, u: u.copy(), [0.0], n_u=1, horizon=1.0, N=5,
                       objective=lambda X, U: cp.sum_squares(U), path_constraints=lambda x, u: x - 1.0,
                       time_varying=True)


def test_a_wrong_time_derivative_is_found_before_iterating():
    def wrong(t, x, u):
        A, B, F_t = _drift_jacobians(t, x, u)
        return A, B, -F_t

    report = seqcvx.check_derivatives(_least_effort(jacobians=wrong))
    assert not report.ok and "('t')" in report.message
    result = seqcvx.solve(_least_effort(jacobians=wrong))
    assert result.status is seqcvx.Status.WRONG_JACOBIANS and result.iterations == 0
